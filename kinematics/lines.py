"""Line geometry for joint axes: directions, distances, common normals.

A joint's line is a unit direction and the point of the line nearest the
origin of the frame it is written in (m). Lines of a DH model at a
configuration are written in S0, the sensor frame at that configuration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from triadcal.kinematics.transforms import inverse_transform

# Below this sine of the angle between two directions they are treated as
# parallel, and below this distance (m) two lines as intersecting
# (assumptions: far below any calibration's resolution, far above rounding).
PARALLEL_SINE_TOLERANCE = 1e-9
INTERSECTION_DISTANCE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Line:
    """A directed line: unit ``direction`` and ``point``, the point of the
    line nearest the origin (m), both (3,) in one frame."""

    direction: np.ndarray
    point: np.ndarray

    def __post_init__(self):
        u = np.asarray(self.direction, dtype=float)
        norm = np.linalg.norm(u)
        if not np.isfinite(norm) or norm == 0.0:
            raise ValueError(
                f"line direction must be a finite non-zero vector, got {self.direction!r}"
            )
        u = u / norm
        p = np.asarray(self.point, dtype=float)
        object.__setattr__(self, "direction", u)
        object.__setattr__(self, "point", p - u * (u @ p))

    def transformed(self, T_AB) -> Line:
        """This line (written in B) written in A, for T_AB (4x4)."""
        T_AB = np.asarray(T_AB, dtype=float)
        return Line(T_AB[:3, :3] @ self.direction, T_AB[:3, :3] @ self.point + T_AB[:3, 3])

    def distance_to_point(self, x) -> float:
        """Distance (m) from point ``x`` (3,) to this line."""
        v = np.asarray(x, dtype=float) - self.point
        return float(np.linalg.norm(v - self.direction * (self.direction @ v)))


@dataclass(frozen=True)
class CommonNormal:
    """The common normal of two lines: its feet on line 1 and line 2 (m), its
    length (m), and ``kind``: 'skew', 'intersecting' or 'parallel'. For
    parallel lines the normal is not unique; the one through line 1's point
    nearest the origin is given."""

    foot1: np.ndarray
    foot2: np.ndarray
    distance: float
    kind: str


def common_normal(
    line1: Line,
    line2: Line,
    *,
    parallel_sine_tolerance: float = PARALLEL_SINE_TOLERANCE,
    intersection_tolerance: float = INTERSECTION_DISTANCE_TOLERANCE,
) -> CommonNormal:
    """Common normal of two lines written in one frame."""
    u1, u2 = line1.direction, line2.direction
    w = line1.point - line2.point
    n = np.cross(u1, u2)
    sine = np.linalg.norm(n)
    if sine < parallel_sine_tolerance:
        foot1 = line1.point
        foot2 = line2.point + u2 * (u2 @ (foot1 - line2.point))
        return CommonNormal(foot1, foot2, float(np.linalg.norm(foot2 - foot1)), "parallel")
    # Closest points p1 + s u1 and p2 + t u2, written with n = u1 x u2 so that
    # nearly parallel lines do not cancel (1 - (u1.u2)^2 would).
    d = line2.point - line1.point
    nn = n @ n
    s = np.cross(d, u2) @ n / nn
    t = np.cross(d, u1) @ n / nn
    foot1 = line1.point + s * u1
    foot2 = line2.point + t * u2
    distance = float(abs(w @ n) / sine)
    kind = "intersecting" if distance < intersection_tolerance else "skew"
    return CommonNormal(foot1, foot2, distance, kind)


def joint_lines_in_frame0(model, q) -> list[Line]:
    """Line of every joint (z_{i-1} through the origin of frame i-1) at joint
    angles ``q`` (rad), written in frame 0 of ``model`` (a ``DHModel``)."""
    frames = model.joint_frames(np.asarray(q, dtype=float))
    return [Line(frames[i, :3, 2], frames[i, :3, 3]) for i in range(model.n)]


def joint_lines_in_s0(model, q_ref) -> list[Line]:
    """Line of every joint at ``q_ref`` (rad), written in S0 (the sensor frame
    S at ``q_ref``). Positive joint motion turns the distal links
    right-handedly about each direction."""
    T_S0_0 = inverse_transform(model.forward_kinematics(np.asarray(q_ref, dtype=float)))
    return [line.transformed(T_S0_0) for line in joint_lines_in_frame0(model, q_ref)]
