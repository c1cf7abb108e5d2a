"""``triadcal demo``: simulate the default scenario into a fresh folder,
identify it, print the per-joint table and the end-point error, and say
where the report is."""

import os
import time

from triadcal.diagrams.campaign_runner import run_campaign
from triadcal.diagrams.scenario import load_scenario, scenario_names
from triadcal.identification.calibrate import calibrate, write_calibration_folder
from triadcal.identification.identify import METHODS
from triadcal.identify_command import print_summary


def fresh_folder(base: str) -> str:
    """``base``, or ``base-2``, ``base-3``, ... : the first that does not exist."""
    candidate, k = base, 1
    while os.path.exists(candidate):
        k += 1
        candidate = f"{base}-{k}"
    return candidate


def add_arguments(parser) -> None:
    parser.add_argument(
        "--scenario",
        default="default",
        help=f"scenario to simulate ({', '.join(scenario_names())} or a YAML file)",
    )
    parser.add_argument(
        "--out",
        default="triadcal-demo",
        help="base name of the demo folder; a fresh one is made beside it (default triadcal-demo)",
    )
    parser.add_argument(
        "--method", choices=METHODS, default="campaign", help="centre-of-rotation method"
    )
    parser.add_argument("--seed", type=int, help="noise seed (default: the scenario's)")
    parser.add_argument(
        "--jobs", type=int, help="parallel simulation processes (default: twice the cores)"
    )


def run(args) -> int:
    start = time.perf_counter()
    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        from triadcal.diagrams.scenario import with_overrides

        scenario = with_overrides(scenario, seed=args.seed)
    folder = fresh_folder(args.out)
    campaign_dir = os.path.join(folder, "campaign")
    calibration_dir = os.path.join(folder, "calibration")
    print(f"triadcal demo: simulating the '{scenario.name}' scenario into {campaign_dir}")
    summary = run_campaign(scenario, campaign_dir, jobs=args.jobs)
    print(
        f"  {len(summary.tests)} tests, {summary.simulated_s:.0f} simulated s "
        f"in {summary.wall_s:.0f} s"
    )
    print(f"identifying with the '{args.method}' method")
    result = calibrate(campaign_dir, method=args.method)
    write_calibration_folder(result, calibration_dir)
    print()
    print_summary(result)
    print()
    print(f"report: {os.path.join(calibration_dir, 'report.md')}")
    print(f"calibration: {os.path.join(calibration_dir, 'calibration.json')}")
    print(f"done in {time.perf_counter() - start:.0f} s")
    return 0
