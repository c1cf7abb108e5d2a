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

Steps 2-5 are repeated until the centre settles (the paper: no further gain
after two passes, sec. 4; here the percussion term is larger relative to the
motion and more passes are needed, see ``ITERATIONS``).

The fixed frame is S0's plane perpendicular to z, so the sensor origin's
position relative to the centre at angle theta is Rot(theta) rho0, where
rho0 (the in-plane r at q_ref) gives the line's point -r in S0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.signal import butter, sosfiltfilt

from identification.axis_direction import tangent_basis
from identification.centre_direct import CentreFit, percussion_weights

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
        From the geometric residuals (m^2).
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
    cov = sigma2 * np.linalg.inv(jac.T @ jac)
    return c, float(rad), cov[:2, :2], float(np.sqrt(sigma2))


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


@dataclass
class IntegratedPath:
    """Positions of the sensor origin in the joint frame from double
    integration (paper eq. 6-8), with the circle fitted to them.

    t, theta: (N,) s, rad; velocity, position: (N, 2) m/s, m, in the plane
    perpendicular to z with the basis ``tangent_basis(z)``, zero at the
    first sample; centre (2,) m and cov_centre (2, 2) m^2 of the circle,
    radius m, residual_std m; iterations: percussion-correction passes.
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


def double_integration_path(t, a_hat, theta, z, *, percussion_offset_m, cutoff_hz=CUTOFF_HZ,
                            order=FILTER_ORDER, iterations=ITERATIONS, tolerance_m=TOLERANCE_M,
                            first_excursion=True, start=0, stop=None) -> IntegratedPath:
    """The integration of paper method 1: zero-phase low-pass, the percussion
    correction d |e_k x z|^2 w^2 (eq. 9-10, iterated with w from the
    integrated speed and the circle radius), rotation into the fixed frame
    with the encoder angle (eq. 6), two trapezoid integrations from rest
    (eq. 7-8) and a circle fit. Arguments as in
    :func:`fit_centre_double_integration`."""
    z = np.asarray(z, dtype=float) / np.linalg.norm(z)
    stop = len(t) if stop is None else stop
    if first_excursion:
        stop = start + first_excursion_length(theta[start:stop])
    af = lowpass(t, a_hat, cutoff_hz, order)[start:stop]
    tt, th = t[start:stop], theta[start:stop]
    q = percussion_weights(z)
    omega2 = np.zeros(len(tt))
    centre = None
    done = 0
    for done in range(1, max(1, iterations) + 1):
        a_corr = af + percussion_offset_m * omega2[:, None] * q[None, :]
        a_w = fixed_frame_acceleration(a_corr, th, z)
        v = cumulative_trapezoid(a_w, tt, axis=0, initial=0.0)
        x = cumulative_trapezoid(v, tt, axis=0, initial=0.0)
        previous = centre
        centre, radius, cov_c, res_std = fit_circle(x)
        omega2 = np.sum(v * v, axis=1) / radius ** 2
        if previous is not None and np.linalg.norm(centre - previous) < tolerance_m:
            break
    return IntegratedPath(tt, th, v, x, centre, cov_c, float(radius), float(res_std), done)


def fit_centre_double_integration(t, a_hat, theta, z, *, percussion_offset_m, cutoff_hz=CUTOFF_HZ,
                                  order=FILTER_ORDER, iterations=ITERATIONS, tolerance_m=TOLERANCE_M,
                                  first_excursion=True, start=0, stop=None):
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
        Integration range; the arm must be at rest at ``start``.

    Returns
    -------
    CentreFit
        ``residual_std`` in m (circle fit).
    """
    z = np.asarray(z, dtype=float) / np.linalg.norm(z)
    path = double_integration_path(t, a_hat, theta, z, percussion_offset_m=percussion_offset_m,
                                   cutoff_hz=cutoff_hz, order=order, iterations=iterations,
                                   tolerance_m=tolerance_m, first_excursion=first_excursion,
                                   start=start, stop=stop)
    tt, th, centre, cov_c, res_std, done = path.t, path.theta, path.centre, path.cov_centre, \
        path.residual_std, path.iterations
    basis = tangent_basis(z)
    # Sensor origin relative to the centre at angle th[0]: -centre (x[0] = 0).
    rho0 = rot2(np.array([-th[0]]))[0] @ (-centre)
    r = basis @ rho0
    rmat = basis @ rot2(np.array([-th[0]]))[0]
    cov_r = rmat @ cov_c @ rmat.T
    return CentreFit(point=-r, cov_point=cov_r, point_std_m=float(np.sqrt(np.trace(cov_r))), offset=r,
                     percussion_offset_m=float(percussion_offset_m), percussion_offset_std_m=None,
                     bias_change=None, residual_std=res_std, n_samples=len(tt), method="double-integration",
                     iterations=done)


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
        ``first_excursion``.
    """
    return fit_centre_double_integration(data.t, data.a_hat, data.theta, z,
                                         percussion_offset_m=percussion_offset_m,
                                         start=data.start, stop=data.stop, **options)
