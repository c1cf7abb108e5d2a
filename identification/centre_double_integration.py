"""Centre of rotation by double integration (Canepa et al., method 1, sec. 2.2 and 4).

Steps, on a_hat (specific force minus the static model's gravity + bias,
m/s^2 in S):

1. zero-phase low-pass: Butterworth, ``cutoff_hz`` (the paper used 10-20 Hz,
   sec. 5), applied forwards and backwards;
2. percussion correction, eq. (9-10): channel k gets + d omega^2 |e_k x z|^2
   (omega from the previous iteration: |v| / radius, the paper's eq. 7;
   zero on the first pass);
3. projection on the plane perpendicular to z (basis x_w, y_w of sec. 2.1)
   and rotation into the fixed frame with the encoder angle, eq. (6);
4. trapezoid integration twice from rest, eq. (7-8);
5. least-squares circle fit of the positions; the centre gives the axis.

Refinement, not in the paper (``omega``, given by
:func:`centre_double_integration` from the encoder): the percussion
correction's omega. The paper's, |v| / radius from the integration (eq. 7),
makes the correction a fixed-point iteration through the circle fit, and it
fails when d is not small against the radius: on exact data for a sensor
0.1 m from the axis (d / r = 0.18) it left 7-19 mm of error, or 1.6 m, by
the length of the rest after the move. The smoothed encoder rate needs one
pass and left 1 um there.

Refinement, not in the paper (``rest_zeroing=True``, the default): the
paper integrates from rest at one sample, so a bias change since the static
test (b, constant in S) drifts by |b| T^2 / 2 and a vibration present at
rest (A sin wt) leaves an integration constant of up to A / w, which drifts
by A T / w; at the paper's 100 mm/s^2 and an assumed 9 Hz that is 1.8 mm/s.
Here the integration starts at the rest window before the motion
(:func:`rest_window`), the Hann-weighted mean of the filtered a_hat over
that window is removed (returned as the bias change), and the velocity and
position constants make their Hann-weighted means over the window zero. On
the default simulated campaign, at the triad's true lag (0.5 ms), this took
method 1 from 0.95-3.06 mm to 0.14-1.99 mm. Without a rest of at least
``REST_MIN_S`` before the motion it warns and integrates as the paper.

Refinement, not in the paper (``onset_correction=True``; off by default): a
move that starts with a jump in angular acceleration (eq. 11 does: alpha0 =
theta_s (2 pi f0)^2 / 2 at t0) is sampled without its sub-sample position, so
the trapezoid rule leaves a velocity error of up to |a(t0+)| h / 2 (h the
triad's sample interval) that the second integration turns into drift. The
encoder locates t0 to a fraction of a sample (:func:`motion_onset`: fit of
theta - theta_rest = alpha0 (t - t0)^2 / 2 + c4 (t - t0)^4 to the first
0.1 s of the move) and the samples around t0 are replaced so that the
trapezoid sum over the onset interval equals the exact integral of an
acceleration that is zero before t0 and constant just after
(:func:`onset_corrected`). The fit is refused, and the samples left as they
are, when the encoder does not show such a start. This is done before
the low-pass: the zero-phase filter has unit gain at 0 Hz and commutes with
summation, so its spreading of the jump ahead of t0 smooths the integrated
path without adding drift, provided the integration starts at rest more
than the filter's impulse response (about 3 / cutoff_hz) before t0.

Steps 2-5 are repeated until the centre settles (the paper: no further gain
after two passes, sec. 4; here the percussion term is larger relative to the
motion and more passes are needed, see ``ITERATIONS``).

The fixed frame is S0's plane perpendicular to z, so the sensor origin's
position relative to the centre at angle theta is Rot(theta) rho0, where
rho0 (the in-plane r at q_ref) gives the line's point -r in S0.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.signal import butter, sosfiltfilt

from identification.axis_direction import tangent_basis
from identification.centre_direct import CentreFit, percussion_weights
from identification.joint_motion import SMOOTHING_WINDOW_S

#: Low-pass corner, Hz (Canepa et al., sec. 5: 10 Hz bandwidth chosen from
#: the spectrum, 20 Hz Butterworth in their Fig. 8).
CUTOFF_HZ = 20.0

#: Butterworth order (assumption).
FILTER_ORDER = 4

#: Most percussion-correction passes. Canepa et al. (sec. 4) saw no gain
#: after two; with omega taken from |v| / radius the fixed point is
#: approached geometrically, so passes continue until the centre moves less
#: than TOLERANCE_M (assumption: 1 um, far below the method's accuracy).
ITERATIONS = 200
TOLERANCE_M = 1e-6


def lowpass(t, a, cutoff_hz=CUTOFF_HZ, order=FILTER_ORDER):
    """Zero-phase Butterworth low-pass of ``a`` (N, ...) along time ``t`` (s)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff_hz is None or cutoff_hz >= 0.5 * fs:
        return np.array(a, dtype=float)
    sos = butter(order, cutoff_hz, btype="low", fs=fs, output="sos")
    return sosfiltfilt(sos, a, axis=0)


