"""Direction of a joint axis from the static test (Canepa et al., sec. 2.1, 4).

While joint i turns by theta (rad, from q_ref) and the other joints are held,
gravity is fixed in S0 and the sensor frame S turns by +theta about the unit
axis z (constant in S). The triad at rest therefore reads

    s(theta) = c + Rot(z, -theta) u,     u . z = 0,

with c = (z.s) z + bias (m/s^2) and |u| = g sin(angle between z and
vertical). Two fits are offered:

* :func:`fit_axis_unit_norm` -- the paper's: minimise sum (z.s_i - c)^2
  subject to z.z = 1 (eq. 3, sec. 4), a Drake MathematicalProgram, started
  from and cross-checked against the smallest eigenvector of the centred
  scatter matrix (:func:`eigen_axis`);
* :func:`fit_static_model` -- uses the encoder angles too: s_i = c +
  Rot(z, -theta_i) u, nonlinear least squares with z.z = 1 and z.u = 0, a
  MathematicalProgram. The result is the static model that predicts gravity
  plus bias at any encoder angle (needed by the centre-of-rotation fits).

Sign of z: positive counts turn the distal links right-handedly about z, so
the gravity vector seen in S turns by -theta; the sign is the one for which
the rotation model with -theta fits better (:func:`orient_axis`).

Units and frames: s in m/s^2 in S (equal to S0 at theta = 0), theta in rad,
z a unit vector in S0. Covariances come from the residuals and the Jacobian
of the fit, with z's error expressed in its tangent plane (2x2, rad^2) and as
a scalar standard deviation sqrt(trace) in rad (the RMS angle error).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions

from triadcal.kinematics.transforms import angle_between, rotation_about

#: Eigen-solution and program may disagree by this much (rad) before a
#: warning (assumption: far above solver tolerance, far below any noise).
AGREEMENT_TOL_RAD = 1e-6


def tangent_basis(z):
    """Two unit vectors (3, 2) spanning the plane perpendicular to unit ``z``.

    The first is the direction of the S x axis orthogonal to z (the paper's
    x_w, sec. 2.1), or of the y axis when x is nearly parallel to z; the second
    is z x first.
    """
    z = np.asarray(z, dtype=float)
    e = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = e - (e @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x)])


def eigen_axis(s):
    """Smallest eigenvector of the centred scatter matrix of ``s``.

    Parameters
    ----------
    s : ndarray, shape (N, 3)
        Mean specific forces, m/s^2 in S.

    Returns
    -------
    z : ndarray, shape (3,)
        Unit normal of the best plane through the points (sign arbitrary).
    c : float
        z . mean(s), m/s^2.
    """
    s = np.asarray(s, dtype=float)
    m = s.mean(axis=0)
    d = s - m
    w, v = np.linalg.eigh(d.T @ d)
    z = v[:, 0]
    return z, float(z @ m)


def _rotation_fit_linear(z, s, theta):
    """Given z, least squares for c (3) and u (u perp z): returns c, u, ssr."""
    b = tangent_basis(z)
    n = len(theta)
    cos, sin = np.cos(theta), np.sin(theta)
    # s_i = c + cos_i u - sin_i (z x u), u = b a
    zb = np.cross(z, b.T).T  # (3, 2): z x b_j
    a_mat = np.zeros((3 * n, 5))
    a_mat[:, :3] = np.tile(np.eye(3), (n, 1))
    blk = cos[:, None, None] * b[None] - sin[:, None, None] * zb[None]
    a_mat[:, 3:] = blk.reshape(3 * n, 2)
    x, *_ = np.linalg.lstsq(a_mat, s.reshape(-1), rcond=None)
    res = s.reshape(-1) - a_mat @ x
    return x[:3], b @ x[3:], float(res @ res)


def orient_axis(z, s, theta):
    """Choose the sign of ``z`` from the direction in which s turns.

    Positive counts turn the distal links right-handedly about z, so the
    gravity seen in S turns by -theta about z. Returns +z or -z, whichever
    makes s_i = c + Rot(z, -theta_i) u fit better.

    Parameters
    ----------
    z : ndarray, shape (3,)
        Unit axis, either sign.
    s : ndarray, shape (N, 3)
        Mean specific forces, m/s^2 in S.
    theta : ndarray, shape (N,)
        Joint angles, rad.

    Returns
    -------
    ndarray, shape (3,)
    """
    z = np.asarray(z, dtype=float)
    _, _, plus = _rotation_fit_linear(z, s, theta)
    _, _, minus = _rotation_fit_linear(-z, s, theta)
    return z if plus <= minus else -z


@dataclass
class AxisFit:
    """Result of the paper's unit-norm plane fit.

    Attributes
    ----------
    direction : ndarray, shape (3,)
        Unit axis z in S0 (sign from the encoder angles when given).
    offset : float
        c = z . s, the constant component of gravity + bias along z, m/s^2.
    cov_tangent : ndarray, shape (2, 2)
        Covariance of z's error in the basis ``tangent``, rad^2.
    tangent : ndarray, shape (3, 2)
        Orthonormal basis of the plane perpendicular to z.
    std_rad : float
        sqrt(trace(cov_tangent)): RMS angular error of z, rad.
    residual_std : float
        Standard deviation of the residuals z.s_i - c, m/s^2.
    eigen_direction : ndarray, shape (3,)
        The eigen-solution, signed like ``direction``.
    eigen_disagreement_rad : float
        Angle between program and eigen-solution, rad.
    solver : str
    """

    direction: np.ndarray
    offset: float
    cov_tangent: np.ndarray
    tangent: np.ndarray
    std_rad: float
    residual_std: float
    eigen_direction: np.ndarray
    eigen_disagreement_rad: float
    solver: str

    @property
    def cov(self):
        """Covariance of z, 3x3 (rank 2), in S0, rad^2."""
        return self.tangent @ self.cov_tangent @ self.tangent.T


def _snopt_options():
    opts = SolverOptions()
    sid = SnoptSolver.id()
    opts.SetOption(sid, "Major optimality tolerance", 1e-9)
    opts.SetOption(sid, "Major feasibility tolerance", 1e-12)
    return opts


def fit_axis_unit_norm(s, theta=None):
    """The paper's axis fit: min sum (z.s_i - c)^2 s.t. z.z = 1.

    A Drake MathematicalProgram solved with SNOPT, started from the
    eigen-solution (:func:`eigen_axis`); a warning is issued when the two
    disagree by more than ``AGREEMENT_TOL_RAD``.

    Parameters
    ----------
    s : ndarray, shape (N, 3)
        Mean specific force of each still window, m/s^2 in S.
    theta : ndarray, shape (N,), optional
        Joint angles of the windows, rad from q_ref; when given the sign of z
        is fixed by :func:`orient_axis`, otherwise it is arbitrary.

    Returns
    -------
    AxisFit

    Raises
    ------
    RuntimeError
        If the program fails.
    """
    s = np.asarray(s, dtype=float)
    n = s.shape[0]
    if n < 4:
        raise ValueError(
            f"need at least 4 still windows to fit an axis with its covariance, got {n}"
        )
    z0, _ = eigen_axis(s)
    if theta is not None:
        z0 = orient_axis(z0, s, np.asarray(theta, dtype=float))
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(3, "z")
    c = prog.NewContinuousVariables(1, "c")
    # The data are centred (c' = c - z.mean(s)) and the cost divided by the
    # scatter's trace so that SNOPT sees an O(1), well-rounded cost.
    mean = s.mean(axis=0)
    sc = s - mean
    scale = 1.0 / np.sqrt(max(float(np.sum(sc * sc)), np.finfo(float).tiny))
    prog.Add2NormSquaredCost(
        scale * np.hstack([sc, -np.ones((n, 1))]), np.zeros(n), np.concatenate([z, c])
    )
    prog.AddConstraint(sum(z[k] * z[k] for k in range(3)) == 1.0)
    prog.SetInitialGuess(z, z0)
    prog.SetInitialGuess(c, [0.0])  # the centred c' is 0 at the eigen-solution
    solver = SnoptSolver()
    result = solver.Solve(prog, None, _snopt_options())
    info = result.get_solver_details().info
    # SNOPT info 3/41: the start (the eigen-solution) could not be improved;
    # accepted because the eigen cross-check below bounds the answer.
    if not result.is_success() and info not in (3, 41):
        raise RuntimeError(
            f"unit-norm axis fit failed: {result.get_solution_result()} (SNOPT info {info})"
        )
    zs = result.GetSolution(z)
    zs = zs / np.linalg.norm(zs)
    if zs @ z0 < 0:
        zs = -zs
    cs = float(result.GetSolution(c)[0]) + float(zs @ mean)
    dis = angle_between(zs, z0)
    if dis > AGREEMENT_TOL_RAD:
        warnings.warn(
            f"unit-norm program and eigen-solution disagree by {dis:.3g} rad", stacklevel=2
        )
    # Covariance: residual e_i = z.s_i - c; parameters (tangent delta (2), c).
    b = tangent_basis(zs)
    res = s @ zs - cs
    dof = n - 3
    sigma2 = float(res @ res) / dof
    jac = np.hstack([s @ b, -np.ones((n, 1))])
    cov = sigma2 * np.linalg.inv(jac.T @ jac)
    ct = cov[:2, :2]
    return AxisFit(
        direction=zs,
        offset=cs,
        cov_tangent=ct,
        tangent=b,
        std_rad=float(np.sqrt(np.trace(ct))),
        residual_std=float(np.sqrt(sigma2)),
        eigen_direction=z0,
        eigen_disagreement_rad=dis,
        solver=result.get_solver_id().name(),
    )


@dataclass
class StaticModel:
    """Gravity + bias seen by the triad at rest, as a function of the joint angle.

    s(theta) = c + Rot(z, -theta) u, u . z = 0.

    Attributes
    ----------
    direction : ndarray, shape (3,)
        Unit axis z in S0.
    c : ndarray, shape (3,)
        Constant part (m/s^2 in S): gravity's component along z plus bias.
    u : ndarray, shape (3,)
        Part of gravity perpendicular to z at theta = 0, m/s^2 in S0.
    cov_tangent : ndarray, shape (2, 2)
        Covariance of z's error in the basis ``tangent``, rad^2.
    tangent : ndarray, shape (3, 2)
    std_rad : float
        sqrt(trace(cov_tangent)), rad.
    cov_params : ndarray, shape (7, 7)
        Covariance of (z tangent (2), c (3), u tangent coordinates (2)).
    residual_std : float
        Per-axis residual standard deviation, m/s^2.
    solver : str
    """

    direction: np.ndarray
    c: np.ndarray
    u: np.ndarray
    cov_tangent: np.ndarray
    tangent: np.ndarray
    std_rad: float
    cov_params: np.ndarray
    residual_std: float
    solver: str

    @property
    def cov(self):
        """Covariance of z, 3x3 (rank 2), in S0, rad^2."""
        return self.tangent @ self.cov_tangent @ self.tangent.T

    def predict(self, theta):
        """Specific force at rest (gravity + bias), m/s^2 in S.

        Parameters
        ----------
        theta : float or ndarray, shape (K,)
            Joint angle from q_ref, rad.

        Returns
        -------
        ndarray, shape (3,) or (K, 3)
        """
        th = np.asarray(theta, dtype=float)
        zu = np.cross(self.direction, self.u)
        return self.c + np.cos(th)[..., None] * self.u - np.sin(th)[..., None] * zu


#: A static fit whose axis std exceeds this tells no axis (assumption:
#: 50 mrad, about the error of the dynamic test's own estimate,
#: triadcal.identification.per_joint.dynamic_axis; a static test that sees gravity turn gives
#: hundredths of a mrad). Such a test is given `untold_static_model`.
STATIC_AXIS_UNTOLD_RAD = 0.05


def untold_static_model(s, theta) -> StaticModel:
    """The static model of a test that tells no axis (gravity turns by too
    little about it for :func:`fit_static_model` to converge, or to give an
    axis std under STATIC_AXIS_UNTOLD_RAD: an axis along gravity): the
    eigen-axis of the windows' scatter, oriented by :func:`orient_axis`,
    with c and u fitted at it and an axis standard
    deviation of pi rad, i.e. no information.

    Parameters and units as :func:`fit_static_model`.
    """
    s = np.asarray(s, dtype=float)
    theta = np.asarray(theta, dtype=float)
    z = orient_axis(_unit(eigen_axis(s)[0]), s, theta)
    c, u, _ = _rotation_fit_linear(z, s, theta)
    residual = s - (c + np.cos(theta)[:, None] * u - np.sin(theta)[:, None] * np.cross(z, u))
    no_axis = np.pi**2 / 2.0  # per tangent direction: std sqrt(2 * no_axis) = pi
    return StaticModel(
        direction=z,
        c=c,
        u=u,
        cov_tangent=no_axis * np.eye(2),
        tangent=tangent_basis(z),
        std_rad=float(np.pi),
        cov_params=np.diag([no_axis, no_axis, *np.full(5, np.inf)]),
        residual_std=float(np.sqrt(np.mean(residual**2))),
        solver="none",
    )


def _static_residual(params, z0, b0, s, theta):
    """Residuals (3N,) of the static model in a minimal parameterisation."""
    dz, c, a = params[:2], params[2:5], params[5:7]
    rot = (
        rotation_about(_unit(b0 @ dz), np.linalg.norm(dz)) if np.linalg.norm(dz) > 0 else np.eye(3)
    )
    z = rot @ z0
    u = rot @ (b0 @ a)
    zu = np.cross(z, u)
    pred = c + np.cos(theta)[:, None] * u - np.sin(theta)[:, None] * zu
    return (s - pred).reshape(-1)


def _static_jacobian(p0, z0, b0, s, theta):
    """Central-difference Jacobian (3N, 7) of :func:`_static_residual`."""
    r0 = _static_residual(p0, z0, b0, s, theta)
    jac = np.empty((r0.size, 7))
    for k in range(7):
        h = 1e-6 * max(1.0, abs(p0[k]))
        dp = np.zeros(7)
        dp[k] = h
        jac[:, k] = (
            _static_residual(p0 + dp, z0, b0, s, theta)
            - _static_residual(p0 - dp, z0, b0, s, theta)
        ) / (2 * h)
    return jac


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _solve_static_program(s, theta, z_init, c_init, u_init):
    """The MathematicalProgram of :func:`fit_static_model` from the start
    (z_init, c_init, u_init): returns z (unit), c, u (u perp z; m/s^2 in S)
    and the solver's result."""
    n = s.shape[0]
    cos, sin = np.cos(theta), np.sin(theta)
    # Sufficient statistics of sum |s_i - c - cos_i u + sin_i (z x u)|^2,
    # with s centred (the program's c is c - mean(s)) to limit cancellation.
    mean = s.mean(axis=0)
    sc_ = s - mean
    ss = float(np.sum(sc_ * sc_))
    sum_s = sc_.sum(axis=0)
    sum_cs = cos @ sc_
    sum_ss = sin @ sc_
    scc, sss, sc, sn = float(cos @ cos), float(sin @ sin), float(cos.sum()), float(sin.sum())

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(3, "z")
    c = prog.NewContinuousVariables(3, "c")
    u = prog.NewContinuousVariables(3, "u")
    w = [z[1] * u[2] - z[2] * u[1], z[2] * u[0] - z[0] * u[2], z[0] * u[1] - z[1] * u[0]]

    def dot(a, b):
        return sum(a[k] * b[k] for k in range(3))

    cost = (
        ss
        + n * dot(c, c)
        + scc * dot(u, u)
        + sss * dot(w, w)
        - 2 * dot(c, sum_s)
        - 2 * dot(u, sum_cs)
        + 2 * dot(w, sum_ss)
        + 2 * sc * dot(c, u)
        - 2 * sn * dot(c, w)
    )
    # Cost divided by the centred scatter: O(1) data, tiny optimum.
    prog.AddCost(cost / max(ss, np.finfo(float).tiny))
    prog.AddConstraint(dot(z, z) == 1.0)
    prog.AddConstraint(dot(z, u) == 0.0)
    prog.SetInitialGuess(z, z_init)
    prog.SetInitialGuess(c, c_init - mean)
    prog.SetInitialGuess(u, u_init)
    result = SnoptSolver().Solve(prog, None, _snopt_options())
    info = result.get_solver_details().info
    # SNOPT info 3 ("requested accuracy could not be achieved") and 41
    # ("current point cannot be improved") happen when the start is already
    # at the optimum to rounding; the Gauss-Newton polish below then checks
    # first-order optimality itself.
    if not result.is_success() and info not in (3, 41):
        raise RuntimeError(
            f"static model fit failed: {result.get_solution_result()} (SNOPT info {info})"
        )
    zs = _unit(result.GetSolution(z))
    cs = result.GetSolution(c) + mean
    us = result.GetSolution(u)
    return zs, cs, us - (us @ zs) * zs, result


