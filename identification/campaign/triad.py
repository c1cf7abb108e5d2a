"""The triad's part of the whole-campaign model: its readings of the
specific force at its centres of percussion, and their analytic Jacobian.

Accelerometer k reads

    y_k = b_k + db_k(test) + cb_k dT + u_k + sum_{i<=j} Q_kij u_i u_j,
    u_k = (1 + cs_k dT) L_k . f_k,

and a dynamic test reads (1 + kappa d^2/dt^2) y_k
(:mod:`triadcal.identification.campaign.fit` gives the model whole).
Each triad unknown block (b, L, K2, bT, sT, db:test, kappa) owns its
Jacobian columns here. Units: m/s^2, s^2/m, degC, s^2.
"""

from __future__ import annotations

import numpy as np

from triadcal.identification.campaign.options import SECOND_ORDER_TERMS
from triadcal.identification.campaign.unknowns import UnknownBlock

#: (i, j) of the monomials u_i u_j, in the order of Q's columns.
SYMMETRIC_PAIRS = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]

#: Monomials (indices into SYMMETRIC_PAIRS) of reading k in the
#: ``pendulous`` model: u_k^2, and u_k times each cross-axis component.
PENDULOUS = [[0, 3, 4], [1, 3, 5], [2, 4, 5]]


def monomials(u):
    """u_x^2, u_y^2, u_z^2, u_x u_y, u_x u_z, u_y u_z of u (N, 3): (N, 6)."""
    return np.stack([u[:, i] * u[:, j] for i, j in SYMMETRIC_PAIRS], axis=1)


def monomial_slopes(u):
    """d monomial_m / d u_i (N, 6, 3)."""
    out = np.zeros((u.shape[0], 6, 3))
    for m, (i, j) in enumerate(SYMMETRIC_PAIRS):
        out[:, m, i] += u[:, j]
        out[:, m, j] += u[:, i]
    return out


def symmetric(p):
    """The symmetric (3, 3) matrix of the six elements ``p`` (SYMMETRIC_PAIRS order)."""
    m = np.zeros((3, 3))
    for (i, j), v in zip(SYMMETRIC_PAIRS, p):
        m[i, j] += v
        if i != j:
            m[j, i] += v
    return m


def second_derivative(a, h):
    """Central second difference of ``a`` (N, ...) along axis 0, sampled
    every ``h`` s (per s^2; the end rows repeat their neighbours')."""
    out = np.empty_like(a)
    out[1:-1] = (a[2:] - 2.0 * a[1:-1] + a[:-2]) / (h * h)
    out[0], out[-1] = out[1], out[-2]
    return out


def triad_blocks(options, thermal):
    """The triad's unknown blocks for ``options`` (CampaignFitOptions):
    bias, gain, second order and (``thermal``: the temperature is logged)
    the thermal coefficients. The response curvature and the bias changes
    are added by the model, which knows the tests."""
    out = [UnknownBlock("b", 3)]
    if options.gain:
        out.append(UnknownBlock("L", 6, prior_std=options.gain_prior_std))
    if options.second_order != "none":
        size = SECOND_ORDER_TERMS[options.second_order]
        out.append(UnknownBlock("K2", size, prior_std=options.second_order_prior_std))
    if thermal:
        out.append(UnknownBlock("bT", 3, prior_std=options.thermal_bias_prior_std))
        out.append(UnknownBlock("sT", 3, prior_std=options.thermal_scale_prior_std))
    return out


