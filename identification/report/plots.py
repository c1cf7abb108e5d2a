"""Figures of a calibration campaign, after Canepa et al., figs. 6-10.

Per identified joint:

* ``joint<j>_static.png`` (Fig. 6): the triad's three outputs during the
  static test with the still windows the estimator used, the window means
  against the joint angle with the fitted static model, and their residuals;
* ``joint<j>_spectrum.png`` (Fig. 7): power spectral density of the triad's
  output in the dynamic test, with the fundamental f0 of the eq. (11) motion
  and the low-pass corner marked;
* ``joint<j>_dynamic.png`` (Fig. 8): the triad's output in the dynamic test
  through a zero-phase Butterworth low-pass (20 Hz in the paper);
* ``joint<j>_trajectory.png`` (Fig. 9): the trajectory of the sensor origin
  in the joint frame reconstructed by double integration (paper method 1),
  with the fitted circle, its centre and the identified centre;
* ``joint<j>_velocity.png`` (Fig. 10): the joint rate from the encoder,
  low-passed then differentiated;

and for the whole campaign ``errors.png`` (axis and point errors against the
truth, with the estimators' one-sigma) and ``validation.png`` (end-point
position errors of the identified and the nominal model).

Every figure has a function that returns the data it draws (SI units), so the
values can be checked apart from the rendering. The campaign given with an
estimate must be the one it was identified from (after a triad
self-calibration, the corrected campaign of
:func:`triadcal.identification.static.triad_calibration.corrected_campaign`), since the
estimate's still windows and gravity model refer to its readings. Figures are drawn on
:class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no global
state), rendered to PNG bytes and written atomically.

Units and frames
----------------
Times in s, specific force in m/s^2 along the axes of the sensor frame S,
joint angles in rad from the reference configuration q_ref (plotted in deg),
lengths in m (plotted in mm where small). The joint frame of a joint is the
plane of S0 perpendicular to its identified axis z, with the basis
:func:`~triadcal.identification.static.axis_direction.tangent_basis` (the paper's x_w, y_w)
and its origin at the origin of S0 (the sensor origin at q_ref).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.signal import welch

from triadcal.formats.atomic import write_bytes_atomic
from triadcal.identification.motion.fixed_frame import rot2
from triadcal.identification.motion.joint_motion import prepare_dynamic, smooth_joint_angle
from triadcal.identification.motion.signal import CUTOFF_HZ, FILTER_ORDER, lowpass
from triadcal.identification.per_joint.centre_double_integration import (
    DoubleIntegrationOptions,
    double_integration_path,
)
from triadcal.identification.static.axis_direction import tangent_basis
from triadcal.kinematics.transforms import angle_between

#: Size of every figure, inches (width, height).
FIGURE_SIZE_IN = (8.0, 6.0)

#: Resolution of every figure, dots per inch: the PNGs are
#: FIGURE_SIZE_IN * DPI pixels.
DPI = 100

#: Most points drawn of one time series; longer series are reduced to the
#: minimum and maximum of each of MAX_PLOT_POINTS / 2 bins, which keeps the
#: envelope (settling oscillations included) at a fraction of the cost.
MAX_PLOT_POINTS = 4000

#: Corner of the low-pass in Figs. 8 and 10, Hz (Canepa et al., sec. 5).
PAPER_FIGURE_CUTOFF_HZ = 20.0

#: The Welch segment is long enough for this many frequency bins per f0
#: (assumption: resolves the fundamental and its first harmonics).
BINS_PER_FUNDAMENTAL = 4

AXIS_LABELS = ("x", "y", "z")
AXIS_COLOURS = ("tab:blue", "tab:orange", "tab:green")


# --------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------


#: Fixed margins (fractions of the figure) by grid shape; a layout engine
#: would cost about as much as the drawing itself.
_MARGINS = {
    (1, 1): dict(left=0.10, right=0.97, bottom=0.09, top=0.93),
    (2, 1): dict(left=0.10, right=0.97, bottom=0.08, top=0.94, hspace=0.35),
    (3, 1): dict(left=0.10, right=0.97, bottom=0.08, top=0.95, hspace=0.6),
    (1, 2): dict(left=0.08, right=0.98, bottom=0.09, top=0.93, wspace=0.22),
}


def _new_figure(nrows=1, ncols=1, **margins):
    fig = Figure(figsize=FIGURE_SIZE_IN, dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    fig.subplots_adjust(**{**_MARGINS[(nrows, ncols)], **margins})
    return fig, axes


def _legend_on_top(ax, ncol, fraction=0.3):
    """Legend in one row at the top of ``ax``, in headroom added above the data."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + fraction * (hi - lo))
    ax.legend(loc="upper right", fontsize="small", ncol=ncol, framealpha=0.9)


