"""A joint's line from its dynamic test alone: a start for the campaign fit
where the static test cannot give one.

The static test finds an axis from the cone gravity traces in S as the
joint turns; about an axis that is vertical, or nearly, gravity turns by
little or nothing, and that cone tells neither the axis nor its sense. The
dynamic test still does. With the joint turning by q (from q_ref) about its
line (unit z, and r the perpendicular from the line to the triad's origin,
both fixed in S while only that joint turns), the specific force the triad
reads in S is

    f(t) = g_par + cos(q) u + sin(q) v + qdd (z x r) - qd^2 r,

gravity's part along z and its turning part (u, v) plus the tangential
and centripetal accelerations. A linear least squares of f on
(1, cos q, sin q, qdd, qd^2) gives A = z x r and B = -r, so

    z = unit(A x B)    (A x B = z |r|^2: the sense comes with it),

and B, at q = 0 (S = S0), is the foot of the perpendicular from S0's
origin onto the line. The triad's own errors, its sensing points' offsets
and the held joints' motion bias this by milliradians: good enough to start
a fit, not to replace it.

Units: m, rad, s, m/s^2; lines in S0.
"""

from __future__ import annotations

import numpy as np

from triadcal.identification.motion.joint_motion import smooth_joint_angle

#: A dynamic test whose lever |r| comes out shorter than this tells no axis
#: (assumption: a few cm against the 0.3 m or more a plan keeps).
MIN_LEVER_M = 0.05


def line_from_dynamic_test(campaign, joint):
    """Line of ``joint`` (int, 1-based) from its dynamic test alone.

    Parameters
    ----------
    campaign : Campaign
        As read by the campaign reader; its dynamic test of ``joint``.
    joint : int

    Returns
    -------
    (direction, point) or None
        Unit direction (3,) and the point (3,) m of the line nearest S0's
        origin, both in S0; None when the campaign has no dynamic test of
        the joint or its lever is shorter than MIN_LEVER_M.
    """
    try:
        rec = campaign.test(joint, "dynamic")
    except KeyError:
        return None
    i = joint - 1
    cpr = float(campaign.robot.counts_per_revolution[i])
    ref = float(campaign.robot.reference_counts[i])
    angle = 2.0 * np.pi * (rec.counts[:, i] - ref) / cpr
    motion = smooth_joint_angle(rec.t_joints, angle, resolution_rad=2.0 * np.pi / cpr)
    inside = (rec.t_accel > motion.t[0]) & (rec.t_accel < motion.t[-1])
    if inside.sum() < 10:
        return None
    q, qd, qdd = motion.at(rec.t_accel[inside])
    design = np.stack([np.ones_like(q), np.cos(q), np.sin(q), qdd, qd * qd], axis=1)
    coef = np.linalg.lstsq(design, rec.accel[inside], rcond=None)[0]
    a, b = coef[3], coef[4]
    if np.linalg.norm(b) < MIN_LEVER_M:
        return None
    z = np.cross(a, b)
    return z / np.linalg.norm(z), b
