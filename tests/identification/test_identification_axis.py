"""Axis direction fits and still windows, on closed-form gravity rotated about known axes."""

import numpy as np
import pytest
from support import G

from triadcal.formats.campaign_data import RobotInfo
from triadcal.identification.static.axis_direction import (
    eigen_axis,
    fit_axis_unit_norm,
    fit_static_model,
)
from triadcal.identification.static.still_windows import find_plateaus, find_still_windows
from triadcal.identification.testing.synthetic import SyntheticProtocol, joint_tests, static_motion
from triadcal.kinematics.transforms import angle_between, rotation_about


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# Axes at several orientations relative to gravity (f0 ~ +z at q_ref): 90, 60
# and 20 degrees from vertical, and an arbitrary one.
F0 = G * _unit([0.1, -0.2, 1.0])
AXES = [
    _unit([1.0, 0.0, 0.1]),
    _unit([0.5, 0.5, 0.8]),
    _unit([0.2, 0.25, 1.0]),
    _unit([-0.7, 0.3, -0.4]),
]
BIAS = np.array([0.02, -0.01, 0.03])  # m/s^2, a QA700-like residual bias (Table 1: 200 mm/s^2 max)


def _windows(z, theta, sigma=0.0, rng=None):
    s = np.einsum("nij,j->ni", rotation_about(z, -theta), F0) + BIAS
    if sigma:
        s = s + sigma * rng.standard_normal(s.shape)
    return s


@pytest.mark.parametrize("z", AXES)
def test_noise_free_recovers_axis_and_sign(z):
    theta = np.deg2rad(np.arange(0.0, 40.0, 1.0))
    s = _windows(z, theta)
    paper = fit_axis_unit_norm(s, theta)
    model = fit_static_model(s, theta)
    # Exact data: only rounding remains (1e-9 rad is far above it).
    assert angle_between(paper.direction, z) < 1e-9
    assert angle_between(model.direction, z) < 1e-9
    assert abs(paper.offset - (z @ (F0 + BIAS))) < 1e-9
    np.testing.assert_allclose(model.predict(theta), s, atol=1e-9)
    np.testing.assert_allclose(model.predict(0.3), _windows(z, np.array([0.3]))[0], atol=1e-9)
    # Turning the joint the other way (negative counts) flips the axis.
    flipped = fit_static_model(_windows(-z, theta), theta)
    assert angle_between(flipped.direction, -z) < 1e-9


def test_unit_norm_program_agrees_with_eigen_solution():
    rng = np.random.default_rng(11)
    theta = np.deg2rad(np.arange(0.0, 60.0, 1.0))
    for z in AXES:
        s = _windows(z, theta, 1e-3, rng)
        fit = fit_axis_unit_norm(s, theta)
        ze, _ = eigen_axis(s)
        # Same minimiser: agreement to solver precision, far below the 1e-3/g
        # ~ 1e-4 rad noise effect.
        assert angle_between(fit.direction, np.sign(ze @ fit.direction) * ze) < 1e-7
        assert fit.eigen_disagreement_rad < 1e-7
        assert fit.solver == "SNOPT"


@pytest.mark.parametrize("fit_name", ["unit_norm", "static_model"])
def test_predicted_std_matches_scatter_over_200_trials(fit_name):
    # 60 windows, each the mean of 500 samples of 0.8 mm/s^2 noise (QA700
    # noise 10-500 Hz, Table 1; 1 s at 500 Hz, sec. 5).
    rng = np.random.default_rng(2024)
    sigma = 0.8e-3 / np.sqrt(500)
    theta = np.deg2rad(np.arange(0.0, 60.0, 1.0))
    z = AXES[1]
    err2, var = [], []
    for _ in range(200):
        s = _windows(z, theta, sigma, rng)
        fit = (
            fit_axis_unit_norm(s, theta) if fit_name == "unit_norm" else fit_static_model(s, theta)
        )
        err2.append(angle_between(fit.direction, z) ** 2)
        var.append(fit.std_rad**2)
    ratio = np.sqrt(np.mean(err2) / np.mean(var))
    # 200 trials x 2 tangent dof: the ratio's sampling spread is ~4 %.
    assert 0.7 <= ratio <= 1.4, ratio


def test_plateaus_tolerate_dither_and_split_steps():
    t = np.arange(3000) / 1000.0
    counts = np.where(t < 1.0, 100, np.where(t < 1.05, 100 + ((t - 1.0) * 20000).astype(int), 1100))
    counts = counts + (np.arange(t.size) % 7 == 0)  # one-count dither
    plateaus = find_plateaus(t, counts, count_tolerance=2, min_duration_s=0.2)
    assert len(plateaus) == 2
    (a0, a1), (b0, b1) = plateaus
    assert t[a0] == 0.0 and 0.9 < t[a1 - 1] <= 1.0
    assert 1.05 <= t[b0] < 1.15 and b1 == t.size


