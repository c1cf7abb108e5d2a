"""Hydraulic servo: sizing (closed-loop poles), the system alone with fixed
inputs against closed forms, and the explicit coupling to discrete
MultibodyPlants (a pendulum, and the 7-joint arm)."""

import math

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint, RotationalInertia, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from triadcal.systems.hydraulic_servo import HydraulicServo, coupled_loop_poles
from triadcal.systems.hydraulic_servo_params import (
    HydraulicServoParams,
    oil_spring_frequency_hz,
    static_stiffness,
)
from triadcal.systems.servo_sizing import ServoSizing, servo_params_for_inertia

DT = 1e-3


def closed_loop_matrix(p: HydraulicServoParams, J: float) -> np.ndarray:
    """Continuous closed loop written from the ODEs, state [th, w, x_v, P]."""
    Kp, Kd = p.proportional_gain[0], p.derivative_gain[0]
    tau = p.spool_time_constant[0]
    Kq, Dm = p.flow_gain[0], p.displacement[0]
    Kce = p.flow_pressure_coefficient[0] + p.leakage_coefficient[0]
    Ch = p.volume[0] / (4 * p.bulk_modulus[0])
    return np.array(
        [
            [0, 1, 0, 0],
            [0, 0, 0, Dm / J],
            [-Kp / tau, -Kd / tau, -1 / tau, 0],
            [0, -Dm / Ch, Kq / Ch, -Kce / Ch],
        ]
    )


@pytest.mark.parametrize("J", [0.03, 1.5, 6.0])
def test_sizing_places_the_closed_loop_poles(J):
    p = servo_params_for_inertia(
        [J],
        ServoSizing(
            bandwidth_hz=7.0,
            hydraulic_frequency_hz=30.0,
            decay_rate_per_s=10.0,
            spool_bandwidth_hz=120.0,
        ),
    )
    ev = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(p, J)))
    W = 2 * math.pi * 30.0
    want = np.sort_complex(
        np.array(
            [
                -2 * math.pi * 7.0,
                -2 * math.pi * 120.0,
                complex(-10.0, math.sqrt(W**2 - 100.0)),
                complex(-10.0, -math.sqrt(W**2 - 100.0)),
            ]
        )
    )
    np.testing.assert_allclose(ev, want, rtol=1e-8)
    # The oil spring against J alone is a mode of tens of Hz.
    assert 25.0 < oil_spring_frequency_hz(p, [J])[0] < 35.0


def test_sampled_loop_correction_reaches_the_target_decay():
    for plant_first in (False, True):
        p = servo_params_for_inertia([0.2, 4.0], time_step=DT, plant_first=plant_first)
        s = coupled_loop_poles(p, [0.2, 4.0], DT, plant_first=plant_first)
        np.testing.assert_allclose(-s[:, -1].real, 12.0, rtol=1e-6)
    # Uncorrected, the one-step-later coupling is unstable at 1 ms and 25 Hz.
    raw = servo_params_for_inertia([1.0])
    assert coupled_loop_poles(raw, [1.0], DT, plant_first=False)[0, -1].real > 0


def _servo_alone(params, desired, measured, feedforward=None, t_end=0.05):
    builder = DiagramBuilder()
    servo = builder.AddSystem(
        HydraulicServo(params=params, time_step=DT, with_feedforward=feedforward is not None)
    )
    log = LogVectorOutput(servo.torque_output, builder, publish_period=DT)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    sctx = servo.GetMyMutableContextFromRoot(ctx)
    servo.desired_state_input.FixValue(sctx, desired)
    servo.measured_state_input.FixValue(sctx, measured)
    if feedforward is not None:
        servo.feedforward_torque_input.FixValue(sctx, feedforward)
    sim.AdvanceTo(t_end)
    L = log.FindLog(ctx)
    return servo, ctx, L.sample_times(), L.data()


def test_fixed_error_gives_the_closed_form_pressure_rise():
    p = servo_params_for_inertia([1.0])
    e = 0.01  # rad; Kp e well inside the stroke
    u = p.proportional_gain[0] * e
    assert u < p.spool_limit[0]
    servo, ctx, t, tau = _servo_alone(p, [e, 0.0], [0.0, 0.0])
    lam = (p.flow_pressure_coefficient[0] + p.leakage_coefficient[0]) / (
        p.volume[0] / (4 * p.bulk_modulus[0])
    )
    mu = 1 / p.spool_time_constant[0]
    Ch = p.volume[0] / (4 * p.bulk_modulus[0])
    # The sample at t = k DT is the state after k updates (zero-order hold
    # of u over each step, so the discrete solution is exact at t_k).
    ts = t
    P = (p.flow_gain[0] * u / Ch) * (
        (1 - np.exp(-lam * ts)) / lam - (np.exp(-mu * ts) - np.exp(-lam * ts)) / (lam - mu)
    )
    np.testing.assert_allclose(tau[0], p.displacement[0] * P, rtol=1e-9, atol=1e-9)


