"""A logged stream's sample instants, recovered from its stamps.

A triad's converter and a joint controller each sample at a fixed rate on
their own clock; the stamps in a log are not those instants. A ROS driver
stamps a message when it arrives (late, with jitter, in batches over a
radio link), a controller loop's stamps carry tens of microseconds of
jitter, and messages get lost. Differentiating encoder readings over such
stamps turns a time error dt at rate qd into a position error qd dt, and
the second difference divides it by the square of the step.

:func:`recover_clock` takes a stream's stamps (s, strictly increasing)
and finds the device's clock behind them: the sample period T and the
instant a of sample 0 on the stamps' time axis, each stamp's sample index
k (lost samples are missing indices), and the residual jitter of the
stamps about a + T k. Two regimes are told apart:

- *per-sample stamps*: the jitter is below half a period, so each stamp's
  index is the nearest one of a robust line through them;
- *batched or heavily jittered stamps*: several samples arrive at nearly
  one stamp and a long step follows, or the jitter reaches a period; the
  period is then the rate at which the stamps' phases gather, which
  neither indices nor losses enter, the indices follow the lower envelope
  of the stamps' lead (a stamp is never earlier than its sample), and the
  most likely indices near those, for the stamps' delays as they are
  distributed, settle where a loss fell.

A stream whose stamps' phases gather at no rate, or stray from every such
line by more than MAX_FIXED_RATE_JITTER_PERIODS periods, has no fixed rate (truly irregular
sampling): its stamps are kept as the instants and it is said so.

The line is a robust one through the stamps, or, where their delays are
one-sided (a driver's arrival stamps, never early), the line under them,
set by the least delays: the instants of a triad stamped with 0.5 ms of
arrival jitter then come within nanoseconds of the samples' (less the
least delay), as a precise triad needs (at 60 m/s^3, a QA700-class triad's
noise is a few us of timing). The instants keep the stamps' time axis and
that delay: a constant offset between two streams (the triad's stamps
late against the encoders') is not seen here, but by the identification,
as the triad's lag. A device whose rate is off its nominal is taken by
its stream's own T, when the stamps are on the logger's clock.

Units: s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Below this many stamps, a stream is taken as evenly sampled at the fit
#: of its stamps, without looking for lost samples (assumption: too few
#: stamps to tell a loss from jitter).
MIN_STAMPS = 16

#: Stamps whose residual about the per-sample line stays below this share of
#: a period are indexed one by one (a jitter under half a period cannot move
#: a stamp to its neighbour's index; assumption: a third, with a margin).
PER_SAMPLE_JITTER_PERIODS = 1.0 / 3.0

#: Longest delay of a stamp behind its sample's instant, in periods, for a
#: stream to count as sampled at a fixed rate (assumption: a transport that
#: batches delays a sample by a few periods; the OpenAXES IMU log over
#: Bluetooth LE, steps of 0.6 to 42.9 ms at an 11.2 ms median, by about 4).
MAX_FIXED_RATE_JITTER_PERIODS = 8.0

#: Stamps within this of a fixed-rate clock's instants are kept as they are,
#: s (assumption: a nanosecond, the resolution of a ROS stamp and far below
#: any jitter that matters; a simulator's or a hardware-timed log's stamps,
#: exact multiples of the period up to the rounding of their decimals, keep
#: their bits).
EXACT_STAMPS_S = 1e-9

#: Iterations of the robust line fit (Huber weights; assumption: enough to
#: settle a two-parameter fit).
ROBUST_ITERATIONS = 8


@dataclass(frozen=True)
class StreamClock:
    """A stream's sample instants.

    Attributes
    ----------
    fixed_rate : bool
        Whether the stamps follow a fixed-rate clock; when not, the instants
        are the stamps themselves.
    period_s : float
        The sample period T on the stamps' time axis, s (fixed rate; the
        median step when not).
    start_s : float
        The instant a of sample index 0, s.
    index : ndarray (N,) int
        Each stamp's sample index on the device's clock (0 for the first;
        a missing index is a lost sample). For an irregular stream, 0..N-1.
    batched : bool
        Whether the indices were recovered as batched or heavily jittered
        stamps (the second regime of the module docstring).
    jitter_rms_s, jitter_max_s : float
        RMS and largest absolute residual of the stamps about a + T k, s
        (about their robust line; of the steps about their median when the
        stream has no fixed rate).
    doubtful : ndarray (N,) bool or None
        The stamps whose index a loss placed a few samples away would
        explain nearly as well (batched stamps only: odds of at least 1 to
        UNCERTAIN_ODDS against the index taken): their instant may be a
        period off, and the identification leaves their samples out (as
        lost). None: none.
    """

    fixed_rate: bool
    period_s: float
    start_s: float
    index: np.ndarray
    batched: bool
    jitter_rms_s: float
    jitter_max_s: float
    doubtful: np.ndarray | None = None

    @property
    def uncertain(self) -> int:
        """How many stamps are :attr:`doubtful`."""
        return 0 if self.doubtful is None else int(np.count_nonzero(self.doubtful))

    @property
    def timing_error_s(self) -> float:
        """RMS error of the instants kept (the doubtful left out), s: at a
        fixed rate, the line's own error, the jitter over the root of the
        stamps (an upper bound for a line under one-sided delays); 0 for
        stamps kept as exact. A stream with no fixed rate keeps its stamps
        as its instants: its steps' scatter over sqrt(2), which is their
        error if that scatter is jitter (an upper bound: a truly irregular
        sampler's stamps may be exact)."""
        if not self.fixed_rate:
            return float(self.jitter_rms_s / np.sqrt(2.0))
        if self.stamps_kept:
            return 0.0
        return float(self.jitter_rms_s / np.sqrt(max(int(self.index.size), 1)))

    @property
    def missing_share(self) -> float:
        """Share of the samples between the first and the last stamp that
        are lost or :attr:`doubtful` (left out)."""
        total = self.index.size + self.lost
        return (self.lost + self.uncertain) / total if total else 0.0

    @property
    def lost(self) -> int:
        """Samples missing between the first and the last stamp."""
        return int(self.index[-1] - self.index[0] + 1 - self.index.size) if self.index.size else 0

    @property
    def rate_hz(self) -> float:
        """The nominal sample rate, Hz."""
        return 1.0 / self.period_s

    @property
    def stamps_kept(self) -> bool:
        """Whether the instants are the stamps themselves: the stream has no
        fixed rate, or its stamps are within EXACT_STAMPS_S of a + T k."""
        return not self.fixed_rate or self.jitter_max_s <= EXACT_STAMPS_S

    def instants(self, stamps):
        """The samples' instants (N,), s, for the ``stamps`` (N,) the clock
        was recovered from: a + T k at a fixed rate, unless the stamps are
        kept (:attr:`stamps_kept`)."""
        if self.stamps_kept:
            return np.asarray(stamps, dtype=float)
        return self.start_s + self.period_s * self.index

    def describe(self) -> str:
        """One line: rate, jitter, lost samples."""
        if not self.fixed_rate:
            return (
                f"no fixed rate (irregular sampling; median step {1e3 * self.period_s:.3g} ms, "
                f"steps off it by {1e6 * self.jitter_rms_s:.0f} us RMS)"
            )
        how = (
            f", batched ({self.uncertain} stamps may be a period off)"
            if self.uncertain
            else (", batched" if self.batched else "")
        )
        return (
            f"{self.rate_hz:.6g} Hz{how}; stamps' jitter {1e6 * self.jitter_rms_s:.0f} us RMS, "
            f"{1e6 * self.jitter_max_s:.0f} us max; {self.lost} lost"
        )


def _robust_line(k, t, scale):
    """Intercept and slope of t = a + T k by Huber-weighted least squares
    (residuals beyond 1.345 ``scale`` down-weighted), and the residuals."""
    kc = k - k.mean()
    w = np.ones_like(t)
    a = slope = 0.0
    for _ in range(ROBUST_ITERATIONS):
        sw = w.sum()
        km = np.sum(w * kc) / sw
        tm = np.sum(w * t) / sw
        slope = np.sum(w * (kc - km) * (t - tm)) / np.sum(w * (kc - km) ** 2)
        a = tm - slope * km
        r = t - (a + slope * kc)
        big = np.abs(r) > 1.345 * scale
        w = np.where(big, 1.345 * scale / np.maximum(np.abs(r), 1e-300), 1.0)
    return a - slope * k.mean(), slope, t - (a - slope * k.mean() + slope * k)


def _per_sample_indices(t, period):
    """Indices from each step rounded to whole periods (at least one)."""
    steps = np.maximum(1, np.rint(np.diff(t) / period)).astype(np.int64)
    return np.concatenate([[0], np.cumsum(steps)])


#: Largest share of a stream's samples that may be lost, for the search
#: of its rate (assumption: a log losing more than one sample in twenty is
#: not one to calibrate from).
MAX_LOSS = 0.05

#: The rate search starts this share below the mean step's rate, for the
#: rounding of a stream without losses (assumption).
PHASE_MARGIN = 1e-3

#: Stamps of the rate search's first, coarsest pass, and most rates tried
#: in a pass (assumption: enough phases to stand out from a radio link's
#: scattered ones, at a cost of a few tenths of a second).
PHASE_FIRST_STAMPS = 8000
PHASE_GRID_MAX = 2000

#: Chance that a stream sampled at no fixed rate passes for one by its
#: phases gathering (assumption: one in a million).
IRREGULAR_FALSE_ALARM = 1e-6

#: Skewness of the stamps' residuals about their robust line above which
#: their delays are taken as one-sided (assumption: a half; a half-normal
#: delay's is 1.0, an exponential's 2, a controller's Gaussian jitter's 0).
ONE_SIDED_SKEW = 0.5

#: Odds against the indices taken at which another placement of a loss
#: makes a stamp's index uncertain, and how far such a placement is looked
#: for, stamps (assumption: 100 to 1, and 16 stamps, many times a bunch of
#: arrivals at the jitter the clock takes).
UNCERTAIN_ODDS = 100.0
UNCERTAIN_REACH = 16

#: Most passes of the most likely indices (assumption; they end when the
#: indices stay).
MOST_LIKELY_PASSES = 8

#: Bin of the leads' histogram, periods (assumption: fine against a
#: period, coarse enough for a few thousand stamps to fill it).
LEAD_BIN = 0.02

#: Density, relative to its peak, below which a lead counts as this
#: unlikely (assumption: one in a million).
LEAD_DENSITY_FLOOR = 1e-6

#: Indices a most likely path may move from the rough ones, each way
#: (assumption: the rough pass misplaces a loss by less than this).
BAND = 3


def _lead_cost(lead, at):
    """-log of the leads' density (periods), estimated from ``lead`` (a
    histogram of LEAD_BIN periods, smoothed over one bin, floored at
    LEAD_DENSITY_FLOOR of its peak), at the leads ``at``: the stamps'
    delay behind their samples as it is distributed, a transport's skewed
    latency as well as a controller's symmetric jitter."""
    low, high = float(lead.min()) - 1.0, float(lead.max()) + 1.0
    bins = max(8, int(np.ceil((high - low) / LEAD_BIN)))
    counts, edges = np.histogram(lead, bins=bins, range=(low, high))
    density = np.convolve(counts.astype(float), [0.25, 0.5, 0.25], mode="same")
    density = np.maximum(density / density.max(), LEAD_DENSITY_FLOOR)
    centres = 0.5 * (edges[1:] + edges[:-1])
    floor = LEAD_DENSITY_FLOOR
    return -np.log(np.interp(at, centres, density, left=floor, right=floor))


def _most_likely_indices(t, rough, start, period, loss_rate):
    """The most likely indices near ``rough`` (N,): each stamp's lead on
    a + T k (periods) distributed as the leads on the rough indices are
    (:func:`_lead_cost`), each lost sample of prior probability
    ``loss_rate``; by dynamic programming over the indices within BAND of
    the rough ones (Viterbi)."""
    lead = (t - start) / period - rough
    rate = min(max(loss_rate, 1e-5), 0.5)
    penalty = np.log((1.0 - rate) / rate)
    offsets = np.arange(-BAND, BAND + 1)
    width = offsets.size
    emission = _lead_cost(lead, lead[:, None] - offsets[None, :])
    gaps = np.diff(rough).tolist()
    emission = emission.tolist()
    back = []
    cost = list(emission[0])
    inf = float("inf")
    for j in range(1, t.size):
        # From offset o to o': a step of gaps[j-1] + o' - o >= 1 indices,
        # each beyond the first a lost sample. best[i], at[i]: the least of
        # cost[o] - penalty o over o <= i, and where.
        best, at = [], []
        low, where = inf, 0
        for i in range(width):
            v = cost[i] - penalty * (i - BAND)
            if v < low:
                low, where = v, i
            best.append(low)
            at.append(where)
        g = gaps[j - 1]
        row, came = [], []
        for i in range(width):
            limit = min(g + i - 1, width - 1)
            if limit < 0:
                row.append(inf)
                came.append(0)
            else:
                row.append(best[limit] + penalty * (g + i - BAND - 1) + emission[j][i])
                came.append(at[limit])
        back.append(came)
        cost = row
    path = np.empty(t.size, dtype=np.int64)
    path[-1] = int(np.argmin(cost))
    for j in range(t.size - 1, 0, -1):
        path[j - 1] = back[j - 1][path[j]]
    return rough + offsets[path]


def _phase_frequency(t):
    """The sample rate (Hz) whose phases the stamps ``t`` (s) share most:
    the peak of |sum_j exp(2 pi i f t_j)| over f, which neither the
    indices nor the losses enter. A delay that scatters by less than a
    period leaves the phases of f t_j gathered about its mean; at the
    wrong rate they turn around the circle. The losses only lengthen the
    mean step, so f lies between the rate of the mean step and MAX_LOSS
    above it (one peak there: the next, 2 f, is beyond). Searched coarse
    to fine: on the first PHASE_FIRST_STAMPS stamps over that whole
    interval, then on four times as many about the best, to the whole
    stream, the last peak placed by a parabola through its grid's three
    best values. Returns the rate and the peak's share of N (1 for
    phases all alike, about N^-1/2 for none)."""
    t = t - t[0]
    n = t.size
    mean_rate = (n - 1) / t[-1]
    low, high = mean_rate * (1.0 - PHASE_MARGIN), mean_rate * (1.0 + MAX_LOSS)
    m = min(n, PHASE_FIRST_STAMPS)
    while True:
        span = t[m - 1]
        points = int(min(PHASE_GRID_MAX, max(16, np.ceil((high - low) * 8.0 * span))))
        f = np.linspace(low, high, points)
        power = np.abs(np.exp(2j * np.pi * np.outer(f, t[:m])).sum(axis=1))
        best = int(np.argmax(power))
        if m == n:
            if 0 < best < points - 1:
                y0, y1, y2 = power[best - 1 : best + 2]
                shift = 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2)
                return f[best] + shift * (f[1] - f[0]), float(y1 / n)
            return f[best], float(power[best] / n)
        low, high = f[best] - 2.0 / span, f[best] + 2.0 / span
        m = min(n, 4 * m)


