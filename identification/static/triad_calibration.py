"""Optional self-calibration of the triad from the still windows of all static tests.

A real triad reads y = L f + b: f the specific force in S (m/s^2), b the
bias and L = I + (scale-factor errors, axis misalignment) close to identity
(QA700: misalignment < 2 mrad, residual scale factor 200 ppm; Canepa et al.,
Table 1). At rest |f| equals local gravity, so every still window of every
static test must satisfy

    | K (s_i - b) | = g,     K = L^-1,

the classical multi-position accelerometer calibration. Only the symmetric
part of K is observable from magnitudes (a rotation of the triad looks like a
rotation of S0 itself), so K is sought symmetric: 6 + 3 unknowns, Gauss-Newton
from K = I, b = 0. The corrected readings K (y - b) then replace the raw ones.

This is not in the paper (which neglected misalignment, its rig's axes being
within 0.05 mrad, sec. 4); it is offered as an option.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from triadcal.identification.static.still_windows import StillWindowOptions, still_windows_of_test

_SYM = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]


@dataclass
class TriadCorrection:
    """Symmetric correction K and bias b of the triad.

    Attributes
    ----------
    gain : ndarray, shape (3, 3)
        K, symmetric, dimensionless.
    bias : ndarray, shape (3,)
        b, m/s^2 in S.
    residual_std : float
        RMS of |K (s_i - b)| - g over the windows, m/s^2.
    n_windows : int
    condition : float
        Condition number of the Gauss-Newton Jacobian (large: orientations
        too few to separate the unknowns).
    """

    gain: np.ndarray
    bias: np.ndarray
    residual_std: float
    n_windows: int
    condition: float

    def apply(self, accel):
        """Corrected specific force K (y - b), (N, 3) m/s^2 in S."""
        return (np.asarray(accel, dtype=float) - self.bias) @ self.gain.T


def _unpack(p):
    k = np.eye(3)
    for (i, j), v in zip(_SYM, p[:6]):
        k[i, j] += v
        if i != j:
            k[j, i] += v
    return k, p[6:9]


def fit_triad_correction(s, gravity_m_s2, *, iterations=10, max_condition=1e8):
    """Fit the symmetric correction K and bias b from still-window means.

    Gauss-Newton from K = I, b = 0, a hand-written loop rather than
    ``scipy.optimize.least_squares``: each step solves J step = -r by linear
    least squares, so the loop settles where the gradient J^T r vanishes
    (to rounding), whereas least_squares accepts a step only when the
    computed sum of squares falls. The residuals |K (s_i - b)| - g are
    differences of numbers near 9.8 m/s^2, each rounded by ~2e-15 m/s^2, and
    with window residuals of ~1e-4 m/s^2 their sum of squares is flat to
    rounding over ~1e-10 in the unknowns, so least_squares stops anywhere in
    that region whatever its tolerances: on the behaviour fingerprint's
    quick campaign (benchmarks/fingerprint.py; 63 windows) it stopped up to
    4.2e-10 m/s^2 (bias) and 3.6e-11 (gain) from this loop's solution
    ("lm", "trf" and "dogbox", xtol = ftol = gtol = machine epsilon,
    analytic Jacobian), which moved the calibration numbers of the
    fingerprint's campaigns identified with ``correct_triad`` by up to
    3.5e-11 (direct method) and 1.9e-5 rad (a DH angle, double-integration
    method), against the fingerprint's 1e-12. The loop also checks the
    Jacobian's conditioning at every iterate.

    Parameters
    ----------
    s : ndarray, shape (N, 3)
        Mean specific force of still windows from all static tests, m/s^2 in S.
    gravity_m_s2 : float
        Local gravity magnitude, m/s^2.
    iterations : int
        Gauss-Newton steps.
    max_condition : float
        Larger Jacobian condition numbers raise (orientations insufficient).

    Returns
    -------
    TriadCorrection
    """
    s = np.asarray(s, dtype=float)
    if s.shape[0] < 12:
        raise ValueError(
            f"triad self-calibration needs at least 12 still windows, got {s.shape[0]}"
        )
    p = np.zeros(9)
    cond = np.inf
    for _ in range(iterations):
        k, b = _unpack(p)
        d = s - b
        v = d @ k.T
        n = np.linalg.norm(v, axis=1)
        r = n - gravity_m_s2
        u = v / n[:, None]
        jac = np.empty((s.shape[0], 9))
        for c, (i, j) in enumerate(_SYM):
            e = np.zeros((3, 3))
            e[i, j] = 1.0
            e[j, i] = 1.0
            jac[:, c] = np.einsum("ni,ij,nj->n", u, e, d)
        jac[:, 6:] = -u @ k
        cond = float(np.linalg.cond(jac))
        if cond > max_condition:
            raise ValueError(
                f"triad self-calibration is ill-conditioned (condition {cond:.3g}): the static "
                f"tests do not turn gravity through enough directions in S"
            )
        step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
        p = p + step
        if np.linalg.norm(step) < 1e-14:
            break
    k, b = _unpack(p)
    r = np.linalg.norm((s - b) @ k.T, axis=1) - gravity_m_s2
    return TriadCorrection(
        gain=k,
        bias=b,
        residual_std=float(np.sqrt(np.mean(r * r))),
        n_windows=s.shape[0],
        condition=cond,
    )


def triad_correction_from_campaign(campaign, window_options=StillWindowOptions()):
    """:func:`fit_triad_correction` on the still windows of every static test.

    Parameters
    ----------
    campaign : Campaign
    window_options : StillWindowOptions
        Still-window detection
        (:func:`triadcal.identification.static.still_windows.find_still_windows`).

    Returns
    -------
    TriadCorrection
    """
    s = [
        w.specific_force
        for rec in campaign.tests
        if rec.kind == "static"
        for w in still_windows_of_test(campaign, rec, window_options)
    ]
    return fit_triad_correction(np.array(s), campaign.sensor.local_gravity_m_s2)


def corrected_campaign(campaign, correction):
    """A copy of ``campaign`` whose triad readings are ``correction.apply``-ed."""
    tests = [dataclasses.replace(rec, accel=correction.apply(rec.accel)) for rec in campaign.tests]
    return dataclasses.replace(campaign, tests=tests)
