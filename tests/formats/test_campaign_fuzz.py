"""Fuzzing the campaign reader: a small campaign with one generated defect
must give the reader's own error (CampaignFormatError) or warning
(CampaignWarning), never another exception and never silence."""

import os
import shutil
import tempfile
import warnings

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.campaigns import short_protocol, write_synthetic

from triadcal.formats.campaign import read_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION, SIMULATOR_PRECISION
from triadcal.formats.campaign_errors import CampaignFormatError, CampaignWarning
from triadcal.formats.campaign_table import NUMBER_RE

LINES = [(np.array([1.0, 0.2, 0.1]), np.array([0.0, 0.3, -0.2]))]
PROTOCOL = short_protocol(settle_s=0.4, collect_s=0.4, rest_s=1.0)
FILES = [
    "joint1_static.accel.csv",
    "joint1_static.joints.csv",
    "joint1_dynamic.accel.csv",
    "joint1_dynamic.joints.csv",
]


@pytest.fixture(scope="module", params=["exact", "simulator"])
def base_campaign(request, tmp_path_factory):
    """The clean campaign, written once per precision; it must read silently."""
    folder = str(tmp_path_factory.mktemp("fuzz") / request.param)
    precision = EXACT_PRECISION if request.param == "exact" else SIMULATOR_PRECISION
    write_synthetic(folder, LINES, protocol=PROTOCOL, seed=11, precision=precision)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CampaignWarning)
        read_campaign(folder)
    return folder


def _lines(path):
    with open(path, encoding="utf-8") as f:
        return f.read().rstrip("\n").split("\n")


def _save(path, lines):
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


# --- defects: each a function (folder, draw) -> None --------------------------------


def _cell(draw, path):
    lines = _lines(path)
    row = draw(st.integers(1, len(lines) - 1))
    col = draw(st.integers(0, len(lines[0].split(",")) - 1))
    return lines, row, col


def bad_text(folder, draw):
    path = os.path.join(folder, draw(st.sampled_from(FILES)))
    lines, row, col = _cell(draw, path)
    text = draw(
        st.text(alphabet=st.characters(blacklist_characters=",\n\r"), max_size=8).filter(
            lambda s: not NUMBER_RE.fullmatch(s.strip())
        )
    )
    fields = lines[row].split(",")
    fields[col] = text
    lines[row] = ",".join(fields)
    _save(path, lines)


def bad_value(folder, draw):
    name = draw(st.sampled_from(FILES))
    path = os.path.join(folder, name)
    lines, row, col = _cell(draw, path)
    if name.endswith("joints.csv") and col > 0:
        value = draw(st.sampled_from(["1000.5", "-3.25", "1e30", "nan", "inf"]))
    else:
        value = draw(
            st.one_of(
                st.sampled_from(["nan", "inf", "-inf", "NaN", "1e999"]),
                st.floats(1e7, 1e308).map(lambda x: repr(draw(st.sampled_from([1, -1])) * x)),
            )
        )
    if col == 0 and value not in ("nan", "inf", "-inf", "NaN", "1e999"):
        value = repr(1e11 + abs(float(value)))  # an absurd or out-of-order time
    fields = lines[row].split(",")
    fields[col] = value
    lines[row] = ",".join(fields)
    _save(path, lines)


def wrong_unit(folder, draw):
    name = draw(st.sampled_from([f for f in FILES if "accel" in f]))
    path = os.path.join(folder, name)
    factor = draw(st.one_of(st.floats(0.0, 0.85), st.floats(1.16, 1e4)))
    lines = _lines(path)
    for k in range(1, len(lines)):
        fields = lines[k].split(",")
        fields[1:4] = [repr(float(x) * factor) for x in fields[1:4]]
        lines[k] = ",".join(fields)
    _save(path, lines)


def gap(folder, draw):
    path = os.path.join(folder, draw(st.sampled_from(FILES)))
    lines = _lines(path)
    start = draw(st.integers(2, len(lines) - 20))
    length = draw(st.integers(6, min(400, len(lines) - start - 2)))
    _save(path, lines[:start] + lines[start + length :])


def repeated_row(folder, draw):
    path = os.path.join(folder, draw(st.sampled_from(FILES)))
    lines = _lines(path)
    row = draw(st.integers(1, len(lines) - 1))
    _save(path, lines[: row + 1] + [lines[row]] + lines[row + 1 :])


