"""``triadcal simulate``: simulate a scenario and write a campaign folder."""

import sys

from triadcal.diagrams.campaign_runner import run_campaign
from triadcal.diagrams.plan_runner import run_plan
from triadcal.diagrams.scenario import ScenarioError, load_scenario, scenario_names, with_overrides
from triadcal.formats.atomic import OutputExistsError
from triadcal.formats.plan import PlanFormatError


def parse_joints(text: str) -> list:
    """'1,2,5' -> [1, 2, 5]."""
    try:
        joints = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(
            f"--joints expects comma-separated joint numbers like 1,2; got {text!r}"
        ) from None
    if not joints:
        raise ValueError("--joints is empty")
    return joints


def add_arguments(parser) -> None:
    parser.add_argument(
        "--scenario",
        default="default",
        help=f"shipped scenario name ({', '.join(scenario_names())}) or a scenario YAML file",
    )
    parser.add_argument(
        "--out", required=True, help="campaign folder to write (must not exist or be empty)"
    )
    parser.add_argument(
        "--plan",
        help="plan folder from 'triadcal plan': run its commanded tests from its q_ref "
        "(the scenario gives the robot, triad and rates)",
    )
    parser.add_argument("--seed", type=int, help="noise seed (default: the scenario's)")
    parser.add_argument("--joints", help="joints to test, e.g. 1,2 (default: all)")
    parser.add_argument("--jobs", type=int, help="parallel processes (default: twice the cores)")
    parser.add_argument("--force", action="store_true", help="replace a non-empty --out folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="watch the arm in Drake's Meshcat (a local web page; tests run one at a time)",
    )


def run(args) -> int:
    try:
        scenario = load_scenario(args.scenario)
        if args.seed is not None:
            scenario = with_overrides(scenario, seed=args.seed)
        joints = parse_joints(args.joints) if args.joints else None
        if args.plan:
            if args.meshcat:
                raise ValueError("--meshcat is not available with --plan")
            summary = run_plan(
                scenario,
                args.plan,
                args.out,
                joints=joints,
                jobs=args.jobs,
                force=args.force,
                progress=not args.quiet,
            )
        else:
            meshcat = None
            if args.meshcat:
                from pydrake.geometry import StartMeshcat

                meshcat = StartMeshcat()
            summary = run_campaign(
                scenario,
                args.out,
                joints=joints,
                jobs=args.jobs,
                force=args.force,
                progress=not args.quiet,
                meshcat=meshcat,
            )
    except (ScenarioError, OutputExistsError, PlanFormatError, ValueError) as exc:
        print(f"triadcal simulate: {exc}", file=sys.stderr)
        return 2
    print(
        f"campaign written to {summary.folder}: {len(summary.tests)} tests, "
        f"{summary.simulated_s:.0f} simulated s in {summary.wall_s:.1f} s wall "
        f"on {summary.jobs} processes"
    )
    return 0
