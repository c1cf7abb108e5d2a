"""The whole-campaign fit's solver: Levenberg-damped Gauss-Newton on the
normal equations accumulated group by group, inside rounds of variance
components (each group's noise level from its own residuals) and robust
reweighting.

Why not ``scipy.optimize.least_squares``: each group's rows depend on a few
dozen of the unknowns, so J^T W J is accumulated block by block and the
whole Jacobian (10^5 rows by ~60 columns) is never held; the weights change
between rounds (variance components, IRLS), which least_squares takes only
as a new problem; the stopping rule is relative to each unknown's own
standard deviation (1 / sqrt(H_ii)), which no tolerance on |x| can state
when the unknowns mix rad, m, s and s^2/m; and the information H at the
solution is the one the covariance and the Cramer-Rao bound are built on.
Units: those of the unknowns (:mod:`triadcal.identification.campaign.unknowns`).
"""

from __future__ import annotations

import numpy as np


def robust_weights(wr, options):
    """IRLS weights of weighted residuals ``wr`` for the robust loss."""
    c = options.loss_scale
    a = np.abs(wr)
    if options.loss == "huber":
        return np.where(a <= c, 1.0, c / np.maximum(a, 1e-300))
    if options.loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + (a / c) ** 2)
    return np.ones_like(a)


#: Gauss-Newton stops when no unknown moves by more than this fraction of
#: its own standard deviation (assumption).
STEP_TOLERANCE = 1e-3

#: An undamped Gauss-Newton step within this fraction of every unknown's
#: standard deviation given the others (1 / sqrt(H_ii)) that raises the
#: cost is taken as the finite-difference Jacobian's limit: the fit ends
#: there (converged) instead of trying it again with more damping
#: (assumption).
STALL_TOLERANCE = 0.05


def gauss_newton(model, groups, x, sigma, robust, max_iterations):
    """Levenberg-damped Gauss-Newton: the solution, the steps taken and
    whether it converged (within ``max_iterations``)."""
    lam = 1e-6
    for it in range(1, max_iterations + 1):
        h, gvec, cost, _ = normal_equations(model, groups, x, sigma, robust)
        undetermined = undetermined_unknowns(h, model.layout.names())
        if undetermined:
            raise ValueError(
                "the campaign fit cannot determine "
                + ", ".join(undetermined)
                + ": the campaign's tests hold no information on them (a joint whose tests "
                "never move it, or a triad term no test's motion excites); identify with "
                "more tests, or with fit options that leave those terms out"
            )
        scale = np.sqrt(np.diag(h))
        undamped = -(inverse(h) @ gvec)
        # An undamped step this small is tried alone: if it does not lower
        # the cost, x is at the minimum as far as the Jacobian tells.
        stall = np.max(np.abs(undamped) * scale) < STALL_TOLERANCE
        while True:
            step = undamped if stall else np.linalg.solve(h + lam * np.diag(np.diag(h)), -gvec)
            cost_new = normal_equations(model, groups, x + step, sigma, robust, jacobian=False)[2]
            if cost_new <= cost or lam > 1e6 or stall:
                break
            lam *= 10
        if cost_new > cost:  # no step lowers the cost: at its minimum
            return x, it, True
        x = x + step
        lam = max(lam / 10, 1e-9)
        if np.max(np.abs(step) * scale) < STEP_TOLERANCE:
            return x, it, True
    return x, max_iterations, False


#: Smallest eigenvalue of the information matrix scaled to a unit diagonal,
#: relative to its largest, below which the unknowns along its eigenvector
#: are not determined (assumption: a million times the double's epsilon,
#: far below any poorly but truly determined combination).
UNDETERMINED_RATIO = 1e6 * np.finfo(float).eps


def undetermined_unknowns(h, names) -> list[str]:
    """Names of the unknowns the information ``h`` (c, c) does not
    determine: those with no information at all, and the leading ones of
    each combination along which the unit-diagonal-scaled ``h`` has an
    eigenvalue below UNDETERMINED_RATIO of its largest."""
    d = np.diag(h)
    bad = [names[i] for i in np.flatnonzero(~(np.isfinite(d) & (d > 0)))]
    if bad or not np.all(np.isfinite(h)):
        return bad or ["(non-finite information)"]
    s = 1.0 / np.sqrt(d)
    values, vectors = np.linalg.eigh(s[:, None] * h * s[None, :])
    for k in np.flatnonzero(values < UNDETERMINED_RATIO * values[-1]):
        v = np.abs(vectors[:, k])
        bad += [names[i] for i in np.flatnonzero(v > 0.3 * v.max()) if names[i] not in bad]
    return bad


def inverse(h):
    try:
        return np.linalg.inv(h)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(h)


def _weighted_gram(jac, w):
    """sum over rows r and axes k of w[r, k] jac[r, k, a] jac[r, k, b]: (c, c)."""
    flat = jac.reshape(-1, jac.shape[2])
    return (flat * np.ravel(w)[:, None]).T @ flat


def normal_equations(model, groups, x, sigma, robust, *, jacobian=True, white=False, linear=None):
    """J^T W J, -J^T W r, the cost; with ``white``, also the white-noise
    information of the unfiltered samples. ``linear`` (test -> the output of
    ``model.evaluate``) reuses residuals and Jacobians already evaluated at x."""
    size = model.layout.size
    h = np.zeros((size, size))
    h_white = np.zeros((size, size)) if white else None
    gvec = np.zeros(size)
    cost = 0.0
    for g in groups:
        if linear is not None:
            res, cols, jac, raw = linear[g.test]
        else:
            res, cols, jac, raw = model.evaluate(x, g, jacobian=jacobian)
        w = robust[g.test] / sigma[g.test] ** 2
        cost += float(np.sum(w * res * res))
        if not jacobian:
            continue
        idx = np.ix_(cols, cols)
        h[idx] += _weighted_gram(jac, w)
        gvec[cols] -= jac.reshape(-1, len(cols)).T @ (w * res).ravel()
        if white:
            h_white[idx] += _weighted_gram(raw, g.white_weights(raw.shape[:2]))
    for c, mean, std in model.priors():
        r = (mean - x[c]) / std
        cost += r * r
        h[c, c] += 1.0 / std**2
        gvec[c] -= r / std
        if white:
            h_white[c, c] += 1.0 / std**2
    return h, gvec, cost, h_white


def weighted_solution(model, groups, x, sigma, options, rounds):
    """``rounds`` of Gauss-Newton then variance components from ``x`` with
    each group's row noise ``sigma`` (test -> (R, 3), m/s^2, updated in
    place): the solution, the robust weights (test -> (R, 3)), the steps
    taken and whether the last round converged."""
    robust = {g.test: np.ones_like(sigma[g.test]) for g in groups}
    iterations = 0
    converged = False
    for _round in range(rounds):
        x, it, converged = gauss_newton(model, groups, x, sigma, robust, options.max_iterations)
        iterations += it
        for g in groups:  # variance components: each group's noise from its residuals
            wr = model.evaluate(x, g, jacobian=False)[0] / sigma[g.test]
            if options.loss != "linear":
                robust[g.test] = robust_weights(wr, options)
            w = robust[g.test]
            scale = np.sqrt(np.sum(w * wr * wr, axis=0) / np.maximum(np.sum(w, axis=0), 1.0))
            sigma[g.test] = sigma[g.test] * np.maximum(scale, 1e-3)
    return x, robust, iterations, converged
