"""The calibration-rig Diagram: an ideal triad reads the specific force at its
percussion points, computed independently from numpy FK of the true robot
along the simulated joint trajectory."""

import dataclasses

import numpy as np
from scipy.signal import lfilter, lfilter_zi
from support.rig import scenario_test_rig

from triadcal.diagrams.calibration_rig import RigOptions, make_calibration_rig, simulate_rig
from triadcal.diagrams.campaign_runner import (
    TRIAD_KINEMATICS,
    plan_tests,
    scenario_reference_counts,
    scenario_true_model,
    servo_params_for_campaign,
    start_configuration,
)
from triadcal.diagrams.motion_plans import arm_trajectory
from triadcal.diagrams.scenario import load_scenario, with_overrides
from triadcal.kinematics.sarcos import reference_counts
from triadcal.systems.ad_sampler import lowpass_discrete
from triadcal.systems.arm_plant import STANDARD_GRAVITY_M_S2, build_arm_plant
from triadcal.systems.servo_sizing import DEFAULT_BANDWIDTH_HZ
from triadcal.systems.triaxial_accelerometer_params import ideal


def _simulate(joint, kind, triad_params, scenario=None):
    options = RigOptions(log_analog=True, log_state=True, triad_kinematics=TRIAD_KINEMATICS[kind])
    rig, model, q_start, spec, _ = scenario_test_rig(joint, kind, triad_params, options, scenario)
    return model, q_start, spec, simulate_rig(rig, q_start=q_start, seed=3)


def test_ideal_triad_matches_specific_force_from_fk_during_dynamic_test():
    d = 0.0182
    model, q_start, spec, logs = _simulate(2, "dynamic", ideal(percussion_offset=d))
    h = 0.001
    np.testing.assert_allclose(np.diff(logs.t_joints), h, atol=1e-12)
    np.testing.assert_allclose(np.diff(logs.t_analog), h, atol=1e-12)
    # The analog readings on the joint samples' stamps.
    shift = int(round((logs.t_joints[0] - logs.t_analog[0]) / h))
    assert shift >= 0
    analog = logs.analog[shift : shift + len(logs.t_joints)]
    np.testing.assert_allclose(
        logs.t_analog[shift : shift + len(analog)], logs.t_joints[: len(analog)], atol=1e-12
    )
    T_WS = model.base_matrix @ model.forward_kinematics(logs.q_true)
    R = T_WS[:, :3, :3]
    g_W = np.array([0.0, 0.0, -STANDARD_GRAVITY_M_S2])
    # Second differences of the logged joint trajectory through numpy FK,
    # centred on each sample: the reading stamped t is the specific force of
    # the arm at t, every term (gravity, tangential, centripetal) at that
    # one instant. (Drake's Accelerometer on the discrete plant missed this
    # by up to 1.3 m/s^2 here: gravity a step ahead of the motion.)
    expected = np.full((len(logs.t_joints), 3), np.nan)
    for k in range(3):
        e_k = np.zeros(3)
        e_k[k] = 1.0
        p = np.einsum("tij,j->ti", R, d * e_k) + T_WS[:, :3, 3]  # percussion point k in W
        a = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / h**2  # centred at samples 1..N-2
        expected[1:-1, k] = np.einsum("tij,ti->tj", R[1:-1], a - g_W)[:, k]
    moving = (logs.t_joints > 0.5) & (logs.t_joints < spec.motion.duration_s - 0.2)
    moving[len(analog) :] = False
    err = np.abs(analog[moving[: len(analog)]] - expected[moving])
    # The motion is real: several m/s^2 of dynamic specific force.
    assert np.ptp(expected[moving], axis=0).max() > 5.0
    # Rounding only: positions of ~1 m differenced at h = 1 ms lose
    # ~1e-16 m / 1e-6 s^2 = 1e-10 m/s^2 per term.
    assert err.max() < 1e-7, err.max(axis=0)


def test_encoder_counts_are_the_floor_of_the_joint_angles_at_their_stamps():
    # Each joint its own resolution (the wrist's analog sensors of the real
    # arm may be given a coarser equivalent one).
    scenario = load_scenario("quick")
    cpr = [400_000.0, 200_000.0, 400_000.0, 100_000.0, 400_000.0, 65_536.0, 4096.0]
    scenario = with_overrides(
        scenario,
        joint_sensors=dataclasses.replace(scenario.joint_sensors, counts_per_revolution=cpr),
    )
    model, q_start, spec, logs = _simulate(2, "dynamic", ideal(), scenario)
    np.testing.assert_array_equal(model.counts_per_revolution, cpr)
    want = np.floor(logs.q_true * np.array(cpr) / (2 * np.pi)).astype(np.int64)
    moved = np.abs(logs.counts[:, 1] - logs.counts[0, 1]).max()
    assert moved > 50_000  # the joint really turns (eq. 11, 150 deg)
    np.testing.assert_array_equal(logs.counts, want)
    # q_ref keeps its angle at every resolution: the start reads the
    # reference angles rounded to each joint's counts.
    ref_deg = np.array([-43.0, -50.0, 89.0, 5.0, 25.0, 38.0, -24.0])  # triadcal.kinematics.sarcos
    assert np.all(np.abs(logs.counts[0] * 360.0 / np.array(cpr) - ref_deg) <= 360.0 / np.array(cpr))