def rot2(theta):
    """Planar rotations, shape (N, 2, 2), for angles ``theta`` (rad)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def fixed_frame_acceleration(a_s, theta, z):
    """Eq. (6): in-plane acceleration in the fixed frame.

    Parameters
    ----------
    a_s : ndarray, shape (N, 3)
        Acceleration, m/s^2 in S.
    theta : ndarray, shape (N,)
        Joint angle from q_ref, rad (S = Rot(z, theta) applied to S0).
    z : ndarray, shape (3,)
        Unit axis.

    Returns
    -------
    a_w : ndarray, shape (N, 2)
        Components on the S0 basis ``tangent_basis(z)``, m/s^2.
    """
    basis = tangent_basis(z)
    return np.einsum("nij,nj->ni", rot2(theta), a_s @ basis)


def fit_circle(xy):
    """Least-squares circle through points (geometric, from the algebraic fit).

    Parameters
    ----------
    xy : ndarray, shape (N, 2)
        m.

    Returns
    -------
    centre : ndarray, shape (2,)
    radius : float
    cov_centre : ndarray, shape (2, 2)
        From the geometric residuals (m^2), inflated by their correlation
        (:func:`correlation_inflation`).
    residual_std : float
        m.
    """
    x, y = xy[:, 0], xy[:, 1]
    a = np.column_stack([x, y, np.ones_like(x)])
    sol, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    c = 0.5 * sol[:2]
    rad = np.sqrt(sol[2] + c @ c)
    for _ in range(20):
        d = xy - c
        dist = np.linalg.norm(d, axis=1)
        res = dist - rad
        jac = np.column_stack([-d / dist[:, None], -np.ones_like(dist)])
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        c = c + step[:2]
        rad = rad + step[2]
        if np.linalg.norm(step) < 1e-15 * max(1.0, rad):
            break
    d = xy - c
    dist = np.linalg.norm(d, axis=1)
    res = dist - rad
    jac = np.column_stack([-d / dist[:, None], -np.ones_like(dist)])
    sigma2 = float(res @ res) / max(1, len(res) - 3)
    cov = sigma2 * np.linalg.inv(jac.T @ jac) * correlation_inflation(res)
    return c, float(rad), cov[:2, :2], float(np.sqrt(sigma2))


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


def trapezoid_adjoint(t, y):
    """T^T y for T the matrix of ``cumulative_trapezoid(., t, initial=0)``
    along axis 0 (t in s; the result has the units of y times s): (T f)_i = sum_{k=1..i} (t_k - t_(k-1)) (f_(k-1) + f_k) / 2,
    so (T^T y)_n = dt_(n+1) / 2 sum_{i>n} y_i + dt_n / 2 sum_{i>=n} y_i
    (dt_0 = dt_N = 0). ``y`` (N, ...); O(N)."""
    y = np.asarray(y, dtype=float)
    dt = np.diff(np.asarray(t, dtype=float))
    tail = np.cumsum(y[::-1], axis=0)[::-1]  # sum_{i>=n} y_i
    shape = (-1,) + (1,) * (y.ndim - 1)
    out = np.zeros_like(y)
    out[:-1] += (dt / 2.0).reshape(shape) * tail[1:]
    out[1:] += (dt / 2.0).reshape(shape) * tail[1:]
    return out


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


def circle_centre_sensitivity(xy, centre):
    """G_i (N, 2, 2), dimensionless, with d centre = sum_i G_i d xy_i for the
    geometric least-squares circle through ``xy`` (N, 2, m, in the plane
    perpendicular to z) at its solution ``centre`` (2, m)."""
    d = xy - centre
    dist = np.linalg.norm(d, axis=1)
    u = d / dist[:, None]
    jac = np.column_stack([-u, -np.ones_like(dist)])
    m = np.linalg.solve(jac.T @ jac, jac.T)[:2]  # (2, N)
    return -np.einsum("an,nb->nab", m, u)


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


def first_excursion_length(theta, fraction=0.01):
    """Samples from the start through the first excursion and return of ``theta``.

    The excursion is over once the angle, having reached its largest
    departure from ``theta[0]`` for the first time (to 1 %), comes back
    within ``fraction`` of that departure; the whole record when it never
    comes back. For eq. (11) of Canepa et al. that is one cycle.
    """
    dev = np.abs(np.asarray(theta, dtype=float) - theta[0])
    top = dev.max()
    if top == 0:
        return len(dev)
    peak = int(np.argmax(dev >= 0.99 * top))
    back = np.flatnonzero(dev[peak:] <= fraction * top)
    return len(dev) if back.size == 0 else min(len(dev), peak + int(back[0]) + 1)


#: Onset fit (refinement, see the module docstring): samples whose encoder
#: angle departs from rest by more than ONSET_THRESHOLD_RAD (a few counts of
#: a 400 000 count/rev encoder: 15.7 urad/count), during the first
#: ONSET_WINDOW_S after the first such sample, s.
ONSET_THRESHOLD_RAD = 1e-4
ONSET_WINDOW_S = 0.1
#: The fit is refused (no onset) when the angle does not depart monotonically
#: or the fit's rms residual exceeds this fraction of the threshold: the move
#: does not start as c2 tau^2 + c4 tau^4 (for instance a servo that starts
#: smoothly or with a counter-swing). 0.1 x 1e-4 rad = 10 urad, 0.64 count
#: of a 400 000 count/rev encoder, twice the rms of its rounding (0.29 count).
ONSET_FIT_TOLERANCE = 0.1


def motion_onset(
    t,
    theta,
    *,
    rest_angle=None,
    threshold_rad=ONSET_THRESHOLD_RAD,
    window_s=ONSET_WINDOW_S,
    skip_s=0.0,
):
    """Start time of a move that begins with a jump in angular acceleration.

    Least-squares fit (equal angle errors) of
    theta - theta_rest = c2 tau^2 + c4 tau^4, tau = t - t0, to the samples
    whose departure from rest exceeds ``threshold_rad``, from ``skip_s``
    after the first of them over ``window_s``; c2 = alpha0 / 2. The quartic
    term takes up the curvature of eq. (11), alpha0 (1 - cos w tau) / w^2 =
    alpha0 (tau^2 / 2 - w^2 tau^4 / 24 + w^4 tau^6 / 720 - ...): the next
    term is 1.7 urad (0.1 count) at tau = 0.1 s for f0 = 0.5 Hz,
    theta_s = 150 deg (skip_s = 0), and c4 absorbs most of it further out.
    A start with zero acceleration (tau^3 and up) does not fit and is
    refused. Started from the straight line
    sqrt(|theta - theta_rest|) = sqrt(|c2|) (t - t0).

    ``skip_s`` leaves out the start of the departure where the angle is not
    the encoder's own: a smoothed angle (the Savitzky-Golay smoothing of
    :mod:`identification.joint_motion`) rings up to half its window either
    side of a jump in acceleration, so the fit starts a window later.

    Parameters
    ----------
    t : ndarray, shape (N,)
        s.
    theta : ndarray, shape (N,)
        Encoder angle, rad; at rest at the first sample.
    rest_angle : float, optional
        theta_rest, rad; default ``theta[0]``.
    threshold_rad, window_s, skip_s : float
        rad, s, s.

    Returns
    -------
    t0 : float or None
        s; None when fewer than four samples are in the window, the angle
        does not depart monotonically, or the model does not fit (rms
        residual above ``ONSET_FIT_TOLERANCE * threshold_rad``).
    alpha0 : float or None
        Angular acceleration just after t0, 2 c2, rad/s^2.
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    rest = theta[0] if rest_angle is None else float(rest_angle)
    dev = theta - rest
    above = np.flatnonzero(np.abs(dev) > threshold_rad)
    if above.size == 0:
        return None, None
    k1 = int(above[0])
    sel = np.arange(k1, len(t))
    sel = sel[
        (t[sel] >= t[k1] + skip_s)
        & (t[sel] <= t[k1] + skip_s + window_s)
        & (np.abs(dev[sel]) > threshold_rad)
    ]
    if sel.size < 4:
        return None, None
    ts, ys = t[sel], dev[sel]
    # A start from rest with a jump in acceleration departs monotonically.
    if np.any(np.diff(np.sign(ys[0]) * ys) < -ONSET_FIT_TOLERANCE * threshold_rad):
        return None, None
    # Start: sqrt|dev| linear in t (weights sqrt|dev|: equal angle errors).
    root = np.sqrt(np.abs(ys))
    slope, intercept = np.polyfit(ts, root, 1, w=root)
    if slope <= 0:
        return None, None
    t0 = -intercept / slope
    c = np.array([np.sign(ys[0]) * slope * slope, 0.0])  # c2, c4
    powers = np.array([2, 4])
    for _ in range(20):  # Gauss-Newton in (t0, c2, c4)
        tau = ts - t0
        if np.any(tau <= 0):
            return None, None
        basis = tau[:, None] ** powers[None, :]
        res = ys - basis @ c
        dt0 = -(basis / tau[:, None]) @ (powers * c)
        step, *_ = np.linalg.lstsq(np.column_stack([dt0, basis]), res, rcond=None)
        t0 = t0 + step[0]
        c = c + step[1:]
        if abs(step[0]) < 1e-9:
            break
    tau = ts - t0
    fit_rms = float(np.sqrt(np.mean((ys - (tau[:, None] ** powers[None, :]) @ c) ** 2)))
    if not np.isfinite(t0) or t0 >= ts[0] or fit_rms > ONSET_FIT_TOLERANCE * threshold_rad:
        return None, None
    return float(t0), float(2.0 * c[0])


