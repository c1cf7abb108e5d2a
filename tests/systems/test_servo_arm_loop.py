"""The coupled closed loop of all servos and the arm: the linear model
against Drake's own plant step, and the campaign's servo design stable with
margin over the joint ranges, aligned axes and long handles included."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from triadcal.diagrams.campaign_runner import (
    held_configuration,
    plan_tests,
    scenario_reference_counts,
    scenario_true_model,
    servo_params_for_campaign,
)
from triadcal.diagrams.scenario import load_scenario, with_overrides
from triadcal.systems.arm_plant import build_arm_plant
from triadcal.systems.arm_servo_sizing import arm_loops
from triadcal.systems.hydraulic_servo import HydraulicServo

DT = 1e-3
# The design margin of triadcal.systems.arm_servo_sizing.ArmLoopMargin is 2 1/s at the
# configurations it checks; at configurations it never saw, every mode must
# still decay at half of it.
CHECKED_DECAY_PER_S = 1.0


def _campaign_servo(handle_length_m):
    scenario = with_overrides(load_scenario("default"), handle_length_m=handle_length_m)
    model = scenario_true_model(scenario)
    q_start = held_configuration(scenario, model, scenario_reference_counts(scenario, model))
    specs = plan_tests(scenario, model, q_start, None)
    return model, q_start, servo_params_for_campaign(model, q_start, specs, DT)


def _drake_step_jacobian(model, params, q):
    """Finite-difference Jacobian of one step of Drake's discrete plant (SAP,
    as in the rig) and the servo, at rest at q with the servo's pressure
    holding gravity, in the state order [x_v; P; q; v]."""
    builder = DiagramBuilder()
    arm = build_arm_plant(
        builder,
        model,
        time_step=DT,
        with_scene_graph=False,
        discrete_contact_approximation="kLagged",
    )
    servo = builder.AddSystem(HydraulicServo(params=params, time_step=DT))
    builder.Connect(arm.plant.get_state_output_port(), servo.measured_state_input)
    builder.Connect(servo.torque_output, arm.plant.get_actuation_input_port())
    source = builder.AddSystem(ConstantVectorSource(np.concatenate([q, np.zeros(model.n)])))
    builder.Connect(source.get_output_port(), servo.desired_state_input)
    diagram = builder.Build()
    base = diagram.CreateDefaultContext()
    plant_context = arm.plant.GetMyMutableContextFromRoot(base)
    arm.plant.SetPositions(plant_context, q)
    servo.set_holding_torque(base, -arm.plant.CalcGravityGeneralizedForces(plant_context))
    n = model.n
    servo_state = servo._lin.GetMyContextFromRoot(base).get_discrete_state_vector()
    x0 = np.concatenate([servo_state.CopyToVector(), q, np.zeros(n)])
    # Each state's scale: a full stroke, the supply pressure (21 MPa, the
    # sizing's), 1 rad, 1 rad/s; steps of a part in 1e6 of it.
    scale = np.concatenate([np.ones(n), np.full(n, 21e6), np.ones(2 * n)])

    def step(x):
        context = base.Clone()
        servo._lin.GetMyMutableContextFromRoot(context).SetDiscreteState(x[: 2 * n])
        pc = arm.plant.GetMyMutableContextFromRoot(context)
        arm.plant.SetPositions(pc, x[2 * n : 3 * n])
        arm.plant.SetVelocities(pc, x[3 * n :])
        simulator = Simulator(diagram, context)
        simulator.AdvanceTo(DT)
        after = servo._lin.GetMyContextFromRoot(context).get_discrete_state_vector()
        return np.concatenate(
            [after.CopyToVector(), arm.plant.GetPositions(pc), arm.plant.GetVelocities(pc)]
        )

    J = np.empty((4 * n, 4 * n))
    for i in range(4 * n):
        dx = np.zeros(4 * n)
        dx[i] = 1e-6 * scale[i]
        J[:, i] = (step(x0 + dx) - step(x0 - dx)) / (2 * dx[i])
    return J, scale


@pytest.mark.parametrize("q2_deg", [30.0, 0.0])
def test_loop_model_is_drakes_plant_step(q2_deg):
    """arm_loop_matrix against Drake's step, away from and at the aligned
    axes of joints 1 and 3 (q2 = 0), gravity and damping included."""
    model, q_start, params = _campaign_servo(0.5)
    q = q_start.copy()
    q[1] = np.radians(q2_deg)
    J, scale = _drake_step_jacobian(model, params, q)
    (loop,) = arm_loops(build_arm_plant(None, model, time_step=DT).plant, [q])
    T = loop.transition_matrix(params, DT)
    # In the states' scales, block by block ([x_v, P, q, v] rows against
    # columns): each block of the model within 1e-5 of its own largest entry
    # (central differences of a smooth step at steps of 1e-6 are good to
    # about 1e-10 here), so the small blocks, gravity and damping in the v
    # rows (h M^-1 G, h M^-1 D), are checked on their own scale.
    S, Si = np.diag(scale), np.diag(1.0 / scale)
    A, B = Si @ J @ S, Si @ T @ S
    n = model.n
    for r in range(4):
        for c in range(4):
            rows, cols = slice(r * n, (r + 1) * n), slice(c * n, (c + 1) * n)
            ref = np.abs(B[rows, cols]).max()
            err = np.abs(A[rows, cols] - B[rows, cols]).max()
            assert err <= 1e-5 * ref + 1e-9, (r, c, err, ref)
    # The gravity and damping blocks are not empty: the check is not vacuous.
    assert np.abs(B[3 * n :, 2 * n : 3 * n]).max() > 1e-4  # h M^-1 G
    rho_model = np.abs(np.linalg.eigvals(B)).max()
    rho_drake = np.abs(np.linalg.eigvals(A)).max()
    assert abs(rho_model - rho_drake) < 1e-6


@pytest.mark.parametrize("handle_length_m", [0.3, 0.5, 0.7, 1.0])
def test_campaign_servo_is_stable_over_the_joint_ranges(handle_length_m):
    """1,200 configurations the sizing did not see (random within the
    ranges; a third of them with q2 = 0, q4 = 0 or q6 = 0, where axes line
    up): every mode of the sampled loop decays at CHECKED_DECAY_PER_S."""
    model, _, params = _campaign_servo(handle_length_m)
    rng = np.random.default_rng(20)
    ranges = np.asarray(model.ranges)
    Q = rng.uniform(ranges[:, 0], ranges[:, 1], size=(1200, model.n))
    for k, joint in enumerate((1, 3, 5)):
        Q[k::9, joint] = 0.0
    plant = build_arm_plant(None, model, time_step=DT).plant
    bound = np.exp(-CHECKED_DECAY_PER_S * DT)
    worst = 0.0
    for loop in arm_loops(plant, Q):
        worst = max(worst, np.abs(np.linalg.eigvals(loop.transition_matrix(params, DT))).max())
    assert worst <= bound, f"spectral radius {worst} > {bound}"


def _two_joint_loop(small_inertia, gravity=0.0):
    """Two joints whose axes line up: turned in opposition they move only
    ``small_inertia`` (kg m^2), each alone about 1 kg m^2; ``gravity`` the
    gravity stiffness d tau_g / dq of each joint (N m/rad, > 0 unstable)."""
    from triadcal.systems.arm_servo_sizing import ArmLoop

    big = 1.0
    # M = [[a + b, b], [b, b]]: joint 1 moves a + b, joint 2 b, opposed a.
    M = np.array([[small_inertia + big, big], [big, big]])
    return ArmLoop(np.zeros(2), M, gravity * np.eye(2), np.zeros(2))


def test_sizing_lowers_the_oil_column_of_a_coupled_mode_until_it_holds():
    from triadcal.systems.arm_servo_sizing import servo_params_for_arm, slowest_decay
    from triadcal.systems.servo_sizing import servo_params_for_inertia

    loop = _two_joint_loop(0.01)
    inertia = np.diag(loop.mass_matrix)
    plain = servo_params_for_inertia(inertia, time_step=DT, plant_first=True)
    assert slowest_decay(plain, [loop], DT)[0] < 0  # joint by joint, it runs away
    sized = servo_params_for_arm(inertia, [loop], DT)
    assert slowest_decay(sized, [loop], DT)[0] >= 2.0
    # Softer oil columns (a larger volume) on both joints of the mode.
    assert all(np.greater(sized.volume, plain.volume))


def test_sizing_refuses_a_slow_mode_it_cannot_help_naming_it():
    from triadcal.systems.arm_servo_sizing import servo_params_for_arm

    loop = _two_joint_loop(0.5, gravity=2e4)  # gravity beats the position loop
    with pytest.raises(ValueError, match=r"slow mode of joints .* too soft against gravity"):
        servo_params_for_arm(np.diag(loop.mass_matrix), [loop], DT)
