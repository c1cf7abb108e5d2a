"""Centre-of-rotation methods on closed-form rotation about known lines."""

import numpy as np
import pytest
from support.trapezoid import trapezoid_bounds

from triadcal.identification.per_joint.centre_direct import DirectOptions, fit_centre_direct
from triadcal.identification.per_joint.centre_double_integration import (
    DoubleIntegrationOptions as DI,
)
from triadcal.identification.per_joint.centre_double_integration import (
    fit_centre_double_integration,
)
from triadcal.identification.per_joint.centre_encoder_velocity import (
    EncoderVelocityOptions,
    fit_centre_encoder_velocity,
)
from triadcal.identification.testing.synthetic import cosine_move, quintic_move, triad_reading

D = 0.0182  # percussion offset, m (Canepa et al., sec. 3.1: 18.2 +- 0.25 mm)


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# Lines (unit direction, a point on it) at several orientations and distances
# from the sensor origin: 0.1 m to 1.2 m.
LINES = [
    (_unit([1.0, 0.0, 0.0]), np.array([0.0, 0.1, 0.0])),
    (_unit([0.3, -0.8, 0.5]), np.array([0.4, 0.2, -0.3])),
    (_unit([0.0, 0.2, 1.0]), np.array([-0.9, 0.7, 0.4])),
    (_unit([-0.6, 0.6, 0.5]), np.array([0.2, -0.5, 0.1])),
]


def _nearest(z, p):
    return p - (p @ z) * z


def _motion(kind, t):
    if kind == "cosine":  # eq. 11, f0 = 0.5 Hz, theta_s = 150 deg (sec. 5)
        return cosine_move(t, 0.5, 0.5, 0.0, np.deg2rad(150.0))
    return quintic_move(t, 0.5, 2.0, 0.0, np.deg2rad(150.0))


@pytest.mark.parametrize("kind", ["cosine", "quintic"])
@pytest.mark.parametrize("z, p", LINES)
def test_direct_noise_free_exact_rates(kind, z, p):
    t = np.arange(1501) / 500.0
    th, om, al = _motion(kind, t)
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    for estimate_percussion in (False, True):
        fit = fit_centre_direct(
            a,
            om,
            al,
            z,
            percussion_offset_m=D if not estimate_percussion else 0.0,
            options=DirectOptions(estimate_percussion=estimate_percussion),
        )
        assert np.linalg.norm(fit.point - _nearest(z, p)) < 1e-9
        assert abs(fit.point @ z) < 1e-12
        assert abs(fit.percussion_offset_m - D) < 1e-9
        assert np.all(np.abs(fit.bias_change) < 1e-9)


def test_direct_recovers_bias_change():
    z, p = LINES[1]
    t = np.arange(1501) / 500.0
    th, om, al = _motion("cosine", t)
    b = np.array([0.005, -0.002, 0.001])
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, b)
    fit = fit_centre_direct(a, om, al, z, percussion_offset_m=D)
    np.testing.assert_allclose(fit.bias_change, b, atol=1e-12)
    assert np.linalg.norm(fit.point - _nearest(z, p)) < 1e-9


@pytest.mark.parametrize("estimate_percussion", [False, True])
def test_direct_predicted_std_matches_scatter_over_200_trials(estimate_percussion):
    rng = np.random.default_rng(99)
    sigma = (
        0.8e-3 * 10
    )  # 8 mm/s^2 white: QA700 noise plus vibration, order of magnitude (assumption)
    t = np.arange(401) / 200.0  # small arrays keep 200 trials fast
    th, om, al = _motion("cosine", t)
    z, p = LINES[3]
    exact = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    truth = _nearest(z, p)
    err2, var = [], []
    for _ in range(200):
        a = exact + sigma * rng.standard_normal(exact.shape)
        fit = fit_centre_direct(
            a,
            om,
            al,
            z,
            percussion_offset_m=D,
            options=DirectOptions(estimate_percussion=estimate_percussion),
        )
        err2.append(np.sum((fit.point - truth) ** 2))
        var.append(fit.point_std_m**2)
    ratio = np.sqrt(np.mean(err2) / np.mean(var))
    assert 0.7 <= ratio <= 1.4, ratio


def _discretisation_bounds(z, p, t, h):
    """Trapezoid bounds (m/s, m) for the quintic motion (h: the step of t)."""
    return trapezoid_bounds(z, p, t, lambda tf: _motion("quintic", tf))


