"""The rig's two sensor chains: the Drake sensor systems evaluated at every
plant step (``in-loop``) and the same models applied to the recorded motion
after the run (``after-run``, the default), with settled holds skipped."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial
from support.rig import scenario_test_rig

from triadcal.diagrams.calibration_rig import (
    SETTLED_MOTION_RAD,
    RigOptions,
    simulate_rig,
    still_intervals,
)
from triadcal.systems.triaxial_accelerometer import temperature_record
from triadcal.systems.triaxial_accelerometer_params import qa700, with_paper_vibration


def _rig(joint, kind, triad, options):
    rig, _, q_start, _, scenario = scenario_test_rig(joint, kind, triad, options)
    return rig, q_start, scenario


def _noiseless(triad):
    # Every deterministic error of the preset, a temperature ramp, no noise.
    return dataclasses.replace(
        triad,
        noise_density=[0.0] * 3,
        temperature_fluctuation_std=0.0,
        temperature_drift_rate=0.002,
    )


@pytest.mark.parametrize("joint, kind", [(2, "dynamic"), (3, "static")])
def test_after_run_chain_reads_exactly_what_the_in_loop_systems_read(joint, kind):
    triad = qa700(3)
    if kind == "dynamic":
        triad = with_paper_vibration(triad, [0.6, 0.8, 0.0])
    triad = _noiseless(triad)
    logs = {}
    for chain in ("in-loop", "after-run"):
        rig, q_start, _ = _rig(
            joint,
            kind,
            triad,
            RigOptions(sensor_chain=chain, triad_kinematics="second-difference"),
        )
        logs[chain] = simulate_rig(rig, q_start=q_start, seed=3)
    a, b = logs["in-loop"], logs["after-run"]
    if kind == "static":
        # The holds were cut short, yet every sample is the same.
        assert b.skipped_steps > 0.05 * len(b.t_joints)
    for field in ("accel", "temperature", "counts"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    # Stamps: the same instants (written to the millisecond), one computed
    # from Drake's event times, the other from step numbers.
    for field in ("t_accel", "t_joints"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-12)
    # The readings really vary: the joint turns and the temperature ramps.
    assert np.ptp(a.accel, axis=0).max() > 1.0
    assert np.ptp(a.temperature) > 0.005


def test_after_run_noise_is_seeded_and_has_the_filtered_white_noise_level():
    triad = qa700(0)
    stats = {}
    for seed in (1, 1, 2):
        rig, q_start, _ = _rig(6, "static", triad, RigOptions())
        logs = simulate_rig(rig, q_start=q_start, seed=seed)
        stats.setdefault(seed, []).append(logs)
    first, again = stats[1]
    np.testing.assert_array_equal(first.accel, again.accel)
    np.testing.assert_array_equal(first.temperature, again.temperature)
    assert not np.array_equal(first.accel, stats[2][0].accel)
    # The analog readings at rest before the first step (the arm starts
    # settled): white noise of the per-step std, noise density times
    # sqrt(1 / (2 h)).
    rig, q_start, scenario = _rig(6, "static", triad, RigOptions(log_analog=True))
    logs = simulate_rig(rig, q_start=q_start, seed=1)
    h = scenario.plant_time_step_s
    expected = np.asarray(triad.noise_density) * np.sqrt(0.5 / h)
    rest = logs.t_analog < scenario.static.settle_s - 0.1
    assert rest.sum() > 1000
    measured = logs.analog[rest].std(axis=0)
    # Relative sampling error of a std from 1,400 samples: about 2 %.
    np.testing.assert_allclose(measured, expected, rtol=0.08)


def test_temperature_record_is_a_drift_plus_a_stationary_gauss_markov_term():
    triad = dataclasses.replace(
        qa700(0),
        initial_temperature=20.0,
        temperature_drift_rate=0.01,
        temperature_fluctuation_std=0.5,
        temperature_correlation_time=1.0,
        temperature_update_period=0.1,
    )
    h = 0.001
    steps = np.arange(0, 2_000_000, 100)  # one per update, 2,000 s
    T = temperature_record(triad, steps, h, np.random.default_rng(0))
    ramp = 20.0 + 0.01 * 0.1 * (-(-steps // 100))
    x = T - ramp
    # AR(1) x+ = phi x + sig w: stationary std the fluctuation std, lag-one
    # correlation phi = exp(-update / correlation time).
    assert abs(x.std() - 0.5) < 0.05
    phi = math.exp(-0.1 / 1.0)
    assert abs(np.corrcoef(x[1:], x[:-1])[0, 1] - phi) < 0.02
    # A step sees only the updates made strictly before it: step 0 the
    # initial temperature, steps 1..100 the first update.
    T0 = temperature_record(triad, np.array([0, 1, 100, 101]), h, np.random.default_rng(0))
    assert T0[0] == 20.0 and T0[1] == T0[2] != T0[3]


def test_still_intervals_cover_the_holds_of_a_step_command():
    h = 0.001
    # Hold at 0 until 1 s, move to 0.1 rad by 1.5 s, hold until 3 s.
    times = np.array([0.0, 1.0, 1.25, 1.5, 3.0])
    values = np.array([[0.0, 0.0, 0.05, 0.1, 0.1]])
    rates = np.array([[0.0, 0.0, 0.3, 0.0, 0.0]])
    command = PiecewisePolynomial.CubicHermite(times, values, rates)
    # Feed-forward knots inside each segment, torque following the command.
    knots = np.sort(
        np.concatenate([times[:-1] + 1e-6, 0.5 * (times[:-1] + times[1:]), times[1:] - 1e-6])
    )
    knots[0], knots[-1] = times[0], times[-1]
    torque = np.array([[5.0 + 10.0 * command.value(t).ravel()[0] for t in knots]])
    feedforward = PiecewisePolynomial.FirstOrderHold(knots, torque)
    intervals = still_intervals(command, feedforward, h)
    assert intervals == [(0, 999), (1501, 3000)]
    # A command that creeps by more than the tolerance is not still.
    creep = PiecewisePolynomial.CubicHermite(
        times, values + np.array([[0.0, 10 * SETTLED_MOTION_RAD, 0.05, 0.1, 0.1]]), rates
    )
    assert still_intervals(creep, feedforward, h)[0][0] >= 1000
