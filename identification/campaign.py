"""Reader of a calibration campaign folder (format ``triadcal-campaign/1``).

The one path by which simulated and real data enter the identification. The
contract is ``formats/campaign.md`` of the design notes: ``campaign.yaml``,
``<test>.accel.csv`` and ``<test>.joints.csv`` for every test, and an optional
``truth.yaml``.

Units and frames
----------------
Times in s; specific force in m/s^2 along the axes of the sensor frame S;
joint readings in integer encoder counts from each joint's zero; joints are
numbered 1..n from the base. Truth lines are in S0, the sensor frame at the
reference configuration q_ref.

Every malformed input raises :class:`CampaignFormatError` whose message names
the file, the line (1-based, the header is line 1) and the column where
known, and what was expected. Suspicious but usable data (accelerometer
samples that look clipped) raise a :class:`CampaignWarning`.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field

import numpy as np
import yaml

FORMAT = "triadcal-campaign/1"
TRUTH_FORMAT = "triadcal-truth/1"

#: Largest lasting excursion (counts) of a joint that is not under test:
#: its readings, after a running median over HELD_JOINT_MEDIAN_S, may stray
#: this far from the first reading. Assumption: a held hydraulic joint gives
#: a little under the reaction of the moving one (the simulated Sarcos-like
#: arm: up to ~30 counts in the 150 deg, 0.5 Hz dynamic test, a few counts in
#: static tests); 50 counts (0.8 mrad at 400,000 counts/rev) moves a triad
#: 0.5 m away by 0.4 mm. Beyond that the test is not a one-joint test.
MAX_OTHER_JOINT_MOTION_COUNTS = 50

#: Window (s) of that running median: it passes the lasting deflection and
#: removes the oil-column ringing (tens of Hz) that a sudden start excites.
HELD_JOINT_MEDIAN_S = 0.1

#: A held joint whose raw readings stray more than this many times
#: MAX_OTHER_JOINT_MOTION_COUNTS is reported even if the median does not.
HELD_JOINT_RAW_FACTOR = 10

#: A joint under test whose readings span no more than this many counts is
#: reported as never moved. Assumption (well above encoder dither).
MIN_TEST_JOINT_MOTION_COUNTS = 10

#: In a static test, if the low-passed specific force changes by less than
#: this much (m/s^2) over the whole test, gravity cannot see the joint's axis
#: (the axis is near vertical). Assumption: 0.1 m/s^2 is ~1 % of g, i.e. an
#: axis within ~0.6 deg of vertical over a 60 deg sweep.
MIN_STATIC_CHANGE_M_S2 = 0.1

#: Consecutive identical samples at a column's extreme value that are
#: reported as clipped. Assumption.
SATURATION_RUN_LENGTH = 5


class CampaignFormatError(ValueError):
    """A campaign folder does not follow ``triadcal-campaign/1``.

    The message names the file, the line and/or column, and what was expected.
    """


class CampaignWarning(UserWarning):
    """Suspicious but readable campaign data (e.g. clipped accelerometer)."""


@dataclass
class RobotInfo:
    """The ``robot`` block of ``campaign.yaml``.

    Attributes
    ----------
    name : str
    joints : int
        Number of joints n.
    counts_per_revolution : ndarray, shape (n,), int64
        Encoder counts per joint revolution.
    reference_counts : ndarray, shape (n,), int64
        Joint readings at the reference configuration q_ref (counts).
    """

    name: str
    joints: int
    counts_per_revolution: np.ndarray
    reference_counts: np.ndarray

    def counts_to_angles(self, counts, joint=None):
        """Joint angle relative to q_ref, in rad.

        Parameters
        ----------
        counts : array_like, int
            Shape (..., n) readings of all joints, or (...) readings of
            ``joint`` alone.
        joint : int, optional
            1-based joint number when ``counts`` holds one joint only.
        """
        counts = np.asarray(counts, dtype=np.int64)
        if joint is None:
            delta = counts - self.reference_counts
            return 2.0 * np.pi * delta / self.counts_per_revolution
        i = joint - 1
        delta = counts - self.reference_counts[i]
        return 2.0 * np.pi * delta / float(self.counts_per_revolution[i])


@dataclass
class SensorInfo:
    """The ``sensor`` block of ``campaign.yaml``.

    Attributes
    ----------
    name : str
    percussion_offset_m : float
        Nominal distance d (m) from the axes' meeting point (origin of S) to
        each accelerometer's center of percussion, along its sensing axis.
    percussion_offset_std_m : float
        One standard deviation of d (m).
    local_gravity_m_s2 : float
        Magnitude of gravity (m/s^2) where the data was taken.
    """

    name: str
    percussion_offset_m: float
    percussion_offset_std_m: float
    local_gravity_m_s2: float


@dataclass
class TestRecord:
    """One test: the triad's and the joint sensors' samples.

    Attributes
    ----------
    name : str
        File stem.
    joint : int
        1-based number of the joint that moves.
    kind : str
        ``"static"`` or ``"dynamic"``.
    t_accel : ndarray, shape (N,)
        Triad sample times (s), strictly increasing.
    accel : ndarray, shape (N, 3)
        Specific force (m/s^2) along the axes of S.
    temperature : ndarray, shape (N,) or None
        Triad internal temperature (deg C) when the file has that column.
    t_joints : ndarray, shape (M,)
        Joint sample times (s) on the same clock, strictly increasing.
    counts : ndarray, shape (M, n), int64
        Joint readings (counts) of all joints.
    """

    __test__ = False  # not a pytest test class

    name: str
    joint: int
    kind: str
    t_accel: np.ndarray
    accel: np.ndarray
    temperature: np.ndarray | None
    t_joints: np.ndarray
    counts: np.ndarray


@dataclass
class TruthJoint:
    """Truth of one joint's line, in S0.

    Attributes
    ----------
    joint : int
    axis_direction : ndarray, shape (3,)
        Unit vector in S0; positive counts turn the distal links
        right-handedly about it.
    axis_point : ndarray, shape (3,)
        Point of the axis nearest the S0 origin (m, in S0).
    """

    joint: int
    axis_direction: np.ndarray
    axis_point: np.ndarray


@dataclass
class Truth:
    """Contents of ``truth.yaml`` (simulated campaigns only).

    Attributes
    ----------
    joints : list of TruthJoint
    percussion_offset_m : float or None
        The triad's true percussion offset d (m).
    raw : dict
        The whole YAML document.
    """

    joints: list
    percussion_offset_m: float | None
    raw: dict = field(default_factory=dict)

    def joint(self, j):
        """The :class:`TruthJoint` of 1-based joint ``j``."""
        for tj in self.joints:
            if tj.joint == j:
                return tj
        raise KeyError(f"truth.yaml has no joint {j}")


@dataclass
class Campaign:
    """A campaign folder read into memory.

    Attributes
    ----------
    path : str
        Folder that was read.
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestRecord
    truth : Truth or None
    raw : dict
        The whole ``campaign.yaml`` document (extra keys are kept).
    """

    path: str
    robot: RobotInfo
    sensor: SensorInfo
    tests: list
    truth: Truth | None
    raw: dict

    def test(self, joint, kind):
        """The first test of ``kind`` (``"static"``/``"dynamic"``) on ``joint``.

        Raises
        ------
        KeyError
            If the campaign has no such test.
        """
        for rec in self.tests:
            if rec.joint == joint and rec.kind == kind:
                return rec
        raise KeyError(f"campaign has no {kind} test of joint {joint}")

    def joints_tested(self):
        """Sorted 1-based numbers of the joints that have a static and a dynamic test."""
        static = {r.joint for r in self.tests if r.kind == "static"}
        dynamic = {r.joint for r in self.tests if r.kind == "dynamic"}
        return sorted(static & dynamic)


# --------------------------------------------------------------------------
# YAML reading
# --------------------------------------------------------------------------


def _yaml_line(node_map, key):
    """1-based line of ``key`` in a composed YAML mapping node, or None."""
    if node_map is None:
        return None
    for k, _ in node_map.value:
        if getattr(k, "value", None) == key:
            return k.start_mark.line + 1
    return None


def _read_text(path):
    """The text of a campaign file; a missing one is a CampaignFormatError."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise CampaignFormatError(
            f"{os.path.basename(path)}: file not found in {os.path.dirname(path) or '.'}"
        ) from None


