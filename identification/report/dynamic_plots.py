"""The dynamic test's figures (Canepa et al., Figs. 7-10): the power spectrum
of the triad's output, the output through a zero-phase low-pass, the sensor
origin's trajectory reconstructed by double integration, and the joint rate
from the encoder.

Every figure has a function that returns the data it draws (SI units), so the
values can be checked apart from the rendering. The campaign given with an
estimate must be the one it was identified from (after a triad
self-calibration, the corrected campaign of
:func:`triadcal.identification.static.triad_calibration.corrected_campaign`),
since the estimate's gravity model refers to its readings.

Units and frames
----------------
Times in s, specific force in m/s^2 along the axes of the sensor frame S,
joint angles in rad from the reference configuration q_ref, lengths in m
(plotted in mm). The joint frame of a joint is the plane of S0
perpendicular to its identified axis z, with the basis
:func:`~triadcal.identification.static.axis_direction.tangent_basis` (the
paper's x_w, y_w) and its origin at the origin of S0 (the sensor origin at
q_ref).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import welch

from triadcal.identification.motion.fixed_frame import rot2
from triadcal.identification.motion.joint_motion import prepare_dynamic, smooth_joint_angle
from triadcal.identification.motion.signal import CUTOFF_HZ, FILTER_ORDER, lowpass
from triadcal.identification.per_joint.centre_double_integration import (
    DoubleIntegrationOptions,
    double_integration_path,
)
from triadcal.identification.report.plot_common import (
    AXIS_COLOURS,
    AXIS_LABELS,
    decimate_minmax,
    legend_on_top,
    new_figure,
    save_png,
)
from triadcal.identification.static.axis_direction import tangent_basis

#: Corner of the low-pass in Figs. 8 and 10, Hz (Canepa et al., sec. 5).
PAPER_FIGURE_CUTOFF_HZ = 20.0

#: The Welch segment is long enough for this many frequency bins per f0
#: (assumption: resolves the fundamental and its first harmonics).
BINS_PER_FUNDAMENTAL = 4


# --------------------------------------------------------------------------
# Fig. 7: spectrum
# --------------------------------------------------------------------------


def motion_fundamental_hz(t, theta):
    """Fundamental f0 (Hz) of an eq. (11) motion, from the encoder angle.

    theta = theta0 + theta_s (1 - cos 2 pi f0 t) / 2 crosses half its span
    at T/4 and 3T/4 of each period T = 1 / f0, so f0 = 1 / (2 (t_down -
    t_up)) with t_up, t_down the first upward and the next downward crossing
    of half the largest departure from the first sample. Exact for eq. (11);
    for another rest-to-rest motion, the inverse of twice its time above
    half span.

    Parameters
    ----------
    t : ndarray, shape (M,)
        s.
    theta : ndarray, shape (M,)
        Joint angle, rad.

    Returns
    -------
    float or None
        Hz; None when the motion never comes back below half span.
    """
    t = np.asarray(t, dtype=float)
    dev = np.abs(np.asarray(theta, dtype=float) - theta[0])
    top = float(dev.max())
    if top == 0.0:
        return None
    above = dev >= 0.5 * top
    i_up = int(np.argmax(above))
    below = np.flatnonzero(~above[i_up:])
    if below.size == 0:
        return None
    i_dn = i_up + int(below[0])

    def crossing(i):  # linear interpolation between samples i-1 and i
        d0, d1 = dev[i - 1] - 0.5 * top, dev[i] - 0.5 * top
        return t[i - 1] + (t[i] - t[i - 1]) * d0 / (d0 - d1) if d1 != d0 else t[i]

    if i_up == 0:
        return None
    half = crossing(i_dn) - crossing(i_up)
    return 1.0 / (2.0 * half) if half > 0 else None


@dataclass
class DynamicSpectrum:
    """What the spectrum figure draws.

    Attributes
    ----------
    frequency : ndarray, shape (K,)
        Hz.
    psd : ndarray, shape (K, 3)
        One-sided power spectral density of each triad axis (mean removed),
        (m/s^2)^2/Hz.
    f0_hz : float or None
        Fundamental of the joint motion (eq. 11), Hz.
    cutoff_hz : float
        Low-pass corner of the centre methods, Hz.
    nperseg : int
        Welch segment length, samples.
    """

    frequency: np.ndarray
    psd: np.ndarray
    f0_hz: float | None
    cutoff_hz: float
    nperseg: int


def _joint_angle(campaign, record):
    i = record.joint - 1
    return campaign.robot.counts_to_angles(record.counts[:, i], joint=record.joint)


def dynamic_spectrum(campaign, joint, *, cutoff_hz=CUTOFF_HZ, f0_hz=None, nperseg=None):
    """Data of Fig. 7: Welch power spectrum of the dynamic test's triad output.

    Parameters
    ----------
    campaign : Campaign
    joint : int
        1-based joint number.
    cutoff_hz : float
        Low-pass corner to mark, Hz (default: the one the centre methods use).
    f0_hz : float, optional
        Fundamental of the motion, Hz; by default from the encoder
        (:func:`motion_fundamental_hz`).
    nperseg : int, optional
        Welch segment length; by default long enough for
        ``BINS_PER_FUNDAMENTAL`` bins per f0 (at most the whole record).

    Returns
    -------
    DynamicSpectrum
    """
    record = campaign.test(joint, "dynamic")
    if f0_hz is None:
        f0_hz = motion_fundamental_hz(record.t_joints, _joint_angle(campaign, record))
    fs = 1.0 / float(np.median(np.diff(record.t_accel)))
    n = record.t_accel.size
    if nperseg is None:
        want = BINS_PER_FUNDAMENTAL * fs / f0_hz if f0_hz else n
        nperseg = int(min(n, 2 ** int(np.ceil(np.log2(max(want, 16))))))
    f, p = welch(record.accel, fs=fs, nperseg=nperseg, detrend="constant", axis=0)
    return DynamicSpectrum(
        frequency=f, psd=p, f0_hz=f0_hz, cutoff_hz=float(cutoff_hz), nperseg=int(nperseg)
    )


def plot_dynamic_spectrum(campaign, joint, path, *, cutoff_hz=CUTOFF_HZ):
    """Fig. 7: power spectrum of the triad's output in the dynamic test.

    Log-scale power spectral density ((m/s^2)^2/Hz) of each axis against
    frequency (Hz), with the eq. (11) fundamental f0 and the low-pass corner
    marked.

    Parameters
    ----------
    campaign : Campaign
    joint : int
        1-based joint number.
    path : str
        PNG written.
    cutoff_hz : float
        Corner marked, Hz.

    Returns
    -------
    str
        ``path``.
    """
    d = dynamic_spectrum(campaign, joint, cutoff_hz=cutoff_hz)
    fig, ax = new_figure()
    a = ax[0, 0]
    keep = d.frequency > 0
    for k in range(3):
        a.semilogy(
            d.frequency[keep],
            d.psd[keep, k],
            color=AXIS_COLOURS[k],
            lw=0.8,
            label=f"a{AXIS_LABELS[k]}",
        )
    if d.f0_hz:
        a.axvline(d.f0_hz, color="k", ls="--", lw=0.8, label=f"f0 = {d.f0_hz:.3g} Hz (eq. 11)")
    a.axvline(
        d.cutoff_hz, color="tab:red", ls=":", lw=1.0, label=f"low-pass corner {d.cutoff_hz:.3g} Hz"
    )
    a.set_xscale("log")
    positive = d.psd[keep][d.psd[keep] > 0]
    if positive.size:
        # Noise-free data reaches rounding level; 14 decades show everything else.
        a.set_ylim(max(positive.min(), 1e-14 * positive.max()) / 2.0, positive.max() * 5.0)
    a.set_xlabel("frequency [Hz]")
    a.set_ylabel("power spectral density [(m/s$^2$)$^2$/Hz]")
    a.set_title(f"Joint {joint}: power spectrum of the triad output, dynamic test (Fig. 7)")
    a.grid(True, which="both", lw=0.3, alpha=0.5)
    a.legend(loc="upper right", fontsize="small")
    return save_png(fig, path)


# --------------------------------------------------------------------------
# Fig. 8: filtered dynamic output
# --------------------------------------------------------------------------


def dynamic_output(campaign, joint, *, cutoff_hz=PAPER_FIGURE_CUTOFF_HZ, order=FILTER_ORDER):
    """Data of Fig. 8: the dynamic test's triad output through a zero-phase low-pass.

    Parameters
    ----------
    campaign : Campaign
    joint : int
        1-based joint number.
    cutoff_hz : float
        Butterworth corner, Hz.
    order : int
        Butterworth order (applied forwards and backwards).

    Returns
    -------
    t : ndarray, shape (N,)
        s.
    filtered : ndarray, shape (N, 3)
        Specific force, m/s^2 in S, gravity included.
    """
    record = campaign.test(joint, "dynamic")
    return record.t_accel, lowpass(record.t_accel, record.accel, cutoff_hz, order)


def plot_dynamic_output(campaign, joint, path, cutoff_hz=PAPER_FIGURE_CUTOFF_HZ):
    """Fig. 8: the triad's output in the dynamic test, zero-phase low-passed.

    The raw samples are drawn faintly behind the filtered output (m/s^2, in
    S) against time (s).

    Parameters
    ----------
    campaign : Campaign
    joint : int
        1-based joint number.
    path : str
        PNG written.
    cutoff_hz : float
        Butterworth corner, Hz (the paper's figure: 20 Hz).

    Returns
    -------
    str
        ``path``.
    """
    record = campaign.test(joint, "dynamic")
    t, af = dynamic_output(campaign, joint, cutoff_hz=cutoff_hz)
    tr, ar = decimate_minmax(record.t_accel, record.accel)
    tf, af = decimate_minmax(t, af)
    fig, ax = new_figure()
    a = ax[0, 0]
    for k in range(3):
        a.plot(tr, ar[:, k], color=AXIS_COLOURS[k], lw=0.4, alpha=0.3)
        a.plot(tf, af[:, k], color=AXIS_COLOURS[k], lw=1.0, label=f"a{AXIS_LABELS[k]}, filtered")
    a.set_xlabel("time [s]")
    a.set_ylabel("specific force in S [m/s$^2$]")
    a.set_title(
        f"Joint {joint}: triad output, dynamic test, zero-phase Butterworth "
        f"{cutoff_hz:g} Hz (Fig. 8; raw faint)"
    )
    a.grid(True, lw=0.3, alpha=0.5)
    legend_on_top(a, 3, 0.15)
    return save_png(fig, path)


# --------------------------------------------------------------------------
# Fig. 9: reconstructed trajectory
# --------------------------------------------------------------------------


@dataclass
class ReconstructedTrajectory:
    """The sensor origin's trajectory by double integration, in the joint frame.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    theta : ndarray, shape (N,)
        Encoder angle, rad from q_ref.
    path : ndarray, shape (N, 2)
        Sensor origin in the joint frame (S0 plane perpendicular to z, basis
        ``basis``, origin at the S0 origin), m.
    circle_centre : ndarray, shape (2,)
        Centre of the circle fitted to ``path``, m, joint frame.
    radius : float
        Its radius, m.
    identified_centre : ndarray, shape (2,)
        The estimate's axis point in the joint frame, m.
    truth_centre : ndarray, shape (2,) or None
        The true axis point in the joint frame, m, when the campaign has
        the truth.
    basis : ndarray, shape (3, 2)
        x_w, y_w of the joint frame, unit vectors in S0.
    iterations : int
        Percussion-correction passes made.
    """

    t: np.ndarray
    theta: np.ndarray
    path: np.ndarray
    circle_centre: np.ndarray
    radius: float
    identified_centre: np.ndarray
    truth_centre: np.ndarray | None
    basis: np.ndarray
    iterations: int


#: Fig. 9 draws method 1's integration with its default options; the noise
#: covariance is not drawn.
TRAJECTORY_OPTIONS = DoubleIntegrationOptions(noise_covariance=False)


def reconstructed_trajectory(campaign, estimate, options=TRAJECTORY_OPTIONS):
    """Data of Fig. 9: double integration of the dynamic test (paper method 1).

    :func:`~triadcal.identification.per_joint.centre_double_integration.double_integration_path`,
    the integration that method 1 fits its circle to: the dynamic
    test with the estimate's gravity + bias removed (and its triad lag),
    zero-phase low-passed, percussion-corrected (eq. 9-10, iterated),
    rotated into the fixed frame with the encoder angle (eq. 6) and
    integrated twice from rest (eq. 7-8), then a circle fit. Positions start
    at the sensor origin's place at the first angle, found from the circle
    centre and the condition that the origin is at the S0 origin at q_ref.

    Parameters
    ----------
    campaign : Campaign
    estimate : JointEstimate
        Its direction z (joint frame), gravity model, percussion offset d
        and delay are used.
    options : DoubleIntegrationOptions
        As in ``fit_centre_double_integration``.

    Returns
    -------
    ReconstructedTrajectory
        Lengths in m.
    """
    record = campaign.test(estimate.joint, "dynamic")
    delay = float(getattr(estimate.centre, "delay_s", 0.0) or 0.0)
    data = prepare_dynamic(campaign, record, estimate.gravity, accel_delay_s=delay)
    z = np.asarray(estimate.direction, dtype=float)
    z = z / np.linalg.norm(z)
    path = double_integration_path(
        data.t,
        data.a_hat,
        data.theta,
        z,
        percussion_offset_m=float(estimate.percussion_offset_m),
        omega=data.omega,
        start=data.start,
        stop=data.stop,
        options=options,
    )
    tt, th, x, centre, radius, done = (
        path.t,
        path.theta,
        path.position,
        path.centre,
        path.radius,
        path.iterations,
    )
    # Axis in the joint frame: A = Rot(-theta0) c; origin at theta0: A - c.
    axis_2d = rot2(np.array([-th[0]]))[0] @ centre
    offset = axis_2d - centre
    basis = tangent_basis(z)
    truth_centre = None
    if campaign.truth is not None:
        try:
            truth_centre = basis.T @ np.asarray(
                campaign.truth.joint(estimate.joint).axis_point, dtype=float
            )
        except KeyError:
            truth_centre = None
    return ReconstructedTrajectory(
        t=tt,
        theta=th,
        path=x + offset,
        circle_centre=axis_2d,
        radius=float(radius),
        identified_centre=basis.T @ np.asarray(estimate.point, dtype=float),
        truth_centre=truth_centre,
        basis=basis,
        iterations=done,
    )


def plot_reconstructed_trajectory(campaign, estimate, path):
    """Fig. 9: trajectory of the sensor origin in the joint frame.

    The double-integrated path (mm, joint frame: S0 plane perpendicular to
    the identified axis), the circle fitted to it and its centre, the
    identified centre (the estimate's method) and, when known, the true one.

    Parameters
    ----------
    campaign : Campaign
    estimate : JointEstimate
    path : str
        PNG written.

    Returns
    -------
    str
        ``path``.
    """
    d = reconstructed_trajectory(campaign, estimate)
    fig, ax = new_figure(right=0.66)
    a = ax[0, 0]
    mm = 1e3
    p = d.path * mm
    a.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.5, label="double integration (method 1)")
    a.plot(p[0, 0], p[0, 1], "o", color="tab:blue", ms=7, mfc="none", label="start")
    a.plot(p[-1, 0], p[-1, 1], "o", color="tab:blue", ms=4, label="end")
    phi = np.linspace(0.0, 2.0 * np.pi, 361)
    c = d.circle_centre * mm
    a.plot(
        c[0] + d.radius * mm * np.cos(phi),
        c[1] + d.radius * mm * np.sin(phi),
        color="0.6",
        lw=0.8,
        ls="--",
        label=f"fitted circle, r = {d.radius * mm:.1f} mm",
    )
    a.plot(*c, "+", color="0.3", ms=12, mew=1.5, label="circle centre")
    ic = d.identified_centre * mm
    a.plot(
        *ic, "x", color="tab:red", ms=10, mew=1.5, label=f"identified centre ({estimate.method})"
    )
    if d.truth_centre is not None:
        tc = d.truth_centre * mm
        a.plot(*tc, "s", mfc="none", color="tab:green", ms=9, mew=1.2, label="true centre")
    a.plot(0.0, 0.0, ".", color="k", ms=4, label="S0 origin (sensor at q$_{ref}$)")

    def gap_mm(p, q):
        return mm * np.linalg.norm(p - q)

    lines = [
        f"|circle centre - identified| = {gap_mm(d.circle_centre, d.identified_centre):.2f} mm"
    ]
    if d.truth_centre is not None:
        lines += [
            f"|circle centre - true| = {gap_mm(d.circle_centre, d.truth_centre):.2f} mm",
            f"|identified - true| = {gap_mm(d.identified_centre, d.truth_centre):.2f} mm",
        ]
    lines.append(f"{len(d.t)} samples over {d.t[-1] - d.t[0]:.2f} s, {d.iterations} passes")
    a.text(
        1.02, 0.0, "\n".join(lines), transform=a.transAxes, fontsize="small", va="bottom", ha="left"
    )
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("x$_w$ [mm]")
    a.set_ylabel("y$_w$ [mm]")
    a.set_title(
        f"Joint {estimate.joint}: sensor-origin trajectory in the joint frame (Fig. 9)", loc="left"
    )
    a.grid(True, lw=0.3, alpha=0.5)
    a.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small", borderaxespad=0.0)
    return save_png(fig, path)


# --------------------------------------------------------------------------
# Fig. 10: encoder velocity
# --------------------------------------------------------------------------


def encoder_velocity(campaign, joint, *, cutoff_hz=PAPER_FIGURE_CUTOFF_HZ, order=FILTER_ORDER):
    """Data of Fig. 10: joint rate from the encoder, low-passed then differentiated.

    Parameters
    ----------
    campaign : Campaign
    joint : int
        1-based joint number.
    cutoff_hz : float
        Zero-phase Butterworth corner applied to the angle, Hz.
    order : int
        Butterworth order.

    Returns
    -------
    t : ndarray, shape (M,)
        Joint sample times, s.
    omega : ndarray, shape (M,)
        d theta / dt of the filtered angle (central differences), rad/s.
    omega_smoothed : ndarray, shape (M',)
        The Savitzky-Golay rate the identification uses
        (:func:`~triadcal.identification.motion.joint_motion.smooth_joint_angle`), rad/s,
        on its own uniform grid ``t_smoothed``.
    t_smoothed : ndarray, shape (M',)
        s.
    """
    record = campaign.test(joint, "dynamic")
    theta = _joint_angle(campaign, record)
    t = record.t_joints
    omega = np.gradient(lowpass(t, theta, cutoff_hz, order), t)
    res = 2.0 * np.pi / float(campaign.robot.counts_per_revolution[joint - 1])
    motion = smooth_joint_angle(t, theta, resolution_rad=res)
    return t, omega, motion.omega, motion.t


def plot_encoder_velocity(campaign, joint, path):
    """Fig. 10: joint rate (rad/s) from the encoder against time (s).

    The angle low-passed (zero-phase Butterworth, 20 Hz) then differentiated,
    as in the paper, with the Savitzky-Golay rate used by the
    identification drawn dashed.

    Parameters
    ----------
    campaign : Campaign
    joint : int
        1-based joint number.
    path : str
        PNG written.

    Returns
    -------
    str
        ``path``.
    """
    t, om, om_sg, t_sg = encoder_velocity(campaign, joint)
    t1, om1 = decimate_minmax(t, om)
    t2, om2 = decimate_minmax(t_sg, om_sg)
    fig, ax = new_figure()
    a = ax[0, 0]
    a.plot(
        t1,
        om1,
        color="tab:blue",
        lw=1.2,
        label=f"low-pass {PAPER_FIGURE_CUTOFF_HZ:g} Hz, then d/dt",
    )
    a.plot(
        t2,
        om2,
        color="tab:orange",
        lw=0.8,
        ls="--",
        label="Savitzky-Golay (used by the identification)",
    )
    a.set_xlabel("time [s]")
    a.set_ylabel("joint rate [rad/s]")
    a.set_title(f"Joint {joint}: angular velocity from the encoder, dynamic test (Fig. 10)")
    a.grid(True, lw=0.3, alpha=0.5)
    legend_on_top(a, 2, 0.15)
    return save_png(fig, path)
