"""Closed-form synthetic campaigns: rigid rotation about known lines, no simulator.

For checking the identification against exact answers. The triad rides on the
distal link; joint j's axis is the line (unit z, point p nearest the S0
origin) in S0, fixed in S. With the joint at theta (rad from q_ref), rate
omega and acceleration alpha, accelerometer k at its centre of percussion
x_k = d e_k reads

    e_k . [alpha z x (x_k - p) + omega^2 (z z^T - I)(x_k - p)]
        + e_k . Rot(z, -theta) f0 + b_k + noise,

where f0 (m/s^2, in S0) is the specific force at rest at q_ref (gravity
reversed; shared by all joints, since every test starts at q_ref) and b is
the triad's bias. Encoder counts are floor(theta cpr / 2 pi) + reference.

Motions: a degree-5 rest-to-rest polynomial (Savitzky-Golay filters of order
>= 5 reproduce it exactly, derivatives included) and the paper's eq. (11)
cosine law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from triadcal.formats.campaign_data import RobotInfo, SensorInfo, TestRecord
from triadcal.formats.truth import Truth, TruthJoint
from triadcal.kinematics.transforms import rotation_about, skew


def quintic_move(t, t0, duration, theta0, dtheta):
    """Rest-to-rest move theta0 -> theta0 + dtheta over [t0, t0 + duration].

    theta = theta0 + dtheta (10 tau^3 - 15 tau^4 + 6 tau^5), tau = (t - t0) / duration,
    constant outside. Returns (theta, omega, alpha) in rad, rad/s, rad/s^2.
    """
    tau = np.clip((np.asarray(t, dtype=float) - t0) / duration, 0.0, 1.0)
    inside = (tau > 0.0) & (tau < 1.0)
    th = theta0 + dtheta * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    om = np.where(inside, dtheta * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration, 0.0)
    al = np.where(inside, dtheta * (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2, 0.0)
    return th, om, al


def cosine_move(t, t0, f0, theta0, theta_s, cycles=1):
    """Eq. (11) of Canepa et al.: theta = theta0 + theta_s (1 - cos 2 pi f0 (t - t0)) / 2.

    For ``cycles`` periods from t0, at rest (theta0) outside. Returns
    (theta, omega, alpha) in rad, rad/s, rad/s^2.
    """
    t = np.asarray(t, dtype=float)
    w0 = 2 * np.pi * f0
    tau = t - t0
    inside = (tau > 0) & (tau < cycles / f0)
    th = np.where(inside, theta0 + theta_s * (1 - np.cos(w0 * tau)) / 2, theta0)
    om = np.where(inside, theta_s * w0 * np.sin(w0 * tau) / 2, 0.0)
    al = np.where(inside, theta_s * w0**2 * np.cos(w0 * tau) / 2, 0.0)
    return th, om, al


def triad_reading(theta, omega, alpha, direction, point, f0, percussion_offset_m, bias):
    """Exact triad output (N, 3), m/s^2 in S, for rotation about a line.

    Parameters
    ----------
    theta, omega, alpha : ndarray, shape (N,)
        rad, rad/s, rad/s^2.
    direction : ndarray, shape (3,)
        Unit axis z in S0 (= S).
    point : ndarray, shape (3,)
        A point of the axis, m in S0.
    f0 : ndarray, shape (3,)
        Specific force at rest at q_ref, m/s^2 in S0.
    percussion_offset_m : float
        d, m.
    bias : ndarray, shape (3,)
        m/s^2.
    """
    z = np.asarray(direction, dtype=float)
    p = np.asarray(point, dtype=float)
    zx = skew(z)
    zz = np.outer(z, z) - np.eye(3)
    out = np.empty((len(theta), 3))
    for k in range(3):
        x = percussion_offset_m * np.eye(3)[k] - p
        out[:, k] = alpha * (zx @ x)[k] + omega**2 * (zz @ x)[k]
    rest = np.einsum(
        "nij,j->ni", rotation_about(z, -np.asarray(theta)), np.asarray(f0, dtype=float)
    )
    return out + rest + np.asarray(bias, dtype=float)


@dataclass
class SyntheticProtocol:
    """Timing and sampling of a synthetic campaign (defaults after Canepa et al., sec. 5).

    Attributes
    ----------
    accel_rate_hz, joint_rate_hz : float
        Triad 500 Hz, encoders 1 kHz (paper, sec. 3.2 and 5).
    step_deg, n_steps, move_s, settle_s, collect_s : float, int, float, float, float
        Static test: steps of 1 deg, 3 s settle, 1 s collect (paper, sec. 5);
        the number of steps and the move time are assumptions.
    settle_amplitude_m_s2, settle_frequency_hz, settle_time_constant_s : float
        Decaying oscillation after each step (assumption), m/s^2, Hz, s.
    dynamic : str
        ``"cosine"`` (eq. 11, f0 0.5 Hz, theta_s 150 deg: paper sec. 5) or
        ``"quintic"`` (degree-5 rest-to-rest over ``dynamic_duration_s``).
    f0_hz, theta_s_deg, dynamic_duration_s, rest_s : float
    """

    accel_rate_hz: float = 500.0
    joint_rate_hz: float = 1000.0
    step_deg: float = 1.0
    n_steps: int = 20
    move_s: float = 0.25
    settle_s: float = 3.0
    collect_s: float = 1.0
    settle_amplitude_m_s2: float = 0.05
    settle_frequency_hz: float = 20.0
    settle_time_constant_s: float = 0.3
    dynamic: str = "cosine"
    f0_hz: float = 0.5
    theta_s_deg: float = 150.0
    dynamic_duration_s: float = 2.0
    rest_s: float = 1.0


def _times(duration, rate):
    # Integer multiples of the joint period so that triad times are joint times.
    return np.arange(int(round(duration * rate)) + 1) / rate


def static_motion(t, protocol):
    """Stepping motion of the static test: (theta, omega, alpha, step_end_times)."""
    p = protocol
    th = np.zeros_like(t)
    om = np.zeros_like(t)
    al = np.zeros_like(t)
    ends = []
    period = p.move_s + p.settle_s + p.collect_s
    for k in range(p.n_steps):
        t0 = p.collect_s + k * period
        a, b, c = quintic_move(t, t0, p.move_s, 0.0, np.deg2rad(p.step_deg))
        th += a
        om += b
        al += c
        ends.append(t0 + p.move_s)
    return th, om, al, np.array(ends)


def joint_tests(
    joint,
    direction,
    point,
    *,
    robot,
    f0,
    percussion_offset_m,
    bias,
    protocol=None,
    noise_std_m_s2=0.0,
    rng=None,
):
    """Static and dynamic :class:`TestRecord` of one joint, closed form.

    Parameters
    ----------
    joint : int
        1-based joint number.
    direction, point : ndarray, shape (3,)
        The joint's line in S0 (unit, m).
    robot : RobotInfo
    f0 : ndarray, shape (3,)
        Specific force at rest at q_ref, m/s^2 in S0.
    percussion_offset_m : float
    bias : ndarray, shape (3,)
        m/s^2.
    protocol : SyntheticProtocol
    noise_std_m_s2 : float
        White noise on each triad axis, m/s^2.
    rng : numpy.random.Generator
        Required when noise is requested.

    Returns
    -------
    (TestRecord, TestRecord)
        Static and dynamic tests.
    """
    p = protocol or SyntheticProtocol()
    i = joint - 1
    cpr = float(robot.counts_per_revolution[i])
    records = []
    for kind in ("static", "dynamic"):
        if kind == "static":
            duration = p.collect_s + p.n_steps * (p.move_s + p.settle_s + p.collect_s)
        elif p.dynamic == "cosine":
            duration = 2 * p.rest_s + 1.0 / p.f0_hz
        else:
            duration = p.dynamic_duration_s
        tj = _times(duration, p.joint_rate_hz)
        ta = _times(duration, p.accel_rate_hz)
        if kind == "static":
            thj, _, _, _ = static_motion(tj, p)
            tha, oma, ala, ends = static_motion(ta, p)
        elif p.dynamic == "cosine":
            thj, _, _ = cosine_move(tj, p.rest_s, p.f0_hz, 0.0, np.deg2rad(p.theta_s_deg))
            tha, oma, ala = cosine_move(ta, p.rest_s, p.f0_hz, 0.0, np.deg2rad(p.theta_s_deg))
        else:
            thj, _, _ = quintic_move(tj, 0.0, duration, 0.0, np.deg2rad(p.theta_s_deg))
            tha, oma, ala = quintic_move(ta, 0.0, duration, 0.0, np.deg2rad(p.theta_s_deg))
        acc = triad_reading(tha, oma, ala, direction, point, f0, percussion_offset_m, bias)
        if kind == "static" and p.settle_amplitude_m_s2 > 0:
            for te in ends:
                dtau = ta - te
                on = dtau > 0
                ring = np.where(
                    on,
                    p.settle_amplitude_m_s2
                    * np.exp(-np.where(on, dtau, 0) / p.settle_time_constant_s)
                    * np.sin(2 * np.pi * p.settle_frequency_hz * np.where(on, dtau, 0)),
                    0.0,
                )
                acc += ring[:, None] * np.array([1.0, -0.5, 0.3])
        if noise_std_m_s2 > 0:
            acc = acc + noise_std_m_s2 * rng.standard_normal(acc.shape)
        counts = np.tile(robot.reference_counts, (tj.size, 1)).astype(np.int64)
        counts[:, i] = robot.reference_counts[i] + np.floor(thj * cpr / (2 * np.pi)).astype(
            np.int64
        )
        records.append(
            TestRecord(
                name=f"joint{joint}_{kind}",
                joint=joint,
                kind=kind,
                t_accel=ta,
                accel=acc,
                temperature=None,
                t_joints=tj,
                counts=counts,
            )
        )
    return records[0], records[1]


def synthetic_campaign(
    lines,
    *,
    f0,
    percussion_offset_m=0.0182,
    bias=(0.0, 0.0, 0.0),
    counts_per_revolution=400000,
    protocol=None,
    noise_std_m_s2=0.0,
    seed=None,
):
    """A whole campaign (robot, sensor, tests, truth) from known lines.

    Parameters
    ----------
    lines : list of (direction (3,), point (3,))
        Each joint's line in S0 (unit, m); ``point`` need not be the nearest
        point.
    f0 : array_like, shape (3,)
        Specific force at rest at q_ref, m/s^2 in S0.
    percussion_offset_m : float
    bias : array_like, shape (3,)
    counts_per_revolution : int
    protocol : SyntheticProtocol
    noise_std_m_s2 : float
    seed : int
        Seed of the noise.

    Returns
    -------
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestRecord
    truth : Truth
    """
    n = len(lines)
    robot = RobotInfo(
        name="synthetic",
        joints=n,
        counts_per_revolution=np.full(n, counts_per_revolution, np.int64),
        reference_counts=np.arange(n, dtype=np.int64) * 1000,
    )
    f0 = np.asarray(f0, dtype=float)
    sensor = SensorInfo(
        name="synthetic triad",
        percussion_offset_m=percussion_offset_m,
        percussion_offset_std_m=0.00025,
        local_gravity_m_s2=float(np.linalg.norm(f0)),
    )
    rng = np.random.default_rng(seed)
    tests, truth = [], []
    for j, (z, pt) in enumerate(lines, start=1):
        z = np.asarray(z, dtype=float) / np.linalg.norm(z)
        pt = np.asarray(pt, dtype=float)
        s, d = joint_tests(
            j,
            z,
            pt,
            robot=robot,
            f0=f0,
            percussion_offset_m=percussion_offset_m,
            bias=np.asarray(bias, dtype=float),
            protocol=protocol,
            noise_std_m_s2=noise_std_m_s2,
            rng=rng,
        )
        tests += [s, d]
        truth.append(TruthJoint(joint=j, axis_direction=z, axis_point=pt - (pt @ z) * z))
    return robot, sensor, tests, Truth(joints=truth, percussion_offset_m=percussion_offset_m)