@pytest.mark.parametrize("z, p", LINES)
def test_paper_methods_noise_free_within_discretisation_error(z, p):
    h = 1.0 / 500.0  # the paper's 500 Hz (sec. 5)
    t = np.arange(1501) * h
    th, om, al = _motion("quintic", t)
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    ev, ex = _discretisation_bounds(z, p, t, h)
    truth = _nearest(z, p)
    # Circle fit through points each off by <= ex: the centre moves by a
    # few ex over a 150 deg arc (factor 4 taken as the bound, assumption).
    fit1 = fit_centre_double_integration(
        t, a, th, z, percussion_offset_m=D, options=DI(cutoff_hz=None, tolerance_m=1e-12)
    )
    assert np.linalg.norm(fit1.point - truth) <= 4 * ex + 1e-9
    # r = -J v / omega over |omega| >= 0.3 max: error <= E_v / (0.3 max omega).
    fit2 = fit_centre_encoder_velocity(
        t, a, th, om, z, percussion_offset_m=D, options=EncoderVelocityOptions(cutoff_hz=None)
    )
    assert np.linalg.norm(fit2.point - truth) <= ev / (0.3 * np.max(np.abs(om))) + 1e-9
    # With the paper's 20 Hz zero-phase low-pass (sec. 5) on this 0.5 Hz
    # motion, the filter adds well under 0.1 mm (its gain error at the
    # motion's harmonics is < 1e-6).
    fit1f = fit_centre_double_integration(
        t, a, th, z, percussion_offset_m=D, options=DI(cutoff_hz=20.0)
    )
    fit2f = fit_centre_encoder_velocity(
        t, a, th, om, z, percussion_offset_m=D, options=EncoderVelocityOptions(cutoff_hz=20.0)
    )
    assert np.linalg.norm(fit1f.point - truth) <= 4 * ex + 1e-4
    assert np.linalg.norm(fit2f.point - truth) <= ev / (0.3 * np.max(np.abs(om))) + 1e-4


def test_double_integration_rest_zeroing_removes_a_bias_change_and_a_vibration():
    # Quintic move (150 deg in 2 s) after 1 s of rest, 500 Hz. The triad's
    # bias has changed since the static test by b, and a 9 Hz vibration of
    # 100 mm/s^2 (the paper's tangential amplitude, sec. 4) runs throughout.
    # From rest at the first sample (the paper) b drifts by |b| T^2 / 2 and
    # the vibration's integration constant, up to A / w, by A T / w; both are
    # millimetres. Re-zeroed on the rest window the centre is back within the
    # noise-free discretisation bound plus the vibration's leakage into the
    # Hann-weighted window means (bounded by 1e-3 A / w over the move, far
    # below the bound's own 0.1 mm allowance).
    z, p = LINES[1]
    h = 1.0 / 500.0
    t = np.arange(int(3.5 / h) + 1) * h
    th, om, al = quintic_move(t, 1.0, 2.0, 0.0, np.deg2rad(150.0))
    b = np.array([0.004, -0.003, 0.002])
    w = 2 * np.pi * 9.0
    vib = 0.1 * np.outer(np.sin(w * t + 0.7), _unit([1.0, 2.0, -1.0]))
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, b) + vib
    truth = _nearest(z, p)
    _, ex = trapezoid_bounds(z, p, t, lambda tf: quintic_move(tf, 1.0, 2.0, 0.0, np.deg2rad(150.0)))
    paper = fit_centre_double_integration(
        t, a, th, z, percussion_offset_m=D, options=DI(rest_zeroing=False)
    )
    zeroed = fit_centre_double_integration(t, a, th, z, percussion_offset_m=D)
    assert np.linalg.norm(paper.point - truth) > 1e-3
    assert np.linalg.norm(zeroed.point - truth) <= 4 * ex + 1e-4
    # The removed mean is the bias change (the vibration averages out).
    np.testing.assert_allclose(zeroed.bias_change, b, atol=1e-5)


def test_double_integration_warns_without_rest_before_the_motion():
    z, p = LINES[1]
    t = np.arange(1251) / 500.0
    th, om, al = quintic_move(t, 0.0, 2.0, 0.0, np.deg2rad(150.0))
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    with pytest.warns(RuntimeWarning, match="rest before the motion"):
        fit = fit_centre_double_integration(t, a, th, z, percussion_offset_m=D)
    assert fit.bias_change is None
    plain = fit_centre_double_integration(
        t, a, th, z, percussion_offset_m=D, options=DI(rest_zeroing=False)
    )
    np.testing.assert_allclose(fit.point, plain.point, rtol=0, atol=1e-15)


