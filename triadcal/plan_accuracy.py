"""Predicted accuracy of a joint's line from a planned (or logged) test.

A Cramer-Rao (Fisher-information) computation: the triad's white noise is
propagated through the linearised measurement models that the
identification fits (:mod:`triadcal.identification.static.axis_direction`,
:mod:`triadcal.identification.per_joint.centre_direct`), evaluated at the nominal line, the
nominal gravity and the planned motion. It needs no data, so it can judge a
plan before the arm moves; given the still angles and the motion found in a
log it judges that log.

Models (frames: S, equal to S0 at theta = 0; units m, rad, s, m/s^2):

* static test, still window k at joint angle theta_k (rad from q_ref),
  averaging n_k triad samples of white noise sigma (m/s^2 per axis):

      s_k = c + Rot(z, -theta_k) u + e_k,   cov(e_k) = sigma^2 / n_k I,

  unknowns: z (2, its tangent plane), c (3), u (2, u . z = 0);
* dynamic test, each triad sample at rate omega(t), acceleration alpha(t):

      a_hat(t) = (alpha [z]x + omega^2 (z z^T - I)) r - d omega^2 |e_k x z|^2
                 + b + tau da/dt + e(t),   cov(e) = sigma^2 I,

  unknowns: r (2, r . z = 0), b (3, the bias change) and, optionally, the
  triad's lag tau behind the encoder (s), as the identification estimates
  them; d is known.

The window means' errors reach the direction z and the gravity + bias
predictor (c + cos(theta) a + sin(theta) b, fitted to the same windows by
:func:`triadcal.identification.static.axis_direction.fit_gravity_predictor`) jointly; the
dynamic fit, made with that z and after that prediction is subtracted, adds
its own noise. The point's (-r's) covariance is the dynamic fit's plus the
static errors carried through the fit's sensitivity to z and to the
predictor (finite differences of the fit on noise-free readings).

Assumptions (the prediction is the white-noise floor, not the total error):
the noise is white, independent between samples and axes, and the same at
rest and in motion; the model is linear about the nominal line; encoder
quantisation and the smoothing of omega and alpha add nothing; the samples
near a jump of the acceleration are dropped as the identification drops
them (:data:`JUMP_GUARD_S`); the triad's bias, scale, misalignment and
temperature errors, the vibration of a real arm and the held joints'
deflection are not modelled. A plan that counts only its collection time
per step as still is pessimistic: the still-window finder also uses the
quiet end of the settling time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from triadcal.identification.motion.joint_motion import (
    REST_MARGIN_S,
    SMOOTHING_WINDOW_S,
    motion_range,
    smooth_joint_angle,
)
from triadcal.identification.per_joint.centre_direct import direct_regressors
from triadcal.identification.per_joint.centre_fit import percussion_weights
from triadcal.identification.static.axis_direction import tangent_basis
from triadcal.identification.static.still_windows import still_windows_of_test
from triadcal.kinematics.lines import joint_lines_in_s0
from triadcal.kinematics.transforms import skew

#: The identification drops the samples near a jump of the joint's
#: acceleration (e.g. where eq. 11 starts and stops), where the smoothed
#: encoder misses the motion: within about one and a half smoothing windows
#: (:func:`triadcal.identification.motion.joint_motion.smooth_joint_angle` flags the misfit
#: and dilates it by a window; measured on eq. 11 motions: 0.14 s each side).
JUMP_GUARD_S = 1.5 * SMOOTHING_WINDOW_S


def dynamic_fit_samples(t, motion_start_s, motion_end_s, jump_times_s=None):
    """Which triad samples the direct fit uses: the motion plus the rest
    margins of :data:`triadcal.identification.motion.joint_motion.REST_MARGIN_S`, minus
    :data:`JUMP_GUARD_S` about each jump of the acceleration.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Triad sample times, s.
    motion_start_s, motion_end_s : float
        When the joint starts and stops moving, s.
    jump_times_s : sequence of float, optional
        Times of the acceleration's jumps, s (default: the start and the
        end, as in eq. 11).

    Returns
    -------
    ndarray, shape (N,), bool
    """
    t = np.asarray(t, dtype=float)
    use = (t >= motion_start_s - REST_MARGIN_S) & (t <= motion_end_s + REST_MARGIN_S)
    jumps = (motion_start_s, motion_end_s) if jump_times_s is None else jump_times_s
    for tj in jumps:
        use &= np.abs(t - tj) > JUMP_GUARD_S
    return use


def white_noise_std(noise_density, sample_rate_hz):
    """Per-sample standard deviation (m/s^2) of white noise of one-sided
    density ``noise_density`` (m/s^2/sqrt(Hz)) sampled at ``sample_rate_hz``
    (Hz): density sqrt(rate / 2), the white noise that carries the same
    information about slow signals as the density does."""
    return float(noise_density) * float(np.sqrt(0.5 * float(sample_rate_hz)))


def static_jacobian(direction, rest_force, angles_rad):
    """Jacobian (3K, 7) of the still windows' predicted means.

    Parameters
    ----------
    direction : ndarray, shape (3,)
        Unit axis z in S0.
    rest_force : ndarray, shape (3,)
        Specific force at rest at q_ref (gravity reversed plus bias), m/s^2
        in S0.
    angles_rad : ndarray, shape (K,)
        Joint angle of each still window, rad from q_ref.

    Returns
    -------
    ndarray, shape (3K, 7)
        With respect to (z tangent (2) in the basis
        :func:`~triadcal.identification.static.axis_direction.tangent_basis`, c (3), u
        tangent coordinates (2)); m/s^2 per unit.
    """
    z = _unit(direction)
    f0 = np.asarray(rest_force, dtype=float)
    u = f0 - (f0 @ z) * z
    basis = tangent_basis(z)
    zx = skew(z)
    zu = np.cross(z, u)
    rows = []
    for theta in np.atleast_1d(np.asarray(angles_rad, dtype=float)):
        g = np.cos(theta) * u - np.sin(theta) * zu
        # A small rotation w of both z and u moves the prediction by w x g.
        rows.append(
            np.hstack(
                [
                    -skew(g) @ basis,
                    np.eye(3),
                    (np.cos(theta) * np.eye(3) - np.sin(theta) * zx) @ basis,
                ]
            )
        )
    return np.vstack(rows)


def static_information(direction, rest_force, angles_rad, samples, noise_std):
    """Fisher information (7, 7) of the static test's rotation model.

    Parameters
    ----------
    direction, rest_force, angles_rad
        As in :func:`static_jacobian`.
    samples : ndarray, shape (K,) or int
        Triad samples averaged in each window.
    noise_std : float
        White noise per sample and axis, m/s^2.

    Returns
    -------
    ndarray, shape (7, 7)
        In the parameters of :func:`static_jacobian`, 1 / units^2.
    """
    angles = np.atleast_1d(np.asarray(angles_rad, dtype=float))
    w = np.broadcast_to(np.asarray(samples, dtype=float), angles.shape) / noise_std**2
    jac = static_jacobian(direction, rest_force, angles)
    return (jac * np.repeat(w, 3)[:, None]).T @ jac


@dataclass(frozen=True)
class StillWindows:
    """The static test's still windows: joint angle (rad from q_ref) and the
    number of triad samples averaged, per window ((K,) each)."""

    angles_rad: np.ndarray
    samples: np.ndarray

    def weights(self, noise_std):
        """(angles (K,) rad, information weight of each window's mean
        (K,) 1 / (m/s^2)^2)."""
        angles = np.atleast_1d(np.asarray(self.angles_rad, dtype=float))
        n = np.broadcast_to(np.asarray(self.samples, dtype=float), angles.shape)
        return angles, n / noise_std**2


@dataclass(frozen=True)
class DynamicMotion:
    """The dynamic test at the triad samples the fit uses.

    t (s), omega (rad/s), alpha (rad/s^2), shape (N,) each; jerk (rad/s^3),
    by default the gradient of alpha; theta (rad from q_ref), by default the
    trapezoidal integral of omega from 0.
    """

    t: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    jerk: np.ndarray | None = None
    theta: np.ndarray | None = None

    def arrays(self):
        """(t, omega, alpha, jerk, theta) as float arrays, defaults filled."""
        t = np.asarray(self.t, dtype=float)
        omega = np.asarray(self.omega, dtype=float)
        alpha = np.asarray(self.alpha, dtype=float)
        jerk = self.jerk
        if jerk is None:
            jerk = np.gradient(alpha, t) if t.size > 1 else np.zeros_like(alpha)
        theta = self.theta
        if theta is None:
            steps = 0.5 * (omega[1:] + omega[:-1]) * np.diff(t)
            theta = np.concatenate([[0.0], np.cumsum(steps)])
        return t, omega, alpha, np.asarray(jerk, dtype=float), np.asarray(theta, dtype=float)


@dataclass(frozen=True)
class DynamicUnknowns:
    """Nuisance unknowns of the direct fit, as the identification has them:
    a constant bias change (3) and the triad's lag behind the encoder (1)."""

    bias: bool = True
    lag: bool = True


