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
fails when d is not small against the radius (the fixed point is then not
the true centre, and on a long rest after the move the iteration runs
away). The smoothed encoder rate needs one pass.

Refinement, not in the paper (``rest_zeroing=True``, the default): the
paper integrates from rest at one sample, so a bias change since the static
test (b, constant in S) drifts by |b| T^2 / 2 and a vibration present at
rest (A sin wt) leaves an integration constant of up to A / w, which drifts
by A T / w; at the paper's 100 mm/s^2 and an assumed 9 Hz that is 1.8 mm/s.
Here the integration starts at the rest window before the motion
(:func:`rest_window`), the Hann-weighted mean of the filtered a_hat over
that window is removed (returned as the bias change), and the velocity and
position constants make their Hann-weighted means over the window zero.
Without a rest of at least ``REST_MIN_S`` before the motion it warns and
integrates as the paper.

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

from triadcal.identification.motion.fixed_frame import fixed_frame_acceleration, rot2
from triadcal.identification.motion.signal import (
    CUTOFF_HZ,
    FILTER_ORDER,
    correlation_inflation,
    lowpass,
    trapezoid_adjoint,
    white_noise_covariance,
    white_noise_std,
)
from triadcal.identification.per_joint.centre_fit import CentreFit, percussion_weights
from triadcal.identification.static.axis_direction import tangent_basis

#: Most percussion-correction passes. Canepa et al. (sec. 4) saw no gain
#: after two; with omega taken from |v| / radius the fixed point is
#: approached geometrically, so passes continue until the centre moves less
#: than TOLERANCE_M (assumption: 1 um, far below the method's accuracy).
ITERATIONS = 200
TOLERANCE_M = 1e-6

#: The arm is taken to move once the encoder angle departs from its first
#: sample by more than this, rad (assumption: a few counts of a 400 000
#: count/rev encoder, 15.7 urad/count).
MOTION_THRESHOLD_RAD = 1e-4

#: Rest re-zeroing (refinement, see the module docstring): the rest before
#: the motion that sets the bias change and the integration constants,
#: REST_WINDOW_S long, ending REST_GUARD_S before the encoder first departs
#: from rest by MOTION_THRESHOLD_RAD (assumptions: 0.8 s holds 7 periods of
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


@dataclass(frozen=True)
class DoubleIntegrationOptions:
    """Options of method 1 (:func:`fit_centre_double_integration`).

    Attributes
    ----------
    cutoff_hz : float or None
        Low-pass corner, Hz; ``None`` disables the filter.
    order : int
        Butterworth order.
    iterations : int
        Most percussion-correction passes (one when the encoder rate is given).
    tolerance_m : float
        Stop when the centre moves less than this between passes, m.
    rest_zeroing : bool
        Refinement, not in the paper (module docstring): remove the mean of
        ``a_hat`` over the rest before the motion (the bias change since the
        static test) and set the integration constants so that velocity and
        position average zero there. ``False`` integrates from rest at
        ``start`` exactly as the paper.
    rest_window_s, rest_guard_s : float
        :func:`rest_window` options, s.
    motion_threshold_rad : float
        Departure from the first angle that marks the motion's start, rad.
    noise_covariance : bool
        Propagate the triad's white noise (std from
        :func:`~triadcal.identification.motion.signal.white_noise_std` of ``a_hat``) to the
        centre; the point's covariance is the larger (in trace) of that and
        the circle fit's residual covariance (inflated by
        :func:`~triadcal.identification.motion.signal.correlation_inflation`). ``False``: the
        residual covariance only (cheaper, e.g. inside a lag search).
    """

    cutoff_hz: float | None = CUTOFF_HZ
    order: int = FILTER_ORDER
    iterations: int = ITERATIONS
    tolerance_m: float = TOLERANCE_M
    rest_zeroing: bool = True
    rest_window_s: float = REST_WINDOW_S
    rest_guard_s: float = REST_GUARD_S
    motion_threshold_rad: float = MOTION_THRESHOLD_RAD
    noise_covariance: bool = True


