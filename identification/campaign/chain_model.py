"""Specific force at the triad's sensing points from joint lines and joint motion.

The arm is described only by its joint lines in S0 (the sensor frame at the
reference configuration q_ref): joint i turns the links distal to it about
the line through p_i with unit direction z_i (both in S0), right-handedly for
growing counts. With every joint's angle dq_i from q_ref, the pose of S in
S0 is the product of exponentials

    T(dq) = exp(xi_1 dq_1) exp(xi_2 dq_2) ... exp(xi_n dq_n),

so T(0) = I. Joint i's line at dq is (w_i, c_i) = T_{i-1} (z_i, p_i), with
T_{i-1} the product of the first i - 1 factors. A point x of the last link
moves with

    v(x) = sum_i qd_i w_i x (x - c_i),
    a(x) = sum_i [qdd_i w_i x (x - c_i)
                  + qd_i ((W_{i-1} x w_i) x (x - c_i) + w_i x (v(x) - v(c_i)))],

where W_{i-1} = sum_{m<i} qd_m w_m is the angular velocity of link i - 1 and
v(c_i) the velocity of the point c_i of that link. Accelerometer k of the
triad senses at its centre of percussion x_k = d e_k in S; its specific
force, in S, is R^T (f0 + a(x_k)), f0 the specific force at rest at q_ref
(m/s^2 in S0, gravity reversed).

Every joint enters, held joints included: a held joint that deflects under
the moving joint's reaction is part of the model, not an error.

Units: m, rad, rad/s, rad/s^2, m/s^2.
"""

from __future__ import annotations

import numpy as np

from triadcal.kinematics.transforms import rotation_about


def chain_poses(directions, points, dq):
    """Pose of S in S0 and the current joint lines, for every sample.

    Parameters
    ----------
    directions, points : ndarray, shape (n, 3)
        Joint lines at q_ref: unit directions and points, m, in S0.
    dq : ndarray, shape (N, n)
        Joint angles from q_ref, rad.

    Returns
    -------
    rotation : ndarray, shape (N, 3, 3)
        R, S's axes in S0.
    origin : ndarray, shape (N, 3)
        S's origin in S0, m.
    w, c : ndarray, shape (N, n, 3)
        Every joint's current direction and a point of its line, in S0 (m).
    """
    dq = np.atleast_2d(np.asarray(dq, dtype=float))
    n_samples, n = dq.shape
    rot = np.broadcast_to(np.eye(3), (n_samples, 3, 3)).copy()
    org = np.zeros((n_samples, 3))
    w = np.empty((n_samples, n, 3))
    c = np.empty((n_samples, n, 3))
    for i in range(n):
        z = np.asarray(directions[i], dtype=float)
        p = np.asarray(points[i], dtype=float)
        w[:, i] = rot @ z
        c[:, i] = rot @ p + org
        if not np.any(dq[:, i]):
            continue
        e = rotation_about(z, dq[:, i])
        shift = p - e @ p  # (I - R_e) p
        org = org + np.einsum("nij,nj->ni", rot, shift)
        rot = rot @ e
    return rot, org, w, c


def _cross(a, b):
    """a x b over the last axis (faster than ``np.cross`` for small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def point_accelerations(w, c, qd, qdd, x):
    """Acceleration of points of the last link, m/s^2 in S0.

    The sums of the module docstring are regrouped so that each joint adds
    vectors once: with W_i the angular velocity of link i and
    k_i = sum_{m<=i} qd_m w_m x c_m, v(c_i) = W_{i-1} x c_i - k_{i-1}.

    Parameters
    ----------
    w, c : ndarray, shape (N, n, 3)
        Current joint lines (from :func:`chain_poses`), in S0.
    qd, qdd : ndarray, shape (N, n)
        Joint rates (rad/s) and accelerations (rad/s^2).
    x : ndarray, shape (N, K, 3)
        Points, m in S0.

    Returns
    -------
    ndarray, shape (N, K, 3)
    """
    return accelerations_at(acceleration_terms(w, c, qd, qdd), x)


def acceleration_terms(w, c, qd, qdd):
    """The parts of the last link's acceleration field that do not depend on
    the point: (lin, const, omega, k), each (N, 3) in S0, with
    a(x) = lin x x + const + omega x (omega x x - k) (m/s^2, x in m);
    arguments as :func:`point_accelerations`."""
    n = w.shape[1]
    omega = np.zeros((w.shape[0], 3))  # W_{i-1}, then W_n
    k = np.zeros_like(omega)  # k_{i-1}, then k_n
    lin = np.zeros_like(omega)  # sum of the vectors that cross x
    const = np.zeros_like(omega)  # sum of the terms free of x
    for i in range(n):
        wi, ci = w[:, i], c[:, i]
        v_ci = _cross(omega, ci) - k
        spin = qd[:, i, None] * _cross(omega, wi)  # qd_i (W_{i-1} x w_i)
        acc = qdd[:, i, None] * wi + spin
        lin += acc
        const -= _cross(acc, ci) + qd[:, i, None] * _cross(wi, v_ci)
        omega = omega + qd[:, i, None] * wi
        k = k + qd[:, i, None] * _cross(wi, ci)
    return lin, const, omega, k


def accelerations_at(terms, x):
    """Acceleration (N, K, 3), m/s^2 in S0, of the points ``x`` (N, K, 3), m
    in S0, from :func:`acceleration_terms`."""
    lin, const, omega, k = terms
    v_x = _cross(omega[:, None, :], x) - k[:, None, :]
    return _cross(lin[:, None, :], x) + const[:, None, :] + _cross(omega[:, None, :], v_x)


def triad_specific_force(directions, points, f0, percussion_offset_m, dq, qd=None, qdd=None):
    """Specific force at each accelerometer's centre of percussion, in S.

    Parameters
    ----------
    directions, points : ndarray, shape (n, 3)
        Joint lines at q_ref, in S0 (unit; m).
    f0 : ndarray, shape (3,)
        Specific force at rest at q_ref, m/s^2 in S0.
    percussion_offset_m : float
        d: accelerometer k senses at d e_k in S, m.
    dq : ndarray, shape (N, n)
        Joint angles from q_ref, rad.
    qd, qdd : ndarray, shape (N, n), optional
        Joint rates (rad/s) and accelerations (rad/s^2); omitted: at rest.

    Returns
    -------
    ndarray, shape (N, 3, 3)
        ``out[:, k]`` is the specific force vector (m/s^2, in S) at
        accelerometer k's point; accelerometer k reads along its own axis,
        so an ideal triad reads ``out[:, k, k]``.
    """
    rot, org, w, c = chain_poses(directions, points, dq)
    gravity_s = np.einsum("nji,j->ni", rot, np.asarray(f0, dtype=float))  # R^T f0
    out = np.repeat(gravity_s[:, None, :], 3, axis=1)
    if qd is None:
        return out
    x_s = percussion_offset_m * np.eye(3)  # (K=3, 3) in S
    x = org[:, None, :] + np.einsum("nij,kj->nki", rot, x_s)
    acc = point_accelerations(w, c, np.asarray(qd, float), np.asarray(qdd, float), x)
    return out + np.einsum("nji,nkj->nki", rot, acc)
