"""``triadcal check``: per-test figures from the data, and a non-zero exit
whenever identify would refuse the campaign."""

import dataclasses
import os
import re

import numpy as np
import pytest
from support.campaigns import short_protocol, write_synthetic

from triadcal.campaign_check import check_campaign
from triadcal.cli import main
from triadcal.diagrams.log_timing import LogTiming, StreamTiming, stamp_record
from triadcal.formats.campaign import write_test_files
from triadcal.formats.campaign_csv import EXACT_PRECISION
from triadcal.formats.dh_model import save_model
from triadcal.kinematics.dh import DHJoint, DHModel

LINES = [
    (np.array([1.0, 0.2, 0.1]), np.array([0.0, 0.3, -0.2])),
    (np.array([0.1, 1.0, -0.3]), np.array([0.4, 0.0, 0.1])),
]
PROTOCOL = short_protocol(n_steps=4, f0_hz=0.5, rest_s=0.5)
NOISE_M_S2 = 1e-3


@pytest.fixture()
def campaign(tmp_path):
    folder = tmp_path / "campaign"
    _, _, tests, _ = write_synthetic(
        folder, LINES, protocol=PROTOCOL, noise_std_m_s2=NOISE_M_S2, seed=5
    )
    nominal = tmp_path / "nominal.yaml"
    save_model(DHModel("two-joint", (DHJoint(0.1, 1.0, 0.0, 0.0),) * 2, np.eye(4)), nominal)
    return str(folder), str(nominal), tests


def test_check_reports_what_the_data_holds(campaign, capsys):
    folder, nominal, tests = campaign
    assert main(["check", folder, "--nominal", nominal]) == 0
    out = capsys.readouterr().out
    assert "identify would accept it" in out and "white noise, widened where timing" in out
    check = check_campaign(folder, nominal=nominal)
    # The accuracy column (triadcal/plan_accuracy.py, tested there);
    # this nominal's joint 1 is vertical, so its accuracy is infinite.
    assert check.ok and set(check.accuracy) == {1, 2}
    assert check.accuracy[1] == (np.inf, np.inf)
    assert all(0 < x < np.inf for x in check.accuracy[2])
    for summary, record in zip(check.tests, tests):
        assert summary.accel_samples == record.t_accel.size
        assert summary.joint_samples == record.t_joints.size
        assert summary.accel_rate_hz == pytest.approx(PROTOCOL.accel_rate_hz)
        assert summary.joint_rate_hz == pytest.approx(PROTOCOL.joint_rate_hz)
        # The generated white noise, estimated from the data.
        np.testing.assert_allclose(summary.noise_m_s2, NOISE_M_S2, rtol=0.15)
        assert summary.held_motion_counts == 0 and summary.gaps == 0
        if record.kind == "static":
            assert summary.still_windows == PROTOCOL.n_steps + 1
            assert summary.arc_deg == pytest.approx(PROTOCOL.n_steps * PROTOCOL.step_deg, abs=0.01)
        else:
            assert summary.arc_deg == pytest.approx(PROTOCOL.theta_s_deg, abs=0.01)
            # Eq. 11's peak rate: theta_s pi f0.
            peak = PROTOCOL.theta_s_deg * np.pi * PROTOCOL.f0_hz
            assert summary.peak_speed_deg_s == pytest.approx(peak, rel=0.01)


def test_check_exits_non_zero_when_identify_would_refuse(campaign, capsys):
    folder, nominal, _ = campaign
    # No nominal model: identify needs one for a campaign not simulated here.
    assert main(["check", folder]) == 2
    assert "--nominal" in capsys.readouterr().out
    # A static test cut after its second position: fewer than 3 still windows.
    for name in ("joint2_static.joints.csv", "joint2_static.accel.csv"):
        path = os.path.join(folder, name)
        with open(path) as f:
            lines = f.read().split("\n")
        keep = [r for r in lines[1:] if r and float(r.split(",")[0]) < 1.6]
        with open(path, "w") as f:
            f.write("\n".join([lines[0]] + keep) + "\n")
    assert main(["check", folder, "--nominal", nominal]) == 2
    assert "still windows" in capsys.readouterr().out
    # An unreadable campaign: the reader's own message.
    os.remove(os.path.join(folder, "joint1_dynamic.accel.csv"))
    assert main(["check", folder, "--nominal", nominal]) == 2
    assert "joint1_dynamic.accel.csv: file not found" in capsys.readouterr().err


