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

import os
import shutil
import warnings
from dataclasses import dataclass

import numpy as np

from formats import yaml_lines as yl
from formats.atomic import (
    check_output_folder,
    install_folder,
    temporary_folder_beside,
    write_text_atomic,
)
from formats.truth import TRUTH_FILE, Truth, TruthFormatError, write_truth
from formats.truth import read_truth as read_truth_file

FORMAT = "triadcal-campaign/1"
CAMPAIGN_FILE = "campaign.yaml"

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
    text = yl.read_text(path, CampaignFormatError)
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


@dataclass
class TestEntry:
    """One entry of ``campaign.yaml``'s ``tests`` list.

    Attributes
    ----------
    name : str
        File stem of the test's two files.
    joint : int
        1-based joint under test.
    kind : str
        ``"static"`` or ``"dynamic"``.
    """

    __test__ = False  # not a pytest test class

    name: str
    joint: int
    kind: str


@dataclass
class CampaignHeader:
    """``campaign.yaml`` read and checked, without the tests' data files.

    Attributes
    ----------
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestEntry
    raw : dict
        The whole document (extra keys are kept).
    """

    robot: RobotInfo
    sensor: SensorInfo
    tests: list
    raw: dict


def read_campaign_header(folder) -> CampaignHeader:
    """Read and check ``campaign.yaml`` of the campaign folder ``folder``.

    Raises
    ------
    CampaignFormatError
        Missing file or key, a value of the wrong type or out of range; the
        message names the file, the line and the key.
    """
    err = CampaignFormatError
    fname = CAMPAIGN_FILE
    doc, node = yl.load_yaml(os.path.join(folder, fname), err)
    fmt = yl.require(doc, "format", fname, "", node, err)
    if fmt != FORMAT:
        raise yl.key_error(
            fname, node, "format", f"unknown format {fmt!r}, expected '{FORMAT}'", err
        )

    rob = yl.require(doc, "robot", fname, "", node, err)
    rnode = yl.child_node(node, "robot")
    n = yl.require(rob, "joints", fname, "robot.", rnode, err)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise yl.key_error(
            fname, rnode, "joints", f"'robot.joints' must be a positive integer, got {n!r}", err
        )
    cpr, ref = (
        yl.int_list(
            yl.require(rob, key, fname, "robot.", rnode, err),
            n,
            fname,
            rnode,
            key,
            f"robot.{key}",
            err,
        )
        for key in ("counts_per_revolution", "reference_counts")
    )
    if np.any(cpr <= 0):
        raise yl.key_error(
            fname,
            rnode,
            "counts_per_revolution",
            "'robot.counts_per_revolution' must be positive",
            err,
        )
    robot = RobotInfo(
        name=str(rob.get("name", "")), joints=n, counts_per_revolution=cpr, reference_counts=ref
    )

    sen = yl.require(doc, "sensor", fname, "", node, err)
    snode = yl.child_node(node, "sensor")

    def sensor_float(key, positive=False):
        value = yl.require(sen, key, fname, "sensor.", snode, err)
        return yl.finite_float(value, fname, snode, key, f"sensor.{key}", err, positive=positive)

    sensor = SensorInfo(
        name=str(sen.get("name", "")),
        percussion_offset_m=sensor_float("percussion_offset_m"),
        percussion_offset_std_m=sensor_float("percussion_offset_std_m"),
        local_gravity_m_s2=sensor_float("local_gravity_m_s2", positive=True),
    )

    tl = yl.require(doc, "tests", fname, "", node, err)
    tnode = yl.child_node(node, "tests")
    if not isinstance(tl, list) or not tl:
        raise yl.key_error(fname, node, "tests", "'tests' must be a non-empty list", err)
    tests = []
    for k, entry in enumerate(tl):
        enode = yl.item_node(tnode, k)
        name = yl.require(entry, "name", fname, f"tests[{k}].", enode, err)
        joint = yl.require(entry, "joint", fname, f"tests[{k}].", enode, err)
        kind = yl.require(entry, "kind", fname, f"tests[{k}].", enode, err)
        if isinstance(joint, bool) or not isinstance(joint, int) or not 1 <= joint <= n:
            raise yl.key_error(
                fname,
                enode,
                "joint",
                f"'tests[{k}].joint' must be an integer in 1..{n}, got {joint!r}",
                err,
            )
        if kind not in ("static", "dynamic"):
            raise yl.key_error(
                fname,
                enode,
                "kind",
                f"'tests[{k}].kind' must be 'static' or 'dynamic', got {kind!r}",
                err,
            )
        tests.append(TestEntry(str(name), joint, kind))
    return CampaignHeader(robot=robot, sensor=sensor, tests=tests, raw=doc)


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
        On any departure from the format (``truth.yaml`` included); the
        message names file, line and/or column and what was expected.
    """
    header = read_campaign_header(folder)
    tests = [
        read_test(folder, e.name, e.joint, e.kind, header.robot, **test_checks)
        for e in header.tests
    ]
    truth = None
    truth_path = os.path.join(folder, TRUTH_FILE)
    if read_truth and os.path.exists(truth_path):
        try:
            truth = read_truth_file(truth_path)
        except TruthFormatError as exc:
            raise CampaignFormatError(str(exc)) from None
    return Campaign(
        path=str(folder),
        robot=header.robot,
        sensor=header.sensor,
        tests=tests,
        truth=truth,
        raw=header.raw,
    )


# --------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class CsvPrecision:
    """Decimals written per column of the CSV files.

    Attributes
    ----------
    time_decimals : int or None
        Decimals of the time columns (s).
    accel_decimals : int or None
        Decimals of the specific force (m/s^2).
    temperature_decimals : int or None
        Decimals of the temperature (deg C).

    None writes 17 significant digits: every float64 reads back bit for bit.
    """

    time_decimals: int | None
    accel_decimals: int | None
    temperature_decimals: int | None


#: What the simulator writes (the default): times to 1 ms, the resolution of
#: its sample stamps (1 kHz encoders, 500 Hz triad); specific force to
#: 1 um/s^2, far below a 16-bit A/D step over +-50 m/s^2 (1.5 mm/s^2);
#: temperature to 0.1 mdeg C.
SIMULATOR_PRECISION = CsvPrecision(time_decimals=3, accel_decimals=6, temperature_decimals=4)
#: Every value read back exactly (synthetic campaigns with sub-millisecond
#: stamps, conversions of other logs).
EXACT_PRECISION = CsvPrecision(time_decimals=None, accel_decimals=None, temperature_decimals=None)


def _column_format(decimals) -> str:
    """printf format of a column: fixed ``decimals``, or 17 significant
    digits (every float64 read back exactly) when ``decimals`` is None."""
    return "%.17g" if decimals is None else f"%.{int(decimals)}f"


def accel_csv_text(t, accel, temperature=None, *, precision=SIMULATOR_PRECISION) -> str:
    """CSV text of a triad log.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s): the instant each sample describes.
    accel : array_like, shape (N, 3)
        Specific force (m/s^2) along the axes of S.
    temperature : array_like, shape (N,), optional
        Triad temperature (deg C); adds the ``temperature`` column.
    precision : CsvPrecision
        Decimals per column.
    """
    t = np.asarray(t, dtype=float)
    accel = np.asarray(accel, dtype=float)
    ft = _column_format(precision.time_decimals)
    fa = _column_format(precision.accel_decimals)
    if temperature is None:
        header, fmt = "t,ax,ay,az\n", f"{ft},{fa},{fa},{fa}\n"
        rows = np.column_stack([t, accel])
    else:
        fc = _column_format(precision.temperature_decimals)
        header, fmt = "t,ax,ay,az,temperature\n", f"{ft},{fa},{fa},{fa},{fc}\n"
        rows = np.column_stack([t, accel, np.asarray(temperature, dtype=float)])
    return header + "".join([fmt % tuple(r) for r in rows.tolist()])


def joints_csv_text(t, counts, *, precision=SIMULATOR_PRECISION) -> str:
    """CSV text of a joint-sensor log: t (s), then q1..qn as integer counts.

    Parameters
    ----------
    t : array_like, shape (M,)
        Sample times (s): the instant each reading describes.
    counts : array_like of int, shape (M, n)
        Encoder readings (counts) of all joints.
    precision : CsvPrecision
        Its ``time_decimals`` are used.
    """
    counts = np.asarray(counts)
    if not np.issubdtype(counts.dtype, np.integer):
        raise TypeError("joint counts must be integers")
    n = counts.shape[1]
    header = "t," + ",".join(f"q{i}" for i in range(1, n + 1)) + "\n"
    fmt = _column_format(precision.time_decimals) + ",%d" * n + "\n"
    return header + "".join(
        [fmt % (a, *r) for a, r in zip(np.asarray(t, float).tolist(), counts.tolist())]
    )


def write_test_files(folder, record, *, precision=SIMULATOR_PRECISION) -> None:
    """Write ``<name>.accel.csv`` and ``<name>.joints.csv`` of one test into
    ``folder``, each atomically (temporary file, then rename).

    Parameters
    ----------
    folder : str
        An existing folder.
    record : TestRecord
        Its ``name``, times (s), specific force (m/s^2, S), temperature
        (deg C or None) and integer counts are written.
    precision : CsvPrecision
        Decimals per column; the default is the simulator's.
    """
    write_text_atomic(
        os.path.join(folder, f"{record.name}.accel.csv"),
        accel_csv_text(
            record.t_accel,
            record.accel,
            record.temperature,
            precision=precision,
        ),
    )
    write_text_atomic(
        os.path.join(folder, f"{record.name}.joints.csv"),
        joints_csv_text(record.t_joints, record.counts, precision=precision),
    )


def campaign_to_dict(robot, sensor, tests, extra=None) -> dict:
    """The ``campaign.yaml`` document (YAML-ready).

    Parameters
    ----------
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestRecord or TestEntry
        Their ``name``, ``joint`` and ``kind``, in order.
    extra : dict, optional
        Extra top-level keys (kept by the reader in ``Campaign.raw``).
    """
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
    return doc


def write_campaign_yaml(folder, robot, sensor, tests, extra=None) -> None:
    """Write ``campaign.yaml`` into ``folder`` atomically; arguments as
    :func:`campaign_to_dict`. Write it after the tests' files: a folder
    without it is no campaign."""
    write_text_atomic(
        os.path.join(folder, CAMPAIGN_FILE),
        yl.dump_yaml(campaign_to_dict(robot, sensor, tests, extra)),
    )


def write_campaign(
    folder,
    robot,
    sensor,
    tests,
    truth=None,
    extra=None,
    *,
    force=False,
    precision=SIMULATOR_PRECISION,
):
    """Write a whole campaign folder of format ``triadcal-campaign/1``.

    The folder is built under a temporary name beside ``folder`` and renamed
    when complete, so an interrupted write leaves no half-written campaign.

    Parameters
    ----------
    folder : str
        The campaign folder; refused if it exists and is not empty, unless
        ``force`` (it is then replaced).
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestRecord
        Times in s, specific force in m/s^2 in S, counts int.
    truth : Truth, optional
        Written as ``truth.yaml``.
    extra : dict, optional
        Extra top-level keys for ``campaign.yaml``.
    force : bool
        Replace a non-empty ``folder``.
    precision : CsvPrecision
        Decimals per column. The default, ``SIMULATOR_PRECISION``, is what the
        simulator writes (times to 1 ms); ``EXACT_PRECISION`` writes 17
        significant digits, for stamps that need sub-millisecond resolution
        or values that must read back bit for bit.

    Raises
    ------
    OutputExistsError
        ``folder`` is a file, or a non-empty folder without ``force``.
    """
    check_output_folder(folder, force)
    tmp = temporary_folder_beside(folder)
    try:
        for r in tests:
            write_test_files(tmp, r, precision=precision)
        if truth is not None:
            write_truth(os.path.join(tmp, TRUTH_FILE), truth)
        write_campaign_yaml(tmp, robot, sensor, tests, extra)
        install_folder(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