def fit_static_model(s, theta, z_init=None):
    """Fit s_i = c + Rot(z, -theta_i) u with z.z = 1, z.u = 0.

    Nonlinear least squares as a Drake MathematicalProgram (SNOPT), started
    from the eigen-solution (or ``z_init``) with the sign chosen by
    :func:`orient_axis` and c, u from the linear fit at that z.

    The program's solution is then checked, and polished where needed, by
    Gauss-Newton steps in a minimal parameterisation (a chart of the sphere
    about the current z, re-centred after every step), whose Jacobian gives
    the covariance. The loop is hand-written rather than
    ``scipy.optimize.least_squares`` for its stopping rule: it stops,
    without taking the step, once the next step would turn z by no more
    than a thousandth of z's own standard deviation (or 1e-12 rad), and
    raises when ten steps do not get there; least_squares' tolerances are
    relative to the parameters, the cost or the gradient, not to one
    unknown's std, and it takes its last step. On the behaviour
    fingerprint's 28 static tests (benchmarks/fingerprint.py) the loop takes
    no step and returns the program's solution; least_squares ("lm", xtol =
    ftol = gtol = machine epsilon) from there turned z by up to 6.5e-9 rad
    and moved c by up to 3.9e-7 m/s^2, and the fingerprint's calibration
    numbers by up to 3.7e-5 m (a DH offset, double-integration method;
    7.6e-9 rad with the direct method), against its 1e-12.

    Parameters
    ----------
    s : ndarray, shape (N, 3)
        Mean specific force of each still window, m/s^2 in S.
    theta : ndarray, shape (N,)
        Joint angles, rad from q_ref.
    z_init : ndarray, shape (3,), optional
        Initial axis.

    Returns
    -------
    StaticModel
    """
    s = np.asarray(s, dtype=float)
    theta = np.asarray(theta, dtype=float)
    n = s.shape[0]
    if n < 4:
        raise ValueError(f"need at least 4 still windows to fit the static model, got {n}")
    if z_init is None:
        z_init, _ = eigen_axis(s)
    z_init = orient_axis(_unit(np.asarray(z_init, dtype=float)), s, theta)
    c_init, u_init, _ = _rotation_fit_linear(z_init, s, theta)

    zs, cs, us, result = _solve_static_program(s, theta, z_init, c_init, u_init)
    info = result.get_solver_details().info

    # Gauss-Newton steps in a minimal parameterisation about the program's
    # solution: they polish it until a step would turn z by less than the
    # limit below (that step is not taken, so c and u stay where the program
    # or the last step left them), and their Jacobian gives the covariance.
    # Converged when the last step turns z by less than a thousandth of z's
    # own standard deviation (or 1e-12 rad): an absolute limit alone fails on
    # short, noisy tests where rounding moves z by more.
    for _ in range(10):
        b0 = tangent_basis(zs)
        p0 = np.concatenate([[0.0, 0.0], cs, b0.T @ us])
        r0 = _static_residual(p0, zs, b0, s, theta)
        jac = _static_jacobian(p0, zs, b0, s, theta)
        step, *_ = np.linalg.lstsq(jac, -r0, rcond=None)
        dof = r0.size - 7
        sigma2 = float(r0 @ r0) / dof
        cov = sigma2 * np.linalg.inv(jac.T @ jac)
        ct = cov[:2, :2]
        turn = float(np.linalg.norm(step[:2]))
        if turn <= max(1e-3 * float(np.sqrt(np.trace(ct))), 1e-12):
            break
        p1 = p0 + step
        dz = b0 @ p1[:2]
        rot = rotation_about(_unit(dz), np.linalg.norm(dz)) if np.linalg.norm(dz) > 0 else np.eye(3)
        zs, cs, us = rot @ zs, p1[2:5], rot @ (b0 @ p1[5:7])
    else:
        raise RuntimeError(
            f"static model fit did not converge: last Gauss-Newton step turns z by "
            f"{turn:.3g} rad (SNOPT info {info})"
        )
    return StaticModel(
        direction=zs,
        c=cs,
        u=us,
        cov_tangent=ct,
        tangent=b0,
        std_rad=float(np.sqrt(np.trace(ct))),
        cov_params=cov,
        residual_std=float(np.sqrt(sigma2)),
        solver=result.get_solver_id().name(),
    )


