"""The calibration-rig Diagram: an ideal triad reads the specific force at its
percussion points, computed independently from numpy FK of the true robot
along the simulated joint trajectory."""

import dataclasses

import numpy as np

from diagrams.calibration_rig import make_calibration_rig, simulate_rig
from diagrams.campaign_runner import (
    plan_tests,
    scenario_true_model,
    servo_params_for_campaign,
    start_configuration,
)
from diagrams.scenario import load_scenario
from kinematics.lines import joint_lines_in_s0
from kinematics.sarcos import reference_counts
from systems.arm_plant import STANDARD_GRAVITY_M_S2
from systems.triaxial_accelerometer_params import ideal


def _simulate(joint, kind, triad_params):
    scenario = load_scenario("quick")
    model = scenario_true_model(scenario)
    q_start = start_configuration(model, reference_counts())
    specs = plan_tests(scenario, model, q_start, [joint])
    spec = next(s for s in specs if s.kind == kind)
    servo = servo_params_for_campaign(model, q_start, specs, scenario.plant_time_step_s)
    rig = make_calibration_rig(
        true_model=model, servo_params=servo, triad_params=triad_params, ad_config=scenario.ad,
        joint_sensor_config=scenario.joint_sensors, q_start=q_start, joint_index=joint - 1,
        motion=spec.motion, time_step=scenario.plant_time_step_s, log_analog=True, log_state=True)
    return model, q_start, spec, simulate_rig(rig, q_start=q_start, seed=3)


def test_ideal_triad_matches_specific_force_from_fk_during_dynamic_test():
    d = 0.0182
    model, q_start, spec, logs = _simulate(2, "dynamic", ideal(percussion_offset=d))
    h = 0.001
    np.testing.assert_allclose(np.diff(logs.t_joints), h, atol=1e-12)
    np.testing.assert_allclose(logs.t_analog, logs.t_joints, atol=1e-12)
    T_WS = model.base_matrix @ model.forward_kinematics(logs.q_true)
    R = T_WS[:, :3, :3]
    g_W = np.array([0.0, 0.0, -STANDARD_GRAVITY_M_S2])
    # Second differences of the logged joint trajectory through numpy FK. A
    # logged reading is the acceleration of the plant step before it (the
    # simulator publishes before that sample's torque update), i.e. the
    # second difference of the positions centred one sample earlier.
    expected = np.full((len(logs.t_joints), 3), np.nan)
    for k in range(3):
        e_k = np.zeros(3)
        e_k[k] = 1.0
        p = np.einsum("tij,j->ti", R, d * e_k) + T_WS[:, :3, 3]  # percussion point k in W
        a = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / h**2  # centred at samples 1..N-2
        expected[2:, k] = np.einsum("tij,ti->tj", R[1:-1], a - g_W)[:, k]
    # Error of that difference: about one step of the change of acceleration,
    # h |jerk|, bounded from the commanded eq. 11 motion alone: a point at
    # radius r has |jerk| = r sqrt((alpha_dot - w^3)^2 + (3 w alpha)^2).
    w0 = 2 * np.pi * 0.5
    tt = np.linspace(0.0, 2.0, 2001)
    half = abs(spec.motion.span_rad) / 2
    w, alpha, alpha_dot = half * w0 * np.sin(w0 * tt), half * w0**2 * np.cos(w0 * tt), -half * w0**3 * np.sin(w0 * tt)
    radius = joint_lines_in_s0(model, q_start)[1].distance_to_point(np.zeros(3)) + d
    jerk = radius * np.sqrt((alpha_dot - w**3) ** 2 + (3 * w * alpha) ** 2).max()
    bound = 2.0 * h * jerk
    moving = (logs.t_joints > 0.5) & (logs.t_joints < spec.motion.duration_s - 0.2)
    err = np.abs(logs.analog[moving] - expected[moving])
    # The motion is real: several m/s^2 of dynamic specific force.
    assert np.ptp(expected[moving], axis=0).max() > 5.0
    assert err.max() < bound, (err.max(axis=0), bound)


def test_ideal_triad_at_rest_reads_gravity_in_s():
    model, q_start, spec, logs = _simulate(6, "static", ideal())
    T_WS0 = model.base_matrix @ model.forward_kinematics(q_start)
    expected = T_WS0[:3, :3].T @ np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2])
    # The arm starts in equilibrium: the first samples are at rest at q_ref.
    first = logs.t_joints < 0.2
    np.testing.assert_allclose(logs.q_true[first], np.tile(q_start, (first.sum(), 1)), atol=1e-9)
    np.testing.assert_allclose(logs.analog[first], np.tile(expected, (first.sum(), 1)), atol=1e-6)


def test_held_joints_stay_within_a_count_in_still_windows():
    scenario = load_scenario("quick")
    model, q_start, spec, logs = _simulate(2, "static", dataclasses.replace(ideal()))
    dwell = scenario.static.settle_s + scenario.static.collect_s
    collect = (logs.t_joints % dwell) > scenario.static.settle_s
    held = np.delete(logs.counts[collect], 1, axis=1)
    assert np.abs(held - np.delete(reference_counts(), 1)).max() <= 1
