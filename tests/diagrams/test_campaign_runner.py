"""The campaign runner and ``triadcal simulate``: determinism, atomic output,
and the on-disk format checked with the csv and yaml modules only."""

import csv
import math
import os

import numpy as np
import pytest
import yaml

from triadcal.cli import main
from triadcal.diagrams.campaign_runner import run_campaign
from triadcal.diagrams.scenario import ScenarioError, load_scenario, with_overrides
from triadcal.formats.truth import read_truth
from triadcal.kinematics.transforms import angle_between


def _files(folder):
    return {
        name: open(os.path.join(folder, name), "rb").read() for name in sorted(os.listdir(folder))
    }


def test_same_seed_same_bytes_whatever_jobs_and_other_seed_other_noise(tmp_path):
    scenario = load_scenario("quick")
    run_campaign(scenario, tmp_path / "a", joints=[6, 7], jobs=1, progress=False)
    run_campaign(scenario, tmp_path / "b", joints=[6, 7], jobs=2, progress=False)
    run_campaign(
        with_overrides(scenario, seed=1), tmp_path / "c", joints=[6, 7], jobs=2, progress=False
    )
    a, b, c = _files(tmp_path / "a"), _files(tmp_path / "b"), _files(tmp_path / "c")
    assert a == b
    assert set(a) == set(c)
    assert a["joint6_static.accel.csv"] != c["joint6_static.accel.csv"]
    # The robot is the same; the noise differs, and where within its counts
    # the arm is held (held_within_count), which turns the lines by
    # microradians.
    ta, tc = read_truth(tmp_path / "a" / "truth.yaml"), read_truth(tmp_path / "c" / "truth.yaml")
    for ja, jc in zip(ta.joints, tc.joints):
        assert angle_between(ja.axis_direction, jc.axis_direction) < 1e-4
        assert np.linalg.norm(ja.axis_point - jc.axis_point) < 1e-4
    # No temporary files left beside the campaigns.
    assert sorted(os.listdir(tmp_path)) == ["a", "b", "c"]


def check_campaign_format(folder):
    """An independent reader of format triadcal-campaign/1 (csv and yaml only)."""
    with open(os.path.join(folder, "campaign.yaml")) as f:
        campaign = yaml.safe_load(f)
    assert campaign["format"] == "triadcal-campaign/1"
    robot, sensor = campaign["robot"], campaign["sensor"]
    n = robot["joints"]
    assert len(robot["counts_per_revolution"]) == n and len(robot["reference_counts"]) == n
    assert all(isinstance(c, int) for c in robot["reference_counts"])
    for key in ("percussion_offset_m", "percussion_offset_std_m", "local_gravity_m_s2"):
        assert isinstance(sensor[key], float)
    names = set()
    for test in campaign["tests"]:
        assert test["kind"] in ("static", "dynamic") and 1 <= test["joint"] <= n
        names.add(test["name"])
        with open(os.path.join(folder, f"{test['name']}.accel.csv"), newline="") as f:
            rows = list(csv.reader(f))
        assert rows[0] in (["t", "ax", "ay", "az", "temperature"], ["t", "ax", "ay", "az"])
        t = [float(r[0]) for r in rows[1:]]
        assert all(b > a for a, b in zip(t, t[1:]))
        assert all(math.isfinite(float(x)) for r in rows[1:] for x in r)
        with open(os.path.join(folder, f"{test['name']}.joints.csv"), newline="") as f:
            rows = list(csv.reader(f))
        assert rows[0] == ["t"] + [f"q{i}" for i in range(1, n + 1)]
        t = [float(r[0]) for r in rows[1:]]
        assert all(b > a for a, b in zip(t, t[1:]))
        for r in rows[1:]:
            assert len(r) == n + 1
            [int(x) for x in r[1:]]  # integers, or ValueError
        assert [int(x) for x in rows[1][1:]] == robot["reference_counts"]  # starts at q_ref
    with open(os.path.join(folder, "truth.yaml")) as f:
        truth = yaml.safe_load(f)
    assert truth["format"] == "triadcal-truth/1" and len(truth["joints"]) == n
    for j in truth["joints"]:
        u, p = j["axis_direction"], j["axis_point"]
        assert abs(sum(x * x for x in u) - 1.0) < 1e-12
        assert abs(sum(a * b for a, b in zip(u, p))) < 1e-12  # point nearest the origin
    return campaign, names


