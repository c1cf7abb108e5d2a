"""Which nominal model a calibration uses: the shipped Sarcos-like one only
for a campaign that says it was simulated on it, otherwise the one given."""

import numpy as np
import pytest
from support.campaigns import write_synthetic

from triadcal.cli import main
from triadcal.identification.calibrate import calibrate
from triadcal.kinematics.sarcos import nominal_model

# Seven lines, the shipped nominal's joint count, so that only the
# campaign's own statement can decide (assumed geometry: two alternating
# directions, both seen by gravity).
DIRECTIONS = (np.array([1.0, 0.2, 0.1]), np.array([0.1, 1.0, -0.3]))
LINES = [(DIRECTIONS[k % 2], np.array([0.0, 0.3, -0.2]) + 0.1 * k) for k in range(7)]


def _campaign(folder, extra=None):
    write_synthetic(folder, LINES, seed=7, extra=extra)
    return str(folder)


def test_a_campaign_that_does_not_name_its_arm_needs_a_nominal(tmp_path):
    folder = _campaign(tmp_path / "campaign")
    with pytest.raises(ValueError, match=r"campaign\.yaml.*--nominal"):
        calibrate(folder)


def test_the_command_refuses_it_with_the_file_and_exit_status_2(tmp_path, capsys):
    folder = _campaign(tmp_path / "campaign")
    status = main(["identify", folder, "--out", str(tmp_path / "out"), "--no-plots"])
    assert status == 2
    err = capsys.readouterr().err
    assert "campaign.yaml" in err and "--nominal" in err
    assert not (tmp_path / "out").exists()


def test_a_campaign_simulated_on_the_shipped_arm_gets_the_shipped_nominal(tmp_path):
    # What the simulator writes under 'simulation' (diagrams/campaign_runner.py).
    extra = {"simulation": {"true_robot": "sarcos-like-true-seed1", "seed": 0}}
    folder = _campaign(tmp_path / "campaign", extra)
    result = calibrate(folder, method="direct", validation_count=10)
    assert result.nominal == nominal_model()
