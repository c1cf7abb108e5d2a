"""Product of exponentials from joint lines.

With the lines (unit direction w_i, point p_i) of every joint at q_ref written
in S0, the sensor motion relative to q_ref is

    T(q_ref)^-1 T(q_ref + dq) = exp([xi_1] dq_1) ... exp([xi_n] dq_n),

where exp([xi] th) is the rotation by th (rad) about the line:
[[R, (I - R) p], [0, 1]] with R = Rot(w, th).
"""

from __future__ import annotations

import numpy as np

from triadcal.kinematics.transforms import rotation_about


def line_exponential(line, angle) -> np.ndarray:
    """Rigid motion (..., 4, 4) turning by ``angle`` (rad) about ``line``."""
    angle = np.asarray(angle, dtype=float)
    R = rotation_about(line.direction, angle)
    T = np.zeros(angle.shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = line.point - R @ line.point
    T[..., 3, 3] = 1.0
    return T


def relative_transform_from_lines(lines, dq) -> np.ndarray:
    """T(q_ref)^-1 T(q_ref + dq) (..., 4, 4) in S0 from the joints' lines in S0
    and joint displacements ``dq`` (rad) (..., n) from q_ref."""
    dq = np.asarray(dq, dtype=float)
    if dq.shape[-1] != len(lines):
        raise ValueError(f"dq has {dq.shape[-1]} joints, {len(lines)} lines given")
    T = line_exponential(lines[0], dq[..., 0])
    for i in range(1, len(lines)):
        T = T @ line_exponential(lines[i], dq[..., i])
    return T