def _envelope_indices(t, period):
    """Rough indices of stamps ``t`` (s) at a known ``period`` (s), from
    the lower envelope of their lead: a stamp is never earlier than its
    sample, so its lead r_j = (t_j - t_0) / T - j on the lossless count is
    at least L_j + c, L_j the samples lost before it and c the smallest
    delay; r's minimum over the stamps from j on is L_j + c as soon as one
    of them arrives with about the smallest delay before the next loss.
    Where none does (a loss inside a batch), the most likely indices
    (:func:`_most_likely_indices`) put it right."""
    n = t.size
    lead = (t - t[0]) / period - np.arange(n)
    envelope = np.minimum.accumulate(lead[::-1])[::-1]
    return np.arange(n, dtype=np.int64) + np.rint(envelope - envelope[0]).astype(np.int64)


def _batched_indices(t):
    """Indices of batched or heavily jittered stamps ``t`` (s): the period
    from the stamps' phases (:func:`_phase_frequency`), rough indices from
    the lower envelope of their lead (:func:`_envelope_indices`), then the
    most likely indices near them at that period
    (:func:`_most_likely_indices`), until they stay. Returns the indices
    and the line's intercept, slope and residuals, refitted through them,
    and whether the phases gather at all (:func:`_phases_gather`)."""
    n = t.size
    frequency, share = _phase_frequency(t)
    period = 1.0 / frequency
    index = _envelope_indices(t, period)
    for _ in range(MOST_LIKELY_PASSES):
        loss_rate = (index[-1] - index[0] + 1 - n) / max(index[-1] - index[0], 1)
        found = _most_likely_indices(t, index, float(t[0]), period, loss_rate)
        found = found - found[0]
        if np.array_equal(found, index):
            break
        index = found
    doubtful = _uncertain_stamps(t, index, float(t[0]), period)
    start, period, resid = _fit(t, index, period, doubtful)
    return index, start, period, resid, _phases_gather(share, n), doubtful