def test_point_covariance_includes_the_direction_uncertainty():
    # The direct fit made with directions drawn around the true one (1 mrad
    # per tangent axis) on exact data: the points' sample covariance against
    # the first-order formula.
    from triadcal.identification.identify import point_covariance
    from triadcal.identification.static.axis_direction import tangent_basis

    z, p = LINES[1]
    t = np.arange(1501) / 500.0
    th, om, al = _motion("cosine", t)
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    basis = tangent_basis(z)
    sigma = 1e-3
    cov_z = sigma**2 * basis @ basis.T
    rng = np.random.default_rng(5)
    points = []
    for _ in range(400):
        zz = z + basis @ (sigma * rng.standard_normal(2))
        points.append(
            fit_centre_direct(a, om, al, zz / np.linalg.norm(zz), percussion_offset_m=D).point
        )
    sample = np.cov(np.array(points).T)
    r = -_nearest(z, p)
    predicted = point_covariance(np.zeros((3, 3)), r, z, cov_z)
    # 400 draws: the variance along z to ~10 % (sqrt(2 / 400) = 7 %, 1.4 sigma).
    along = z @ sample @ z
    assert along == pytest.approx(z @ predicted @ z, rel=0.1)
    assert np.linalg.norm(sample - predicted) < 0.1 * np.linalg.norm(predicted)


@pytest.mark.parametrize("method", ["double-integration", "encoder-velocity"])
@pytest.mark.parametrize("line", [0, 2])  # sensor 0.1 m and 1.2 m from the axis
def test_paper_methods_predicted_std_matches_scatter_over_200_trials(method, line):
    # QA700 white noise (0.8 mm/s^2 behind the 250 Hz filter, Table 1),
    # quintic move after 1 s of rest. The methods estimate the noise level
    # from the data themselves (second differences).
    z, p = LINES[line]
    h = 1.0 / 500.0
    t = np.arange(int(3.5 / h) + 1) * h
    th, om, al = quintic_move(t, 1.0, 2.0, 0.0, np.deg2rad(150.0))
    exact = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    truth = _nearest(z, p)
    rng = np.random.default_rng(11 + line)
    err2, var = [], []
    for _ in range(200):
        a = exact + 0.8e-3 * rng.standard_normal(exact.shape)
        if method == "double-integration":
            fit = fit_centre_double_integration(t, a, th, z, percussion_offset_m=D, omega=om)
        else:
            fit = fit_centre_encoder_velocity(t, a, th, om, z, percussion_offset_m=D)
        err2.append(np.sum((fit.point - truth) ** 2))
        var.append(fit.point_std_m**2)
    ratio = np.sqrt(np.mean(err2) / np.mean(var))
    assert 0.7 <= ratio <= 1.4, ratio


@pytest.mark.parametrize("z, p", LINES)
def test_double_integration_with_the_encoder_rate_noise_free(z, p):
    # Rest-to-rest (quintic) motion: by Euler-Maclaurin the cumulative
    # trapezoid's error is -h^2 / 12 (f'(t) - f'(0)) + O(h^4), so the
    # velocity is off by at most h^2 / 6 max|a'| and the position, through
    # both integrations, by about h^2 / 3 max|a|; the circle fit through
    # such points (factor 4, as above) bounds the centre's error.
    h = 1.0 / 500.0
    t = np.arange(int(3.5 / h) + 1) * h
    th, om, al = quintic_move(t, 1.0, 2.0, 0.0, np.deg2rad(150.0))
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    truth = _nearest(z, p)
    radius = np.linalg.norm(truth)
    a_max = radius * np.max(np.hypot(al, om**2))
    fit = fit_centre_double_integration(t, a, th, z, percussion_offset_m=D, omega=om)
    assert fit.iterations == 1
    assert np.linalg.norm(fit.point - truth) <= 4 * h * h / 3 * a_max


def test_paper_percussion_iteration_fails_close_to_the_axis():
    # Sensor 0.1 m from the axis, d / r = 0.18: omega = |v| / radius from
    # the integration (the paper's eq. 7) feeds the circle fit back into the
    # correction, and the iteration settles far from the line.
    z, p = LINES[0]
    h = 1.0 / 500.0
    t = np.arange(int(3.5 / h) + 1) * h
    th, om, al = quintic_move(t, 1.0, 2.0, 0.0, np.deg2rad(150.0))
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    paper = fit_centre_double_integration(t, a, th, z, percussion_offset_m=D)
    assert np.linalg.norm(paper.point - _nearest(z, p)) > 1e-3
