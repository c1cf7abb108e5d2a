"""URDF text of a standard DH model (numpy only, no simulator needed).

Layout (n joints):

* link ``link0`` is DH frame 0, the model's base frame;
* revolute joint ``joint{i}`` (i = 1..n) turns link ``link{i}`` about z_{i-1};
  its URDF position is the joint angle q_i (rad, from the joint's zero), its
  limits are the model's range, and its origin (in link{i-1}) is
  X_{i-1} Rot_z(theta_offset_i), with X_0 = identity and
  X_i = Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i);
* so the frame of ``link{i}`` is DH frame i-1 turned by theta_i about z_{i-1},
  and DH frame i is link{i}'s frame times X_i (URDF cannot put a fixed offset
  on a joint's child side);
* fixed joint ``triad_mount`` welds link ``triad``, whose frame is the sensor
  frame S, to link{n} at X_n T_nS (the model's tool).

Hence the pose of ``triad`` in ``link0`` is the model's T_0S(q). The model's
``base`` (T_W0) is used only with ``attach_to_world=True``, which adds URDF's
``world`` link and a fixed joint ``base_mount`` at T_W0.

Mass properties are PLACEHOLDERS (no link data is assumed here): each link a
solid sphere of ``PLACEHOLDER_RADIUS_M`` and the given mass (1 kg unless
given), centred midway between its frame's origin and the next joint's
origin; the triad link carries the sensor's weight from Canepa et al.,
Section 3.1 (6.55 N). Effort and velocity limits are placeholders too.
Lengths in m, angles in rad, masses in kg; numbers are written with repr
precision.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from triadcal.kinematics.dh import DHModel
from triadcal.kinematics.transforms import dh_link_offset, rot_x, rot_z

#: Placeholder link mass (kg) when none is given.
PLACEHOLDER_LINK_MASS_KG = 1.0
#: Placeholder link size: radius (m) of the solid sphere giving its inertia.
PLACEHOLDER_RADIUS_M = 0.05
#: Triad weight 6.55 N (Canepa et al., Section 3.1) over standard gravity.
TRIAD_MASS_KG = 6.55 / 9.80665
#: Placeholder joint effort (N m) and velocity (rad/s) limits.
PLACEHOLDER_EFFORT_N_M = 1000.0
PLACEHOLDER_VELOCITY_RAD_S = 3.0


def roll_pitch_yaw(R) -> tuple[float, float, float]:
    """URDF (roll, pitch, yaw) in rad of rotation matrix ``R`` (3x3), with
    R = Rot_z(yaw) Rot_y(pitch) Rot_x(roll); accurate near pitch = +-pi/2
    (roll is taken first, then pitch and yaw from R Rot_x(roll)^T)."""
    R = np.asarray(R, dtype=float)
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    M = R @ rot_x(roll)[:3, :3].T  # = Rot_z(yaw) Rot_y(pitch)
    pitch = float(np.arctan2(-M[2, 0], M[2, 2]))
    yaw = float(np.arctan2(-M[0, 1], M[1, 1]))
    return roll, pitch, yaw


def _numbers(values) -> str:
    return " ".join(repr(float(v) + 0.0) for v in values)  # + 0.0 writes -0.0 as 0.0


def _origin(T) -> str:
    T = np.asarray(T, dtype=float)
    return f'<origin xyz="{_numbers(T[:3, 3])}" rpy="{_numbers(roll_pitch_yaw(T[:3, :3]))}"/>'


def _link(name: str, mass: float, centre, indent: str = "  ") -> str:
    inertia = 0.4 * mass * PLACEHOLDER_RADIUS_M**2
    return (
        f"{indent}<link name={quoteattr(name)}>\n"
        f"{indent}  <inertial>\n"
        f'{indent}    <origin xyz="{_numbers(centre)}" rpy="0.0 0.0 0.0"/>\n'
        f'{indent}    <mass value="{float(mass)!r}"/>\n'
        f'{indent}    <inertia ixx="{inertia!r}" ixy="0.0" ixz="0.0" '
        f'iyy="{inertia!r}" iyz="0.0" izz="{inertia!r}"/>\n'
        f"{indent}  </inertial>\n"
        f"{indent}</link>\n"
    )


def model_to_urdf(
    model: DHModel,
    *,
    name: str | None = None,
    link_masses_kg=None,
    triad_mass_kg: float = TRIAD_MASS_KG,
    attach_to_world: bool = False,
) -> str:
    """URDF text of ``model`` (layout and placeholders in the module docstring).

    Parameters
    ----------
    model : DHModel
        Standard DH model; ``tool`` (T_nS, m) places link ``triad`` (frame S).
    name : str, optional
        Robot name (default: the model's).
    link_masses_kg : sequence of float, length n + 1, optional
        Masses (kg) of link0..link{n}; default 1 kg each (placeholder).
    triad_mass_kg : float
        Mass (kg) of link ``triad``.
    attach_to_world : bool
        Add URDF's ``world`` link and fixed joint ``base_mount`` at the
        model's base T_W0.

    Returns
    -------
    str
        The URDF document.
    """
    n = model.n
    masses = (
        [PLACEHOLDER_LINK_MASS_KG] * (n + 1) if link_masses_kg is None else list(link_masses_kg)
    )
    if len(masses) != n + 1:
        raise ValueError(f"{len(masses)} link masses for {n + 1} links (link0..link{n})")
    # X_i: DH frame i in the frame of URDF link i.
    offsets = [np.eye(4)] + [dh_link_offset(j.d, j.a, j.alpha) for j in model.joints]
    out = ['<?xml version="1.0"?>\n', f"<robot name={quoteattr(name or model.name)}>\n"]
    if attach_to_world:
        out.append('  <link name="world"/>\n')
        out.append(
            '  <joint name="base_mount" type="fixed">\n'
            '    <parent link="world"/>\n    <child link="link0"/>\n'
        )
        out.append(f"    {_origin(model.base_matrix)}\n  </joint>\n")
    for i in range(n + 1):
        next_origin = offsets[i][:3, 3]
        out.append(_link(f"link{i}", masses[i], 0.5 * next_origin))
        if i == n:
            break
        joint = model.joints[i]
        out.append(
            f'  <joint name="joint{i + 1}" type="revolute">\n'
            f'    <parent link="link{i}"/>\n'
            f'    <child link="link{i + 1}"/>\n'
            f"    {_origin(offsets[i] @ rot_z(joint.theta_offset))}\n"
            f'    <axis xyz="0.0 0.0 1.0"/>\n'
            f'    <limit lower="{float(joint.q_min)!r}" upper="{float(joint.q_max)!r}" '
            f'effort="{PLACEHOLDER_EFFORT_N_M!r}" velocity="{PLACEHOLDER_VELOCITY_RAD_S!r}"/>\n'
            f"  </joint>\n"
        )
    out.append(
        '  <joint name="triad_mount" type="fixed">\n'
        f'    <parent link="link{n}"/>\n'
        '    <child link="triad"/>\n'
        f"    {_origin(offsets[n] @ model.tool_matrix)}\n"
        "  </joint>\n"
    )
    out.append(_link("triad", triad_mass_kg, np.zeros(3)))
    out.append("</robot>\n")
    return "".join(out)
