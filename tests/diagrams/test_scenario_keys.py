"""The scenario keys handle_length_m, q_ref_deg and held_within_count: what
they change in the true robot, the nominal model, the plant and the
campaign, and how bad values are refused (no long simulation)."""

import dataclasses
import json

import numpy as np
import pytest
import yaml
from support import G

from triadcal.diagrams.campaign_runner import (
    run_campaign,
    scenario_reference_counts,
    scenario_true_model,
)
from triadcal.diagrams.scenario import Scenario, ScenarioError, check_scenario, load_scenario
from triadcal.formats.campaign import write_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION, accel_csv_text, joints_csv_text
from triadcal.identification.calibrate import calibrate
from triadcal.identification.testing.synthetic import SyntheticProtocol, synthetic_campaign
from triadcal.kinematics.sarcos import (
    COUNTS_PER_REVOLUTION,
    REFERENCE_COUNTS,
    nominal_model,
    reference_counts,
)
from triadcal.study import StudyFolderError, prepare_study_folder
from triadcal.study_spec import StudySpec, StudySpecError, plan_trials
from triadcal.systems.arm_plant import build_arm_plant, sensor_pose_in_frame0

# The paper's handle: 0.5 m, 7.38 N (Canepa et al., Section 3.1).
PAPER_HANDLE_M = 0.5
PAPER_HANDLE_N = 7.38


def _dh(theta, d, a, alpha):
    """One standard DH link transform, written out here (not the project's)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _flange(model, q):
    """T_07 by hand from the model's DH table."""
    T = np.eye(4)
    for j, qi in zip(model.joints, q):
        T = T @ _dh(j.theta_offset + qi, j.d, j.a, j.alpha)
    return T


def test_the_end_point_moves_by_the_length_difference_along_the_handle():
    """The handle sticks out along x7: the triad of a 0.9 m handle sits 0.4 m
    further along the flange's x axis than that of the paper's 0.5 m."""
    short, long = nominal_model(), nominal_model(0.9)
    assert short.handle_length_m == PAPER_HANDLE_M and long.handle_length_m == 0.9
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(short.ranges[:, 0], short.ranges[:, 1])
        x7 = _flange(short, q)[:3, 0]
        moved = long.forward_kinematics(q)[:3, 3] - short.forward_kinematics(q)[:3, 3]
        np.testing.assert_allclose(moved, 0.4 * x7, atol=1e-12)
        # The triad's attitude does not depend on the handle.
        np.testing.assert_allclose(
            long.forward_kinematics(q)[:3, :3], short.forward_kinematics(q)[:3, :3], atol=1e-12
        )


def test_the_true_robot_has_the_same_errors_on_a_longer_handle():
    base = load_scenario("quick")
    short = scenario_true_model(base)
    long = scenario_true_model(dataclasses.replace(base, handle_length_m=0.9))
    assert long.joints == short.joints and long.name == short.name
    np.testing.assert_allclose(long.tool_matrix[:3, :3], short.tool_matrix[:3, :3], atol=0)
    np.testing.assert_allclose(
        long.tool_matrix[:3, 3] - short.tool_matrix[:3, 3], [0.4, 0.0, 0.0], atol=1e-15
    )
    # The default scenario's true robot is the one drawn on the paper's handle.
    assert short.handle_length_m == PAPER_HANDLE_M


@pytest.mark.parametrize("length", [0.4, 0.5, 0.9])
def test_the_plant_handle_weighs_in_proportion_and_puts_the_triad_at_the_tool(length):
    model = nominal_model(length)
    arm = build_arm_plant(None, model, with_scene_graph=False)
    context = arm.plant.CreateDefaultContext()
    handle = arm.plant.GetBodyByName("handle")
    mass = handle.default_mass()
    assert mass == pytest.approx(PAPER_HANDLE_N / G * length / PAPER_HANDLE_M, rel=1e-12)
    q = model.ranges.mean(axis=1) + 0.1
    # Drake's pose of the triad body against the hand-written DH chain.
    np.testing.assert_allclose(
        sensor_pose_in_frame0(arm, context, q), _flange(model, q) @ model.tool_matrix, atol=1e-12
    )


def test_q_ref_deg_gives_the_start_counts():
    scenario = load_scenario("quick")
    model = scenario_true_model(scenario)
    np.testing.assert_array_equal(scenario_reference_counts(scenario, model), reference_counts())
    q_deg = [-40.0, -45.5, 80.0, 10.0, 20.0, 30.0, -20.0]
    moved = dataclasses.replace(scenario, q_ref_deg=q_deg)
    check_scenario(moved)
    expected = [round(q / 360.0 * COUNTS_PER_REVOLUTION) for q in q_deg]
    np.testing.assert_array_equal(scenario_reference_counts(moved, model), expected)
    # An empty list is the shipped q_ref.
    empty = dataclasses.replace(scenario, q_ref_deg=[])
    np.testing.assert_array_equal(scenario_reference_counts(empty, model), REFERENCE_COUNTS)


