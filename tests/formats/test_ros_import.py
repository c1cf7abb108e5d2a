"""``triadcal import-ros``: ROS 2 (sqlite3, MCAP) and ROS 1 bags written from
a closed-form campaign with rosbags' writers import back to the same
campaign, which identifies to the same lines; refusals name the bag."""

import dataclasses

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_typestore
from support.campaigns import as_campaign

from triadcal.cli import main
from triadcal.formats.campaign import read_campaign, write_campaign_yaml
from triadcal.formats.campaign_data import TestEntry
from triadcal.formats.ros_bag import (
    BagTables,
    RosImportError,
    export_ros,
    import_ros,
    read_bag,
    write_bag,
)
from triadcal.identification.identify import identify_joint
from triadcal.identification.testing.synthetic import SyntheticProtocol, synthetic_campaign

LINES = [(np.array([0.3, -0.5, 0.8]), np.array([-0.2, 0.4, -0.3]))]
REST_FORCE = 9.81 * np.array([2.0, -3.0, 9.0]) / np.linalg.norm([2.0, -3.0, 9.0])
# Short tests at 250 Hz (triad) and 500 Hz (encoders), to keep the bags small.
PROTOCOL = SyntheticProtocol(
    accel_rate_hz=250.0,
    joint_rate_hz=500.0,
    step_deg=10.0,
    n_steps=6,
    move_s=0.3,
    settle_s=0.5,
    collect_s=0.5,
    theta_s_deg=120.0,
    rest_s=1.0,
)
NAMES = ["shoulder", "elbow"]
# A clock far from zero, as a robot's would be (s).
EPOCH_NS = 1_700_000_000_123_456_789


@pytest.fixture(scope="module")
def campaign():
    robot, sensor, tests, truth = synthetic_campaign(
        LINES * 2, f0=REST_FORCE, protocol=PROTOCOL, noise_std_m_s2=0.002, seed=5
    )
    tests = [t for t in tests if t.joint == 1]
    return as_campaign(robot, sensor, tests, truth)


def _plan(folder, campaign, names=None):
    folder.mkdir()
    entries = [TestEntry(t.name, t.joint, t.kind) for t in campaign.tests]
    extra = {"plan": {"joint_names": names}} if names else None
    write_campaign_yaml(str(folder), campaign.robot, campaign.sensor, entries, extra)
    return folder


def _tables(record, cpr, skip=()):
    """One test's samples for a bag, its joints published in reverse order
    with an extra one (the matching by name is tested); the topics in
    ``skip`` left without messages."""
    accel_ns = EPOCH_NS + np.rint(record.t_accel * 1e9).astype(np.int64)
    joints_ns = EPOCH_NS + np.rint(record.t_joints * 1e9).astype(np.int64)
    position = 2 * np.pi * record.counts.astype(float) / cpr
    positions = np.column_stack([np.zeros(len(position)), position[:, 1], position[:, 0]])
    if "/triad/imu" in skip:
        accel_ns, record_accel = accel_ns[:0], record.accel[:0]
    else:
        record_accel = record.accel
    return BagTables(accel_ns, record_accel, joints_ns, positions, "/triad/imu", "/joint_states")


PUBLISHED = ["gripper", NAMES[1], NAMES[0]]


def _write_ros2(path, record, cpr, storage="sqlite3", skip=(), unstamped=()):
    write_bag(path, _tables(record, cpr, skip), PUBLISHED, storage=storage, unstamped=unstamped)


def _write_ros1(path, record, cpr):
    ts = get_typestore(Stores.ROS1_NOETIC)
    t = ts.types
    tables = _tables(record, cpr)

    def header(ns):
        stamp = t["builtin_interfaces/msg/Time"](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
        )
        return t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="triad")

    vec, quat, zeros = (
        t["geometry_msgs/msg/Vector3"],
        t["geometry_msgs/msg/Quaternion"],
        np.zeros(9),
    )
    imu, joint_state = t["sensor_msgs/msg/Imu"], t["sensor_msgs/msg/JointState"]
    out = []
    for ns, a in zip(tables.accel_ns.tolist(), tables.accel):
        msg = imu(
            header=header(ns),
            orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=zeros,
            angular_velocity=vec(x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=zeros,
            linear_acceleration=vec(x=a[0], y=a[1], z=a[2]),
            linear_acceleration_covariance=zeros,
        )
        out.append(("/triad/imu", imu.__msgtype__, ns, msg))
    for ns, q in zip(tables.joints_ns.tolist(), tables.positions):
        msg = joint_state(
            header=header(ns), name=PUBLISHED, position=q, velocity=np.zeros(0), effort=np.zeros(0)
        )
        out.append(("/joint_states", joint_state.__msgtype__, ns, msg))
    with Ros1Writer(path) as writer:
        conns = {}
        for topic, msgtype, ns, msg in sorted(out, key=lambda m: m[2]):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conns[topic], ns, ts.serialize_ros1(msg, msgtype))


