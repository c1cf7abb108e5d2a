"""Joint-sensor quantizer: floors to counts, one count per 2 pi / cpr, holds
between samples."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from triadcal.systems.joint_sensor_quantizer import (
    JointSensorParams,
    JointSensorQuantizer,
    angles_to_counts,
)


def _counts_after_one_sample(quantizer, value):
    ctx = quantizer.CreateDefaultContext()
    quantizer.joint_state_input.FixValue(ctx, value)
    sim = Simulator(quantizer, ctx)
    sim.AdvanceTo(0.5 * quantizer.params.sample_period)  # the sample at t = 0
    return quantizer.counts_output.Eval(ctx)


def test_counts_step_by_one_per_resolution_and_floor():
    cpr = [400000.0, 4096.0]
    q = JointSensorQuantizer(
        params=JointSensorParams(counts_per_revolution=cpr, zero_angle=[0.0, 0.0]),
        positions_only=True,
    )
    lsb = 2 * math.pi / np.array(cpr)
    for k in (-3, 0, 1, 12345):
        inside = (k + 0.5) * lsb  # middle of count k
        np.testing.assert_array_equal(_counts_after_one_sample(q, inside), [k, k])
        below = (k - 0.25) * lsb  # just below the next-lower edge
        np.testing.assert_array_equal(_counts_after_one_sample(q, below), [k - 1, k - 1])


def test_zero_angle_and_state_input():
    params = JointSensorParams(counts_per_revolution=[400000.0, 400000.0], zero_angle=[0.1, -0.2])
    q = JointSensorQuantizer(params=params)  # takes the 2n plant state
    theta = np.array([0.1 + math.radians(90.0), -0.2 - math.radians(45.0) + 1e-9])
    c = _counts_after_one_sample(q, np.r_[theta, 5.0, -5.0])
    np.testing.assert_array_equal(c, [100000.0, -50000.0])
    np.testing.assert_array_equal(c, angles_to_counts(theta, [400000, 400000], [0.1, -0.2]))


def test_samples_at_1khz_and_holds():
    # A ramp of 1000.25 counts/s: sampled at t_k = k ms, held in between.
    cpr = 400000.0
    rate = 1000.25 * 2 * math.pi / cpr  # rad/s
    traj = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, rate]]))
    builder = DiagramBuilder()
    src = builder.AddSystem(TrajectorySource(traj))
    q = builder.AddSystem(
        JointSensorQuantizer(
            params=JointSensorParams.uniform(1, counts_per_revolution=cpr), positions_only=True
        )
    )
    builder.Connect(src.get_output_port(), q.joint_state_input)
    log = LogVectorOutput(q.counts_output, builder, publish_period=2.5e-4)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.02)
    L = log.FindLog(sim.get_context())
    t, c = L.sample_times(), L.data()[0]
    # A logger publishing at t sees the sample taken at the last sample
    # instant strictly before t (Drake runs t's updates after t's publish);
    # before any sample, the initial 0.
    t_held = (np.ceil(t / 1e-3 - 1e-9) - 1) * 1e-3
    want = np.where(t_held < 0, 0.0, np.floor(1000.25 * t_held + 1e-9))
    np.testing.assert_array_equal(c, want)
    assert np.all(np.diff(c) >= 0) and c[-1] == 19.0


def test_counts_of_the_sampled_angles_are_the_counts_output_bit_for_bit():
    # Angles on and next to count edges of three resolutions, one zeroed away from 0.
    cpr = [400000.0, 65536.0, 4096.0]
    zero = [0.0, 0.3, -1.1]
    params = JointSensorParams(counts_per_revolution=cpr, zero_angle=zero, sample_period=1e-3)
    edges = np.arange(-200, 200)[:, None] * (2 * math.pi / np.array(cpr)) + np.array(zero)
    angles = np.concatenate([edges, np.nextafter(edges, -np.inf), edges + 1e-12])
    times = 1e-3 * np.arange(len(angles))
    builder = DiagramBuilder()
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, angles.T)))
    q = builder.AddSystem(JointSensorQuantizer(params=params, positions_only=True))
    builder.Connect(src.get_output_port(), q.joint_state_input)
    logs = [
        LogVectorOutput(port, builder, publish_period=1e-3)
        for port in (q.sampled_angles_output, q.counts_output)
    ]
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(times[-1])
    sampled, counts = (log.FindLog(sim.get_context()).data().T for log in logs)
    assert len(np.unique(counts[:, 2])) > 100
    np.testing.assert_array_equal(angles_to_counts(sampled, cpr, np.array(zero)), counts)


def test_rejects_bad_parameters():
    with pytest.raises(ValueError):
        JointSensorQuantizer(
            params=JointSensorParams(counts_per_revolution=[0.0], zero_angle=[0.0])
        )
    with pytest.raises(ValueError):
        JointSensorQuantizer(
            params=JointSensorParams(counts_per_revolution=[1.0, 2.0], zero_angle=[0.0])
        )


def test_params_round_trip_through_yaml():
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

    p = JointSensorParams(counts_per_revolution=[400000.0, 65536.0], zero_angle=[0.0, 0.5])
    assert yaml_load_typed(schema=JointSensorParams, data=yaml_dump_typed(p)) == p
