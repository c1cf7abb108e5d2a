"""Joint angle, rate and acceleration from encoder counts; dynamic-test preparation.

The encoder counts of the joint under test are turned into the angle theta
(rad, relative to q_ref), and smoothed with a Savitzky-Golay filter that also
differentiates: omega = dtheta/dt (rad/s), alpha = domega/dt (rad/s^2). A
Savitzky-Golay filter of polynomial order p reproduces any polynomial of
degree <= p exactly, derivatives included (up to rounding), which the tests
use to state exact expectations.

:func:`prepare_dynamic` puts the dynamic test on the triad's time base and
subtracts the static model's gravity + bias, giving a_hat, the motion-induced
specific force of eq. (5) of Canepa et al. in S (m/s^2).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import maximum_filter1d
from scipy.signal import savgol_filter

#: Savitzky-Golay window, s (assumption: short against the 2 s period of
#: the paper's eq. 11 motion, f0 = 0.5 Hz, long against the 1 ms encoder
#: sampling so quantisation noise is averaged).
SMOOTHING_WINDOW_S = 0.1

#: Savitzky-Golay polynomial order (assumption).
SMOOTHING_ORDER = 5

#: The joint is taken to move where it is more than this many counts from
#: its first reading (assumption: above encoder dither).
MOTION_THRESHOLD_COUNTS = 10

#: A joint sample is "rough" (the local polynomial misses the motion, e.g. at
#: the jump of angular acceleration where eq. 11 starts) when the smoothing
#: misfit exceeds this many times the larger of the quantisation noise
#: (1 count / sqrt(12)) and the median misfit (assumption).
ROUGH_FACTOR = 4.0

#: Rest kept before the motion starts and after it ends, s (assumption).
REST_MARGIN_S = 0.2


@dataclass
class JointMotion:
    """Smoothed motion of one joint on the joint sensor's time base.

    Attributes
    ----------
    t : ndarray, shape (M,)
        s, uniformly spaced.
    theta : ndarray, shape (M,)
        rad from q_ref (smoothed).
    omega : ndarray, shape (M,)
        rad/s.
    alpha : ndarray, shape (M,)
        rad/s^2.
    rough : ndarray, shape (M,), bool
        Samples within one window of a place where the smoothing polynomial
        misses the measured angle, and the first and last half windows
        (one-sided fits): omega, alpha are less reliable there.
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    rough: np.ndarray
    _spline: CubicSpline | None = field(default=None, init=False, repr=False, compare=False)

    def at(self, t):
        """(theta, omega, alpha) at times ``t`` (s; held at the record's
        ends outside it), interpolated by a cubic spline: a straight line
        between samples would average them, losing (omega h)^2 / 8 of a
        signal's amplitude at angular frequency omega midway between
        samples h apart, so that the model's accelerations would shrink
        with the lag's fraction of a sample."""
        if self._spline is None:
            values = np.stack([self.theta, self.omega, self.alpha], axis=1)
            self._spline = CubicSpline(self.t, values, axis=0)
        out = self._spline(np.clip(t, self.t[0], self.t[-1]))
        return out[..., 0], out[..., 1], out[..., 2]


