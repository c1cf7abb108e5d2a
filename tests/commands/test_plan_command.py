"""``triadcal plan`` and ``triadcal simulate --plan``: the plan folder, its
q_ref margins, its commanded trajectories, and a rehearsal in the rig that
identifies to the simulated truth."""

import dataclasses
import os

import numpy as np
import pytest
import yaml

from triadcal.cli import main
from triadcal.diagrams.plan_runner import motion_from_command
from triadcal.formats.campaign import read_campaign
from triadcal.formats.dh_model import save_model
from triadcal.formats.plan import PlanFormatError, command_path, read_command, read_plan
from triadcal.identification.identify import identify_joint
from triadcal.kinematics.lines import joint_lines_in_s0
from triadcal.kinematics.sarcos import nominal_model

# A short plan (assumptions: enough for 4 still windows and one eq. 11 cycle).
SHORT = [
    "--static-step-deg", "10", "--max-steps", "4", "--dwell-s", "1.5", "--collect-s", "0.5",
    "--move-s", "0.6", "--cycles", "1",
]  # fmt: skip


def _plan(tmp_path, *extra):
    out = tmp_path / "plan"
    assert main(["plan", "--out", str(out), *SHORT, *extra]) == 0
    return out


def test_plan_folder_is_a_campaign_without_logs(tmp_path, capsys):
    out = _plan(tmp_path, "--joints", "1,3", "--rate-hz", "200", "--amplitude-deg", "100")
    printed = capsys.readouterr().out
    assert "every minimum met" in printed
    doc = read_plan(out).raw
    assert doc["format"] == "triadcal-campaign/1"
    assert set(doc["robot"]) == {"name", "joints", "counts_per_revolution", "reference_counts"}
    assert set(doc["sensor"]) == {
        "name",
        "percussion_offset_m",
        "percussion_offset_std_m",
        "local_gravity_m_s2",
    }
    assert [(t["name"], t["joint"], t["kind"]) for t in doc["tests"]] == [
        ("joint1_static", 1, "static"),
        ("joint1_dynamic", 1, "dynamic"),
        ("joint3_static", 3, "static"),
        ("joint3_dynamic", 3, "dynamic"),
    ]
    model = nominal_model()
    ref = np.array(doc["robot"]["reference_counts"])
    q_ref = 2 * np.pi * ref / np.array(doc["robot"]["counts_per_revolution"])
    assert np.all(q_ref >= model.ranges[:, 0]) and np.all(q_ref <= model.ranges[:, 1])

    # Margins, recomputed from the joint lines in S0: the angle of each
    # tested axis from gravity and its distance from the triad (S0 origin).
    T = model.base_matrix @ model.forward_kinematics(q_ref)
    up_in_s0 = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    lines = joint_lines_in_s0(model, q_ref)
    margins = doc["plan"]["margins"]
    for j in (1, 3):
        line = lines[j - 1]
        angle = np.degrees(np.arccos(abs(line.direction @ up_in_s0)))
        assert angle >= 30.0
        assert margins["vertical_angle_deg"][j - 1] == pytest.approx(angle, abs=1e-3)
        assert np.linalg.norm(line.point) >= 0.3
        assert margins["axis_distance_m"][j - 1] == pytest.approx(
            np.linalg.norm(line.point), abs=1e-4
        )
    predicted = {p["joint"]: p for p in doc["plan"]["prediction"]["joints"]}
    assert set(predicted) == {1, 3}
    assert all(0 < p["axis_std_mrad"] < 1 and 0 < p["point_std_mm"] < 1 for p in predicted.values())

    # Static command: held joints at q_ref; joint 1 holds at q_ref + k 10 deg
    # at the end of each dwell.
    t, q = read_command(command_path(out, "joint1_static"), model.n)
    assert t[0] == 0.0 and np.allclose(np.diff(t), 1 / 200)
    assert np.allclose(q[:, 1:], q_ref[1:], atol=1e-9)
    sign = np.sign(q[-1, 0] - q_ref[0])
    for k in range(5):
        at = np.searchsorted(t, 2.0 * (k + 1) - 0.01)
        assert q[at, 0] == pytest.approx(q_ref[0] + sign * np.radians(10.0) * k, abs=1e-8)
    # Dynamic command: eq. 11, theta_s = 100 deg, peak half a cycle (1 s)
    # after the 1 s rest.
    t, q = read_command(command_path(out, "joint3_dynamic"), model.n)
    assert np.allclose(np.delete(q, 2, axis=1), np.delete(q_ref, 2), atol=1e-9)
    peak = np.searchsorted(t, 2.0 - 1e-9)
    assert abs(q[peak, 2] - q_ref[2]) == pytest.approx(np.radians(100.0), abs=1e-6)
    assert np.max(np.abs(q[:, 2] - q_ref[2])) == pytest.approx(np.radians(100.0), abs=1e-6)