def _save(fig, path):
    """Render ``fig`` to PNG bytes and write them atomically to ``path``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    path = os.fspath(path)
    write_bytes_atomic(path, buf.getvalue())
    return path


def decimate_minmax(t, y, max_points=MAX_PLOT_POINTS):
    """Reduce a time series to the minimum and maximum of each bin, for drawing.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times, s.
    y : ndarray, shape (N,) or (N, k)
        Values (any unit).
    max_points : int
        Most points returned.

    Returns
    -------
    t_out : ndarray, shape (M,)
        Bin centre times, each twice, s.
    y_out : ndarray, shape (M,) or (M, k)
        Minimum then maximum of each column in each bin. ``t`` and ``y``
        unchanged when N <= max_points.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    if n <= max_points:
        return t, y
    bins = max(1, max_points // 2)
    size = int(np.ceil(n / bins))
    bins = int(np.ceil(n / size))
    pad = bins * size - n
    yy = y.reshape(n, -1)
    if pad:
        yy = np.concatenate([yy, np.repeat(yy[-1:], pad, axis=0)])
        tt = np.concatenate([t, np.repeat(t[-1], pad)])
    else:
        tt = t
    yb = yy.reshape(bins, size, -1)
    tmid = 0.5 * (tt.reshape(bins, size)[:, 0] + tt.reshape(bins, size)[:, -1])
    out = np.empty((2 * bins, yy.shape[1]))
    out[0::2] = yb.min(axis=1)
    out[1::2] = yb.max(axis=1)
    t_out = np.repeat(tmid, 2)
    return t_out, (out if y.ndim > 1 else out[:, 0])


# --------------------------------------------------------------------------
# Fig. 6: static test
# --------------------------------------------------------------------------


@dataclass
class StaticOutput:
    """What the static-test figure draws.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Times of the drawn samples, s (decimated, see :func:`decimate_minmax`).
    accel : ndarray, shape (M, 3)
        Specific force, m/s^2 in S.
    windows : ndarray, shape (K, 2)
        (t_start, t_end) of each still window the estimator used, s.
    window_angle : ndarray, shape (K,)
        Joint angle of each window, rad from q_ref.
    window_mean : ndarray, shape (K, 3)
        Mean specific force of each window, m/s^2 in S.
    model_angle : ndarray, shape (L,)
        Angles of the static model curve, rad.
    model : ndarray, shape (L, 3)
        The fitted static model (gravity + bias at rest), m/s^2 in S.
    residual : ndarray, shape (K, 3)
        window_mean minus the model at window_angle, m/s^2.
    """

    t: np.ndarray
    accel: np.ndarray
    windows: np.ndarray
    window_angle: np.ndarray
    window_mean: np.ndarray
    model_angle: np.ndarray
    model: np.ndarray
    residual: np.ndarray


def static_output(campaign, estimate, *, max_points=MAX_PLOT_POINTS):
    """Data of Fig. 6 for one joint: static-test output and its still windows.

    Parameters
    ----------
    campaign : Campaign
    estimate : JointEstimate
        Its ``windows`` (the ones the estimator used) and ``static_model``
        are drawn; nothing is recomputed.
    max_points : int
        Most samples drawn of the output.

    Returns
    -------
    StaticOutput
    """
    record = campaign.test(estimate.joint, "static")
    t, a = decimate_minmax(record.t_accel, record.accel, max_points)
    wins = estimate.windows
    spans = np.array([[w.t_start, w.t_end] for w in wins], dtype=float).reshape(-1, 2)
    ang = np.array([w.angle for w in wins], dtype=float)
    mean = np.array([w.specific_force for w in wins], dtype=float).reshape(-1, 3)
    lo, hi = (ang.min(), ang.max()) if ang.size else (0.0, 0.0)
    pad = 0.05 * (hi - lo)
    th = np.linspace(lo - pad, hi + pad, 200)
    model = estimate.static_model.predict(th)
    residual = mean - estimate.static_model.predict(ang) if ang.size else np.zeros((0, 3))
    return StaticOutput(
        t=t,
        accel=a,
        windows=spans,
        window_angle=ang,
        window_mean=mean,
        model_angle=th,
        model=model,
        residual=residual,
    )


def plot_static_output(campaign, estimate, path):
    """Fig. 6: the triad's output in the static test of one joint.

    Three panels: the three outputs (m/s^2, in S) against time with the
    still windows shaded; the window means against the joint angle (deg from
    q_ref) with the fitted static model; the residuals of the means
    (mm/s^2).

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
    d = static_output(campaign, estimate)
    j = estimate.joint
    fig, ax = _new_figure(3, 1)
    a0, a1, a2 = ax[:, 0]
    for k in range(3):
        a0.plot(d.t, d.accel[:, k], color=AXIS_COLOURS[k], lw=0.6, label=f"a{AXIS_LABELS[k]}")
    if len(d.windows):
        ylo, yhi = a0.get_ylim()
        a0.broken_barh(
            [(s, e - s) for s, e in d.windows],
            (ylo, yhi - ylo),
            facecolors="0.85",
            zorder=0,
            label=f"still windows ({len(d.windows)})",
        )
        a0.set_ylim(ylo, yhi)
    a0.set_xlabel("time [s]")
    a0.set_ylabel("specific force in S [m/s$^2$]")
    a0.set_title(f"Joint {j}: triad output during the static test (Fig. 6)")
    _legend_on_top(a0, 4)
    deg_w, deg_m = np.rad2deg(d.window_angle), np.rad2deg(d.model_angle)
    # Changes from the first window show the rotation of gravity at any span.
    ref = d.window_mean[0] if len(d.window_mean) else np.zeros(3)
    for k in range(3):
        a1.plot(deg_m, d.model[:, k] - ref[k], color=AXIS_COLOURS[k], lw=1.0)
        a1.plot(
            deg_w,
            d.window_mean[:, k] - ref[k],
            "o",
            color=AXIS_COLOURS[k],
            ms=3,
            label=f"a{AXIS_LABELS[k]} (first {ref[k]:.3f})",
        )
        a2.plot(deg_w, 1e3 * d.residual[:, k], ".-", color=AXIS_COLOURS[k], ms=3, lw=0.5)
    a1.set_xlabel("joint angle from q$_{ref}$ [deg]")
    a1.set_ylabel("change of mean [m/s$^2$]")
    a1.set_title("still-window means (dots) and fitted static model (lines), from the first window")
    _legend_on_top(a1, 3)
    a2.axhline(0.0, color="0.5", lw=0.5)
    a2.set_xlabel("joint angle from q$_{ref}$ [deg]")
    a2.set_ylabel("residual [mm/s$^2$]")
    a2.set_title("window mean minus static model")
    return _save(fig, path)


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
    fig, ax = _new_figure()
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
    return _save(fig, path)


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
    fig, ax = _new_figure()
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
    _legend_on_top(a, 3, 0.15)
    return _save(fig, path)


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
    fig, ax = _new_figure(right=0.66)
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
    return _save(fig, path)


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
    fig, ax = _new_figure()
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
    _legend_on_top(a, 2, 0.15)
    return _save(fig, path)


# --------------------------------------------------------------------------
# Errors against truth, validation
# --------------------------------------------------------------------------


@dataclass
class JointErrors:
    """Per-joint errors against the truth.

    Attributes
    ----------
    joints : ndarray of int, shape (n,)
    axis_error_rad : ndarray, shape (n,)
        Angle between the identified and the true direction, rad.
    axis_std_rad : ndarray, shape (n,)
        The estimator's one-sigma of the direction, rad; NaN where withheld
        (the per-joint methods).
    point_error_m : ndarray, shape (n,)
        Distance between the identified and the true axis point (each the
        point nearest the S0 origin), m.
    point_std_m : ndarray, shape (n,)
        The estimator's one-sigma of the point, m.
    """

    joints: np.ndarray
    axis_error_rad: np.ndarray
    axis_std_rad: np.ndarray
    point_error_m: np.ndarray
    point_std_m: np.ndarray


def joint_errors(estimates, truth):
    """Axis and point errors of each estimate against ``truth`` (Truth, S0).

    Returns
    -------
    JointErrors
        rad and m.
    """
    js, ae, astd, pe, pstd = [], [], [], [], []
    for e in estimates:
        tj = truth.joint(e.joint)
        js.append(e.joint)
        ae.append(angle_between(e.direction, tj.axis_direction))
        astd.append(float(e.direction_std_rad))
        pe.append(
            float(
                np.linalg.norm(
                    np.asarray(e.point, dtype=float) - np.asarray(tj.axis_point, dtype=float)
                )
            )
        )
        pstd.append(float(e.point_std_m))
    return JointErrors(
        np.array(js, dtype=int), np.array(ae), np.array(astd), np.array(pe), np.array(pstd)
    )


def plot_joint_errors(estimates, truth, path):
    """Per-joint bars of the axis error (mrad) and the point error (mm) against the truth.

    The estimators' own one-sigma is drawn as error bars, where reported.

    Parameters
    ----------
    estimates : list of JointEstimate
    truth : Truth
    path : str
        PNG written.

    Returns
    -------
    str
        ``path``.
    """
    d = joint_errors(estimates, truth)
    fig, ax = _new_figure(2, 1)
    x = np.arange(len(d.joints))
    labels = [str(j) for j in d.joints]
    for a, err, std, unit, what in (
        (ax[0, 0], 1e3 * d.axis_error_rad, 1e3 * d.axis_std_rad, "mrad", "axis direction error"),
        (ax[1, 0], 1e3 * d.point_error_m, 1e3 * d.point_std_m, "mm", "axis point error"),
    ):
        a.bar(x, err, color="tab:blue", width=0.6, label="|identified - true|")
        if np.isfinite(std).any():
            a.errorbar(
                x,
                err,
                yerr=np.nan_to_num(std),
                fmt="none",
                ecolor="k",
                capsize=4,
                lw=1.0,
                label="estimator 1-sigma",
            )
        else:
            a.set_title("estimator 1-sigma withheld", fontsize="small")
        a.set_xticks(x, labels)
        a.set_xlabel("joint")
        a.set_ylabel(f"{what} [{unit}]")
        a.grid(True, axis="y", lw=0.3, alpha=0.5)
        a.legend(loc="upper right", fontsize="small")
    methods = sorted({e.method for e in estimates})
    ax[0, 0].set_title(f"Identified lines against the truth, per joint ({', '.join(methods)})")
    return _save(fig, path)


def _log_bins(values, count=40):
    v = np.concatenate([np.asarray(x, dtype=float).ravel() for x in values])
    v = v[v > 0]
    if v.size == 0:
        return np.linspace(0.0, 1.0, count + 1), False
    lo, hi = float(v.min()), float(v.max())
    if hi <= 0 or hi / lo < 20:
        return np.linspace(0.0, hi * 1.05 if hi > 0 else 1.0, count + 1), False
    return np.geomspace(lo / 1.05, hi * 1.05, count + 1), True


def plot_validation(result, path):
    """Histogram and cumulative distribution of the end-point position errors.

    Position error (mm) of the sensor origin in S0 over the validation's
    configurations, identified model and, when present, nominal model
    (:class:`~triadcal.identification.validation.ValidationResult`).

    Parameters
    ----------
    result : ValidationResult
    path : str
        PNG written.

    Returns
    -------
    str
        ``path``.
    """
    series = [("identified", np.asarray(result.position_error_mm, dtype=float), "tab:blue")]
    if result.nominal_position_error_mm is not None:
        series.append(
            ("nominal", np.asarray(result.nominal_position_error_mm, dtype=float), "tab:orange")
        )
    bins, logx = _log_bins([s[1] for s in series])
    fig, ax = _new_figure(1, 2)
    h, c = ax[0, 0], ax[0, 1]
    for name, v, colour in series:
        rms = float(np.sqrt(np.mean(v**2)))
        h.hist(v, bins=bins, color=colour, alpha=0.6, label=f"{name} (rms {rms:.3g} mm)")
        s = np.sort(v)
        c.step(s, np.arange(1, s.size + 1) / s.size, where="post", color=colour, label=name)
    for a in (h, c):
        if logx:
            a.set_xscale("log")
        a.set_xlabel("end-point position error [mm]")
        a.grid(True, lw=0.3, alpha=0.5)
        a.legend(loc="best", fontsize="small")
    h.set_ylabel("configurations")
    c.set_ylabel("fraction of configurations")
    c.set_ylim(0.0, 1.02)
    h.set_title(f"Position error over {len(series[0][1])} configurations")
    c.set_title("cumulative distribution")
    return _save(fig, path)


# --------------------------------------------------------------------------
# All figures
# --------------------------------------------------------------------------


def write_all_plots(campaign, estimates, folder, *, validation=None):
    """Write every figure of a campaign into ``folder`` (created if missing).

    Per estimate: ``joint<j>_static.png``, ``joint<j>_spectrum.png``,
    ``joint<j>_dynamic.png``, ``joint<j>_trajectory.png``,
    ``joint<j>_velocity.png``; ``errors.png`` when the campaign has the
    truth; ``validation.png`` when ``validation`` (a ValidationResult) is
    given.

    Parameters
    ----------
    campaign : Campaign
    estimates : list of JointEstimate
    folder : str
    validation : ValidationResult, optional

    Returns
    -------
    list of str
        Paths written, in the order above.
    """
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    out = []
    for e in estimates:
        j = e.joint
        stem = os.path.join(folder, f"joint{j}_")
        out.append(plot_static_output(campaign, e, stem + "static.png"))
        out.append(plot_dynamic_spectrum(campaign, j, stem + "spectrum.png"))
        out.append(plot_dynamic_output(campaign, j, stem + "dynamic.png"))
        out.append(plot_reconstructed_trajectory(campaign, e, stem + "trajectory.png"))
        out.append(plot_encoder_velocity(campaign, j, stem + "velocity.png"))
    if campaign.truth is not None and estimates:
        out.append(plot_joint_errors(estimates, campaign.truth, os.path.join(folder, "errors.png")))
    if validation is not None:
        out.append(plot_validation(validation, os.path.join(folder, "validation.png")))
    return out