@pytest.mark.parametrize(
    "q_deg, match",
    [
        ([0.0] * 6, r"q_ref_deg has 6 angles for 7 joints"),
        ([0.0, 0.0, 0.0, -30.0, 0.0, 0.0, 0.0], r"q_ref_deg\[3\] \(joint 4\).*-30.0 deg.*-10.0"),
        ([0.0, 0.0, 0.0, 5.0, 0.0, float("nan"), 0.0], r"q_ref_deg\[5\] \(joint 6\)"),
    ],
)
def test_bad_q_ref_is_a_scenario_error_naming_the_key_and_the_file(tmp_path, q_deg, match):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", "q_ref_deg": q_deg}))
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)


@pytest.mark.parametrize("length", [0.0, -0.4, float("inf")])
def test_bad_handle_length_is_a_scenario_error(tmp_path, length):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", "handle_length_m": length}))
    with pytest.raises(ScenarioError, match=r"bad\.yaml: handle_length_m must be a positive"):
        load_scenario(str(path))


def test_a_handle_length_with_a_true_model_file_is_refused():
    scenario = Scenario(true_model_file="arm.yaml", handle_length_m=0.9)
    with pytest.raises(ScenarioError, match="handle_length_m.*true_model_file"):
        check_scenario(scenario, "s.yaml")


def test_vary_and_set_take_both_keys():
    spec = StudySpec(
        scenario="quick",
        trials=2,
        methods=["direct"],
        set={"q_ref_deg": "[-40, -45, 80, 10, 20, 30, -20]"},
        vary={"handle_length_m": ["0.4", "0.9"]},
    )
    tasks = plan_trials(spec)
    assert [t.design["handle_length_m"] for t in tasks] == [0.4, 0.4, 0.9, 0.9]
    assert [t.scenario.handle_length_m for t in tasks] == [0.4, 0.4, 0.9, 0.9]
    assert all(t.scenario.q_ref_deg == [-40, -45, 80, 10, 20, 30, -20] for t in tasks)
    # Common random numbers: replicate r has the same seeds at both lengths.
    assert tasks[0].scenario.true_robot_seed == tasks[2].scenario.true_robot_seed
    vary_q = StudySpec(
        scenario="quick",
        trials=1,
        methods=["direct"],
        vary={"q_ref_deg": ["null", "[-40, -45, 80, 10, 20, 30, -20]"]},
    )
    assert [t.scenario.reference_degrees() for t in plan_trials(vary_q)] == [
        None,
        [-40, -45, 80, 10, 20, 30, -20],
    ]


def test_a_bad_q_ref_in_a_study_names_the_design_point_and_the_key():
    spec = StudySpec(
        scenario="quick",
        trials=1,
        methods=["direct"],
        vary={"q_ref_deg": ["[0, 0, 0, 0, 0, 0, 0]", "[0, 0, 0, 170, 0, 0, 0]"]},
    )
    with pytest.raises(StudySpecError, match=r"design point q_ref_deg=.*q_ref_deg\[3\]"):
        plan_trials(spec)
    with pytest.raises(StudySpecError, match="handle_length_m"):
        plan_trials(StudySpec(scenario="quick", methods=["direct"], set={"handle_length_m": "-1"}))


def _synthetic(folder, simulation):
    """A closed-form 7-joint campaign whose campaign.yaml carries ``simulation``
    (assumed geometry: two alternating directions, both seen by gravity)."""
    directions = (np.array([1.0, 0.2, 0.1]), np.array([0.1, 1.0, -0.3]))
    lines = [(directions[k % 2], np.array([0.0, 0.3, -0.2]) + 0.1 * k) for k in range(7)]
    protocol = SyntheticProtocol(
        n_steps=3,
        move_s=0.2,
        settle_s=0.5,
        collect_s=0.5,
        settle_amplitude_m_s2=0.0,
        f0_hz=2.0,
        theta_s_deg=40.0,
        rest_s=0.3,
    )
    f0 = G * np.array([0.2, -0.3, 0.93]) / np.linalg.norm([0.2, -0.3, 0.93])
    robot, sensor, tests, _ = synthetic_campaign(
        lines, f0=f0, protocol=protocol, noise_std_m_s2=1e-3, seed=7
    )
    extra = {"simulation": simulation}
    write_campaign(str(folder), robot, sensor, tests, None, extra, precision=EXACT_PRECISION)
    return str(folder)