def onset_corrected(t, a, t0):
    """Accelerations whose trapezoid integral is exact across a jump at ``t0``.

    The acceleration is taken as zero before t0 and constant from t0 to
    t_(k+1) (t_(k-1) <= t0 < t_k), at its value a_(k+1): the sample at t_k
    may lie within the onset's uncertainty of t0 and so on either side of
    the jump, and is replaced by a_(k+1). With the samples before k-1 set to
    zero, the trapezoid sum through t_k, h (a'_(k-1) + a'_k / 2), then
    equals the exact a_(k+1) (t_k - t0): a'_(k-1) = a_(k+1) ((t_k - t0) / h - 1 / 2).
    The neglected change of the acceleration over 2 h adds O(h^2 |da/dt|)
    to the velocity.

    Parameters
    ----------
    t : ndarray, shape (N,)
        s, uniform.
    a : ndarray, shape (N, ...)
        Acceleration, m/s^2.
    t0 : float
        Onset, s.

    Returns
    -------
    ndarray, shape (N, ...)
        A copy of ``a`` with samples 0 .. k replaced; ``a`` itself when t0
        is not inside the record or in its last interval.
    """
    k = int(np.searchsorted(t, t0, side="right"))
    if k < 1 or k + 1 >= len(t):
        return a
    h = t[k] - t[k - 1]
    out = np.array(a, dtype=float)
    out[: k - 1] = 0.0
    out[k] = out[k + 1]
    out[k - 1] = out[k + 1] * ((t[k] - t0) / h - 0.5)
    return out


