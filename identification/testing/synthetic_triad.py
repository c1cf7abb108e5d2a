"""Closed-form campaigns read by a distorted triad (full gain, second order, bias, lag).

Built on :mod:`triadcal.identification.testing.synthetic` (rigid rotation about one line at a
time, no simulator) with the whole specific-force vector at each
accelerometer's point, so that a full gain matrix can mix the axes: for a
rotation about the line (z, p) at angle theta, rate omega and acceleration
alpha, the specific force at x (m, in S) is, in S,

    f(x) = Rot(z, -theta) f0 + (alpha [z]x + omega^2 (z z^T - I)) (x - p),

and accelerometer k, at x_k = d (e_k + w x e_k) (w: its centres of
percussion turned about the triad's origin, zero unless given), reads y_k = b_k + cb_k dT + u_k +
K2_k u_k^2 + sum_j Kc_kj u_k c_kj + noise, u_k = (1 + cs_k dT) L_k . f(x_k),
c_kj = e_(k+j) . f(x_k) (j = 1, 2, cyclic: a pendulous accelerometer's
cross-axis terms), with dT the triad's
temperature (logged in the records) less ``reference_temperature``. Nothing
here uses the estimator's chain model.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from triadcal.identification.testing.synthetic import (
    SyntheticProtocol,
    cosine_move,
    static_motion,
    synthetic_campaign,
)
from triadcal.kinematics.transforms import rotation_about, skew


def _motion(t, kind, protocol):
    p = protocol
    if kind == "static":
        th, om, al, _ = static_motion(t, p)
        return th, om, al
    return cosine_move(t, p.rest_s, p.f0_hz, 0.0, np.deg2rad(p.theta_s_deg))


def distorted_campaign(
    lines, *, f0, d, triad, noise_std, seed, lag_s=0.0, protocol=None, temperature=None
):
    """(robot, sensor, tests, truth) of a campaign read by a distorted triad.

    Units: m, rad, m/s^2, degC; ``triad`` holds ``gain`` (3, 3)
    dimensionless, ``second_order`` (3,) s^2/m and ``bias`` (3,) m/s^2, and
    optionally ``thermal_bias`` (3,) m/s^2/degC, ``thermal_scale`` (3,)
    1/degC, ``reference_temperature`` degC (default 25) and ``cross_axis``
    (3, 2) s^2/m (Kc_k1, Kc_k2 of each reading) and ``percussion_rotation``
    w (3,) rad; ``noise_std``
    m/s^2 per sample; the triad's samples describe the motion ``lag_s``
    (s) before their stamps. ``temperature``, if given, is called as
    ``temperature(test_index, t)`` (t in s, the test's own clock) for the
    triad's temperature, degC, which the records then log.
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
    thermal_bias = np.asarray(triad.get("thermal_bias", np.zeros(3)), float)
    thermal_scale = np.asarray(triad.get("thermal_scale", np.zeros(3)), float)
    t_ref = float(triad.get("reference_temperature", 25.0))
    cross = np.asarray(triad.get("cross_axis", np.zeros((3, 2))), float)
    w = np.asarray(triad.get("percussion_rotation", np.zeros(3)), float)
    sensing = d * (np.eye(3) + np.cross(w, np.eye(3)))
    rng = np.random.default_rng(seed)
    out = []
    for index, rec in enumerate(tests):
        temp = None if temperature is None else np.asarray(temperature(index, rec.t_accel), float)
        dt = np.zeros(rec.t_accel.size) if temp is None else temp - t_ref
        z, pt = lines[rec.joint - 1]
        z = np.asarray(z, float) / np.linalg.norm(z)
        th, om, al = _motion(rec.t_accel - lag_s, rec.kind, protocol)
        rest = np.einsum("nij,j->ni", rotation_about(z, -th), np.asarray(f0, float))
        a_mat = al[:, None, None] * skew(z) + (om**2)[:, None, None] * (np.outer(z, z) - np.eye(3))
        y = np.empty_like(rest)
        for k in range(3):
            f_k = rest + np.einsum("nij,j->ni", a_mat, sensing[k] - pt)
            u = (f_k @ gain[k]) * (1.0 + thermal_scale[k] * dt)
            y[:, k] = bias[k] + thermal_bias[k] * dt + u + second_order[k] * u * u
            for j in range(2):
                y[:, k] += cross[k, j] * u * f_k[:, (k + 1 + j) % 3]
        y += noise_std * rng.standard_normal(y.shape)
        out.append(dataclasses.replace(rec, accel=y, temperature=temp))
    return robot, sensor, out, truth
