"""The whole-campaign fit against closed-form campaigns with known answers."""

import dataclasses

import numpy as np
import pytest
from scipy.signal import lfilter, lfilter_zi
from support import REST_FORCE, G
from support.campaigns import as_campaign
from support.distorted import (
    LINES,
    NOISE,
    PROTOCOL,
    THERMAL_TRIAD,
    TRIAD,
    line_errors,
    warming,
    worst_ratio,
)

from triadcal.formats.campaign_data import Campaign
from triadcal.identification.campaign.chain_model import chain_poses, triad_specific_force
from triadcal.identification.campaign.options import CampaignFitOptions
from triadcal.identification.identify import IdentifyOptions, identify_campaign
from triadcal.identification.testing.synthetic import synthetic_campaign
from triadcal.identification.testing.synthetic_triad import distorted_campaign
from triadcal.kinematics.transforms import angle_between

F0 = REST_FORCE


def _campaign(seed=1, lag_s=0.0005, d=0.0185, spikes=0, lines=LINES):
    robot, sensor, tests, truth = distorted_campaign(
        lines, f0=F0, d=d, triad=TRIAD, noise_std=NOISE, seed=seed, lag_s=lag_s, protocol=PROTOCOL
    )
    if spikes:
        rng = np.random.default_rng(seed + 100)
        rec = tests[1]  # joint 1's dynamic test
        acc = rec.accel.copy()
        at = rng.choice(acc.shape[0], spikes, replace=False)
        acc[at, rng.integers(0, 3, spikes)] += 3.0  # m/s^2, short knocks
        tests[1] = dataclasses.replace(rec, accel=acc)
    return as_campaign(robot, sensor, tests, truth)


def test_generator_agrees_with_the_synthetic_module():
    # Ideal triad: the whole-vector generator gives the synthetic module's readings.
    ideal = dict(gain=np.eye(3), second_order=np.zeros(3), bias=np.zeros(3))
    _, _, tests, _ = distorted_campaign(
        LINES, f0=F0, d=0.0182, triad=ideal, noise_std=0.0, seed=0, protocol=PROTOCOL
    )
    _, _, ref, _ = synthetic_campaign(LINES, f0=F0, percussion_offset_m=0.0182, protocol=PROTOCOL)
    for a, b in zip(tests, ref):
        np.testing.assert_allclose(a.accel, b.accel, atol=1e-12)


def test_chain_model_against_finite_differences_of_poses():
    # Specific force of the chain model against second differences of the
    # sensing points' positions (an independent route to the accelerations).
    rng = np.random.default_rng(0)
    z = rng.normal(size=(5, 3))
    z /= np.linalg.norm(z, axis=1)[:, None]
    p = 0.3 * rng.normal(size=(5, 3))

    def q(t):
        return np.stack([0.3 * np.sin(1.3 * t + i) + 0.1 * i * t**2 for i in range(5)], axis=-1)

    t, h, d = np.array([0.4, 1.1, 2.0]), 1e-4, 0.02
    f0 = np.array([0.0, 0.0, G])

    def points(tt):
        rot, org, _, _ = chain_poses(z, p, q(tt))
        return org[:, None, :] + np.einsum("nij,kj->nki", rot, d * np.eye(3)), rot

    x0, rot = points(t)
    acc = (points(t + h)[0] - 2 * x0 + points(t - h)[0]) / h**2
    expected = np.einsum("nji,j->ni", rot, f0)[:, None, :] + np.einsum("nji,nkj->nki", rot, acc)
    qd = (q(t + h) - q(t - h)) / (2 * h)
    qdd = (q(t + h) - 2 * q(t) + q(t - h)) / h**2
    got = triad_specific_force(z, p, f0, d, q(t), qd, qdd)
    # Second differences at h = 1e-4 s: truncation ~ h^2 |d4x/dt4|, rounding ~ eps |x| / h^2.
    np.testing.assert_allclose(got, expected, atol=1e-6)


@pytest.fixture(scope="module")
def distorted_fit():
    cam = _campaign()
    return cam, identify_campaign(cam, "campaign")