def fit_circle(xy):
    """Least-squares circle through points (geometric, from the algebraic fit).

    The geometric fit is Gauss-Newton from the algebraic (Kasa) fit, a
    hand-written loop rather than ``scipy.optimize.least_squares``: each
    step solves J step = -r by linear least squares, so the loop settles
    where the gradient J^T r vanishes (to rounding), whereas
    least_squares accepts a step only when the computed sum of squares
    falls. The positions from double integration miss the circle by
    0.1-6 mm (drift) over ~10^3 points, and their sum of squares is flat
    to rounding over a few 1e-10 m about the minimum, so least_squares stops
    anywhere in that region whatever its tolerances: on the behaviour
    fingerprint's campaigns (benchmarks/fingerprint.py) it gave centres up
    to 3.8e-10 m from this loop's ("lm", "trf" and "dogbox", xtol = ftol =
    gtol = machine epsilon, analytic Jacobian), and through the lag search
    of the double-integration method calibration numbers up to 6.1e-6 m
    away, against the fingerprint's 1e-12.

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


def rest_window(
    t, theta, *, window_s=REST_WINDOW_S, guard_s=REST_GUARD_S, threshold_rad=MOTION_THRESHOLD_RAD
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


def _rest_before_motion(t, theta, stop, options):
    """The rest window (i0, i1) used for re-zeroing, or None (with a warning
    when there is too little rest) when the integration starts as the paper's."""
    if not options.rest_zeroing:
        return None
    rest = rest_window(
        t[:stop],
        theta[:stop],
        window_s=options.rest_window_s,
        guard_s=options.rest_guard_s,
        threshold_rad=options.motion_threshold_rad,
    )
    if rest[1] - rest[0] < 2 or t[rest[1] - 1] - t[rest[0]] < REST_MIN_S:
        found = max(0.0, t[max(rest[1] - 1, 0)] - t[rest[0]])
        warnings.warn(
            f"double integration: only {found:.3f} s of rest before the motion (needs "
            f"{REST_MIN_S} s, ending {options.rest_guard_s} s before the encoder moves); "
            f"integrating from rest at the first sample without re-zeroing",
            RuntimeWarning,
            stacklevel=4,
        )
        return None
    return rest


def _integrate_and_fit(tt, th, af, z, percussion_offset_m, omega2, weights, at_rest, options):
    """Steps 2-5 of the module docstring, iterated; ``omega2`` (N,) rad^2/s^2
    is the encoder's squared rate, or None for the paper's |v| / radius.
    Returns velocity, position, centre, radius, cov_centre, residual_std and
    the passes made."""
    q = percussion_weights(z)
    iterations = 1 if omega2 is not None else options.iterations
    w2 = np.zeros(len(tt)) if omega2 is None else omega2
    centre = None
    done = 0
    while done < max(1, iterations):
        done += 1
        a_corr = af + percussion_offset_m * w2[:, None] * q[None, :]
        a_w = fixed_frame_acceleration(a_corr, th, z)
        v = cumulative_trapezoid(a_w, tt, axis=0, initial=0.0)
        if weights is not None:
            v -= weights @ v[at_rest]
        x = cumulative_trapezoid(v, tt, axis=0, initial=0.0)
        if weights is not None:
            x -= weights @ x[at_rest]
        previous = centre
        centre, radius, cov_c, res_std = fit_circle(x)
        if omega2 is None:
            w2 = np.sum(v * v, axis=1) / radius**2
        if previous is not None and np.linalg.norm(centre - previous) < options.tolerance_m:
            break
    return v, x, centre, radius, cov_c, res_std, done


def _noise_covariance_of_centre(tt, th, z, x, centre, a_raw, w_full, options):
    """The triad's white noise (estimated from ``a_raw`` (N, 3), m/s^2)
    propagated through the (linear) filter, re-zeroing with rest weights
    ``w_full`` (N,) or None, rotation, integrations and the circle fit's
    linearisation, m^2 (2, 2). The percussion term's dependence on the
    noise is of second order."""
    # x = P T P T a_w: integrate, re-zero, integrate, re-zero, with
    # P = I - 1 w^T (the weighted rest mean subtracted from every row).
    # Sensitivity to a_w: (P T P T)^T applied to the circle's G_i.
    w = np.zeros(len(tt)) if w_full is None else w_full
    sens = circle_centre_sensitivity(x, centre)
    for _ in range(2):
        sens = sens - np.multiply.outer(w, sens.sum(axis=0))
        sens = trapezoid_adjoint(tt, sens)
    return white_noise_covariance(
        sens,
        tt,
        th,
        z,
        white_noise_std(a_raw),
        cutoff_hz=options.cutoff_hz,
        order=options.order,
        rest_weights=w_full,
    )


