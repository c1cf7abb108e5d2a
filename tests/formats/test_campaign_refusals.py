"""The campaign reader refuses what would give a wrong answer, naming file,
line and column, and warns about what only loses data."""

import os
import re
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from support import ROOT, G
from support.campaigns import assert_refused, short_protocol, write_synthetic

from triadcal.formats import campaign_checks
from triadcal.formats.campaign import read_campaign
from triadcal.formats.campaign_errors import CampaignFormatError, CampaignWarning

LINES = [(np.array([1.0, 0.2, 0.1]), np.array([0.0, 0.3, -0.2]))]
# One joint; 4 static positions 1 deg apart (1.2 s each), a 0.5 s dynamic
# motion with 2 s of rest either side.
PROTOCOL = short_protocol(n_steps=4, rest_s=2.0)


@pytest.fixture()
def folder(tmp_path):
    write_synthetic(tmp_path, LINES, protocol=PROTOCOL, seed=3)
    return str(tmp_path)


def _rows(path):
    with open(path) as f:
        lines = f.read().rstrip("\n").split("\n")
    return lines[0], [line.split(",") for line in lines[1:]]


def _write_rows(path, header, rows):
    with open(path, "w") as f:
        f.write(header + "\n" + "".join(",".join(r) + "\n" for r in rows))


def _scale_accel(path, factor, fmt=repr):
    header, rows = _rows(path)
    for r in rows:
        r[1:4] = [fmt(float(x) * factor) for x in r[1:4]]
    _write_rows(path, header, rows)


def _warnings(folder):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_campaign(folder)
    msgs = [str(w.message) for w in caught if issubclass(w.category, CampaignWarning)]
    for m in msgs:
        assert "np." not in m and "float64" not in m, m
    return msgs


@pytest.mark.parametrize(
    "factor, unit",
    [
        (1.0 / G, r"g \(standard gravities\)"),
        (1000.0 / G, r"mg"),
        (100.0, r"cm/s\^2"),
        (1000.0, r"mm/s\^2"),
        (1.0 / 0.3048, r"ft/s\^2"),
    ],
)
def test_readings_in_another_unit_are_refused_naming_it(folder, factor, unit):
    _scale_accel(os.path.join(folder, "joint1_dynamic.accel.csv"), factor)
    assert_refused(
        folder,
        r"joint1_dynamic\.accel\.csv: line \d+, columns 'ax','ay','az'",
        r"local_gravity_m_s2 is 9\.80665",
        r"look like (.* or )?" + unit,
    )


def test_raw_counts_and_gravity_removed_are_refused(folder):
    f = os.path.join(folder, "joint1_static.accel.csv")
    # A 16-bit A/D over +-50 m/s^2 (655.36 counts per m/s^2), as integers.
    _scale_accel(f, 65536 / 100.0, fmt=lambda x: str(int(round(x))))
    assert_refused(folder, r"joint1_static\.accel\.csv", r"raw A/D counts")
    header, rows = _rows(f)
    for r in rows:
        r[1:4] = ["0.001", "-0.002", "0.0005"]
    _write_rows(f, header, rows)
    assert_refused(folder, r"joint1_static\.accel\.csv", r"gravity removed")


def test_gravity_check_passes_a_few_percent_of_scale_error(folder):
    # An uncalibrated triad 3 % off reads; the identification sees the error.
    _scale_accel(os.path.join(folder, "joint1_static.accel.csv"), 1.03)
    read_campaign(folder)


@pytest.mark.parametrize("value", ["1e308", "-2e6", "1e999"])
def test_absurd_values_are_refused_with_line_and_column(folder, value):
    f = os.path.join(folder, "joint1_static.accel.csv")
    header, rows = _rows(f)
    rows[40][2] = value
    _write_rows(f, header, rows)
    what = "finite" if value == "1e999" else "absurd"
    assert_refused(folder, r"joint1_static\.accel\.csv: line 42, column 3 \('ay'\)", what)