#: Rest re-zeroing (refinement, see the module docstring): the rest before
#: the motion that sets the bias change and the integration constants,
#: REST_WINDOW_S long, ending REST_GUARD_S before the encoder first departs
#: from rest by ONSET_THRESHOLD_RAD (assumptions: 0.8 s holds 7 periods of
#: the slowest vibration the paper's simulation added at the frequencies
#: assumed in systems/triaxial_accelerometer_params.py, 9 Hz, so that its
#: mean over the window is within 2 % of zero; 0.2 s clears the spreading of
#: the motion's start by the zero-phase low-pass, ~3 / CUTOFF_HZ = 0.15 s,
#: and half the encoder smoothing window, 0.05 s).
REST_WINDOW_S = 0.8
REST_GUARD_S = 0.2
#: Shortest rest window that is used, s (assumption: a period of the paper's
#: vibration at 9 Hz); with less, the integration starts from rest as in the
#: paper, with a warning.
REST_MIN_S = 0.1


def rest_window(
    t, theta, *, window_s=REST_WINDOW_S, guard_s=REST_GUARD_S, threshold_rad=ONSET_THRESHOLD_RAD
):
    """Index range [i0, i1) of the rest before the motion.

    Parameters
    ----------
    t : ndarray, shape (N,)
        s.
    theta : ndarray, shape (N,)
        Encoder angle, rad; at rest at the first sample.
    window_s, guard_s, threshold_rad : float
        s, s, rad: the window ends ``guard_s`` before the first sample whose
        angle departs from ``theta[0]`` by more than ``threshold_rad`` and
        is at most ``window_s`` long.

    Returns
    -------
    (i0, i1) : tuple of int
        ``i1 <= i0`` when there is no rest before the motion.
    """
    t = np.asarray(t, dtype=float)
    moving = np.flatnonzero(np.abs(np.asarray(theta, dtype=float) - theta[0]) > threshold_rad)
    if moving.size == 0:
        return 0, 0
    t_end = t[moving[0]] - guard_s
    i1 = int(np.searchsorted(t, t_end, side="right"))
    i0 = int(np.searchsorted(t, t_end - window_s, side="left"))
    return i0, i1