def double_integration_path(
    t,
    a_hat,
    theta,
    z,
    *,
    percussion_offset_m,
    omega=None,
    start=0,
    stop=None,
    options=DoubleIntegrationOptions(),
) -> IntegratedPath:
    """The integration of paper method 1: zero-phase low-pass, the percussion
    correction d |e_k x z|^2 w^2 (eq. 9-10, iterated with w from the
    integrated speed and the circle radius, or from ``omega``), rotation
    into the fixed frame with the encoder angle (eq. 6), two trapezoid
    integrations from rest (eq. 7-8) and a circle fit; with
    ``options.rest_zeroing`` the rest re-zeroing of the module docstring
    (not in the paper). Arguments as in :func:`fit_centre_double_integration`."""
    z = np.asarray(z, dtype=float) / np.linalg.norm(z)
    stop = len(t) if stop is None else stop
    rest = _rest_before_motion(t, theta, stop, options)
    if rest is not None:
        start = min(start, rest[0])
    # Only through the motion's first excursion and return (one cycle of
    # eq. 11, the trajectory of the paper's Fig. 9): drift grows with the
    # square of the time integrated.
    stop = start + first_excursion_length(theta[start:stop])
    a_in = np.asarray(a_hat, dtype=float)
    af = lowpass(t, a_in, options.cutoff_hz, options.order)[start:stop]
    tt, th = t[start:stop], theta[start:stop]
    bias, weights, w_full = None, None, None
    at_rest = slice(0, 0)
    if rest is not None:
        at_rest = slice(rest[0] - start, rest[1] - start)
        # Hann-weighted means: a vibration's leakage into the mean of a
        # window of n periods falls as 1 / n^3 instead of 1 / n.
        weights = np.hanning(rest[1] - rest[0] + 2)[1:-1]
        weights = weights / weights.sum()
        bias = weights @ af[at_rest]
        af = af - bias
        w_full = np.zeros(len(tt))
        w_full[at_rest] = weights
    omega2 = None if omega is None else np.asarray(omega, dtype=float)[start:stop] ** 2
    v, x, centre, radius, cov_c, res_std, done = _integrate_and_fit(
        tt, th, af, z, percussion_offset_m, omega2, weights, at_rest, options
    )
    if options.noise_covariance:
        # The residual covariance covers the misfit the noise does not
        # explain (drift from other errors); the larger is kept.
        cov_noise = _noise_covariance_of_centre(
            tt, th, z, x, centre, a_in[start:stop], w_full, options
        )
        if np.trace(cov_noise) > np.trace(cov_c):
            cov_c = cov_noise
    rest = (0, 0) if rest is None else (rest[0], rest[1])
    return IntegratedPath(
        tt, th, v, x, centre, cov_c, float(radius), float(res_std), done, bias, rest
    )


def fit_centre_double_integration(
    t,
    a_hat,
    theta,
    z,
    *,
    percussion_offset_m,
    omega=None,
    start=0,
    stop=None,
    options=DoubleIntegrationOptions(),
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
    omega : ndarray, shape (N,), optional
        Encoder rate, rad/s. Given: the percussion correction uses it, in
        one pass (refinement, module docstring). ``None``: the paper's
        omega = |v| / radius from the integration, iterated.
    start, stop : int
        Integration range; the arm must be at rest at ``start``. With
        ``options.rest_zeroing`` the integration starts at the rest window
        if that is earlier, and the record must be at rest at its first
        sample.
    options : DoubleIntegrationOptions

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
        omega=omega,
        start=start,
        stop=stop,
        options=options,
    )
    basis = tangent_basis(z)
    # Sensor origin relative to the centre at angle th[0]: -centre (x[0] = 0).
    back = rot2(np.array([-path.theta[0]]))[0]
    r = basis @ (back @ (-path.centre))
    rmat = basis @ back
    cov_r = rmat @ path.cov_centre @ rmat.T
    return CentreFit(
        point=-r,
        cov_point=cov_r,
        point_std_m=float(np.sqrt(np.trace(cov_r))),
        offset=r,
        percussion_offset_m=float(percussion_offset_m),
        percussion_offset_std_m=None,
        bias_change=path.bias_change,
        residual_std=path.residual_std,
        n_samples=len(path.t),
        method="double-integration",
        iterations=path.iterations,
    )


def centre_double_integration(data, z, *, percussion_offset_m, options=DoubleIntegrationOptions()):
    """:func:`fit_centre_double_integration` on a prepared dynamic test, with
    the smoothed encoder rate ``data.omega`` in the percussion correction.

    Parameters
    ----------
    data : DynamicData
        Integration runs over ``[data.start, data.stop)`` (rest to rest).
    z : ndarray, shape (3,)
        Unit axis in S0.
    percussion_offset_m : float
        d, m.
    options : DoubleIntegrationOptions
    """
    return fit_centre_double_integration(
        data.t,
        data.a_hat,
        data.theta,
        z,
        percussion_offset_m=percussion_offset_m,
        omega=data.omega,
        start=data.start,
        stop=data.stop,
        options=options,
    )
