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
