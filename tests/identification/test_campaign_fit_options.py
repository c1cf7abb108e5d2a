"""Every option of the whole-campaign fit (`CampaignFitOptions`) set away
from its default on a short closed-form campaign, its effect asserted
against the campaign's truth or as a property the fit would lose if it
ignored the option.

test_campaign_fit.py already does so for ``second_order`` (axial),
``percussion_rotation``, ``thermal``, ``max_iterations`` and
``response_curvature``; the campaigns here are built from its lines, triad
and noise.
"""

import dataclasses

import numpy as np
import pytest
from support import REST_FORCE as F0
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

from triadcal.formats.campaign import Campaign
from triadcal.identification.campaign.groups import prepare_dynamic
from triadcal.identification.campaign.options import CampaignFitOptions
from triadcal.identification.identify import IdentifyOptions, identify_campaign
from triadcal.identification.testing.synthetic import cosine_move
from triadcal.identification.testing.synthetic_triad import distorted_campaign

# Short tests (11 still positions 6 deg apart, eq. 11 at 0.5 Hz with 0.5 s
# of rest each side): about two seconds a fit.
QUICK = dataclasses.replace(PROTOCOL, n_steps=10, step_deg=6.0, f0_hz=0.5, rest_s=0.5)
TRUE_D, PRIOR_D = 0.0185, 0.0182  # m: d, and the campaign's prior on it (+- 0.25 mm)
LAG_S = 0.0005  # the triad's lag behind the encoders, s
# A vibration in every dynamic test (assumption: 10 Hz, within the paper's
# 9-21 Hz class, of 10-20 mm/s^2), which the default 4 Hz low-pass removes.
VIBRATION_HZ = 10.0
VIBRATION = np.array([0.02, -0.015, 0.01])  # m/s^2 per axis
# One solve (bias_change "auto" solves twice); otherwise the defaults.
BASE = CampaignFitOptions(bias_change="dynamic")


def _campaign(triad=TRIAD, seed=1, temperature=None) -> Campaign:
    robot, sensor, tests, truth = distorted_campaign(
        LINES,
        f0=F0,
        d=TRUE_D,
        triad=triad,
        noise_std=NOISE,
        seed=seed,
        lag_s=LAG_S,
        protocol=QUICK,
        temperature=temperature,
    )
    sensor = dataclasses.replace(sensor, percussion_offset_m=PRIOR_D)
    return as_campaign(robot, sensor, tests, truth)


def _with_dynamic(cam, change) -> Campaign:
    """``cam`` with each dynamic test's readings replaced by ``change(record)``."""
    tests = [
        dataclasses.replace(r, accel=change(r)) if r.kind == "dynamic" else r for r in cam.tests
    ]
    return dataclasses.replace(cam, tests=tests)


def _fit(cam, **changes):
    """The campaign method's estimates with BASE changed by ``changes``."""
    options = IdentifyOptions(campaign=dataclasses.replace(BASE, **changes))
    return identify_campaign(cam, "campaign", options)


def _std(fit, name) -> np.ndarray:
    """Standard deviations of the unknowns ``name[0..2]`` of ``fit``."""
    cols = [fit.names.index(f"{name}[{k}]") for k in range(3)]
    return np.sqrt(np.diag(fit.covariance)[cols])


def _dynamic(values: dict) -> np.ndarray:
    """The dynamic tests' entries of a per-test dict, stacked."""
    return np.array([v for k, v in values.items() if k.endswith("_dynamic")])


@pytest.fixture(scope="module")
def campaign():
    def vibrating(rec):
        return rec.accel + np.sin(2 * np.pi * VIBRATION_HZ * rec.t_accel)[:, None] * VIBRATION

    return _with_dynamic(_campaign(), vibrating)


@pytest.fixture(scope="module")
def base(campaign):
    return _fit(campaign)


def test_the_base_fit_finds_the_truth(campaign, base):
    # What the options below are compared with: every line, d (moved from
    # its prior) and the lag within 4 sigma of the truth.
    assert worst_ratio(campaign, base) < 4.0
    fit = base[0].campaign_fit
    assert fit.converged
    assert abs(fit.percussion_offset_m - TRUE_D) < 4 * fit.percussion_offset_std_m
    assert fit.percussion_offset_std_m < 0.2 * (TRUE_D - PRIOR_D)
    assert abs(fit.lag_s - LAG_S) < 4 * fit.lag_std_s


