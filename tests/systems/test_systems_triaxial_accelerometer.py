"""Triad: the error model alone against hand-written formulas, the Drake
system on a welded and on a spinning body against closed forms, noise
statistics, vibration, temperature, seeding and presets."""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint, RotationalInertia, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from triadcal.systems.triaxial_accelerometer import (
    KINEMATICS,
    add_triaxial_accelerometer,
    apply_sensor_errors,
    misaligned_axes,
    vibration_basis,
)
from triadcal.systems.triaxial_accelerometer_params import (
    QA700_BIAS_MAX,
    QA700_TRIAD_MISALIGNMENT_MAX,
    TriadParams,
    TriadPreset,
    ideal,
    qa700,
    qa700_paper,
    qa3000,
    with_paper_vibration,
)

DT = 1e-3
G = 9.81


def test_ideal_error_model_is_the_identity():
    f = np.random.default_rng(3).normal(scale=20.0, size=(3, 3))
    y = apply_sensor_errors(ideal(), f, 31.0, noise=None, vibration=None)
    np.testing.assert_array_equal(y, np.diag(f))


def test_error_terms_follow_the_model():
    dT = 4.0
    p = dc.replace(
        ideal(),
        scale_factor_error=[1e-3, 0.0, 0.0],
        scale_factor_thermal=[2e-4, 1e-5, 1e-6] + [0.0] * 6,
        bias=[0.0, 0.05, 0.0],
        bias_thermal=[0.0] * 3 + [7e-4, 2e-5, 3e-6] + [0.0] * 3,
        second_order_nonlinearity=[0.0, 0.0, 4.8e-6],
        misalignment=[0.0] * 4 + [2e-3, 0.0],
        output_range=300.0,
    )
    f = np.array([[9.0, 1.0, 2.0], [3.0, -4.0, 5.0], [6.0, 7.0, 8.0]])
    y = apply_sensor_errors(p, f, 25.0 + dT, noise=[1e-4, 2e-4, 3e-4], vibration=[0.01, 0.02, 0.03])
    sx = 1 + 1e-3 + 2e-4 * dT + 1e-5 * dT**2 + 1e-6 * dT**3
    by = 0.05 + 7e-4 * dT + 2e-5 * dT**2 + 3e-6 * dT**3
    az = (8.0 + 2e-3 * 6.0) / math.sqrt(1 + 4e-6)  # z tilted toward x by 2 mrad
    want = [sx * 9.0 + 1e-4 + 0.01, -4.0 + by + 2e-4 + 0.02, az + 4.8e-6 * az**2 + 3e-4 + 0.03]
    np.testing.assert_allclose(y, want, rtol=1e-13)
    # Clipping at the output range.
    big = apply_sensor_errors(
        dc.replace(ideal(), output_range=300.0), np.diag([400.0, -500.0, 1.0]), 25.0
    )
    np.testing.assert_array_equal(big, [300.0, -300.0, 1.0])


def test_cross_axis_second_order_terms_follow_the_model():
    # 50 ug/g^2 = 50e-6 / 9.80665 s^2/m per coefficient, [x.y, x.z, y.z, y.x, z.x, z.y].
    ug = 1e-6 / 9.80665
    kc = [50 * ug, -20 * ug, 10 * ug, 0.0, -50 * ug, 30 * ug]
    p = dc.replace(ideal(), cross_axis_nonlinearity=kc)
    # Row k: f(p_k) in S; accelerometer k reads its own component plus
    # Kc * (own component) * (each other component at the same point).
    f = np.array([[9.0, 1.0, 2.0], [3.0, -4.0, 5.0], [6.0, 7.0, 8.0]])
    want = [
        9.0 + kc[0] * 9.0 * 1.0 + kc[1] * 9.0 * 2.0,
        -4.0 + kc[2] * (-4.0) * 5.0 + kc[3] * (-4.0) * 3.0,
        8.0 + kc[4] * 8.0 * 6.0 + kc[5] * 8.0 * 7.0,
    ]
    np.testing.assert_allclose(apply_sensor_errors(p, f, 25.0), want, rtol=1e-14)
    # At 1 g along x and 1 g across, a 50 ug/g^2 term is 50 ug.
    one_g = np.tile([9.80665, 9.80665, 0.0], (3, 1))
    y = apply_sensor_errors(
        dc.replace(ideal(), cross_axis_nonlinearity=[50 * ug] + [0.0] * 5), one_g, 25.0
    )
    np.testing.assert_allclose(y[0] - 9.80665, 50e-6 * 9.80665, rtol=1e-9)


