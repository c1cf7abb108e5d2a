"""Campaign reader: round trip and every error it must report with file, line, column."""

import os
import re
import warnings

import numpy as np
import pytest
import yaml
from support import REST_FORCE as F0
from support import G
from support.campaigns import SHORT_PROTOCOL, assert_refused, write_synthetic

from triadcal.formats.campaign import read_campaign, write_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION
from triadcal.formats.campaign_errors import CampaignWarning
from triadcal.identification.testing.synthetic import synthetic_campaign

# Two joints, horizontal-ish axes, small tests so files stay tiny.
LINES = [
    (np.array([1.0, 0.2, 0.1]), np.array([0.0, 0.3, -0.2])),
    (np.array([0.1, 1.0, -0.3]), np.array([0.4, 0.0, 0.1])),
]
PROTOCOL = SHORT_PROTOCOL


@pytest.fixture()
def folder(tmp_path):
    written = write_synthetic(tmp_path, LINES, seed=7, extra={"operator": "test bench"})
    return str(tmp_path), written


def _edit(path, fn):
    with open(path) as f:
        text = f.read()
    with open(path, "w") as f:
        f.write(fn(text))


def _edit_line(path, lineno, fn):
    """Apply fn to 1-based line ``lineno`` of a file."""
    with open(path) as f:
        lines = f.read().split("\n")
    lines[lineno - 1] = fn(lines[lineno - 1])
    with open(path, "w") as f:
        f.write("\n".join(lines))


def test_round_trip_keeps_values_extra_keys_and_truth(folder):
    path, (robot, sensor, tests, truth) = folder
    cam = read_campaign(path)
    assert cam.robot.joints == 2
    np.testing.assert_array_equal(cam.robot.counts_per_revolution, robot.counts_per_revolution)
    np.testing.assert_array_equal(cam.robot.reference_counts, robot.reference_counts)
    assert cam.sensor.percussion_offset_m == sensor.percussion_offset_m
    assert cam.raw["operator"] == "test bench"
    assert [r.name for r in cam.tests] == [r.name for r in tests]
    for got, want in zip(cam.tests, tests):
        np.testing.assert_array_equal(got.accel, want.accel)  # %.17g is exact
        np.testing.assert_array_equal(got.t_accel, want.t_accel)
        np.testing.assert_array_equal(got.counts, want.counts)
        assert got.counts.dtype == np.int64
        assert got.temperature is None
    np.testing.assert_allclose(
        cam.truth.joint(2).axis_point, truth.joint(2).axis_point, rtol=0, atol=1e-15
    )
    assert cam.joints_tested() == [1, 2]
    assert cam.test(1, "dynamic").kind == "dynamic"


def test_unknown_format(folder):
    path, _ = folder
    _edit(
        os.path.join(path, "campaign.yaml"),
        lambda t: t.replace("triadcal-campaign/1", "triadcal-campaign/9"),
    )
    assert_refused(path, r"campaign\.yaml", r"line 1\b", r"unknown format", r"triadcal-campaign/1")


def test_missing_file(folder):
    path, _ = folder
    os.remove(os.path.join(path, "joint2_static.joints.csv"))
    assert_refused(path, r"joint2_static\.joints\.csv", r"not found")


def test_missing_key(folder):
    path, _ = folder
    _edit(
        os.path.join(path, "campaign.yaml"),
        lambda t: re.sub(r"(?<![_a-z])percussion_offset_m: [^,}]*, ", "", t),
    )
    msg = assert_refused(path, r"campaign\.yaml", r"sensor\.percussion_offset_m", r"missing")
    assert re.search(r"line \d+", msg)


def test_missing_column(folder):
    path, _ = folder
    f = os.path.join(path, "joint1_dynamic.accel.csv")
    _edit(f, lambda t: re.sub(r"(?m)^([^,\n]*),([^,\n]*),([^,\n]*),([^,\n]*)$", r"\1,\2,\3", t))
    assert_refused(path, r"joint1_dynamic\.accel\.csv", r"line 1", r"missing required column 'az'")


