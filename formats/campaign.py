"""Reader, writer and constants of a campaign folder (format ``triadcal-campaign/1``).

Documented in ``docs/formats/campaign.md``. The one path by which simulated
and real data enter the identification: ``campaign.yaml``, then for every
test ``<test>.accel.csv`` and ``<test>.joints.csv`` (or ``.parquet`` files
with the same columns), and an optional ``truth.yaml`` (``triadcal.formats.truth``).
The campaign in memory is ``triadcal.formats.campaign_data``'s; tables are read
by ``triadcal.formats.campaign_table`` and written as CSV text by
``triadcal.formats.campaign_csv``; the data checks and their thresholds are in
``triadcal.formats.campaign_checks``; the error and the warning in
``triadcal.formats.campaign_errors``.

Units and frames
----------------
Times in s; specific force in m/s^2 along the axes of the sensor frame S;
joint readings in integer encoder counts from each joint's zero; joints are
numbered 1..n from the base. Truth lines are in S0, the sensor frame at the
reference configuration q_ref.

Every malformed input, and data that would give a wrong answer (readings in
the wrong unit, absurd values, a gap in a dynamic test's motion), raises
:class:`CampaignFormatError` whose message names the file, the line (1-based,
the header is line 1) and the column where known, and what was expected.
Suspicious but usable data (samples that look clipped, gaps that only remove
still windows) raise a :class:`CampaignWarning`.

Writing is atomic: files through a temporary name and a rename, a whole
campaign folder built under a temporary name beside its destination.
"""

from __future__ import annotations

import os
import shutil
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from triadcal.formats import campaign_checks as checks
from triadcal.formats import yaml_lines as yl
from triadcal.formats.atomic import (
    check_output_folder,
    install_folder,
    temporary_folder_beside,
    write_text_atomic,
)
from triadcal.formats.campaign_csv import SIMULATOR_PRECISION, accel_csv_text, joints_csv_text
from triadcal.formats.campaign_data import (
    Campaign,
    CampaignHeader,
    RobotInfo,
    SensorInfo,
    TestEntry,
    TestRecord,
)
from triadcal.formats.campaign_errors import CampaignFormatError, CampaignWarning
from triadcal.formats.campaign_table import read_table
from triadcal.formats.stream_clock import recover_clock
from triadcal.formats.truth import TRUTH_FILE, TruthFormatError, write_truth
from triadcal.formats.truth import read_truth as read_truth_file

FORMAT = "triadcal-campaign/1"
CAMPAIGN_FILE = "campaign.yaml"
#: Columns of ``<test>.accel.csv``: time (s), specific force (m/s^2, S) ...
ACCEL_COLUMNS = ("t", "ax", "ay", "az")
#: ... and the triad's temperature (deg C), optional.
ACCEL_OPTIONAL_COLUMNS = ("temperature",)
#: The specific force's columns, in the order of ``TestRecord.accel``.
AXES = ("ax", "ay", "az")
#: Tests read at once by :func:`read_campaign` (at most the cores), each file
#: parsed by pyarrow in one thread: on few cores one thread a test costs less
#: CPU than pyarrow's own threads inside each file.
READ_THREADS = 4

#: The thresholds read_test and read_campaign accept, with their defaults.
CHECK_DEFAULTS = {
    "max_other_joint_motion_counts": checks.MAX_OTHER_JOINT_MOTION_COUNTS,
    "min_test_joint_motion_counts": checks.MIN_TEST_JOINT_MOTION_COUNTS,
    "min_static_change_m_s2": checks.MIN_STATIC_CHANGE_M_S2,
    "saturation_run_length": checks.SATURATION_RUN_LENGTH,
    "check_gravity": True,
}


def _check_options(options):
    unknown = sorted(set(options) - set(CHECK_DEFAULTS))
    if unknown:
        raise TypeError(
            f"unknown campaign check option(s) {unknown}; known: {list(CHECK_DEFAULTS)}"
        )
    return {**CHECK_DEFAULTS, **options}


def _joint_names(robot):
    return [f"q{i}" for i in range(1, robot.joints + 1)]