def test_lines_within_reported_uncertainty(distorted_fit):
    cam, estimates = distorted_fit
    for e in estimates:
        tj = cam.truth.joint(e.joint)
        ea = angle_between(e.direction, tj.axis_direction)
        ep = np.linalg.norm(e.point - tj.axis_point)
        # 4 sigma of the reported (2-D) uncertainty.
        assert ea < 4 * e.direction_std_rad, (e.joint, ea, e.direction_std_rad)
        assert ep < 4 * e.point_std_m, (e.joint, ep, e.point_std_m)
        # The data are informative: white noise of 0.5 mm/s^2 over ~1e4
        # samples a test leaves tens of micro-radians and micrometres (its
        # Cramer-Rao bound is 14-22 of each; the encoders' quantisation and
        # the triad's response curvature, which these slow tests hardly
        # tell, add to it).
        assert e.direction_std_rad < 6e-5 and e.point_std_m < 6e-5


def test_triad_lag_and_percussion_offset_recovered(distorted_fit):
    cam, estimates = distorted_fit
    fit = estimates[0].campaign_fit
    assert abs(fit.lag_s - 0.0005) < 4 * fit.lag_std_s + 1e-6
    assert abs(fit.percussion_offset_m - 0.0185) < 4 * fit.percussion_offset_std_m
    # d moved from its prior (18.2 +- 0.25 mm) towards the truth.
    assert fit.percussion_offset_std_m < 0.00025
    np.testing.assert_allclose(fit.bias, TRIAD["bias"], atol=2e-3)
    np.testing.assert_allclose(fit.gain, TRIAD["gain"], atol=1e-4)
    # The covariance's white-noise part never exceeds the whole.
    for j in fit.joints:
        assert np.trace(fit.point_crlb[j]) <= np.trace(fit.point_cov[j]) * (1 + 1e-9)
        assert fit.dominant_source[j]


def test_per_joint_direct_is_biased_by_the_gain(distorted_fit):
    # The same data through the per-joint direct method: its axes carry the
    # triad's gain error (a few 1e-4), far beyond the campaign fit's.
    cam, estimates = distorted_fit
    direct = identify_campaign(cam, "direct")
    worst_direct = max(
        angle_between(e.direction, cam.truth.joint(e.joint).axis_direction) for e in direct
    )
    worst = max(
        angle_between(e.direction, cam.truth.joint(e.joint).axis_direction) for e in estimates
    )
    assert worst < worst_direct / 3


def test_spikes_widen_the_reported_uncertainty(distorted_fit):
    # Knocks of 3 m/s^2 in joint 1's dynamic test: after the low-pass they
    # are slow bumps all over the test, which neither loss can set apart
    # (Huber acts on the filtered rows); what must hold is that the
    # reported std says so.
    _, clean = distorted_fit
    cam = _campaign(seed=2, spikes=40)
    for loss in ("huber", "linear"):
        options = IdentifyOptions(campaign=CampaignFitOptions(loss=loss))
        e = identify_campaign(cam, "campaign", options)[0]
        err = np.linalg.norm(e.point - cam.truth.joint(1).axis_point)
        assert err < 4 * e.point_std_m, (loss, err, e.point_std_m)
        assert e.point_std_m > 10 * clean[0].point_std_m


def test_a_converged_fit_of_general_lines_warns_of_nothing(distorted_fit):
    fit = distorted_fit[1][0].campaign_fit
    assert fit.converged and fit.warnings == []


def test_three_parallel_lines_do_not_tell_the_gain_and_say_so():
    # Gravity turns about one direction only: the triad's gain cannot be
    # told from the axes' direction (only its prior, 1e-3, bounds it), the
    # warning says so, and the std carries that prior: the axes' errors
    # (about 1 mrad) stay within it.
    z = LINES[0][0]
    cam = _campaign(lines=[(z, p) for _, p in LINES])
    estimates = identify_campaign(cam, "campaign")
    fit = estimates[0].campaign_fit
    assert any("hardly tells the triad's gain" in w for w in fit.warnings), fit.warnings
    for e in estimates:
        err = angle_between(e.direction, cam.truth.joint(e.joint).axis_direction)
        assert e.direction_std_rad > 0.3 * CampaignFitOptions().gain_prior_std
        assert err < 4 * e.direction_std_rad, (e.joint, err, e.direction_std_rad)


