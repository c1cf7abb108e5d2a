"""A campaign that tests only some joints (the paper tested joints 1 and 2)
gives a partial calibration.json: the tested joints' lines, no DH table."""

import json
import os
import shutil

import numpy as np
import yaml

from triadcal.cli import main
from triadcal.formats.calibration import read_calibration
from triadcal.formats.truth import read_truth
from triadcal.kinematics.transforms import angle_between


def test_identify_writes_the_lines_of_the_tested_joints_only(quick_campaign, tmp_path, capsys):
    campaign = tmp_path / "joints12"
    shutil.copytree(quick_campaign, campaign)
    doc = yaml.safe_load((campaign / "campaign.yaml").read_text())
    doc["tests"] = [t for t in doc["tests"] if t["joint"] in (1, 2)]
    (campaign / "campaign.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    for name in os.listdir(campaign):
        if name.startswith(("joint3", "joint4", "joint5", "joint6", "joint7")):
            os.remove(campaign / name)
    out = tmp_path / "calibration"
    assert main(["identify", str(campaign), "--out", str(out), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    assert "partial calibration" in printed and "calibration.json" in printed

    data = json.loads((out / "calibration.json").read_text())
    # The campaign method reports every std: version 1.
    assert data["format"] == "triadcal-calibration/1" and "dh" not in data
    assert [j["joint"] for j in data["joints"]] == [1, 2]
    assert not (out / "calibrated.urdf").exists()
    calibration = read_calibration(out / "calibration.json")
    assert calibration.is_partial and calibration.joint_numbers == (1, 2)
    # The simulator's truth (not computed by the identification): the quick
    # campaign's lines come within about 0.2 mrad and 1.1 mm of it, so 1 mrad / 3 mm.
    truth = read_truth(str(campaign / "truth.yaml"))
    for j in (1, 2):
        line, want = calibration.line(j), truth.joint(j)
        assert angle_between(line.direction, want.axis_direction) < 1e-3
        assert np.linalg.norm(line.point - want.axis_point) < 3e-3