def field_count(folder, draw):
    path = os.path.join(folder, draw(st.sampled_from(FILES)))
    lines, row, col = _cell(draw, path)
    fields = lines[row].split(",")
    if draw(st.booleans()):
        del fields[col]
    else:
        fields.insert(col, "0")
    lines[row] = ",".join(fields)
    _save(path, lines)


def bad_bytes(folder, draw):
    path = os.path.join(folder, draw(st.sampled_from(FILES)))
    with open(path, "rb") as f:
        data = f.read()
    at = draw(st.integers(0, len(data) - 1))
    junk = draw(st.sampled_from([b"\xff", b"\xc3\x28", b"\x80\x80", b"\xfe\xff"]))
    with open(path, "wb") as f:
        f.write(data[:at] + junk + data[at:])


def truncated_file(folder, draw):
    path = os.path.join(folder, draw(st.sampled_from(FILES)))
    lines = _lines(path)
    keep = draw(st.sampled_from(["", "header"]))
    with open(path, "w") as f:
        f.write("" if keep == "" else lines[0] + "\n")


def missing_file(folder, draw):
    os.remove(os.path.join(folder, draw(st.sampled_from(FILES + ["campaign.yaml"]))))


def bad_header(folder, draw):
    path = os.path.join(folder, draw(st.sampled_from(FILES)))
    lines = _lines(path)
    names = lines[0].split(",")
    col = draw(st.integers(0, len(names) - 1))
    choice = draw(st.sampled_from(["rename", "duplicate", "drop"]))
    if choice == "rename":
        names[col] = names[col] + "_x"
    elif choice == "duplicate":
        names[col] = names[(col + 1) % len(names)]
    else:
        del names[col]
    lines[0] = ",".join(names)
    _save(path, lines)


YAML_KEYS = [
    ("robot", "joints"),
    ("robot", "counts_per_revolution"),
    ("robot", "reference_counts"),
    ("sensor", "percussion_offset_m"),
    ("sensor", "percussion_offset_std_m"),
    ("sensor", "local_gravity_m_s2"),
    ("format",),
    ("tests",),
]


def bad_yaml(folder, draw):
    path = os.path.join(folder, "campaign.yaml")
    with open(path) as f:
        doc = yaml.safe_load(f)
    keys = draw(st.sampled_from(YAML_KEYS))
    parent = doc
    for k in keys[:-1]:
        parent = parent[k]
    value = draw(
        st.sampled_from(["<delete>", "abc", -1, 0, [1.5], {"a": 1}, None, True, float("nan")])
    )
    if keys[-1] in ("percussion_offset_m", "percussion_offset_std_m") and value == 0:
        value = -1  # zero is a valid offset or spread; negative is not
    if value == "<delete>":
        del parent[keys[-1]]
    else:
        parent[keys[-1]] = value
    with open(path, "w") as f:
        yaml.safe_dump(doc, f, sort_keys=False)


def bad_test_entry(folder, draw):
    path = os.path.join(folder, "campaign.yaml")
    with open(path) as f:
        doc = yaml.safe_load(f)
    entry = doc["tests"][draw(st.integers(0, len(doc["tests"]) - 1))]
    key = draw(st.sampled_from(["joint", "kind", "name"]))
    value = draw(st.sampled_from(["<delete>", 0, 99, "wobbly", -2]))
    if key == "name" and value != "<delete>":
        value = "no_such_test"
    if value == "<delete>":
        del entry[key]
    else:
        entry[key] = value
    with open(path, "w") as f:
        yaml.safe_dump(doc, f, sort_keys=False)


DEFECTS = [
    bad_text,
    bad_value,
    wrong_unit,
    gap,
    repeated_row,
    field_count,
    bad_bytes,
    truncated_file,
    missing_file,
    bad_header,
    bad_yaml,
    bad_test_entry,
]


@settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(defect=st.sampled_from(DEFECTS), data=st.data())
def test_one_defect_gives_the_readers_own_error_or_warning(base_campaign, defect, data):
    with tempfile.TemporaryDirectory() as tmp:
        folder = os.path.join(tmp, "campaign")
        shutil.copytree(base_campaign, folder)
        defect(folder, data.draw)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                read_campaign(folder)
            except CampaignFormatError as exc:
                message = str(exc)
                assert message and "Traceback" not in message
                assert "np.float64" not in message and "np.int64" not in message, message
                return
        ours = [w for w in caught if issubclass(w.category, CampaignWarning)]
        assert ours, f"{defect.__name__}: the reader neither refused nor warned"
        for w in ours:
            assert "np.float64" not in str(w.message), str(w.message)