def _read_accel(folder, name, threads=True):
    """The Table of ``<name>.accel.csv`` (or ``.parquet``)."""
    return read_table(
        folder,
        f"{name}.accel",
        ACCEL_COLUMNS,
        ACCEL_OPTIONAL_COLUMNS,
        vector_columns=AXES,
        threads=threads,
    )


def _read_joints(folder, name, robot, threads=True):
    """The Table of ``<name>.joints.csv`` (or ``.parquet``), counts as int64."""
    qnames = _joint_names(robot)
    return read_table(
        folder, f"{name}.joints", ["t"] + qnames, integer_columns=qnames, threads=threads
    )


def _read_test(folder, name, joint, kind, robot, sensor, options):
    """:func:`read_test` without issuing warnings.

    Returns
    -------
    (TestRecord, list of str)
        The record and the warning messages (clipped samples, usable gaps).
    """
    opt = _check_options(options)
    acc = _read_accel(folder, name)
    jt = _read_joints(folder, name, robot)
    return _check_test(acc, jt, TestEntry(name, joint, kind), robot, sensor, opt)


def _check_test(acc, jt, entry, robot, sensor, opt):
    """Check one test's two Tables (refusals raise) and make its record.

    Returns
    -------
    (TestRecord, list of str)
        The record and the warning messages (clipped samples, usable gaps).
    """
    name, joint, kind = entry.name, entry.joint, entry.kind
    qnames = _joint_names(robot)
    checks.check_times(acc)
    checks.check_times(jt)
    limit, what = checks.finite_limit(None if sensor is None else sensor.range_m_s2)
    checks.check_values(acc, AXES, limit, what)
    if "temperature" in acc.columns:
        checks.check_values(
            acc,
            ["temperature"],
            checks.MAX_ABS_VALUE,
            f"beyond +-{checks.MAX_ABS_VALUE:g} deg C, no plausible temperature",
        )
    checks.check_counts(jt, qnames, robot.counts_per_revolution)
    counts = jt.integer_matrix(qnames)
    checks.check_joint_motion(
        jt,
        counts,
        qnames,
        joint,
        max_other_joint_motion_counts=opt["max_other_joint_motion_counts"],
        min_test_joint_motion_counts=opt["min_test_joint_motion_counts"],
    )
    # Each stream's instants from its stamps: a fixed-rate clock's, so that
    # nothing is differentiated over a stamp's jitter (stream_clock).
    accel_clock, joints_clock = recover_clock(acc.columns["t"]), recover_clock(jt.columns["t"])
    t_accel = accel_clock.instants(acc.columns["t"])
    t_joints = joints_clock.instants(jt.columns["t"])
    accel = acc.vector_matrix(AXES)  # the table's own (N, 3) matrix: no copy
    c = counts[:, joint - 1]
    if sensor is not None and opt["check_gravity"]:
        rest = checks.rest_samples(t_accel, t_joints, c)
        checks.check_gravity(acc, accel, rest, sensor.local_gravity_m_s2, kind, joint)
    gaps = checks.find_gaps(acc) + checks.find_gaps(jt)
    notes = checks.check_gaps(
        gaps,
        kind,
        joint,
        t_joints,
        c,
        int(robot.reference_counts[joint - 1]),
        int(robot.counts_per_revolution[joint - 1]),
    )
    notes += checks.saturation_notes(acc, AXES, opt["saturation_run_length"])
    if kind == "static":
        checks.check_static_change(acc, accel, joint, opt["min_static_change_m_s2"])
    record = TestRecord(
        name=name,
        joint=joint,
        kind=kind,
        t_accel=t_accel,
        accel=accel,
        temperature=acc.columns.get("temperature"),
        t_joints=t_joints,
        counts=counts,
        gaps=gaps,
        accel_clock=accel_clock,
        joints_clock=joints_clock,
    )
    return record, notes