@dataclass
class IntegratedPath:
    """Positions of the sensor origin in the joint frame from double
    integration (paper eq. 6-8), with the circle fitted to them.

    t, theta: (N,) s, rad; velocity, position: (N, 2) m/s, m, in the plane
    perpendicular to z with the basis ``tangent_basis(z)``, zero at the
    first sample (or, re-zeroed at rest, of zero mean over the rest
    window); centre (2,) m and cov_centre (2, 2) m^2 of the circle, radius
    m, residual_std m; iterations: percussion-correction passes;
    bias_change (3,) m/s^2 in S, the mean of a_hat over the rest window
    that was removed (None when not re-zeroed); rest: the rest window's
    index range within t.
    """

    t: np.ndarray
    theta: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    centre: np.ndarray
    cov_centre: np.ndarray
    radius: float
    residual_std: float
    iterations: int
    bias_change: np.ndarray | None = None
    rest: tuple = (0, 0)


def double_integration_path(
    t,
    a_hat,
    theta,
    z,
    *,
    percussion_offset_m,
    cutoff_hz=CUTOFF_HZ,
    order=FILTER_ORDER,
    iterations=ITERATIONS,
    tolerance_m=TOLERANCE_M,
    first_excursion=True,
    start=0,
    stop=None,
    onset_correction=False,
    onset_threshold_rad=ONSET_THRESHOLD_RAD,
    onset_window_s=ONSET_WINDOW_S,
    onset_skip_s=0.0,
    rest_zeroing=True,
    rest_window_s=REST_WINDOW_S,
    rest_guard_s=REST_GUARD_S,
    noise_covariance=True,
    omega=None,
) -> IntegratedPath:
    """The integration of paper method 1: zero-phase low-pass, the percussion
    correction d |e_k x z|^2 w^2 (eq. 9-10, iterated with w from the
    integrated speed and the circle radius), rotation into the fixed frame
    with the encoder angle (eq. 6), two trapezoid integrations from rest
    (eq. 7-8) and a circle fit; optionally the rest re-zeroing and the onset
    correction of the module docstring (not in the paper). Arguments as in
    :func:`fit_centre_double_integration`."""
    z = np.asarray(z, dtype=float) / np.linalg.norm(z)
    stop = len(t) if stop is None else stop
    rest = (0, 0)
    if rest_zeroing:
        rest = rest_window(
            t[:stop],
            theta[:stop],
            window_s=rest_window_s,
            guard_s=rest_guard_s,
            threshold_rad=onset_threshold_rad,
        )
        if rest[1] - rest[0] < 2 or t[rest[1] - 1] - t[rest[0]] < REST_MIN_S:
            warnings.warn(
                f"double integration: only {max(0.0, t[max(rest[1] - 1, 0)] - t[rest[0]]):.3f} s of rest "
                f"before the motion (needs {REST_MIN_S} s, ending {rest_guard_s} s before the encoder "
                f"moves); integrating from rest at the first sample without re-zeroing",
                RuntimeWarning,
                stacklevel=3,
            )
            rest_zeroing = False
            rest = (0, 0)
        else:
            start = min(start, rest[0])
    if first_excursion:
        stop = start + first_excursion_length(theta[start:stop])
    a_in = np.asarray(a_hat, dtype=float)
    if onset_correction:
        t0, _ = motion_onset(
            t[start:stop],
            theta[start:stop],
            threshold_rad=onset_threshold_rad,
            window_s=onset_window_s,
            skip_s=onset_skip_s,
        )
        if t0 is not None and t0 > t[start]:
            a_in = np.array(a_in)
            a_in[start:stop] = onset_corrected(t[start:stop], a_in[start:stop], t0)
    af = lowpass(t, a_in, cutoff_hz, order)[start:stop]
    tt, th = t[start:stop], theta[start:stop]
    bias = None
    at_rest = slice(rest[0] - start, rest[1] - start)
    if rest_zeroing:
        # Hann-weighted means: a vibration's leakage into the mean of a
        # window of n periods falls as 1 / n^3 instead of 1 / n.
        weights = np.hanning(rest[1] - rest[0] + 2)[1:-1]
        weights = weights / weights.sum()
        bias = weights @ af[at_rest]
        af = af - bias
    q = percussion_weights(z)
    if omega is not None:
        # Refinement: the encoder's rate, no fixed-point iteration.
        omega2 = np.asarray(omega, dtype=float)[start:stop] ** 2
        iterations = 1
    else:
        omega2 = np.zeros(len(tt))
    centre = None
    done = 0
    for done in range(1, max(1, iterations) + 1):
        a_corr = af + percussion_offset_m * omega2[:, None] * q[None, :]
        a_w = fixed_frame_acceleration(a_corr, th, z)
        v = cumulative_trapezoid(a_w, tt, axis=0, initial=0.0)
        if rest_zeroing:
            v -= weights @ v[at_rest]
        x = cumulative_trapezoid(v, tt, axis=0, initial=0.0)
        if rest_zeroing:
            x -= weights @ x[at_rest]
        previous = centre
        centre, radius, cov_c, res_std = fit_circle(x)
        if omega is None:
            omega2 = np.sum(v * v, axis=1) / radius**2
        if previous is not None and np.linalg.norm(centre - previous) < tolerance_m:
            break
    if noise_covariance:
        # White noise of the triad, propagated through the (linear) filter,
        # re-zeroing, rotation and integrations and the circle fit's
        # linearisation; the percussion term's dependence on the noise is of
        # second order. The residual covariance covers the misfit the noise
        # does not explain (drift from other errors); the larger is kept.
        n = len(tt)
        w_full = np.zeros(n)
        if rest_zeroing:
            w_full[at_rest] = weights
        # x = P T P T a_w: integrate, re-zero, integrate, re-zero, with
        # P = I - 1 w^T (the weighted rest mean subtracted from every row).
        # Sensitivity to a_w: (P T P T)^T applied to the circle's G_i.
        sens = circle_centre_sensitivity(x, centre)
        for _ in range(2):
            sens = sens - np.multiply.outer(w_full, sens.sum(axis=0))
            sens = trapezoid_adjoint(tt, sens)
        sigma = white_noise_std(a_in[start:stop])
        cov_noise = white_noise_covariance(
            sens,
            tt,
            th,
            z,
            sigma,
            cutoff_hz=cutoff_hz,
            order=order,
            rest_weights=w_full if rest_zeroing else None,
        )
        if np.trace(cov_noise) > np.trace(cov_c):
            cov_c = cov_noise
    return IntegratedPath(
        tt, th, v, x, centre, cov_c, float(radius), float(res_std), done, bias, (rest[0], rest[1])
    )