@pytest.mark.parametrize("bad, what", [("nan", "nan"), ("inf", "inf"), ("-inf", "inf")])
def test_nan_or_inf(folder, bad, what):
    path, _ = folder
    f = os.path.join(path, "joint1_static.accel.csv")
    _edit_line(f, 7, lambda line: ",".join(line.split(",")[:2] + [bad] + line.split(",")[3:]))
    assert_refused(
        path, r"joint1_static\.accel\.csv", r"line 7, column 3 \('ay'\)", r"finite", what
    )


def test_not_a_number_and_wrong_field_count(folder):
    path, _ = folder
    f = os.path.join(path, "joint2_dynamic.accel.csv")
    _edit_line(f, 12, lambda line: ",".join(line.split(",")[:3] + ["9.8x"]))
    assert_refused(
        path,
        r"joint2_dynamic\.accel\.csv",
        r"line 12, column 4 \('az'\)",
        r"expected a number",
        r"9\.8x",
    )
    _edit_line(f, 12, lambda line: line.rsplit(",", 1)[0])
    assert_refused(
        path,
        r"joint2_dynamic\.accel\.csv",
        r"line 12\b",
        r"expected 4 comma-separated fields",
        r"found 3",
    )


def test_non_increasing_time(folder):
    path, _ = folder
    f = os.path.join(path, "joint1_static.joints.csv")
    with open(f) as fh:
        prev = fh.read().split("\n")[20].split(",")[0]
    _edit_line(f, 22, lambda line: ",".join([prev] + line.split(",")[1:]))
    assert_refused(
        path, r"joint1_static\.joints\.csv", r"line 22, column 1 \('t'\)", r"strictly increase"
    )


def test_non_integer_counts(folder):
    path, _ = folder
    f = os.path.join(path, "joint2_static.joints.csv")
    _edit_line(f, 30, lambda line: ",".join(line.split(",")[:2] + ["1000.5"]))
    assert_refused(
        path,
        r"joint2_static\.joints\.csv",
        r"line 30, column 3 \('q2'\)",
        r"integer count",
        r"1000\.5",
    )


def test_other_joint_moving(folder):
    path, _ = folder
    f = os.path.join(path, "joint1_dynamic.joints.csv")
    # q2 is held at 1000 counts while joint 1 is tested; from line 40 on it
    # sits 51 counts away, one over the default limit of 50.
    _edit(
        f,
        lambda t: (
            "\n".join(
                line if k < 39 else ",".join(line.split(",")[:2] + ["1051"] + line.split(",")[3:])
                for k, line in enumerate(t.split("\n"))
                if line
            )
            + "\n"
        ),
    )
    assert_refused(
        path,
        r"joint1_dynamic\.joints\.csv",
        r"line 40, column 3 \('q2'\)",
        r"joint 2 must stay still",
        r"its 0.1 s running median moved 51 counts from its first reading, more than the 50 "
        r"counts of lasting motion allowed",
    )


def test_other_joint_ringing_is_tolerated_but_a_jump_is_not(folder):
    path, _ = folder
    f = os.path.join(path, "joint1_dynamic.joints.csv")

    # A 20-sample burst of +-200 counts on q2 (oil-column ringing after a
    # sudden start) passes; a single reading 501 counts off does not.
    def ring(t):
        lines = t.split("\n")
        for k in range(40, 60):
            parts = lines[k].split(",")
            parts[2] = str(1000 + (200 if k % 2 else -200))
            lines[k] = ",".join(parts)
        return "\n".join(lines)

    _edit(f, ring)
    read_campaign(path)
    _edit_line(f, 80, lambda line: ",".join(line.split(",")[:2] + ["1501"] + line.split(",")[3:]))
    assert_refused(
        path,
        r"joint1_dynamic\.joints\.csv",
        r"line 80, column 3 \('q2'\)",
        r"a reading moved 501 counts from its first reading, more than the 500 counts allowed "
        r"for any one reading",
    )