def test_default_presets_have_non_orthonormal_non_symmetric_axes_and_cross_terms():
    for make, lo, hi, kc_max in ((qa700, 1e-3, 2e-3, 50.0), (qa3000, 1e-3, 1.5e-3, 25.0)):
        for seed in range(5):
            p = make(seed)
            tilt = np.linalg.norm(np.asarray(p.misalignment).reshape(3, 2), axis=1)
            assert np.all((tilt >= lo) & (tilt <= hi)), tilt  # cross-axis sensitivity
            M = misaligned_axes(p.misalignment)
            # Not orthonormal, and neither symmetric nor antisymmetric about I.
            assert np.abs(M @ M.T - np.eye(3)).max() > 2e-4
            off = M - np.diag(np.diag(M))
            assert np.abs(off - off.T).max() > 2e-4 and np.abs(off + off.T).max() > 2e-4
            kc = np.abs(p.cross_axis_nonlinearity) * 9.80665 / 1e-6  # ug/g^2
            assert kc.max() <= kc_max and kc.max() > 0.2 * kc_max
        # The paper's triad of the same seed: same draws, none of the new terms.
        if make is qa700:
            paper = qa700_paper(seed)
            assert paper.bias == p.bias and paper.scale_factor_error == p.scale_factor_error
            assert paper.cross_axis_nonlinearity == [0.0] * 6
            paper_tilt = np.linalg.norm(np.asarray(paper.misalignment).reshape(3, 2), axis=1)
            assert paper_tilt.max() <= QA700_TRIAD_MISALIGNMENT_MAX


def test_axes_and_vibration_basis_are_orthonormal_where_they_should_be():
    M = misaligned_axes([1e-3, -2e-3, 0.5e-3, 0.0, 0.0, 1e-3])
    np.testing.assert_allclose(np.linalg.norm(M, axis=1), 1.0, rtol=1e-15)
    assert np.all(np.abs(M - np.eye(3)) < 2.1e-3)
    B = vibration_basis([0.3, -1.0, 0.2])
    np.testing.assert_allclose(B.T @ B, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(B), 1.0)
    np.testing.assert_allclose(B[:, 0], np.array([0.3, -1.0, 0.2]) / math.sqrt(1.13))


