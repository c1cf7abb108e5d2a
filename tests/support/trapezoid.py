"""Error bounds of the composite trapezoid rule on closed-form rotation
data, shared by the double-integration tests."""

import numpy as np

from triadcal.kinematics.transforms import rotation_about


def trapezoid_bounds(z, p, t, motion, fine=20):
    """Bounds (m/s, m) of one and two trapezoid integrations, at the step of
    ``t`` (s), of the in-plane acceleration of the sensor origin turning
    about the line (z, p) by ``motion(t) -> (theta, ...)`` (rad):
    |E_v| <= T h^2/12 max|a''|, |E_x| <= T^2 h^2/24 max|a''| + T h^2/12 max|a'|.
    The derivatives of rho(t) = Rot(z, theta(t)) rho0 are finite differences
    on a grid ``fine`` times finer."""
    h = t[1] - t[0]
    tf = np.linspace(t[0], t[-1], (len(t) - 1) * fine + 1)
    th = motion(tf)[0]
    rho0 = -(p - (p @ z) * z)
    x = np.einsum("nij,j->ni", rotation_about(z, th), rho0)
    dt = tf[1] - tf[0]
    a = np.gradient(np.gradient(x, dt, axis=0), dt, axis=0)
    a1 = np.gradient(a, dt, axis=0)
    a2 = np.gradient(a1, dt, axis=0)
    m1 = np.max(np.linalg.norm(a1[5:-5], axis=1))
    m2 = np.max(np.linalg.norm(a2[5:-5], axis=1))
    T = t[-1] - t[0]
    return T * h * h / 12 * m2, T * T * h * h / 24 * m2 + T * h * h / 12 * m1
