"""Figures of a campaign (triadcal.identification.report: plots and the
static, dynamic and calibration figures' modules): files, sizes, and the
values they draw."""

import dataclasses
import os

import numpy as np
import pytest
from matplotlib.image import imread
from support import LEVEL_REST_FORCE, THREE_LINES
from support.campaigns import QUINTIC_PROTOCOL, as_campaign
from support.trapezoid import trapezoid_bounds

from triadcal.identification.identify import IdentifyOptions, identify_campaign
from triadcal.identification.motion.fixed_frame import rot2
from triadcal.identification.per_joint.centre_double_integration import REST_GUARD_S
from triadcal.identification.report import (
    calibration_plots,
    dynamic_plots,
    plot_common,
    plots,
    static_plots,
)
from triadcal.identification.static.axis_direction import tangent_basis
from triadcal.identification.static.still_windows import StillWindowOptions, still_windows_of_test
from triadcal.identification.testing.synthetic import (
    SyntheticProtocol,
    cosine_move,
    quintic_move,
    synthetic_campaign,
)
from triadcal.identification.validation import ValidationResult
from triadcal.kinematics.transforms import rotation_about

F0 = LEVEL_REST_FORCE
LINES = THREE_LINES[:2]
# The paper's dynamic test (eq. 11: f0 0.5 Hz, 150 deg, triad 500 Hz,
# encoder 1 kHz), a short static test (8 steps of 5 deg) with ringing after
# each step.
COSINE = SyntheticProtocol(
    n_steps=8, step_deg=5.0, move_s=0.2, settle_s=0.6, collect_s=0.5, rest_s=0.5
)
# Fine encoders (2^40 counts/rev, 6e-12 rad): quantisation out of the way.
CPR = 2**40
# Vibration added to ax of the dynamic tests (the paper's 100 mm/s^2
# tangential vibration, here larger and at one known frequency).
VIB_HZ, VIB_M_S2 = 30.0, 0.3
# Triad window options differing from the defaults, so the still windows the
# estimator used differ from a fresh default detection.
WINDOW_OPTIONS = StillWindowOptions(quiet_factor=3.0)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SHAPE = (
    round(plot_common.FIGURE_SIZE_IN[1] * plot_common.DPI),
    round(plot_common.FIGURE_SIZE_IN[0] * plot_common.DPI),
)


def _campaign(protocol, lines, noise=0.0, seed=None):
    robot, sensor, tests, truth = synthetic_campaign(
        lines,
        f0=F0,
        bias=[0.01, -0.02, 0.015],
        counts_per_revolution=CPR,
        protocol=protocol,
        noise_std_m_s2=noise,
        seed=seed,
    )
    return as_campaign(robot, sensor, tests, truth)


@pytest.fixture(scope="module")
def cosine():
    cam = _campaign(COSINE, LINES, noise=1e-3, seed=3)
    clean = {}
    for rec in cam.tests:
        if rec.kind == "dynamic":
            clean[rec.joint] = rec.accel.copy()
            rec.accel = rec.accel.copy()
            rec.accel[:, 0] += VIB_M_S2 * np.sin(2 * np.pi * VIB_HZ * rec.t_accel + 0.3)
    est = identify_campaign(cam, "double-integration", IdentifyOptions(windows=WINDOW_OPTIONS))
    return cam, est, clean


def _check_png(path):
    with open(path, "rb") as f:
        assert f.read(8) == PNG_SIGNATURE
    img = imread(path)
    assert img.shape[:2] == SHAPE
    assert np.mean(np.any(img[..., :3] < 0.9, axis=2)) > 0.01  # something is drawn


def _validation(nominal=True, m=300):
    rng = np.random.default_rng(5)
    return ValidationResult(
        counts=np.zeros((m, 2), dtype=np.int64),
        position_error_mm=rng.gamma(2.0, 0.2, m),
        orientation_error_mrad=rng.gamma(2.0, 0.1, m),
        nominal_position_error_mm=rng.gamma(2.0, 20.0, m) if nominal else None,
        nominal_orientation_error_mrad=rng.gamma(2.0, 5.0, m) if nominal else None,
    )


def test_write_all_plots_writes_every_png_at_its_size(cosine, tmp_path):
    cam, est, _ = cosine
    paths = plots.write_all_plots(cam, est, str(tmp_path / "figs"), validation=_validation())
    names = [
        f"joint{j}_{k}.png"
        for j in (1, 2)
        for k in ("static", "spectrum", "dynamic", "trajectory", "velocity")
    ]
    names += ["errors.png", "validation.png"]
    assert [os.path.basename(p) for p in paths] == names
    # Atomic writes leave no temporary files behind.
    assert sorted(os.listdir(tmp_path / "figs")) == sorted(names)
    for p in paths:
        _check_png(p)


