"""Homogeneous transforms and rotations (numpy), vectorised where it pays.

All transforms are 4x4 homogeneous matrices ``T_AB`` that map coordinates in
frame B to coordinates in frame A (metres, radians).
"""

from __future__ import annotations

import numpy as np


def rot_x(angle):
    """Homogeneous rotation about x by ``angle`` (rad); broadcasts over arrays."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    T = np.zeros(angle.shape + (4, 4))
    T[..., 0, 0] = 1.0
    T[..., 1, 1] = c
    T[..., 1, 2] = -s
    T[..., 2, 1] = s
    T[..., 2, 2] = c
    T[..., 3, 3] = 1.0
    return T


def rot_z(angle):
    """Homogeneous rotation about z by ``angle`` (rad); broadcasts over arrays."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    T = np.zeros(angle.shape + (4, 4))
    T[..., 0, 0] = c
    T[..., 0, 1] = -s
    T[..., 1, 0] = s
    T[..., 1, 1] = c
    T[..., 2, 2] = 1.0
    T[..., 3, 3] = 1.0
    return T


def rot_y(angle):
    """Homogeneous rotation about y by ``angle`` (rad), scalar."""
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[0, 0], T[0, 2], T[2, 0], T[2, 2] = c, s, -s, c
    return T


def trans(x, y, z):
    """Homogeneous translation by (x, y, z) m."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def dh_link_offset(d, a, alpha):
    """Trans_z(d) Trans_x(a) Rot_x(alpha): the part of a standard DH link
    transform after the joint's rotation, (..., 4, 4) for ``d``, ``a`` (m) and
    ``alpha`` (rad) that broadcast together."""
    d, a, alpha = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (d, a, alpha)))
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(alpha.shape + (4, 4))
    T[..., 0, 0] = 1.0
    T[..., 0, 3] = a
    T[..., 1, 1] = ca
    T[..., 1, 2] = -sa
    T[..., 2, 1] = sa
    T[..., 2, 2] = ca
    T[..., 2, 3] = d
    T[..., 3, 3] = 1.0
    return T


def dh_transform(theta, d, a, alpha):
    """Standard DH link transform A = Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha),
    (..., 4, 4), for ``theta``, ``alpha`` (rad) and ``d``, ``a`` (m) that
    broadcast together."""
    return rot_z(theta) @ dh_link_offset(d, a, alpha)


def skew(v):
    """The 3x3 matrix [v]x with [v]x w = v x w, for ``v`` (3,) in any units."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def angle_between(u, v) -> float:
    """Angle (rad, in [0, pi]) between directions ``u`` and ``v`` (3,), any lengths."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), u @ v))


def rotation_about(axis, angle):
    """Rotation matrix (3x3) by ``angle`` rad, right-handed, about ``axis``
    (3,), normalised here (Rodrigues); ``angle`` may be an array, giving
    (..., 3, 3)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    angle = np.asarray(angle, dtype=float)
    K = skew(k)
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def inverse_transform(T):
    """Inverse of homogeneous transform(s) ``T`` (..., 4, 4)."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    Ti[..., 3, 3] = 1.0
    return Ti


def rotation_angle(R):
    """Angle (rad) of rotation matrix/matrices ``R`` (..., 3, 3), robust near 0."""
    R = np.asarray(R, dtype=float)
    # angle = atan2(|axis*sin|, cos): well conditioned at small angles.
    v = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    sin_part = 0.5 * np.linalg.norm(v, axis=-1)
    cos_part = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(sin_part, cos_part)
