"""The Sarcos-like nominal arm, its reference configuration, and seeded
"true" robots (nominal plus kinematic errors).

No DH table of the Sarcos Dextrous Arm was found, so every number below is an
ASSUMPTION except where a citation says otherwise: an anthropomorphic 7-joint
arm (3 shoulder, 1 elbow, 3 wrist joints) with alternating +-90 deg twists,
upper arm and forearm 0.45 m each, a 0.1 m flange, and the paper's 0.5 m
handle from the flange to the triad (Canepa et al., Section 3.1), mounted so
that joint 1 is horizontal (as in the paper, which identified joint 1 from
gravity).
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from triadcal.kinematics.dh import DHJoint, DHModel
from triadcal.kinematics.transforms import rot_x, rot_y, rot_z, rotation_about, trans

_DEG = np.pi / 180.0

# Encoder resolution of the Sarcos Dextrous Arm: 400,000 counts/rev
# (Canepa et al., Section 3.2).
COUNTS_PER_REVOLUTION = 400_000

# (a [m], alpha [deg], d [m], range [deg]) per joint. ASSUMPTIONS (see module
# docstring); the ranges are human-like guesses.
_NOMINAL_TABLE = (
    (0.0, -90.0, 0.0, (-120.0, 120.0)),  # 1 shoulder flexion, horizontal axis
    (0.0, 90.0, 0.0, (-100.0, 100.0)),  # 2 shoulder abduction
    (0.0, -90.0, 0.45, (-120.0, 120.0)),  # 3 upper-arm rotation; upper arm 0.45 m
    (0.0, 90.0, 0.0, (-10.0, 150.0)),  # 4 elbow
    (0.0, -90.0, 0.45, (-120.0, 120.0)),  # 5 forearm rotation; forearm 0.45 m
    (0.0, 90.0, 0.0, (-90.0, 90.0)),  # 6 wrist pitch
    (0.0, 0.0, 0.10, (-120.0, 120.0)),  # 7 wrist roll; 0.1 m to the flange
)

# Flange (frame 7) to sensor frame S: the 0.5 m handle (Canepa et al., Section
# 3.1) sticks out perpendicular to the roll axis (along x7), so the triad is
# the handle's length from axis 7; the triad's axes are turned to a generic
# attitude (ASSUMPTION).
HANDLE_LENGTH_M = 0.5

# Frame 0 in the world: z0 (joint 1) horizontal along world x, 1 m above the
# floor (ASSUMPTION). Gravity is along world -z.
_BASE = trans(0.0, 0.0, 1.0) @ rot_y(90.0 * _DEG)

# Reference configuration q_ref in counts. Found by a search (ASSUMPTION, a
# design choice): no joint axis within 30 deg of vertical (the smallest angle
# is 38 deg), the triad >= 0.46 m from every axis, and >= 140 deg of range on
# one side of q_ref for every joint so each test can turn far.
# In degrees: [-43, -50, 89, 5, 25, 38, -24].
_REFERENCE_DEG = (-43.0, -50.0, 89.0, 5.0, 25.0, 38.0, -24.0)
REFERENCE_COUNTS = tuple(int(round(q / 360.0 * COUNTS_PER_REVOLUTION)) for q in _REFERENCE_DEG)


@dataclass(frozen=True)
class SarcosArm(DHModel):
    """A DH model of the Sarcos-like arm that also knows its handle.

    handle_length_m: nominal flange-to-triad distance (m) along x7, the
    handle's design length; the tool transform holds the actual one (with a
    true robot's machining errors). The simulated plant sizes the handle's
    mass from it (``triadcal.systems.arm_plant.handle_mass_kg``).
    """

    handle_length_m: float = HANDLE_LENGTH_M


def tool_transform(handle_length_m: float = HANDLE_LENGTH_M) -> np.ndarray:
    """T_7S (4x4): the triad ``handle_length_m`` (m) along x7 from the
    flange, its axes turned to the shipped arm's attitude."""
    return trans(float(handle_length_m), 0.0, 0.0) @ rot_z(30.0 * _DEG) @ rot_x(20.0 * _DEG)