def _dynamic_jacobian(z, r, arrays, d, unknowns):
    """Design matrix (3N, p) of the direct fit with r = B(z) rho."""
    t, omega, alpha, jerk, _ = arrays
    basis = tangent_basis(z)
    reg = direct_regressors(z, omega, alpha)  # (N, 3, 3)
    blocks = [(reg @ basis).reshape(-1, 2)]
    if unknowns.bias:
        blocks.append(np.tile(np.eye(3), (t.size, 1)))
    if unknowns.lag:
        # d/dt of the predicted reading: a sample stamped t describes t - tau.
        rate_reg = direct_regressors(z, 2.0 * omega * alpha, jerk)
        q = percussion_weights(z)
        da = rate_reg @ r - d * (2.0 * omega * alpha)[:, None] * q[None, :]
        blocks.append(-da.reshape(-1, 1))
    return np.hstack(blocks)


def dynamic_information(
    direction, point, motion, noise_std, *, percussion_offset_m, unknowns=DynamicUnknowns()
):
    """Fisher information of the direct centre fit of a dynamic test.

    Parameters
    ----------
    direction : ndarray, shape (3,)
        Unit axis z in S0.
    point : ndarray, shape (3,)
        A point of the axis, m in S0.
    motion : DynamicMotion
        The samples the fit uses.
    noise_std : float
        White noise per sample and axis, m/s^2.
    percussion_offset_m : float
        d, m.
    unknowns : DynamicUnknowns
        Nuisance unknowns.

    Returns
    -------
    ndarray, shape (p, p)
        In the parameters (r in the basis
        :func:`~triadcal.identification.static.axis_direction.tangent_basis` of z (2), then
        b (3), then tau), 1 / units^2.
    """
    z = _unit(direction)
    jac = _dynamic_jacobian(z, _offset(z, point), motion.arrays(), percussion_offset_m, unknowns)
    return jac.T @ jac / noise_std**2


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _offset(z, point):
    """r: the sensor origin's perpendicular offset from the line, m."""
    p = np.asarray(point, dtype=float)
    return -(p - (p @ z) * z)