def test_a_simulated_campaign_is_identified_against_a_nominal_with_its_handle(tmp_path):
    """The handle length in campaign.yaml's simulation block (what the
    simulator writes) picks the nominal's handle; none is the paper's."""
    sim = {"true_robot": "sarcos-like-true-seed1", "seed": 0}
    plain = calibrate(_synthetic(tmp_path / "a", sim), method="direct")
    assert plain.nominal == nominal_model()
    long = calibrate(_synthetic(tmp_path / "b", {**sim, "handle_length_m": 0.9}), method="direct")
    assert long.nominal == nominal_model(0.9)
    with pytest.raises(ValueError, match=r"campaign\.yaml: simulation: handle_length_m"):
        calibrate(_synthetic(tmp_path / "c", {**sim, "handle_length_m": "long"}), method="direct")


def test_a_short_campaign_on_a_long_handle_records_it_and_its_truth_shows_it(tmp_path):
    """One joint-7 campaign on a 0.9 m handle: campaign.yaml says so, the
    identification takes a 0.9 m nominal, and the true axis 7 passes about
    0.9 m from the triad (the handle is perpendicular to it)."""
    base = load_scenario("quick")
    # At the default 1 ms plant step (the servos sized on the coupled loop,
    # systems/arm_servo_sizing.py).
    scenario = dataclasses.replace(base, handle_length_m=0.9)
    folder = tmp_path / "campaign"
    run_campaign(scenario, str(folder), joints=[7], jobs=1, progress=False)
    header = yaml.safe_load((folder / "campaign.yaml").read_text())
    assert header["simulation"]["handle_length_m"] == 0.9
    result = calibrate(str(folder), method="direct")
    assert result.nominal.handle_length_m == 0.9
    truth = yaml.safe_load((folder / "truth.yaml").read_text())
    line = next(j for j in truth["joints"] if j["joint"] == 7)
    u, p = np.array(line["axis_direction"]), np.array(line["axis_point"])
    distance = np.linalg.norm(p - (p @ u) * u)  # of the S0 origin from the line
    assert distance == pytest.approx(0.9, abs=0.01)  # the tool errors are ~2 mm
    # and the identified line agrees with it.
    assert result.errors[0].point_error_m < 1e-3


def test_a_study_begun_before_the_keys_existed_resumes_at_their_defaults(tmp_path):
    folder = tmp_path / "s"
    spec = StudySpec(scenario="quick", trials=2, methods=["direct"])
    prepare_study_folder(str(folder), spec)
    stored = json.loads((folder / "study.json").read_text())
    for key in ("handle_length_m", "q_ref_deg"):
        del stored["scenario"][key]
    (folder / "study.json").write_text(json.dumps(stored))
    prepare_study_folder(str(folder), spec)  # resumes
    longer = StudySpec(
        scenario="quick", trials=2, methods=["direct"], set={"handle_length_m": "0.9"}
    )
    with pytest.raises(StudyFolderError, match=r"handle_length_m was None, now .0\.9"):
        prepare_study_folder(str(folder), longer)


def test_a_study_begun_before_held_within_count_is_refused_with_the_new_default(tmp_path):
    # Its trials held the arm at the middles of the counts: resuming it with
    # the new default would mix two rigs, so it is refused, naming the key.
    folder = tmp_path / "s"
    old = StudySpec(
        scenario="quick", trials=2, methods=["direct"], set={"held_within_count": "middle"}
    )
    prepare_study_folder(str(folder), old)
    stored = json.loads((folder / "study.json").read_text())
    del stored["scenario"]["held_within_count"]
    stored["arguments"]["set"] = {}
    (folder / "study.json").write_text(json.dumps(stored))
    plain = StudySpec(scenario="quick", trials=2, methods=["direct"])
    with pytest.raises(StudyFolderError, match="held_within_count was 'middle', now 'uniform'"):
        prepare_study_folder(str(folder), plain)