def test_gain_false_leaves_the_gain_identity(campaign, base):
    assert np.max(np.abs(base[0].campaign_fit.gain - np.eye(3))) > 1e-4  # the truth's few 1e-4
    fit = _fit(campaign, gain=False)[0].campaign_fit
    np.testing.assert_array_equal(fit.gain, np.eye(3))
    assert not any(n.startswith("L[") for n in fit.names)


def test_lag_false_keeps_the_starting_lag(campaign):
    # The per-joint fits that start the campaign fit take no lag: 0.
    fit = _fit(campaign, lag=False)[0].campaign_fit
    assert fit.lag_s == 0.0 and fit.lag_std_s == 0.0
    assert "tau" not in fit.names


def test_percussion_false_keeps_the_campaigns_offset(campaign, base):
    fit = _fit(campaign, percussion=False)[0].campaign_fit
    assert fit.percussion_offset_m == PRIOR_D and fit.percussion_offset_std_m == 0.0
    assert "d" not in fit.names
    # The default moves d off its prior, towards the truth.
    assert abs(base[0].campaign_fit.percussion_offset_m - PRIOR_D) > 0.2e-3


def test_a_tight_gain_prior_holds_the_gain_at_identity(campaign):
    fit = _fit(campaign, gain_prior_std=1e-8)[0].campaign_fit
    assert np.max(np.abs(fit.gain - np.eye(3))) < 1e-7


def test_a_tight_second_order_prior_holds_it_at_zero(campaign, base):
    assert np.max(np.abs(base[0].campaign_fit.second_order)) > 1e-6  # the truth's 2-4e-6 s^2/m
    fit = _fit(campaign, second_order_prior_std=1e-10)[0].campaign_fit
    assert np.max(np.abs(fit.second_order)) < 1e-9


def test_a_tight_percussion_rotation_prior_holds_it_at_zero(campaign, base):
    assert np.all(_std(base[0].campaign_fit, "w") > 1e-4)
    fit = _fit(campaign, percussion_rotation_prior_std=1e-8)[0].campaign_fit
    assert np.max(np.abs(fit.percussion_rotation)) < 1e-7
    assert np.all(_std(fit, "w") <= 1.01e-8)


def test_a_tight_response_curvature_prior_holds_kappa_at_zero(campaign, base):
    assert base[0].campaign_fit.response_curvature_std_s2 > 1e-7
    fit = _fit(campaign, response_curvature_prior_std=1e-10)[0].campaign_fit
    assert abs(fit.response_curvature_s2) < 1e-9
    assert fit.response_curvature_std_s2 <= 1.01e-10


def test_a_weighting_round_more_is_a_gauss_newton_round_more(campaign, base):
    # Each round of noise re-estimation runs Gauss-Newton again (one step
    # at least), from the same first round.
    estimates = _fit(campaign, weighting_rounds=4)
    assert estimates[0].campaign_fit.iterations >= base[0].campaign_fit.iterations + 2
    assert worst_ratio(campaign, estimates) < 4.0


def test_a_low_pass_above_the_vibration_leaves_it_in_the_residuals(campaign, base):
    # Filtered at 4 Hz the 10 Hz vibration is gone; at 16 Hz each axis keeps
    # its amplitude / sqrt(2) times the filter's gain there (a 4th-order
    # Butterworth run forward and backward: 1 / (1 + (f / fc)^8)).
    expected = np.abs(VIBRATION) / np.sqrt(2) / (1 + (VIBRATION_HZ / 16.0) ** 8)
    assert np.all(_dynamic(base[0].campaign_fit.residual_rms) < 0.05 * expected)
    estimates = _fit(campaign, lowpass_hz=16.0)
    rms = _dynamic(estimates[0].campaign_fit.residual_rms)
    np.testing.assert_allclose(rms, np.broadcast_to(expected, rms.shape), rtol=0.05)
    assert worst_ratio(campaign, estimates) < 4.0


def test_the_model_rate_sets_the_rows_of_a_dynamic_test(campaign):
    # The 500 Hz readings taken every 10th sample at 50 Hz (every 5th at
    # the default 100 Hz, every 2nd at 250 Hz); the lines do not depend on it.
    rec = campaign.test(1, "dynamic")
    ref = np.asarray(campaign.robot.reference_counts, dtype=float)
    cpr = np.asarray(campaign.robot.counts_per_revolution, dtype=float)
    for rate, step in ((100.0, 0.01), (250.0, 0.004), (50.0, 0.02)):
        group = prepare_dynamic(rec, ref, cpr, dataclasses.replace(BASE, model_rate_hz=rate))
        np.testing.assert_allclose(np.diff(group.t), step, rtol=1e-9)
    assert worst_ratio(campaign, _fit(campaign, model_rate_hz=50.0)) < 4.0