def _rig(params, *, spin=None, gravity=True, X_WB=None, X_BS=None, kinematics="second-difference"):
    """A body welded (spin None) or on a z-axis pin spinning at ``spin`` rad/s."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(DT))
    if not gravity:
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    else:
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -G])
    body = plant.AddRigidBody(
        "triad",
        SpatialInertia.MakeFromCentralInertia(0.67, [0, 0, 0], RotationalInertia(1e-3, 1e-3, 1e-3)),
    )
    if spin is None:
        plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WB)
    else:
        plant.AddJoint(
            RevoluteJoint("pin", plant.world_frame(), body.body_frame(), [0, 0, 1], damping=0.0)
        )
    plant.Finalize()
    triad = add_triaxial_accelerometer(
        builder, plant, body, X_BS, params=params, kinematics=kinematics
    )
    return builder, plant, triad


@pytest.mark.parametrize("kinematics", KINEMATICS)
def test_ideal_triad_at_rest_reads_minus_gravity_in_s(kinematics):
    X_WB = RigidTransform(RotationMatrix(RollPitchYaw(0.3, -0.7, 1.1)), [0.2, 0.1, 0.5])
    X_BS = RigidTransform(RotationMatrix(RollPitchYaw(0.1, 0.2, -2.3)), [0.05, 0.0, 0.5])
    builder, plant, triad = _rig(ideal(), X_WB=X_WB, X_BS=X_BS, kinematics=kinematics)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    triad.set_at_rest(ctx)
    tctx = triad.GetMyContextFromRoot(ctx)
    R_WS = X_WB.rotation().multiply(X_BS.rotation()).matrix()
    want = R_WS.T @ np.array([0.0, 0.0, G])
    np.testing.assert_allclose(triad.ideal_specific_force_output.Eval(tctx), want, atol=1e-9)
    np.testing.assert_allclose(triad.specific_force_output.Eval(tctx), want, atol=1e-9)
    assert triad.temperature_output.Eval(tctx)[0] == 25.0


@pytest.mark.parametrize("kinematics", KINEMATICS)
def test_spinning_triad_reads_centripetal_terms_at_the_percussion_points(kinematics):
    w = 3.0  # rad/s about world z through the origin, no gravity
    d = 0.0182
    X_BS = RigidTransform(RotationMatrix(RollPitchYaw(0.4, -0.3, 0.8)), [0.5, 0.1, 0.2])
    builder, plant, triad = _rig(
        ideal(percussion_offset=d), spin=w, gravity=False, X_BS=X_BS, kinematics=kinematics
    )
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(ctx), [w])
    triad.set_at_rest(ctx)  # wrong while spinning: gone after two steps
    sim.AdvanceTo(0.05)
    # The reading describes the pose one plant step before the current one.
    q = plant.GetPositions(plant.GetMyContextFromRoot(ctx))[0] - triad.latency_steps * w * DT
    Rz = RotationMatrix.MakeZRotation(q).matrix()
    R_WS = Rz @ X_BS.rotation().matrix()
    p_WS = Rz @ X_BS.translation()
    got = triad.ideal_specific_force_output.Eval(triad.GetMyContextFromRoot(ctx))
    # Uniform rotation: the central second difference of Rz(w t) p is
    # -(2 (1 - cos w h) / h^2) p_xy exactly, w^2 (1 - (w h)^2 / 12 + ...).
    # Drake's Accelerometer evaluates w^2 itself (the velocity is constant).
    if kinematics == "second-difference":
        w2 = 2.0 * (1.0 - math.cos(w * DT)) / DT**2
        assert w2 == pytest.approx(w**2 * (1 - (w * DT) ** 2 / 12), rel=1e-10)
    else:
        w2 = w**2
    for k in range(3):
        p = p_WS + R_WS @ (d * np.eye(3)[k])
        a_W = -w2 * np.array([p[0], p[1], 0.0])  # centripetal, toward the axis
        assert got[k] == pytest.approx((R_WS.T @ a_W)[k], abs=1e-9)
    # d matters: at d = 0 the reading differs by w^2 d |e_k x z|^2 (paper eq. 9-10).
    z_S = R_WS.T @ np.array([0, 0, 1.0])
    at_origin = R_WS.T @ (-w2 * np.array([p_WS[0], p_WS[1], 0.0]))
    np.testing.assert_allclose(got - at_origin, -w2 * d * (1 - z_S**2), atol=1e-9)


def _simulate_at_rest(params, seed, t_end=0.3, X_BS=None):
    builder, plant, triad = _rig(params, X_WB=RigidTransform(), X_BS=X_BS or RigidTransform())
    log = LogVectorOutput(triad.specific_force_output, builder, publish_period=DT)
    tlog = LogVectorOutput(triad.temperature_output, builder, publish_period=0.1)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    diagram.SetRandomContext(ctx, RandomGenerator(seed))
    triad.set_at_rest(ctx)
    sim.AdvanceTo(t_end)
    L = log.FindLog(ctx)
    T = tlog.FindLog(ctx)
    return L.sample_times(), L.data(), T.sample_times(), T.data()[0]


def test_same_seed_same_bytes_and_other_seed_other_noise():
    p = qa700(seed=4)
    a = _simulate_at_rest(p, 11)[1]
    b = _simulate_at_rest(p, 11)[1]
    c = _simulate_at_rest(p, 12)[1]
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)


def test_white_noise_has_the_density_of_the_parameters():
    density = 25.3e-6
    p = dc.replace(ideal(), noise_density=[density, 2 * density, 0.0])
    t, y, _, _ = _simulate_at_rest(p, 5, t_end=4.0)
    y = y[:, t > 0.0]
    sigma = density * math.sqrt(0.5 / DT)  # per 1 ms sample, one-sided density
    np.testing.assert_allclose(np.std(y[0]), sigma, rtol=0.05)
    np.testing.assert_allclose(np.std(y[1]), 2 * sigma, rtol=0.05)
    np.testing.assert_allclose(y[2], G, rtol=0, atol=1e-12)
    # White: neighbouring samples uncorrelated.
    r = np.corrcoef(y[0, :-1], y[0, 1:])[0, 1]
    assert abs(r) < 0.06


def test_vibration_and_temperature_drift():
    p = dc.replace(
        ideal(),
        vibration_amplitude=[0.1, 0.01, 0.01],
        vibration_frequency_hz=[9.0, 14.0, 21.0],
        vibration_phase=[0.1, 0.2, 0.3],
        vibration_tangential_direction=[0.0, 1.0, 1.0],
        initial_temperature=22.0,
        temperature_drift_rate=0.01,
    )
    t, y, tt, T = _simulate_at_rest(p, 1, t_end=1.0)
    B = vibration_basis([0.0, 1.0, 1.0])
    s = np.array(
        [
            A * np.sin(2 * math.pi * f * t + ph)
            for A, f, ph in zip([0.1, 0.01, 0.01], [9.0, 14.0, 21.0], [0.1, 0.2, 0.3])
        ]
    )
    np.testing.assert_allclose(y - np.array([[0.0], [0.0], [G]]), B @ s, atol=1e-12)
    # The drift, updated every 0.1 s from t = 0: a logger at t = k 0.1 s has
    # seen the k updates at 0, ..., (k - 1) 0.1 s.
    np.testing.assert_allclose(T, 22.0 + 0.01 * 0.1 * np.arange(len(T)), atol=1e-12)


def test_presets_are_seeded_bounded_and_load_from_yaml():
    a, b, c = qa700_paper(seed=2), qa700_paper(seed=2), qa700_paper(seed=3)
    assert a == b and a != c
    assert max(abs(v) for v in a.bias) <= QA700_BIAS_MAX
    tilt = np.asarray(a.misalignment).reshape(3, 2)
    assert np.all(np.linalg.norm(tilt, axis=1) <= QA700_TRIAD_MISALIGNMENT_MAX)
    assert abs(a.percussion_offset - 0.0182) < 4 * 0.00025
    hi = qa3000(seed=2)
    assert hi.noise_density[0] < a.noise_density[0]
    for p in (a, qa700(seed=2)):
        assert yaml_load_typed(schema=TriadParams, data=yaml_dump_typed(p)) == p
    assert TriadPreset("qa700-paper", 2).params() == a
    assert TriadPreset("qa700", 2).params() == qa700(2)
    with pytest.raises(ValueError, match="qa7000"):
        TriadPreset("qa7000", 2).params()
    assert a.vibration_amplitude == [0.0, 0.0, 0.0]
    v = with_paper_vibration(a, [0.0, 3.0, 4.0])
    assert v.vibration_amplitude == [0.1, 0.01, 0.01]
    np.testing.assert_allclose(v.vibration_tangential_direction, [0.0, 0.6, 0.8])


def test_qa700_at_rest_is_gravity_plus_bounded_errors():
    p = qa700(seed=1)
    X_BS = RigidTransform(RotationMatrix(RollPitchYaw(0.5, 0.4, 0.0)), [0, 0, 0])
    t, y, _, _ = _simulate_at_rest(p, 2, t_end=1.0, X_BS=X_BS)
    ideal_read = X_BS.rotation().matrix().T @ np.array([0, 0, G])
    err = y.mean(axis=1) - ideal_read
    # Bias (80 mm/s^2) + scale (2e-4 g) + misalignment (2 mrad g) + K2 g^2
    # + two cross-axis terms (50 ug/g^2 g^2 each) + drift.
    cross = 2 * 50e-6 / 9.80665 * G**2
    assert np.all(np.abs(err) < 0.08 + 2e-4 * G + 2e-3 * G + 4.8e-6 * G**2 + cross + 1e-3)
    assert np.any(np.abs(err) > 1e-3)


def test_on_the_arms_triad_body_at_rest():
    sarcos = pytest.importorskip("triadcal.kinematics.sarcos")
    from pydrake.systems.framework import DiagramBuilder as Builder

    from triadcal.systems.arm_plant import build_arm_plant

    builder = Builder()
    arm = build_arm_plant(builder, sarcos.nominal_model(), time_step=DT)
    triad = add_triaxial_accelerometer(
        builder, arm.plant, arm.triad_body, RigidTransform(), params=ideal()
    )
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    pctx = arm.plant.GetMyMutableContextFromRoot(ctx)
    arm.plant.SetPositions(pctx, sarcos.reference_configuration())
    triad.set_at_rest(ctx)
    R_WS = (
        arm.plant.CalcRelativeTransform(pctx, arm.plant.world_frame(), arm.sensor_frame)
        .rotation()
        .matrix()
    )
    g = -arm.plant.gravity_field().gravity_vector()
    got = triad.ideal_specific_force_output.Eval(triad.GetMyContextFromRoot(ctx))
    np.testing.assert_allclose(got, R_WS.T @ g, atol=1e-9)


def test_the_system_applies_the_same_error_model_as_the_function():
    p = dc.replace(qa700(seed=7), noise_density=[0.0] * 3, initial_temperature=31.0)
    X_WB = RigidTransform(RotationMatrix(RollPitchYaw(-0.6, 0.2, 0.9)), [0.0, 0.0, 0.3])
    builder, plant, triad = _rig(p, X_WB=X_WB, X_BS=RigidTransform())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    triad.set_at_rest(ctx)
    tctx = triad.GetMyContextFromRoot(ctx)
    f = X_WB.rotation().matrix().T @ np.array([0.0, 0.0, G])  # every p_k at rest
    want = apply_sensor_errors(p, np.tile(f, (3, 1)), 31.0)
    np.testing.assert_allclose(triad.specific_force_output.Eval(tctx), want, rtol=1e-14)
    assert np.max(np.abs(want - f)) > 1e-3  # the errors are really there