def _gravity_predictor_gain(angles, weights):
    """(9, 3K) map from the windows' mean errors to the errors of the
    predictor coefficients (c, a, b), each (3,)."""
    x = np.column_stack([np.ones_like(angles), np.cos(angles), np.sin(angles)])
    m = np.linalg.solve((x * weights[:, None]).T @ x, (x * weights[:, None]).T)  # (3, K)
    return np.kron(m, np.eye(3))


def _static_gain(jac, weights):
    """(7, 3K) map from the windows' mean errors to the static model's
    parameter errors (weighted least squares)."""
    w = np.repeat(weights, 3)
    return np.linalg.solve((jac * w[:, None]).T @ jac, (jac * w[:, None]).T)


@dataclass
class PredictedAccuracy:
    """White-noise accuracy of one joint's line in S0.

    Attributes
    ----------
    joint : int
        1-based joint number.
    direction_cov : ndarray, shape (3, 3)
        Covariance of the unit axis, rad^2 (tangent plane).
    direction_std_rad : float
        sqrt(trace(direction_cov)), rad: the RMS angle error.
    point_cov : ndarray, shape (3, 3)
        Covariance of the point nearest the S0 origin, m^2, everything
        included.
    point_std_m : float
        sqrt(trace(point_cov)), m: the RMS position error.
    centre_std_m : float
        The dynamic test's own noise alone (direction and gravity predictor
        exact), m.
    """

    joint: int
    direction_cov: np.ndarray
    direction_std_rad: float
    point_cov: np.ndarray
    point_std_m: float
    centre_std_m: float


