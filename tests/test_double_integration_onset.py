"""Onset refinement of the double integration (not in Canepa et al.).

Eq. (11) starts from rest with a jump in angular acceleration; sampled at
500 Hz the jump's position inside a sample interval is lost and the
trapezoid rule leaves a velocity error of up to |a(t0+)| h / 2. These tests
put the jump at several sub-sample phases on closed-form data with a
quantised encoder and check the encoder-located onset and the corrected
integration against stated bounds.
"""

import numpy as np
import pytest

from identification.centre_double_integration import (
    ONSET_THRESHOLD_RAD,
    ONSET_WINDOW_S,
    fit_centre_double_integration,
    motion_onset,
    onset_corrected,
)
from identification.synthetic import cosine_move, quintic_move, triad_reading

D = 0.0182  # percussion offset, m (Canepa et al., sec. 3.1)
H = 1.0 / 500.0  # triad sample interval, s (paper, sec. 5)
COUNT = 2 * np.pi / 400000  # encoder resolution, rad
F0, THETA_S = 0.5, np.deg2rad(150.0)  # eq. (11) as in the paper's sec. 5
T = np.arange(1501) * H
T_REST = 0.5  # s of rest before the move
PHASES = [0.0, 0.1, 0.25, 0.5, 0.75, 0.9]  # jump position inside a sample interval, in h


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


LINES = [
    (_unit([1.0, 0.0, 0.0]), np.array([0.0, 0.1, 0.0])),
    (_unit([0.3, -0.8, 0.5]), np.array([0.4, 0.2, -0.3])),
    (_unit([0.0, 0.2, 1.0]), np.array([-0.9, 0.7, 0.4])),
]


def _quantised(theta):
    return np.round(theta / COUNT) * COUNT


def _onset_error_bound(t0, alpha0, w0):
    """Linearised worst case of the onset fit's t0 error, s.

    The fit is least squares in (t0, c2, c4) on the samples of the window;
    an error e_i of each angle moves t0 by sum_i P_0i e_i (P the
    pseudo-inverse of the Jacobian at the truth), so |e_i| <= half a count
    plus the model's truncation alpha0 w0^4 tau^6 / 720 bounds it by
    sum_i |P_0i| (COUNT / 2 + alpha0 w0^4 tau_i^6 / 720). Samples within a
    count of the threshold may or may not be selected: the bound is taken
    over both selections.
    """
    c2, c4 = alpha0 / 2, -alpha0 * w0**2 / 24
    dev = np.where(T > t0, THETA_S * (1 - np.cos(w0 * (T - t0))) / 2, 0.0)
    bounds = []
    for thr in (ONSET_THRESHOLD_RAD - COUNT, ONSET_THRESHOLD_RAD + COUNT):
        k1 = int(np.flatnonzero(dev > thr)[0])
        sel = np.flatnonzero((dev > thr) & (T <= T[k1] + ONSET_WINDOW_S))
        tau = T[sel] - t0
        jac = np.column_stack([-(2 * c2 * tau + 4 * c4 * tau**3), tau**2, tau**4])
        row = np.linalg.pinv(jac)[0]
        bounds.append(np.sum(np.abs(row) * (COUNT / 2 + alpha0 * w0**4 * tau**6 / 720)))
    return max(bounds)


@pytest.mark.parametrize("phase", PHASES)
def test_onset_located_within_quantisation_bound(phase):
    t0 = T_REST + phase * H
    th, _, _ = cosine_move(T, t0, F0, 0.0, THETA_S)
    w0 = 2 * np.pi * F0
    alpha0 = THETA_S * w0**2 / 2
    est, alpha_est = motion_onset(T, _quantised(th))
    bound = _onset_error_bound(t0, alpha0, w0)
    # The bound is a small fraction of a sample interval: the test can tell phases apart.
    assert bound < 0.05 * H
    assert abs(est - t0) <= bound
    assert abs(alpha_est - alpha0) < 0.01 * alpha0


