"""Which nominal model a calibration uses: the shipped Sarcos-like one only
for a campaign that says it was simulated on it, otherwise the one given."""

import numpy as np
import pytest
from support import G

from triadcal.cli import main
from triadcal.formats.campaign import write_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION
from triadcal.identification.calibrate import calibrate
from triadcal.identification.testing.synthetic import SyntheticProtocol, synthetic_campaign
from triadcal.kinematics.sarcos import nominal_model

F0 = G * np.array([0.2, -0.3, 0.93]) / np.linalg.norm([0.2, -0.3, 0.93])
# Seven lines, the shipped nominal's joint count, so that only the
# campaign's own statement can decide (assumed geometry: two alternating
# directions, both seen by gravity).
DIRECTIONS = (np.array([1.0, 0.2, 0.1]), np.array([0.1, 1.0, -0.3]))
LINES = [(DIRECTIONS[k % 2], np.array([0.0, 0.3, -0.2]) + 0.1 * k) for k in range(7)]
PROTOCOL = SyntheticProtocol(
    n_steps=3,
    move_s=0.2,
    settle_s=0.5,
    collect_s=0.5,
    settle_amplitude_m_s2=0.0,
    dynamic="cosine",
    f0_hz=2.0,
    theta_s_deg=40.0,
    rest_s=0.3,
)


def _campaign(folder, extra=None):
    robot, sensor, tests, truth = synthetic_campaign(
        LINES, f0=F0, protocol=PROTOCOL, noise_std_m_s2=1e-3, seed=7
    )
    write_campaign(str(folder), robot, sensor, tests, truth, extra, precision=EXACT_PRECISION)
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
