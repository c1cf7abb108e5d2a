"""Filters and noise estimates shared by the centre-of-rotation methods.

The zero-phase low-pass of Canepa et al. (sec. 5), the adjoint of the
trapezoid integration, the white-noise level of a sampled signal and its
propagation through a fit that is linear in the fixed-frame accelerations,
and the inflation of a residual covariance for correlated residuals.

Units: t in s, accelerations in m/s^2 in S (the sensor frame), angles in rad.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from triadcal.identification.motion.fixed_frame import rot2
from triadcal.identification.static.axis_direction import tangent_basis

#: Low-pass corner, Hz (Canepa et al., sec. 5: 10 Hz bandwidth chosen from
#: the spectrum, 20 Hz Butterworth in their Fig. 8).
CUTOFF_HZ = 20.0

#: Butterworth order (assumption).
FILTER_ORDER = 4


def lowpass(t, a, cutoff_hz=CUTOFF_HZ, order=FILTER_ORDER):
    """Zero-phase Butterworth low-pass of ``a`` (N, ...) along time ``t`` (s)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff_hz is None or cutoff_hz >= 0.5 * fs:
        return np.array(a, dtype=float)
    sos = butter(order, cutoff_hz, btype="low", fs=fs, output="sos")
    return sosfiltfilt(sos, a, axis=0)


def trapezoid_adjoint(t, y):
    """T^T y for T the matrix of ``cumulative_trapezoid(., t, initial=0)``
    along axis 0 (t in s; the result has the units of y times s):
    (T f)_i = sum_{k=1..i} (t_k - t_(k-1)) (f_(k-1) + f_k) / 2, so
    (T^T y)_n = dt_(n+1) / 2 sum_{i>n} y_i + dt_n / 2 sum_{i>=n} y_i
    (dt_0 = dt_N = 0). ``y`` (N, ...); O(N)."""
    y = np.asarray(y, dtype=float)
    dt = np.diff(np.asarray(t, dtype=float))
    tail = np.cumsum(y[::-1], axis=0)[::-1]  # sum_{i>=n} y_i
    shape = (-1,) + (1,) * (y.ndim - 1)
    out = np.zeros_like(y)
    out[:-1] += (dt / 2.0).reshape(shape) * tail[1:]
    out[1:] += (dt / 2.0).reshape(shape) * tail[1:]
    return out


def white_noise_std(a):
    """Per-axis standard deviation (k,) of the white noise in samples ``a``
    (N, k), in the units of ``a`` (m/s^2 for the triad's readings in S):
    1.4826 MAD(second differences) / sqrt(6). The second difference of a
    white sequence has variance 6 sigma^2; a motion sampled well above its
    bandwidth leaves it almost nothing, and the median ignores the few
    samples where it does (a jump in acceleration)."""
    d2 = np.diff(np.asarray(a, dtype=float), n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return 1.4826 * mad / np.sqrt(6.0)


def correlation_inflation(residuals):
    """N / N_eff for residuals in sample order, with lag-1 autocorrelation rho:
    N_eff = N (1 - rho) / (1 + rho) (first-order autoregressive residuals),
    at least 1 and at most N. Double integration leaves drift, not white
    noise, in the circle's residuals: their samples are not independent."""
    res = np.asarray(residuals, dtype=float)
    n = len(res)
    if n < 3:
        return 1.0
    centred = res - res.mean()
    denom = float(centred @ centred)
    if denom == 0.0:
        return 1.0
    rho = float(centred[1:] @ centred[:-1]) / denom
    rho = min(max(rho, 0.0), 1.0 - 1.0 / n)
    return float(min(n, (1.0 + rho) / (1.0 - rho)))


def white_noise_covariance(
    sensitivity_fixed,
    t,
    th,
    z,
    sigma,
    *,
    cutoff_hz=CUTOFF_HZ,
    order=FILTER_ORDER,
    rest_weights=None,
):
    """Covariance (2, 2) of a result y = sum_i H_i a_w,i that is linear in
    the fixed-frame accelerations a_w,i = Rot(th_i) B^T (F a)_i (B =
    ``tangent_basis(z)``; F the zero-phase :func:`lowpass`, followed, with
    ``rest_weights`` w, by the removal of the w-weighted mean), when a
    (N, 3) in S carries independent white noise of std ``sigma`` per axis.

    dy/da_n = sum_i F_in H_i Rot(th_i) B^T, i.e. F^T applied to the
    sensitivities; a forward-backward filter is its own transpose but for
    its edges, which lie in the rest here.

    Parameters
    ----------
    sensitivity_fixed : ndarray, shape (N, 2, 2)
        H_i, (units of y) per (m/s^2).
    t, th : ndarray, shape (N,)
        s, rad.
    z : ndarray, shape (3,)
    sigma : ndarray, shape (3,)
        m/s^2.
    cutoff_hz, order : float, int
        As in :func:`lowpass`.
    rest_weights : ndarray, shape (N,), optional
        w, zero outside the rest window, summing to 1.
    """
    q = np.einsum("nab,nbc,dc->nad", sensitivity_fixed, rot2(th), tangent_basis(z))  # (N, 2, 3)
    n = len(q)
    flat = q.reshape(n, 6)
    s = lowpass(t, flat, cutoff_hz, order)
    if rest_weights is not None:
        s = s - np.outer(
            lowpass(t, np.asarray(rest_weights, dtype=float), cutoff_hz, order), flat.sum(axis=0)
        )
    s = s.reshape(n, 2, 3)
    return np.einsum("nad,nbd,d->ab", s, s, np.asarray(sigma, dtype=float) ** 2)
