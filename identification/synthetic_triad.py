"""Closed-form campaigns read by a distorted triad (full gain, second order, bias, lag).

Built on :mod:`identification.synthetic` (rigid rotation about one line at a
time, no simulator) with the whole specific-force vector at each
accelerometer's point, so that a full gain matrix can mix the axes: for a
rotation about the line (z, p) at angle theta, rate omega and acceleration
alpha, the specific force at x (m, in S) is, in S,

    f(x) = Rot(z, -theta) f0 + (alpha [z]x + omega^2 (z z^T - I)) (x - p),

and accelerometer k, at x_k = d e_k, reads y_k = b_k + u_k + K2_k u_k^2 +
noise, u_k = L_k . f(x_k). Nothing here uses the estimator's chain model.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from identification.synthetic import (
    SyntheticProtocol,
    cosine_move,
    static_motion,
    synthetic_campaign,
)
from kinematics.transforms import rotation_about, skew


def _motion(t, kind, protocol):
    p = protocol
    if kind == "static":
        th, om, al, _ = static_motion(t, p)
        return th, om, al
    return cosine_move(t, p.rest_s, p.f0_hz, 0.0, np.deg2rad(p.theta_s_deg))


def distorted_campaign(lines, *, f0, d, triad, noise_std, seed, lag_s=0.0, protocol=None):
    """(robot, sensor, tests, truth) of a campaign read by a distorted triad.

    Units: m, rad, m/s^2; ``triad`` holds ``gain`` (3, 3) dimensionless,
    ``second_order`` (3,) s^2/m and ``bias`` (3,) m/s^2; ``noise_std``
    m/s^2 per sample; the triad's samples describe the motion ``lag_s``
    (s) before their stamps.
    """
    gain, second_order, bias = (
        np.asarray(triad[k], float) for k in ("gain", "second_order", "bias")
    )
    protocol = protocol or SyntheticProtocol()
    if protocol.dynamic != "cosine" or protocol.settle_amplitude_m_s2 != 0:
        raise ValueError("distorted_campaign takes eq. 11 motion and no settling ring")
    robot, sensor, tests, truth = synthetic_campaign(
        lines, f0=f0, percussion_offset_m=d, protocol=protocol
    )
    rng = np.random.default_rng(seed)
    out = []
    for rec in tests:
        z, pt = lines[rec.joint - 1]
        z = np.asarray(z, float) / np.linalg.norm(z)
        th, om, al = _motion(rec.t_accel - lag_s, rec.kind, protocol)
        rest = np.einsum("nij,j->ni", rotation_about(z, -th), np.asarray(f0, float))
        a_mat = al[:, None, None] * skew(z) + (om**2)[:, None, None] * (np.outer(z, z) - np.eye(3))
        y = np.empty_like(rest)
        for k in range(3):
            f_k = rest + np.einsum("nij,j->ni", a_mat, d * np.eye(3)[k] - pt)
            u = f_k @ gain[k]
            y[:, k] = bias[k] + u + second_order[k] * u * u
        y += noise_std * rng.standard_normal(y.shape)
        out.append(dataclasses.replace(rec, accel=y))
    return robot, sensor, out, truth
