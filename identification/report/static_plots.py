"""The static test's figure (Canepa et al., Fig. 6): the triad's three outputs
with the still windows the estimator used, the window means against the
joint angle with the fitted static model, and their residuals.

:func:`static_output` returns the data drawn (SI units), so the values can
be checked apart from the rendering. The campaign given with an estimate
must be the one it was identified from (after a triad self-calibration, the
corrected campaign of
:func:`triadcal.identification.static.triad_calibration.corrected_campaign`),
since the estimate's still windows and gravity model refer to its readings.

Times in s, specific force in m/s^2 along the axes of the sensor frame S,
joint angles in rad from the reference configuration q_ref (plotted in deg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from triadcal.identification.report.plot_common import (
    AXIS_COLOURS,
    AXIS_LABELS,
    MAX_PLOT_POINTS,
    decimate_minmax,
    legend_on_top,
    new_figure,
    save_png,
)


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
    fig, ax = new_figure(3, 1)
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
    legend_on_top(a0, 4)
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
    legend_on_top(a1, 3)
    a2.axhline(0.0, color="0.5", lw=0.5)
    a2.set_xlabel("joint angle from q$_{ref}$ [deg]")
    a2.set_ylabel("residual [mm/s$^2$]")
    a2.set_title("window mean minus static model")
    return save_png(fig, path)
