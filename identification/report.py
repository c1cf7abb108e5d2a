"""Text of a calibration: the per-joint table printed by the command line
and report.md (per-joint lines, uncertainties, errors against the truth when
known, the DH table, the validation, and the figures)."""

from __future__ import annotations

import numpy as np

from identification.validation import format_validation_table


def joint_table(result, *, markdown=False) -> str:
    """Per joint: axis direction and point (mm) in S0, the estimator's one
    sigma (mrad, mm), and the error against truth.yaml (mrad, mm) if any."""
    errors = {e.joint: e for e in result.errors}
    header = [
        "joint",
        "axis direction in S0",
        "point in S0 [mm]",
        "std axis [mrad]",
        "std point [mm]",
    ]
    if errors:
        header += ["error axis [mrad]", "error point [mm]"]
    rows = []
    for e in result.estimates:
        row = [
            str(e.joint),
            "(" + ", ".join(f"{x:+.5f}" for x in e.direction) + ")",
            "(" + ", ".join(f"{x * 1e3:+.2f}" for x in e.point) + ")",
            f"{e.direction_std_rad * 1e3:.3f}",
            f"{e.point_std_m * 1e3:.3f}",
        ]
        if errors:
            err = errors[e.joint]
            row += [f"{err.axis_error_rad * 1e3:.3f}", f"{err.point_error_m * 1e3:.3f}"]
        rows.append(row)
    return _table(header, rows, markdown)


def dh_table(dh, *, markdown=True) -> str:
    """The identified DH parameters (mm, deg) with their standard deviations
    when known, and the convention used at each joint."""
    header = ["joint", "a [mm]", "alpha [deg]", "d [mm]", "theta_offset [deg]", "convention"]
    rows = []
    std = dh.parameter_std
    for i, (j, conv) in enumerate(zip(dh.model.joints, dh.conventions)):

        def cell(value, k, scale, i=i):
            text = f"{value * scale:.3f}"
            return text if std is None else f"{text} +- {std[i, k] * scale:.3f}"

        rows.append(
            [
                str(i + 1),
                cell(j.a, 0, 1e3),
                cell(j.alpha, 1, 180 / np.pi),
                cell(j.d, 2, 1e3),
                cell(j.theta_offset, 3, 180 / np.pi),
                conv,
            ]
        )
    return _table(header, rows, markdown)


def _table(header, rows, markdown) -> str:
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in [header, *rows])


def report_markdown(result, figures=()) -> str:
    """report.md of a calibration."""
    c = result.campaign
    out = [
        f"# Calibration of {c.robot.name}",
        "",
        f"Campaign: `{c.path}` ({len(c.tests)} tests, triad {c.sensor.name!r}), "
        f"centre-of-rotation method `{result.method}`.",
        f"Read in {result.timings['read_s']:.1f} s, "
        f"identified in {result.timings['identify_s']:.1f} s.",
        "",
        "Lines are written in S0, the sensor frame at the reference configuration "
        f"q_ref = {list(map(int, c.robot.reference_counts))} counts; a point is the point of "
        "the axis nearest the S0 origin. Standard deviations are the estimators' own (white noise "
        "only).",
        "",
        "## Joint lines",
        "",
        joint_table(result, markdown=True),
        "",
    ]
    if result.warnings:
        out += ["## Warnings", ""] + [f"- {w}" for w in result.warnings] + [""]
    if result.dh is not None:
        out += [
            "## Standard DH model",
            "",
            "A_i = Rot_z(theta_offset_i + q_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i), "
            "q_i = 2 pi counts_i / counts_per_revolution_i. The base is placed on axis 1 at the "
            "foot of the common normal of axes 1 and 2 (d_1 = 0, theta_offset_1 = 0): the "
            "paper's s0 and theta0 are arbitrary.",
            "",
            dh_table(result.dh),
            "",
            "Tool T_nS (m):",
            "",
            "```",
            np.array2string(result.dh.model.tool_matrix, precision=6, suppress_small=True),
            "```",
            "",
        ]
    if result.validation is not None:
        out += [
            "## Validation against the truth",
            "",
            "End-point (triad) pose relative to q_ref, T(q_ref)^-1 T(q), of the identified and the "
            "nominal model against the simulated true robot, over random configurations within the "
            "joint ranges.",
            "",
            format_validation_table(result.validation),
            "",
        ]
    if figures:
        out += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(out)
