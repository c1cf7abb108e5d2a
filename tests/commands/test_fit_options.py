"""The campaign fit's options from a YAML file and --set: typed, refused
with the file, line and key when wrong, and passed on to the fit."""

import dataclasses

import pytest

from triadcal.cli import main
from triadcal.fit_options import CHOICES, FitOptionsError, campaign_fit_options
from triadcal.identification.calibrate import calibrate
from triadcal.identification.campaign.options import CampaignFitOptions


def test_a_file_then_settings_set_typed_values(tmp_path):
    path = tmp_path / "fit.yaml"
    path.write_text("held_joints: response\nmax_iterations: 20\nlowpass_hz: 3\n")
    options = campaign_fit_options(path, ["max_iterations=5", "gain=false"])
    want = dataclasses.replace(
        CampaignFitOptions(), held_joints="response", max_iterations=5, lowpass_hz=3.0, gain=False
    )
    assert options == want
    assert isinstance(options.lowpass_hz, float) and options.gain is False


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "max_iterations: 3\nheld_joint: response\n",
            r"fit\.yaml, line 2, column 1: unknown fit "
            r"option 'held_joint'",
        ),
        (
            "max_iterations: many\n",
            r"fit\.yaml, line 1, column 1: max_iterations='many': not an "
            r"integer",
        ),
        ("- max_iterations\n", r"fit\.yaml, line 1: expected a mapping"),
        ("a: [1\n", r"fit\.yaml, line \d+: not valid YAML"),
    ],
)
def test_a_bad_file_is_refused_naming_the_line_and_key(tmp_path, text, message):
    path = tmp_path / "fit.yaml"
    path.write_text(text)
    with pytest.raises(FitOptionsError, match=message):
        campaign_fit_options(path)


def test_a_bad_setting_is_refused_naming_it():
    with pytest.raises(FitOptionsError, match=r"--set 'loss_scale': expected KEY=VALUE"):
        campaign_fit_options(None, ["loss_scale"])
    with pytest.raises(FitOptionsError, match=r"unknown fit option 'no_such'"):
        campaign_fit_options(None, ["no_such=1"])


def test_the_options_reach_the_fit(quick_campaign):
    # Without kappa the fit reports it as 0 with no std; with it, a std.
    off = calibrate(
        quick_campaign,
        validation_count=10,
        fit_options=campaign_fit_options(None, ["response_curvature=false"]),
    )
    fit = off.estimates[0].campaign_fit
    assert fit.response_curvature_s2 == 0.0 and fit.response_curvature_std_s2 == 0.0
    with pytest.raises(ValueError, match="fit options apply to the campaign method"):
        calibrate(quick_campaign, method="direct", fit_options=CampaignFitOptions())


def test_identify_refuses_a_bad_option_before_fitting(quick_campaign, tmp_path, capsys):
    code = main(["identify", quick_campaign, "--out", str(tmp_path / "c"), "--set", "lag=maybe"])
    assert code == 2
    assert "lag='maybe': not a boolean" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    "setting, message",
    [
        ("loss=hubr", r"--set loss=hubr: loss='hubr': must be one of linear, huber, soft_l1"),
        ("bias_change=always", r"bias_change='always': must be one of auto, per-test, dynamic"),
        ("held_joints=measured", r"held_joints='measured': must be one of readings, response"),
        ("lowpass_hz=0", r"lowpass_hz='0': must be a positive number"),
        ("max_iterations=-3", r"max_iterations='-3': must be a positive number"),
        ("thermal_bias_prior_std=inf", r"thermal_bias_prior_std='inf': must be a positive"),
        ("local_noise_window_s=0", r"local_noise_window_s='0': must be a positive number"),
        ("correlation_window_s=soon", r"correlation_window_s='soon': not a number \(nor null\)"),
    ],
)
def test_a_value_out_of_its_range_is_refused_naming_the_key(setting, message):
    with pytest.raises(FitOptionsError, match=message):
        campaign_fit_options(None, [setting])


def test_a_value_out_of_range_in_a_file_names_its_line(tmp_path):
    path = tmp_path / "fit.yaml"
    path.write_text("loss: huber\nsecond_order: quadratic\n")
    with pytest.raises(
        FitOptionsError,
        match=r"fit\.yaml, line 2, column 1: second_order='quadratic': must be one of pendulous",
    ):
        campaign_fit_options(path)
    assert campaign_fit_options(None, ["correlation_window_s=null"]).correlation_window_s is None


def test_the_named_values_are_those_the_fit_takes():
    # Every default is one of them, the fit takes each, and refuses another.
    assert set(CHOICES) == {"loss", "second_order", "bias_change", "held_joints"}
    assert CHOICES["loss"] == ("linear", "huber", "soft_l1")
    for name, values in CHOICES.items():
        assert getattr(CampaignFitOptions(), name) in values, name
        for value in values:
            CampaignFitOptions(**{name: value}).check()
        with pytest.raises(ValueError, match=name):
            CampaignFitOptions(**{name: "other"}).check()