def test_onset_refused_for_smooth_or_counter_swing_starts():
    th, _, _ = quintic_move(T, T_REST, 2.0, 0.0, THETA_S)  # zero acceleration at the start
    assert motion_onset(T, _quantised(th)) == (None, None)
    swing = np.where((T > 0.4) & (T < 0.5), -3e-4 * np.sin(np.pi * (T - 0.4) / 0.1), 0.0)
    th, _, _ = cosine_move(T, T_REST, F0, 0.0, THETA_S)
    assert motion_onset(T, _quantised(th + swing)) == (None, None)


def test_onset_corrected_trapezoid_is_exact_for_a_step():
    a = np.zeros((len(T), 2))
    t0 = T_REST + 0.3 * H
    a[T > t0] = [2.0, -1.0]
    out = onset_corrected(T, a, t0)
    k = int(np.searchsorted(T, t0, side="right"))
    # Trapezoid sum from rest to the end equals a (T_end - t0).
    total = H * (out[:-1] + out[1:]).sum(axis=0) / 2
    np.testing.assert_allclose(total, np.array([2.0, -1.0]) * (T[-1] - t0), rtol=0, atol=1e-12)
    assert np.all(out[: k - 1] == 0)
    # Without the correction the sum is off by a (t_k - t0 - h / 2).
    plain = H * (a[:-1] + a[1:]).sum(axis=0) / 2
    assert np.all(np.abs(plain - total) > 0.1 * H * np.abs([2.0, -1.0]))


def _cosine_bounds(z, p, t0, t0_est):
    """Velocity and position error bounds of the corrected integration, m/s and m.

    a is the sensor origin's acceleration in the fixed frame (derivatives by
    finite differences on a fine grid over the move). Velocity:
    |a(t0+)| |t0_est - t0| from the onset's error; 2.5 h^2 max|a'| over
    [t0, t0 + 2 h] for taking the acceleration constant, at a(t_(k+1)), over
    [t0, t_(k+1)] (onset_corrected); and the trapezoid rule's
    h^2 / 12 int |a''| dt on the rest (each interval's error is
    h^3 / 12 |a''(xi)|). Position: the span T times the velocity bound, plus
    the trapezoid rule's h^2 / 12 int |a'| dt on the exact velocity.
    """
    from identification.axis_direction import rotation_about

    tf = np.linspace(t0 + 1e-9, t0 + 1 / F0 - 1e-9, 40001)
    th, _, _ = cosine_move(tf, t0, F0, 0.0, THETA_S)
    pn = p - (p @ z) * z
    x = np.einsum("nij,j->ni", rotation_about(z, th), -pn)
    dt = tf[1] - tf[0]
    a = np.gradient(np.gradient(x, dt, axis=0), dt, axis=0)
    a1 = np.gradient(a, dt, axis=0)
    a2 = np.gradient(a1, dt, axis=0)
    inner = slice(5, -5)
    near = (tf >= t0) & (tf <= t0 + 2 * H + 10 * dt)
    near[:5] = False
    m1_onset = np.max(np.linalg.norm(a1[near], axis=1))
    int_a1 = np.sum(np.linalg.norm(a1[inner], axis=1)) * dt
    int_a2 = np.sum(np.linalg.norm(a2[inner], axis=1)) * dt
    a0 = np.linalg.norm(a[5])
    span = T[-1] - T[0]
    ev = a0 * abs(t0_est - t0) + 2.5 * H * H * m1_onset + H * H / 12 * int_a2
    ex = span * ev + H * H / 12 * int_a1
    return ev, ex


