"""``triadcal check``: read and validate a campaign without fitting it."""

import sys

from triadcal.campaign_check import check_campaign, format_check
from triadcal.formats.campaign_errors import CampaignFormatError
from triadcal.formats.dh_model import ModelFormatError
from triadcal.identification.identify import METHODS


def add_arguments(parser) -> None:
    parser.add_argument("campaign", help="campaign folder (format triadcal-campaign/1)")
    parser.add_argument("--nominal", help="DH model YAML of the uncalibrated arm, as for identify")
    parser.add_argument(
        "--method",
        choices=METHODS,
        default="campaign",
        help="the identify method to check for (its reader tolerances), as for identify",
    )


def run(args) -> int:
    """Print the per-test table; 0 if identify would accept the campaign,
    2 if it would refuse it (the reasons are printed)."""
    try:
        check = check_campaign(args.campaign, nominal=args.nominal, method=args.method)
    except (CampaignFormatError, ModelFormatError, FileNotFoundError) as exc:
        print(f"triadcal check: {exc}", file=sys.stderr)
        return 2
    print(format_check(check))
    if not check.ok:
        print(
            f"\ntriadcal check: identify would refuse {args.campaign} "
            f"({len(check.problems)} problem{'s' if len(check.problems) > 1 else ''})",
            file=sys.stderr,
        )
        return 2
    print(f"\n{args.campaign}: readable; identify would accept it")
    return 0
