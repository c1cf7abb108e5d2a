"""Rehearse a calibration plan in simulation: every test of a plan folder
(``formats/plan.py``, written by ``triadcal plan``) run in the calibration
rig with the plan's commanded trajectory as the rig's command, from the
plan's q_ref, written as a campaign folder.

The command files hold the commanded angles at the controller rate; the
rig's command is the cubic Hermite curve through those samples (rates by
central differences), with the runs where the joint holds still reduced to
their ends. Feed-forward, servo sizing, noise seeds and the campaign files
are those of :mod:`triadcal.diagrams.campaign_runner`.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from triadcal.diagrams.calibration_rig import RigOptions, simulate_rig
from triadcal.diagrams.campaign_runner import (
    TRIAD_KINEMATICS,
    CampaignSummary,
    PlannedTest,
    _Progress,
    campaign_truth,
    held_configuration,
    noise_seed,
    scenario_rig,
    scenario_true_model,
    servo_params_for_campaign,
)
from triadcal.diagrams.motion_plans import JointMotion
from triadcal.diagrams.scenario import Scenario, ScenarioError
from triadcal.formats.atomic import check_output_folder, install_folder, temporary_folder_beside
from triadcal.formats.campaign import write_campaign_yaml, write_test_files
from triadcal.formats.campaign_data import TestEntry, TestRecord
from triadcal.formats.plan import command_path, read_command, read_plan
from triadcal.formats.truth import TRUTH_FILE, write_truth
from triadcal.systems.triaxial_accelerometer import sensor_frame_rotation

#: Commanded angles of a held joint may differ from q_ref by this much (rad)
#: (the command files are rounded to 1e-9 rad).
HOLD_TOLERANCE_RAD = 1e-8


def motion_from_command(t, q, joint_index: int, q_ref, source: str = "command") -> JointMotion:
    """The joint's commanded motion from a command file's samples.

    Parameters
    ----------
    t : ndarray, shape (N,)
        s, from 0, increasing.
    q : ndarray, shape (N, n)
        Commanded angles, rad.
    joint_index : int
        0-based joint under test.
    q_ref : ndarray, shape (n,)
        rad; every other joint must be commanded to hold it.
    source : str
        Named in errors.

    Returns
    -------
    JointMotion
        Cubic Hermite through the samples (rates by central differences,
        zero where the joint holds), from t = 0.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    q_ref = np.asarray(q_ref, dtype=float)
    if abs(t[0]) > 1e-12:
        raise ValueError(f"{source}: the command must start at t = 0, not {t[0]}")
    held = np.delete(np.arange(q.shape[1]), joint_index)
    off = np.abs(q[:, held] - q_ref[held])
    if off.max(initial=0.0) > HOLD_TOLERANCE_RAD:
        row, col = np.unravel_index(np.argmax(off), off.shape)
        raise ValueError(
            f"{source}: line {row + 2}, column q{held[col] + 1}: a held joint is commanded "
            f"{off[row, col]:.3g} rad away from q_ref (only joint {joint_index + 1} may move)"
        )
    if abs(q[0, joint_index] - q_ref[joint_index]) > HOLD_TOLERANCE_RAD:
        raise ValueError(f"{source}: line 2: the test must start at q_ref")
    x = q[:, joint_index]
    rate = np.gradient(x, t)
    same = np.diff(x) == 0.0
    same_prev = np.concatenate([[False], same])
    same_next = np.concatenate([same, [False]])
    interior = same_prev & same_next
    # A still run's ends hold too: a central difference there would bend the
    # cubic across the whole run.
    rate[same_prev | same_next] = 0.0
    # Keep every moving sample and the two ends of each still run.
    keep = ~interior
    keep[0] = keep[-1] = True
    trajectory = PiecewisePolynomial.CubicHermite(t[keep], x[keep][None, :], rate[keep][None, :])
    return JointMotion(trajectory, float(t[-1]), float(x[np.argmax(np.abs(x - x[0]))] - x[0]))


def _run_plan_test(args):
    """Worker: simulate one planned test and write its two files."""
    scenario, spec_fields, t, q, q_start, servo_params, folder = args
    name, joint, kind, seed = spec_fields
    model = scenario_true_model(scenario)
    motion = motion_from_command(t, q, joint - 1, q_start, f"{name}.command.csv")
    spec = PlannedTest(name, joint, kind, motion, seed)
    options = RigOptions(
        coupling_feedforward_fraction=scenario.coupling_feedforward_fraction,
        triad_kinematics=TRIAD_KINEMATICS[kind],
    )
    rig = scenario_rig(scenario, model, servo_params, q_start, spec, options)
    t0 = time.perf_counter()
    logs = simulate_rig(rig, q_start=q_start, seed=seed)
    wall = time.perf_counter() - t0
    write_test_files(
        folder,
        TestRecord(
            name=name,
            joint=joint,
            kind=kind,
            t_accel=logs.t_accel,
            accel=logs.accel,
            temperature=logs.temperature,
            t_joints=logs.t_joints,
            counts=logs.counts,
        ),
    )
    return name, motion.duration_s, wall