def fit_centre_double_integration(
    t,
    a_hat,
    theta,
    z,
    *,
    percussion_offset_m,
    cutoff_hz=CUTOFF_HZ,
    order=FILTER_ORDER,
    iterations=ITERATIONS,
    tolerance_m=TOLERANCE_M,
    first_excursion=True,
    start=0,
    stop=None,
    onset_correction=False,
    onset_threshold_rad=ONSET_THRESHOLD_RAD,
    onset_window_s=ONSET_WINDOW_S,
    onset_skip_s=0.0,
    rest_zeroing=True,
    rest_window_s=REST_WINDOW_S,
    rest_guard_s=REST_GUARD_S,
    noise_covariance=True,
    omega=None,
):
    """Paper method 1: double integration and circle fit.

    Parameters
    ----------
    t : ndarray, shape (N,)
        s, uniform.
    a_hat : ndarray, shape (N, 3)
        Specific force minus gravity + bias, m/s^2 in S.
    theta : ndarray, shape (N,)
        Encoder angle from q_ref, rad.
    z : ndarray, shape (3,)
        Unit axis in S0.
    percussion_offset_m : float
        d, m.
    cutoff_hz, order : float, int
        Low-pass corner (Hz) and Butterworth order; ``cutoff_hz=None``
        disables the filter.
    iterations : int
        Most percussion-correction passes.
    tolerance_m : float
        Stop when the centre moves less than this between passes, m.
    first_excursion : bool
        Integrate only through the motion's first excursion and return
        (:func:`first_excursion_length`; one cycle of eq. 11, the trajectory
        of the paper's Fig. 9): drift grows with the square of the time
        integrated.
    start, stop : int
        Integration range; the arm must be at rest at ``start``. With
        ``rest_zeroing`` the integration starts at the rest window if that
        is earlier, and the record must be at rest at its first sample.
    rest_zeroing : bool
        Refinement, not in the paper (module docstring): remove the mean of
        ``a_hat`` over the rest before the motion (the bias change since the
        static test) and set the integration constants so that velocity and
        position average zero there. Default on; ``False`` integrates from
        rest at ``start`` exactly as the paper.
    rest_window_s, rest_guard_s : float
        :func:`rest_window` options, s.
    omega : ndarray, shape (N,), optional
        Encoder rate, rad/s. Given: the percussion correction uses it, in
        one pass (refinement, module docstring). ``None``: the paper's
        omega = |v| / radius from the integration, iterated.
    noise_covariance : bool
        Propagate the triad's white noise (std from :func:`white_noise_std`
        of ``a_hat``) to the centre; the point's covariance is the larger
        (in trace) of that and the circle fit's residual covariance
        (inflated by :func:`correlation_inflation`). ``False``: the residual
        covariance only (cheaper, e.g. inside a lag search).
    onset_correction : bool
        Refinement, not in the paper (module docstring): locate the move's
        start from the encoder (:func:`motion_onset`) and make the trapezoid
        integral exact across a jump in acceleration there
        (:func:`onset_corrected`). The triad's samples must be on the
        encoder's time base (any lag removed) for t0 to apply to them.
    onset_threshold_rad, onset_window_s, onset_skip_s : float
        :func:`motion_onset` options (``threshold_rad``, ``window_s``,
        ``skip_s``), rad, s, s.

    Returns
    -------
    CentreFit
        ``residual_std`` in m (circle fit).
    """
    z = np.asarray(z, dtype=float) / np.linalg.norm(z)
    path = double_integration_path(
        t,
        a_hat,
        theta,
        z,
        percussion_offset_m=percussion_offset_m,
        cutoff_hz=cutoff_hz,
        order=order,
        iterations=iterations,
        tolerance_m=tolerance_m,
        first_excursion=first_excursion,
        start=start,
        stop=stop,
        onset_correction=onset_correction,
        onset_threshold_rad=onset_threshold_rad,
        onset_window_s=onset_window_s,
        onset_skip_s=onset_skip_s,
        rest_zeroing=rest_zeroing,
        rest_window_s=rest_window_s,
        rest_guard_s=rest_guard_s,
        noise_covariance=noise_covariance,
        omega=omega,
    )
    tt, th, centre, cov_c, res_std, done = (
        path.t,
        path.theta,
        path.centre,
        path.cov_centre,
        path.residual_std,
        path.iterations,
    )
    basis = tangent_basis(z)
    # Sensor origin relative to the centre at angle th[0]: -centre (x[0] = 0).
    rho0 = rot2(np.array([-th[0]]))[0] @ (-centre)
    r = basis @ rho0
    rmat = basis @ rot2(np.array([-th[0]]))[0]
    cov_r = rmat @ cov_c @ rmat.T
    return CentreFit(
        point=-r,
        cov_point=cov_r,
        point_std_m=float(np.sqrt(np.trace(cov_r))),
        offset=r,
        percussion_offset_m=float(percussion_offset_m),
        percussion_offset_std_m=None,
        bias_change=path.bias_change,
        residual_std=res_std,
        n_samples=len(tt),
        method="double-integration",
        iterations=done,
    )