def nominal_model(handle_length_m: float = HANDLE_LENGTH_M) -> SarcosArm:
    """The Sarcos-like nominal model (standard DH, all numbers assumptions).

    handle_length_m: flange-to-triad distance (m); the paper's 0.5 m
    (Canepa et al., Section 3.1) by default. Raises ``ValueError`` unless
    it is positive and finite.
    """
    if not (math.isfinite(handle_length_m) and handle_length_m > 0.0):
        raise ValueError(f"handle_length_m must be positive, got {handle_length_m!r}")
    joints = tuple(
        DHJoint(
            a=a,
            alpha=alpha * _DEG,
            d=d,
            theta_offset=0.0,
            range=(lo * _DEG, hi * _DEG),
            counts_per_revolution=COUNTS_PER_REVOLUTION,
        )
        for a, alpha, d, (lo, hi) in _NOMINAL_TABLE
    )
    return SarcosArm(
        name="sarcos-like",
        joints=joints,
        tool=tool_transform(handle_length_m),
        base=_BASE,
        handle_length_m=float(handle_length_m),
    )


def reference_counts() -> np.ndarray:
    """q_ref as encoder counts (int64, (7,))."""
    return np.array(REFERENCE_COUNTS, dtype=np.int64)


def reference_configuration(model: DHModel | None = None) -> np.ndarray:
    """q_ref in rad (7,), from ``reference_counts`` and the model's encoder
    resolution (nominal model when omitted)."""
    model = model or nominal_model()
    return model.counts_to_angles(reference_counts())


@dataclass
class DHErrors:
    """Standard deviations of the kinematic errors of a simulated true robot.

    The defaults (a few mm, a few mrad) are ASSUMPTIONS of a typical
    uncalibrated arm. The tool errors perturb T_nS (the handle's machining).
    """

    a_std_m: float = 0.002
    d_std_m: float = 0.002
    alpha_std_rad: float = 0.002
    theta_offset_std_rad: float = 0.002
    tool_position_std_m: float = 0.002
    tool_rotation_std_rad: float = 0.002


def true_robot(
    seed: int, errors: DHErrors | None = None, nominal: DHModel | None = None
) -> DHModel:
    """A "true" robot: ``nominal`` (the Sarcos-like model when omitted) plus
    zero-mean Gaussian errors of ``errors`` (``DHErrors()`` when omitted)
    drawn from ``np.random.default_rng(seed)``; the same seed always gives
    the same model."""
    nominal = nominal or nominal_model()
    errors = errors or DHErrors()
    rng = np.random.default_rng(seed)
    n = nominal.n
    da = rng.normal(0.0, errors.a_std_m, n)
    dd = rng.normal(0.0, errors.d_std_m, n)
    dalpha = rng.normal(0.0, errors.alpha_std_rad, n)
    doffset = rng.normal(0.0, errors.theta_offset_std_rad, n)
    dp = rng.normal(0.0, errors.tool_position_std_m, 3)
    dr = rng.normal(0.0, errors.tool_rotation_std_rad, 3)
    joints = tuple(
        dataclasses.replace(
            j,
            a=j.a + da[i],
            d=j.d + dd[i],
            alpha=j.alpha + dalpha[i],
            theta_offset=j.theta_offset + doffset[i],
        )
        for i, j in enumerate(nominal.joints)
    )
    tool = nominal.tool_matrix.copy()
    angle = np.linalg.norm(dr)
    if angle > 0.0:
        tool[:3, :3] = tool[:3, :3] @ rotation_about(dr / angle, angle)
    tool[:3, 3] += dp
    return dataclasses.replace(
        nominal, name=f"{nominal.name}-true-seed{seed}", joints=joints, tool=tool
    )
