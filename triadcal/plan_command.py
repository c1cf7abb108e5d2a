"""``triadcal plan``: choose q_ref, write the commanded tests and predict their accuracy.

The plan folder (``formats/plan.py``) holds ``campaign.yaml`` (the keys of a
campaign's, plus a ``plan:`` block), one ``<test>.command.csv`` per test and
the nominal model. Run the commanded trajectories on the arm, log the triad
and the encoders next to ``campaign.yaml`` (docs/calibrating-your-arm.md),
or rehearse the plan with ``triadcal simulate --plan``.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
from dataclasses import dataclass

import numpy as np

from diagrams.motion_plans import (
    DynamicTestConfig,
    JointMotion,
    StaticTestConfig,
    arm_trajectory,
    dynamic_motion,
    static_motion,
)
from formats.atomic import (
    OutputExistsError,
    check_output_folder,
    install_folder,
    temporary_folder_beside,
    write_text_atomic,
)
from formats.campaign import RobotInfo, SensorInfo, TestEntry, write_campaign_yaml
from formats.dh_model import ModelFormatError, load_model, model_to_yaml
from formats.plan import command_path, write_command
from identification.plan_accuracy import (
    PredictedAccuracy,
    dynamic_fit_samples,
    predict_joint_accuracy,
    white_noise_std,
)
from kinematics.dh import DHModel
from kinematics.lines import joint_lines_in_s0
from kinematics.reference_search import (
    MIN_AXIS_DISTANCE_M,
    MIN_ROOM_DEG,
    MIN_VERTICAL_ANGLE_DEG,
    ReferenceMargins,
    choose_reference,
    reference_margins,
)
from kinematics.sarcos import nominal_model
from systems.arm_plant import STANDARD_GRAVITY_M_S2 as STANDARD_GRAVITY
from systems.triaxial_accelerometer_params import (
    PERCUSSION_OFFSET,
    PERCUSSION_OFFSET_STD,
    QA700_NOISE_DENSITY,
)

#: Controller rate of the commanded trajectories (Hz). ASSUMPTION: the
#: simulated rig's 1 ms servo step, the paper's 1 kHz encoder reading
#: (Canepa et al., Section 3.2).
CONTROLLER_RATE_HZ = 1000.0
#: Triad sampling rate (Hz): the paper's 500 Hz (Section 3.1).
ACCEL_RATE_HZ = 500.0


@dataclass
class CommandedTest:
    """One test: file stem, joint (1-based), kind, the joint's motion and
    the commanded angles of all joints (t (N,) s, q (N, n) rad)."""

    name: str
    joint: int
    kind: str
    motion: JointMotion
    t: np.ndarray
    q: np.ndarray


@dataclass
class Plan:
    """A calibration plan; angles in rad, counts as integers."""

    model: DHModel
    q_ref: np.ndarray
    reference_counts: np.ndarray
    margins: ReferenceMargins
    feasible: bool
    searched: bool
    tests: list
    accuracy: list
    static: StaticTestConfig
    dynamic: DynamicTestConfig
    controller_rate_hz: float
    accel_rate_hz: float
    noise_density: float
    noise_std: float
    minima: dict
    sensor: dict


def _still_angles(motion: JointMotion, config: StaticTestConfig) -> np.ndarray:
    """Angles (rad from q_ref) of the still positions of a static test."""
    step = np.radians(config.step_deg)
    steps = int(round(abs(motion.span_rad) / step))
    return np.sign(motion.span_rad) * step * np.arange(steps + 1)


def predicted_accuracy(
    model,
    q_ref,
    joint,
    static_motion_,
    dynamic_motion_,
    static,
    dynamic,
    *,
    accel_rate_hz,
    noise_std,
    percussion_offset_m,
    gravity_m_s2,
) -> PredictedAccuracy:
    """White-noise accuracy of one joint's line for the planned motions
    (``identification.plan_accuracy``): still windows counted as the
    collection time only, the dynamic test at the triad rate."""
    line = joint_lines_in_s0(model, q_ref)[joint - 1]
    T_ws0 = model.base_matrix @ model.forward_kinematics(q_ref)
    rest_force = T_ws0[:3, :3].T @ np.array([0.0, 0.0, gravity_m_s2])
    angles = _still_angles(static_motion_, static)
    traj = dynamic_motion_.trajectory
    t = np.arange(int(np.floor(dynamic_motion_.duration_s * accel_rate_hz)) + 1) / accel_rate_hz
    start = dynamic.rest_before_s
    stop = start + dynamic.cycles / dynamic.frequency_hz
    t = t[dynamic_fit_samples(t, start, stop)]
    values = [
        traj.derivative(k).vector_values(t)[0] if k else traj.vector_values(t)[0] for k in range(4)
    ]
    return predict_joint_accuracy(
        joint,
        line.direction,
        line.point,
        rest_force,
        still_angles_rad=angles,
        still_samples=np.full(angles.size, np.floor(static.collect_s * accel_rate_hz)),
        dynamic_t=t,
        dynamic_theta=values[0] - q_ref[joint - 1],
        dynamic_omega=values[1],
        dynamic_alpha=values[2],
        dynamic_jerk=values[3],
        noise_std=noise_std,
        percussion_offset_m=percussion_offset_m,
    )


def build_plan(
    model: DHModel,
    *,
    static: StaticTestConfig,
    dynamic: DynamicTestConfig,
    joints=None,
    q_ref=None,
    controller_rate_hz=CONTROLLER_RATE_HZ,
    accel_rate_hz=ACCEL_RATE_HZ,
    noise_density=QA700_NOISE_DENSITY,
    min_vertical_angle_deg=MIN_VERTICAL_ANGLE_DEG,
    min_axis_distance_m=MIN_AXIS_DISTANCE_M,
    min_room_deg=MIN_ROOM_DEG,
    seed=0,
    sensor=None,
) -> Plan:
    """The plan for ``model``: q_ref (searched unless given, rad), the
    tests of ``joints`` (1-based, default all) and their predicted accuracy."""
    sensor = dict(sensor or {})
    sensor.setdefault("name", "triad")
    sensor.setdefault("percussion_offset_m", PERCUSSION_OFFSET)
    sensor.setdefault("percussion_offset_std_m", PERCUSSION_OFFSET_STD)
    sensor.setdefault("local_gravity_m_s2", STANDARD_GRAVITY)
    minima = {
        "vertical_angle_deg": float(min_vertical_angle_deg),
        "axis_distance_m": float(min_axis_distance_m),
        "room_deg": float(min_room_deg),
    }
    joints = sorted(joints or range(1, model.n + 1))
    for j in joints:
        if not 1 <= j <= model.n:
            raise ValueError(f"joint {j} is not in 1..{model.n}")
    tested = np.array(joints) - 1
    searched = q_ref is None
    if searched:
        q_ref, _, _ = choose_reference(
            model,
            joints=joints,
            min_vertical_angle_deg=min_vertical_angle_deg,
            min_axis_distance_m=min_axis_distance_m,
            min_room_deg=min_room_deg,
            seed=seed,
        )
    q_ref = np.asarray(q_ref, dtype=float)
    if q_ref.shape != (model.n,):
        raise ValueError(f"q_ref has {q_ref.size} angles, the model {model.n} joints")
    cpr = model.counts_per_revolution
    counts = np.round(q_ref * cpr / (2 * np.pi)).astype(np.int64)
    q_ref = 2 * np.pi * counts / cpr  # exactly what the encoders read at q_ref
    for i, (lo, hi) in enumerate(model.ranges):
        if not lo <= q_ref[i] <= hi:
            raise ValueError(
                f"q_ref of joint {i + 1} ({np.degrees(q_ref[i]):.2f} deg) is outside its range "
                f"[{np.degrees(lo):.1f}, {np.degrees(hi):.1f}] deg"
            )
    margins = reference_margins(model, q_ref)
    # Rounding q_ref to whole counts moves it by up to half a count.
    slack = np.pi / cpr.min()
    feasible = bool(
        np.all(margins.vertical_angle_rad[tested] >= np.radians(min_vertical_angle_deg) - slack)
        and np.all(margins.axis_distance_m[tested] >= min_axis_distance_m - 2.0 * slack)
        and np.all(margins.room_rad[tested] >= np.radians(min_room_deg) - slack)
    )
    noise_std = white_noise_std(noise_density, accel_rate_hz)
    tests, accuracy = [], []
    for j in joints:
        rng = model.joints[j - 1].range
        motions = {
            "static": static_motion(q_ref[j - 1], rng, static),
            "dynamic": dynamic_motion(q_ref[j - 1], rng, dynamic),
        }
        for kind, motion in motions.items():
            t = np.arange(int(np.floor(motion.duration_s * controller_rate_hz + 1e-9)) + 1)
            t = t / controller_rate_hz
            q = arm_trajectory(q_ref, j - 1, motion).vector_values(t).T
            tests.append(CommandedTest(f"joint{j}_{kind}", j, kind, motion, t, q))
        accuracy.append(
            predicted_accuracy(
                model,
                q_ref,
                j,
                motions["static"],
                motions["dynamic"],
                static,
                dynamic,
                accel_rate_hz=accel_rate_hz,
                noise_std=noise_std,
                percussion_offset_m=sensor["percussion_offset_m"],
                gravity_m_s2=sensor["local_gravity_m_s2"],
            )
        )
    return Plan(
        model=model,
        q_ref=q_ref,
        reference_counts=counts,
        margins=margins,
        feasible=feasible,
        searched=searched,
        tests=tests,
        accuracy=accuracy,
        static=static,
        dynamic=dynamic,
        controller_rate_hz=float(controller_rate_hz),
        accel_rate_hz=float(accel_rate_hz),
        noise_density=float(noise_density),
        noise_std=noise_std,
        minima=minima,
        sensor=sensor,
    )


def _round(x, digits=6):
    return [round(float(v), digits) for v in np.atleast_1d(x)]


def plan_block(plan: Plan) -> dict:
    """The ``plan:`` block of the plan's campaign.yaml."""
    m = plan.margins
    return {
        "reference_deg": _round(np.degrees(plan.q_ref)),
        "reference_searched": plan.searched,
        "controller_rate_hz": plan.controller_rate_hz,
        "static": dataclasses.asdict(plan.static),
        "dynamic": dataclasses.asdict(plan.dynamic),
        "minima": plan.minima,
        "minima_met": plan.feasible,
        "margins": {
            "vertical_angle_deg": _round(np.degrees(m.vertical_angle_rad), 3),
            "axis_distance_m": _round(m.axis_distance_m, 4),
            "room_deg": _round(np.degrees(m.room_rad), 3),
        },
        "prediction": {
            "assumptions": (
                "white noise only (identification/plan_accuracy.py); still windows counted "
                "as the collection time"
            ),
            "noise_density_m_s2_per_sqrt_hz": plan.noise_density,
            "accel_rate_hz": plan.accel_rate_hz,
            "joints": [
                {
                    "joint": a.joint,
                    "axis_std_mrad": round(1e3 * a.direction_std_rad, 5),
                    "point_std_mm": round(1e3 * a.point_std_m, 5),
                }
                for a in plan.accuracy
            ],
        },
        "commands": {t.name: os.path.basename(command_path("", t.name)) for t in plan.tests},
    }