def test_spool_saturates_and_velocity_relieves_pressure():
    p = servo_params_for_inertia([1.0])
    w = 0.5  # rad/s measured joint rate
    servo, ctx, t, tau = _servo_alone(p, [1.0, 0.0], [0.0, w], t_end=1.0)
    np.testing.assert_allclose(servo.get_spool_position(ctx), p.spool_limit, rtol=1e-9)
    Kce = p.flow_pressure_coefficient[0] + p.leakage_coefficient[0]
    P_ss = (p.flow_gain[0] * p.spool_limit[0] - p.displacement[0] * w) / Kce
    np.testing.assert_allclose(tau[0, -1], p.displacement[0] * P_ss, rtol=1e-6)


def test_feedforward_and_holding_torque():
    p = servo_params_for_inertia([0.5, 2.0])
    tau_ff = np.array([3.0, -40.0])
    # Zero error: the feed-forward alone builds exactly tau_ff.
    _, _, _, tau = _servo_alone(p, np.zeros(4), np.zeros(4), feedforward=tau_ff, t_end=1.0)
    np.testing.assert_allclose(tau[:, -1], tau_ff, rtol=1e-6)
    # Holding state plus feed-forward is an equilibrium from the first step.
    builder = DiagramBuilder()
    servo = builder.AddSystem(HydraulicServo(params=p, time_step=DT, with_feedforward=True))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    for port, v in (
        (servo.desired_state_input, np.zeros(4)),
        (servo.measured_state_input, np.zeros(4)),
        (servo.feedforward_torque_input, tau_ff),
    ):
        port.FixValue(servo.GetMyMutableContextFromRoot(ctx), v)
    servo.set_holding_torque(ctx, tau_ff)
    sctx = servo.GetMyContextFromRoot(ctx)
    np.testing.assert_allclose(servo.torque_output.Eval(sctx), tau_ff, rtol=1e-12)
    sim = Simulator(diagram, ctx)
    sim.AdvanceTo(0.01)
    np.testing.assert_allclose(servo.torque_output.Eval(sctx), tau_ff, rtol=1e-9)


def _pendulum(J, *, sampled, step_deg=1.0, t_step=1.0, t_end=4.5, L=1.0):
    """Point mass on a horizontal-axis pin (gravity acting), driven by the
    servo, desired angle stepping by step_deg at t_step.  Returns
    (times, angle, tangential acceleration at radius L, servo params)."""
    m = J / L**2
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(DT))
    plant.SetUseSampledOutputPorts(sampled)
    body = plant.AddRigidBody(
        "link",
        SpatialInertia.MakeFromCentralInertia(m, [L, 0, 0], RotationalInertia(1e-9, 1e-9, 1e-9)),
    )
    joint = plant.AddJoint(
        RevoluteJoint("pin", plant.world_frame(), body.body_frame(), [0, 1, 0], damping=0.0)
    )
    plant.AddJointActuator("actuator", joint)
    plant.Finalize()
    p = servo_params_for_inertia([J], time_step=DT, plant_first=sampled)
    servo = builder.AddSystem(HydraulicServo(params=p, time_step=DT))
    th1 = math.radians(step_deg)
    traj = PiecewisePolynomial.ZeroOrderHold(
        [0.0, t_step, 100.0], np.array([[0.0, th1, th1], [0.0, 0.0, 0.0]])
    )
    src = builder.AddSystem(TrajectorySource(traj))
    builder.Connect(src.get_output_port(), servo.desired_state_input)
    builder.Connect(plant.get_state_output_port(), servo.measured_state_input)
    builder.Connect(servo.torque_output, plant.get_actuation_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, publish_period=DT)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(t_end)
    lg = log.FindLog(sim.get_context())
    t, x = lg.sample_times(), lg.data()
    acc = np.gradient(x[1], t) * L
    return t, x[0], acc, p, m * 9.81 * L


