"""``triadcal import-ros``: ROS bags of a plan's tests -> a campaign folder."""

import sys

from triadcal.formats.atomic import OutputExistsError
from triadcal.formats.campaign_errors import CampaignFormatError
from triadcal.formats.ros_bag import RosImportError, import_ros


def add_arguments(parser) -> None:
    parser.add_argument("plan", help="plan folder (its campaign.yaml names the tests)")
    parser.add_argument(
        "bags",
        help="folder of the bags: <test>/ (ROS 2, sqlite3 or MCAP) or <test>.bag (ROS 1) per test",
    )
    parser.add_argument("--out", required=True, help="campaign folder to write")
    parser.add_argument("--imu-topic", help="sensor_msgs/Imu topic (default: the only one)")
    parser.add_argument(
        "--joints-topic", help="sensor_msgs/JointState topic (default: the only one)"
    )
    parser.add_argument(
        "--joint-names",
        help="JointState names of q1..qn, comma-separated (default: joint1,...,jointn)",
    )
    parser.add_argument("--force", action="store_true", help="replace a non-empty --out folder")


def run(args) -> int:
    names = [x.strip() for x in args.joint_names.split(",")] if args.joint_names else None
    try:
        tests = import_ros(
            args.plan,
            args.bags,
            args.out,
            imu_topic=args.imu_topic,
            joints_topic=args.joints_topic,
            joint_names=names,
            force=args.force,
        )
    except (RosImportError, CampaignFormatError, OutputExistsError) as exc:
        print(f"triadcal import-ros: {exc}", file=sys.stderr)
        return 2
    for r in tests:
        print(
            f"{r.name}: {r.t_accel.size} triad samples over {r.t_accel[-1] - r.t_accel[0]:.1f} s, "
            f"{r.t_joints.size} joint samples"
        )
    print(f"campaign written to {args.out}")
    return 0
