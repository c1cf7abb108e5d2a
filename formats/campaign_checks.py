"""Checks of one campaign test's data: what the reader refuses, and what it
only warns about (``docs/formats/campaign.md``, "What the reader checks").

Every check names the file, the line (or Parquet row) and the column. The
thresholds are the module constants below, each documented with its reason;
numbers that are not from the paper or a data sheet are assumptions.

Units: s, m/s^2 (specific force along the axes of the sensor frame S),
counts, deg C.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, median_filter, minimum_filter1d

from triadcal.formats.campaign_errors import CampaignFormatError
from triadcal.formats.campaign_table import Table, plain

#: Largest lasting excursion (counts) of a joint that is not under test:
#: its readings, after a running median over HELD_JOINT_MEDIAN_S, may stray
#: this far from the first reading. Assumption: a held hydraulic joint gives
#: a little under the reaction of the moving one (the simulated Sarcos-like
#: arm: up to ~30 counts in the 150 deg, 0.5 Hz dynamic test, a few counts in
#: static tests); 50 counts (0.8 mrad at 400,000 counts/rev) moves a triad
#: 0.5 m away by 0.4 mm. Beyond that the test is not a one-joint test.
MAX_OTHER_JOINT_MOTION_COUNTS = 50

#: Window (s) of that running median: it passes the lasting deflection and
#: removes the oil-column ringing (tens of Hz) that a sudden start excites.
HELD_JOINT_MEDIAN_S = 0.1

#: A held joint whose raw readings stray more than this many times
#: MAX_OTHER_JOINT_MOTION_COUNTS is reported even if the median does not.
HELD_JOINT_RAW_FACTOR = 10

#: A joint under test whose readings span no more than this many counts is
#: reported as never moved. Assumption (well above encoder dither).
MIN_TEST_JOINT_MOTION_COUNTS = 10

#: In a static test, if the low-passed specific force changes by less than
#: this much (m/s^2) over the whole test, gravity cannot see the joint's axis
#: (the axis is near vertical). Assumption: 0.1 m/s^2 is ~1 % of g, i.e. an
#: axis within ~0.6 deg of vertical over a 60 deg sweep.
MIN_STATIC_CHANGE_M_S2 = 0.1

#: Consecutive identical samples at a column's extreme value that are
#: reported as clipped. Assumption.
SATURATION_RUN_LENGTH = 5

#: At rest the triad reads gravity: the median magnitude of its readings at
#: rest must be within this fraction of ``sensor.local_gravity_m_s2``.
#: Assumption: an uncalibrated triad is off by a few percent at most (the
#: QA700's scale factor and bias, Canepa et al. Table 1, are far smaller),
#: while a wrong unit is off by a factor of 3.28 (ft/s^2) or more.
GRAVITY_TOLERANCE = 0.1

#: The joint under test is at rest where its readings stay within
#: REST_COUNTS of each other for REST_S seconds. Assumption.
REST_S = 0.5
REST_COUNTS = MIN_TEST_JOINT_MOTION_COUNTS

#: Largest magnitude (m/s^2) of a specific force or a temperature (deg C)
#: that is not absurd when the campaign states no A/D range: far beyond any
#: accelerometer. Assumption.
MAX_ABS_VALUE = 1e6

#: A value beyond ``sensor.range_m_s2`` by more than this fraction of it is
#: refused (a reading cannot exceed the A/D's full scale; the margin covers
#: rounding of the conversion). Assumption.
RANGE_MARGIN = 1e-3

#: Largest magnitude of a time stamp (s): about the year 2286 in Unix time,
#: so stamps from a real clock pass. Assumption.
MAX_ABS_TIME_S = 1e10

#: Largest magnitude of a joint reading, in revolutions of that joint
#: (counts / counts_per_revolution). Assumption: no arm joint turns a
#: thousand times.
MAX_ABS_REVOLUTIONS = 1000

#: A step between consecutive stamps longer than this many times the file's
#: median step is a gap (some samples were lost). Assumption: a few missed
#: samples pass, a lost stretch does not.
GAP_FACTOR = 5.0

#: A dynamic test may have no gap within this margin (s) of its motion: the
#: centre-of-rotation methods use every sample of the motion and the rest
#: next to it (the double integration starts from the rest before the
#: motion). Assumption.
DYNAMIC_GAP_MARGIN_S = 0.5

#: Stretches of constant readings of the joint under test at least this long
#: (s) are positions of a static test whose still windows a gap can remove.
#: Assumption (the still-window finder keeps windows of 0.2 s and more).
STILL_POSITION_S = 0.2

#: Units a triad log may be in by mistake: (name, readings per m/s^2).
#: 9.80665 m/s^2 is standard gravity (ISO 80000-3); 0.3048 m per ft and
#: 0.0254 m per inch are exact by definition.
UNIT_CANDIDATES = (
    ("g (standard gravities)", 1.0 / 9.80665),
    ("mg (milli-g)", 1000.0 / 9.80665),
    ("cm/s^2 (gal)", 100.0),
    ("mm/s^2", 1000.0),
    ("ft/s^2", 1.0 / 0.3048),
    ("in/s^2", 1.0 / 0.0254),
)


@dataclass(frozen=True)
class Gap:
    """Samples missing from one file of a test.

    Attributes
    ----------
    fname : str
        The file.
    row : int
        0-based data row of the last sample before the gap.
    where : str
        ``line N`` (CSV) or ``row N`` (Parquet) of that sample.
    t_before, t_after : float
        Stamps (s) of the samples on both sides of the gap.
    step_s : float
        The file's median time step (s).
    """

    fname: str
    row: int
    where: str
    t_before: float
    t_after: float
    step_s: float

    @property
    def duration_s(self) -> float:
        """Time without samples, s."""
        return self.t_after - self.t_before

    def describe(self) -> str:
        """``fname: line N: 10 s without samples ...`` for messages."""
        return (
            f"{self.fname}: {self.where}: {self.duration_s:.6g} s without samples between "
            f"t = {plain(self.t_before)} s and t = {plain(self.t_after)} s (samples every "
            f"{self.step_s:.6g} s elsewhere)"
        )


def check_values(table: Table, names, limit, what):
    """Refuse NaN, infinity and magnitudes beyond ``limit`` in ``names``.

    ``what`` says what the limit is, for the message (e.g. "the A/D range").
    """
    for name in names:
        lo, hi = table.extremes(name)  # NaN propagates
        if np.isfinite(lo) and np.isfinite(hi) and max(-lo, hi) <= limit:
            continue
        x = table.columns[name]
        bad = ~np.isfinite(x)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise CampaignFormatError(
                f"{table.at(row, name)}: expected a finite number, found {plain(x[row])}"
            )
        over = np.abs(x) > limit
        if over.any():
            row = int(np.flatnonzero(over)[0])
            raise CampaignFormatError(f"{table.at(row, name)}: {plain(x[row])} is absurd: {what}")


def check_times(table: Table):
    """Stamps finite, within MAX_ABS_TIME_S and strictly increasing."""
    check_values(
        table, ["t"], MAX_ABS_TIME_S, f"beyond +-{MAX_ABS_TIME_S:g} s, no plausible time stamp"
    )
    t = table.columns["t"]
    d = table.steps("t")
    if d.size and d.min() <= 0:  # the stamps are finite here, so are their steps
        i = int(np.flatnonzero(d <= 0)[0])
        raise CampaignFormatError(
            f"{table.at(i + 1, 't')}: time must strictly increase, "
            f"found {plain(t[i + 1])} after {plain(t[i])}"
        )


def check_counts(table: Table, qnames, counts_per_revolution):
    """Joint readings within MAX_ABS_REVOLUTIONS turns of each joint's zero."""
    for name, cpr in zip(qnames, counts_per_revolution):
        limit = MAX_ABS_REVOLUTIONS * int(cpr)
        lo, hi = table.extremes(name)
        if max(-int(lo), int(hi)) <= limit:
            continue
        x = table.columns[name]
        over = np.abs(x) > limit
        if over.any():
            row = int(np.flatnonzero(over)[0])
            raise CampaignFormatError(
                f"{table.at(row, name)}: {plain(x[row])} counts is more than "
                f"{MAX_ABS_REVOLUTIONS} revolutions ({plain(limit)} counts) from the joint's "
                f"zero; the value is absurd"
            )