def _uncertain_stamps(t, index, start, period):
    """Which stamps (N,) bool a loss placed up to UNCERTAIN_REACH stamps away
    would explain with odds of at least 1 to UNCERTAIN_ODDS against the
    indices taken: moving a loss earlier by m stamps raises their indices
    by one (their leads fall by a period), later lowers them; each
    placement's cost is the leads' -log density (:func:`_lead_cost`)."""
    lead = (t - start) / period - index
    here = _lead_cost(lead, lead)
    raised = _lead_cost(lead, lead - 1.0) - here
    lowered = _lead_cost(lead, lead + 1.0) - here
    margin = np.log(UNCERTAIN_ODDS)
    doubtful = np.zeros(t.size, dtype=bool)
    for j in np.flatnonzero(np.diff(index) > 1) + 1:
        # Earlier: stamps i..j-1 raised, i = j-1 .. j-reach.
        lo = max(j - UNCERTAIN_REACH, 1)
        cost = np.cumsum(raised[lo:j][::-1])
        near = np.flatnonzero(cost < margin)
        if near.size:
            doubtful[j - 1 - near.max() : j] = True
        # Later: stamps j..i lowered, i = j .. j+reach-1.
        hi = min(j + UNCERTAIN_REACH, t.size)
        cost = np.cumsum(lowered[j:hi])
        near = np.flatnonzero(cost < margin)
        if near.size:
            doubtful[j : j + near.max() + 1] = True
    return doubtful


