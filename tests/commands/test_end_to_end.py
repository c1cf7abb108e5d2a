"""System test: simulate the quick scenario, identify it, write the
calibration folder, and compare with the simulator's truth.

Thresholds come from the estimators' own white-noise standard deviations
plus the paper's bound on the non-zero-mean sensor error (Canepa et al.,
Section 4: p <= 5 mm/s^2 in static measurements, giving an orientation
bound p/g), never from a run of the code under test.
"""

import json
import os

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from support import G

from triadcal.formats.calibration import read_calibration
from triadcal.formats.campaign import read_campaign
from triadcal.identification.calibrate import calibrate, write_calibration_folder
from triadcal.identification.identify import identify_campaign

# Largest non-zero-mean error of a static measurement (Canepa et al., Sec. 4).
P_MAX_M_S2 = 5e-3
# Paper-methods' allowance for the quick scenario's single cycle: the
# paper's own simulated maximum centre-of-rotation error (Sec. 4: 3 mm).
PAPER_COR_MAX_M = 3e-3


@pytest.fixture(scope="module")
def quick_result(quick_campaign):
    return calibrate(quick_campaign, method="direct", validation_count=1000)


def test_axes_within_noise_and_the_papers_bias_bound(quick_result):
    for est, err in zip(quick_result.estimates, quick_result.errors):
        bound = 3.0 * est.static_model.std_rad + P_MAX_M_S2 / G
        assert err.axis_error_rad < bound, (est.joint, err.axis_error_rad, bound)


def test_centres_within_noise_and_the_papers_simulated_maximum(quick_result):
    for est, err in zip(quick_result.estimates, quick_result.errors):
        bound = 3.0 * np.sqrt(np.trace(est.point_cov)) + PAPER_COR_MAX_M
        assert err.point_error_m < bound, (est.joint, err.point_error_m, bound)


@pytest.mark.parametrize("method", ["double-integration", "encoder-velocity"])
def test_paper_methods_within_noise_and_the_papers_simulated_maximum(quick_campaign, method):
    cam = read_campaign(quick_campaign)
    for est in identify_campaign(cam, method):
        err = np.linalg.norm(est.point - cam.truth.joint(est.joint).axis_point)
        bound = 3.0 * np.sqrt(np.trace(est.point_cov)) + PAPER_COR_MAX_M
        assert err < bound, (est.joint, err, bound)


def test_calibrated_model_beats_the_nominal_one(quick_result):
    v = quick_result.validation
    assert len(v.counts) >= 1000
    # The nominal model is off by mm and mrad; the calibration must remove
    # most of that, in position and in orientation.
    assert v.position.rms < 0.5 * v.nominal_position.rms
    assert v.orientation.rms < 0.2 * v.nominal_orientation.rms


def test_calibration_folder_is_complete_and_loads(quick_result, tmp_path):
    out = tmp_path / "cal"
    written = write_calibration_folder(quick_result, out)
    assert {"calibration.json", "calibrated.urdf", "report.md"} <= set(written)
    assert sorted(os.listdir(tmp_path)) == ["cal"]  # nothing half-written beside it
    data = json.loads((out / "calibration.json").read_text())
    assert data["format"] == "triadcal-calibration/2" and data["frame"] == "S0"
    assert len(data["joints"]) == 7 and data["dh"]["convention"] == "standard"
    # The per-joint method withholds its std, and says why.
    assert [j["axis_direction_std_rad"] for j in data["joints"]] == [None] * 7
    assert [j["axis_point_std_m"] for j in data["joints"]] == [None] * 7
    assert "withheld" in data["std_withheld"]
    calibration = read_calibration(out / "calibration.json")
    for line, est in zip(calibration.lines(), quick_result.estimates):
        np.testing.assert_allclose(line.direction, est.direction, atol=1e-12)
    # The URDF loads in Drake and moves like the calibrated DH model.
    model = quick_result.dh.model
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString((out / "calibrated.urdf").read_text(), "urdf")
    base = plant.GetBodyByName("link0").body_frame()
    plant.WeldFrames(plant.world_frame(), base)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    q = model.counts_to_angles(quick_result.campaign.robot.reference_counts) + 0.3
    for i, qi in enumerate(q, start=1):
        plant.GetJointByName(f"joint{i}").set_angle(context, qi)
    X = plant.CalcRelativeTransform(context, base, plant.GetFrameByName("triad")).GetAsMatrix4()
    assert np.abs(X - model.forward_kinematics(q)).max() < 1e-9
    report = (out / "report.md").read_text()
    assert "| joint |" in report and "Validation against the truth" in report
    assert "n/a: std withheld for the per-joint methods" in report


def test_identify_refuses_a_non_empty_folder_and_keeps_it(quick_result, tmp_path):
    out = tmp_path / "cal"
    out.mkdir()
    (out / "calibration.json").write_text("{}")
    with pytest.raises(FileExistsError):
        write_calibration_folder(quick_result, out, plots=False)
    assert (out / "calibration.json").read_text() == "{}"