def centre_double_integration(data, z, *, percussion_offset_m, **options):
    """:func:`fit_centre_double_integration` on a prepared dynamic test.

    Parameters
    ----------
    data : DynamicData
        Integration runs over ``[data.start, data.stop)`` (rest to rest).
    z : ndarray, shape (3,)
        Unit axis in S0.
    percussion_offset_m : float
        d, m.
    **options
        ``cutoff_hz``, ``order``, ``iterations``, ``tolerance_m``,
        ``first_excursion``, ``rest_zeroing``, ``rest_window_s``,
        ``rest_guard_s``, ``noise_covariance``, ``onset_correction``,
        ``onset_threshold_rad``, ``onset_window_s``, ``omega`` (default
        here ``data.omega``, the smoothed encoder rate; ``None`` for the
        paper's iterated |v| / radius), ``onset_skip_s`` (default here
        ``SMOOTHING_WINDOW_S`` of :mod:`identification.joint_motion`, 0.1 s:
        ``data.theta`` is the smoothed encoder angle, see
        :func:`motion_onset`).
    """
    options.setdefault("onset_skip_s", SMOOTHING_WINDOW_S)
    options.setdefault("omega", data.omega)
    return fit_centre_double_integration(
        data.t,
        data.a_hat,
        data.theta,
        z,
        percussion_offset_m=percussion_offset_m,
        start=data.start,
        stop=data.stop,
        **options,
    )