@dataclass(frozen=True)
class JointGeometry:
    """A joint's nominal line and gravity, in S0 at q_ref: unit
    ``direction``, a ``point`` of the line (m), and ``rest_force``, the
    specific force at rest (m/s^2, +g up), each (3,)."""

    direction: np.ndarray
    point: np.ndarray
    rest_force: np.ndarray


def predict_joint_accuracy(
    joint,
    geometry,
    still,
    motion,
    *,
    noise_std,
    percussion_offset_m,
    unknowns=DynamicUnknowns(),
):
    """Predicted white-noise accuracy of one joint's identified line.

    The static test's window means carry the noise into the direction and
    into the gravity + bias predictor (both fitted to the same windows, so
    their errors are correlated); the dynamic fit, made with that direction
    and after that prediction is subtracted, adds its own noise. Each path
    is linear to first order; the point's sensitivity to the direction and
    to the predictor is taken by finite differences of the fit itself.

    Parameters
    ----------
    joint : int
        1-based joint number.
    geometry : JointGeometry
        Nominal line and gravity in S0.
    still : StillWindows
        The static test's still windows.
    motion : DynamicMotion
        The dynamic test's samples used by the fit.
    noise_std : float
        White noise per triad sample and axis, m/s^2 (see
        :func:`white_noise_std`).
    percussion_offset_m : float
        d, m.
    unknowns : DynamicUnknowns
        Nuisance unknowns of the dynamic fit.

    Returns
    -------
    PredictedAccuracy
        Infinite standard deviations where the plan cannot determine the
        line (e.g. a vertical axis, too few still windows, no motion).
    """
    z = _unit(geometry.direction)
    r = _offset(z, geometry.point)
    basis = tangent_basis(z)
    d = float(percussion_offset_m)
    angles, weights = still.weights(noise_std)
    arrays = motion.arrays()
    d_jac = _dynamic_jacobian(z, r, arrays, d, unknowns)
    d_info = d_jac.T @ d_jac / noise_std**2
    static_cov = _static_error_covariance(z, geometry.rest_force, angles, weights)
    if static_cov is None or not _well_posed(d_info):
        inf = np.full((3, 3), np.inf)
        return PredictedAccuracy(int(joint), inf, np.inf, inf, np.inf, np.inf)
    zcov = basis @ static_cov[:2, :2] @ basis.T
    sens = _point_sensitivity(z, r, arrays, d, unknowns)
    noise_cov = basis @ np.linalg.inv(d_info)[:2, :2] @ basis.T
    point_cov = noise_cov + sens @ static_cov @ sens.T
    return PredictedAccuracy(
        joint=int(joint),
        direction_cov=zcov,
        direction_std_rad=float(np.sqrt(np.trace(zcov))),
        point_cov=point_cov,
        point_std_m=float(np.sqrt(np.trace(point_cov))),
        centre_std_m=float(np.sqrt(np.trace(noise_cov))),
    )


def _static_error_covariance(z, rest_force, angles, weights):
    """Joint covariance (11, 11) of the errors of z (tangent, 2) and of the
    gravity predictor's coefficients (9) from the same window means; None
    when the windows cannot determine them."""
    s_jac = static_jacobian(z, rest_force, angles)
    s_info = (s_jac * np.repeat(weights, 3)[:, None]).T @ s_jac
    x = np.column_stack([np.ones_like(angles), np.cos(angles), np.sin(angles)])
    if angles.size < 4 or not _well_posed(s_info) or not _well_posed((x * weights[:, None]).T @ x):
        return None
    gain = np.vstack([_static_gain(s_jac, weights)[:2], _gravity_predictor_gain(angles, weights)])
    return gain @ np.diag(np.repeat(1.0 / weights, 3)) @ gain.T