class Triad:
    """The triad's readings and their Jacobian, on the unknown ``layout``
    (a :class:`~triadcal.identification.campaign.unknowns.Layout`) with
    ``options`` (CampaignFitOptions); ``bias_tests``: the tests with a bias
    change of their own; ``thermal``: whether the thermal terms are
    estimated."""

    def __init__(self, layout, options, bias_tests, thermal):
        self.layout = layout
        self.second_order = options.second_order
        self.bias_tests = tuple(bias_tests)
        self.thermal = thermal

    def gain(self, x):
        """L (3, 3), dimensionless."""
        return np.eye(3) + (symmetric(self.layout.get(x, "L")) if "L" in self.layout else 0.0)

    def k2(self, x):
        """Q (3, 6), s^2/m: reading k's coefficients of the monomials of u."""
        q = np.zeros((3, 6))
        if self.second_order == "full":
            q[:] = self.layout.get(x, "K2").reshape(3, 6)
        elif self.second_order == "pendulous":
            v = self.layout.get(x, "K2").reshape(3, 3)
            for k in range(3):
                q[k, PENDULOUS[k]] = v[k]
        elif self.second_order == "axial":
            q[[0, 1, 2], [0, 1, 2]] = self.layout.get(x, "K2")
        return q

    def kappa(self, x):
        """The response curvature kappa, s^2 (0 when not estimated)."""
        return float(self.layout.get(x, "kappa")[0]) if "kappa" in self.layout else 0.0

    def bias_change(self, x, test):
        """Test ``test``'s bias change (3,), m/s^2 (zero when it has none)."""
        return self.layout.get(x, f"db:{test}") if test in self.bias_tests else np.zeros(3)

    def thermal_terms(self, x):
        """Bias (m/s^2/degC) and scale-factor (1/degC) thermal coefficients, (3,) each."""
        if not self.thermal:
            return np.zeros(3), np.zeros(3)
        return self.layout.get(x, "bT"), self.layout.get(x, "sT")

    def curved(self, group):
        """Whether ``group``'s readings go through the response curvature."""
        return group.in_motion and "kappa" in self.layout

    def readings(self, x, forces, group, dt):
        """Model readings (N, 3) of ``group`` from the specific force
        ``forces`` (N, 3, 3) at the sensing points, m/s^2 in S, with ``dt``
        (N,) the temperature less the campaign's mean, degC; and
        u = (1 + sT dT) L f (N, 3)."""
        b_t, s_t = self.thermal_terms(x)
        dt = dt[:, None]
        u = np.einsum("kj,nkj->nk", self.gain(x), forces) * (1.0 + s_t * dt)
        quad = monomials(u) @ self.k2(x).T
        out = self.layout.get(x, "b") + self.bias_change(x, group.test) + b_t * dt + u + quad
        if self.curved(group):
            out = out + self.kappa(x) * second_derivative(out, group.row_step)
        return out, u

    def jacobian(self, x, forces, u, group, dt, pred):
        """d readings / d (triad unknowns) of ``group``: their columns and
        (N, 3, c), each block's columns from the block itself."""
        n = forces.shape[0]
        # d reading_k / d u_i (N, 3, 3), and the thermal scale (N, 3)
        chain = np.eye(3) + np.einsum("km,nmi->nki", self.k2(x), monomial_slopes(u))
        scale = 1.0 + self.thermal_terms(x)[1] * dt[:, None]
        parts = [("b", np.broadcast_to(np.eye(3), (n, 3, 3)))]
        if "L" in self.layout:
            parts.append(("L", self._gain_columns(forces, chain, scale)))
        if "K2" in self.layout:
            parts.append(("K2", self._second_order_columns(monomials(u))))
        if self.thermal:
            parts += self._thermal_columns(u / scale, chain, dt)
        if group.test in self.bias_tests:
            parts.append((f"db:{group.test}", np.broadcast_to(np.eye(3), (n, 3, 3))))
        if self.curved(group):
            # d/d kappa of (1 + kappa D^2) r is D^2 r, r the readings before
            # the curvature; D^2 of the readings after it differs by kappa
            # D^4 r, and the other columns' factor 1 + kappa D^2 is left
            # out: both are 1e-5 of what they correct.
            parts.append(("kappa", second_derivative(pred, group.row_step)[:, :, None]))
        cols = self.layout.columns([name for name, _ in parts])
        return cols, np.concatenate([a for _, a in parts], axis=2)

    @staticmethod
    def _gain_columns(forces, chain, scale):
        out = np.zeros((forces.shape[0], 3, 6))
        for m, (i, j) in enumerate(SYMMETRIC_PAIRS):
            du = np.zeros((forces.shape[0], 3))
            du[:, i] = forces[:, i, j]
            if i != j:
                du[:, j] = forces[:, j, i]
            out[:, :, m] = np.einsum("nki,ni->nk", chain, du * scale)
        return out

    def _second_order_columns(self, mono):
        size = SECOND_ORDER_TERMS[self.second_order]
        per = size // 3
        out = np.zeros((mono.shape[0], 3, size))
        for k in range(3):
            if self.second_order == "full":
                out[:, k, 6 * k : 6 * k + 6] = mono
            elif self.second_order == "pendulous":
                out[:, k, 3 * k : 3 * k + 3] = mono[:, PENDULOUS[k]]
            else:  # axial
                out[:, k, per * k] = mono[:, k]
        return out

    @staticmethod
    def _thermal_columns(unscaled, chain, dt):
        bias = np.zeros((dt.size, 3, 3))
        scale = np.zeros((dt.size, 3, 3))
        for k in range(3):
            bias[:, k, k] = dt
            scale[:, :, k] = chain[:, :, k] * (unscaled[:, k] * dt)[:, None]
        return [("bT", bias), ("sT", scale)]