@pytest.mark.parametrize("sampled", [True, False])
@pytest.mark.parametrize("J", [0.03, 3.0])
def test_pendulum_step_settles_as_the_paper_observed(J, sampled):
    t, th, acc, p, tau_g = _pendulum(J, sampled=sampled)
    assert np.all(np.isfinite(th))
    # Static error under gravity (angle 0, full lever arm) = tau_g / stiffness.
    before = (t > 0.8) & (t < 1.0)
    e_static = tau_g / static_stiffness(p)[0]
    # (mass along +x, axis +y: gravity turns it positively)
    np.testing.assert_allclose(th[before].mean(), e_static, rtol=0.02)
    assert math.degrees(e_static) < 0.2
    # 10-90 % rise time of the 1 degree step: a 5-10 Hz first-order loop has
    # 2.2/(2 pi f) = 35-70 ms.
    after = t >= 1.0
    y = (th[after] - th[before].mean()) / math.radians(1.0)
    tr = t[after][np.argmax(y > 0.9)] - t[after][np.argmax(y > 0.1)]
    assert 0.035 <= tr <= 0.075
    # The oscillation at 1 m has died out below 1 mm/s^2 within 3 s.
    assert np.max(np.abs(acc[(t > 1.05) & (t < 1.2)])) > 0.1
    assert np.max(np.abs(acc[t > 4.0])) < 1e-3


def test_measured_decay_matches_the_sampled_loop_model():
    for sampled in (True, False):
        t, th, acc, p, _ = _pendulum(1.0, sampled=sampled, t_end=2.0)
        s = coupled_loop_poles(p, [1.0], DT, plant_first=sampled)[0, -1]
        # Envelope of the acceleration over two windows, 0.3 s apart.
        a1 = np.max(np.abs(acc[(t > 1.2) & (t < 1.3)]))
        a2 = np.max(np.abs(acc[(t > 1.5) & (t < 1.6)]))
        rate = math.log(a1 / a2) / 0.3
        np.testing.assert_allclose(rate, -s.real, rtol=0.15)


def test_seven_joint_arm_steps_settle_without_blow_up():
    sarcos = pytest.importorskip("triadcal.kinematics.sarcos")
    from triadcal.systems.arm_plant import build_arm_plant

    model = sarcos.nominal_model()
    q_ref = sarcos.reference_configuration()
    builder = DiagramBuilder()
    arm = build_arm_plant(builder, model, time_step=DT)
    plant = arm.plant
    n = plant.num_positions()
    pc = plant.CreateDefaultContext()
    plant.SetPositions(pc, q_ref)
    J = np.diag(plant.CalcMassMatrix(pc)).copy()
    tau_g = -plant.CalcGravityGeneralizedForces(pc)
    p = servo_params_for_inertia(J, time_step=DT)
    servo = builder.AddSystem(HydraulicServo(params=p, time_step=DT, with_feedforward=True))
    # Every joint steps by 1 degree at t = 0.2 s (harder than one at a time).
    q1 = q_ref + math.radians(1.0)
    traj = PiecewisePolynomial.ZeroOrderHold(
        [0.0, 0.2, 100.0],
        np.column_stack(
            [np.r_[q_ref, np.zeros(n)], np.r_[q1, np.zeros(n)], np.r_[q1, np.zeros(n)]]
        ),
    )
    src = builder.AddSystem(TrajectorySource(traj))
    ff = builder.AddSystem(ConstantVectorSource(tau_g))
    builder.Connect(src.get_output_port(), servo.desired_state_input)
    builder.Connect(plant.get_state_output_port(), servo.measured_state_input)
    builder.Connect(ff.get_output_port(), servo.feedforward_torque_input)
    builder.Connect(servo.torque_output, plant.get_actuation_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, publish_period=DT)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q_ref)
    servo.set_holding_torque(ctx, tau_g)
    sim.AdvanceTo(2.5)
    lg = log.FindLog(ctx)
    t, x = lg.sample_times(), lg.data()
    assert np.all(np.isfinite(x))
    # Held still before the step (equilibrium start), settled after it.
    assert np.max(np.abs(x[:n, t < 0.2] - q_ref[:, None])) < 1e-6
    assert np.max(np.abs(x[:n, -1] - q1)) < math.radians(0.2)
    acc = np.gradient(x[n:], t, axis=1)
    assert np.max(np.abs(acc[:, (t > 0.2) & (t < 0.4)])) > 1.0
    # The triad is at most 1.5 m from any axis (0.45 + 0.45 + 0.1 + 0.5 m),
    # so sum |joint accelerations| x 1.5 m bounds its tangential acceleration;
    # the joint rates are ~0, so the centripetal part is negligible.
    assert 1.5 * np.max(np.sum(np.abs(acc[:, t > 2.2]), axis=0)) < 1e-3
    assert np.max(np.abs(x[n:, t > 2.2])) < 1e-4


def test_params_round_trip_through_yaml():
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

    p = servo_params_for_inertia([0.2, 4.0], time_step=DT)
    assert yaml_load_typed(schema=HydraulicServoParams, data=yaml_dump_typed(p)) == p
    # An inconsistent set (one list one entry short) is refused.
    import dataclasses

    with pytest.raises(ValueError):
        HydraulicServo(params=dataclasses.replace(p, volume=p.volume[:1]), time_step=DT)