def test_a_short_correlation_window_counts_the_dynamic_rows_as_independent(campaign, base):
    # One lag (10 ms at 100 Hz): a long-run to plain variance ratio of at
    # most 1 + 2 |rho_1| <= 3, where the residuals behind the 4 Hz low-pass
    # correlate over a tenth of a second; the points' std shrink.
    estimates = _fit(campaign, correlation_window_s=0.01)
    assert np.all(_dynamic(estimates[0].campaign_fit.correlation_inflation) <= 3.0)
    for short, default in zip(estimates, base):
        assert short.point_std_m < 0.6 * default.point_std_m


def test_a_short_smoothing_window_lets_the_encoder_quantisation_in(campaign, base):
    # Differentiated twice over 20 ms instead of 100 ms, the encoders'
    # quantisation reaches the modelled accelerations.
    estimates = _fit(campaign, smoothing_window_s=0.02)
    short = _dynamic(estimates[0].campaign_fit.residual_rms)
    assert np.max(short) > 10 * np.max(_dynamic(base[0].campaign_fit.residual_rms))


def test_a_local_noise_level_widens_the_std_where_the_noise_grows_with_the_motion(campaign):
    # Extra noise in each dynamic test growing as omega^2 (to 5 mm/s^2 at
    # the peak rate), where the rows that fix the point lie: a stationary
    # noise (None) reports too small a point std.
    rng = np.random.default_rng(12)

    def noisier(rec):
        _, omega, _ = cosine_move(
            rec.t_accel, QUICK.rest_s, QUICK.f0_hz, 0.0, np.deg2rad(QUICK.theta_s_deg)
        )
        level = 10 * NOISE * (omega / np.max(np.abs(omega))) ** 2
        return rec.accel + level[:, None] * rng.standard_normal(rec.accel.shape)

    cam = _with_dynamic(campaign, noisier)
    local = _fit(cam)
    assert worst_ratio(cam, local) < 4.0
    for stationary, default in zip(_fit(cam, local_noise_window_s=None), local):
        assert stationary.point_std_m < 0.85 * default.point_std_m


def test_held_joints_response_follows_a_held_joints_deflection(campaign):
    # Joint 2 held while joint 1 turns, deflecting by its coupling torque,
    # k omega_1^2 (30 counts at the peak rate), which it reads to the
    # count. The fit's preparation of the test with held_joints="response"
    # finds its acceleration, k d^2(omega_1^2)/dt^2 in closed form, closer
    # than the readings smoothed.
    rec = campaign.test(1, "dynamic")
    res = 2 * np.pi / float(campaign.robot.counts_per_revolution[1])
    w0, amplitude = 2 * np.pi * QUICK.f0_hz, np.deg2rad(QUICK.theta_s_deg)
    t = rec.t_joints
    _, omega, _ = cosine_move(t, QUICK.rest_s, QUICK.f0_hz, 0.0, amplitude)
    k = 30 * res / (amplitude * w0 / 2) ** 2  # rad per (rad/s)^2
    counts = rec.counts.copy()
    counts[:, 1] += np.round(k * omega**2 / res).astype(np.int64)
    held = dataclasses.replace(rec, counts=counts)
    # omega^2 = (A w0 / 2)^2 (1 - cos 2 w0 tau) / 2 while the joint moves.
    inside = (t > QUICK.rest_s + 0.2) & (t < QUICK.rest_s + 1 / QUICK.f0_hz - 0.2)
    tau = t[inside] - QUICK.rest_s
    true = k * (amplitude * w0 / 2) ** 2 * 2 * w0**2 * np.cos(2 * w0 * tau)
    ref = np.asarray(campaign.robot.reference_counts, dtype=float)
    cpr = np.asarray(campaign.robot.counts_per_revolution, dtype=float)
    errors = {}
    for model in ("readings", "response"):
        group = prepare_dynamic(held, ref, cpr, dataclasses.replace(BASE, held_joints=model))
        alpha = group.motions[1].at(t[inside])[2]
        errors[model] = np.sqrt(np.mean((alpha - true) ** 2))
    assert errors["response"] < 0.6 * errors["readings"], errors


# --- a robust loss: one knock in a dynamic test ------------------------------