def test_write_all_plots_without_truth_or_validation(cosine, tmp_path):
    cam, est, _ = cosine
    paths = plots.write_all_plots(dataclasses.replace(cam, truth=None), est[1:], str(tmp_path))
    assert [os.path.basename(p) for p in paths] == [
        f"joint2_{k}.png" for k in ("static", "spectrum", "dynamic", "trajectory", "velocity")
    ]


def test_static_plot_marks_the_windows_the_estimator_used(cosine):
    cam, est, _ = cosine
    for e in est:
        rec = cam.test(e.joint, "static")
        d = static_plots.static_output(cam, e)
        np.testing.assert_array_equal(d.windows, [[w.t_start, w.t_end] for w in e.windows])
        # The estimator's own options changed the windows: a default detection
        # would mark others.
        default = still_windows_of_test(cam, rec)
        assert [(w.t_start, w.t_end) for w in default] != [tuple(s) for s in d.windows]
        # The drawn means are the record's means over the marked spans, at the
        # estimator's angles; the residual is against the fitted static model.
        for (ta, tb), mean, ang, w in zip(d.windows, d.window_mean, d.window_angle, e.windows):
            inside = (rec.t_accel >= ta) & (rec.t_accel <= tb)
            np.testing.assert_allclose(mean, rec.accel[inside].mean(axis=0), rtol=0, atol=1e-12)
            assert ang == w.angle
        np.testing.assert_allclose(
            d.residual, d.window_mean - e.static_model.predict(d.window_angle), atol=1e-12
        )
        # A still window holds no ringing: its spread is near the 1e-3 m/s^2 noise
        # (ringing after a step is 50e-3 m/s^2).
        for ta, tb in d.windows:
            inside = (rec.t_accel >= ta) & (rec.t_accel <= tb)
            assert np.all(rec.accel[inside].std(axis=0) < 5e-3)
        # The long series is decimated for drawing but keeps its extremes.
        assert len(d.t) <= plot_common.MAX_PLOT_POINTS
        np.testing.assert_array_equal(d.accel.max(axis=0), rec.accel.max(axis=0))
        np.testing.assert_array_equal(d.accel.min(axis=0), rec.accel.min(axis=0))


def test_decimate_minmax_keeps_envelope_and_short_series():
    t = np.arange(100001) * 1e-3
    y = np.column_stack([np.sin(t), np.cos(3 * t)])
    y[54321, 0] = 7.0
    td, yd = plot_common.decimate_minmax(t, y, max_points=1000)
    assert len(td) <= 1000 and yd.shape == (len(td), 2)
    assert yd[:, 0].max() == 7.0 and abs(td[np.argmax(yd[:, 0])] - t[54321]) < 0.11
    np.testing.assert_array_equal(yd.min(axis=0), y.min(axis=0))
    assert np.all(np.diff(td) >= 0)
    ts, ys = plot_common.decimate_minmax(t[:500], y[:500, 0], max_points=1000)
    np.testing.assert_array_equal(ys, y[:500, 0])


def test_motion_fundamental_of_eq_11(cosine):
    cam, _, _ = cosine
    for j in (1, 2):
        rec = cam.test(j, "dynamic")
        f0 = dynamic_plots.motion_fundamental_hz(
            rec.t_joints, cam.robot.counts_to_angles(rec.counts[:, j - 1], joint=j)
        )
        # Half-span crossings interpolated between 1 ms samples of a 2 s period.
        assert f0 == pytest.approx(COSINE.f0_hz, rel=1e-5)
    t = np.linspace(0.0, 2.0, 2001)
    assert dynamic_plots.motion_fundamental_hz(t, quintic_move(t, 0.0, 2.0, 0.0, 1.0)[0]) is None


def test_spectrum_shows_the_vibration_with_its_power(cosine):
    cam, _, _ = cosine
    d = dynamic_plots.dynamic_spectrum(cam, 1)
    assert d.f0_hz == pytest.approx(COSINE.f0_hz, rel=1e-5)
    assert d.cutoff_hz == 20.0
    assert d.psd.shape == (len(d.frequency), 3)
    df = d.frequency[1] - d.frequency[0]
    above = d.frequency > d.cutoff_hz
    k = np.flatnonzero(above)[np.argmax(d.psd[above, 0])]
    assert abs(d.frequency[k] - VIB_HZ) <= df
    # A sinusoid of amplitude A carries A^2 / 2 of power, all within a few
    # bins of its frequency (Hann window main lobe: +-2 bins).
    power = np.sum(d.psd[k - 4 : k + 5, 0]) * df
    assert power == pytest.approx(VIB_M_S2**2 / 2, rel=0.1)
    # y carries no vibration: orders of magnitude less there.
    assert np.sum(d.psd[k - 4 : k + 5, 1]) * df < 1e-3 * power