def test_given_reference_with_a_vertical_axis_is_reported(tmp_path, capsys):
    # Joint 1 at 90 deg turns the Sarcos-like arm's joint 2 axis vertical
    # (joint 1 is horizontal along world x, alpha_1 = -90 deg).
    out = tmp_path / "plan"
    code = main(
        ["plan", "--out", str(out), *SHORT, "--joints", "2", "--reference-deg=90,0,0,20,0,0,0"]
    )
    assert code == 0
    assert "SOME MINIMA NOT MET" in capsys.readouterr().out
    doc = read_plan(out).raw
    assert doc["plan"]["minima_met"] is False
    assert doc["plan"]["margins"]["vertical_angle_deg"][1] == pytest.approx(0.0, abs=1e-3)
    predicted = doc["plan"]["prediction"]["joints"][0]
    # A vertical axis is invisible to gravity: no finite accuracy (or a
    # useless one, from the rounding of q_ref to counts).
    assert not predicted["axis_std_mrad"] < 10.0


def test_plan_refuses_bad_arguments(tmp_path, capsys):
    assert main(["plan", "--out", str(tmp_path / "p"), "--f0-hz", "0"]) == 2
    assert "--f0-hz must be positive" in capsys.readouterr().err
    assert main(["plan", "--out", str(tmp_path / "p"), "--reference-deg", "1,2"]) == 2
    assert "expects 7 numbers" in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "p")


def test_plan_records_joint_names(tmp_path, capsys):
    names = [f"arm_joint_{i}" for i in range(1, 8)]
    out = _plan(tmp_path, "--joints", "1", "--joint-names", ",".join(names))
    assert read_plan(out).raw["plan"]["joint_names"] == names
    bad = tmp_path / "bad"
    assert main(["plan", "--out", str(bad), *SHORT, "--joint-names", "a,b"]) == 2
    assert "--joint-names expects 7 names, got 2" in capsys.readouterr().err


def test_simulate_plan_refusals_name_the_file(tmp_path, capsys):
    plan = _plan(tmp_path, "--joints", "1")
    os.remove(command_path(plan, "joint1_dynamic"))
    out = tmp_path / "campaign"
    args = ["simulate", "--scenario", "quick", "--plan", str(plan), "--out", str(out), "--quiet"]
    assert main(args) == 2
    assert "joint1_dynamic.command.csv: missing" in capsys.readouterr().err
    # A plan for encoders of another resolution than the simulated ones.
    model = tmp_path / "coarse.yaml"
    coarse = dataclasses.replace(
        nominal_model(),
        joints=tuple(
            dataclasses.replace(j, counts_per_revolution=65536) for j in nominal_model().joints
        ),
    )
    save_model(coarse, str(model))
    other = tmp_path / "other"
    assert (
        main(["plan", "--out", str(other), *SHORT, "--joints", "1", "--nominal", str(model)]) == 0
    )
    capsys.readouterr()
    args[args.index(str(plan))] = str(other)
    assert main(args) == 2
    assert "differs from the simulated encoders'" in capsys.readouterr().err
    assert not out.exists()