def test_check_reads_with_the_tolerance_identify_gives_its_method(campaign):
    folder, nominal, _ = campaign
    # Joint 2 held 60 counts away from its first reading while joint 1 moves:
    # over the per-joint methods' 50 counts, within the campaign fit's 2 deg.
    path = os.path.join(folder, "joint1_dynamic.joints.csv")
    with open(path) as f:
        lines = f.read().rstrip("\n").split("\n")
    for k in range(len(lines) // 2, len(lines)):
        t, q1, q2 = lines[k].split(",")
        lines[k] = ",".join([t, q1, str(int(q2) + 60)])
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    assert main(["check", folder, "--nominal", nominal]) == 0
    assert main(["check", folder, "--nominal", nominal, "--method", "direct"]) == 2


def test_check_refuses_bad_fit_options_as_identify_does(campaign, tmp_path, capsys):
    folder, nominal, _ = campaign
    bad = tmp_path / "fit.yaml"
    bad.write_text("lowpass_hz: 3\nheld_joint: response\n")
    refusal = "fit.yaml, line 2, column 1: unknown fit option 'held_joint'"
    assert main(["check", folder, "--nominal", nominal, "--fit-options", str(bad)]) == 2
    assert refusal in capsys.readouterr().err
    out = str(tmp_path / "calibration")
    assert main(["identify", folder, "--nominal", nominal, "--out", out, "--fit-options", str(bad)])
    assert refusal in capsys.readouterr().err and not os.path.exists(out)
    assert main(["check", folder, "--nominal", nominal, "--set", "loss=hubr"]) == 2
    assert "loss='hubr': must be one of linear, huber, soft_l1" in capsys.readouterr().err
    per_joint = ["--method", "direct", "--set", "loss=huber"]
    assert main(["check", folder, "--nominal", nominal, *per_joint]) == 2
    assert "fit options apply to the campaign method" in capsys.readouterr().err
    # Good options: accepted, and named in the report.
    assert main(["check", folder, "--nominal", nominal, "--set", "held_joints=response"]) == 0
    assert "campaign fit options: held_joints=response" in capsys.readouterr().out


def test_check_prepares_the_dynamic_tests_with_the_fit_options(campaign, tmp_path, capsys):
    folder, nominal, _ = campaign
    # The 500 Hz tests modelled at 100 Hz: a 60 Hz low-pass is above their
    # 50 Hz Nyquist frequency.
    assert main(["check", folder, "--nominal", nominal, "--set", "lowpass_hz=60"]) == 2
    out = capsys.readouterr().out
    assert "joint1_dynamic: fit option lowpass_hz=60 Hz is not below half the 100 Hz" in out
    # A 1 s smoothing window marks a second each side of where these 2 s
    # motions start and stop as rough: no row is left to compare, and
    # identify fails.
    window = ["--set", "smoothing_window_s=1.0"]
    assert main(["check", folder, "--nominal", nominal, *window]) == 2
    assert "joint2_dynamic: the campaign fit would leave it out" in capsys.readouterr().out
    out = str(tmp_path / "calibration")
    assert main(["identify", folder, "--nominal", nominal, "--out", out, *window]) == 2
    assert not os.path.exists(out)
    # With the default 0.1 s window the same campaign is accepted.
    assert main(["check", folder, "--nominal", nominal]) == 0


def test_check_reports_each_files_recovered_clock(campaign, capsys):
    folder, nominal, _ = campaign
    assert main(["check", folder, "--nominal", nominal]) == 0
    assert "every file on a fixed-rate clock as written" in capsys.readouterr().out
    # Joint stamps jittered by 30 us (seeded): the report names the file,
    # its rate and the jitter the reader measured.
    path = os.path.join(folder, "joint1_static.joints.csv")
    rows = open(path).read().rstrip("\n").split("\n")
    rng = np.random.default_rng(2)
    jittered = [rows[0]] + [
        f"{float(r.split(',', 1)[0]) + rng.normal(0.0, 30e-6):.9f},{r.split(',', 1)[1]}"
        for r in rows[1:]
    ]
    with open(path, "w") as f:
        f.write("\n".join(jittered) + "\n")
    assert main(["check", folder, "--nominal", nominal]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("stamps joint1_static.joints.csv"))
    jitter_us = float(re.search(r"jitter (\d+) us RMS", line).group(1))
    rate_hz = float(re.search(r": ([\d.]+) Hz", line).group(1))
    # The line through a few thousand stamps of 30 us scatter fixes the rate
    # to about 1e-6 of itself; the RMS to a few per cent.
    assert rate_hz == pytest.approx(PROTOCOL.joint_rate_hz, rel=1e-5), line
    assert 25 <= jitter_us <= 35, line


def _restamp(folder, tests, name, timing, seed=0):
    """Rewrite test ``name``'s files as a logger with ``timing`` would."""
    record = next(r for r in tests if r.name == name)
    write_test_files(folder, stamp_record(record, timing, seed), precision=EXACT_PRECISION)


def test_check_reports_the_triads_offset_on_the_encoders(campaign, capsys):
    # Every triad stamp 30 ms late (a driver's latency): check tells it
    # from the motion both streams see, to about a triad sample.
    folder, nominal, tests = campaign
    late = LogTiming(accel=StreamTiming(latency_s=0.030))
    for record in tests:
        _restamp(folder, tests, record.name, late)
    assert main(["check", folder, "--nominal", nominal]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("triad stamps"))
    offset_ms = float(re.search(r"by ([-\d.]+) ms", line).group(1))
    assert offset_ms == pytest.approx(30.0, abs=1e3 / PROTOCOL.accel_rate_hz), line


def test_check_warns_when_timing_limits_the_result(campaign, capsys):
    # The dynamic test's triad stamped with no fixed rate (each step drawn
    # from 1 to 3 ms about its 2 ms): the reader keeps the stamps, whose
    # scatter, at the motion's rate, is far above the triad's noise. The
    # warning names the test and the stream, and the accuracy widens.
    folder, nominal, tests = campaign
    before = check_campaign(folder, nominal=nominal)
    record = next(r for r in tests if r.name == "joint2_dynamic")
    rng = np.random.default_rng(3)
    period = 1.0 / PROTOCOL.accel_rate_hz
    irregular = np.cumsum(rng.uniform(0.5 * period, 1.5 * period, record.t_accel.size))
    write_test_files(
        folder, dataclasses.replace(record, t_accel=irregular), precision=EXACT_PRECISION
    )
    after = check_campaign(folder, nominal=nominal)
    assert not any("timing limits" in w for w in before.warnings)
    assert any(w.startswith("joint2_dynamic.accel.csv: timing limits") for w in after.warnings)
    assert after.accuracy[2][0] > before.accuracy[2][0]
    assert after.accuracy[1] == before.accuracy[1]
    assert main(["check", folder, "--nominal", nominal]) == 0
    assert "warning: joint2_dynamic.accel.csv: timing limits" in capsys.readouterr().out


def test_check_warns_of_a_stream_with_many_samples_missing(campaign):
    # 3 % of the dynamic test's triad messages lost.
    folder, nominal, tests = campaign
    lossy = LogTiming(accel=StreamTiming(lost=0.03))
    _restamp(folder, tests, "joint2_dynamic", lossy, seed=4)
    warned = [w for w in check_campaign(folder, nominal=nominal).warnings if "lost or of" in w]
    assert len(warned) == 1 and warned[0].startswith("joint2_dynamic.accel.csv: 3")
