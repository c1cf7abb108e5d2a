"""The whole-campaign fit's covariance: the sandwich H^-1 M H^-1 whose
meat M counts each group's noise correlation in time and its local level.

H is the information J^T W J (priors included); M = J^T W S T S W J with T
each group's stationary noise covariance (its cross-covariances between
axes up to the lags after which the residuals' autocorrelation stays
insignificant, Politis's rule, flat-top tapered) and S a dynamic test's
local noise level (the residuals' RMS about each row, relative to the
test's). T is measured from the residuals and corrected for what the fit
takes from them (:func:`long_run_meats`). Units: those of the unknowns
(:mod:`triadcal.identification.campaign.unknowns`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.fft import next_fast_len
from scipy.signal import fftconvolve

#: Politis's rule (Politis 2003, "Adaptive bandwidth choice", J. Nonparametric
#: Statistics 15, 517-533): the autocorrelation counts as insignificant below
#: c sqrt(log10(n) / n), c = 2, over K_n = max(5, sqrt(log10 n)) lags in a row.
POLITIS_C = 2.0
POLITIS_MIN_RUN = 5


def flat_top_lags(e, positions, max_lags):
    """Lags of the flat-top taper by Politis's empirical rule: 2 m, m the
    smallest lag after which every axis's autocorrelation of ``e`` (R, 3) on
    its grid ``positions`` (R,) stays below c sqrt(log10(R) / R) for
    K_R lags in a row, among the lags that pair at least half the rows
    (twice the last of those when it never does; Newey and West's
    4 (R/100)^(2/9) when they are too few to tell); at least 1, at most
    ``max_lags``."""
    n = positions.size
    top = int(min(max_lags + POLITIS_MIN_RUN, positions[-1]))
    if n < 4 or top < 1:
        return 1
    # Autocorrelation per pair of rows present, at the lags that pair at
    # least half the rows (beyond, a few pairs would decide).
    grid_e = _on_grid(e, positions)[:, :, None]
    present = _on_grid(np.ones((n, 1, 1)), positions)
    pairs = _lag_products(present, present, top)[:, 0, 0]
    top = int(np.flatnonzero(pairs >= 0.5 * n)[-1])
    acov = _lag_products(grid_e, grid_e, top)[:, [0, 1, 2], [0, 1, 2]] / pairs[: top + 1, None]
    rho = acov / np.maximum(acov[0], 1e-300)
    small = np.all(np.abs(rho) < POLITIS_C * np.sqrt(np.log10(n) / n), axis=1)
    run = max(POLITIS_MIN_RUN, int(np.ceil(np.sqrt(np.log10(n)))))
    if top < run + 1:
        # Too few lags to tell: Newey and West's rule, 4 (n / 100)^(2/9).
        return int(min(max(np.floor(4.0 * (n / 100.0) ** (2.0 / 9.0)), 1), max_lags))
    for m in range(0, top - run + 1):
        if np.all(small[m + 1 : m + 1 + run]):
            return int(min(max(2 * m, 1), max_lags))
    # Correlated as far as the rows tell: twice that far.
    return int(min(2 * top, max_lags))


#: Rounds of the residual-correlation correction of :func:`long_run_meats`
#: (assumption: each takes the remaining bias down by the share of the
#: residuals' variance the fit takes, a few per cent to a few tens).
CORRELATION_ROUNDS = 4


@dataclass
class ResidualBlock:
    """One group of residual rows for :func:`long_run_meats`.

    cols: the unknowns (indices) its rows depend on; b (R, 3, c): its
    Jacobian rows, each divided by its row's noise standard deviation; e
    (R, 3): its standardised residuals (residual / noise standard deviation);
    positions (R,) int: each row's place on an evenly spaced grid
    (increasing; gaps allowed); lags: the longest lag, in grid steps, of the
    residuals' correlation; scale (R, 3) or None: the noise's local standard
    deviation relative to its block's, s (the noise is s times a stationary
    one; None: 1)."""

    cols: list
    b: np.ndarray
    e: np.ndarray
    positions: np.ndarray
    lags: int
    scale: np.ndarray | None = None


def flat_top_taper(lags):
    """Weights w(l), l = 0 .. lags, of the long-run covariance: 1 up to half
    the lags, then down to 0 at ``lags + 1`` in a straight line (the
    trapezoidal flat-top of Politis and Romano: it takes nothing off a
    correlation shorter than half the window, unlike Bartlett's; the meat
    it gives is made positive semi-definite afterwards)."""
    lag = np.arange(lags + 1, dtype=float)
    half = 0.5 * (lags + 1)
    return np.clip((lags + 1 - lag) / half, 0.0, 1.0)


def _on_grid(rows, positions):
    size = int(positions[-1]) + 1
    out = np.zeros((size,) + rows.shape[1:])
    out[positions] = rows
    return out


def _lag_products(x, z, lags):
    """out[l, k, j] = sum_t sum_a x[t, k, a] z[t + l, j, a], l = 0 .. lags,
    for grids x, z (size, 3, c) (by FFT, zero-padded: no wrap-around)."""
    nfft = next_fast_len(x.shape[0] + lags + 1)
    fx = np.fft.rfft(x, nfft, axis=0)
    fz = np.fft.rfft(z, nfft, axis=0)
    return np.fft.irfft(np.einsum("fka,fja->fkj", fx.conj(), fz), nfft, axis=0)[: lags + 1]


def _correlated(grid_b, tau):
    """T b on the grid (size, 3, c): T the stationary covariance whose
    cross-covariances at lags 0 .. L are tau (L + 1, 3, 3), tau[l, k, j] =
    cov(e[t, k], e[t + l, j]), zero beyond."""
    out = np.zeros_like(grid_b)
    for k in range(3):
        for j in range(3):
            # kernel[i] = cov(e[t, k], e[t + l, j]) at l = i - lags
            kernel = np.concatenate([tau[:0:-1, j, k], tau[:, k, j]])
            out[:, k, :] += fftconvolve(grid_b[:, j, :], kernel[::-1, None], mode="same", axes=0)
    return out


def _prepared_block(blk, h_inv):
    """:func:`long_run_meats`'s working arrays of one block on its grid: its
    Jacobian where the noise enters the unknowns (grid_b, s b) and where the
    fit's share shows in the residuals (grid_r, b / s), the rows present,
    the pairs of rows at each lag, the residuals' stationary part's lag
    products (rho), u = (b / s) H^-1 and the first tau."""
    n = blk.positions.size
    lags = int(min(blk.lags, blk.positions[-1]))
    if blk.scale is None:
        grid_b = grid_r = _on_grid(blk.b, blk.positions)
        eps = blk.e
    else:
        s = blk.scale
        grid_b = _on_grid(blk.b * s[:, :, None], blk.positions)
        grid_r = _on_grid(blk.b / s[:, :, None], blk.positions)
        # A scale taken from these residuals is large where they are by
        # chance, so e / s reads less than the noise; its mean square is
        # kept at e's (which it equals when s is the noise's own).
        eps = blk.e / s
        eps = eps * np.sqrt(np.mean(blk.e**2, axis=0) / np.maximum(np.mean(eps**2, axis=0), 1e-300))
    present = _on_grid(np.ones((n, 1, 1)), blk.positions)
    grid_e = _on_grid(eps, blk.positions)[:, :, None]
    pairs = _lag_products(present, present, lags)[:, 0, 0]  # rows t with t + l present
    pairs = np.maximum(pairs, 1.0)[:, None, None]
    rho = _lag_products(grid_e, grid_e, lags) / n
    u = np.einsum("tka,ab->tkb", grid_r, h_inv[np.ix_(blk.cols, blk.cols)])
    return dict(
        blk=blk,
        grid_b=grid_b,
        grid_r=grid_r,
        present=present,
        pairs=pairs,
        rho=rho,
        u=u,
        tau=rho * n / pairs,
    )


def long_run_meats(blocks, h_inv, prior_information):
    """The sandwich's meat from every block's residual correlation, corrected
    for what the fit takes from the residuals.

    Parameters
    ----------
    blocks : list of ResidualBlock
    h_inv : ndarray (c, c)
        Inverse of the information J^T W J + priors of all unknowns.
    prior_information : ndarray (c,)
        The priors' information 1 / std^2 on the diagonal (0: none).

    Returns
    -------
    meat : ndarray (c, c)
        sum over blocks of (s b)^T T (s b), T the block's stationary noise
        covariance with cross-covariances tau_kj(l) up to its lags,
        flat-top tapered (:func:`flat_top_taper`; made positive
        semi-definite), s its local noise scale, plus the priors'
        information.
    long_run_ratio : list of ndarray (3,)
        Per block and axis, sum_l w(l) tau_kk(l) / tau_kk(0): 1 for white
        noise, rows per independent one for correlated noise.

    The residuals' own cross-covariances rho_kj(l) = sum_t e[t, k] e[t + l,
    j] / R understate the noise's: the fit takes from them what its unknowns
    can explain, most of all for unknowns that only one block's rows see (a
    dynamic test's point and bias change, a static test's direction), whose
    scores sum to zero at the solution (which is also why a Newey-West sum
    over the scores would miss most of their variance). Their expectation is
    linear in the noise's covariance T: with u = b H^-1 and C the
    covariance of the unknowns, E[r r^T] = T - T b u^T - u b^T T + b C b^T.
    tau is the covariance for which that expectation gives the measured
    rho (a fixed point, ``CORRELATION_ROUNDS`` rounds, C updated with the
    meats), and the meat is computed with tau. With a local scale s the
    same holds for the stationary part e / s, with s b in place of b where
    the noise enters the unknowns and b / s where the fit's share shows.
    """
    prepared = [_prepared_block(blk, h_inv) for blk in blocks]

    def meat_of(tau_of):
        meat = np.diag(np.asarray(prior_information, dtype=float))
        ys = []
        for item in prepared:
            y = _correlated(item["grid_b"], tau_of(item)) * item["present"]
            m = np.einsum("tka,tkb->ab", item["grid_b"], y)
            meat[np.ix_(item["blk"].cols, item["blk"].cols)] += 0.5 * (m + m.T)
            ys.append(y)
        return meat, ys

    for _round in range(CORRELATION_ROUNDS):
        # The working noise covariance (tau up to the lags, untapered) and
        # the unknowns' covariance it gives ...
        meat, ys = meat_of(lambda item: item["tau"])
        cov = h_inv @ meat @ h_inv
        for item, y in zip(prepared, ys):
            blk, grid_r, tau = item["blk"], item["grid_r"], item["tau"]
            lags = tau.shape[0] - 1
            bc = np.einsum("tka,ab->tkb", grid_r, cov[np.ix_(blk.cols, blk.cols)])
            # ... what the fit takes from the residuals' lag products ...
            taken = (
                _lag_products(item["u"], y, lags)
                + _lag_products(y, item["u"], lags)
                - _lag_products(bc, grid_r, lags)
            )
            n = blk.positions.size
            expected = (tau * item["pairs"] - taken) / n
            # ... and tau moved until what it would leave is what was measured.
            item["tau"] = tau + (item["rho"] - expected) * n / item["pairs"]
    for item in prepared:
        item["taper"] = flat_top_taper(item["tau"].shape[0] - 1)[:, None, None]
    meat, _ = meat_of(lambda item: item["taper"] * item["tau"])
    ratios = []
    for item in prepared:
        tapered = item["taper"] * item["tau"]
        diag = tapered[0, [0, 1, 2], [0, 1, 2]]
        lr = diag + 2.0 * np.sum(tapered[1:, [0, 1, 2], [0, 1, 2]], axis=0)
        ratios.append(np.maximum(lr / np.maximum(diag, 1e-300), 1e-3))
    # A tau off positive-definiteness by its estimate's noise: no negative variance.
    vals, vecs = np.linalg.eigh(0.5 * (meat + meat.T))
    return (vecs * np.maximum(vals, 0.0)) @ vecs.T, ratios


def long_run_information(model, groups, linear, sigma, robust, h_inv, options):
    """The sandwich's meat (:func:`long_run_meats`) of every group's residual
    rows, priors counted as they are; and each group's long-run ratio per
    axis (test name -> (3,)). ``linear``: test -> the model's evaluation at
    the solution (residuals, columns, Jacobian); ``sigma``, ``robust``:
    test -> each row's noise std (m/s^2) and robust weight; ``h_inv``: the
    information's inverse; ``options``: CampaignFitOptions."""
    blocks = []
    for g in groups:
        res, cols, jac, _ = linear[g.test]
        root = np.sqrt(robust[g.test]) / sigma[g.test]
        e = res * root
        positions = g.positions()
        width = g.local_noise_width(options)
        scale = None if width is None else local_noise_scale(e, positions, width)
        lags = g.fixed_correlation_lags(options)
        if lags is None:
            # Slow drifts (a triad's bias and temperature over a ten-minute
            # static test, model errors that repeat with a dynamic test's
            # motion) correlate rows far apart; a fixed window would count
            # them as independent: the residuals decide, at most the group.
            standard = e if scale is None else e / scale
            lags = flat_top_lags(standard, positions, max(1, int(positions[-1])))
        blocks.append(
            ResidualBlock(
                cols=list(cols),
                b=jac * root[:, :, None],
                e=e,
                positions=positions,
                lags=lags,
                scale=scale,
            )
        )
    prior = np.zeros(model.layout.size)
    for c, _mean, std in model.priors():
        prior[c] += 1.0 / std**2
    meat, ratios = long_run_meats(blocks, h_inv, prior)
    return meat, {g.test: r for g, r in zip(groups, ratios)}