@pytest.mark.parametrize("tilt_rad", [5e-4, 0.0])
def test_a_vertical_axis_is_found_from_its_dynamic_test(tilt_rad):
    # Joint 1's line 0.5 mrad from gravity, or along it: its static test
    # sees gravity turn by 5 mm/s^2 at most, or not at all, and tells no
    # axis (its fit's std is above STATIC_AXIS_UNTOLD_RAD, or the fit does
    # not converge: the same warning either way); the campaign
    # fit starts that joint from its dynamic test and finds every line
    # within its std.
    from triadcal.formats.campaign_errors import CampaignWarning
    from triadcal.identification.per_joint.dynamic_axis import line_from_dynamic_test
    from triadcal.identification.static.axis_direction import STATIC_AXIS_UNTOLD_RAD

    up = F0 / np.linalg.norm(F0)
    side = np.cross(up, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    vertical = np.cos(tilt_rad) * up + np.sin(tilt_rad) * side
    cam = _campaign(lines=[(vertical, LINES[0][1])] + LINES[1:])

    def identified(method):
        # Either way the static test tells no axis, and says so.
        with pytest.warns(CampaignWarning, match="joint1_static: the static test tells no axis"):
            return identify_campaign(cam, method)

    static = identified("direct")[0]
    assert static.static_model.std_rad > STATIC_AXIS_UNTOLD_RAD
    z, p = line_from_dynamic_test(cam, 1)
    # The dynamic test's own line: within tens of mrad and mm (its
    # sensing points are d = 18.5 mm apart, the triad's gain is ignored).
    assert angle_between(z, vertical) < 0.02
    assert np.linalg.norm(p - cam.truth.joint(1).axis_point) < 0.03
    for e in identified("campaign"):
        tj = cam.truth.joint(e.joint)
        err = angle_between(e.direction, tj.axis_direction)
        assert err < 4 * e.direction_std_rad and err < 1e-3, (e.joint, err)
        assert np.linalg.norm(e.point - tj.axis_point) < 4 * e.point_std_m
    # What `triadcal identify` reports: the warning, naming the test.
    from triadcal.identification.calibrate import _identified

    _, notes = _identified(cam, "campaign")
    assert any(n.startswith("joint1_static: the static test tells no axis") for n in notes)


def test_a_fit_stopped_before_it_converged_says_so():
    options = IdentifyOptions(campaign=CampaignFitOptions(max_iterations=1))
    fit = identify_campaign(_campaign(), "campaign", options)[0].campaign_fit
    assert not fit.converged
    assert any("did not converge in 1 Gauss-Newton" in w for w in fit.warnings), fit.warnings


def test_unknown_loss_is_refused():
    with pytest.raises(ValueError, match="unknown loss"):
        identify_campaign(
            _campaign(), "campaign", IdentifyOptions(campaign=CampaignFitOptions(loss="l2"))
        )


def test_unknown_held_joint_model_is_refused():
    options = IdentifyOptions(campaign=CampaignFitOptions(held_joints="measured"))
    with pytest.raises(ValueError, match="unknown held_joints"):
        identify_campaign(_campaign(), "campaign", options)


@pytest.mark.parametrize("window", [0.0, -0.5])
def test_a_local_noise_window_that_is_not_positive_is_refused(window):
    options = IdentifyOptions(campaign=CampaignFitOptions(local_noise_window_s=window))
    with pytest.raises(ValueError, match="local_noise_window_s must be None or positive"):
        identify_campaign(_campaign(), "campaign", options)


def test_report_names_each_joints_dominant_source(distorted_fit):
    from triadcal.identification.report.markdown import campaign_fit_section

    _, estimates = distorted_fit
    fit = estimates[0].campaign_fit
    text = "\n".join(campaign_fit_section(fit))
    for j in fit.joints:
        row = next(line for line in text.splitlines() if line.startswith(f"| {j} |"))
        assert fit.dominant_source[j] in row
        assert f"{1e3 * np.sqrt(np.trace(fit.point_crlb[j])):.4f}" in row
    assert f"{1e3 * fit.percussion_offset_m:.4f}" in text


def test_full_second_order_option_keeps_lines_within_uncertainty(distorted_fit):
    # 18 second-order coefficients instead of 3: the axial truth is a special case.
    cam, _ = distorted_fit
    options = IdentifyOptions(campaign=CampaignFitOptions(second_order="full"))
    for e in identify_campaign(cam, "campaign", options):
        tj = cam.truth.joint(e.joint)
        assert angle_between(e.direction, tj.axis_direction) < 4 * e.direction_std_rad
        assert np.linalg.norm(e.point - tj.axis_point) < 4 * e.point_std_m
    assert e.campaign_fit.second_order.shape == (3, 6)


# Thermal terms near the QA700's bounds (Canepa et al., Table 1: 700 um/s^2/degC,
# 200 ppm/degC), and a temperature that climbs 1.5 degC over each test from
# an offset of its own (assumption: a triad warming up, far more than a
# laboratory's drift, so that leaving it out shows).
@pytest.fixture(scope="module")
def thermal_campaign():
    robot, sensor, tests, truth = distorted_campaign(
        LINES,
        f0=F0,
        d=0.0185,
        triad=THERMAL_TRIAD,
        noise_std=NOISE,
        seed=3,
        lag_s=0.0005,
        protocol=PROTOCOL,
        temperature=warming,
    )
    return as_campaign(robot, sensor, tests, truth)


def test_bias_and_scale_follow_the_logged_temperature(thermal_campaign):
    cam = thermal_campaign
    estimates = identify_campaign(cam, "campaign")
    assert worst_ratio(cam, estimates) < 4.0
    fit = estimates[0].campaign_fit
    std = np.sqrt(np.diag(fit.covariance))
    for key, got in (("bT", fit.thermal_bias), ("sT", fit.thermal_scale)):
        cols = [fit.names.index(f"{key}[{k}]") for k in range(3)]
        expected = THERMAL_TRIAD["thermal_bias" if key == "bT" else "thermal_scale"]
        assert np.all(np.abs(got - expected) < 4 * std[cols]), (key, got, expected, std[cols])
    # b refers to the mean logged temperature: the truth's bias moved there.
    shift = fit.reference_temperature - THERMAL_TRIAD["reference_temperature"]
    np.testing.assert_allclose(
        fit.bias, TRIAD["bias"] + THERMAL_TRIAD["thermal_bias"] * shift, atol=2e-3
    )
    # Without the thermal terms the drift is left in the residuals: the lines
    # come out worse (their std grows with those residuals).
    off = IdentifyOptions(campaign=CampaignFitOptions(thermal=False))
    plain = identify_campaign(cam, "campaign", off)
    assert line_errors(cam, estimates) < 0.5 * line_errors(cam, plain)


def test_no_logged_temperature_no_thermal_unknowns(distorted_fit):
    _, estimates = distorted_fit
    fit = estimates[0].campaign_fit
    assert not any(n.startswith(("bT", "sT")) for n in fit.names)
    np.testing.assert_array_equal(fit.thermal_bias, np.zeros(3))


def test_long_run_covariance_of_correlated_rows_matches_its_theory():
    # One unknown read by axis 0 alone, residuals AR(1) with phi = 0.5 on
    # axis 0, white elsewhere. Long-run / plain variance of an AR(1) is
    # (1 + phi) / (1 - phi) = 3; the flat-top taper keeps all of it (phi^25
    # ~ 3e-8 where it starts to fall).
    from triadcal.identification.campaign.covariance import ResidualBlock, long_run_meats

    rng = np.random.default_rng(5)
    n, phi, lags = 200_000, 0.5, 50
    e = rng.standard_normal((n, 3))
    for t in range(1, n):
        e[t, 0] += phi * e[t - 1, 0]
    b = np.zeros((n, 3, 2))
    b[:, 0, 0] = 1.0
    b[:, 1, 1] = 1.0
    h_inv = np.linalg.inv(np.einsum("rka,rkb->ab", b, b))
    block = ResidualBlock([0, 1], b, e, np.arange(n), lags)
    meat, (ratio,) = long_run_meats([block], h_inv, np.zeros(2))
    var0 = 1.0 / (1.0 - phi**2)
    lr = (1 + phi) / (1 - phi)
    np.testing.assert_allclose(meat[0, 0] / n, var0 * lr, rtol=0.05)
    np.testing.assert_allclose(meat[1, 1] / n, 1.0, rtol=0.05)
    assert abs(meat[0, 1]) < 0.05 * np.sqrt(meat[0, 0] * meat[1, 1])
    np.testing.assert_allclose(ratio, [lr, 1.0, 1.0], rtol=0.05)


@pytest.mark.parametrize("rows, lags", [(60, 15), (300, 100)])
def test_sandwich_of_a_short_correlated_record_matches_the_spread_of_estimates(rows, lags):
    # A short record (3 axes) of AR(1) noise (phi = 0.5), fitted by least
    # squares with an offset per axis (unknowns only these rows see, like a
    # dynamic test's bias change: their scores sum to zero at the solution)
    # and one slope on a smooth regressor shared by the axes. The reported
    # covariance, H^-1 M H^-1 with M from the residuals' correlation, must
    # match the spread of the estimates over 800 seeded records (the
    # residuals' own correlation, uncorrected for what the fit takes from
    # it, reports a third less at 60 rows and 15 lags).
    from triadcal.identification.campaign.covariance import ResidualBlock, long_run_meats

    rng = np.random.default_rng(11)
    phi, trials = 0.5, 800
    x = np.sin(np.linspace(0.0, np.pi, rows))
    jac = np.zeros((rows, 3, 4))
    for k in range(3):
        jac[:, k, k] = 1.0
        jac[:, k, 3] = x * (1.0 + 0.5 * k)
    flat = jac.transpose(1, 0, 2).reshape(3 * rows, 4)
    h_inv = np.linalg.inv(flat.T @ flat)
    estimates, reported = [], []
    for _ in range(trials):
        e = rng.standard_normal((rows + 50, 3))
        for t in range(1, e.shape[0]):
            e[t] += phi * e[t - 1]
        noise = e[50:]
        theta = h_inv @ flat.T @ noise.T.reshape(-1)
        res = noise - np.einsum("rka,a->rk", jac, theta)
        block = ResidualBlock(list(range(4)), jac, res, np.arange(rows), lags)
        meat, _ = long_run_meats([block], h_inv, np.zeros(4))
        estimates.append(theta)
        reported.append(np.diag(h_inv @ meat @ h_inv))
    ratio = np.mean(reported, axis=0) / np.var(estimates, axis=0)
    # 800 trials: the spread's own variance is known to ~5 %.
    assert np.all((ratio > 0.85) & (ratio < 1.18)), ratio


@pytest.mark.parametrize("bump", [1.5, 0.0])
def test_sandwich_with_a_local_noise_scale_matches_the_spread_of_estimates(bump):
    # AR(1) noise (phi = 0.5) whose standard deviation grows (bump 1.5) from
    # 0.3 to 1.8 where a slope's regressor lives, as a dynamic test's noise
    # grows with the motion that fixes its point; or stays constant (bump 0).
    # The scale is estimated from the residuals over 50 rows (a quarter of
    # the bump's period). The reported variances must match the spread of
    # the estimates over 400 seeded records; with the growing noise a
    # stationary meat reports less than 0.6 of the slope's.
    from triadcal.identification.campaign.covariance import (
        ResidualBlock,
        local_noise_scale,
        long_run_meats,
    )

    rng = np.random.default_rng(11)
    rows, lags, phi, trials = 400, 40, 0.5, 400
    x = np.linspace(0.0, 4.0 * np.pi, rows)
    envelope = np.sin(x / 2.0) ** 4
    std = 0.3 + bump * envelope
    jac = np.zeros((rows, 3, 4))
    for k in range(3):
        jac[:, k, k] = 1.0
        jac[:, k, 3] = envelope * np.cos(3.0 * x) * (1.0 + 0.5 * k)
    flat = jac.transpose(1, 0, 2).reshape(3 * rows, 4)
    h_inv = np.linalg.inv(flat.T @ flat)
    estimates, scaled, stationary = [], [], []
    for _ in range(trials):
        e = rng.standard_normal((rows + 50, 3))
        for t in range(1, e.shape[0]):
            e[t] += phi * e[t - 1]
        noise = e[50:] * std[:, None]
        theta = h_inv @ flat.T @ noise.T.reshape(-1)
        res = noise - np.einsum("rka,a->rk", jac, theta)
        positions = np.arange(rows)
        scale = local_noise_scale(res, positions, 50)
        for out, s in ((scaled, scale), (stationary, None)):
            block = ResidualBlock(list(range(4)), jac, res, positions, lags, s)
            meat, _ = long_run_meats([block], h_inv, np.zeros(4))
            out.append(np.diag(h_inv @ meat @ h_inv))
        estimates.append(theta)
    spread = np.var(estimates, axis=0)
    ratio = np.mean(scaled, axis=0) / spread
    # 400 trials: the spread's own variance is known to ~7 %.
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio
    if bump:
        assert np.mean(stationary, axis=0)[3] / spread[3] < 0.6


def test_gauss_newton_at_its_minimum_ends_after_one_try():
    # A linear least squares whose cost carries a rounding noise of 1e-9 in
    # every residual (as a finite-difference Jacobian's model evaluation
    # does): Gauss-Newton must land on the closed-form solution within
    # 1e-3 of each unknown's std and end with one cost evaluation per
    # iteration, not by damping a step the noise refuses a dozen times.
    from types import SimpleNamespace

    from triadcal.identification.campaign.solver import gauss_newton

    rng = np.random.default_rng(3)
    a = rng.standard_normal((200, 3, 2))
    y = np.einsum("rka,a->rk", a, [0.3, -1.2]) + 0.01 * rng.standard_normal((200, 3))
    calls = {"cost": 0}

    def evaluate(x, g, jacobian=True):
        calls["cost"] += not jacobian
        res = y - np.einsum("rka,a->rk", a, x) + 1e-9 * np.sin(1e9 * np.sum(x))
        return res, [0, 1], a, None

    prob = SimpleNamespace(
        layout=SimpleNamespace(size=2, names=lambda: ["a", "b"]),
        evaluate=evaluate,
        priors=lambda: [],
    )
    group = SimpleNamespace(test="t")
    sigma = {"t": np.full((200, 3), 0.01)}
    robust = {"t": np.ones((200, 3))}
    x, iterations, converged = gauss_newton(prob, [group], np.zeros(2), sigma, robust, 12)
    flat = a.transpose(1, 0, 2).reshape(-1, 2)
    exact = np.linalg.lstsq(flat, y.T.reshape(-1), rcond=None)[0]
    std = 0.01 / np.sqrt(np.diag(flat.T @ flat))
    assert converged
    assert np.all(np.abs(x - exact) < 1e-3 * std)
    assert calls["cost"] == iterations


# Cross-axis coefficients of a pendulous accelerometer, about 50 ug/g^2 each
# (assumption: the size of Table 1's along-axis 47 ug/g^2, Canepa et al.).
CROSS = 50e-6 / G * np.array([[1.0, -0.8], [-0.6, 0.9], [0.7, -1.0]])


@pytest.fixture(scope="module")
def cross_axis_campaign():
    robot, sensor, tests, truth = distorted_campaign(
        LINES,
        f0=F0,
        d=0.0185,
        triad=dict(TRIAD, cross_axis=CROSS),
        noise_std=NOISE,
        seed=4,
        lag_s=0.0005,
        protocol=PROTOCOL,
    )
    return as_campaign(robot, sensor, tests, truth)


def test_pendulous_second_order_holds_cross_axis_terms(cross_axis_campaign):
    cam = cross_axis_campaign
    estimates = identify_campaign(cam, "campaign")  # second_order="pendulous" by default
    assert worst_ratio(cam, estimates) < 4.0
    fit = estimates[0].campaign_fit
    q = fit.second_order  # columns u_x^2, u_y^2, u_z^2, u_x u_y, u_x u_z, u_y u_z
    assert q[0, 5] == q[1, 4] == q[2, 3] == 0.0  # no product of two cross axes
    # The along-axis terms alone leave the cross-axis products in the lines.
    axial = IdentifyOptions(campaign=CampaignFitOptions(second_order="axial"))
    assert line_errors(cam, estimates) < 0.6 * line_errors(
        cam, identify_campaign(cam, "campaign", axial)
    )


def test_rows_where_a_held_joints_ringing_escapes_the_smoothing_are_left_out(distorted_fit):
    from triadcal.identification.campaign.groups import prepare_dynamic

    cam, _ = distorted_fit
    rec = cam.test(1, "dynamic")
    ref = np.asarray(cam.robot.reference_counts, dtype=float)
    cpr = np.asarray(cam.robot.counts_per_revolution, dtype=float)
    options = CampaignFitOptions()
    t_mid = 0.5 * (rec.t_joints[0] + rec.t_joints[-1])
    counts = rec.counts.copy()
    burst = np.abs(rec.t_joints - t_mid) < 0.05  # 40 Hz, 30 counts: far beyond a 0.1 s fit
    counts[burst, 1] += np.round(30 * np.sin(2 * np.pi * 40 * rec.t_joints[burst])).astype(int)
    ringing = dataclasses.replace(rec, counts=counts)
    plain = prepare_dynamic(rec, ref, cpr, options)
    rung = prepare_dynamic(ringing, ref, cpr, options)
    at = np.argmin(np.abs(plain.t - t_mid))
    assert plain.keep[at] and not rung.keep[at]
    # Elsewhere the same instants are kept.
    far = np.abs(plain.t - t_mid) > 0.3
    np.testing.assert_array_equal(plain.keep[far], rung.keep[far])


# The centres of percussion turned by about one sensor's misalignment against
# S (Canepa et al., Table 1: < 2 mrad), as when S follows non-orthonormal
# sensing axes and the centres stay on the case's axes.
ROTATION = np.array([1.0e-3, -1.5e-3, 2.0e-3])


def test_rotation_of_the_centres_of_percussion_recovered():
    robot, sensor, tests, truth = distorted_campaign(
        LINES,
        f0=F0,
        d=0.0185,
        triad=dict(TRIAD, percussion_rotation=ROTATION),
        noise_std=NOISE,
        seed=6,
        lag_s=0.0005,
        protocol=dataclasses.replace(PROTOCOL, f0_hz=0.5),  # the paper's eq. 11 rate
    )
    cam = as_campaign(robot, sensor, tests, truth)
    estimates = identify_campaign(cam, "campaign")
    assert worst_ratio(cam, estimates) < 4.0
    fit = estimates[0].campaign_fit
    std = np.sqrt(np.diag(fit.covariance)[[fit.names.index(f"w[{k}]") for k in range(3)]])
    assert np.all(np.abs(fit.percussion_rotation - ROTATION) < 4 * std), (
        fit.percussion_rotation,
        std,
    )
    # The dynamic tests see it. The residuals of these short tests correlate
    # over the whole record (their lags reach its length), which the
    # covariance counts: a fifth to two thirds of the prior's variance is left.
    assert np.all(std < 0.9 * CampaignFitOptions().percussion_rotation_prior_std)
    off = IdentifyOptions(campaign=CampaignFitOptions(percussion_rotation=False))
    plain = identify_campaign(cam, "campaign", off)
    assert line_errors(cam, estimates) < 0.6 * line_errors(cam, plain)


@pytest.fixture(scope="module")
def filtered_campaign():
    """A campaign whose triad channel is a first-order low-pass of time
    constant 2 ms sampled at 500 Hz (y_n = a y_(n-1) + (1 - a) u_n), with
    the lag and the curvature of its amplitude response worked out from its
    exact frequency response at 1 rad/s (the next terms are (omega T)^2 of
    these): (Campaign, lag s, kappa s^2)."""
    protocol = dataclasses.replace(PROTOCOL, f0_hz=0.5)  # the paper's eq. 11 rate
    robot, sensor, tests, truth = distorted_campaign(
        LINES, f0=F0, d=0.0185, triad=TRIAD, noise_std=1e-4, seed=8, protocol=protocol
    )
    a = np.exp(-1.0 / (protocol.accel_rate_hz * 0.002))
    response = (1 - a) / (1 - a * np.exp(-1j / protocol.accel_rate_hz))
    lag, kappa = -np.angle(response), -np.log(np.abs(response))
    filtered = []
    for rec in tests:
        zi = lfilter_zi([1 - a], [1, -a])[:, None] * rec.accel[0]
        acc = lfilter([1 - a], [1, -a], rec.accel, axis=0, zi=zi)[0]
        filtered.append(dataclasses.replace(rec, accel=acc))
    cam = Campaign(
        path="synthetic", robot=robot, sensor=sensor, tests=filtered, truth=truth, raw={}
    )
    return cam, lag, kappa


def test_the_triad_channels_amplitude_response_is_estimated(filtered_campaign):
    cam, lag, kappa = filtered_campaign
    estimates = identify_campaign(cam, "campaign")
    fit = estimates[0].campaign_fit
    assert abs(fit.lag_s - lag) < 4 * fit.lag_std_s + 1e-6
    assert abs(fit.response_curvature_s2 - kappa) < 4 * fit.response_curvature_std_s2
    assert fit.response_curvature_std_s2 < 0.5 * kappa  # told by the data
    assert worst_ratio(cam, estimates) < 4.0
    # Without it the motion's amplitude lost to the filter, kappa omega^2,
    # is read as shorter radii.
    plain = IdentifyOptions(campaign=CampaignFitOptions(response_curvature=False))
    assert line_errors(cam, estimates) < 0.7 * line_errors(
        cam, identify_campaign(cam, "campaign", plain)
    )