def test_quick_campaign_passes_an_independent_format_check(quick_campaign):
    campaign, names = check_campaign_format(quick_campaign)
    assert len(names) == 14 and len(campaign["tests"]) == 14


def test_cli_refuses_non_empty_output_and_unknown_scenarios(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("user data")
    assert (
        main(["simulate", "--scenario", "quick", "--out", str(out), "--joints", "7", "--quiet"])
        == 2
    )
    assert "not empty" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "user data"
    assert main(["simulate", "--scenario", "nosuch", "--out", str(tmp_path / "x")]) == 2
    assert "unknown scenario 'nosuch'" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("static: {step_degs: 1.0}\n")
    with pytest.raises(ScenarioError, match="step_degs"):
        load_scenario(str(bad))
    assert (
        main(
            [
                "simulate",
                "--scenario",
                "quick",
                "--out",
                str(out),
                "--joints",
                "7",
                "--force",
                "--quiet",
            ]
        )
        == 0
    )
    assert not (out / "keep.txt").exists() and (out / "campaign.yaml").exists()


def test_meshcat_run_shows_the_arm_and_writes_the_same_campaign(tmp_path):
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()  # a local server only
    scenario = load_scenario("quick")
    run_campaign(scenario, tmp_path / "seen", joints=[7], progress=False, meshcat=meshcat)
    run_campaign(scenario, tmp_path / "plain", joints=[7], progress=False)
    assert _files(tmp_path / "seen") == _files(tmp_path / "plain")
    # Every link, the handle and the triad were drawn.
    for path in ("/drake/visualizer/link3", "/drake/visualizer/handle", "/drake/visualizer/triad"):
        assert meshcat.HasPath(path), path


def test_scenario_yaml_nests_the_systems_own_parameters(tmp_path):
    from triadcal.systems.triaxial_accelerometer_params import TriadParams, TriadPreset, qa3000

    good = tmp_path / "good.yaml"
    good.write_text(
        "joint_sensors: {counts_per_revolution: [400000, 400000, 400000, 400000, 400000, "
        "65536, 4096]}\n"
        "true_robot_errors: {a_std_m: 0.001}\n"
        "triad: {preset: qa3000, instance_seed: 4}\n"
    )
    s = load_scenario(str(good))
    assert s.joint_sensors.counts_per_revolution[5:] == [65536.0, 4096.0]
    assert s.true_robot_errors.a_std_m == 0.001 and s.true_robot_errors.d_std_m == 0.002
    assert s.triad == TriadPreset("qa3000", 4) and s.triad_params() == qa3000(4)
    assert s.ad.sample_period == 0.002 and s.ad.channels[0].cutoff_hz == 250.0  # defaults
    explicit = tmp_path / "explicit.yaml"
    explicit.write_text("triad: !TriadParams {name: mine, bias: [0.01, 0.0, 0.0]}\n")
    s = load_scenario(str(explicit))
    assert isinstance(s.triad, TriadParams) and s.triad_params().bias == [0.01, 0.0, 0.0]
    for text, words in (
        ("joint_sensors: {counts_per_rev: [1]}\n", "counts_per_rev"),
        ("triad: !TriadParams {biass: [0, 0, 0]}\n", "biass"),
        ("triad: {preset: qa7000}\n", "qa7000"),
        ("joint_sensors: {counts_per_revolution: [400000.5]}\n", "counts_per_revolution"),
        ("ad: {filter_period: 0.002}\n", "filter_period"),
        ("joint_sensors: {zero_angle: [0.1, 0, 0, 0, 0, 0, 0]}\n", "zero_angle"),
    ):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(ScenarioError, match=words) as info:
            load_scenario(str(bad))
        assert str(bad) in str(info.value)
