"""ROS bags of a planned campaign -> a campaign folder (``triadcal import-ros``),
and a campaign's tests -> ROS 2 bags (:func:`write_bag`, :func:`export_ros`).

One bag per test of a plan (``formats/plan.py``): ``BAGS/<test name>`` is a
ROS 2 bag folder (sqlite3 or MCAP storage) or a ROS 1 bag file
(``BAGS/<test name>.bag``), read with the ``rosbags`` library (no ROS
installation needed).

- ``sensor_msgs/Imu``: ``linear_acceleration`` (m/s^2, specific force along
  the triad's axes, i.e. in S) at ``header.stamp`` gives the accel table;
- ``sensor_msgs/JointState``: ``position`` (rad) of the joints named, in
  order q1..qn, by ``joint_names`` gives the counts, rounded from
  ``position * counts_per_revolution / 2 pi``.

Times are the header stamps (integer nanoseconds) relative to the first
sample of the test, either topic; a topic whose header stamps are all zero
(a publisher that leaves them unset) falls back to the bag's record times.
The result is written by :func:`triadcal.formats.campaign.write_campaign` (the folder
built under a temporary name, then renamed), with full-precision times.
Every problem raises :class:`RosImportError` naming the bag.

The writer makes the bags a rig's logger would: one per test, the Imu on
``/triad/imu`` and the JointState on ``/joint_states``, each message
stamped (header and record time alike) with its sample's time.

A test's log holds up to millions of messages. ROS 2 (CDR) messages of the
usual layout are read and written in bulk, straight from and to their
bytes, and checked against rosbags' own (de)serialization on the first,
middle and last message; any other message is handled one by one by
rosbags.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from triadcal.formats.campaign import write_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION
from triadcal.formats.campaign_data import TestRecord
from triadcal.formats.plan import read_plan

IMU_TYPES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")
JOINT_STATE_TYPES = ("sensor_msgs/msg/JointState", "sensor_msgs/JointState")


class RosImportError(ValueError):
    """A bag cannot be turned into a test; the message names the bag."""


def bag_path(bags_dir, test_name) -> str:
    """The bag of one test: ``<test>`` (a ROS 2 bag folder, or a file) or
    ``<test>.bag`` (ROS 1) in ``bags_dir``.

    Raises
    ------
    RosImportError
        Neither exists.
    """
    base = os.path.join(os.fspath(bags_dir), test_name)
    for candidate in (base, base + ".bag"):
        if os.path.exists(candidate):
            return candidate
    raise RosImportError(
        f"{base}: no bag for test {test_name!r} (expected a ROS 2 bag folder {test_name}/ "
        f"or a ROS 1 file {test_name}.bag)"
    )


def default_joint_names(n: int) -> list:
    """``joint1`` .. ``jointn``."""
    return [f"joint{i}" for i in range(1, n + 1)]


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    # For ROS 2 bags that carry no message definitions; ROS 1 bags and
    # recent ROS 2 bags carry their own.
    return get_typestore(Stores.ROS2_HUMBLE)


def _connection(reader, path, topic, types, what, option):
    """The one connection of the wanted message type (on ``topic`` if given)."""
    found = sorted({(c.topic, c.msgtype) for c in reader.connections})
    listing = ", ".join(f"{t} ({m})" for t, m in found) or "none"
    if topic:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            raise RosImportError(f"{path}: no topic {topic!r} (topics: {listing})")
        wrong = [c for c in conns if c.msgtype not in types]
        if wrong:
            raise RosImportError(
                f"{path}: topic {topic!r} carries {wrong[0].msgtype}, expected {types[0]}"
            )
        return conns
    conns = [c for c in reader.connections if c.msgtype in types]
    topics = sorted({c.topic for c in conns})
    if not topics:
        raise RosImportError(f"{path}: no {what} topic ({types[0]}); topics: {listing}")
    if len(topics) > 1:
        raise RosImportError(
            f"{path}: several {what} topics ({', '.join(topics)}); choose one with {option}"
        )
    return conns


def _stamps(header_ns, record_ns, path, topic):
    """Header stamps, or the record times when every header stamp is zero."""
    header_ns = np.asarray(header_ns, dtype=np.int64)
    if np.all(header_ns == 0):
        warnings.warn(
            f"{path}: topic {topic!r} has no header stamps; using the bag's record times",
            stacklevel=3,
        )
        return np.asarray(record_ns, dtype=np.int64)
    return header_ns


def _sorted_increasing(ns, rows, path, topic):
    order = np.argsort(ns, kind="stable")
    ns = ns[order]
    repeated = np.flatnonzero(np.diff(ns) == 0)
    if repeated.size:
        k = int(repeated[0])
        raise RosImportError(
            f"{path}: topic {topic!r}: two messages stamped {ns[k] / 1e9:.9f} s "
            f"(messages {int(order[k]) + 1} and {int(order[k + 1]) + 1}); stamps must differ"
        )
    return ns, rows[order]


def _header_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


#: The 4-byte encapsulation of little-endian CDR, which ROS 2 bags hold.
CDR_LE = b"\x00\x01\x00\x00"


def _cdr_stamps_ns(raw) -> np.ndarray:
    """Header stamps (N,) int64 ns from N little-endian (sec, nanosec) pairs
    of uint32 in the bytes ``raw``."""
    pairs = np.frombuffer(raw, "<u4").reshape(-1, 2).astype(np.int64)
    return pairs[:, 0] * 1_000_000_000 + pairs[:, 1]


def _joint_index(path, topic, seen, names, positions):
    """The columns of q1..qn (``names``) among a JointState's names
    ``seen``, which carries ``positions`` values; refused, naming the bag,
    when a name is missing or the names and positions differ in number."""
    missing = [n for n in names if n not in seen]
    if missing:
        raise RosImportError(
            f"{path}: topic {topic!r}: no joint named {missing[0]!r} in the "
            f"JointState names {seen} (give q1..qn's names with --joint-names)"
        )
    if positions != len(seen):
        raise RosImportError(
            f"{path}: topic {topic!r}: a JointState has {len(seen)} names but {positions} positions"
        )
    return [seen.index(n) for n in names]


def _checked(reader, entries, picks, got):
    """Whether the bulk values ``got(i)`` of messages ``picks`` equal what
    rosbags deserializes (the bulk read's check)."""
    for i in picks:
        _, raw, conn = entries[i]
        if not got(i, reader.deserialize(raw, conn.msgtype)):
            return False
    return True


def _imu_in_bulk(reader, entries):
    """The Imu messages' linear accelerations (N, 3) and header stamps (N,)
    ns read straight from their CDR bytes, or None where that does not
    apply (a ROS 1 bag, another encoding, or a check against rosbags that
    fails). An Imu message ends with linear_acceleration (3 float64) and
    its covariance (9 float64), and its header's stamp follows the
    encapsulation: both at fixed places whatever its frame_id."""
    if not entries or not all(raw[:4] == CDR_LE for _, raw, _ in entries):
        return None
    accel = np.frombuffer(b"".join(bytes(raw[-96:-72]) for _, raw, _ in entries), "<f8")
    accel = accel.reshape(-1, 3)
    ns = _cdr_stamps_ns(b"".join(bytes(raw[4:12]) for _, raw, _ in entries))

    def same(i, msg):
        a = msg.linear_acceleration
        return list(accel[i]) == [a.x, a.y, a.z] and ns[i] == _header_ns(msg)

    n = len(entries)
    if not _checked(reader, entries, sorted({0, n // 2, n - 1}), same):
        return None
    return accel, ns


def _joint_states_in_bulk(reader, entries):
    """(names, positions (N, n) rad, header stamps (N,) ns, connection) of
    JointState messages read straight from their CDR bytes, or None where
    that does not apply: every message must be of one length, carry no
    velocity or effort, and differ from the first only in its stamp and
    its positions (the last 8 n bytes before the two empty sequences'
    counts), as the check against rosbags confirms."""
    if not entries or not all(raw[:4] == CDR_LE for _, raw, _ in entries):
        return None
    length = len(entries[0][1])
    if any(len(raw) != length for _, raw, _ in entries):
        return None
    first = reader.deserialize(entries[0][1], entries[0][2].msgtype)
    if len(first.velocity) or len(first.effort):
        return None
    n = len(first.position)
    stop = length - 8
    start = stop - 8 * n
    rows = np.frombuffer(b"".join(bytes(raw) for _, raw, _ in entries), np.uint8)
    rows = rows.reshape(len(entries), length)
    fixed = np.ones(length, dtype=bool)
    fixed[4:12] = False
    fixed[start:stop] = False
    if not np.all(rows[:, fixed] == rows[0, fixed]):
        return None
    positions = np.ascontiguousarray(rows[:, start:stop]).view("<f8").reshape(-1, n)
    ns = _cdr_stamps_ns(rows[:, 4:12].tobytes())

    def same(i, msg):
        return list(positions[i]) == list(msg.position) and ns[i] == _header_ns(msg)

    picks = sorted({0, len(entries) // 2, len(entries) - 1})
    if not _checked(reader, entries, picks, same):
        return None
    return list(first.name), positions, list(ns), entries[0][2]


@dataclass
class BagTables:
    """One bag's samples: stamps (int64 ns), accel (N, 3) m/s^2, joint
    positions (M, n) rad, and the topics read."""

    accel_ns: np.ndarray
    accel: np.ndarray
    joints_ns: np.ndarray
    positions: np.ndarray
    imu_topic: str
    joints_topic: str


def read_bag(path, joint_names, *, imu_topic=None, joints_topic=None) -> BagTables:
    """The Imu and JointState samples of one bag.

    Parameters
    ----------
    path : str
        ROS 2 bag folder or ROS 1 bag file.
    joint_names : sequence of str
        JointState names of q1..qn, in order.
    imu_topic, joints_topic : str, optional
        Topics; by default the one topic of each message type.

    Raises
    ------
    RosImportError
        Not a bag, a missing topic, a topic of the wrong message type, no
        message, a missing joint name, a non-finite value; each names the bag.
    """
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([Path(path)], default_typestore=_typestore())
        reader.open()
    except Exception as exc:  # rosbags raises several types for unreadable bags
        raise RosImportError(f"{path}: not a readable ROS 1 or ROS 2 bag ({exc})") from None
    try:
        imu = _connection(reader, path, imu_topic, IMU_TYPES, "Imu", "--imu-topic")
        js = _connection(
            reader, path, joints_topic, JOINT_STATE_TYPES, "JointState", "--joints-topic"
        )
        names = list(joint_names)
        imu_raw = [(int(r), raw, c) for c, r, raw in reader.messages(connections=imu)]
        acc_r = [r for r, _, _ in imu_raw]
        fast = _imu_in_bulk(reader, imu_raw)
        if fast is not None:
            acc, acc_h = fast
        else:
            acc, acc_h = [], []
            for _, raw, conn in imu_raw:
                msg = reader.deserialize(raw, conn.msgtype)
                a = msg.linear_acceleration
                acc.append((a.x, a.y, a.z))
                acc_h.append(_header_ns(msg))
        js_raw = [(int(r), raw, c) for c, r, raw in reader.messages(connections=js)]
        pos_r = [r for r, _, _ in js_raw]
        fast = _joint_states_in_bulk(reader, js_raw)
        if fast is not None:
            seen, positions, pos_h, conn = fast
            pos = positions[:, _joint_index(path, conn.topic, seen, names, positions.shape[1])]
        else:
            pos, pos_h = [], []
            index, seen = None, None
            for _, raw, conn in js_raw:
                msg = reader.deserialize(raw, conn.msgtype)
                position = np.asarray(msg.position, dtype=float)
                if list(msg.name) != seen or position.size != len(seen):
                    seen = list(msg.name)
                    index = _joint_index(path, conn.topic, seen, names, position.size)
                pos.append(position[index])
                pos_h.append(_header_ns(msg))
    finally:
        reader.close()
    imu_name, js_name = imu[0].topic, js[0].topic
    if len(acc) == 0:
        raise RosImportError(f"{path}: topic {imu_name!r} has no messages (empty bag?)")
    if len(pos) == 0:
        raise RosImportError(f"{path}: topic {js_name!r} has no messages (empty bag?)")
    accel = np.array(acc, dtype=float)
    positions = np.array(pos, dtype=float)
    for table, topic in ((accel, imu_name), (positions, js_name)):
        bad = ~np.isfinite(table)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise RosImportError(
                f"{path}: topic {topic!r}: message {row + 1}, component {col + 1} is "
                f"{float(table[row, col])}; expected a finite number"
            )
    accel_ns, accel = _sorted_increasing(
        _stamps(acc_h, acc_r, path, imu_name), accel, path, imu_name
    )
    joints_ns, positions = _sorted_increasing(
        _stamps(pos_h, pos_r, path, js_name), positions, path, js_name
    )
    return BagTables(accel_ns, accel, joints_ns, positions, imu_name, js_name)


#: Topics the writer uses.
IMU_TOPIC = "/triad/imu"
JOINTS_TOPIC = "/joint_states"


def write_bag(path, tables: BagTables, joint_names, *, storage="sqlite3", unstamped=()):
    """Write one test as a ROS 2 bag folder.

    Parameters
    ----------
    path : str
        Bag folder to create (it must not exist).
    tables : BagTables
        The samples: stamps (int64 ns), accel (N, 3) m/s^2 along S,
        positions (M, n) rad in the order of ``joint_names``; its topics.
    joint_names : sequence of str
        The JointState names, one per column of ``tables.positions``.
    storage : str
        ``"sqlite3"`` or ``"mcap"``.
    unstamped : sequence of str
        Topics whose header stamps are left at zero (a publisher that does
        not set them); their record times still carry the stamps.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = _typestore()
    types = store.types
    header, time_type = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    vec, quat = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
    imu, joint_state = types["sensor_msgs/msg/Imu"], types["sensor_msgs/msg/JointState"]
    names = list(joint_names)
    zeros9, none = np.zeros(9), np.zeros(0)

    def make_imu(sec, nanosec, a):
        return imu(
            header=header(stamp=time_type(sec=sec, nanosec=nanosec), frame_id="triad"),
            orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=zeros9,
            angular_velocity=vec(x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=zeros9,
            linear_acceleration=vec(x=float(a[0]), y=float(a[1]), z=float(a[2])),
            linear_acceleration_covariance=zeros9,
        )

    def make_joints(sec, nanosec, q):
        return joint_state(
            header=header(stamp=time_type(sec=sec, nanosec=nanosec), frame_id="triad"),
            name=names,
            position=np.asarray(q, dtype=float),
            velocity=none,
            effort=none,
        )

    streams = []
    for order, (topic, msgtype, make, ns, values) in enumerate(
        (
            (tables.imu_topic, imu.__msgtype__, make_imu, tables.accel_ns, tables.accel),
            (
                tables.joints_topic,
                joint_state.__msgtype__,
                make_joints,
                tables.joints_ns,
                tables.positions,
            ),
        )
    ):
        ns = np.asarray(ns, dtype=np.int64)
        header_ns = np.zeros_like(ns) if topic in unstamped else ns
        rows = _serialized(store, msgtype, make, header_ns, np.ascontiguousarray(values, float))
        streams.append((topic, msgtype, ns, rows, order))
    # Time order, the Imu first at a tie.
    when = np.concatenate([s[2] for s in streams])
    which = np.concatenate([np.full(s[2].size, s[4]) for s in streams])
    place = np.concatenate([np.arange(s[2].size) for s in streams])
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(Path(path), version=9, storage_plugin=plugin) as writer:
        conns = [
            writer.add_connection(topic, msgtype, typestore=store) if ns.size else None
            for topic, msgtype, ns, _, _ in streams
        ]
        for k in np.lexsort((which, when)).tolist():
            w = int(which[k])
            writer.write(conns[w], int(when[k]), streams[w][3][place[k]].tobytes())


def _serialized(store, msgtype, make, header_ns, values):
    """The CDR bytes (N, L) uint8 of N messages ``make(sec, nanosec, row)``
    whose header stamps are ``header_ns`` (N,) int64 and whose only other
    varying field is the float64 row of ``values`` (N, k): one message
    serialized by rosbags as a template, the stamp (bytes 4-12, the
    header's first field after the 4-byte encapsulation) and the row (found
    by a sentinel) written in for each; checked against rosbags on the
    first, middle and last message, and serialized one by one by rosbags
    where that check fails."""
    n = header_ns.size
    if n == 0:
        return np.zeros((0, 0), dtype=np.uint8)
    sec, nanosec = np.divmod(header_ns, 1_000_000_000)
    sentinel = np.arange(1.0, values.shape[1] + 1.0) * np.pi * 1e250
    template = np.frombuffer(store.serialize_cdr(make(0, 0, sentinel), msgtype), dtype=np.uint8)
    key = sentinel.astype("<f8").tobytes()
    at = template.tobytes().find(key)
    rows = np.tile(template, (n, 1))
    rows[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    rows[:, 8:12] = nanosec.astype("<u4").view(np.uint8).reshape(n, 4)
    width = 8 * values.shape[1]
    if at >= 0:
        rows[:, at : at + width] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8)
    for i in sorted({0, n // 2, n - 1}):
        expected = store.serialize_cdr(make(int(sec[i]), int(nanosec[i]), values[i]), msgtype)
        if at < 0 or rows[i].tobytes() != expected:
            return _serialized_one_by_one(store, msgtype, make, sec, nanosec, values)
    return rows


def _serialized_one_by_one(store, msgtype, make, sec, nanosec, values):
    """As :func:`_serialized`, each message by rosbags."""
    out = [
        np.frombuffer(store.serialize_cdr(make(int(s), int(ns), v), msgtype), dtype=np.uint8)
        for s, ns, v in zip(sec, nanosec, values)
    ]
    return np.stack(out)


def export_ros(campaign, bags_dir, *, joint_names=None, epoch_ns=0, storage="sqlite3"):
    """Write each test of ``campaign`` (``triadcal.formats.campaign_data.Campaign``)
    as a ROS 2 bag ``bags_dir/<test name>`` (:func:`write_bag`), its
    stamps ``epoch_ns`` + the record's times (s) in ns, its positions
    2 pi counts / counts_per_revolution (rad). ``joint_names`` default to
    ``joint1`` .. ``jointn``."""
    cpr = campaign.robot.counts_per_revolution.astype(float)
    names = list(joint_names or default_joint_names(campaign.robot.joints))
    os.makedirs(bags_dir, exist_ok=True)
    for record in campaign.tests:
        tables = BagTables(
            accel_ns=epoch_ns + np.rint(np.asarray(record.t_accel) * 1e9).astype(np.int64),
            accel=record.accel,
            joints_ns=epoch_ns + np.rint(np.asarray(record.t_joints) * 1e9).astype(np.int64),
            positions=2.0 * np.pi * record.counts / cpr,
            imu_topic=IMU_TOPIC,
            joints_topic=JOINTS_TOPIC,
        )
        write_bag(os.path.join(bags_dir, record.name), tables, names, storage=storage)


def import_ros(
    plan_dir,
    bags_dir,
    out_dir,
    *,
    imu_topic=None,
    joints_topic=None,
    joint_names=None,
    force=False,
):
    """Write the campaign of a plan's tests from their bags.

    Parameters
    ----------
    plan_dir : str
        Plan folder (its campaign.yaml gives robot, sensor and tests).
    bags_dir : str
        Folder of the bags, one per test (:func:`bag_path`).
    out_dir : str
        Campaign folder to write.
    imu_topic, joints_topic : str, optional
        Topics (default: the one of each type).
    joint_names : sequence of str, optional
        JointState names of q1..qn; default the plan's ``plan.joint_names``
        if it has them, else ``joint1`` .. ``jointn``.
    force : bool
        Replace a non-empty ``out_dir``.

    Returns
    -------
    list of TestRecord
        What was written (times in s, m/s^2, counts).
    """
    header = read_plan(plan_dir)
    robot = header.robot
    n = robot.joints
    if joint_names is None:
        joint_names = (header.raw.get("plan") or {}).get("joint_names") or default_joint_names(n)
    joint_names = list(joint_names)
    if len(joint_names) != n:
        raise RosImportError(f"{len(joint_names)} joint names given for the plan's {n} joints")
    cpr = robot.counts_per_revolution.astype(float)
    tests = []
    for entry in header.tests:
        path = bag_path(bags_dir, entry.name)
        tables = read_bag(path, joint_names, imu_topic=imu_topic, joints_topic=joints_topic)
        t0 = min(tables.accel_ns[0], tables.joints_ns[0])
        counts = np.rint(tables.positions * cpr / (2.0 * np.pi))
        if np.any(np.abs(counts) > 2**62):
            raise RosImportError(f"{path}: joint positions too large to be counts")
        tests.append(
            TestRecord(
                name=entry.name,
                joint=entry.joint,
                kind=entry.kind,
                t_accel=(tables.accel_ns - t0) / 1e9,
                accel=tables.accel,
                temperature=None,
                t_joints=(tables.joints_ns - t0) / 1e9,
                counts=counts.astype(np.int64),
            )
        )
    extra = {k: v for k, v in header.raw.items() if k not in ("format", "robot", "sensor", "tests")}
    extra["ros_import"] = {
        "bags": os.path.basename(os.path.normpath(os.fspath(bags_dir))),
        "imu_topic": tables.imu_topic,
        "joints_topic": tables.joints_topic,
        "joint_names": joint_names,
    }
    write_campaign(
        out_dir,
        robot,
        header.sensor,
        tests,
        extra=extra,
        force=force,
        precision=EXACT_PRECISION,
    )
    return tests
