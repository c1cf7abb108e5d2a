"""Encoder angles smoothed, differentiated and read between their samples."""

import numpy as np

from identification.joint_motion import smooth_joint_angle


def test_motion_between_samples_is_the_smoothed_polynomials():
    # theta = c t^5 (rad): a Savitzky-Golay filter of order 5 reproduces it
    # and its derivatives exactly, so any error left is the interpolation's.
    # Midway between samples h apart a straight line would be off by
    # h^2 / 8 of the second derivative: 15 c t h^2 for alpha = 20 c t^3,
    # about 1e-6 rad/s^2 here.
    h, c = 1e-3, 0.05
    t = np.arange(0.0, 2.0 + h / 2, h)
    motion = smooth_joint_angle(t, c * t**5, window_s=0.05, polyorder=5)
    mid = t[200:-200] + 0.5 * h
    theta, omega, alpha = motion.at(mid)
    np.testing.assert_allclose(theta, c * mid**5, rtol=0, atol=1e-10)
    np.testing.assert_allclose(omega, 5 * c * mid**4, rtol=0, atol=1e-9)
    # alpha keeps the filter's own rounding (about 1e-7 rad/s^2 at the
    # samples themselves) and adds nothing between them.
    at_samples = np.max(np.abs(motion.alpha[200:-200] - 20 * c * t[200:-200] ** 3))
    between = np.max(np.abs(alpha - 20 * c * mid**3))
    assert between <= 1.01 * at_samples + 1e-10, (between, at_samples)
    linear = np.interp(mid, motion.t, motion.alpha)
    assert np.max(np.abs(linear - 20 * c * mid**3)) > 5 * between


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
    from identification.joint_motion import held_joint_motion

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
