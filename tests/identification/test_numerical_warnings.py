"""No numpy warning or error reaches the user as it is: a RuntimeWarning
raised while identifying becomes a named warning of the result, with where
it arose; unknowns the data cannot determine are a refusal naming them."""

import warnings

import numpy as np
from support.campaigns import short_protocol, write_synthetic

from triadcal.cli import main
from triadcal.formats.dh_model import save_model
from triadcal.identification import calibrate as calibrate_module
from triadcal.kinematics.dh import DHJoint, DHModel

LINES = [
    (np.array([1.0, 0.2, 0.1]), np.array([0.0, 0.3, -0.2])),
    (np.array([0.1, 1.0, -0.3]), np.array([0.4, 0.0, 0.1])),
]


def _campaign(tmp_path, protocol):
    folder = tmp_path / "campaign"
    write_synthetic(folder, LINES, seed=5, protocol=protocol)
    nominal = tmp_path / "nominal.yaml"
    save_model(DHModel("two-joint", (DHJoint(0.1, 1.0, 0.0, 0.0),) * 2, np.eye(4)), nominal)
    return folder, nominal


def test_a_runtime_warning_becomes_a_named_warning(tmp_path, monkeypatch):
    folder, nominal = _campaign(tmp_path, short_protocol(n_steps=4, f0_hz=0.5, rest_s=0.5))
    real = calibrate_module.identify_campaign

    def dividing(*args, **kwargs):
        np.ones(1) / np.zeros(1)  # a division by zero inside the identification
        return real(*args, **kwargs)

    monkeypatch.setattr(calibrate_module, "identify_campaign", dividing)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # none may escape
        result = calibrate_module.calibrate(str(folder), nominal=str(nominal))
    trouble = [w for w in result.warnings if w.startswith("numerical trouble")]
    assert len(trouble) == 1
    assert "test_numerical_warnings.py" in trouble[0] and "divide by zero" in trouble[0]


def test_unknowns_the_data_cannot_determine_are_refused_by_name(tmp_path, capsys):
    # Dynamic tests too short for the fit to keep any of their rows: the
    # triad's lag, seen only in motion, has no information.
    folder, nominal = _campaign(tmp_path, short_protocol())
    out = tmp_path / "out"
    assert main(["identify", str(folder), "--nominal", str(nominal), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the campaign fit cannot determine tau" in err and "Traceback" not in err
    assert not out.exists()
