"""How a rig's logger stamps its samples: the stamps a real log carries.

The simulated rig samples its triad and its encoders at exact instants on
one clock. A real log's stamps are those instants plus a delay that varies,
and some messages never arrive. :func:`stamp_record` turns a test's exact
instants into such stamps, one :class:`StreamTiming` per stream:

- ``loop``: a control loop that stamps each reading as it takes it, early or
  late by a Gaussian of RMS ``jitter_s`` (a real-time controller's joint
  states);
- ``arrival``: a driver that stamps a message when it arrives, never before
  its sample: the delay is ``latency_s`` (the least) plus a half-normal
  whose RMS about its mean is ``jitter_s`` (a ROS driver's
  ``sensor_msgs/Imu``).

Either way messages arrive in order, at least MIN_SPACING_S apart, and each
is lost with probability ``lost``. A rate difference of a device's clock is
not made here: it belongs to the sampling (the simulated instants), and a
logger that stamps on its own clock sees it as the device's period.

Units: s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

#: Values of StreamTiming.jitter_kind.
JITTER_KINDS = ("loop", "arrival")

#: Least step between two stamps of one stream, s (assumption: a driver
#: handles one message at a time, in about a microsecond; stamps must differ).
MIN_SPACING_S = 1e-6


@dataclass
class StreamTiming:
    """How one stream's samples are stamped."""

    # Constant delay of every stamp behind its sample (s; negative: ahead);
    # with "arrival", the least delay.
    latency_s: float = 0.0
    # RMS of the delay's varying part (s).
    jitter_s: float = 0.0
    # "loop" (Gaussian about latency_s) or "arrival" (half-normal above it,
    # a message never early); module docstring.
    jitter_kind: str = "loop"
    # Share of the messages lost, each independently (0 to 1).
    lost: float = 0.0


@dataclass
class LogTiming:
    """How a test's two streams are stamped."""

    # The triad's messages (sensor_msgs/Imu, or accel.csv rows).
    accel: StreamTiming = field(default_factory=StreamTiming)
    # The encoders' messages (sensor_msgs/JointState, or joints.csv rows).
    joints: StreamTiming = field(default_factory=StreamTiming)


def stamp_stream(instants, timing: StreamTiming, rng: np.random.Generator):
    """Which samples arrive and their stamps.

    Parameters
    ----------
    instants : array (N,)
        The samples' exact instants, s, increasing.
    timing : StreamTiming
    rng : numpy.random.Generator
        Draws the losses, then the delays.

    Returns
    -------
    kept : ndarray (M,) int
        Indices of the samples that arrive.
    stamps : ndarray (M,) float
        Their stamps, s, strictly increasing.
    """
    if timing.jitter_kind not in JITTER_KINDS:
        raise ValueError(f"jitter_kind {timing.jitter_kind!r}: expected one of {JITTER_KINDS}")
    if not 0.0 <= timing.lost < 1.0 or timing.jitter_s < 0.0:
        raise ValueError(f"{timing}: lost must be in [0, 1) and jitter_s >= 0")
    t = np.asarray(instants, dtype=float)
    kept = np.flatnonzero(rng.random(t.size) >= timing.lost)
    if timing.jitter_kind == "loop":
        delay = rng.normal(0.0, timing.jitter_s, kept.size)
    else:
        # A half-normal of scale s has variance s^2 (1 - 2 / pi).
        scale = timing.jitter_s / np.sqrt(1.0 - 2.0 / np.pi)
        delay = np.abs(rng.normal(0.0, scale, kept.size))
    return kept, in_order(t[kept] + timing.latency_s + delay)


def in_order(arrivals):
    """Stamps (N,) s as a driver writes messages that arrive at
    ``arrivals`` (N,) s: in order, each at least MIN_SPACING_S after the one
    before, s_j = max(a_j, s_(j-1) + MIN_SPACING_S)."""
    step = MIN_SPACING_S * np.arange(np.size(arrivals))
    return np.maximum.accumulate(np.asarray(arrivals, dtype=float) - step) + step


def stamp_record(record, timing: LogTiming, seed: int):
    """A test record (``triadcal.formats.campaign_data.TestRecord``) as a
    logger with ``timing`` would have written it: the lost samples left
    out, the others at their stamps (s); seeded by ``seed``, the triad's
    stream drawn first."""
    rng = np.random.default_rng(seed)
    kept_a, t_accel = stamp_stream(record.t_accel, timing.accel, rng)
    kept_j, t_joints = stamp_stream(record.t_joints, timing.joints, rng)
    temperature = None if record.temperature is None else record.temperature[kept_a]
    return dataclasses.replace(
        record,
        t_accel=t_accel,
        accel=record.accel[kept_a],
        temperature=temperature,
        t_joints=t_joints,
        counts=record.counts[kept_j],
    )