@pytest.fixture(scope="module")
def knocked(campaign):
    """The campaign with a knock of 3 m/s^2 on every axis in one sample of
    joint 1's dynamic test, 0.4 s into its motion; its fits by each loss."""

    def knock(rec):
        acc = rec.accel.copy()
        if rec.joint == 1:
            acc[np.searchsorted(rec.t_accel, QUICK.rest_s + 0.4)] += 3.0
        return acc

    cam = _with_dynamic(campaign, knock)
    return cam, {loss: _fit(cam, loss=loss) for loss in ("linear", "huber", "soft_l1")}


def _point_error(cam, estimate) -> float:
    return float(np.linalg.norm(estimate.point - cam.truth.joint(estimate.joint).axis_point))


@pytest.mark.parametrize("loss", ["huber", "soft_l1"])
def test_a_robust_loss_lessens_a_knocks_pull_on_the_point(knocked, base, loss):
    cam, fits = knocked
    linear = _point_error(cam, fits["linear"][0])
    assert linear > 3 * _point_error(cam, base[0])  # the knock matters
    assert _point_error(cam, fits[loss][0]) < 0.6 * linear
    assert worst_ratio(cam, fits[loss]) < 4.0


def test_a_loss_scale_beyond_every_residual_is_the_linear_loss(knocked):
    cam, fits = knocked
    wide = _fit(cam, loss="huber", loss_scale=1e6)
    for e, linear, huber in zip(wide, fits["linear"], fits["huber"]):
        np.testing.assert_allclose(e.point, linear.point, rtol=0, atol=1e-12)
        assert np.linalg.norm(huber.point - linear.point) > 0.1 * linear.point_std_m


# --- bias changes: every test's bias off the first's ---------------------------


@pytest.fixture(scope="module")
def jumped():
    """A campaign whose triad bias steps between tests (assumption: up to
    10 mm/s^2, about 1 mg, per axis: a triad's bias from one switch-on to
    the next), the steps against the first test, and its per-test fit."""
    cam = _campaign()
    rng = np.random.default_rng(9)
    steps = {r.name: rng.uniform(-1e-2, 1e-2, 3) for r in cam.tests[1:]}
    tests = [cam.tests[0]] + [
        dataclasses.replace(r, accel=r.accel + steps[r.name]) for r in cam.tests[1:]
    ]
    cam = dataclasses.replace(cam, tests=tests)
    return cam, steps, _fit(cam, bias_change="per-test")


def test_per_test_bias_changes_recover_each_tests_step(jumped):
    cam, steps, estimates = jumped
    fit = estimates[0].campaign_fit
    assert sorted(fit.bias_changes) == sorted(steps)
    for name, step in steps.items():
        assert np.all(np.abs(fit.bias_changes[name] - step) < 4 * _std(fit, f"db:{name}"))
    assert worst_ratio(cam, estimates) < 4.0


@pytest.mark.parametrize("choice, tests", [("dynamic", "_dynamic"), ("none", None)])
def test_fewer_bias_changes_leave_the_steps_in_the_lines(jumped, choice, tests):
    cam, steps, per_test = jumped
    estimates = _fit(cam, bias_change=choice)
    fit = estimates[0].campaign_fit
    assert sorted(fit.bias_changes) == sorted(n for n in steps if tests and n.endswith(tests))
    assert line_errors(cam, estimates) > 2 * line_errors(cam, per_test)


# --- thermal priors ---------------------------------------------------------------


@pytest.fixture(scope="module")
def thermal():
    """A campaign whose triad warms by 1.5 degC over each test, its bias and
    scale factor following (test_campaign_fit's THERMAL_TRIAD), and its fit."""
    cam = _campaign(triad=THERMAL_TRIAD, seed=3, temperature=warming)
    return cam, _fit(cam)


@pytest.mark.parametrize(
    "option, name, truth",
    [
        ("thermal_bias_prior_std", "bT", THERMAL_TRIAD["thermal_bias"]),
        ("thermal_scale_prior_std", "sT", THERMAL_TRIAD["thermal_scale"]),
    ],
)
def test_a_tight_thermal_prior_holds_its_coefficients_at_zero(thermal, option, name, truth):
    cam, estimates = thermal
    attribute = {"bT": "thermal_bias", "sT": "thermal_scale"}[name]
    fit = estimates[0].campaign_fit
    # The default prior lets the data tell them (the truth within 4 sigma).
    assert np.all(np.abs(getattr(fit, attribute) - truth) < 4 * _std(fit, name))
    assert np.all(np.abs(truth) > _std(fit, name))
    tight = _fit(cam, **{option: 1e-10})[0].campaign_fit
    assert np.max(np.abs(getattr(tight, attribute))) < 1e-9
    assert np.all(_std(tight, name) <= 1.01e-10)