def find_gaps(table: Table, factor=GAP_FACTOR) -> list:
    """The gaps of a file: steps between stamps over ``factor`` times the
    median step. Returns a list of :class:`Gap`."""
    t = table.columns["t"]
    if t.size < 3:
        return []
    d = table.steps("t")
    # The median of at most ~1000 evenly spread steps: enough for a threshold.
    step = float(np.median(d[:: max(1, d.size // 1000)]))
    if d.max() <= factor * step:
        return []
    rows = np.flatnonzero(d > factor * step)
    return [
        Gap(table.fname, int(r), table.line(int(r)), float(t[r]), float(t[r + 1]), step)
        for r in rows
    ]


def _held_runs(t, c, tolerance, min_s):
    """(t_start, t_end, mean counts) of stretches where ``c`` stays within
    ``tolerance`` for at least ``min_s`` s."""
    runs = []
    if c.size == 0:
        return runs
    change = np.flatnonzero(np.abs(np.diff(c)) > tolerance) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [c.size]))
    for s, e in zip(starts, stops):
        if t[e - 1] - t[s] >= min_s:
            runs.append((float(t[s]), float(t[e - 1]), float(np.mean(c[s:e]))))
    return runs


def motion_span(t_joints, c):
    """(t_first, t_last) of the readings of the joint under test (counts
    ``c``) that differ from its first reading by more than
    MIN_TEST_JOINT_MOTION_COUNTS, or None if it never does."""
    moving = np.flatnonzero(np.abs(c - c[0]) > MIN_TEST_JOINT_MOTION_COUNTS)
    if moving.size == 0:
        return None
    return float(t_joints[moving[0]]), float(t_joints[moving[-1]])


def check_gaps(gaps, kind, joint, t_joints, c, reference_counts, counts_per_revolution):
    """Refuse a dynamic test with a gap near its motion; describe every other
    gap (the warnings to give).

    Parameters
    ----------
    gaps : list of Gap
        Of both files of the test.
    kind : str
        ``"static"`` or ``"dynamic"``.
    joint : int
        The joint under test (1-based).
    t_joints : ndarray, shape (M,)
        Joint stamps, s.
    c : ndarray, shape (M,), int64
        Readings of the joint under test, counts.
    reference_counts, counts_per_revolution : int
        Of the joint under test (for angles from q_ref in messages).

    Returns
    -------
    list of str
        One warning message a gap.
    """
    if not gaps:
        return []

    def deg(counts):
        return f"{360.0 * (counts - reference_counts) / counts_per_revolution:+.3f}"

    if kind == "dynamic":
        span = motion_span(t_joints, c)
        if span is not None:
            lo, hi = span[0] - DYNAMIC_GAP_MARGIN_S, span[1] + DYNAMIC_GAP_MARGIN_S
            for g in gaps:
                if g.t_after > lo and g.t_before < hi:
                    raise CampaignFormatError(
                        f"{g.describe()}, during the motion of joint {joint} (t = "
                        f"{plain(span[0])} s to {plain(span[1])} s, plus {DYNAMIC_GAP_MARGIN_S} s "
                        f"either side): a dynamic test needs every sample of its motion; "
                        f"repeat the test or cut the log so that the motion is complete"
                    )
        return [
            f"{g.describe()}, in the rest of the dynamic test away from the motion; "
            f"the test is still used"
            for g in gaps
        ]
    notes = []
    positions = _held_runs(t_joints, c, REST_COUNTS // 5 or 1, STILL_POSITION_S)
    for g in gaps:
        inside = [p for p in positions if p[1] > g.t_before and p[0] < g.t_after]
        if g.fname.endswith((".joints.csv", ".joints.parquet")):
            i = np.searchsorted(t_joints, [g.t_before, g.t_after])
            before = c[min(i[0], c.size - 1)]
            after = c[min(i[1], c.size - 1)]
            lost = (
                f"the joint readings are missing there, so the still windows of joint {joint} "
                f"between {deg(before)} and {deg(after)} deg from q_ref (the readings on both "
                f"sides) cannot be placed and are removed"
            )
        elif inside:
            angles = ", ".join(deg(p[2]) for p in inside)
            lost = (
                f"the still windows of joint {joint} at {angles} deg from q_ref lose their "
                f"samples there (a window left shorter than its minimum is removed)"
            )
        else:
            lost = f"it removes no still window (joint {joint} was moving)"
        notes.append(f"{g.describe()}: {lost}")
    return notes


#: Samples the gravity check looks at: every k-th, k such that about this
#: many are left (a median of thousands of samples is plenty). Assumption.
GRAVITY_SAMPLES = 20000


def rest_samples(t_accel, t_joints, c):
    """Indices of triad samples (evenly thinned to about GRAVITY_SAMPLES)
    taken while the joint under test is at rest: its readings within
    REST_COUNTS over REST_S s around the sample."""
    idx = np.arange(0, t_accel.size, max(1, t_accel.size // GRAVITY_SAMPLES))
    if t_joints.size < 2:
        return idx
    thin = max(1, t_joints.size // (4 * GRAVITY_SAMPLES))
    tj, cj = t_joints[::thin], c[::thin]
    step = float(np.median(np.diff(tj)))
    size = max(1, int(round(REST_S / step)) | 1)
    spread = maximum_filter1d(cj, size, mode="nearest") - minimum_filter1d(cj, size, mode="nearest")
    still = spread <= REST_COUNTS
    ta = t_accel[idx]
    i = np.clip(np.searchsorted(tj, ta), 0, tj.size - 1)
    keep = still[i] & (ta >= tj[0]) & (ta <= tj[-1])
    return idx[keep]


def check_gravity(table: Table, accel, rest, local_gravity_m_s2, kind, joint):
    """Refuse readings whose magnitude at rest (the rows ``rest``, from
    :func:`rest_samples`) is far from local gravity, saying which unit they
    look like."""
    if rest.size < 10:
        rest = np.arange(0, accel.shape[0], max(1, accel.shape[0] // GRAVITY_SAMPLES))
    sel = accel[rest]
    first = int(rest[0])
    magnitude = float(np.median(np.sqrt(np.einsum("ij,ij->i", sel, sel))))
    g = float(local_gravity_m_s2)
    if abs(magnitude / g - 1.0) <= GRAVITY_TOLERANCE:
        return
    units = [
        f"{name} (multiply by {1.0 / per_m_s2:.6g} to get m/s^2)"
        for name, per_m_s2 in UNIT_CANDIDATES
        if abs(magnitude / (g * per_m_s2) - 1.0) <= GRAVITY_TOLERANCE
    ]
    guess = f"they look like {' or '.join(units)}" if units else None
    if guess is None:
        if magnitude < GRAVITY_TOLERANCE * g:
            guess = (
                "they look like acceleration with gravity removed (or a sensor reading zero at "
                "rest); the format needs the specific force, which reads gravity at rest"
            )
        elif np.all(accel == np.round(accel)):
            guess = (
                "they are all integers and look like raw A/D counts; convert them to m/s^2 with "
                "the A/D's scale factor and offset"
            )
        else:
            guess = (
                f"they are {plain(round(magnitude / g, 4))} times gravity: an unknown unit or "
                f"scale; the format needs m/s^2"
            )
    raise CampaignFormatError(
        f"{table.fname}: {table.line(first)}, columns 'ax','ay','az': at rest (the {kind} "
        f"test of joint {joint}, joint still) the readings' magnitude is {magnitude:.6g} "
        f"(median of {sel.shape[0]} samples), but sensor.local_gravity_m_s2 is {plain(g)} "
        f"m/s^2 (tolerance {int(100 * GRAVITY_TOLERANCE)} %); {guess}"
    )


def _running_median(values, t, window_s):
    """Running median of ``values`` over ``window_s`` seconds of samples at
    the times ``t`` (s)."""
    step = float(np.median(np.diff(t))) if len(t) > 1 else window_s
    size = max(1, int(round(window_s / step)) | 1)
    return median_filter(values, size=size, mode="nearest")


def check_joint_motion(
    table: Table,
    counts,
    qnames,
    joint,
    *,
    max_other_joint_motion_counts=MAX_OTHER_JOINT_MOTION_COUNTS,
    min_test_joint_motion_counts=MIN_TEST_JOINT_MOTION_COUNTS,
):
    """The joint under test moved; every other joint stayed still.

    ``counts`` is ``table.integer_matrix(qnames)`` (counts, int64).
    """
    t = table.columns["t"]
    for i, name in enumerate(qnames):
        col = counts[:, i]
        lo, hi = (int(v) for v in table.extremes(name))
        farthest = max(hi - int(col[0]), int(col[0]) - lo)
        if i == joint - 1:
            if farthest <= min_test_joint_motion_counts:
                raise CampaignFormatError(
                    f"{table.fname}: {table.column(name)}: joint {joint} is under test but "
                    f"never moved (its readings span {hi - lo} counts, "
                    f"expected more than {min_test_joint_motion_counts})"
                )
            continue
        if farthest <= max_other_joint_motion_counts:
            continue  # the running median cannot stray further than the raw readings
        dev = np.abs(col - col[0])
        lasting = np.abs(_running_median(col, t, HELD_JOINT_MEDIAN_S) - col[0])
        limit = max_other_joint_motion_counts
        raw_limit = HELD_JOINT_RAW_FACTOR * limit
        if lasting.max() > limit:
            row = int(np.argmax(lasting > limit))
            broken = (
                f"its {HELD_JOINT_MEDIAN_S} s running median moved {lasting[row]:.0f} counts "
                f"from its first reading, more than the {limit} counts of lasting motion allowed"
            )
        elif dev.max() > raw_limit:
            row = int(np.argmax(dev > raw_limit))
            broken = (
                f"a reading moved {int(dev[row])} counts from its first reading, more than the "
                f"{raw_limit:g} counts allowed for any one reading ({HELD_JOINT_RAW_FACTOR:g} x "
                f"the {limit} counts of lasting motion)"
            )
        else:
            continue
        raise CampaignFormatError(
            f"{table.at(row, name)}: joint {i + 1} must stay still while joint {joint} is "
            f"tested, but {broken}; a larger tolerance can be given as "
            "max_other_joint_motion_counts"
        )


#: Samples a chunk's median is taken over in :func:`static_change`. Assumption:
#: plenty for a median against a 0.1 m/s^2 threshold.
STATIC_CHANGE_SAMPLES = 50


def static_change(t, accel, chunk_s=0.5):
    """Largest distance (m/s^2) between per-chunk medians of a static test:
    twice the largest distance of a chunk's median from the median of the
    chunk medians, chunks of ``chunk_s`` s (each cut to the shortest's
    sample count and thinned to about STATIC_CHANGE_SAMPLES)."""
    span = t[-1] - t[0]
    nchunk = max(1, int(span / chunk_s))
    edges = np.searchsorted(t, t[0] + np.arange(nchunk + 1) * (span / nchunk))
    starts, lengths = edges[:-1], np.diff(edges)
    starts = starts[lengths > 0]
    if starts.size < 2:
        return 0.0
    k = int(lengths[lengths > 0].min())
    # At most STATIC_CHANGE_SAMPLES evenly spread samples a chunk.
    idx = starts[:, None] + np.arange(0, k, max(1, k // STATIC_CHANGE_SAMPLES))[None, :]
    meds = np.median(accel[idx], axis=1)
    centre = np.median(meds, axis=0)
    return float(2.0 * np.max(np.linalg.norm(meds - centre, axis=1)))


def check_static_change(table: Table, accel, joint, min_static_change_m_s2):
    """In a static test gravity must turn in S: refuse a near-vertical axis."""
    if min_static_change_m_s2 <= 0:
        return
    change = static_change(table.columns["t"], accel)
    if change < min_static_change_m_s2:
        raise CampaignFormatError(
            f"{table.fname}: columns 'ax','ay','az': in this static test of joint {joint} the "
            f"specific force changes by only {change:.3g} m/s^2 (expected more than "
            f"{min_static_change_m_s2} m/s^2): gravity cannot see joint {joint}'s axis, "
            f"which is near vertical; its direction cannot be identified from this test"
        )


def clipped_runs(x, run_length=SATURATION_RUN_LENGTH, extremes=None):
    """(start, stop) rows of the first run of identical samples at the
    column's extreme that looks clipped, or None.

    A run is reported when it is at least ``run_length`` samples long, sits
    at the column's maximum or minimum, has samples on both sides, and both
    neighbouring samples are more than ten typical (median non-zero) sample
    steps away from it: a flat top reached and left steeply, as an A/D or
    amplifier clip looks, rather than the quantized dither of a still sensor
    or a rest at the start or end of a record.

    Parameters
    ----------
    x : ndarray, shape (N,)
        One column of readings (m/s^2).
    run_length : int
        Shortest run reported, samples.
    extremes : (float, float), optional
        ``(x.min(), x.max())`` when the caller has them.
    """
    lo, hi = (x.min(), x.max()) if extremes is None else extremes
    runs = []  # (extreme, start, stop) of the runs long enough, inside the record
    for extreme in (hi, lo):
        at = np.flatnonzero(x == extreme)
        if at.size < run_length:
            continue
        breaks = np.flatnonzero(np.diff(at) != 1)
        starts = at[np.concatenate(([0], breaks + 1))]
        stops = at[np.concatenate((breaks, [at.size - 1]))] + 1
        for s, e in zip(starts.tolist(), stops.tolist()):
            if e - s >= run_length and s > 0 and e < x.size:
                runs.append((extreme, s, e))
    if not runs:
        return None
    steps = np.abs(np.diff(x))
    nz = steps[steps > 0]
    if nz.size == 0:
        return None
    typical = float(np.median(nz))
    for extreme, s, e in runs:
        if min(abs(x[s - 1] - extreme), abs(x[e] - extreme)) > 10.0 * typical:
            return s, e
    return None


def saturation_notes(table: Table, names, run_length=SATURATION_RUN_LENGTH):
    """Warning messages about runs of identical samples at a column's extreme
    value (see :func:`clipped_runs`), one a column (m/s^2) at most."""
    notes = []
    for name in names:
        x = table.columns[name]
        run = clipped_runs(x, run_length, table.extremes(name))
        if run is not None:
            s, e = run
            where = f"rows {s + 1}-{e}" if table.parquet else f"lines {s + 2}-{e + 1}"
            notes.append(
                f"{table.fname}: {where}, column '{name}': {e - s} identical samples at the "
                f"column's extreme {plain(x[s])} m/s^2; the accelerometer may be "
                f"saturated or clipped there"
            )
    return notes


def finite_limit(range_m_s2):
    """(limit, description) of the magnitude check of the triad columns."""
    if range_m_s2 is None:
        return MAX_ABS_VALUE, f"beyond +-{MAX_ABS_VALUE:g} m/s^2, far beyond any accelerometer"
    return (
        float(range_m_s2) * (1.0 + RANGE_MARGIN),
        f"beyond sensor.range_m_s2 = {plain(range_m_s2)} m/s^2, the full scale of the triad "
        f"and its A/D",
    )
