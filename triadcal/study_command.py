"""``triadcal study``: Monte Carlo trials of simulate + identify + validate
over a design grid of scenario keys and fit options (``fit.KEY``), on Dask."""

import signal
import sys

from triadcal.dataclass_keys import ScenarioKeyError, split_values
from triadcal.diagrams.scenario import ScenarioError, scenario_names
from triadcal.fit_options import FitOptionsError, fit_option_entries, set_fit_option
from triadcal.identification.campaign.options import CampaignFitOptions
from triadcal.identification.identify import METHODS
from triadcal.study import StudyFolderError, run_study
from triadcal.study_spec import (
    FIT_KEY_PREFIX,
    StudySpec,
    StudySpecError,
    default_methods,
    load_study_file,
    parse_assignment,
    study_names,
)


def add_arguments(parser) -> None:
    parser.add_argument(
        "--study",
        help=f"shipped study ({', '.join(study_names())}) or a study YAML file; "
        "the options below override its values",
    )
    parser.add_argument(
        "--scenario",
        help=f"shipped scenario ({', '.join(scenario_names())}) or a scenario YAML file "
        "(default: the study's, else 'default')",
    )
    parser.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="compare these values of a scenario key (dotted, e.g. triad.preset=qa700,qa3000; "
        "lists as [1,2]) or of a campaign fit option (fit.KEY, e.g. "
        "fit.held_joints=readings,response); repeat for a grid",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="give a scenario key or a fit option (fit.KEY) this value in every trial "
        "(e.g. plant_time_step_s=0.0005, fit.loss=huber)",
    )
    parser.add_argument(
        "--fit-options",
        metavar="FILE",
        help="YAML file of the campaign method's fit options, as for identify: each is "
        "--set as fit.KEY (before the --set options; a --vary of one replaces it)",
    )
    parser.add_argument("--trials", type=int, help="trials per design point (default 10)")
    parser.add_argument(
        "--methods",
        help=f"comma-separated methods ({', '.join(METHODS)}; "
        f"default {', '.join(default_methods())})",
    )
    parser.add_argument("--seed", type=int, help="study seed (default 0)")
    parser.add_argument(
        "--correct-triad",
        action="store_true",
        default=None,
        help="self-calibrate the triad's gain and bias before identifying",
    )
    parser.add_argument("--out", required=True, help="study folder (created, or resumed)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    where.add_argument(
        "--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786"
    )
    parser.add_argument(
        "--keep-campaigns",
        action="store_true",
        help="keep every trial's campaign in STUDY/campaigns/",
    )
    parser.add_argument("--scratch", help="folder the workers simulate in (default STUDY/.scratch)")
    parser.add_argument(
        "--max-trials",
        type=int,
        help="run at most this many of the missing trials, then stop (rerun to continue)",
    )
    parser.add_argument(
        "--retry-failed",
        action="store_true",
        help="run again the finished trials that recorded an error",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def spec_from_args(args) -> StudySpec:
    """The study of the command line: the ``--study`` file's, overridden by
    the options given."""
    spec = load_study_file(args.study) if args.study else StudySpec()
    if args.scenario is not None:
        spec.scenario = args.scenario
    if args.trials is not None:
        spec.trials = args.trials
    if args.seed is not None:
        spec.seed = args.seed
    if args.methods is not None:
        spec.methods = [m for m in split_values(args.methods) if m]
    if args.correct_triad:
        spec.correct_triad = True
    from_file = _fit_options_file(args.fit_options) if args.fit_options else {}
    spec.set.update(from_file)
    for text in args.set:
        key, value = parse_assignment(text, "--set")
        spec.set[key] = value
        from_file.pop(key, None)
    for text in args.vary:
        key, values = parse_assignment(text, "--vary")
        spec.vary[key] = split_values(values)
        if key in from_file:
            del spec.set[key]
    return spec


def _fit_options_file(path) -> dict:
    """``fit.KEY`` -> value text of each option of the fit-options file
    ``path``, each checked as ``identify --fit-options`` checks it."""
    options, out = CampaignFitOptions(), {}
    for key, text, where in fit_option_entries(path):
        options = set_fit_option(options, key, text, where)
        out[f"{FIT_KEY_PREFIX}{key}"] = text
    return out


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    # A terminated study shuts its cluster down and rebuilds its results
    # like an interrupted one (the finished trials are already on disk).
    signal.signal(signal.SIGTERM, _interrupt)
    if args.workers is not None and args.workers < 1:
        print("triadcal study: --workers must be at least 1", file=sys.stderr)
        return 2
    try:
        spec = spec_from_args(args)
        outcome = run_study(
            spec,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            keep_campaigns=args.keep_campaigns,
            scratch=args.scratch,
            max_trials=args.max_trials,
            retry_failed=args.retry_failed,
            progress=not args.quiet,
        )
    except (
        StudySpecError,
        StudyFolderError,
        ScenarioError,
        ScenarioKeyError,
        FitOptionsError,
        FileNotFoundError,
    ) as exc:
        print(f"triadcal study: {exc}", file=sys.stderr)
        return 2
    missing = outcome.trials - outcome.already_done - outcome.ran
    print(
        f"study {outcome.folder}: {outcome.trials} trials x {len(spec.methods)} methods; "
        f"{outcome.already_done} done before, {outcome.ran} run now ({outcome.failed} failed)"
        + (f", {missing} still missing" if missing else "")
    )
    if outcome.ran:
        print(
            f"  {outcome.ran} trials in {outcome.wall_s:.1f} s wall on {outcome.workers} "
            f"workers: {outcome.trials_per_minute:.2f} trials/min "
            f"(cluster start {outcome.startup_s:.1f} s)"
        )
    print(f"  results: {outcome.folder}/results.parquet, summary: {outcome.folder}/summary.md")
    if outcome.failed:
        print(
            f"  {outcome.failed} trials failed (their errors are in the results); "
            "rerun with --retry-failed to run them again"
        )
    return 0