def test_values_beyond_the_stated_range_are_refused(folder):
    path = os.path.join(folder, "campaign.yaml")
    with open(path) as f:
        text = f.read()
    with open(path, "w") as f:
        f.write(text.replace("local_gravity_m_s2:", "range_m_s2: 50.0, local_gravity_m_s2:"))
    read_campaign(folder)  # every reading is within +-50 m/s^2
    f = os.path.join(folder, "joint1_dynamic.accel.csv")
    header, rows = _rows(f)
    rows[10][3] = "55.5"
    _write_rows(f, header, rows)
    assert_refused(
        folder,
        r"joint1_dynamic\.accel\.csv: line 12, column 4 \('az'\)",
        r"55\.5 is absurd: beyond sensor\.range_m_s2 = 50 m/s\^2",
    )


def test_absurd_times_and_counts_are_refused(folder):
    f = os.path.join(folder, "joint1_dynamic.joints.csv")
    header, rows = _rows(f)
    rows[-1][0] = "1e300"
    _write_rows(f, header, rows)
    assert_refused(folder, rf"joint1_dynamic\.joints\.csv: line {len(rows) + 1}, column 1 \('t'\)")
    header, rows = _rows(f)
    rows[-1][0] = repr(float(rows[-2][0]) + 0.001)
    rows[5][1] = str(10**15)
    _write_rows(f, header, rows)
    assert_refused(
        folder,
        r"joint1_dynamic\.joints\.csv: line 7, column 2 \('q1'\)",
        r"more than 1000 revolutions",
    )


def test_a_gap_in_a_static_test_warns_with_the_still_windows_it_removes(folder):
    f = os.path.join(folder, "joint1_static.accel.csv")
    header, rows = _rows(f)
    t = np.array([float(r[0]) for r in rows])
    # Drop the triad samples of 1.3 s to 2.4 s: the second position's window.
    keep = [r for r, tk in zip(rows, t) if not 1.3 < tk < 2.4]
    _write_rows(f, header, keep)
    msgs = _warnings(folder)
    gap = [m for m in msgs if "without samples" in m]
    assert len(gap) == 1, msgs
    assert re.search(r"joint1_static\.accel\.csv: line \d+: 1\.1\d* s without samples", gap[0])
    assert re.search(r"still windows of joint 1 at \+1\.000, \+2\.000 deg from q_ref", gap[0]), gap


def test_a_gap_in_the_joint_readings_of_a_static_test_warns(folder):
    f = os.path.join(folder, "joint1_static.joints.csv")
    header, rows = _rows(f)
    keep = [r for r in rows if not 1.3 < float(r[0]) < 3.6]
    _write_rows(f, header, keep)
    msgs = [m for m in _warnings(folder) if "without samples" in m]
    assert len(msgs) == 1 and "joint1_static.joints.csv" in msgs[0], msgs
    assert "cannot be placed and are removed" in msgs[0]


def test_a_gap_in_a_dynamic_motion_is_refused(folder):
    f = os.path.join(folder, "joint1_dynamic.accel.csv")
    header, rows = _rows(f)
    keep = [r for r in rows if not 2.1 < float(r[0]) < 2.3]  # motion: 2.0 s to 2.5 s
    _write_rows(f, header, keep)
    assert_refused(
        folder,
        r"joint1_dynamic\.accel\.csv: line \d+: 0\.2\d* s without samples",
        r"during the motion of joint 1",
        r"needs every sample of its motion",
    )


def test_a_gap_in_a_dynamic_rest_only_warns(folder):
    f = os.path.join(folder, "joint1_dynamic.accel.csv")
    header, rows = _rows(f)
    keep = [r for r in rows if not 0.4 < float(r[0]) < 0.9]
    _write_rows(f, header, keep)
    msgs = [m for m in _warnings(folder) if "without samples" in m]
    assert len(msgs) == 1 and "away from the motion" in msgs[0], msgs


def test_undecodable_bytes_are_refused_naming_the_file(folder):
    f = os.path.join(folder, "joint1_static.accel.csv")
    with open(f, "rb") as fh:
        data = fh.read()
    at = data.index(b"\n", 500) + 3
    with open(f, "wb") as fh:
        fh.write(data[:at] + b"\xff\xfe" + data[at + 2 :])
    assert_refused(folder, r"joint1_static\.accel\.csv: line \d+: byte \d+ \(0xff\) is not UTF-8")


