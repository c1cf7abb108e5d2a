"""Motion plans: the commanded motion of the joint under test, from q_ref.

Per joint two tests (Canepa et al., Section 5):

- static: the joint is stepped by ``step_deg`` at a time; at each position
  the arm settles (the paper waited 3 s) and the triad is collected (1 s).
  Each step is a short cosine ramp (``move_s``) so the valve does not slam.
- dynamic: theta = theta0 + theta_s (1 - cos 2 pi f0 t) / 2 (eq. 11), from
  rest, for a whole number of cycles, then rest.

The test turns the joint towards the side of q_ref with more range, by at
most ``max_span_deg`` and never closer than ``range_margin_deg`` to a limit.
Angles in rad, times in s.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial


@dataclass
class StaticTestConfig:
    """Static test protocol (defaults: Canepa et al., Section 5)."""

    # Step between still positions (deg): the paper's 1 degree.
    step_deg: float = 1.0
    # Largest angle turned (deg), limited further by the joint's range.
    max_span_deg: float = 150.0
    # Duration of the cosine ramp of each step (s). ASSUMPTION.
    move_s: float = 0.25
    # Wait after each step before collecting (s): the paper's 3 s.
    settle_s: float = 3.0
    # Collection time at each position (s): the paper's 1 s.
    collect_s: float = 1.0
    # Use at most this many steps (0: as many as the span allows); for short tests.
    max_steps: int = 0


@dataclass
class DynamicTestConfig:
    """Dynamic test protocol (defaults: Canepa et al., Section 5, eq. 11)."""

    # f0 (Hz): the paper's 0.5 Hz.
    frequency_hz: float = 0.5
    # theta_s upper bound (deg): the paper's 150 degrees, limited by range.
    max_span_deg: float = 150.0
    # Whole cycles of eq. 11 (each returns to theta0).
    cycles: int = 3
    # Rest before the motion starts and after it ends (s). ASSUMPTIONS.
    rest_before_s: float = 1.0
    rest_after_s: float = 2.0


# Keep test motion this far from the joint limits (deg). ASSUMPTION.
RANGE_MARGIN_DEG = 2.0


def direction_and_room(q_ref: float, joint_range, margin_deg: float = RANGE_MARGIN_DEG):
    """(+1 or -1, room in rad): the side of ``q_ref`` (rad) with more range
    within ``joint_range`` (min, max) rad, and how far one may turn to it."""
    lo, hi = joint_range
    margin = np.radians(margin_deg)
    up, down = hi - margin - q_ref, q_ref - (lo + margin)
    if max(up, down) <= 0.0:
        raise ValueError(f"q_ref {q_ref} rad leaves no room inside the range {joint_range} rad")
    return (1.0, up) if up >= down else (-1.0, down)


@dataclass
class JointMotion:
    """Commanded motion of one joint: ``trajectory`` (1-D PiecewisePolynomial,
    rad, from t = 0) and its duration (s); the signed span (rad)."""

    trajectory: PiecewisePolynomial
    duration_s: float
    span_rad: float


def static_motion(q_ref: float, joint_range, config: StaticTestConfig) -> JointMotion:
    """The stepping motion of a static test from ``q_ref`` (rad)."""
    sign, room = direction_and_room(q_ref, joint_range)
    step = np.radians(config.step_deg)
    steps = int(np.floor(min(np.radians(config.max_span_deg), room) / step + 1e-9))
    if config.max_steps > 0:
        steps = min(steps, config.max_steps)
    if steps < 1:
        raise ValueError("the static test has no room for a single step")
    dwell = config.settle_s + config.collect_s
    if config.move_s >= config.settle_s:
        raise ValueError("static test: move_s must be shorter than settle_s")
    # Knots: hold at each level; cosine ramp of move_s between levels, made of
    # cubic Hermite pieces sampled finely enough to be smooth.
    ramp_t = np.linspace(0.0, config.move_s, 9)
    ramp_shape = 0.5 * (1.0 - np.cos(np.pi * ramp_t / config.move_s))
    ramp_rate = 0.5 * np.pi / config.move_s * np.sin(np.pi * ramp_t / config.move_s)
    times, values, rates = [0.0], [q_ref], [0.0]
    t = dwell
    for k in range(1, steps + 1):
        start = q_ref + sign * step * (k - 1)
        for tau, shape, rate in zip(ramp_t, ramp_shape, ramp_rate):
            times.append(t + tau)
            values.append(start + sign * step * shape)
            rates.append(sign * step * rate)
        t += dwell
    times.append(t)
    values.append(q_ref + sign * step * steps)
    rates.append(0.0)
    trajectory = PiecewisePolynomial.CubicHermite(
        np.array(times), np.array(values)[None, :], np.array(rates)[None, :]
    )
    return JointMotion(trajectory, t, sign * step * steps)


def dynamic_motion(q_ref: float, joint_range, config: DynamicTestConfig) -> JointMotion:
    """Eq. 11 from ``q_ref`` (rad): rest, ``cycles`` cycles, rest."""
    sign, room = direction_and_room(q_ref, joint_range)
    span = sign * min(np.radians(config.max_span_deg), room)
    w0 = 2.0 * np.pi * config.frequency_hz
    motion_s = config.cycles / config.frequency_hz
    # Cubic Hermite at 100 knots a second: interpolation error of the cosine
    # below 1e-8 rad (h^4 w0^4 span / 384), far below an encoder count.
    tm = np.linspace(0.0, motion_s, int(np.ceil(motion_s * 100)) + 1)
    theta = q_ref + span * 0.5 * (1.0 - np.cos(w0 * tm))
    rate = span * 0.5 * w0 * np.sin(w0 * tm)
    t0 = config.rest_before_s
    times = np.concatenate([[0.0], t0 + tm, [t0 + motion_s + config.rest_after_s]])
    values = np.concatenate([[q_ref], theta, [q_ref]])
    rates = np.concatenate([[0.0], rate, [0.0]])
    trajectory = PiecewisePolynomial.CubicHermite(times, values[None, :], rates[None, :])
    return JointMotion(trajectory, float(times[-1]), float(span))


def arm_trajectory(q_ref, joint_index: int, motion: JointMotion) -> PiecewisePolynomial:
    """All joints' commanded angles (rad): ``q_ref`` held, joint ``joint_index``
    (0-based) following ``motion``. Cubic Hermite, so its derivative is the
    commanded rate."""
    q_ref = np.asarray(q_ref, dtype=float)
    single = motion.trajectory
    times = np.array(single.get_segment_times())
    values = np.repeat(q_ref[:, None], len(times), axis=1)
    rates = np.zeros_like(values)
    deriv = single.derivative(1)
    values[joint_index] = [single.value(t)[0, 0] for t in times]
    rates[joint_index] = [deriv.value(t)[0, 0] for t in times]
    return PiecewisePolynomial.CubicHermite(times, values, rates)
