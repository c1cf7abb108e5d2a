"""The calibration's figures over the whole campaign: the identified lines'
errors against the truth, per joint, with the estimators' one-sigma, and
the validation's end-point position errors of the identified and the
nominal model.

:func:`joint_errors` returns the data of the first (rad and m), so the
values can be checked apart from the rendering. Lines and positions in S0
(the sensor frame S at q_ref); plotted in mrad and mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from triadcal.identification.report.plot_common import new_figure, save_png
from triadcal.kinematics.transforms import angle_between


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
    fig, ax = new_figure(2, 1)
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
    return save_png(fig, path)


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
    fig, ax = new_figure(1, 2)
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
    return save_png(fig, path)
