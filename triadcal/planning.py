"""A calibration plan: q_ref, the commanded tests and their predicted accuracy.

What ``triadcal plan`` builds and writes (docs/calibrating-your-arm.md): q_ref
searched within the joint limits (``triadcal.kinematics.reference_search``) or
given, the paper's static steps and eq. 11 motion for each tested joint
(``triadcal.diagrams.motion_plans``) sampled at the controller rate, and the
white-noise accuracy of each joint's line
(``triadcal.plan_accuracy``). The folder's layout is
``formats/plan.py``'s. Angles in rad (deg where named), lengths in m, times
in s.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from dataclasses import dataclass, field

import numpy as np

from triadcal.diagrams.motion_plans import (
    DynamicTestConfig,
    JointMotion,
    StaticTestConfig,
    arm_trajectory,
    dynamic_motion,
    static_motion,
)
from triadcal.formats.atomic import (
    check_output_folder,
    install_folder,
    temporary_folder_beside,
    write_text_atomic,
)
from triadcal.formats.campaign import write_campaign_yaml
from triadcal.formats.campaign_data import RobotInfo, SensorInfo, TestEntry
from triadcal.formats.dh_model import model_to_yaml
from triadcal.formats.plan import command_path, write_command
from triadcal.kinematics.dh import DHModel
from triadcal.kinematics.lines import joint_lines_in_s0
from triadcal.kinematics.reference_search import (
    MIN_AXIS_DISTANCE_M,
    MIN_ROOM_DEG,
    MIN_VERTICAL_ANGLE_DEG,
    ReferenceMargins,
    choose_reference,
    reference_margins,
)
from triadcal.plan_accuracy import (
    DynamicMotion,
    JointGeometry,
    PredictedAccuracy,
    StillWindows,
    dynamic_fit_samples,
    predict_joint_accuracy,
    white_noise_std,
)
from triadcal.systems.arm_plant import STANDARD_GRAVITY_M_S2
from triadcal.systems.triaxial_accelerometer_params import (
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


@dataclass(frozen=True)
class PlanOptions:
    """Everything a plan is made of besides the model, the joints and q_ref."""

    static: StaticTestConfig = field(default_factory=StaticTestConfig)
    dynamic: DynamicTestConfig = field(default_factory=DynamicTestConfig)
    # Rate of the command files (Hz).
    controller_rate_hz: float = CONTROLLER_RATE_HZ
    # The triad, for the prediction: sampling rate (Hz) and white-noise
    # density (m/s^2/sqrt(Hz); default the QA700's).
    accel_rate_hz: float = ACCEL_RATE_HZ
    noise_density: float = QA700_NOISE_DENSITY
    # q_ref search minima (deg, m, deg) and seed.
    min_vertical_angle_deg: float = MIN_VERTICAL_ANGLE_DEG
    min_axis_distance_m: float = MIN_AXIS_DISTANCE_M
    min_room_deg: float = MIN_ROOM_DEG
    seed: int = 0
    # The sensor block of campaign.yaml (m, m, m/s^2).
    sensor_name: str = "QA700 triad"
    # The ROS JointState names of q1..qn, recorded for triadcal import-ros
    # (empty: not recorded; import-ros then expects joint1..jointn).
    joint_names: tuple = ()
    percussion_offset_m: float = PERCUSSION_OFFSET
    percussion_offset_std_m: float = PERCUSSION_OFFSET_STD
    local_gravity_m_s2: float = STANDARD_GRAVITY_M_S2

    def minima(self) -> dict:
        """The q_ref minima, as written in the plan block."""
        return {
            "vertical_angle_deg": float(self.min_vertical_angle_deg),
            "axis_distance_m": float(self.min_axis_distance_m),
            "room_deg": float(self.min_room_deg),
        }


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
    """A calibration plan: q_ref (rad) and its counts, its margins and
    whether they meet the minima, whether it was searched, the tests, the
    predicted accuracy per tested joint, the options and the per-sample
    noise (m/s^2) of the prediction."""

    model: DHModel
    q_ref: np.ndarray
    reference_counts: np.ndarray
    margins: ReferenceMargins
    feasible: bool
    searched: bool
    tests: list
    accuracy: list
    options: PlanOptions
    noise_std: float


def _still_angles(motion: JointMotion, config: StaticTestConfig) -> np.ndarray:
    """Angles (rad from q_ref) of the still positions of a static test."""
    step = np.radians(config.step_deg)
    steps = int(round(abs(motion.span_rad) / step))
    return np.sign(motion.span_rad) * step * np.arange(steps + 1)


def predicted_accuracy(model, q_ref, joint, motions, options, noise_std) -> PredictedAccuracy:
    """White-noise accuracy of one joint's line for its planned motions
    (``motions``: {"static": JointMotion, "dynamic": JointMotion}): still
    windows counted as the collection time only, the dynamic test at the
    triad rate."""
    line = joint_lines_in_s0(model, q_ref)[joint - 1]
    T_ws0 = model.base_matrix @ model.forward_kinematics(q_ref)
    rest_force = T_ws0[:3, :3].T @ np.array([0.0, 0.0, options.local_gravity_m_s2])
    angles = _still_angles(motions["static"], options.static)
    traj = motions["dynamic"].trajectory
    rate = options.accel_rate_hz
    t = np.arange(int(np.floor(motions["dynamic"].duration_s * rate)) + 1) / rate
    start = options.dynamic.rest_before_s
    stop = start + options.dynamic.cycles / options.dynamic.frequency_hz
    t = t[dynamic_fit_samples(t, start, stop)]
    theta, omega, alpha, jerk = (
        traj.derivative(k).vector_values(t)[0] if k else traj.vector_values(t)[0] for k in range(4)
    )
    return predict_joint_accuracy(
        joint,
        JointGeometry(line.direction, line.point, rest_force),
        StillWindows(angles, np.full(angles.size, np.floor(options.static.collect_s * rate))),
        DynamicMotion(t, omega, alpha, jerk=jerk, theta=theta - q_ref[joint - 1]),
        noise_std=noise_std,
        percussion_offset_m=options.percussion_offset_m,
    )


def _reference(model, options, joints, q_ref):
    """(q_ref rad, counts, margins, feasible, searched) for the tested joints."""
    searched = q_ref is None
    if searched:
        q_ref, _, _ = choose_reference(
            model,
            joints=joints,
            min_vertical_angle_deg=options.min_vertical_angle_deg,
            min_axis_distance_m=options.min_axis_distance_m,
            min_room_deg=options.min_room_deg,
            seed=options.seed,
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
    tested = np.array(joints) - 1
    # Rounding q_ref to whole counts moves it by up to half a count.
    slack = np.pi / cpr.min()
    feasible = bool(
        np.all(
            margins.vertical_angle_rad[tested] >= np.radians(options.min_vertical_angle_deg) - slack
        )
        and np.all(margins.axis_distance_m[tested] >= options.min_axis_distance_m - 2.0 * slack)
        and np.all(margins.room_rad[tested] >= np.radians(options.min_room_deg) - slack)
    )
    return q_ref, counts, margins, feasible, searched


def build_plan(model: DHModel, options: PlanOptions, *, joints=None, q_ref=None) -> Plan:
    """The plan for ``model``: q_ref (rad; searched when None), the tests of
    ``joints`` (1-based, default all) and their predicted accuracy."""
    joints = sorted(joints or range(1, model.n + 1))
    for j in joints:
        if not 1 <= j <= model.n:
            raise ValueError(f"joint {j} is not in 1..{model.n}")
    q_ref, counts, margins, feasible, searched = _reference(model, options, joints, q_ref)
    noise_std = white_noise_std(options.noise_density, options.accel_rate_hz)
    rate = options.controller_rate_hz
    tests, accuracy = [], []
    for j in joints:
        rng = model.joints[j - 1].range
        motions = {
            "static": static_motion(q_ref[j - 1], rng, options.static),
            "dynamic": dynamic_motion(q_ref[j - 1], rng, options.dynamic),
        }
        for kind, motion in motions.items():
            t = np.arange(int(np.floor(motion.duration_s * rate + 1e-9)) + 1) / rate
            q = arm_trajectory(q_ref, j - 1, motion).vector_values(t).T
            tests.append(CommandedTest(f"joint{j}_{kind}", j, kind, motion, t, q))
        accuracy.append(predicted_accuracy(model, q_ref, j, motions, options, noise_std))
    return Plan(
        model, q_ref, counts, margins, feasible, searched, tests, accuracy, options, noise_std
    )


def _round(x, digits=6):
    return [round(float(v), digits) for v in np.atleast_1d(x)]


def plan_block(plan: Plan) -> dict:
    """The ``plan:`` block of the plan's campaign.yaml."""
    m = plan.margins
    return {
        "reference_deg": _round(np.degrees(plan.q_ref)),
        "reference_searched": plan.searched,
        "controller_rate_hz": plan.options.controller_rate_hz,
        "static": dataclasses.asdict(plan.options.static),
        "dynamic": dataclasses.asdict(plan.options.dynamic),
        "minima": plan.options.minima(),
        "minima_met": plan.feasible,
        "margins": {
            "vertical_angle_deg": _round(np.degrees(m.vertical_angle_rad), 3),
            "axis_distance_m": _round(m.axis_distance_m, 4),
            "room_deg": _round(np.degrees(m.room_rad), 3),
        },
        "prediction": {
            "assumptions": (
                "white noise only (triadcal/plan_accuracy.py); still windows counted "
                "as the collection time"
            ),
            "noise_density_m_s2_per_sqrt_hz": plan.options.noise_density,
            "accel_rate_hz": plan.options.accel_rate_hz,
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
        **({"joint_names": list(plan.options.joint_names)} if plan.options.joint_names else {}),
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
                name=plan.options.sensor_name,
                percussion_offset_m=plan.options.percussion_offset_m,
                percussion_offset_std_m=plan.options.percussion_offset_std_m,
                local_gravity_m_s2=plan.options.local_gravity_m_s2,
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
        steps = int(round(abs(test.motion.span_rad) / np.radians(plan.options.static.step_deg)))
        a = acc[j]
        out.append(
            f"{j:>5} {np.degrees(plan.q_ref[i]):>11.2f} "
            f"{np.degrees(m.vertical_angle_rad[i]):>19.1f} "
            f"{m.axis_distance_m[i]:>14.3f} {np.degrees(m.room_rad[i]):>10.0f} "
            f"{f'{steps} x {plan.options.static.step_deg:g} deg':>15} "
            f"{np.degrees(dyn.motion.span_rad):>+13.1f} {1e3 * a.direction_std_rad:>15.4f} "
            f"{1e3 * a.point_std_m:>14.4f}"
        )
    tested = np.array(sorted(acc)) - 1
    v, d, r = (m.vertical_angle_rad[tested], m.axis_distance_m[tested], m.room_rad[tested])
    o, minima = plan.options, plan.options.minima()
    out.append(
        f"smallest margins: {np.degrees(v.min()):.1f} deg from vertical (joint "
        f"{tested[v.argmin()] + 1}; minimum {minima['vertical_angle_deg']:g}), "
        f"{d.min():.3f} m triad to axis (joint {tested[d.argmin()] + 1}; minimum "
        f"{minima['axis_distance_m']:g}), {np.degrees(r.min()):.0f} deg of room (joint "
        f"{tested[r.argmin()] + 1}; minimum {minima['room_deg']:g})"
    )
    out.append(
        f"accuracy: white noise only, {o.noise_density * 1e6:.1f} um/s^2/sqrt(Hz) at "
        f"{o.accel_rate_hz:g} Hz ({plan.noise_std * 1e3:.3f} mm/s^2 a sample), "
        f"{o.static.collect_s:g} s still per step; bias, scale and temperature errors add to it"
    )
    total = sum(t.t[-1] for t in plan.tests)
    out.append(f"{len(plan.tests)} tests, {total:.0f} s commanded at {o.controller_rate_hz:g} Hz")
    return "\n".join(out)
