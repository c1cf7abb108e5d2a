"""Centre of rotation by a direct fit of the accelerations in S (method ``direct``).

For a rigid rotation about a fixed axis (unit z, constant in S) the origin of
S, at offset r from the axis (z . r = 0), has the acceleration, in S,

    a = (alpha [z]x + omega^2 (z z^T - I)) r,

linear in r; omega (rad/s) and alpha (rad/s^2) come from the smoothed
encoder. Accelerometer k sits at its centre of percussion d e_k (Canepa et
al., sec. 2.2, eq. 9-10), so channel k reads e_k . a(r + d e_k), which adds
-d omega^2 |e_k x z|^2 to it (the alpha term vanishes along e_k). With a_hat
the specific force minus the static model's gravity + bias (m/s^2, in S):

    a_hat_k = [(alpha [z]x + omega^2 (z z^T - I)) r]_k - d omega^2 |e_k x z|^2 + b_k,

solved as a linear least-squares Drake MathematicalProgram with the linear
equality constraint z . r = 0; d (m) and the bias change b (m/s^2) between
the static and the dynamic test are optional unknowns. No integration, so no
integration drift.

The axis passes through -r (r is the sensor origin's perpendicular offset
from the axis, at theta = 0 where S = S0), so the point of the line nearest
the S0 origin is -r.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram, Solve

from identification.axis_direction import tangent_basis
from kinematics.transforms import skew


@dataclass
class CentreFit:
    """A joint's centre of rotation, common result of the three methods.

    Attributes
    ----------
    point : ndarray, shape (3,)
        Point of the axis nearest the S0 origin, m in S0 (= -offset).
    cov_point : ndarray, shape (3, 3)
        Its covariance, m^2 (rank 2: in the plane perpendicular to z; the
        direction's own uncertainty is not propagated).
    point_std_m : float
        sqrt(trace(cov_point)), m: the RMS position error.
    offset : ndarray, shape (3,)
        r, the sensor origin's perpendicular offset from the axis at q_ref,
        m in S0.
    percussion_offset_m : float
        d used (or estimated), m.
    percussion_offset_std_m : float or None
        Its standard deviation when estimated, m.
    bias_change : ndarray, shape (3,) or None
        Estimated constant bias change, m/s^2 in S, when estimated.
    residual_std : float
        RMS residual of the fit in its own units (m/s^2 for ``direct``,
        m for ``double-integration``, m/s for ``encoder-velocity``).
    n_samples : int
        Samples used.
    method : str
    iterations : int
        Percussion-correction iterations (paper's methods), 1 otherwise.
    delay_s : float
        Lag of the triad behind the encoder used, s.
    """

    point: np.ndarray
    cov_point: np.ndarray
    point_std_m: float
    offset: np.ndarray
    percussion_offset_m: float
    percussion_offset_std_m: float | None
    bias_change: np.ndarray | None
    residual_std: float
    n_samples: int
    method: str
    iterations: int = 1
    delay_s: float = 0.0


def percussion_weights(z):
    """|e_k x z|^2 for k = x, y, z (eq. 9 squared): shape (3,), dimensionless."""
    z = np.asarray(z, dtype=float)
    return 1.0 - z * z


def direct_regressors(z, omega, alpha):
    """Per-sample regressor of r: (alpha [z]x + omega^2 (z z^T - I)), shape (N, 3, 3)."""
    z = np.asarray(z, dtype=float)
    zx = skew(z)
    zz = np.outer(z, z) - np.eye(3)
    return alpha[:, None, None] * zx + (omega**2)[:, None, None] * zz


def fit_centre_direct(
    a_hat, omega, alpha, z, *, percussion_offset_m, estimate_percussion=False, estimate_bias=True
):
    """Direct least-squares fit of the sensor's offset from a joint axis.

    Parameters
    ----------
    a_hat : ndarray, shape (N, 3)
        Specific force minus gravity + bias of the static model, m/s^2 in S.
    omega : ndarray, shape (N,)
        Joint rate, rad/s.
    alpha : ndarray, shape (N,)
        Joint acceleration, rad/s^2.
    z : ndarray, shape (3,)
        Unit axis direction in S (constant; equals S0 at theta = 0).
    percussion_offset_m : float
        d, m: known value, or initial value when estimated.
    estimate_percussion : bool
        Make d an unknown.
    estimate_bias : bool
        Make a constant bias change b (3,) an unknown.

    Returns
    -------
    CentreFit
        ``point`` = -r in S0 (m) with its covariance from the residuals.

    Raises
    ------
    RuntimeError
        If the program fails.
    """
    a_hat = np.asarray(a_hat, dtype=float)
    omega = np.asarray(omega, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    z = np.asarray(z, dtype=float)
    z = z / np.linalg.norm(z)
    n = a_hat.shape[0]
    q = percussion_weights(z)
    reg = direct_regressors(z, omega, alpha)  # (N, 3, 3)
    blocks = [reg.reshape(3 * n, 3)]
    names = ["r"] * 3
    if estimate_bias:
        blocks.append(np.tile(np.eye(3), (n, 1)))
        names += ["b"] * 3
    rhs = a_hat.reshape(-1).copy()
    if estimate_percussion:
        blocks.append((-(omega**2)[:, None] * q[None, :]).reshape(3 * n, 1))
        names += ["d"]
    else:
        rhs += percussion_offset_m * ((omega**2)[:, None] * q[None, :]).reshape(-1)
    a_mat = np.hstack(blocks)
    p = a_mat.shape[1]

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(p, "x")
    prog.Add2NormSquaredCost(a_mat, rhs, x)
    prog.AddLinearEqualityConstraint(np.concatenate([z, np.zeros(p - 3)])[None, :], [0.0], x)
    result = Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"direct centre fit failed: {result.get_solution_result()}")
    sol = result.GetSolution(x)
    r = sol[:3] - (sol[:3] @ z) * z

    # Covariance in the reduced, unconstrained parameterisation r = B rho.
    basis = tangent_basis(z)
    red = np.hstack([a_mat[:, :3] @ basis, a_mat[:, 3:]])
    res = rhs - a_mat @ sol
    dof = 3 * n - (p - 1)
    sigma2 = float(res @ res) / dof
    cov_red = sigma2 * np.linalg.inv(red.T @ red)
    cov_r = basis @ cov_red[:2, :2] @ basis.T
    bias = sol[3:6] if estimate_bias else None
    if estimate_percussion:
        d = float(sol[-1])
        d_std = float(np.sqrt(cov_red[-1, -1]))
    else:
        d, d_std = float(percussion_offset_m), None
    return CentreFit(
        point=-r,
        cov_point=cov_r,
        point_std_m=float(np.sqrt(np.trace(cov_r))),
        offset=r,
        percussion_offset_m=d,
        percussion_offset_std_m=d_std,
        bias_change=bias,
        residual_std=float(np.sqrt(sigma2)),
        n_samples=n,
        method="direct",
    )


def centre_direct(data, z, *, percussion_offset_m, estimate_percussion=False, estimate_bias=True):
    """:func:`fit_centre_direct` on a prepared dynamic test.

    Parameters
    ----------
    data : DynamicData
        From :func:`identification.joint_motion.prepare_dynamic`; the samples
        in ``[data.start, data.stop)`` where ``data.smooth`` holds are used.
    z : ndarray, shape (3,)
        Unit axis in S0.
    percussion_offset_m, estimate_percussion, estimate_bias
        As in :func:`fit_centre_direct`.

    Returns
    -------
    CentreFit
    """
    use = np.zeros(len(data.t), dtype=bool)
    use[data.start : data.stop] = True
    use &= data.smooth
    return fit_centre_direct(
        data.a_hat[use],
        data.omega[use],
        data.alpha[use],
        z,
        percussion_offset_m=percussion_offset_m,
        estimate_percussion=estimate_percussion,
        estimate_bias=estimate_bias,
    )
