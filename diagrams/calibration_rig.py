"""The calibration-rig Diagram: the hydraulic PD arm, its commanded test
motion, the triad with its errors, the A/D and the joint sensors, with
loggers at the rates the campaign files hold.

    TrajectorySource (q_d, qdot_d) ----> HydraulicServo --torque--> MultibodyPlant
    TrajectorySource (feed-forward) ---^      ^ state                 |   |
                                              +-----------------------+   |
    plant body kinematics --> TriaxialAccelerometer --> ADSampler --> log (500 Hz)
    plant state --> JointSensorQuantizer --> log (1 kHz)

The servo's feed-forward is the inverse dynamics of the true arm along the
commanded motion plus the valve opening the commanded rate needs, tabulated
before the run (model-based feed-forward; without it the held joints sag by
hundreds of counts while another joint moves). The held joints may be fed
only a share of their dynamic coupling torque, as by a controller whose
model of the arm's coupling is that much off: they then deflect, like a
stiff but finite spring, by the rest of it over the servo's static
stiffness. Randomness comes only from
the RandomSource inputs, seeded once per run with ``SetRandomContext``.

Timing: encoder samples are stamped with their sampling instant, triad
samples with the instant of the arm's motion they describe before the
conditioning filter (the triad's specific force is a second difference of
poses, one plant step old: ``systems.percussion_point_kinematics``). The
triad then lags the encoders by its conditioning filter only: 0.5 ms for
the 250 Hz filter discretised at the 1 ms plant step (a two-sample average;
the analog filter's delay would be 0.64 ms), checked by tests/test_rig.py.
A real rig has a lag of its own; the identification estimates it.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from diagrams.motion_plans import JointMotion, arm_trajectory
from systems.ad_sampler import ADSampler, ADSamplerParams
from systems.arm_plant import build_arm_plant
from systems.hydraulic_servo import HydraulicServo
from systems.joint_sensor_quantizer import (
    JointSensorParams,
    JointSensorQuantizer,
    angles_to_counts,
)
from systems.triaxial_accelerometer import add_triaxial_accelerometer


@dataclass
class RigLogs:
    """What one simulated test produced.

    t_accel (N,) s: sampling instants; accel (N, 3) m/s^2, specific force in
    S after the A/D; temperature (N,) deg C after the A/D; t_joints (M,) s;
    counts (M, n) int64. When logged (for tests, never written to
    campaigns): q_true (M, n) rad, the plant's joint angles at t_joints;
    analog (K, 3) m/s^2 at t_analog (K,) s, the triad before the A/D.
    """

    t_accel: np.ndarray
    accel: np.ndarray
    temperature: np.ndarray
    t_joints: np.ndarray
    counts: np.ndarray
    q_true: np.ndarray = None
    t_analog: np.ndarray = None
    analog: np.ndarray = None


def feedforward_torque(
    plant,
    trajectory: PiecewisePolynomial,
    servo_params,
    *,
    moving_joint: int,
    coupling_fraction: float = 1.0,
):
    """Tabulated feed-forward (N m) along ``trajectory``: inverse dynamics
    M(q) qdd + C(q, qd) qd - tau_g(q) + damping qd, plus Dm^2/(Kc + Ctl) qd_d,
    the torque-equivalent of the valve opening that a rate qd_d needs.

    On the held joints (all but ``moving_joint``, 0-based) only
    ``coupling_fraction`` of the dynamic coupling torque, their rows of
    M(q) qdd + C(q, qd) qd, is fed forward (gravity always in full): with a
    fraction below 1 a held joint deflects by about
    (1 - coupling_fraction) coupling torque / servo static stiffness."""
    if not 0.0 <= coupling_fraction <= 1.0:
        raise ValueError(f"coupling_fraction must lie in [0, 1], got {coupling_fraction}")
    held = np.ones(plant.num_velocities(), dtype=bool)
    held[moving_joint] = False
    context = plant.CreateDefaultContext()
    # Knots inside each segment of the command: just after its start, its
    # middle and just before its end, so that a jump of the commanded
    # acceleration at a breakpoint stays a jump (the command holds still
    # between breakpoints far apart).
    breaks = np.array(trajectory.get_segment_times())
    a, b = breaks[:-1], breaks[1:]
    eps = 1e-6 * (b - a)
    times = np.sort(np.concatenate([a + eps, 0.5 * (a + b), b - eps]))
    times[0], times[-1] = breaks[0], breaks[-1]
    d1, d2 = trajectory.derivative(1), trajectory.derivative(2)
    damping = np.array(
        [
            plant.get_joint(j).default_damping()
            for j in plant.GetJointIndices()
            if plant.get_joint(j).num_velocities() == 1
        ]
    )
    a = servo_params.arrays()
    rate_gain = a["displacement"] ** 2 / (a["flow_pressure_coefficient"] + a["leakage_coefficient"])
    torques = np.empty((plant.num_velocities(), times.size))
    for k, t in enumerate(times):
        q, v, vd = trajectory.value(t).ravel(), d1.value(t).ravel(), d2.value(t).ravel()
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        dynamic = plant.CalcMassMatrix(context) @ vd + plant.CalcBiasTerm(context)
        if coupling_fraction != 1.0:
            dynamic[held] *= coupling_fraction
        torques[:, k] = (
            dynamic - plant.CalcGravityGeneralizedForces(context) + damping * v + rate_gain * v
        )
    return PiecewisePolynomial.FirstOrderHold(times, torques)


@dataclass
class CalibrationRig:
    """The built rig: ``diagram`` and the handles a caller needs."""

    diagram: object
    arm: object
    servo: HydraulicServo
    triad: object
    ad: ADSampler
    joint_sensors: JointSensorQuantizer
    accel_log: object
    joints_log: object
    state_log: object
    analog_log: object
    feedforward: PiecewisePolynomial
    duration_s: float
    time_step: float


@dataclass(frozen=True)
class RigOptions:
    """Options of `make_calibration_rig`.

    Attributes
    ----------
    coupling_feedforward_fraction : float
        Share, in [0, 1], of the held joints' dynamic coupling torque in the
        servo feed-forward (`feedforward_torque`).
    log_analog : bool
        Also log the triad's analog output (before the A/D, m/s^2) at every
        plant step.
    log_state : bool
        Also log the plant's joint angles (rad) at the joint-sensor rate
        (for tests).
    meshcat : Meshcat or None
        Optional Meshcat to watch the arm.
    triad_kinematics : str
        How the triad's ideal specific force is computed, one of
        ``systems.triaxial_accelerometer.KINEMATICS``.
    """

    coupling_feedforward_fraction: float = 1.0
    log_analog: bool = False
    log_state: bool = False
    meshcat: object = None
    triad_kinematics: str = "second-difference"


def make_calibration_rig(
    *,
    true_model,
    servo_params,
    triad_params,
    ad_params: ADSamplerParams,
    joint_sensor_params: JointSensorParams,
    q_start,
    joint_index: int,
    motion: JointMotion,
    time_step: float,
    options: RigOptions = RigOptions(),
) -> CalibrationRig:
    """Build the rig for one test of joint ``joint_index`` (0-based).

    true_model: DHModel of the simulated arm. ad_params: the triad's
    conditioning and A/D, its filter_period the plant step.
    joint_sensor_params: the joint sensors (one counts per revolution per
    joint, zero angles 0). q_start: (n,) rad, where every test starts (q_ref).
    motion: the joint's commanded motion. time_step: plant and servo step (s).
    options: feed-forward share, extra loggers, viewer and triad kinematics
    (`RigOptions`).
    """
    builder = DiagramBuilder()
    # A discrete plant and a discrete servo, both updated every ``time_step``
    # from the same state, so the plant's reported acceleration (that of the
    # step just taken) and its pose form a consistent pair, one step old: a
    # pure lag the identification estimates. (With a continuous plant the
    # servo's torque changes at the instant the sensors sample, so the triad
    # would see the previous step's torque with the new pose.)
    arm = build_arm_plant(
        builder,
        true_model,
        time_step=time_step,
        with_scene_graph=options.meshcat is not None,
        discrete_contact_approximation="kTamsi",
    )
    plant = arm.plant
    servo, ff_trajectory = _add_commanded_servo(
        builder,
        plant,
        servo_params,
        trajectory=arm_trajectory(q_start, joint_index, motion),
        joint_index=joint_index,
        time_step=time_step,
        coupling_fraction=options.coupling_feedforward_fraction,
    )
    triad = add_triaxial_accelerometer(
        builder,
        plant,
        arm.triad_body,
        RigidTransform(),
        params=triad_params,
        time_step=time_step,
        name="triad",
        kinematics=options.triad_kinematics,
    )
    ad, sensors = _add_sensor_chain(
        builder, plant, triad, ad_params, joint_sensor_params, time_step
    )
    logs = _add_loggers(builder, plant, triad, ad, sensors, time_step, options)
    if options.meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        MeshcatVisualizer.AddToBuilder(builder, arm.scene_graph, options.meshcat)
    diagram = builder.Build()
    return CalibrationRig(
        diagram,
        arm,
        servo,
        triad,
        ad,
        sensors,
        *logs,
        ff_trajectory,
        motion.duration_s,
        time_step,
    )


def _add_commanded_servo(
    builder, plant, servo_params, *, trajectory, joint_index, time_step, coupling_fraction
):
    """Adds the commanded motion, its feed-forward and the servo driving the
    plant; returns the servo and the feed-forward torque trajectory (N m)."""
    command = builder.AddNamedSystem(
        "command", TrajectorySource(trajectory, output_derivative_order=1)
    )
    ff_trajectory = feedforward_torque(
        plant,
        trajectory,
        servo_params,
        moving_joint=joint_index,
        coupling_fraction=coupling_fraction,
    )
    feedforward = builder.AddNamedSystem("feedforward", TrajectorySource(ff_trajectory))
    servo = builder.AddNamedSystem(
        "servo", HydraulicServo(params=servo_params, time_step=time_step, with_feedforward=True)
    )
    builder.Connect(command.get_output_port(), servo.desired_state_input)
    builder.Connect(plant.get_state_output_port(), servo.measured_state_input)
    builder.Connect(feedforward.get_output_port(), servo.feedforward_torque_input)
    builder.Connect(servo.torque_output, plant.get_actuation_input_port())
    return servo, ff_trajectory


def _add_sensor_chain(builder, plant, triad, ad_params, joint_sensor_params, time_step):
    """Adds the triad's A/D and the joint sensors, after checking their
    parameters against the plant; returns both systems."""
    n = plant.num_positions()
    if abs(ad_params.filter_period - time_step) > 1e-12 * time_step:
        raise ValueError(
            f"ad_params.filter_period {ad_params.filter_period} s is not the plant step "
            f"{time_step} s"
        )
    if len(joint_sensor_params.counts_per_revolution) != n:
        raise ValueError(f"joint_sensor_params has no {n} joints")
    ad = builder.AddNamedSystem("ad", ADSampler(params=ad_params))
    analog = builder.AddNamedSystem("analog_mux", Multiplexer([3, 1]))
    builder.Connect(triad.specific_force_output, analog.get_input_port(0))
    builder.Connect(triad.temperature_output, analog.get_input_port(1))
    builder.Connect(analog.get_output_port(), ad.analog_input)

    sensors = builder.AddNamedSystem(
        "joint_sensors",
        JointSensorQuantizer(params=joint_sensor_params),
    )
    builder.Connect(plant.get_state_output_port(), sensors.joint_state_input)
    return ad, sensors


def _add_loggers(builder, plant, triad, ad, sensors, time_step, options):
    """Adds the loggers; returns (accel_log, joints_log, state_log,
    analog_log), the last two None unless ``options`` asks for them."""
    accel_period = ad.params.sample_period
    joints_period = sensors.params.sample_period
    # The loggers take the held samples; simulate_rig rounds them to codes
    # and counts afterwards with the converters' own arithmetic (the same
    # numbers as logging the rounded ports, without evaluating the
    # converters at every sample).
    accel_log = LogVectorOutput(ad.held_output, builder, publish_period=accel_period)
    joints_log = LogVectorOutput(
        sensors.sampled_angles_output, builder, publish_period=joints_period
    )
    state_log = (
        LogVectorOutput(plant.get_state_output_port(), builder, publish_period=joints_period)
        if options.log_state
        else None
    )
    analog_log = (
        LogVectorOutput(triad.specific_force_output, builder, publish_period=time_step)
        if options.log_analog
        else None
    )
    return accel_log, joints_log, state_log, analog_log


def simulate_rig(rig: CalibrationRig, *, q_start, seed: int) -> RigLogs:
    """Run ``rig`` from rest at ``q_start`` (rad) in steady state (servo
    pressures holding the feed-forward torque, filters settled), noise seeded
    with ``seed``, to the end of its motion."""
    simulator = Simulator(rig.diagram)
    context = simulator.get_mutable_context()
    rig.diagram.SetRandomContext(context, RandomGenerator(int(seed)))
    plant = rig.arm.plant
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q_start)
    rig.servo.set_holding_torque(context, rig.feedforward.value(0.0).ravel())
    counts0 = angles_to_counts(
        q_start,
        rig.joint_sensors.params.counts_per_revolution,
        rig.joint_sensors.params.zero_angle,
    )
    rig.joint_sensors.set_counts(context, counts0)
    # Start the triad's position history and the analog filters at rest.
    rig.triad.set_at_rest(context)
    ideal = rig.triad.ideal_specific_force_output.Eval(rig.triad.GetMyContextFromRoot(context))
    temperature = rig.triad.temperature_output.Eval(rig.triad.GetMyContextFromRoot(context))
    rig.ad.set_steady_input(context, np.concatenate([ideal, temperature]))
    simulator.Initialize()
    simulator.AdvanceTo(rig.duration_s)
    accel = rig.accel_log.FindLog(context)
    joints = rig.joints_log.FindLog(context)
    state = rig.state_log.FindLog(context) if rig.state_log is not None else None
    n = plant.num_positions()
    analog = rig.analog_log.FindLog(context) if rig.analog_log is not None else None
    # Stamps (checked by tests/test_rig.py): every record is stamped with
    # the instant of the plant state it describes, taking the state logger's
    # time base as the reference. A logger publishing at t_k reads an A/D
    # sample-and-hold output sampled at t_k - period (Drake's event order),
    # which is the filter's output for the triad readings published at
    # t_k - period; those readings describe the arm latency_steps plant
    # steps earlier (PercussionPointSpecificForce). The encoder counts the
    # joints logger publishes at t_k are those of the state it publishes at
    # t_k. The first log entry (the initial value) is dropped. The triad
    # then lags the encoders only by its conditioning filter.
    accel_period = rig.ad.params.sample_period
    triad_latency = rig.triad.latency_steps * rig.time_step
    _, sampled = rig.ad.quantize(accel.data()[:, 1:].T)
    sensor = rig.joint_sensors.params
    counts = angles_to_counts(
        joints.data()[:, 1:].T, sensor.counts_per_revolution, np.asarray(sensor.zero_angle)
    )
    return RigLogs(
        t_accel=accel.sample_times()[1:] - accel_period - triad_latency,
        accel=sampled[:, :3].copy(),
        temperature=sampled[:, 3].copy(),
        t_joints=joints.sample_times()[1:].copy(),
        counts=counts.astype(np.int64),
        q_true=None if state is None else state.data()[:n, 1:].T.copy(),
        t_analog=None if analog is None else analog.sample_times()[1:] - triad_latency,
        analog=None if analog is None else analog.data()[:, 1:].T.copy(),
    )