#: Smallest local noise scale, relative to the test's (assumption: a tenth,
#: so that e / s stays bounded on a stretch with almost no residual).
LOCAL_NOISE_FLOOR = 0.1


def local_noise_scale(e, positions, width):
    """The noise's standard deviation about each row relative to the
    block's, s (R, 3): the root of the standardised residuals' ``e`` (R, 3)
    mean square over ``width`` grid steps about the row (rows at
    ``positions`` (R,), increasing grid steps; gaps allowed), divided by its
    mean over the rows, at least LOCAL_NOISE_FLOOR. A dynamic test's
    residual grows with the motion (vibration, the encoders' smoothing of
    fast joints, held joints' quantised readings), where the rows that fix
    the point lie: a stationary noise would spread it over the rest."""
    box = np.ones(width) / width
    present = _on_grid(np.ones((positions.size, 1)), positions)
    square = _on_grid(e * e, positions)
    total = fftconvolve(square, box[:, None], mode="same", axes=0)[positions]
    count = fftconvolve(present, box[:, None], mode="same", axes=0)[positions]
    local = np.maximum(total, 0.0) / np.maximum(count, 1e-12)
    local /= np.maximum(np.mean(local, axis=0), 1e-300)
    return np.sqrt(np.maximum(local, LOCAL_NOISE_FLOOR**2))