def test_still_windows_skip_settling_and_recover_means():
    # Reference protocol (1 deg steps, 3 s settle, 1 s collect; Canepa et al.
    # sec. 5) with a decaying 20 Hz ring after each step and white noise.
    sigma, amp, tau = 1e-3, 0.05, 0.3
    proto = SyntheticProtocol(n_steps=5, settle_amplitude_m_s2=amp, settle_time_constant_s=tau)
    robot = RobotInfo("r", 1, np.array([400000]), np.array([5000]))
    z = AXES[0]
    rng = np.random.default_rng(5)
    static, _ = joint_tests(
        1,
        z,
        np.zeros(3),
        robot=robot,
        f0=F0,
        percussion_offset_m=0.0182,
        bias=BIAS,
        protocol=proto,
        noise_std_m_s2=sigma,
        rng=rng,
    )
    windows = find_still_windows(
        static.t_accel,
        static.accel,
        static.t_joints,
        static.counts[:, 0],
        reference_counts=5000,
        counts_per_revolution=400000,
    )
    assert len(windows) == proto.n_steps + 1
    _, _, _, ends = static_motion(static.t_joints, proto)
    ring_norm = amp * np.linalg.norm([1.0, -0.5, 0.3])
    count = 2 * np.pi / 400000
    for k, w in enumerate(windows):
        assert abs(w.angle - np.deg2rad(k * proto.step_deg)) <= count  # floor quantiser: < 1 count
        if k > 0:
            # The quietness test stops while the ring's rms exceeds ~2.7 sigma;
            # so the window cannot start where the ring is still > 6 sigma.
            assert w.t_start - ends[k - 1] >= tau * np.log(ring_norm / (6 * sigma))
            assert w.t_end - w.t_start >= 0.5
        exact = rotation_about(z, -w.angle) @ F0 + BIAS
        # Residual ring after t_start, averaged over the window, plus 5 sigma of the mean.
        ring_left = (
            ring_norm * np.exp(-(w.t_start - (ends[k - 1] if k else -np.inf)) / tau) if k else 0.0
        )
        bound = (
            5 * sigma / np.sqrt(w.n_samples) + ring_left * tau / (w.t_end - w.t_start) + G * count
        )
        assert np.all(np.abs(w.specific_force - exact) <= bound), (
            k,
            w.specific_force - exact,
            bound,
        )
        assert np.all(np.abs(w.std - sigma) < 0.3 * sigma)


def test_gravity_predictor_absorbs_linear_triad_distortion():
    # A triad with 1 mrad misalignments and 300 ppm scale errors (QA700:
    # misalignment < 2 mrad, Table 1) sees gravity on an ellipse: the free
    # ellipse predicts it exactly, the rotation model only to ~1e-3 g.
    from triadcal.identification.static.axis_direction import fit_gravity_predictor

    m = np.array([[1.0003, 0.001, -0.0008], [0.0005, 0.9998, 0.001], [0.0, -0.0007, 1.0002]])
    theta = np.deg2rad(np.arange(0.0, 90.0, 3.0))
    z = AXES[1]
    s = _windows(z, theta) @ m.T
    pred = fit_gravity_predictor(s, theta)
    np.testing.assert_allclose(pred.predict(theta), s, atol=1e-12)
    np.testing.assert_allclose(
        pred.predict(np.array([0.77])), (_windows(z, np.array([0.77])) @ m.T), atol=1e-12
    )
    circle = fit_static_model(s, theta)
    assert np.max(np.abs(circle.predict(theta) - s)) > 1e-4


def test_triad_self_calibration_recovers_symmetric_gain_and_bias():
    # Gravity seen at many orientations by a triad y = L f + b. Magnitudes fix
    # only the symmetric part of K = L^-1, so K L must come out a rotation, and
    # the bias exactly; with exact data both to rounding (1e-9 is far above it).
    from triadcal.identification.static.triad_calibration import fit_triad_correction

    rng = np.random.default_rng(8)
    f = rng.standard_normal((80, 3))
    f = G * f / np.linalg.norm(f, axis=1)[:, None]
    tilt = np.array([[0.0, 1.5e-3, -1e-3], [0.5e-3, 0.0, 2e-3], [-1e-3, 0.8e-3, 0.0]])
    lmat = np.diag([1.0002, 0.9997, 1.0001]) @ (np.eye(3) + tilt)
    b = np.array([0.03, -0.05, 0.02])
    y = f @ lmat.T + b
    corr = fit_triad_correction(y, G)
    np.testing.assert_allclose(corr.gain, corr.gain.T, atol=0)
    rot = corr.gain @ lmat
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(corr.bias, b, atol=1e-9)
    assert corr.residual_std < 1e-9
    # Gravity turning about a single axis cannot separate the unknowns.
    theta = np.linspace(0, 1.0, 40)
    cone = np.einsum("nij,j->ni", rotation_about(AXES[0], theta), F0)
    with pytest.raises(ValueError, match="ill-conditioned"):
        fit_triad_correction(cone, G)