def _same_tables(a, b):
    for x, y in zip(a.tests, b.tests):
        assert (x.name, x.joint, x.kind) == (y.name, y.joint, y.kind)
        assert np.allclose(x.t_accel - x.t_accel[0], y.t_accel - y.t_accel[0], atol=1e-9)
        assert np.array_equal(x.accel, y.accel)
        assert np.array_equal(x.counts, y.counts)


def test_ros2_bags_import_to_a_campaign_with_the_same_lines(tmp_path, campaign):
    # The joint names come from the plan (triadcal plan --joint-names).
    plan = _plan(tmp_path / "plan", campaign, names=NAMES)
    bags = tmp_path / "bags"
    bags.mkdir()
    cpr = campaign.robot.counts_per_revolution.astype(float)
    for record in campaign.tests:
        _write_ros2(bags / record.name, record, cpr)
    out = tmp_path / "campaign"
    assert main(["import-ros", str(plan), str(bags), "--out", str(out)]) == 0
    imported = read_campaign(str(out))
    _same_tables(campaign, imported)
    assert imported.raw["ros_import"]["imu_topic"] == "/triad/imu"
    original = identify_joint(campaign, 1)
    again = identify_joint(imported, 1)
    assert np.allclose(again.direction, original.direction, atol=1e-9)
    assert np.allclose(again.point, original.point, atol=1e-9)
    true = campaign.truth.joint(1)
    assert np.linalg.norm(np.cross(again.direction, true.axis_direction)) < 5 * max(
        again.static_model.std_rad, 1e-4
    )


def test_mcap_and_ros1_bags_import_the_same(tmp_path, campaign):
    plan = _plan(tmp_path / "plan", campaign)
    cpr = campaign.robot.counts_per_revolution.astype(float)
    mcap, ros1 = tmp_path / "mcap", tmp_path / "ros1"
    mcap.mkdir()
    ros1.mkdir()
    for record in campaign.tests:
        _write_ros2(mcap / record.name, record, cpr, storage="mcap")
        _write_ros1(ros1 / f"{record.name}.bag", record, cpr)
    for bags in (mcap, ros1):
        out = tmp_path / f"campaign-{bags.name}"
        import_ros(str(plan), str(bags), str(out), joint_names=NAMES)
        _same_tables(campaign, read_campaign(str(out)))


def test_unstamped_topic_falls_back_to_record_times(tmp_path, campaign):
    plan = _plan(tmp_path / "plan", campaign)
    cpr = campaign.robot.counts_per_revolution.astype(float)
    bags = tmp_path / "bags"
    bags.mkdir()
    for record in campaign.tests:
        _write_ros2(bags / record.name, record, cpr, unstamped=("/joint_states",))
    out = tmp_path / "campaign"
    with pytest.warns(UserWarning, match="'/joint_states' has no header stamps"):
        import_ros(str(plan), str(bags), str(out), joint_names=NAMES)
    _same_tables(campaign, read_campaign(str(out)))


def test_refusals_name_the_bag(tmp_path, campaign):
    plan = _plan(tmp_path / "plan", campaign)
    cpr = campaign.robot.counts_per_revolution.astype(float)
    static = campaign.tests[0]
    bags = tmp_path / "bags"
    bags.mkdir()
    out = str(tmp_path / "out")
    with pytest.raises(RosImportError, match=r"joint1_static: no bag for test 'joint1_static'"):
        import_ros(str(plan), str(bags), out, joint_names=NAMES)
    _write_ros2(bags / static.name, static, cpr, skip=("/triad/imu",))
    bag = str(bags / static.name)
    with pytest.raises(RosImportError, match=rf"{bag}: no Imu topic"):
        import_ros(str(plan), str(bags), out, joint_names=NAMES)
    with pytest.raises(RosImportError, match=rf"{bag}: no topic '/imu' \(topics: /joint_states"):
        import_ros(str(plan), str(bags), out, joint_names=NAMES, imu_topic="/imu")
    with pytest.raises(RosImportError, match=rf"{bag}: topic '/joint_states' carries sensor_msgs"):
        import_ros(str(plan), str(bags), out, joint_names=NAMES, imu_topic="/joint_states")
    (bags / static.name).rename(tmp_path / "no-imu")
    _write_ros2(bags / static.name, static, cpr)
    with pytest.raises(
        RosImportError, match=rf"{bag}: topic '/joint_states': no joint named 'joint1'"
    ):
        import_ros(str(plan), str(bags), out)
    # An empty bag: the topics declared, no message.
    (bags / static.name).rename(tmp_path / "full")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with Ros2Writer(bags / static.name, version=9) as writer:
        writer.add_connection("/triad/imu", "sensor_msgs/msg/Imu", typestore=ts)
        writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
    with pytest.raises(RosImportError, match=rf"{bag}: topic '/triad/imu' has no messages"):
        import_ros(str(plan), str(bags), out, joint_names=NAMES)
    # Not a bag at all.
    (bags / static.name).rename(tmp_path / "empty")
    (bags / static.name).write_text("not a bag")
    with pytest.raises(RosImportError, match=rf"{bag}: not a readable ROS 1 or ROS 2 bag"):
        import_ros(str(plan), str(bags), out, joint_names=NAMES)
    # The command line prints the error, no traceback, and writes nothing.
    assert main(["import-ros", str(plan), str(bags), "--out", out]) == 2
    assert not (tmp_path / "out").exists()