def test_ad_samples_are_the_filtered_analog_readings_at_their_stamps():
    """The triad's only lag behind the encoders is its conditioning filter."""
    model, q_start, spec, logs = _simulate(2, "dynamic", ideal())
    scenario = load_scenario("quick")
    h = scenario.plant_time_step_s
    ax = scenario.ad.channels[0]
    a, b, c, d = (float(np.ravel(v)[0]) for v in lowpass_discrete(ax.cutoff_hz, h))
    # y = c x + d u, x+ = a x + b u  ->  H(z) = (d + (c b - a d) z^-1) / (1 - a z^-1), from rest.
    num, den = [d, c * b - a * d], [1.0, -a]
    zi = lfilter_zi(num, den)
    filtered = np.column_stack([lfilter(num, den, u, zi=zi * u[0])[0] for u in logs.analog.T])
    at = {int(round(t / h)): i for i, t in enumerate(logs.t_analog)}
    rows = [
        (j, at[int(round(t / h))]) for j, t in enumerate(logs.t_accel) if int(round(t / h)) in at
    ]
    assert len(rows) > 0.9 * len(logs.t_accel)
    j, i = np.array(rows).T
    lsb = (ax.range_max - ax.range_min) / 2**ax.bits
    assert np.ptp(filtered[i], axis=0).max() > 5.0
    assert np.abs(logs.accel[j] - filtered[i]).max() <= 0.5 * lsb * (1 + 1e-9)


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


def test_held_joints_deflect_by_the_missing_coupling_torque_over_the_servo_stiffness():
    """A held joint fed none of its dynamic coupling torque deflects, against
    the run with the exact feed-forward, by about coupling torque / static
    stiffness, lagging by the position loop."""
    scenario = load_scenario("quick-hard")
    model = scenario_true_model(scenario)
    q_start = start_configuration(model, scenario_reference_counts(scenario, model))
    specs = plan_tests(scenario, model, q_start, [2])
    spec = next(s for s in specs if s.kind == "dynamic")
    servo = servo_params_for_campaign(model, q_start, specs, scenario.plant_time_step_s)
    q = {}
    for fraction in (0.0, 1.0):
        rig = make_calibration_rig(
            true_model=model,
            servo_params=servo,
            triad_params=ideal(),
            ad_params=scenario.ad,
            joint_sensor_params=scenario.joint_sensors,
            q_start=q_start,
            joint_index=1,
            motion=spec.motion,
            time_step=scenario.plant_time_step_s,
            options=RigOptions(coupling_feedforward_fraction=fraction, log_state=True),
        )
        logs = simulate_rig(rig, q_start=q_start, seed=3)
        q[fraction] = logs.q_true
    deflection = q[0.0] - q[1.0]  # rad
    # The estimate: the coupling torque [M(q) qdd + C(q, qd) qd] of the
    # commanded motion from the plant, over the loop's static stiffness
    # K = Dm Kq Kp / (Kc + Ctl) (the PD command a position error needs to
    # hold a torque in steady state, triadcal.systems.hydraulic_servo_params).
    a = servo.arrays()
    K = (
        a["displacement"]
        * a["flow_gain"]
        * a["proportional_gain"]
        / (a["flow_pressure_coefficient"] + a["leakage_coefficient"])
    )
    plant = build_arm_plant(None, model, time_step=scenario.plant_time_step_s).plant
    context = plant.CreateDefaultContext()
    command = arm_trajectory(q_start, 1, spec.motion)
    rate, accel = command.derivative(1), command.derivative(2)
    estimate = np.empty_like(deflection)
    for k, t in enumerate(logs.t_joints):
        plant.SetPositions(context, command.value(t).ravel())
        plant.SetVelocities(context, rate.value(t).ravel())
        tau = plant.CalcMassMatrix(context) @ accel.value(t).ravel() + plant.CalcBiasTerm(context)
        estimate[k] = -tau / K
    counts = np.asarray(model.counts_per_revolution) / (2 * np.pi)
    peak_est = np.abs(estimate).max(axis=0) * counts
    peak_got = np.abs(deflection).max(axis=0) * counts
    held = [j for j in range(model.n) if j != 1 and peak_est[j] > 20.0]
    assert len(held) >= 3  # the test is not vacuous: tens of counts
    np.testing.assert_allclose(peak_got[held], peak_est[held], rtol=0.15)
    # The largest: the estimate through the position loop's lag (first
    # order, the servo design's 6 Hz bandwidth) follows it within 10 %.
    j = int(np.argmax(peak_est * (np.arange(model.n) != 1)))
    tau_loop = 1.0 / (2 * np.pi * DEFAULT_BANDWIDTH_HZ)
    decay = np.exp(-scenario.plant_time_step_s / tau_loop)
    lagged = lfilter([1 - decay], [1, -decay], estimate[:, j])
    assert np.abs(lagged - deflection[:, j]).max() < 0.1 * np.abs(estimate[:, j]).max()
