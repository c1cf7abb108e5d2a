"""Choosing the reference configuration q_ref of a calibration plan.

Every test starts at q_ref and turns one joint while the others hold
(Canepa et al., Section 5). At q_ref, and throughout its own tests, joint i
keeps its axis fixed in the world and the triad at a fixed distance from
it, so three properties of q_ref decide whether each joint can be
identified:

* the angle between the axis and the vertical: gravity seen by the triad
  turns on a cone of that half-angle during the static test, and a vertical
  axis leaves it still (the axis cannot be found);
* the distance from the triad (the origin of S) to the axis: the dynamic
  test's centripetal and tangential accelerations grow with it;
* the room on one side of q_i within the joint's range, which bounds how
  far the tests can turn.

:func:`choose_reference` searches the joint ranges (seeded random samples,
then a shrinking local search) for the q_ref whose smallest margin, over
all joints and the three properties, relative to its required minimum, is
largest. Angles in rad (deg where the name says so), lengths in m; the
world's vertical is the z axis of the model's base frame's parent (gravity
along -z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Required minima (ASSUMPTIONS, design choices): 30 deg from vertical keeps
#: half of gravity turning in the static test; 0.3 m keeps the centripetal
#: acceleration of the paper's eq. 11 motion (f0 0.5 Hz, 150 deg) above
#: 5 m/s^2; 120 deg of room allows most of the paper's 150 deg tests.
MIN_VERTICAL_ANGLE_DEG = 30.0
MIN_AXIS_DISTANCE_M = 0.3
MIN_ROOM_DEG = 120.0
#: Keep this far from the joint limits (deg); as
#: triadcal.diagrams.motion_plans.RANGE_MARGIN_DEG.
RANGE_MARGIN_DEG = 2.0


@dataclass
class ReferenceMargins:
    """What a q_ref gives each joint.

    Attributes
    ----------
    vertical_angle_rad : ndarray, shape (n,)
        Angle between each joint's axis and the vertical, in [0, pi/2], rad.
    axis_distance_m : ndarray, shape (n,)
        Distance from the triad (origin of S) to each axis, m.
    room_rad : ndarray, shape (n,)
        Largest turn from q_ref towards the roomier side, within the range
        less the margin, rad.
    direction : ndarray, shape (n,)
        +1 or -1: the side of that room.
    """

    vertical_angle_rad: np.ndarray
    axis_distance_m: np.ndarray
    room_rad: np.ndarray
    direction: np.ndarray


def reference_margins(model, q_ref, *, range_margin_deg=RANGE_MARGIN_DEG) -> ReferenceMargins:
    """The margins of ``q_ref`` (rad, (n,) or (..., n)) on ``model`` (DHModel)."""
    q = np.asarray(q_ref, dtype=float)
    frames = model.joint_frames(q)  # (..., n + 1, 4, 4) in frame 0
    world = model.base_matrix @ frames
    axes = world[..., :-1, :3, 2]  # joint i turns about z_{i-1}
    origins = world[..., :-1, :3, 3]
    sensor = world[..., -1, :, :] @ model.tool_matrix
    triad = sensor[..., None, :3, 3]
    vertical = np.arccos(np.clip(np.abs(axes[..., 2]), 0.0, 1.0))
    v = triad - origins
    along = np.sum(v * axes, axis=-1)
    distance = np.linalg.norm(v - along[..., None] * axes, axis=-1)
    ranges = model.ranges
    margin = np.radians(range_margin_deg)
    up = ranges[:, 1] - margin - q
    down = q - (ranges[:, 0] + margin)
    room = np.maximum(up, down)
    direction = np.where(up >= down, 1.0, -1.0)
    return ReferenceMargins(vertical, distance, room, direction)


def _score(margins, minima, joints):
    """(worst capped ratio, worst vertical-angle ratio) per candidate over
    the 0-based ``joints``, for a lexicographic maximum: first meet every
    minimum, then turn the axes as far from vertical as possible. (The
    distance is not maximised: that stretches the arm out, where the
    held joints carry the most gravity torque.)"""
    v = margins.vertical_angle_rad[..., joints] / minima[0]
    d = margins.axis_distance_m[..., joints] / minima[1]
    r = margins.room_rad[..., joints] / minima[2]
    capped = np.minimum(np.minimum(np.minimum(v, d), r), 1.0).min(axis=-1)
    return capped, v.min(axis=-1)


def choose_reference(
    model,
    *,
    min_vertical_angle_deg=MIN_VERTICAL_ANGLE_DEG,
    min_axis_distance_m=MIN_AXIS_DISTANCE_M,
    min_room_deg=MIN_ROOM_DEG,
    range_margin_deg=RANGE_MARGIN_DEG,
    joints=None,
    seed=0,
    samples=20000,
    refinements=400,
):
    """The q_ref (rad, (n,)) that best meets the margins on ``model``.

    Parameters
    ----------
    model : DHModel
        Nominal model (base placement included: it sets the vertical).
    min_vertical_angle_deg, min_axis_distance_m, min_room_deg : float
        Required minima, deg, m, deg.
    range_margin_deg : float
        Distance kept from the joint limits, deg.
    joints : sequence of int, optional
        1-based joints that will be tested (default all): only their
        margins count.
    seed : int
        Seed of the random search (same seed, same q_ref).
    samples, refinements : int
        Random candidates, then local-search steps.

    Returns
    -------
    q_ref : ndarray, shape (n,)
        rad.
    margins : ReferenceMargins
        Of ``q_ref``.
    feasible : bool
        Whether every minimum is met for the tested joints.
    """
    minima = (np.radians(min_vertical_angle_deg), min_axis_distance_m, np.radians(min_room_deg))
    rng = np.random.default_rng(seed)
    margin = np.radians(range_margin_deg)
    lo = model.ranges[:, 0] + margin
    hi = model.ranges[:, 1] - margin
    if np.any(hi <= lo):
        raise ValueError(f"model {model.name!r}: a joint range is narrower than twice the margin")
    tested = np.array(sorted(joints or range(1, model.n + 1)), dtype=int) - 1
    candidates = lo + (hi - lo) * rng.random((samples, model.n))
    candidates[0] = 0.5 * (lo + hi)
    capped, geometric = _score(
        reference_margins(model, candidates, range_margin_deg=range_margin_deg), minima, tested
    )
    best = int(np.lexsort((geometric, capped))[-1])
    q, key = candidates[best], (capped[best], geometric[best])
    step = 0.1 * (hi - lo)
    for _ in range(refinements):
        trial = np.clip(q + step * rng.standard_normal((32, model.n)), lo, hi)
        c, g = _score(
            reference_margins(model, trial, range_margin_deg=range_margin_deg), minima, tested
        )
        k = int(np.lexsort((g, c))[-1])
        if (c[k], g[k]) > key:
            q, key = trial[k], (c[k], g[k])
        else:
            step *= 0.97
    margins = reference_margins(model, q, range_margin_deg=range_margin_deg)
    return q, margins, bool(key[0] >= 1.0)