def test_a_campaign_exported_as_ros2_bags_imports_back(tmp_path, campaign):
    # export_ros writes what import-ros reads; the counts as a reader's
    # table holds them, column by column in memory.
    plan = _plan(tmp_path / "plan", campaign, names=NAMES)
    tests = [dataclasses.replace(r, counts=np.asfortranarray(r.counts)) for r in campaign.tests]
    export_ros(
        dataclasses.replace(campaign, tests=tests),
        tmp_path / "bags",
        joint_names=NAMES,
        epoch_ns=EPOCH_NS,
    )
    import_ros(str(plan), str(tmp_path / "bags"), str(tmp_path / "campaign"))
    _same_tables(campaign, read_campaign(str(tmp_path / "campaign")))


def test_the_bag_writer_serializes_every_message_as_rosbags_does(tmp_path):
    # The writer's bulk serialization (a template with the stamp and the
    # values written in) against rosbags' own, message by message.
    rng = np.random.default_rng(8)
    n = 50
    tables = BagTables(
        EPOCH_NS + np.cumsum(rng.integers(1, 10**7, n)),
        rng.normal(0.0, 9.8, (n, 3)),
        EPOCH_NS + np.cumsum(rng.integers(1, 10**7, n)),
        rng.normal(0.0, 2.0, (n, 3)),
        "/triad/imu",
        "/joint_states",
    )
    write_bag(tmp_path / "bag", tables, PUBLISHED)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "bag") as reader:
        for conn, ns, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            assert ts.serialize_cdr(msg, conn.msgtype) == bytes(raw)
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == ns
    back = read_bag(str(tmp_path / "bag"), PUBLISHED)
    np.testing.assert_array_equal(back.accel, tables.accel)
    np.testing.assert_array_equal(back.positions, tables.positions)


def test_joint_states_the_bulk_read_does_not_take_are_read_one_by_one(tmp_path):
    # JointStates with velocities and a name list that changes order half
    # way: read message by message, each matched by name.
    ts = get_typestore(Stores.ROS2_HUMBLE)
    t = ts.types
    js, header, stamp = (
        t["sensor_msgs/msg/JointState"],
        t["std_msgs/msg/Header"],
        t["builtin_interfaces/msg/Time"],
    )
    imu_tables = BagTables(
        np.array([10, 20], dtype=np.int64),
        np.ones((2, 3)),
        np.zeros(0, np.int64),
        np.zeros((0, 2)),
        "/triad/imu",
        "/joint_states",
    )
    write_bag(tmp_path / "imu-only", imu_tables, NAMES)
    with Ros2Writer(tmp_path / "bag", version=9) as writer:
        conn = writer.add_connection("/joint_states", js.__msgtype__, typestore=ts)
        imu_conn = writer.add_connection("/triad/imu", "sensor_msgs/msg/Imu", typestore=ts)
        for k in range(4):
            names = NAMES if k < 2 else NAMES[::-1]
            q = np.array([0.1 * k, -0.2 * k]) if k < 2 else np.array([-0.2 * k, 0.1 * k])
            msg = js(
                header=header(stamp=stamp(sec=1, nanosec=k), frame_id="j"),
                name=names,
                position=q,
                velocity=np.ones(2),
                effort=np.zeros(0),
            )
            writer.write(conn, 1_000_000_000 + k, ts.serialize_cdr(msg, js.__msgtype__))
        from rosbags.rosbag2 import Reader

        with Reader(tmp_path / "imu-only") as reader:
            for _, ns, raw in reader.messages():
                writer.write(imu_conn, ns, bytes(raw))
    back = read_bag(str(tmp_path / "bag"), NAMES)
    np.testing.assert_array_equal(back.positions, [[0.1 * k, -0.2 * k] for k in range(4)])
    np.testing.assert_array_equal(back.joints_ns, 1_000_000_000 + np.arange(4))