def write_plan(plan: Plan, out_dir, *, force=False) -> None:
    """Write the plan folder ``out_dir`` (built under a temporary name)."""
    out_dir = os.path.abspath(out_dir)
    check_output_folder(out_dir, force)
    tmp = temporary_folder_beside(out_dir)
    try:
        for test in plan.tests:
            write_command(command_path(tmp, test.name), test.t, test.q)
        write_text_atomic(os.path.join(tmp, "nominal.yaml"), model_to_yaml(plan.model))
        write_campaign_yaml(
            tmp,
            RobotInfo(
                name=plan.model.name,
                joints=plan.model.n,
                counts_per_revolution=plan.model.counts_per_revolution,
                reference_counts=plan.reference_counts,
            ),
            SensorInfo(
                name=plan.sensor["name"],
                percussion_offset_m=plan.sensor["percussion_offset_m"],
                percussion_offset_std_m=plan.sensor["percussion_offset_std_m"],
                local_gravity_m_s2=plan.sensor["local_gravity_m_s2"],
            ),
            [TestEntry(t.name, t.joint, t.kind) for t in plan.tests],
            extra={"plan": plan_block(plan)},
        )
        install_folder(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def format_plan(plan: Plan) -> str:
    """The table ``triadcal plan`` prints."""
    m = plan.margins
    acc = {a.joint: a for a in plan.accuracy}
    out = [
        f"q_ref for {plan.model.name!r} "
        + ("(searched)" if plan.searched else "(given)")
        + (": every minimum met" if plan.feasible else ": SOME MINIMA NOT MET (see below)"),
        f"{'joint':>5} {'q_ref [deg]':>11} {'from vertical [deg]':>19} {'triad-axis [m]':>14} "
        f"{'room [deg]':>10} {'static':>15} {'dynamic [deg]':>13} {'std axis [mrad]':>15} "
        f"{'std point [mm]':>14}",
    ]
    for test in plan.tests:
        if test.kind != "static":
            continue
        j = test.joint
        i = j - 1
        dyn = next(t for t in plan.tests if t.joint == j and t.kind == "dynamic")
        steps = int(round(abs(test.motion.span_rad) / np.radians(plan.static.step_deg)))
        a = acc[j]
        out.append(
            f"{j:>5} {np.degrees(plan.q_ref[i]):>11.2f} "
            f"{np.degrees(m.vertical_angle_rad[i]):>19.1f} "
            f"{m.axis_distance_m[i]:>14.3f} {np.degrees(m.room_rad[i]):>10.0f} "
            f"{f'{steps} x {plan.static.step_deg:g} deg':>15} "
            f"{np.degrees(dyn.motion.span_rad):>+13.1f} {1e3 * a.direction_std_rad:>15.4f} "
            f"{1e3 * a.point_std_m:>14.4f}"
        )
    tested = np.array(sorted(acc)) - 1
    v, d, r = (m.vertical_angle_rad[tested], m.axis_distance_m[tested], m.room_rad[tested])
    out.append(
        f"smallest margins: {np.degrees(v.min()):.1f} deg from vertical (joint "
        f"{tested[v.argmin()] + 1}; minimum {plan.minima['vertical_angle_deg']:g}), "
        f"{d.min():.3f} m triad to axis (joint {tested[d.argmin()] + 1}; minimum "
        f"{plan.minima['axis_distance_m']:g}), {np.degrees(r.min()):.0f} deg of room (joint "
        f"{tested[r.argmin()] + 1}; minimum {plan.minima['room_deg']:g})"
    )
    out.append(
        f"accuracy: white noise only, {plan.noise_density * 1e6:.1f} um/s^2/sqrt(Hz) at "
        f"{plan.accel_rate_hz:g} Hz ({plan.noise_std * 1e3:.3f} mm/s^2 a sample), "
        f"{plan.static.collect_s:g} s still per step; bias, scale and temperature errors add to it"
    )
    total = sum(t.t[-1] for t in plan.tests)
    out.append(
        f"{len(plan.tests)} tests, {total:.0f} s commanded at {plan.controller_rate_hz:g} Hz"
    )
    return "\n".join(out)


def _floats(text, what, count=None):
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{what} expects comma-separated numbers, got {text!r}") from None
    if count is not None and len(values) != count:
        raise ValueError(f"{what} expects {count} numbers, got {len(values)}")
    return values


def add_arguments(parser) -> None:
    s, d = StaticTestConfig(), DynamicTestConfig()
    parser.add_argument(
        "--out", required=True, help="plan folder to write (must not exist or be empty)"
    )
    parser.add_argument(
        "--nominal", help="DH model YAML (triadcal-dh/1) of the arm; default: the Sarcos-like arm"
    )
    parser.add_argument("--joints", help="joints to test, e.g. 1,2 (default: all)")
    parser.add_argument(
        "--reference-deg", help="q_ref in deg, one per joint (default: searched from the model)"
    )
    parser.add_argument(
        "--amplitude-deg",
        type=float,
        default=d.max_span_deg,
        help=f"dynamic test: theta_s of eq. 11, at most (deg; default {d.max_span_deg:g})",
    )
    parser.add_argument(
        "--f0-hz",
        type=float,
        default=d.frequency_hz,
        help=f"dynamic test: f0 of eq. 11 (Hz; default {d.frequency_hz:g})",
    )
    parser.add_argument(
        "--cycles", type=int, default=d.cycles, help=f"dynamic test: cycles (default {d.cycles})"
    )
    parser.add_argument(
        "--static-step-deg",
        type=float,
        default=s.step_deg,
        help=f"static test: step between still positions (deg; default {s.step_deg:g})",
    )
    parser.add_argument(
        "--static-span-deg",
        type=float,
        default=s.max_span_deg,
        help=f"static test: largest angle turned (deg; default {s.max_span_deg:g})",
    )
    parser.add_argument(
        "--dwell-s",
        type=float,
        default=s.settle_s,
        help=f"static test: wait after each step before collecting (s; default {s.settle_s:g})",
    )
    parser.add_argument(
        "--collect-s",
        type=float,
        default=s.collect_s,
        help=f"static test: collection time at each position (s; default {s.collect_s:g})",
    )
    parser.add_argument(
        "--move-s",
        type=float,
        default=s.move_s,
        help=f"static test: duration of each step's ramp (s; default {s.move_s:g})",
    )
    parser.add_argument(
        "--max-steps",
        type=int,
        default=0,
        help="static test: at most this many steps (0: no limit)",
    )
    parser.add_argument(
        "--rate-hz",
        type=float,
        default=CONTROLLER_RATE_HZ,
        help=f"controller rate of the command files (Hz; default {CONTROLLER_RATE_HZ:g})",
    )
    parser.add_argument(
        "--accel-rate-hz",
        type=float,
        default=ACCEL_RATE_HZ,
        help=f"triad sampling rate, for the prediction (Hz; default {ACCEL_RATE_HZ:g})",
    )
    parser.add_argument(
        "--noise-density",
        type=float,
        default=QA700_NOISE_DENSITY,
        help="triad white-noise density, m/s^2/sqrt(Hz) (default: the QA700's, "
        f"{QA700_NOISE_DENSITY:.3g})",
    )
    parser.add_argument("--sensor-name", default="QA700 triad", help="free text for campaign.yaml")
    parser.add_argument(
        "--percussion-offset-m",
        type=float,
        default=PERCUSSION_OFFSET,
        help=f"the triad's d (m; default {PERCUSSION_OFFSET})",
    )
    parser.add_argument(
        "--local-gravity",
        type=float,
        default=STANDARD_GRAVITY,
        help=f"|g| where the arm stands (m/s^2; default {STANDARD_GRAVITY})",
    )
    parser.add_argument(
        "--min-vertical-deg",
        type=float,
        default=MIN_VERTICAL_ANGLE_DEG,
        help="q_ref search: smallest angle of an axis from vertical "
        f"(deg; default {MIN_VERTICAL_ANGLE_DEG:g})",
    )
    parser.add_argument(
        "--min-distance-m",
        type=float,
        default=MIN_AXIS_DISTANCE_M,
        help=f"q_ref search: smallest triad-to-axis distance (m; default {MIN_AXIS_DISTANCE_M:g})",
    )
    parser.add_argument(
        "--min-room-deg",
        type=float,
        default=MIN_ROOM_DEG,
        help=f"q_ref search: smallest room for the tests (deg; default {MIN_ROOM_DEG:g})",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the q_ref search")
    parser.add_argument("--force", action="store_true", help="replace a non-empty --out folder")


def run(args) -> int:
    try:
        model = load_model(args.nominal) if args.nominal else nominal_model()
        positive = {
            "--amplitude-deg": args.amplitude_deg,
            "--f0-hz": args.f0_hz,
            "--cycles": args.cycles,
            "--static-step-deg": args.static_step_deg,
            "--static-span-deg": args.static_span_deg,
            "--dwell-s": args.dwell_s,
            "--collect-s": args.collect_s,
            "--move-s": args.move_s,
            "--rate-hz": args.rate_hz,
            "--accel-rate-hz": args.accel_rate_hz,
            "--noise-density": args.noise_density,
            "--local-gravity": args.local_gravity,
        }
        for flag, value in positive.items():
            if not value > 0:
                raise ValueError(f"{flag} must be positive, got {value}")
        static = StaticTestConfig(
            step_deg=args.static_step_deg,
            max_span_deg=args.static_span_deg,
            move_s=args.move_s,
            settle_s=args.dwell_s,
            collect_s=args.collect_s,
            max_steps=args.max_steps,
        )
        dynamic = DynamicTestConfig(
            frequency_hz=args.f0_hz, max_span_deg=args.amplitude_deg, cycles=args.cycles
        )
        q_ref = None
        if args.reference_deg:
            q_ref = np.radians(_floats(args.reference_deg, "--reference-deg", model.n))
        joints = [int(x) for x in _floats(args.joints, "--joints")] if args.joints else None
        plan = build_plan(
            model,
            static=static,
            dynamic=dynamic,
            joints=joints,
            q_ref=q_ref,
            controller_rate_hz=args.rate_hz,
            accel_rate_hz=args.accel_rate_hz,
            noise_density=args.noise_density,
            min_vertical_angle_deg=args.min_vertical_deg,
            min_axis_distance_m=args.min_distance_m,
            min_room_deg=args.min_room_deg,
            seed=args.seed,
            sensor={
                "name": args.sensor_name,
                "percussion_offset_m": args.percussion_offset_m,
                "local_gravity_m_s2": args.local_gravity,
            },
        )
        write_plan(plan, args.out, force=args.force)
    except (ModelFormatError, OutputExistsError, ValueError) as exc:
        print(f"triadcal plan: {exc}", file=sys.stderr)
        return 2
    print(format_plan(plan))
    print(f"plan written to {os.path.abspath(args.out)}")
    return 0
