"""The examples in docs/formats/ are valid files of their formats."""

import json
import os
import re

import numpy as np
import pytest
from support import ROOT

from triadcal.formats.calibration import calibration_from_dict
from triadcal.formats.campaign import read_campaign_header
from triadcal.formats.dh_model import load_model
from triadcal.formats.truth import read_truth

DOCS = os.path.join(ROOT, "docs", "formats")


def blocks(name, language):
    with open(os.path.join(DOCS, name)) as f:
        return re.findall(rf"```{language}\n(.*?)```", f.read(), flags=re.S)


def test_calibration_examples_read_full_and_partial():
    full, partial = (calibration_from_dict(json.loads(b)) for b in blocks("calibration.md", "json"))
    assert not full.is_partial and full.joint_numbers == (1,)
    assert partial.is_partial and partial.joint_numbers == (1, 2)
    z1, z2 = partial.axis_directions
    assert np.arccos(z1 @ z2) == pytest.approx(1.5717, abs=5e-5)  # the doc's figure


def test_truth_example_reads(tmp_path):
    path = tmp_path / "truth.yaml"
    path.write_text(blocks("truth.md", "yaml")[0])
    truth = read_truth(str(path))
    assert [j.joint for j in truth.joints] == [1, 2]
    assert np.linalg.norm(truth.joint(1).axis_point) == pytest.approx(0.697, abs=5e-4)


def test_dh_model_example_reads_and_puts_the_triad_where_the_doc_says(tmp_path):
    path = tmp_path / "planar.yaml"
    path.write_text(blocks("dh-model.md", "yaml")[0])
    model = load_model(path)
    T = model.forward_kinematics(model.counts_to_angles([0, 0]))
    np.testing.assert_allclose(T[:3, 3], [0.7, 0.0, 0.0], atol=1e-15)
    assert model.base_matrix[2, 3] == 0.8


def test_campaign_yaml_example_reads(tmp_path):
    (tmp_path / "campaign.yaml").write_text(blocks("campaign.md", "yaml")[0])
    header = read_campaign_header(str(tmp_path))
    assert header.robot.joints == 2 and header.sensor.range_m_s2 == 50.0
    assert [(t.joint, t.kind) for t in header.tests] == [(1, "static"), (1, "dynamic")]
    assert header.raw["operator"] == "bench 3"