def test_dynamic_output_filter_gain(cosine):
    cam, _, clean = cosine
    t, filtered = dynamic_plots.dynamic_output(cam, 1)
    t2, filtered_clean = dynamic_plots.dynamic_output(
        dataclasses.replace(
            cam,
            tests=[
                dataclasses.replace(r, accel=clean[1]) if (r.joint, r.kind) == (1, "dynamic") else r
                for r in cam.tests
            ],
        ),
        1,
    )
    np.testing.assert_array_equal(t, t2)
    # The filter is linear: what is left of the 30 Hz vibration has the
    # zero-phase 4th-order Butterworth gain 1 / (1 + (f / fc)^8) at 20 Hz.
    left = (filtered - filtered_clean)[200:-200, 0]
    gain = 1.0 / (1.0 + (VIB_HZ / 20.0) ** 8)
    assert np.max(np.abs(left)) == pytest.approx(gain * VIB_M_S2, rel=0.15)


def test_encoder_velocity_against_eq_11(cosine):
    cam, _, _ = cosine
    t, om, om_sg, t_sg = dynamic_plots.encoder_velocity(cam, 1)
    _, om_true, _ = cosine_move(t, COSINE.rest_s, COSINE.f0_hz, 0.0, np.deg2rad(COSINE.theta_s_deg))
    w0 = 2 * np.pi * COSINE.f0_hz
    jump = (
        np.deg2rad(COSINE.theta_s_deg) * w0**2 / 2
    )  # alpha jumps by this at start and end, rad/s^2
    # A zero-phase low-pass of corner fc smears a step of the derivative over
    # ~ 1 / (2 pi fc): near the two kinks the rate is off by less than
    # jump / (2 pi fc); away from them only by the filter's gain error.
    err = np.abs(om - om_true)
    assert np.max(err) < jump / (2 * np.pi * 20.0)
    kinks = np.array([COSINE.rest_s, COSINE.rest_s + 1 / COSINE.f0_hz])
    far = np.min(np.abs(t[:, None] - kinks[None, :]), axis=1) > 0.2
    assert np.max(err[far]) < 1e-3 * np.max(np.abs(om_true))
    # The Savitzky-Golay rate of the identification, on its own grid.
    _, om_sg_true, _ = cosine_move(
        t_sg, COSINE.rest_s, COSINE.f0_hz, 0.0, np.deg2rad(COSINE.theta_s_deg)
    )
    far_sg = np.min(np.abs(t_sg[:, None] - kinks[None, :]), axis=1) > 0.2
    assert np.max(np.abs(om_sg - om_sg_true)[far_sg]) < 1e-3 * np.max(np.abs(om_true))


def test_encoder_velocity_filter_gain(cosine):
    cam, _, _ = cosine
    rec = cam.test(1, "dynamic")
    amp_rad = 1e-4
    ripple = np.round(
        amp_rad * np.sin(2 * np.pi * VIB_HZ * rec.t_joints) * CPR / (2 * np.pi)
    ).astype(np.int64)
    counts = rec.counts.copy()
    counts[:, 0] += ripple
    rippled = dataclasses.replace(cam, tests=[dataclasses.replace(rec, counts=counts)])
    t, om, _, _ = dynamic_plots.encoder_velocity(cam, 1)
    _, om_r, _, _ = dynamic_plots.encoder_velocity(rippled, 1)
    # Filter then differentiate, both linear: a 30 Hz angle ripple of A rad
    # leaves a rate ripple of A 2 pi f times the zero-phase 4th-order
    # Butterworth gain 1 / (1 + (f / fc)^8) at the paper's 20 Hz.
    gain = 1.0 / (1.0 + (VIB_HZ / 20.0) ** 8)
    left = (om_r - om)[400:-400]
    assert np.max(np.abs(left)) == pytest.approx(gain * amp_rad * 2 * np.pi * VIB_HZ, rel=0.1)