def test_unusual_but_valid_text_is_read_exactly(folder):
    f = os.path.join(folder, "joint1_static.joints.csv")
    want = read_campaign(folder).test(1, "static").counts.copy()
    header, rows = _rows(f)
    # CR LF, spaces around fields, counts written as floats, blank lines at the end.
    with open(f, "w", newline="") as fh:
        fh.write(header + "\r\n")
        fh.write("".join(f" {r[0]} ," + ",".join(f"{c}.0" for c in r[1:]) + "\r\n" for r in rows))
        fh.write("\r\n\r\n")
    got = read_campaign(folder).test(1, "static").counts
    np.testing.assert_array_equal(got, want)
    assert got.dtype == np.int64


@pytest.mark.parametrize("end", ["", "\n\n"], ids=["pyarrow", "line-scan"])
def test_triad_columns_in_any_order_give_the_same_accel(folder, end):
    f = os.path.join(folder, "joint1_static.accel.csv")
    want = read_campaign(folder).test(1, "static")
    header, rows = _rows(f)
    names = header.split(",")
    order = [names.index(n) for n in ("az", "t", "ax", "ay")]
    _write_rows(f, ",".join(names[k] for k in order), [[r[k] for k in order] for r in rows])
    with open(f, "a") as fh:
        fh.write(end)  # blank lines at the end: pyarrow refuses them, the line scan reads them
    got = read_campaign(folder).test(1, "static")
    np.testing.assert_array_equal(got.accel, want.accel)
    np.testing.assert_array_equal(got.t_accel, want.t_accel)
    assert got.accel.flags.c_contiguous and got.accel.shape == (len(rows), 3)


def test_a_blank_line_inside_the_data_is_refused(folder):
    f = os.path.join(folder, "joint1_dynamic.joints.csv")
    header, rows = _rows(f)
    with open(f, "w") as fh:
        fh.write(header + "\n" + "".join(",".join(r) + "\n" for r in rows[:20]) + "\n")
        fh.write("".join(",".join(r) + "\n" for r in rows[20:]))
    assert_refused(folder, r"joint1_dynamic\.joints\.csv: line 22: empty line")


def test_parquet_files_read_like_their_csv(folder):
    want = read_campaign(folder).test(1, "static")
    for stem, kind in (("joint1_static.accel", "accel"), ("joint1_static.joints", "joints")):
        csv = os.path.join(folder, stem + ".csv")
        header, rows = _rows(csv)
        names = header.split(",")
        cols = {
            n: pa.array([int(r[k]) if n.startswith("q") else float(r[k]) for r in rows])
            for k, n in enumerate(names)
        }
        pq.write_table(pa.table(cols), os.path.join(folder, stem + ".parquet"))
        if kind == "accel":
            with pytest.raises(CampaignFormatError, match="both exist"):
                read_campaign(folder)
        os.remove(csv)
    got = read_campaign(folder).test(1, "static")
    np.testing.assert_array_equal(got.accel, want.accel)
    np.testing.assert_array_equal(got.t_joints, want.t_joints)
    np.testing.assert_array_equal(got.counts, want.counts)
    # Errors name the Parquet row.
    table = pq.read_table(os.path.join(folder, "joint1_static.accel.parquet"))
    ay = table.column("ay").to_numpy().copy()
    ay[9] = np.nan
    table = table.set_column(table.column_names.index("ay"), "ay", pa.array(ay))
    pq.write_table(table, os.path.join(folder, "joint1_static.accel.parquet"))
    assert_refused(folder, r"joint1_static\.accel\.parquet: row 10, column 3 \('ay'\)", r"finite")


def test_the_documented_thresholds_are_the_readers():
    doc = os.path.join(ROOT, "docs", "formats", "campaign.md")
    with open(doc) as f:
        rows = re.findall(r"^\| `([A-Z_]+)` \| ([^|]+) \|", f.read(), flags=re.M)
    assert len(rows) >= 15
    for name, value in rows:
        assert float(value) == float(getattr(campaign_checks, name)), name
