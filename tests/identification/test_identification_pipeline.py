"""identify_joint / identify_campaign from a campaign folder written as CSV."""

import numpy as np
import pytest
from support import LEVEL_REST_FORCE, THREE_LINES
from support.campaigns import QUINTIC_PROTOCOL

from triadcal.formats.campaign import read_campaign, write_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION
from triadcal.identification.identify import (
    METHODS,
    IdentifyOptions,
    identify_campaign,
    identify_joint,
)
from triadcal.identification.testing.synthetic import SyntheticProtocol, synthetic_campaign
from triadcal.kinematics.transforms import angle_between

F0 = LEVEL_REST_FORCE
LINES = THREE_LINES


@pytest.fixture(scope="module")
def exact_campaign(tmp_path_factory):
    # Noise-free; encoders of 2^51 counts/rev make quantisation (3e-15 rad)
    # negligible, and the dynamic test is a degree-5 polynomial motion that the
    # degree-5 Savitzky-Golay encoder smoothing reproduces exactly, so the
    # direct method receives its model's exact inputs. No ringing after steps.
    proto = QUINTIC_PROTOCOL
    robot, sensor, tests, truth = synthetic_campaign(
        LINES, f0=F0, bias=[0.01, -0.02, 0.015], counts_per_revolution=2**51, protocol=proto
    )
    folder = tmp_path_factory.mktemp("exact")
    write_campaign(str(folder), robot, sensor, tests, truth, precision=EXACT_PRECISION)
    return read_campaign(str(folder))


# Floor of the encoder smoothing in floating point: the degree-5
# Savitzky-Golay second derivative at 1 kHz cancels terms of size
# ~ |theta| / h^2 and loses ~1e-6 rad/s^2 (rounding, measured on the exact
# polynomial); against alpha ~ 10 rad/s^2 that is 1e-7 of r (< 1 m): 1e-7 m.
SMOOTHING_FLOOR_M = 1e-7


def test_direct_recovers_lines_exactly(exact_campaign):
    estimates = identify_campaign(exact_campaign, "direct")
    assert [e.joint for e in estimates] == [1, 2, 3]
    for e in estimates:
        tj = exact_campaign.truth.joint(e.joint)
        assert angle_between(e.direction, tj.axis_direction) < 1e-9
        assert np.linalg.norm(e.point - tj.axis_point) < SMOOTHING_FLOOR_M
        assert e.as_line().distance_to_point(tj.axis_point) < SMOOTHING_FLOOR_M
        assert len(e.windows) == 7
        assert angle_between(e.axis_fit.direction, e.direction) < 1e-9


@pytest.mark.parametrize("method", ["double-integration", "encoder-velocity"])
def test_paper_methods_on_exact_campaign(exact_campaign, method):
    # Same motion as the unit tests' discretisation bounds (2 s quintic,
    # 150 deg, 500 Hz) but a 20 Hz filter: 0.1 mm covers both (see
    # tests/identification/test_identification_centre.py).
    for j in (1, 2, 3):
        if method == "double-integration":
            # The move starts at once: no rest to re-zero on, integrated as the paper.
            with pytest.warns(RuntimeWarning, match="rest before the motion"):
                e = identify_joint(exact_campaign, j, method)
        else:
            e = identify_joint(exact_campaign, j, method)
        tj = exact_campaign.truth.joint(j)
        assert angle_between(e.direction, tj.axis_direction) < 1e-9
        assert np.linalg.norm(e.point - tj.axis_point) < 1e-4, (j, e.point - tj.axis_point)