def _load_yaml(path):
    fname = os.path.basename(path)
    text = _read_text(path)
    try:
        doc = yaml.safe_load(text)
        node = yaml.compose(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown line"
        raise CampaignFormatError(f"{fname}: {where}: not valid YAML ({e})") from None
    if not isinstance(doc, dict):
        raise CampaignFormatError(f"{fname}: line 1: expected a YAML mapping at the top level")
    return doc, node


def _child_node(node, key):
    if node is None or not isinstance(node, yaml.MappingNode):
        return None
    for k, v in node.value:
        if getattr(k, "value", None) == key:
            return v
    return None


def _require(mapping, key, fname, where, node):
    if not isinstance(mapping, dict) or key not in mapping:
        line = getattr(getattr(node, "start_mark", None), "line", None)
        at = f"line {line + 1}: " if line is not None else ""
        raise CampaignFormatError(f"{fname}: {at}missing required key '{where}{key}'")
    return mapping[key]


def _key_error(fname, node, key, msg):
    line = _yaml_line(node, key)
    at = f"line {line}: " if line is not None else ""
    return CampaignFormatError(f"{fname}: {at}{msg}")


def _int_list(value, n, fname, node, key, dotted):
    if not isinstance(value, list) or len(value) != n:
        raise _key_error(
            fname, node, key, f"'{dotted}' must be a list of {n} integers (robot.joints = {n})"
        )
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or float(v) != int(v):
            raise _key_error(fname, node, key, f"'{dotted}' must hold integers, got {v!r}")
        out.append(int(v))
    return np.array(out, dtype=np.int64)


def _float(value, fname, node, key, dotted, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _key_error(fname, node, key, f"'{dotted}' must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise _key_error(fname, node, key, f"'{dotted}' must be positive, got {value!r}")
    return float(value)


# --------------------------------------------------------------------------
# CSV reading
# --------------------------------------------------------------------------


def _scan_for_bad_line(text, fname, columns):
    """Slow path: find the first malformed data line and raise."""
    ncol = len(columns)
    for lineno, line in enumerate(text.split("\n")[1:], start=2):
        line = line.rstrip("\r")
        if line.strip() == "":
            continue
        fields = line.split(",")
        if len(fields) != ncol:
            raise CampaignFormatError(
                f"{fname}: line {lineno}: expected {ncol} comma-separated fields "
                f"({','.join(columns)}), found {len(fields)}"
            )
        for j, fstr in enumerate(fields):
            try:
                float(fstr)
            except ValueError:
                raise CampaignFormatError(
                    f"{fname}: line {lineno}, column {j + 1} ('{columns[j]}'): "
                    f"expected a number, found {fstr.strip()!r}"
                ) from None
    raise CampaignFormatError(f"{fname}: could not parse the data rows (no single bad line found)")


def read_csv_table(path, required, optional=()):
    """Read a comma-separated table with a header line.

    Parameters
    ----------
    path : str
        CSV file.
    required : sequence of str
        Column names that must be present.
    optional : sequence of str
        Column names that may be present.

    Returns
    -------
    columns : dict of str -> ndarray, shape (rows,)
        float64 values of every known column found.

    Raises
    ------
    CampaignFormatError
        Missing file or column, unknown column, a line with the wrong number
        of fields, a field that is not a number, NaN or infinity. The message
        names the file, line (header = line 1) and column.
    """
    fname = os.path.basename(path)
    text = _read_text(path)
    nl = text.find("\n")
    header_line = (text if nl < 0 else text[:nl]).rstrip("\r")
    header = [h.strip() for h in header_line.split(",")]
    if header == [""]:
        raise CampaignFormatError(f"{fname}: line 1: expected a header line '{','.join(required)}'")
    for j, h in enumerate(header):
        if h not in required and h not in optional:
            raise CampaignFormatError(
                f"{fname}: line 1, column {j + 1}: unexpected column '{h}' "
                f"(expected {', '.join(list(required) + list(optional))})"
            )
        if header.index(h) != j:
            raise CampaignFormatError(
                f"{fname}: line 1, column {j + 1}: column '{h}' appears twice"
            )
    for r in required:
        if r not in header:
            raise CampaignFormatError(f"{fname}: line 1: missing required column '{r}'")
    ncol = len(header)
    body = "" if nl < 0 else text[nl + 1 :]
    body = body.rstrip()
    if body == "":
        raise CampaignFormatError(f"{fname}: no data rows after the header")
    # Fast path: count fields per line from the byte layout, parse with numpy.
    raw = np.frombuffer(body.encode("utf-8"), dtype=np.uint8)
    newlines = np.flatnonzero(raw == 10)
    comma_at = np.flatnonzero(raw == 44)
    nrows = newlines.size + 1
    per_line = np.diff(np.searchsorted(comma_at, np.concatenate(([0], newlines, [raw.size]))))
    if np.any(per_line != ncol - 1):
        _scan_for_bad_line(text, fname, header)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:
            values = np.fromstring(body.replace("\n", ","), sep=",")
        except (DeprecationWarning, ValueError):
            values = None
    if values is None or values.size != nrows * ncol:
        _scan_for_bad_line(text, fname, header)
    values = values.reshape(nrows, ncol)
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise CampaignFormatError(
            f"{fname}: line {row + 2}, column {col + 1} ('{header[col]}'): "
            f"expected a finite number, found {values[row, col]}"
        )
    return {h: values[:, j] for j, h in enumerate(header)}


def _check_increasing(t, fname):
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        raise CampaignFormatError(
            f"{fname}: line {i + 3}, column 1 ('t'): time must strictly increase, "
            f"found {t[i + 1]!r} after {t[i]!r}"
        )


def _warn_saturation(accel, fname, names, run_length):
    """Warn about runs of identical samples at a column's extreme value.

    A run is reported when it is at least ``run_length`` samples long, sits
    at the column's maximum or minimum, has samples on both sides, and both
    neighbouring samples are more than ten typical (median non-zero) sample
    steps away from it: a flat top reached and left steeply, as an A/D or
    amplifier clip looks, rather than the quantized dither of a still sensor
    or a rest at the start or end of a record.
    """
    for k, name in enumerate(names):
        x = accel[:, k]
        steps = np.abs(np.diff(x))
        nz = steps[steps > 0]
        if nz.size == 0:
            continue
        typical = float(np.median(nz))
        for extreme in (x.max(), x.min()):
            at = x == extreme
            if at.sum() < run_length:
                continue
            edges = np.diff(np.concatenate(([0], at.astype(np.int8), [0])))
            starts = np.flatnonzero(edges == 1)
            stops = np.flatnonzero(edges == -1)
            for s, e in zip(starts, stops):
                if e - s < run_length or s == 0 or e == x.size:
                    continue
                if min(abs(x[s - 1] - extreme), abs(x[e] - extreme)) > 10.0 * typical:
                    warnings.warn(
                        f"{fname}: lines {s + 2}-{e + 1}, column '{name}': {e - s} identical "
                        f"samples at the column's extreme {float(extreme)!r} m/s^2; the accelerometer "
                        f"may be saturated or clipped there",
                        CampaignWarning,
                        stacklevel=3,
                    )
                    break


def _static_change(t, accel, chunk_s=0.5):
    """Largest distance (m/s^2) between per-chunk medians of a static test."""
    span = t[-1] - t[0]
    nchunk = max(1, int(span / chunk_s))
    edges = np.searchsorted(t, t[0] + np.arange(nchunk + 1) * (span / nchunk))
    meds = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b > a:
            meds.append(np.median(accel[a:b], axis=0))
    meds = np.array(meds)
    if len(meds) < 2:
        return 0.0
    centre = np.median(meds, axis=0)
    return float(2.0 * np.max(np.linalg.norm(meds - centre, axis=1)))


def _running_median(values, t, window_s):
    """Running median of ``values`` over ``window_s`` seconds of samples at
    the times ``t`` (s)."""
    from scipy.ndimage import median_filter

    step = float(np.median(np.diff(t))) if len(t) > 1 else window_s
    size = max(1, int(round(window_s / step)) | 1)
    return median_filter(values, size=size, mode="nearest")


def read_test(
    folder,
    name,
    joint,
    kind,
    robot,
    *,
    max_other_joint_motion_counts=MAX_OTHER_JOINT_MOTION_COUNTS,
    min_test_joint_motion_counts=MIN_TEST_JOINT_MOTION_COUNTS,
    min_static_change_m_s2=MIN_STATIC_CHANGE_M_S2,
    saturation_run_length=SATURATION_RUN_LENGTH,
):
    """Read and check one test's two CSV files.

    Parameters
    ----------
    folder : str
        Campaign folder.
    name : str
        File stem (``<name>.accel.csv``, ``<name>.joints.csv``).
    joint : int
        1-based joint under test.
    kind : str
        ``"static"`` or ``"dynamic"``.
    robot : RobotInfo
    max_other_joint_motion_counts : int
        Largest lasting excursion (counts) allowed on joints other than
        ``joint``, after a running median over ``HELD_JOINT_MEDIAN_S``; raw
        excursions may be ``HELD_JOINT_RAW_FACTOR`` times larger (ringing).
    min_test_joint_motion_counts : int
        The joint under test must span more than this many counts.
    min_static_change_m_s2 : float
        In a static test the specific force (m/s^2) must change by more than
        this, or the joint's axis is reported as invisible to gravity. Set to
        0 to disable.
    saturation_run_length : int
        Length of identical-extreme runs reported as clipping (warning).

    Returns
    -------
    TestRecord
    """
    n = robot.joints
    afile = f"{name}.accel.csv"
    jfile = f"{name}.joints.csv"
    acc = read_csv_table(os.path.join(folder, afile), ["t", "ax", "ay", "az"], ["temperature"])
    qnames = [f"q{i}" for i in range(1, n + 1)]
    jt = read_csv_table(os.path.join(folder, jfile), ["t"] + qnames)
    _check_increasing(acc["t"], afile)
    _check_increasing(jt["t"], jfile)
    q = np.column_stack([jt[c] for c in qnames])
    frac = q != np.round(q)
    if frac.any():
        row, col = np.argwhere(frac)[0]
        raise CampaignFormatError(
            f"{jfile}: line {row + 2}, column {col + 2} ('{qnames[col]}'): "
            f"expected an integer count, found {q[row, col]!r}"
        )
    counts = q.astype(np.int64)
    for i in range(n):
        dev = np.abs(counts[:, i] - counts[0, i])
        if i == joint - 1:
            if dev.max() <= min_test_joint_motion_counts:
                raise CampaignFormatError(
                    f"{jfile}: column {i + 2} ('{qnames[i]}'): joint {joint} is under test but "
                    f"never moved (its readings span {int(counts[:, i].max() - counts[:, i].min())} "
                    f"counts, expected more than {min_test_joint_motion_counts})"
                )
        else:
            lasting = np.abs(
                _running_median(counts[:, i], jt["t"], HELD_JOINT_MEDIAN_S) - counts[0, i]
            )
            worst = None
            if lasting.max() > max_other_joint_motion_counts:
                worst = int(np.argmax(lasting > max_other_joint_motion_counts)), "lasting "
            elif dev.max() > HELD_JOINT_RAW_FACTOR * max_other_joint_motion_counts:
                worst = (
                    int(np.argmax(dev > HELD_JOINT_RAW_FACTOR * max_other_joint_motion_counts)),
                    "",
                )
            if worst is not None:
                row, what = worst
                raise CampaignFormatError(
                    f"{jfile}: line {row + 2}, column {i + 2} ('{qnames[i]}'): joint {i + 1} must stay "
                    f"still while joint {joint} is tested, but it moved {int(dev[row])} counts from its "
                    f"first reading ({what}motion allowed: {max_other_joint_motion_counts} counts after a "
                    f"{HELD_JOINT_MEDIAN_S} s running median; a larger tolerance can be given as "
                    f"max_other_joint_motion_counts)"
                )
    accel = np.column_stack([acc["ax"], acc["ay"], acc["az"]])
    _warn_saturation(accel, afile, ["ax", "ay", "az"], saturation_run_length)
    if kind == "static" and min_static_change_m_s2 > 0:
        change = _static_change(acc["t"], accel)
        if change < min_static_change_m_s2:
            raise CampaignFormatError(
                f"{afile}: columns 'ax','ay','az': in this static test of joint {joint} the specific "
                f"force changes by only {change:.3g} m/s^2 (expected more than "
                f"{min_static_change_m_s2} m/s^2): gravity cannot see joint {joint}'s axis, "
                f"which is near vertical; its direction cannot be identified from this test"
            )
    return TestRecord(
        name=name,
        joint=joint,
        kind=kind,
        t_accel=acc["t"],
        accel=accel,
        temperature=acc.get("temperature"),
        t_joints=jt["t"],
        counts=counts,
    )


def _read_truth(folder):
    path = os.path.join(folder, "truth.yaml")
    if not os.path.exists(path):
        return None
    doc, node = _load_yaml(path)
    fname = "truth.yaml"
    fmt = _require(doc, "format", fname, "", node)
    if fmt != TRUTH_FORMAT:
        raise _key_error(
            fname, node, "format", f"unknown format {fmt!r}, expected '{TRUTH_FORMAT}'"
        )
    jl = _require(doc, "joints", fname, "", node)
    jnode = _child_node(node, "joints")
    if not isinstance(jl, list):
        raise _key_error(fname, node, "joints", "'joints' must be a list")
    joints = []
    for k, entry in enumerate(jl):
        enode = jnode.value[k] if isinstance(jnode, yaml.SequenceNode) else None
        j = _require(entry, "joint", fname, f"joints[{k}].", enode)
        vals = {}
        for key in ("axis_direction", "axis_point"):
            v = _require(entry, key, fname, f"joints[{k}].", enode)
            if not isinstance(v, list) or len(v) != 3:
                raise _key_error(
                    fname, enode, key, f"'joints[{k}].{key}' must be a list of 3 numbers"
                )
            vals[key] = np.array([float(x) for x in v])
        joints.append(TruthJoint(joint=int(j), **vals))
    d = doc.get("percussion_offset_m")
    return Truth(joints=joints, percussion_offset_m=None if d is None else float(d), raw=doc)


def read_campaign(folder, *, read_truth=True, **test_checks):
    """Read a campaign folder of format ``triadcal-campaign/1``.

    Parameters
    ----------
    folder : str
        The campaign folder.
    read_truth : bool
        Read ``truth.yaml`` when present.
    **test_checks
        Thresholds forwarded to :func:`read_test`
        (``max_other_joint_motion_counts``, ``min_test_joint_motion_counts``,
        ``min_static_change_m_s2``, ``saturation_run_length``).

    Returns
    -------
    Campaign
        Times in s, specific force in m/s^2 in S, counts as int64.

    Raises
    ------
    CampaignFormatError
        On any departure from the format; the message names file, line and/or
        column and what was expected.
    """
    fname = "campaign.yaml"
    doc, node = _load_yaml(os.path.join(folder, fname))
    fmt = _require(doc, "format", fname, "", node)
    if fmt != FORMAT:
        raise _key_error(fname, node, "format", f"unknown format {fmt!r}, expected '{FORMAT}'")

    rob = _require(doc, "robot", fname, "", node)
    rnode = _child_node(node, "robot")
    n = _require(rob, "joints", fname, "robot.", rnode)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise _key_error(
            fname, rnode, "joints", f"'robot.joints' must be a positive integer, got {n!r}"
        )
    cpr = _int_list(
        _require(rob, "counts_per_revolution", fname, "robot.", rnode),
        n,
        fname,
        rnode,
        "counts_per_revolution",
        "robot.counts_per_revolution",
    )
    if np.any(cpr <= 0):
        raise _key_error(
            fname, rnode, "counts_per_revolution", "'robot.counts_per_revolution' must be positive"
        )
    ref = _int_list(
        _require(rob, "reference_counts", fname, "robot.", rnode),
        n,
        fname,
        rnode,
        "reference_counts",
        "robot.reference_counts",
    )
    robot = RobotInfo(
        name=str(rob.get("name", "")), joints=n, counts_per_revolution=cpr, reference_counts=ref
    )

    sen = _require(doc, "sensor", fname, "", node)
    snode = _child_node(node, "sensor")
    sensor = SensorInfo(
        name=str(sen.get("name", "")),
        percussion_offset_m=_float(
            _require(sen, "percussion_offset_m", fname, "sensor.", snode),
            fname,
            snode,
            "percussion_offset_m",
            "sensor.percussion_offset_m",
        ),
        percussion_offset_std_m=_float(
            _require(sen, "percussion_offset_std_m", fname, "sensor.", snode),
            fname,
            snode,
            "percussion_offset_std_m",
            "sensor.percussion_offset_std_m",
        ),
        local_gravity_m_s2=_float(
            _require(sen, "local_gravity_m_s2", fname, "sensor.", snode),
            fname,
            snode,
            "local_gravity_m_s2",
            "sensor.local_gravity_m_s2",
            positive=True,
        ),
    )

    tl = _require(doc, "tests", fname, "", node)
    tnode = _child_node(node, "tests")
    if not isinstance(tl, list) or not tl:
        raise _key_error(fname, node, "tests", "'tests' must be a non-empty list")
    tests = []
    for k, entry in enumerate(tl):
        enode = tnode.value[k] if isinstance(tnode, yaml.SequenceNode) else None
        name = _require(entry, "name", fname, f"tests[{k}].", enode)
        joint = _require(entry, "joint", fname, f"tests[{k}].", enode)
        kind = _require(entry, "kind", fname, f"tests[{k}].", enode)
        if isinstance(joint, bool) or not isinstance(joint, int) or not 1 <= joint <= n:
            raise _key_error(
                fname,
                enode,
                "joint",
                f"'tests[{k}].joint' must be an integer in 1..{n}, got {joint!r}",
            )
        if kind not in ("static", "dynamic"):
            raise _key_error(
                fname,
                enode,
                "kind",
                f"'tests[{k}].kind' must be 'static' or 'dynamic', got {kind!r}",
            )
        tests.append(read_test(folder, str(name), joint, kind, robot, **test_checks))

    truth = _read_truth(folder) if read_truth else None
    return Campaign(path=str(folder), robot=robot, sensor=sensor, tests=tests, truth=truth, raw=doc)


def write_campaign(folder, robot, sensor, tests, truth=None, extra=None):
    """Write a campaign folder of format ``triadcal-campaign/1``.

    Intended for synthetic data and for converting a real acquisition; the
    simulator has its own writer.

    Parameters
    ----------
    folder : str
        Created if missing.
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestRecord
        Times in s, specific force in m/s^2 in S, counts int.
    truth : Truth, optional
        Written as ``truth.yaml``.
    extra : dict, optional
        Extra top-level keys for ``campaign.yaml``.
    """
    os.makedirs(folder, exist_ok=True)
    doc = {
        "format": FORMAT,
        "robot": {
            "name": robot.name,
            "joints": int(robot.joints),
            "counts_per_revolution": [int(c) for c in robot.counts_per_revolution],
            "reference_counts": [int(c) for c in robot.reference_counts],
        },
        "sensor": {
            "name": sensor.name,
            "percussion_offset_m": float(sensor.percussion_offset_m),
            "percussion_offset_std_m": float(sensor.percussion_offset_std_m),
            "local_gravity_m_s2": float(sensor.local_gravity_m_s2),
        },
        "tests": [{"name": r.name, "joint": int(r.joint), "kind": r.kind} for r in tests],
    }
    if extra:
        doc.update(extra)
    with open(os.path.join(folder, "campaign.yaml"), "w", encoding="utf-8") as f:
        yaml.safe_dump(doc, f, sort_keys=False)
    for r in tests:
        cols = [r.t_accel, r.accel[:, 0], r.accel[:, 1], r.accel[:, 2]]
        header = "t,ax,ay,az"
        if r.temperature is not None:
            cols.append(r.temperature)
            header += ",temperature"
        np.savetxt(
            os.path.join(folder, f"{r.name}.accel.csv"),
            np.column_stack(cols),
            delimiter=",",
            header=header,
            comments="",
            fmt="%.17g",
        )
        n = r.counts.shape[1]
        table = np.column_stack([r.t_joints, r.counts.astype(np.float64)])
        np.savetxt(
            os.path.join(folder, f"{r.name}.joints.csv"),
            table,
            delimiter=",",
            header="t," + ",".join(f"q{i}" for i in range(1, n + 1)),
            comments="",
            fmt=["%.17g"] + ["%d"] * n,
        )
    if truth is not None:
        tdoc = {
            "format": TRUTH_FORMAT,
            "joints": [
                {
                    "joint": int(tj.joint),
                    "axis_direction": [float(x) for x in tj.axis_direction],
                    "axis_point": [float(x) for x in tj.axis_point],
                }
                for tj in truth.joints
            ],
        }
        if truth.percussion_offset_m is not None:
            tdoc["percussion_offset_m"] = float(truth.percussion_offset_m)
        with open(os.path.join(folder, "truth.yaml"), "w", encoding="utf-8") as f:
            yaml.safe_dump(tdoc, f, sort_keys=False)
