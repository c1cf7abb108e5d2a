"""The fixed frame of Canepa et al.'s two methods (sec. 2.1-2.2, eq. 6).

The plane of S0 perpendicular to a joint's unit axis z, with the basis
:func:`~triadcal.identification.static.axis_direction.tangent_basis` (the paper's x_w,
y_w). At joint angle theta (rad from q_ref) the sensor frame S is S0 turned
by theta about z, so in-plane vectors measured in S are brought into the
fixed frame by the planar rotation Rot(theta).
"""

from __future__ import annotations

import numpy as np

from triadcal.identification.static.axis_direction import tangent_basis


def rot2(theta):
    """Planar rotations, shape (N, 2, 2), for angles ``theta`` (N,) in rad."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def fixed_frame_acceleration(a_s, theta, z):
    """Eq. (6): in-plane acceleration in the fixed frame.

    Parameters
    ----------
    a_s : ndarray, shape (N, 3)
        Acceleration, m/s^2 in S.
    theta : ndarray, shape (N,)
        Joint angle from q_ref, rad (S = Rot(z, theta) applied to S0).
    z : ndarray, shape (3,)
        Unit axis.

    Returns
    -------
    a_w : ndarray, shape (N, 2)
        Components on the S0 basis ``tangent_basis(z)``, m/s^2.
    """
    basis = tangent_basis(z)
    return np.einsum("nij,nj->ni", rot2(theta), a_s @ basis)
