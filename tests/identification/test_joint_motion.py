"""Encoder angles smoothed, differentiated and read between their samples."""

import numpy as np

from triadcal.identification.motion.joint_motion import JointMotion, smooth_joint_angle

EPS = np.finfo(float).eps


def _quintic(t, c=0.05):
    """theta = c t^5 (rad) and its first four derivatives."""
    return c * t**5, 5 * c * t**4, 20 * c * t**3, 60 * c * t**2, 120 * c * t


def test_motion_between_samples_follows_the_samples():
    # Exact samples of theta = c t^5 and its rates: what is left between
    # samples is the cubic spline's own error, at most (5/384) h^4 times the
    # largest fourth derivative (de Boor, A Practical Guide to Splines, for a
    # complete cubic spline; not-a-knot ends, far from them), plus the
    # rounding of a few flops on values of at most max|f|. A straight line
    # between samples h apart is off by h^2 / 8 of the second derivative
    # midway: 15 c t h^2 for alpha.
    h = 1e-3
    t = np.arange(0.0, 2.0 + h / 2, h)
    theta, omega, alpha, _, snap = _quintic(t)
    motion = JointMotion(t=t, theta=theta, omega=omega, alpha=alpha, rough=np.zeros(t.size, bool))
    mid = t[200:-200] + 0.5 * h
    got = motion.at(mid)
    want = _quintic(mid)
    fourth = (snap, np.full(t.size, 120 * 0.05), np.zeros(t.size))  # of theta, omega, alpha
    for g, w, f4, f in zip(got, want[:3], fourth, (theta, omega, alpha)):
        bound = 5 / 384 * h**4 * np.max(np.abs(f4)) + 64 * EPS * np.max(np.abs(f))
        assert np.max(np.abs(g - w)) <= bound
    linear = np.interp(mid, t, alpha)
    np.testing.assert_allclose(linear - want[2], 15 * 0.05 * mid * h**2, rtol=1e-3)


def test_smoothing_reproduces_a_quintic_at_its_samples():
    # A Savitzky-Golay filter of order 5 reproduces a quintic and its
    # derivatives exactly but for rounding. Its coefficients come from a
    # least-squares solve on the window's Vandermonde matrix V, so they carry
    # a relative error of up to cond(V) eps, and an output of derivative k
    # up to cond(V) eps sum|c_k| max|theta|: a bound for any machine.
    from scipy.signal import savgol_coeffs

    h = 1e-3
    t = np.arange(0.0, 2.0 + h / 2, h)
    theta = _quintic(t)
    motion = smooth_joint_angle(t, theta[0], window_s=0.05, polyorder=5)
    n = 51  # the window in samples: 0.05 s at 1 ms, odd
    V = np.vander(np.arange(-(n // 2), n // 2 + 1.0), 6, increasing=True)
    inner = slice(200, -200)
    for k, got in enumerate((motion.theta, motion.omega, motion.alpha)):
        c = savgol_coeffs(n, 5, deriv=k, delta=h, use="dot")
        bound = np.linalg.cond(V) * EPS * np.abs(c).sum() * np.max(np.abs(theta[0]))
        assert np.max(np.abs(got[inner] - theta[k][inner])) <= bound, k


def test_motion_outside_the_record_holds_its_end_values():
    h = 1e-3
    t = np.arange(0.0, 1.0 + h / 2, h)
    motion = smooth_joint_angle(t, 0.3 * t**2, window_s=0.05, polyorder=5)
    theta, omega, alpha = motion.at(np.array([-0.5, 2.0]))
    np.testing.assert_allclose(theta, [0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(omega, [0.0, 0.6], atol=1e-9)
    np.testing.assert_allclose(alpha, [0.6, 0.6], atol=1e-7)


def test_a_held_joints_deflection_is_read_through_its_response_to_the_tested_joint():
    # The tested joint turns by eq. 11 (f0 = 0.5 Hz, 1 rad); a held joint,
    # a stiff servo of 8 Hz and damping 0.3, deflects in response to the
    # tested joint's acceleration by a few counts (the truth: the servo's
    # equation integrated at 0.1 ms, its acceleration from that equation).
    from triadcal.identification.motion.joint_motion import held_joint_motion

    res = 2 * np.pi / 400_000  # rad a count
    h, fine = 1e-3, 10
    tf = np.arange(0.0, 8.0, h / fine)
    moving = (tf > 1.0) & (tf < 7.0)
    w0 = np.pi  # 2 pi f0, rad/s
    theta = np.where(moving, 0.5 * (1 - np.cos(w0 * (tf - 1.0))), 0.0)
    alpha = np.where(moving, 0.5 * w0**2 * np.cos(w0 * (tf - 1.0)), 0.0)
    wn, zeta, gain = 2 * np.pi * 8.0, 0.3, 1.5e-5  # rad/s, -, rad per rad/s^2
    x = v = 0.0
    defl, accel = np.zeros(tf.size), np.zeros(tf.size)
    for i, a in enumerate(alpha):  # semi-implicit Euler at h / 10
        acc = wn**2 * (gain * a - x) - 2 * zeta * wn * v
        v += acc * h / fine
        x += v * h / fine
        defl[i], accel[i] = x, acc
    t = tf[::fine]
    counts_driver = np.round(theta[::fine] / res)
    counts_held = np.round(defl[::fine] / res)
    assert 3 <= np.ptp(counts_held) <= 30  # a few counts, as a stiff servo
    driver = smooth_joint_angle(t, counts_driver * res, resolution_rad=res)
    modelled = held_joint_motion(t, counts_held * res, driver, resolution_rad=res)
    as_read = smooth_joint_angle(t, counts_held * res, resolution_rad=res)
    inside = (t > 1.2) & (t < 6.8)
    true = accel[::fine][inside]
    err_modelled = np.sqrt(np.mean((modelled.at(t[inside])[2] - true) ** 2))
    err_read = np.sqrt(np.mean((as_read.at(t[inside])[2] - true) ** 2))
    assert err_modelled < 0.3 * err_read, (err_modelled, err_read)
    # Where it was rough as read, it stays so.
    np.testing.assert_array_equal(modelled.rough, as_read.rough)