def test_command_reader_names_file_line_and_column(tmp_path):
    path = tmp_path / "x.command.csv"
    path.write_text("t,q1,q2\n0,0.1,0.2\n0.001,0.1,nan\n")
    with pytest.raises(PlanFormatError, match=r"x.command.csv: line 3, column 3 \('q2'\)"):
        read_command(str(path), 2)
    path.write_text("t,q1\n0,0.1\n")
    with pytest.raises(PlanFormatError, match="line 1: header 't,q1', expected 't,q1,q2'"):
        read_command(str(path), 2)
    path.write_text("t,q1,q2\n0,0.1,0.2\n0.001,abc,0.3\n")
    with pytest.raises(PlanFormatError, match=r"line 3, column 2 \('q1'\): expected a number"):
        read_command(str(path), 2)
    path.write_text("t,q1,q2\n0,0.1,0.2\n0.001,0.2\n")
    with pytest.raises(PlanFormatError, match="x.command.csv: line 3: 2 fields, expected 3"):
        read_command(str(path), 2)
    path.write_bytes(b"t,q1,q2\n0,0.1,0.2\n0.001,0.1,\xff\n")
    with pytest.raises(PlanFormatError, match=r"line 3, column 3 \('q2'\)"):
        read_command(str(path), 2)
    path.write_text("t,q1,q2\n0,0.1,0.2\n0,0.1,0.2\n")
    with pytest.raises(PlanFormatError, match="line 3, column 1 \\('t'\\): time 0.0 does not"):
        read_command(str(path), 2)


def test_motion_from_command_passes_through_the_samples():
    t = np.arange(0, 3.0001, 0.01)
    x = np.where(t < 1, 0.0, np.where(t > 2, 1.0, 0.5 * (1 - np.cos(np.pi * (t - 1)))))
    q = np.column_stack([np.full_like(t, 0.3), 0.2 + x])
    motion = motion_from_command(t, q, 1, np.array([0.3, 0.2]))
    values = motion.trajectory.vector_values(t)[0]
    assert np.allclose(values, q[:, 1], atol=1e-12)
    # Still runs stay exactly still between their samples.
    fine = np.linspace(0.0, 0.99, 200)
    assert np.all(motion.trajectory.vector_values(fine)[0] == 0.2)
    assert motion.span_rad == pytest.approx(1.0)
    with pytest.raises(ValueError, match="column q1: a held joint"):
        motion_from_command(t, q + np.array([1e-3, 0.0]), 1, np.array([0.3, 0.2]))


def test_simulate_plan_rehearses_it_and_identifies_the_truth(tmp_path):
    plan = _plan(tmp_path, "--joints", "1", "--reference-deg=-43,-50,89,5,25,38,-24")
    campaign = tmp_path / "campaign"
    assert (
        main(
            ["simulate", "--scenario", "quick", "--plan", str(plan), "--out", str(campaign),
             "--quiet", "--jobs", "2"]
        )
        == 0
    )  # fmt: skip
    doc = yaml.safe_load((campaign / "campaign.yaml").read_text())
    assert doc["robot"] == read_plan(plan).raw["robot"]
    assert doc["plan"] == read_plan(plan).raw["plan"]
    assert doc["simulation"]["plan"] == "plan"
    read = read_campaign(str(campaign))
    est = identify_joint(read, 1)
    truth = read.truth.joint(1)
    # The quick protocol's accuracy on the QA700 rig (assumed bounds: a few
    # times the std the identification reports for it).
    assert np.linalg.norm(np.cross(est.direction, truth.axis_direction)) < 1e-3
    assert np.linalg.norm(est.point - truth.axis_point) < 1e-3
