"""Still-window means of quantised triad readings, by maximum likelihood.

The triad's A/D converter rounds each reading to a code: its value is
c0 + k lsb. With a noise of standard deviation sigma before the converter
that is a fraction of the lsb, the plain mean of a still window's samples is
off the true reading by a periodic function of where the reading falls
between two codes; its first harmonic has the amplitude

    (lsb / pi) exp(-2 pi^2 sigma^2 / lsb^2),

0.18 mm/s^2 for a 16-bit converter over +-50 m/s^2 (lsb 1.53 mm/s^2)
dithered by 0.34 mm/s^2 of noise, ten times a 1 s window's white-noise
error. Between static windows the reading falls elsewhere between codes, so
the errors look like noise; but a reading that changes little over a test
(an axis nearly along the joint's line) keeps its error from window to
window, and the fit reads that as a tilt of the line.

:func:`dequantized_window_means` takes each window's value as the maximum of
its samples' likelihood instead: sample i falls in code k with probability
Phi((x_k + lsb/2 - y) / sigma) - Phi((x_k - lsb/2 - y) / sigma), x_k the
code's value, y the window's true reading (one per window), sigma the noise
(one per test and axis, estimated with them). That estimate has no periodic
error, and its variance is the inverse of its Fisher information.

Units: m/s^2 (any channel unit works alike).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

#: Readings count as quantised when, within every window, they sit within
#: this fraction of an lsb of a lattice of spacing lsb (assumption: values
#: written with six decimals of m/s^2 are off their code by 0.03 % of a 16-bit
#: lsb over +-50 m/s^2).
LATTICE_TOLERANCE = 0.05

#: Above this noise (in lsb) the plain mean is used: its periodic error is
#: below exp(-2 pi^2 1.5^2) ~ 1e-19 lsb.
PLAIN_MEAN_ABOVE_LSB = 1.5

#: Below this noise (in lsb) the samples hardly leave one code and the
#: likelihood is flat within it: the plain mean is used, its variance
#: counting the periodic error's (assumption: where the likelihood's
#: information falls off, sigma ~ lsb / 8).
LEAST_DITHER_LSB = 0.125

#: Fisher-scoring steps per window and golden-section steps for sigma.
_SCORING_STEPS = 8
_SIGMA_STEPS = 30


def reading_lsb(windows) -> float | None:
    """The code spacing of one channel's readings (same unit), or None when
    they are not on a lattice.

    Parameters
    ----------
    windows : list of ndarray (n_w,)
        One channel's samples, window by window.
    """
    diffs = []
    for v in windows:
        u = np.unique(np.asarray(v, dtype=float))
        if u.size > 1:
            diffs.append(np.diff(u))
    if not diffs:
        return None
    lsb = _neighbour_spacing(np.concatenate(diffs))
    if not lsb > 0:
        return None
    return lsb if all(_on_lattice(v, lsb) for v in windows) else None


def _on_lattice(values, lsb):
    """Whether ``values`` sit within LATTICE_TOLERANCE of a lattice of
    spacing ``lsb`` through their smallest."""
    k = (np.asarray(values, dtype=float) - np.min(values)) / lsb
    return bool(np.max(np.abs(k - np.round(k))) <= LATTICE_TOLERANCE)


def _neighbour_spacing(diffs):
    """The code spacing from differences between neighbouring distinct
    values: the median of those within 1.5 of the smallest (one code)."""
    return float(np.median(diffs[diffs < 1.5 * diffs.min()]))


def _refined_lsb(values, lsb):
    """The code spacing ``lsb`` refined over the span of ``values`` (sorted
    distinct values, as np.unique gives them): the
    neighbours' differences of values written with a few decimals are off
    by their rounding (1e-6 of 1.5e-3 m/s^2, 0.07 %), which adds up to half
    a code over a few hundred codes. Least squares of the values on their
    code numbers, over spans growing tenfold while the spacing's error
    keeps every code number exact."""
    v = values - values[0]
    span = 100.0
    while True:
        near = v[v <= span * lsb]
        k = np.round(near / lsb)
        if k.max() > 0:
            lsb = float(k @ near / (k @ k))
        if near.size == v.size:
            return lsb
        span *= 10.0


def quantisation_std(values) -> float:
    """Standard deviation (the values' unit) of the rounding error of
    readings ``values`` (N,) on a lattice of code spacing lsb: lsb /
    sqrt(12), the floor of their noise once the reading moves across codes;
    0 when they are not on a lattice (within LATTICE_TOLERANCE of the code
    spacing refined over their whole span, as :func:`reading_lsb` checks
    window by window)."""
    values = np.asarray(values, dtype=float)
    u = np.unique(values)
    if u.size < 2:
        return 0.0
    lsb = _refined_lsb(u, _neighbour_spacing(np.diff(u)))
    return lsb / np.sqrt(12.0) if _on_lattice(values, lsb) else 0.0


def _code_table(windows, lsb):
    """(counts (W, K), code values (W, K)) of each window's codes, K the
    widest span of codes in a window."""
    base = [float(np.min(v)) for v in windows]
    codes = [np.round((np.asarray(v, float) - b) / lsb).astype(int) for v, b in zip(windows, base)]
    width = max(int(c.max()) for c in codes) + 1
    counts = np.zeros((len(windows), width))
    for w, c in enumerate(codes):
        counts[w] = np.bincount(c, minlength=width)
    values = np.asarray(base)[:, None] + lsb * np.arange(width)[None, :]
    return counts, values


def _probabilities(y, sigma, values, lsb):
    """Per window and code: probability, and its derivative in y."""
    hi = (values + 0.5 * lsb - y[:, None]) / sigma
    lo = (values - 0.5 * lsb - y[:, None]) / sigma
    p = ndtr(hi) - ndtr(lo)
    dens = (np.exp(-0.5 * hi * hi) - np.exp(-0.5 * lo * lo)) / np.sqrt(2.0 * np.pi)
    return np.maximum(p, 1e-300), -dens / sigma


def _fit_means(counts, values, lsb, sigma, y0):
    """Maximum-likelihood y per window for one sigma: (y, log-likelihood,
    Fisher information per window)."""
    n = counts.sum(axis=1)
    y = y0.copy()
    for _ in range(_SCORING_STEPS):
        p, dp = _probabilities(y, sigma, values, lsb)
        score = np.sum(counts * dp / p, axis=1)
        info = n * np.sum(dp * dp / p, axis=1)
        step = score / np.maximum(info, 1e-300)
        y = y + np.clip(step, -0.5 * lsb, 0.5 * lsb)
    p, dp = _probabilities(y, sigma, values, lsb)
    info = n * np.sum(dp * dp / p, axis=1)
    return y, float(np.sum(counts * np.log(p))), info


def _periodic_error_variance(sigma, lsb):
    """Mean square of the plain mean's periodic error over where the reading
    falls between codes (harmonics 1-3)."""
    m = np.arange(1, 4)
    amp = lsb / (np.pi * m) * np.exp(-2.0 * np.pi**2 * m**2 * sigma**2 / lsb**2)
    return float(np.sum(0.5 * amp**2))


def dequantized_window_means(windows):
    """Each window's reading and its variance, from quantised samples.

    Parameters
    ----------
    windows : list of ndarray (n_w,)
        One channel's samples (m/s^2), window by window, all from one test
        (one noise level).

    Returns
    -------
    means : ndarray (W,)
        m/s^2: the maximum-likelihood reading of each window; the plain mean
        when the samples are not on a lattice or the noise is well above or
        below an lsb.
    variances : ndarray (W,)
        (m/s^2)^2: the inverse Fisher information of each mean (the plain
        mean's: its samples' variance / n, plus its periodic error's mean
        square when the samples are quantised).
    """
    plain = np.array([np.mean(v) for v in windows])
    var = np.array([np.var(v, ddof=1) / len(v) if len(v) > 1 else np.inf for v in windows])
    lsb = reading_lsb(windows)
    if lsb is None:
        return plain, var
    spread = float(np.sqrt(np.mean([np.var(v) for v in windows])))
    counts, values = _code_table(windows, lsb)

    def profile(log_sigma):
        return _fit_means(counts, values, lsb, np.exp(log_sigma), plain)

    # Golden section on log sigma over (lsb / 20, twice the samples' spread).
    a, b = np.log(lsb / 20.0), np.log(max(2.0 * spread, lsb / 10.0))
    ratio = 0.5 * (np.sqrt(5.0) - 1.0)
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = profile(c)[1], profile(d)[1]
    for _ in range(_SIGMA_STEPS):
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = profile(c)[1]
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = profile(d)[1]
    sigma = float(np.exp(0.5 * (a + b)))
    if sigma > PLAIN_MEAN_ABOVE_LSB * lsb:
        return plain, var
    if sigma < LEAST_DITHER_LSB * lsb:
        return plain, var + _periodic_error_variance(sigma, lsb)
    y, _, info = profile(np.log(sigma))
    return y, 1.0 / np.maximum(info, 1e-300)
