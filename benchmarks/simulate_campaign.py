"""Simulate a full campaign and print simulated seconds, wall seconds and the
real-time factor per test, per kind of test (static, dynamic: simulated s
over the tests' own wall s, i.e. per core) and overall.

    python -m benchmarks.simulate_campaign [--scenario default] [--jobs N] [--out DIR]

Target (the project's issue on the rig speed): the whole ``default``
campaign (7 joints x 2 tests, about 4,100 simulated s) in at most 60 s wall
on a 2-core machine. The machine's load average is printed before and after:
other work on the cores slows every figure.
"""

import argparse
import os
import shutil
import sys
import tempfile
import time

from triadcal.diagrams.campaign_runner import run_campaign
from triadcal.diagrams.scenario import load_scenario, with_overrides


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="default")
    parser.add_argument(
        "--jobs", type=int, help="processes (default: the runner's, twice the cores)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--joints", default="", help="e.g. 1,2 (default all)")
    parser.add_argument(
        "--out", help="keep the campaign here (default: a temporary folder, deleted)"
    )
    args = parser.parse_args()
    scenario = with_overrides(load_scenario(args.scenario), seed=args.seed)
    joints = [int(j) for j in args.joints.split(",")] if args.joints else None
    tmp = None
    out = args.out
    if out is None:
        tmp = tempfile.mkdtemp(prefix="triadcal-bench-")
        out = os.path.join(tmp, "campaign")
    print(f"before: {_load()}")
    start = time.perf_counter()
    summary = run_campaign(scenario, out, joints=joints, jobs=args.jobs, force=True)
    wall = time.perf_counter() - start
    print(f"after: {_load()}")
    print(
        f"scenario {args.scenario}, {len(summary.tests)} tests, {summary.jobs} processes, "
        f"{os.cpu_count()} cores"
    )
    print(
        f"{'test':<16} {'simulated s':>12} {'wall s':>8} {'x real time':>12} "
        f"{'CPU s':>8} {'x per CPU s':>12}"
    )
    cpu = summary.cpu_s
    for name, sim_s, wall_s in summary.tests:
        print(
            f"{name:<16} {sim_s:12.1f} {wall_s:8.1f} {sim_s / wall_s:12.1f} "
            f"{cpu[name]:8.1f} {sim_s / cpu[name]:12.1f}"
        )
    for kind in ("static", "dynamic"):
        rows = [t for t in summary.tests if t[0].endswith(f"_{kind}")]
        if rows:
            sim_s, wall_s = sum(t[1] for t in rows), sum(t[2] for t in rows)
            cpu_s = sum(cpu[t[0]] for t in rows)
            print(
                f"{kind} tests: {sim_s:.0f} simulated s in {wall_s:.1f} s of their own wall, "
                f"{cpu_s:.1f} CPU s (real-time factor per core {sim_s / wall_s:.1f} by wall, "
                f"{sim_s / cpu_s:.1f} by CPU)"
            )
    cores = min(summary.jobs, os.cpu_count() or 1)
    per_core = summary.simulated_s / (wall * cores)
    print(
        f"total: {summary.simulated_s:.0f} simulated s in {wall:.1f} s wall "
        f"(real-time factor {summary.simulated_s / wall:.1f} overall, {per_core:.1f} per core)"
    )
    print(
        f"simulation CPU: {sum(cpu.values()):.1f} s in all, "
        f"{sum(cpu.values()) / cores:.1f} s a core on {cores} cores"
    )
    if tmp:
        shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