@dataclass
class GravityPredictor:
    """Gravity + bias at rest as a free ellipse in the joint angle.

    s(theta) = c + cos(theta) a + sin(theta) b, with c, a, b in R^3 free (a
    linear least-squares fit). The rotation model of :class:`StaticModel` is
    the special case a = u, b = -z x u; the free form also absorbs any linear
    distortion of the triad (scale-factor errors, axis misalignment; QA700:
    < 2 mrad, Canepa et al. Table 1), which turns the circle into an ellipse.
    It only predicts; the axis comes from the rotation model.

    Attributes
    ----------
    c, a, b : ndarray, shape (3,)
        m/s^2 in S.
    residual_std : float
        Per-axis residual standard deviation, m/s^2.
    """

    c: np.ndarray
    a: np.ndarray
    b: np.ndarray
    residual_std: float

    def predict(self, theta):
        """Specific force at rest (m/s^2 in S) at joint angle(s) ``theta`` (rad)."""
        th = np.asarray(theta, dtype=float)
        return self.c + np.cos(th)[..., None] * self.a + np.sin(th)[..., None] * self.b


def fit_gravity_predictor(s, theta):
    """Linear least-squares :class:`GravityPredictor` from still windows.

    Parameters
    ----------
    s : ndarray, shape (N, 3)
        Mean specific forces, m/s^2 in S.
    theta : ndarray, shape (N,)
        Joint angles, rad from q_ref.

    Returns
    -------
    GravityPredictor
    """
    s = np.asarray(s, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if s.shape[0] < 4:
        raise ValueError(
            f"need at least 4 still windows for the gravity predictor, got {s.shape[0]}"
        )
    x = np.column_stack([np.ones_like(theta), np.cos(theta), np.sin(theta)])
    coef, *_ = np.linalg.lstsq(x, s, rcond=None)
    res = s - x @ coef
    sigma = float(np.sqrt(np.sum(res * res) / max(1, res.size - 9)))
    return GravityPredictor(c=coef[0], a=coef[1], b=coef[2], residual_std=sigma)