def _phases_gather(share, n):
    """Whether a peak of ``share`` (of N phases' sum) stands out of what N
    phases spread at random give: |sum|^2 / N is then exponential of mean
    1, so the largest of PHASE_GRID_MAX rates exceeds sqrt(ln(G / p) / N)
    with probability p = IRREGULAR_FALSE_ALARM."""
    return share > np.sqrt(np.log(PHASE_GRID_MAX / IRREGULAR_FALSE_ALARM) / n)


def _fit(t, index, period, doubtful=None):
    """Intercept, slope and residuals of the stamps' line t = a + T k: a
    robust (Huber) line; for stamps delayed on one side only (a driver's
    arrival stamps: their residuals' skewness above ONE_SIDED_SKEW), the
    line under all of them instead (:func:`_line_under`), which is set by
    the least delays and so far more precise than any line through their
    middle. Stamps ``doubtful`` (N,) bool are left out of that line."""
    k = index.astype(float)
    start, slope, resid = _robust_line(k, t, 0.1 * period)
    if t.size < MIN_STAMPS or np.max(np.abs(resid)) <= EXACT_STAMPS_S:
        return start, slope, resid
    use = np.ones(t.size, dtype=bool) if doubtful is None else ~doubtful
    r = resid[use] - resid[use].mean()
    skew = float(np.mean(r**3) / np.mean(r**2) ** 1.5)
    if skew <= ONE_SIDED_SKEW:
        return start, slope, resid
    start, slope = _line_under(k[use], t[use])
    return start, slope, t - (start + slope * k)