def smooth_joint_angle(
    t,
    angle,
    *,
    window_s=SMOOTHING_WINDOW_S,
    polyorder=SMOOTHING_ORDER,
    resolution_rad=0.0,
    rough_factor=ROUGH_FACTOR,
):
    """Savitzky-Golay smoothing and differentiation of a joint angle.

    Parameters
    ----------
    t : ndarray, shape (M,)
        Sample times, s. Non-uniform sampling is resampled onto a uniform
        grid of the median step by linear interpolation.
    angle : ndarray, shape (M,)
        Joint angle, rad.
    window_s : float
        Filter window, s (rounded to an odd number of samples).
    polyorder : int
        Polynomial order.
    resolution_rad : float
        Encoder resolution (rad a count), for the roughness test.
    rough_factor : float
        See ``ROUGH_FACTOR``.

    Returns
    -------
    JointMotion
    """
    t = np.asarray(t, dtype=float)
    angle = np.asarray(angle, dtype=float)
    dt = float(np.median(np.diff(t)))
    if np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt)) + 1)
        angle = np.interp(grid, t, angle)
        t = grid
    n = int(round(window_s / dt)) | 1
    n = max(n, polyorder + 2 + (polyorder % 2 == 0))
    if n > t.size:
        raise ValueError(
            f"joint record of {t.size} samples is shorter than the smoothing window ({n})"
        )
    theta = savgol_filter(angle, n, polyorder, deriv=0, mode="interp")
    omega = savgol_filter(angle, n, polyorder, deriv=1, delta=dt, mode="interp")
    alpha = savgol_filter(angle, n, polyorder, deriv=2, delta=dt, mode="interp")
    misfit = np.abs(angle - theta)
    level = max(resolution_rad / np.sqrt(12.0), float(np.median(misfit)))
    if level > 0:
        flagged = misfit > rough_factor * level
    else:
        flagged = misfit > 1e3 * np.finfo(float).eps * max(1.0, float(np.max(np.abs(angle))))
    rough = maximum_filter1d(flagged.astype(np.uint8), 2 * n + 1, mode="nearest") > 0
    # The first and last half windows come from one-sided fits: less accurate.
    rough[: n // 2 + 1] = True
    rough[-(n // 2 + 1) :] = True
    return JointMotion(t=t, theta=theta, omega=omega, alpha=alpha, rough=rough)


#: Lags of the tested joint's motion that a held joint's deflection is
#: regressed on, s (assumption: from 0.1 s before, for the encoder
#: smoothing's own spread, to 0.6 s after, several periods of a stiff
#: servo's ringing), every HELD_JOINT_LAG_STEP_S.
HELD_JOINT_LAGS_S = (-0.1, 0.6)
HELD_JOINT_LAG_STEP_S = 0.02

#: Window of the smoothing of what that regression leaves, s (assumption:
#: three times the encoder smoothing's, so that a held joint's slow motion
#: of its own is kept and its quantisation averaged).
HELD_JOINT_REST_WINDOW_S = 0.3

#: What the regression leaves is quantisation alone (and dropped) while its
#: RMS stays within this many counts (assumption: 0.5, against the 0.29 of
#: a reading rounded to its count, 1 / sqrt(12)).
HELD_JOINT_REST_COUNTS = 0.5


def coupling_regressors(driver, t):
    """Regressors (N, m) of a held joint's deflection at times ``t`` (s):
    the tested joint's (``driver``, a JointMotion) acceleration alpha and
    squared rate omega^2 at the lags of HELD_JOINT_LAGS_S, and a constant.
    A held joint is a stiff servo driven by the coupling torque
    M_ij alpha_j + C_ij omega_j^2: its deflection is, to first order, a
    linear time-invariant response to these."""
    _, omega, alpha = driver.at(t)
    dt = float(np.median(np.diff(t)))
    step = max(1, int(round(HELD_JOINT_LAG_STEP_S / dt)))
    lo, hi = (int(round(v / dt)) for v in HELD_JOINT_LAGS_S)
    cols = [np.ones_like(t)]
    for v in (alpha, omega**2):
        for lag in range(lo, hi + 1, step):
            shifted = np.zeros_like(v)
            if lag >= 0:
                shifted[lag:] = v[: v.size - lag]
            else:
                shifted[:lag] = v[-lag:]
            cols.append(shifted)
    return np.stack(cols, axis=1)


def held_joint_motion(t, angle, driver, *, window_s=SMOOTHING_WINDOW_S, resolution_rad=0.0):
    """The motion of a joint held while ``driver`` (the tested joint's
    JointMotion) turns, from its encoder angle (rad from q_ref) at ``t``
    (s). A held joint deflects by a few to a few hundred counts; smoothed
    as it reads, its quantisation, differentiated twice, and the
    smoothing's loss at the servo's few hertz are most of a dynamic test's
    misfit. It is instead fitted by its response to the tested joint's
    motion (:func:`coupling_regressors`, least squares over the whole
    test, which averages the quantisation out), plus what that fit leaves,
    smoothed over HELD_JOINT_REST_WINDOW_S, where that is more than
    quantisation (HELD_JOINT_REST_COUNTS; a few counts' deflection rounds
    to a staircase whose error follows the motion, which no smoothing
    removes); then smoothed and differentiated as
    :func:`smooth_joint_angle` does. ``rough`` is that of the angle as
    read, so that where a held joint's ringing escapes the smoothing stays
    marked."""
    raw = smooth_joint_angle(t, angle, window_s=window_s, resolution_rad=resolution_rad)
    n_rest = int(round(HELD_JOINT_REST_WINDOW_S / float(np.median(np.diff(raw.t))))) | 1
    if n_rest >= raw.t.size:
        return raw
    readings = np.interp(raw.t, np.asarray(t, dtype=float), np.asarray(angle, dtype=float))
    x = coupling_regressors(driver, raw.t)
    fit = x @ np.linalg.lstsq(x, readings, rcond=None)[0]
    left = readings - fit
    if resolution_rad > 0 and np.sqrt(np.mean(left**2)) > HELD_JOINT_REST_COUNTS * resolution_rad:
        fit = fit + savgol_filter(left, n_rest, 3, mode="interp")
    smooth = smooth_joint_angle(raw.t, fit, window_s=window_s, resolution_rad=resolution_rad)
    return dataclasses.replace(smooth, rough=raw.rough)


@dataclass
class DynamicData:
    """A dynamic test on the triad's time base, gravity + bias removed.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    a_hat : ndarray, shape (N, 3)
        Specific force minus the static model's prediction at the encoder
        angle, m/s^2 in S: the motion-induced part of eq. (5).
    theta, omega, alpha : ndarray, shape (N,)
        Encoder-derived angle (rad from q_ref), rate (rad/s), acceleration
        (rad/s^2) at the triad's sample times.
    start, stop : int
        Index range [start, stop) from rest before the motion to rest after.
    smooth : ndarray, shape (N,), bool
        False near places where the encoder smoothing misses the motion
        (:attr:`JointMotion.rough`); the direct fit skips those samples.
    """

    t: np.ndarray
    a_hat: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    start: int
    stop: int
    smooth: np.ndarray


def motion_range(
    t_joints, counts, t_accel, *, threshold_counts=MOTION_THRESHOLD_COUNTS, margin_s=REST_MARGIN_S
):
    """Triad index range [start, stop) covering the motion plus rest margins.

    Parameters
    ----------
    t_joints : ndarray, shape (M,)
        s.
    counts : ndarray, shape (M,)
        Readings of the moving joint, counts.
    t_accel : ndarray, shape (N,)
        s.
    threshold_counts : int
        Departure from the first reading that counts as motion.
    margin_s : float
        Rest kept on either side, s.
    """
    moving = np.abs(counts - counts[0]) > threshold_counts
    if not moving.any():
        raise ValueError("the joint under test never moves in this dynamic test")
    first = t_joints[np.argmax(moving)]
    settled = np.abs(counts - counts[-1]) > threshold_counts
    last = t_joints[len(settled) - 1 - np.argmax(settled[::-1])] if settled.any() else t_joints[-1]
    start = int(np.searchsorted(t_accel, first - margin_s))
    stop = int(np.searchsorted(t_accel, last + margin_s))
    return start, max(stop, start + 1)


def prepare_dynamic(
    campaign,
    record,
    static_model,
    *,
    window_s=SMOOTHING_WINDOW_S,
    polyorder=SMOOTHING_ORDER,
    accel_delay_s=0.0,
    rough_factor=ROUGH_FACTOR,
):
    """Bring a dynamic test onto the triad's time base and remove gravity + bias.

    Parameters
    ----------
    campaign : Campaign
    record : TestRecord
        A dynamic test.
    static_model : StaticModel or GravityPredictor
        From the same joint's static test: anything whose ``predict(theta)``
        gives gravity + bias (m/s^2 in S) at encoder angles theta (rad).
    window_s, polyorder
        Savitzky-Golay settings for the encoder (s, -).
    accel_delay_s : float
        Lag of the triad's samples behind the encoder's (s), e.g. the group
        delay of the triad's analog conditioning filter: triad sample k is
        taken to describe the motion at ``t_accel[k] - accel_delay_s``.
    rough_factor : float
        See ``ROUGH_FACTOR``; ``inf`` keeps every sample.

    Returns
    -------
    DynamicData
    """
    if record.kind != "dynamic":
        raise ValueError(f"{record.name}: expected a dynamic test, this one is {record.kind!r}")
    i = record.joint - 1
    counts = record.counts[:, i]
    angle = campaign.robot.counts_to_angles(counts, joint=record.joint)
    resolution = 2.0 * np.pi / float(campaign.robot.counts_per_revolution[i])
    motion = smooth_joint_angle(
        record.t_joints,
        angle,
        window_s=window_s,
        polyorder=polyorder,
        resolution_rad=resolution,
        rough_factor=rough_factor,
    )
    t = record.t_accel - accel_delay_s
    inside = (t >= motion.t[0]) & (t <= motion.t[-1])
    if not inside.all():
        t = t[inside]
        accel = record.accel[inside]
    else:
        accel = record.accel
    theta, omega, alpha = motion.at(t)
    a_hat = accel - static_model.predict(theta)
    start, stop = motion_range(record.t_joints, counts, t)
    smooth = np.interp(t, motion.t, motion.rough.astype(float)) == 0.0
    return DynamicData(
        t=t,
        a_hat=a_hat,
        theta=theta,
        omega=omega,
        alpha=alpha,
        start=start,
        stop=stop,
        smooth=smooth,
    )