def _point_sensitivity(z, r, arrays, d, unknowns):
    """d point / d (z tangent (2), predictor coefficients (9)), (3, 11): the
    point the direct fit recovers from noise-free readings, with the
    direction or the predictor perturbed, by finite differences."""
    _, omega, alpha, _, theta = arrays
    basis = tangent_basis(z)
    clean = direct_regressors(z, omega, alpha) @ r
    clean = clean - d * (omega**2)[:, None] * percussion_weights(z)[None, :]
    trig = np.column_stack([np.ones_like(theta), np.cos(theta), np.sin(theta)])

    def fitted_point(z_hat, coef_error):
        a_hat = clean - trig @ coef_error.reshape(3, 3)
        jac = _dynamic_jacobian(z_hat, r, arrays, d, unknowns)
        rhs = (a_hat + d * (omega**2)[:, None] * percussion_weights(z_hat)[None, :]).reshape(-1)
        sol, *_ = np.linalg.lstsq(jac, rhs, rcond=None)
        return -(tangent_basis(z_hat) @ sol[:2])

    base = fitted_point(z, np.zeros(9))
    sens = np.empty((3, 11))
    h_z, h_g = 1e-7, 1e-6  # rad, m/s^2: linear regime, far above rounding
    for k in range(2):
        step = basis[:, k] * h_z
        plus = fitted_point(_unit(z + step), np.zeros(9))
        minus = fitted_point(_unit(z - step), np.zeros(9))
        sens[:, k] = (plus - minus) / (2 * h_z)
    for k in range(9):
        e = np.zeros(9)
        e[k] = h_g
        sens[:, 2 + k] = (fitted_point(z, e) - base) / h_g
    return sens


def _well_posed(info, max_condition=1e12):
    """Whether an information matrix can be inverted meaningfully."""
    if not np.all(np.isfinite(info)):
        return False
    return bool(np.linalg.cond(info) < max_condition)


def logged_joint_accuracy(campaign, joint, nominal):
    """(axis std rad, point std m) that the logged tests of ``joint`` can
    reach, without fitting them: the nominal model's line and gravity at the
    campaign's q_ref, the still windows found in the static test, the
    encoder's smoothed motion over the dynamic test (the samples the direct
    fit uses) and the white noise measured in the still windows.

    Parameters
    ----------
    campaign : triadcal.formats.campaign_data.Campaign
    joint : int
        1-based joint with a static and a dynamic test.
    nominal : triadcal.kinematics.dh.DHModel
        Nominal model of the arm (its base sets the vertical).

    Returns
    -------
    (float, float)
        rad, m; infinite where the tests cannot determine the line.
    """
    q_ref = nominal.counts_to_angles(campaign.robot.reference_counts)
    line = joint_lines_in_s0(nominal, q_ref)[joint - 1]
    T_ws0 = nominal.base_matrix @ nominal.forward_kinematics(q_ref)
    g = campaign.sensor.local_gravity_m_s2
    rest_force = T_ws0[:3, :3].T @ np.array([0.0, 0.0, g])
    windows = still_windows_of_test(campaign, campaign.test(joint, "static"))
    noise_std = float(np.median([np.mean(w.std) for w in windows]))
    record = campaign.test(joint, "dynamic")
    i = joint - 1
    counts = record.counts[:, i]
    angle = campaign.robot.counts_to_angles(counts, joint=joint)
    resolution = 2.0 * np.pi / float(campaign.robot.counts_per_revolution[i])
    motion = smooth_joint_angle(record.t_joints, angle, resolution_rad=resolution)
    t = record.t_accel[(record.t_accel >= motion.t[0]) & (record.t_accel <= motion.t[-1])]
    theta, omega, alpha = motion.at(t)
    start, stop = motion_range(record.t_joints, counts, t)
    use = np.zeros(t.size, dtype=bool)
    use[start:stop] = True
    use &= np.interp(t, motion.t, motion.rough.astype(float)) == 0.0
    pred = predict_joint_accuracy(
        joint,
        JointGeometry(line.direction, line.point, rest_force),
        StillWindows(
            np.array([w.angle for w in windows]), np.array([w.n_samples for w in windows])
        ),
        DynamicMotion(t[use], omega[use], alpha[use], theta=theta[use]),
        noise_std=noise_std,
        percussion_offset_m=campaign.sensor.percussion_offset_m,
    )
    return pred.direction_std_rad, pred.point_std_m