def _planned_tests(scenario, model, plan_dir, joints):
    """The plan's header, the tests to run, their specs and commands (t, q
    shifted to start where the simulated arm starts), and that start (rad)."""
    header = read_plan(plan_dir)
    robot = header.robot
    if robot.joints != model.n:
        raise ScenarioError(
            f"{plan_dir}: the plan has {robot.joints} joints, the simulated robot {model.n}"
        )
    if not np.array_equal(robot.counts_per_revolution, model.counts_per_revolution):
        raise ScenarioError(
            f"{plan_dir}: robot.counts_per_revolution {robot.counts_per_revolution.tolist()} "
            f"differs from the simulated encoders' {model.counts_per_revolution.tolist()}"
        )
    if scenario.reference_degrees() is not None:
        raise ScenarioError(
            f"{plan_dir}: the plan gives q_ref; the scenario's q_ref_deg would be ignored "
            "(leave it empty to rehearse a plan)"
        )
    ref = np.asarray(robot.reference_counts, dtype=np.int64)
    q_start = held_configuration(scenario, model, ref)
    q_ref = 2 * np.pi * ref / model.counts_per_revolution
    tests = [e for e in header.tests if not joints or e.joint in joints]
    if not tests:
        raise ScenarioError(f"{plan_dir}: no test of joints {joints} in the plan")
    specs, commands = [], {}
    for e in tests:
        path = command_path(plan_dir, e.name)
        t, q = read_command(path, model.n)
        # The command is relative to q_ref; the simulated arm starts where
        # it is held within q_ref's count (held_configuration).
        q = q - q_ref + q_start
        commands[e.name] = (t, q)
        motion = motion_from_command(t, q, e.joint - 1, q_start, os.path.basename(path))
        seed = noise_seed(scenario.seed, e.joint, e.kind)
        specs.append(PlannedTest(e.name, e.joint, e.kind, motion, seed))
    return header, tests, specs, commands, q_start


def _failed(name, exc):
    reason = str(exc).rstrip(".")
    return ScenarioError(
        f"{name}: the simulated rig failed ({reason}). The simulated servo is sized for the "
        "commanded configurations and may not hold every arm pose; try another q_ref "
        "(--reference-deg or --seed of triadcal plan) or a smaller span"
    )


def _run_all(work, jobs, progress):
    """Run the workers (in parallel processes when jobs > 1): {name: (sim s, wall s)}."""
    bar = _Progress(len(work), progress)
    results = {}
    if jobs == 1:
        for item in work:
            try:
                name, sim_s, wall = _run_plan_test(item)
            except RuntimeError as exc:
                raise _failed(item[1][0], exc) from None
            results[name] = (sim_s, wall)
            bar.step(name)
        return results
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = {pool.submit(_run_plan_test, w): w[1][0] for w in work}
        for future in as_completed(futures):
            try:
                name, sim_s, wall = future.result()
            except RuntimeError as exc:
                for other in futures:
                    other.cancel()
                raise _failed(futures[future], exc) from None
            results[name] = (sim_s, wall)
            bar.step(name)
    return results


def run_plan(
    scenario: Scenario,
    plan_dir,
    out_dir,
    *,
    joints=None,
    jobs=None,
    force: bool = False,
    progress: bool = True,
) -> CampaignSummary:
    """Simulate every test of the plan folder ``plan_dir`` (of ``joints``,
    1-based, default all) on the true robot and rig of ``scenario``, and
    write the campaign folder ``out_dir``: the plan's campaign.yaml (with a
    ``simulation`` block), the logs and truth.yaml."""
    start = time.perf_counter()
    out_dir = os.path.abspath(out_dir)
    check_output_folder(out_dir, force)
    model = scenario_true_model(scenario)
    header, tests, specs, commands, q_start = _planned_tests(scenario, model, plan_dir, joints)
    servo_params = servo_params_for_campaign(model, q_start, specs, scenario.plant_time_step_s)
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(specs)))
    tmp = temporary_folder_beside(out_dir)
    try:
        work = [
            (scenario, (s.name, s.joint, s.kind, s.seed), *commands[s.name], q_start)
            + (servo_params, tmp)
            for s in sorted(specs, key=lambda s: -s.motion.duration_s)
        ]
        results = _run_all(work, jobs, progress)
        triad = scenario.triad_params()
        truth = campaign_truth(
            model, q_start, triad.percussion_offset, sensor_frame_rotation(triad)
        )
        write_truth(os.path.join(tmp, TRUTH_FILE), truth)
        # campaign.yaml last (a folder without it is no campaign): the plan's,
        # its extra keys kept, with the tests run and how they were simulated.
        keys = ("format", "robot", "sensor", "tests")
        extra = {k: v for k, v in header.raw.items() if k not in keys}
        extra["simulation"] = {
            "scenario": scenario.name,
            "seed": int(scenario.seed),
            "true_robot": model.name,
            "triad_preset": scenario.triad_label(),
            "plan": os.path.basename(os.path.normpath(os.fspath(plan_dir))),
            **scenario.simulation_record(),
        }
        entries = [TestEntry(e.name, e.joint, e.kind) for e in tests]
        write_campaign_yaml(tmp, header.robot, header.sensor, entries, extra)
        install_folder(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    done = [(s.name, *results[s.name]) for s in specs]
    return CampaignSummary(
        out_dir, done, sum(x[1] for x in done), time.perf_counter() - start, jobs
    )