def read_test(folder, name, joint, kind, robot, sensor=None, **checks_options):
    """Read and check one test's two data files.

    Parameters
    ----------
    folder : str
        Campaign folder.
    name : str
        File stem: ``<name>.accel.csv`` and ``<name>.joints.csv`` (or
        ``.parquet`` files with the same columns).
    joint : int
        1-based joint under test.
    kind : str
        ``"static"`` or ``"dynamic"``.
    robot : RobotInfo
    sensor : SensorInfo, optional
        For the gravity (units) check and the A/D range; without it those
        two checks are skipped.
    **checks_options
        Thresholds of the checks (defaults and reasons in
        ``triadcal.formats.campaign_checks``): ``max_other_joint_motion_counts`` (largest
        lasting excursion of a held joint after a running median over
        HELD_JOINT_MEDIAN_S; raw excursions may be HELD_JOINT_RAW_FACTOR times
        larger), ``min_test_joint_motion_counts`` (the joint under test must
        span more), ``min_static_change_m_s2`` (0 disables the near-vertical
        axis check), ``saturation_run_length`` (identical-extreme runs
        reported as clipping) and ``check_gravity`` (False skips the units
        check).

    Returns
    -------
    TestRecord

    Raises
    ------
    CampaignFormatError
        See ``docs/formats/campaign.md``; the message names file, line, column.

    Warns
    -----
    CampaignWarning
        Clipped samples; gaps in time that leave the test usable.
    """
    record, notes = _read_test(folder, name, joint, kind, robot, sensor, checks_options)
    for note in notes:
        warnings.warn(note, CampaignWarning, stacklevel=2)
    return record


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

    def sensor_length(key):
        value = sensor_float(key)
        if value < 0:
            raise yl.key_error(
                fname, snode, key, f"'sensor.{key}' must be >= 0 (m), got {value!r}", err
            )
        return value

    sensor = SensorInfo(
        name=str(sen.get("name", "")),
        percussion_offset_m=sensor_length("percussion_offset_m"),
        percussion_offset_std_m=sensor_length("percussion_offset_std_m"),
        local_gravity_m_s2=sensor_float("local_gravity_m_s2", positive=True),
        range_m_s2=sensor_float("range_m_s2", positive=True) if "range_m_s2" in sen else None,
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


def _data_file_size(folder, stem):
    """Bytes of ``<stem>.csv`` or ``<stem>.parquet`` (0 if neither exists)."""
    for ext in (".parquet", ".csv"):
        path = os.path.join(folder, stem + ext)
        if os.path.isfile(path):
            return os.path.getsize(path)
    return 0


def _read_tests(folder, header, opt):
    """(TestRecord, warning messages) of every test of ``header``, in order.

    The data files are parsed in parallel threads (pyarrow and numpy release
    the GIL), the largest first so that the threads finish together, each
    file by one pyarrow thread; each test is checked once both its files are
    read. The first refusal in file order is raised (within a test, the
    triad's file before the joints' file, as :func:`read_test` reads them).
    """
    robot, sensor = header.robot, header.sensor
    workers = max(1, min(READ_THREADS, os.cpu_count() or 1, 2 * len(header.tests)))
    if workers == 1:
        return [
            _check_test(
                _read_accel(folder, e.name),
                _read_joints(folder, e.name, robot),
                e,
                robot,
                sensor,
                opt,
            )
            for e in header.tests
        ]
    jobs = [(e.name, "accel") for e in header.tests] + [(e.name, "joints") for e in header.tests]
    jobs = list(dict.fromkeys(jobs))  # a test named twice is read once
    jobs.sort(key=lambda job: -_data_file_size(folder, f"{job[0]}.{job[1]}"))

    def read(job):
        if job[1] == "accel":
            return _read_accel(folder, job[0], threads=False)
        return _read_joints(folder, job[0], robot, threads=False)

    def check(entry, tables):
        acc = tables[(entry.name, "accel")].result()
        jt = tables[(entry.name, "joints")].result()
        return _check_test(acc, jt, entry, robot, sensor, opt)

    with ThreadPoolExecutor(max_workers=workers) as pool:
        # Every read is queued before any check: a check waits only on reads
        # already running in other threads.
        tables = {job: pool.submit(read, job) for job in jobs}
        checked = [pool.submit(check, e, tables) for e in header.tests]
        return [f.result() for f in checked]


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
    opt = _check_options(test_checks)
    header = read_campaign_header(folder)
    results = _read_tests(folder, header, opt)
    tests = []
    for record, notes in results:
        for note in notes:
            warnings.warn(note, CampaignWarning, stacklevel=2)
        tests.append(record)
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
    if getattr(sensor, "range_m_s2", None) is not None:
        doc["sensor"]["range_m_s2"] = float(sensor.range_m_s2)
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