def _line_under(k, t):
    """The line a + T k under every point (k, t), k increasing, with the
    least sum of distances above it: the edge of the points' lower convex
    hull that spans their mean k (the linear program's optimum)."""
    hull = []
    for i in range(k.size):
        while len(hull) >= 2:
            i0, i1 = hull[-2], hull[-1]
            # Drop i1 when it lies on or above the chord from i0 to i.
            if (t[i1] - t[i0]) * (k[i] - k[i0]) >= (t[i] - t[i0]) * (k[i1] - k[i0]):
                hull.pop()
            else:
                break
        hull.append(i)
    hull = np.asarray(hull)
    edge = int(np.clip(np.searchsorted(k[hull], k.mean()) - 1, 0, hull.size - 2))
    i0, i1 = hull[edge], hull[edge + 1]
    slope = (t[i1] - t[i0]) / (k[i1] - k[i0])
    return float(t[i0] - slope * k[i0]), float(slope)


def recover_clock(stamps) -> StreamClock:
    """The sample clock behind a stream's ``stamps`` (N,), s, strictly
    increasing (:class:`StreamClock`; the module docstring gives the
    method)."""
    t = np.asarray(stamps, dtype=float)
    n = t.size
    if n < 2:
        return StreamClock(True, 1.0, float(t[0]) if n else 0.0, np.arange(n), False, 0.0, 0.0)
    steps = np.diff(t)
    median_step = float(np.median(steps))
    if n < MIN_STAMPS:
        index = np.arange(n, dtype=np.int64)
        start, period, resid = _fit(t, index, median_step)
        return _clock(True, period, start, index, False, resid)
    index = _per_sample_indices(t, median_step)
    start, period, resid = _fit(t, index, median_step)
    if np.max(np.abs(resid)) < PER_SAMPLE_JITTER_PERIODS * period:
        return _clock(True, period, start, index, False, resid)
    index, start, period, resid, gathered, doubtful = _batched_indices(t)
    centred = resid - np.median(resid)
    if gathered and np.max(np.abs(centred)) <= MAX_FIXED_RATE_JITTER_PERIODS * period:
        return _clock(True, period, start, index, True, resid, doubtful)
    off = steps - median_step
    return StreamClock(
        fixed_rate=False,
        period_s=median_step,
        start_s=float(t[0]),
        index=np.arange(n, dtype=np.int64),
        batched=False,
        jitter_rms_s=float(np.sqrt(np.mean(off * off))),
        jitter_max_s=float(np.max(np.abs(off))),
    )


def _clock(fixed_rate, period, start, index, batched, resid, doubtful=None):
    return StreamClock(
        fixed_rate=fixed_rate,
        period_s=float(period),
        start_s=float(start),
        index=np.asarray(index, dtype=np.int64),
        batched=batched,
        jitter_rms_s=float(np.sqrt(np.mean(resid * resid))),
        jitter_max_s=float(np.max(np.abs(resid))),
        doubtful=doubtful,
    )