def test_joint_under_test_never_moved(folder):
    path, _ = folder
    f = os.path.join(path, "joint2_dynamic.joints.csv")
    _edit(
        f,
        lambda t: (
            "\n".join(
                [t.split("\n")[0]]
                + [",".join(line.split(",")[:2] + ["1000"]) for line in t.split("\n")[1:] if line]
            )
            + "\n"
        ),
    )
    assert_refused(
        path,
        r"joint2_dynamic\.joints\.csv",
        r"column 3 \('q2'\)",
        r"joint 2 is under test but never moved",
    )


def test_axis_invisible_to_gravity(tmp_path):
    # Joint 1 vertical: gravity turns about its own direction, s does not change.
    lines = [(F0 / G, np.array([0.1, 0.2, 0.0]))]
    write_synthetic(tmp_path, lines, seed=1)
    assert_refused(
        str(tmp_path),
        r"joint1_static\.accel\.csv",
        r"columns 'ax','ay','az'",
        r"gravity cannot see joint 1",
        r"near vertical",
    )


def test_clipped_samples_warn(folder):
    path, _ = folder
    f = os.path.join(path, "joint1_dynamic.accel.csv")
    with open(f) as fh:
        rows = [r.split(",") for r in fh.read().strip().split("\n")[1:]]
    ax = np.array([float(r[1]) for r in rows])
    top = float(ax.max() + 1.0)  # a rail well above the signal
    _edit(
        f,
        lambda t: "\n".join(
            [
                line
                if not 200 <= k <= 210
                else ",".join([line.split(",")[0], repr(top)] + line.split(",")[2:])
                for k, line in enumerate(t.split("\n"), start=1)
            ]
        ),
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_campaign(path)
    msgs = [str(w.message) for w in caught if issubclass(w.category, CampaignWarning)]
    assert any(
        re.search(r"joint1_dynamic\.accel\.csv: lines 200-210, column 'ax'", m) and "saturated" in m
        for m in msgs
    ), msgs


def test_no_warning_on_clean_data(folder):
    path, _ = folder
    with warnings.catch_warnings():
        warnings.simplefilter("error", CampaignWarning)
        read_campaign(path)


def test_bad_test_kind_in_yaml(folder):
    path, _ = folder
    doc = yaml.safe_load(open(os.path.join(path, "campaign.yaml")))
    doc["tests"][1]["kind"] = "wobbly"
    yaml.safe_dump(doc, open(os.path.join(path, "campaign.yaml"), "w"), sort_keys=False)
    assert_refused(
        path, r"campaign\.yaml", r"line \d+", r"tests\[1\]\.kind", r"'static' or 'dynamic'"
    )


def test_optional_temperature_column(tmp_path):
    robot, sensor, tests, truth = synthetic_campaign(
        LINES[:1], f0=F0, protocol=PROTOCOL, noise_std_m_s2=1e-3, seed=2
    )
    tests[0].temperature = 25.0 + 0.01 * np.arange(tests[0].t_accel.size)
    write_campaign(str(tmp_path), robot, sensor, tests, truth, precision=EXACT_PRECISION)
    cam = read_campaign(str(tmp_path))
    np.testing.assert_array_equal(cam.tests[0].temperature, tests[0].temperature)
    assert cam.tests[1].temperature is None
    # An unknown column is refused, naming it.
    f = os.path.join(str(tmp_path), "joint1_dynamic.accel.csv")
    _edit_line(f, 1, lambda line: line.replace("az", "az_g"))
    assert_refused(
        str(tmp_path),
        r"joint1_dynamic\.accel\.csv",
        r"line 1, column 4",
        r"unexpected column 'az_g'",
    )