def test_noisy_cosine_campaign_within_noise_bounds(tmp_path):
    # Reference protocol shape (eq. 11 at 0.5 Hz, 150 deg; 1 deg steps), QA700
    # white noise 0.8 mm/s^2 (Table 1), 400,000 counts/rev (sec. 3.2).
    sigma = 0.8e-3
    proto = SyntheticProtocol(
        n_steps=30,
        settle_s=0.5,
        collect_s=0.5,
        settle_amplitude_m_s2=0.05,
        settle_time_constant_s=0.1,
    )
    robot, sensor, tests, truth = synthetic_campaign(
        LINES[:2], f0=F0, protocol=proto, noise_std_m_s2=sigma, seed=3
    )
    write_campaign(str(tmp_path), robot, sensor, tests, truth, precision=EXACT_PRECISION)
    cam = read_campaign(str(tmp_path))
    for method in METHODS:
        for e in identify_campaign(cam, method):
            tj = cam.truth.joint(e.joint)
            # Axis: 31 windows of ~200 quiet samples over a 30 deg arc, in-plane
            # gravity |u| >= 0.3 g. The arc's sagitta |u| (1 - cos 15 deg) ~
            # 0.1 m/s^2 fixes the tilt towards the arc's middle to about
            # (sigma / sqrt(6000)) / 0.1 m/s^2 ~ 1e-4 rad; 1e-3 rad is > 5 std.
            assert angle_between(e.direction, tj.axis_direction) < 1e-3
            # Points: the direct fit's noise level is ~ 10 um here; the paper's
            # methods integrate noise and the 150 deg eq. 11 motion's jump in
            # acceleration at its ends (trapezoid error ~ h * jump * T): their
            # target is the paper's 3 mm (sec. 4).
            # Trapezoid error at each of eq. 11's two jumps in acceleration
            # (|r| theta_s/2 (2 pi f0)^2): a velocity error h jump / 2,
            # integrated over the 2 s motion.
            r = np.linalg.norm(tj.axis_point)
            jump = r * np.deg2rad(150.0) / 2 * (2 * np.pi * 0.5) ** 2
            tol = 1e-4 if method == "direct" else 3e-3 + 2 * (0.002 * jump / 2) * 2.0
            assert np.linalg.norm(e.point - tj.axis_point) < tol, (method, e.joint)
            # A per-joint method withholds its std, with the reason; the
            # fits keep their own covariances.
            assert np.trace(e.point_cov) > 0 and e.static_model.std_rad > 0
            if method == "campaign":
                assert e.direction_std_rad > 0 and e.point_std_m > 0 and not e.std_withheld
            else:
                assert np.isnan(e.direction_std_rad) and np.isnan(e.point_std_m)
                assert "withheld" in e.std_withheld


def test_direct_estimates_triad_lag(tmp_path):
    # The triad's samples lag the encoder by 2.5 ms (e.g. its conditioning
    # filter); the direct fit finds the lag from its residual and still
    # recovers the line. Noise-free, so only the linear interpolation of the
    # encoder rates between 1 kHz samples (error <= h^2/8 max|d2 alpha/dt2|
    # ~ 1e-7 rad/s^2 here) limits the answer; 1e-6 m / 1e-6 s are far above it.
    lag = 0.0025
    proto = QUINTIC_PROTOCOL
    robot, sensor, tests, truth = synthetic_campaign(
        LINES[:1], f0=F0, counts_per_revolution=2**51, protocol=proto
    )
    tests[1].t_accel = tests[1].t_accel + lag
    write_campaign(str(tmp_path), robot, sensor, tests, truth, precision=EXACT_PRECISION)
    cam = read_campaign(str(tmp_path))
    e = identify_joint(cam, 1, "direct")
    assert abs(e.centre.delay_s - lag) < 1e-6
    assert np.linalg.norm(e.point - cam.truth.joint(1).axis_point) < 1e-6
    fixed = identify_joint(cam, 1, "direct", IdentifyOptions(accel_delay_s=0.0))
    assert fixed.centre.delay_s == 0.0
    # Ignoring the lag costs far more than the tolerance above.
    assert np.linalg.norm(fixed.point - cam.truth.joint(1).axis_point) > 1e-4