def test_trajectory_is_the_double_integration_estimate(cosine):
    cam, est, _ = cosine
    for e in est:
        d = dynamic_plots.reconstructed_trajectory(cam, e)
        # Same steps as the estimator: its centre is the circle's centre.
        np.testing.assert_allclose(d.identified_centre, d.circle_centre, rtol=0, atol=1e-9)
        # Unit vectors and points within 1 m: equal but for a few roundings
        # of order eps (an entry may be a rounding-level zero of either sign).
        np.testing.assert_allclose(d.basis, tangent_basis(e.direction), rtol=0, atol=1e-12)
        tj = cam.truth.joint(e.joint)
        np.testing.assert_allclose(d.truth_centre, d.basis.T @ tj.axis_point, rtol=0, atol=1e-12)
        assert d.path.shape == (len(d.t), 2)
        # One cycle of eq. 11 from rest: starts and ends near the S0 origin.
        assert np.linalg.norm(d.path[0]) < 1e-3
        # Integrated from the rest window, which ends REST_GUARD_S before the
        # motion starts at COSINE.rest_s, through the first excursion and
        # return (to within 1 % of the span: the last 0.064 s of the 2 s cycle).
        assert d.t[0] <= COSINE.rest_s - REST_GUARD_S
        assert 0.9 / COSINE.f0_hz < d.t[-1] - COSINE.rest_s <= 1 / COSINE.f0_hz + 0.01


def _discretisation_bound(z, p, t):
    """Trapezoid bound (m) of double integration under the quintic motion."""
    return trapezoid_bounds(z, p, t, lambda tf: quintic_move(tf, 0.0, 2.0, 0.0, np.deg2rad(150.0)))[
        1
    ]


def test_reconstructed_trajectory_against_the_known_circle():
    # Noise-free, smooth (degree-5) rest-to-rest motion of 150 deg over 2 s:
    # only the integration's discretisation and the 20 Hz filter remain.
    proto = QUINTIC_PROTOCOL
    cam = _campaign(proto, LINES[1:])
    # The move starts at once: no rest to re-zero on, integrated as the paper.
    with pytest.warns(RuntimeWarning, match="rest before the motion"):
        (e,) = identify_campaign(cam, "double-integration")
        d = dynamic_plots.reconstructed_trajectory(cam, e)
    tj = cam.truth.joint(1)
    radius = np.linalg.norm(tj.axis_point)  # the axis point is the one nearest the S0 origin
    centre = d.basis.T @ tj.axis_point
    th, _, _ = quintic_move(d.t, 0.0, 2.0, 0.0, np.deg2rad(150.0))
    ex = _discretisation_bound(tj.axis_direction, tj.axis_point, d.t)
    # Circle through points each off by <= ex, over a 150 deg arc: the centre
    # and radius move by a few ex (4 ex taken, as for the estimator), plus
    # < 0.1 mm from the filter.
    assert abs(d.radius - radius) <= 4 * ex + 1e-4
    assert np.linalg.norm(d.circle_centre - centre) <= 4 * ex + 1e-4
    # Pointwise against the true path A + Rot(theta) (-A): integration error
    # plus the anchoring of the path by the fitted centre (twice its error).
    truth = centre + np.einsum("nij,j->ni", rot2(th), -centre)
    assert np.max(np.linalg.norm(d.path - truth, axis=1)) <= 9 * ex + 3e-4
    # The percussion correction matters at this level: without it the path
    # is off by far more (d omega^2 ~ 0.1 m/s^2 integrated twice).
    e0 = dataclasses.replace(e, percussion_offset_m=0.0)
    with pytest.warns(RuntimeWarning, match="rest before the motion"):
        d0 = dynamic_plots.reconstructed_trajectory(cam, e0)
    assert np.max(np.linalg.norm(d0.path - truth, axis=1)) > 10 * (9 * ex + 3e-4)


def test_joint_errors_against_known_perturbation(cosine, tmp_path):
    cam, est, _ = cosine
    perturbed = []
    for e, (angle, shift) in zip(est, ((2e-3, 3e-3), (0.5e-3, 7e-3))):
        tj = cam.truth.joint(e.joint)
        perp = tangent_basis(tj.axis_direction)[:, 0]
        z = rotation_about(perp, np.array([angle]))[0] @ tj.axis_direction
        other = np.cross(tj.axis_direction, perp)
        perturbed.append(
            dataclasses.replace(
                e,
                direction=z,
                point=tj.axis_point + shift * other,
                direction_std_rad=1e-3,
                point_std_m=2e-3,
            )
        )
    d = calibration_plots.joint_errors(perturbed, cam.truth)
    np.testing.assert_array_equal(d.joints, [1, 2])
    np.testing.assert_allclose(d.axis_error_rad, [2e-3, 0.5e-3], rtol=1e-9)
    np.testing.assert_allclose(d.point_error_m, [3e-3, 7e-3], rtol=1e-9)
    np.testing.assert_allclose(d.axis_std_rad, [1e-3, 1e-3])
    np.testing.assert_allclose(d.point_std_m, [2e-3, 2e-3])
    _check_png(calibration_plots.plot_joint_errors(perturbed, cam.truth, str(tmp_path / "e.png")))


@pytest.mark.parametrize("nominal", [True, False])
def test_plot_validation(tmp_path, nominal):
    _check_png(calibration_plots.plot_validation(_validation(nominal), str(tmp_path / "v.png")))
