import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest


@pytest.fixture(scope="session")
def quick_campaign(tmp_path_factory):
    """The ``quick`` scenario simulated once per test session (seed 0)."""
    from triadcal.diagrams.campaign_runner import run_campaign
    from triadcal.diagrams.scenario import load_scenario

    folder = tmp_path_factory.mktemp("campaigns") / "quick"
    run_campaign(load_scenario("quick"), str(folder), progress=False)
    return str(folder)
