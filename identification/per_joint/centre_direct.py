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

from triadcal.identification.per_joint.centre_fit import CentreFit, percussion_weights
from triadcal.identification.static.axis_direction import tangent_basis
from triadcal.kinematics.transforms import skew


def direct_regressors(z, omega, alpha):
    """Per-sample regressor of r: (alpha [z]x + omega^2 (z z^T - I)), shape (N, 3, 3)."""
    z = np.asarray(z, dtype=float)
    zx = skew(z)
    zz = np.outer(z, z) - np.eye(3)
    return alpha[:, None, None] * zx + (omega**2)[:, None, None] * zz


@dataclass(frozen=True)
class DirectOptions:
    """Options of the direct fit (:func:`fit_centre_direct`).

    Attributes
    ----------
    estimate_percussion : bool
        Make the percussion offset d an unknown.
    estimate_bias : bool
        Make a constant bias change b (3,), m/s^2 in S, an unknown.
    """

    estimate_percussion: bool = False
    estimate_bias: bool = True


def fit_centre_direct(a_hat, omega, alpha, z, *, percussion_offset_m, options=DirectOptions()):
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
    options : DirectOptions

    Returns
    -------
    CentreFit
        ``point`` = -r in S0 (m) with its covariance from the residuals.

    Raises
    ------
    RuntimeError
        If the program fails.
    """
    estimate_percussion, estimate_bias = options.estimate_percussion, options.estimate_bias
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


def centre_direct(data, z, *, percussion_offset_m, options=DirectOptions()):
    """:func:`fit_centre_direct` on a prepared dynamic test.

    Parameters
    ----------
    data : DynamicData
        From :func:`triadcal.identification.motion.joint_motion.prepare_dynamic`; the samples
        in ``[data.start, data.stop)`` where ``data.smooth`` holds are used.
    z : ndarray, shape (3,)
        Unit axis in S0.
    percussion_offset_m : float
        d, m.
    options : DirectOptions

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
        options=options,
    )