def test_a_campaign_from_another_q_ref_starts_there_with_the_same_bytes_whatever_the_jobs(
    tmp_path,
):
    """Joint 7 from a q_ref given in degrees on a 0.4 m handle: campaign.yaml
    and the encoders start at its counts, and one or two processes write the
    same bytes."""
    q_deg = [-40.0, -45.5, 80.0, 10.0, 20.0, 30.0, -20.0]
    scenario = dataclasses.replace(load_scenario("quick"), handle_length_m=0.4, q_ref_deg=q_deg)
    expected = [round(q / 360.0 * COUNTS_PER_REVOLUTION) for q in q_deg]
    folders = []
    for jobs in (1, 2):
        folder = tmp_path / f"jobs{jobs}"
        run_campaign(scenario, str(folder), joints=[7], jobs=jobs, progress=False)
        folders.append(folder)
    header = yaml.safe_load((folders[0] / "campaign.yaml").read_text())
    assert header["robot"]["reference_counts"] == expected
    assert header["simulation"]["handle_length_m"] == 0.4
    first = (folders[0] / "joint7_static.joints.csv").read_text().splitlines()[1]
    assert [int(c) for c in first.split(",")[1:]] == expected
    names = sorted(p.name for p in folders[0].iterdir())
    assert names == sorted(p.name for p in folders[1].iterdir())
    for name in names:
        assert (folders[0] / name).read_bytes() == (folders[1] / name).read_bytes(), name


def test_half_millisecond_stamps_are_written_exactly_and_millisecond_ones_as_before():
    """A 0.5 ms plant step stamps samples on a 0.5 ms grid: the simulator's
    precision keeps them (3 decimals would round 0.0015 to 0.002 and make
    the 2 ms A/D steps 1.5 and 2.5 ms); 1 ms stamps keep 3 decimals."""
    t_half = -0.0005 + 0.002 * np.arange(6)
    text = accel_csv_text(t_half, np.zeros((6, 3)))
    written = [float(line.split(",")[0]) for line in text.splitlines()[1:]]
    np.testing.assert_allclose(np.diff(written), 0.002, rtol=0, atol=1e-12)
    assert text.splitlines()[1].startswith("-0.0005,")
    t_ms = 0.001 * np.arange(1, 4)
    assert joints_csv_text(t_ms, np.zeros((3, 2), dtype=int)).splitlines()[1:] == [
        "0.001,0,0",
        "0.002,0,0",
        "0.003,0,0",
    ]


def test_the_arm_is_held_within_its_reference_count_and_truth_is_there(tmp_path):
    from triadcal.diagrams.campaign_runner import (
        campaign_truth,
        held_configuration,
        scenario_reference_counts,
        start_configuration,
    )
    from triadcal.systems.joint_sensor_quantizer import angles_to_counts

    scenario = load_scenario("quick")
    model = scenario_true_model(scenario)
    ref = scenario_reference_counts(scenario, model)
    cpr = np.asarray(model.counts_per_revolution, dtype=float)
    middle = start_configuration(model, ref)
    offsets = []
    for seed in range(40):
        held = held_configuration(dataclasses.replace(scenario, seed=seed), model, ref)
        # The encoders read the reference counts exactly.
        counts = angles_to_counts(held, cpr)
        np.testing.assert_array_equal(counts, ref)
        offsets.append((held - middle) * cpr / (2 * np.pi))
    offsets = np.array(offsets)
    # Anywhere within the count (uniform: std 1/sqrt(12) = 0.289 count),
    # the same for a seed, another for another seed.
    assert np.all(np.abs(offsets) < 0.5)
    assert 0.22 < offsets.std() < 0.36
    np.testing.assert_array_equal(
        held_configuration(dataclasses.replace(scenario, seed=3), model, ref),
        held_configuration(dataclasses.replace(scenario, seed=3), model, ref),
    )
    middle_kept = dataclasses.replace(scenario, held_within_count="middle")
    np.testing.assert_array_equal(held_configuration(middle_kept, model, ref), middle)
    # truth.yaml's S0 is the held pose.
    from triadcal.diagrams.campaign_runner import run_campaign as run
    from triadcal.formats.truth import read_truth

    folder = tmp_path / "c"
    run(dataclasses.replace(scenario, seed=3), str(folder), joints=[7], jobs=1, progress=False)
    truth = read_truth(str(folder / "truth.yaml"))
    held = held_configuration(dataclasses.replace(scenario, seed=3), model, ref)
    from triadcal.systems.triaxial_accelerometer import sensor_frame_rotation

    frame = sensor_frame_rotation(scenario.triad_params())
    expected = campaign_truth(model, held, 0.0182, frame)
    middle_truth = campaign_truth(model, middle, 0.0182, frame)
    for j in (1, 6):
        got = truth.joint(j).axis_direction
        np.testing.assert_allclose(got, expected.joints[j - 1].axis_direction, atol=1e-12)
    # (the middles' frame is another by the held offsets, microradians)
    moved = truth.joint(1).axis_direction - middle_truth.joints[0].axis_direction
    assert np.linalg.norm(moved) > 1e-7


def test_an_unknown_held_within_count_is_a_scenario_error(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("held_within_count: edge\n")
    with pytest.raises(ScenarioError, match="held_within_count must be one of uniform, middle"):
        load_scenario(str(path))