@pytest.mark.parametrize("phase", PHASES)
@pytest.mark.parametrize("z, p", LINES)
def test_corrected_double_integration_within_discretisation_bound(z, p, phase):
    t0 = T_REST + phase * H
    th, om, al = cosine_move(T, t0, F0, 0.0, THETA_S)
    a = triad_reading(th, om, al, z, p, np.zeros(3), D, np.zeros(3))
    thq = _quantised(th)
    truth = p - (p @ z) * z
    t0_est, _ = motion_onset(T, thq)
    _, ex = _cosine_bounds(z, p, t0, t0_est)
    # Circle through points each off by <= ex: the centre moves by a few ex
    # over the arc (factor 4, as for the paper's methods in
    # test_identification_centre.py, assumption).
    fit = fit_centre_double_integration(
        T,
        a,
        thq,
        z,
        percussion_offset_m=D,
        cutoff_hz=None,
        tolerance_m=1e-12,
        onset_correction=True,
    )
    err = np.linalg.norm(fit.point - truth)
    assert err <= 4 * ex
    # The 20 Hz zero-phase low-pass (paper, sec. 5) has unit gain at 0 Hz and
    # commutes with summation: it adds under 0.1 mm (as in
    # test_identification_centre.py).
    fitf = fit_centre_double_integration(
        T, a, thq, z, percussion_offset_m=D, cutoff_hz=20.0, onset_correction=True
    )
    assert np.linalg.norm(fitf.point - truth) <= 4 * ex + 1e-4
    # Without the correction, the jump's phase shows: the velocity error
    # a(t0+) |t_k - t0 - h / 2| integrates into a centre error beyond the
    # bound when the jump is within 0.1 h of a sample (at phase 1/2 the
    # trapezoid rule happens to be right).
    plain = fit_centre_double_integration(
        T, a, thq, z, percussion_offset_m=D, cutoff_hz=None, tolerance_m=1e-12
    )
    if abs(phase - 0.5) >= 0.4:
        assert np.linalg.norm(plain.point - truth) > 4 * ex


def test_onset_correction_through_the_pipeline(tmp_path):
    # Eq. (11) campaign with white noise 0.8 mm/s^2 (QA700, Table 1) and a
    # 400,000 count/rev encoder; the dynamic test's jump falls on a triad
    # sample (rest_s = 1 s at 500 Hz), the phase the trapezoid rule handles
    # worst. The prepared angle is the smoothed encoder, so the onset fit
    # starts a smoothing window after the departure (centre_double_integration).
    from formats.campaign import EXACT_PRECISION, read_campaign, write_campaign
    from identification.identify import identify_joint
    from identification.joint_motion import prepare_dynamic
    from identification.synthetic import SyntheticProtocol, synthetic_campaign

    # Axes well inclined to gravity and 30 one-degree steps (as in
    # test_identification_pipeline.py), so that the static test fixes the
    # directions well below the onset's effect.
    lines = [
        (_unit([1.0, 0.1, 0.05]), np.array([0.0, 0.45, -0.1])),
        (_unit([-0.5, 0.4, 0.3]), np.array([0.8, -0.2, 0.2])),
    ]
    proto = SyntheticProtocol(
        n_steps=30,
        settle_s=0.5,
        collect_s=0.5,
        settle_amplitude_m_s2=0.05,
        settle_time_constant_s=0.1,
    )
    rest_force = 9.80665 * _unit([0.15, -0.25, 1.0])  # specific force at rest in S0, m/s^2
    robot, sensor, tests, truth = synthetic_campaign(
        lines, f0=rest_force, protocol=proto, noise_std_m_s2=0.8e-3, seed=3
    )
    write_campaign(str(tmp_path), robot, sensor, tests, truth, precision=EXACT_PRECISION)
    cam = read_campaign(str(tmp_path))
    # The data have no lag: given as such, so that the double integration's
    # own lag search does not trade the onset error for a lag.
    for j in (1, 2):
        tj = cam.truth.joint(j)
        plain = identify_joint(cam, j, "double-integration", accel_delay_s=0.0)
        fixed = identify_joint(
            cam,
            j,
            "double-integration",
            accel_delay_s=0.0,
            centre_options={"onset_correction": True},
        )
        data = prepare_dynamic(cam, cam.test(j, "dynamic"), fixed.gravity)
        t0_est, _ = motion_onset(data.t[data.start :], data.theta[data.start :], skip_s=0.1)
        assert abs(t0_est - proto.rest_s) < 0.05 * H
        # Same bound as the closed-form case, with the noise's share: the
        # doubly integrated white noise over ~2.5 s is ~0.1 mm (1 std), 0.5 mm.
        _, ex = _cosine_bounds(tj.axis_direction, tj.axis_point, proto.rest_s, t0_est)
        tol = 4 * ex + 0.5e-3
        assert np.linalg.norm(fixed.point - tj.axis_point) < tol
        assert np.linalg.norm(plain.point - tj.axis_point) > tol
