"""Centre of rotation from the first integral and the encoder rate (Canepa et al., method 2).

After the same filtering, percussion correction (eq. 9-10, here with the
encoder's omega), projection and rotation into the fixed frame (eq. 6) as
method 1, the acceleration is integrated once (eq. 7) to the sensor origin's
in-plane velocity v (fixed frame, m/s). For a rotation about the axis,

    v = omega J rho,    rho = Rot(theta) rho0,    J = [[0, -1], [1, 0]],

with rho the origin's in-plane position relative to the axis. The paper takes
r = |v| / omega and the angle of v (sec. 2.2, 4); here both are one linear
least-squares problem over the samples where the joint moves fast enough,

    min sum_i | omega_i Rot(theta_i) rho0 + J v_i |^2,

whose solution is rho0 = -sum omega_i Rot(-theta_i) J v_i / sum omega_i^2.
The line's point in S0 is -r, r = rho0 on the S0 basis perpendicular to z.
"""

from __future__ import annotations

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

#: Samples with |omega| below this fraction of the peak are not used
#: (assumption; the paper keeps the samples "where v is different from zero").
MIN_SPEED_FRACTION = 0.3


@dataclass(frozen=True)
class EncoderVelocityOptions:
    """Options of method 2 (:func:`fit_centre_encoder_velocity`).

    Attributes
    ----------
    cutoff_hz : float or None
        Low-pass corner, Hz; ``None`` disables the filter.
    order : int
        Butterworth order.
    min_speed_fraction : float
        Use samples with |omega| >= this fraction of max |omega|.
    """

    cutoff_hz: float | None = CUTOFF_HZ
    order: int = FILTER_ORDER
    min_speed_fraction: float = MIN_SPEED_FRACTION


def fit_centre_encoder_velocity(
    t,
    a_hat,
    theta,
    omega,
    z,
    *,
    percussion_offset_m,
    start=0,
    stop=None,
    options=EncoderVelocityOptions(),
):
    """Paper method 2: one integration, encoder rate, least squares.

    Parameters
    ----------
    t : ndarray, shape (N,)
        s, uniform.
    a_hat : ndarray, shape (N, 3)
        Specific force minus gravity + bias, m/s^2 in S.
    theta : ndarray, shape (N,)
        Encoder angle from q_ref, rad.
    omega : ndarray, shape (N,)
        Encoder rate, rad/s.
    z : ndarray, shape (3,)
        Unit axis in S0.
    percussion_offset_m : float
        d, m.
    start, stop : int
        Integration range; the arm must be at rest at ``start``.
    options : EncoderVelocityOptions

    Returns
    -------
    CentreFit
        ``residual_std`` in m/s. ``cov_point``: the larger (in trace) of
        the triad's white noise (std from
        :func:`~triadcal.identification.motion.signal.white_noise_std`)
        propagated to the point and the fit's residual covariance inflated
        for the residuals' correlation.
    """
    cutoff_hz, order = options.cutoff_hz, options.order
    z = np.asarray(z, dtype=float) / np.linalg.norm(z)
    stop = len(t) if stop is None else stop
    af = lowpass(t, a_hat, cutoff_hz, order)[start:stop]
    tt, th, om = t[start:stop], theta[start:stop], omega[start:stop]
    q = percussion_weights(z)
    a_corr = af + percussion_offset_m * (om**2)[:, None] * q[None, :]
    v = cumulative_trapezoid(fixed_frame_acceleration(a_corr, th, z), tt, axis=0, initial=0.0)
    use = np.abs(om) >= options.min_speed_fraction * np.max(np.abs(om))
    jmat = np.array([[0.0, -1.0], [1.0, 0.0]])
    jv = v[use] @ jmat.T
    rt = rot2(-th[use])  # Rot(-theta_i)
    w = om[use]
    rho0 = -np.einsum("n,nij,nj->i", w, rt, jv) / np.sum(w * w)
    res = w[:, None] * np.einsum("nij,j->ni", rot2(th[use]), rho0) + jv
    sigma2 = float(np.sum(res * res)) / max(1, 2 * len(w) - 2)
    # Residual covariance, inflated for the residuals' correlation (v is an
    # integral: its errors are not independent from sample to sample) ...
    inflation = 0.5 * (correlation_inflation(res[:, 0]) + correlation_inflation(res[:, 1]))
    cov_rho = sigma2 / float(np.sum(w * w)) * inflation * np.eye(2)
    # ... or the triad's white noise propagated (rho0 is linear in v = T a_w,
    # a_w linear in the filtered a_hat), whichever is larger.
    sens_v = np.zeros((len(tt), 2, 2))
    sens_v[use] = -(w / np.sum(w * w))[:, None, None] * (rt @ jmat)
    cov_noise = white_noise_covariance(
        trapezoid_adjoint(tt, sens_v),
        tt,
        th,
        z,
        white_noise_std(np.asarray(a_hat, dtype=float)[start:stop]),
        cutoff_hz=cutoff_hz,
        order=order,
    )
    if np.trace(cov_noise) > np.trace(cov_rho):
        cov_rho = cov_noise
    basis = tangent_basis(z)
    r = basis @ rho0
    cov_r = basis @ cov_rho @ basis.T
    return CentreFit(
        point=-r,
        cov_point=cov_r,
        point_std_m=float(np.sqrt(np.trace(cov_r))),
        offset=r,
        percussion_offset_m=float(percussion_offset_m),
        percussion_offset_std_m=None,
        bias_change=None,
        residual_std=float(np.sqrt(sigma2)),
        n_samples=int(use.sum()),
        method="encoder-velocity",
    )


def centre_encoder_velocity(data, z, *, percussion_offset_m, options=EncoderVelocityOptions()):
    """:func:`fit_centre_encoder_velocity` on a prepared dynamic test.

    Parameters
    ----------
    data : DynamicData
        Integration runs over ``[data.start, data.stop)`` (rest to rest).
    z : ndarray, shape (3,)
        Unit axis in S0.
    percussion_offset_m : float
        d, m.
    options : EncoderVelocityOptions
    """
    return fit_centre_encoder_velocity(
        data.t,
        data.a_hat,
        data.theta,
        data.omega,
        z,
        percussion_offset_m=percussion_offset_m,
        start=data.start,
        stop=data.stop,
        options=options,
    )
