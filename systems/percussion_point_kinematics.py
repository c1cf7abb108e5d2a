"""Specific force at the triad's three centres of percussion, from the plant's
sampled poses: every term of one reading at one instant.

For accelerometer k at p_k = d e_k of the sensor frame S (Canepa et al.,
Section 2.2), the ideal reading is f(p_k) = R_WS^T (a_W(p_k) - g_W), in S.
On a discrete MultibodyPlant, Drake's ``sensors.Accelerometer`` assembles it
from ports that describe different instants: the pose is the current state
q_n, the body acceleration (v_n - v_(n-1)) / h is centred one step earlier,
and its velocity-product (centripetal) part uses v_n, half a step earlier.
The gravity term therefore leads the motion term by a step and the
centripetal term by half a step. Relative to the encoder angle that is not
one lag but three, and no single lag removes it. The paper's method 1
(double integration, with the encoder angle rotating the readings into a
fixed frame) turns such timing errors into drift.

This system instead differentiates positions: at each plant step it reads
the pose X_WS(t_n), keeps the percussion points' world positions of the two
steps before, and outputs, for the instant t_(n-1),

    f(p_k) = R_WS(t_(n-1))^T ((p_k(t_n) - 2 p_k(t_(n-1)) + p_k(t_(n-2))) / h^2 - g_W).

The central second difference is exactly the acceleration of the plant's
discrete joint trajectory (symplectic Euler: q_n = q_(n-1) + h v_n, so
(q_n - 2 q_(n-1) + q_(n-2)) / h^2 = (v_n - v_(n-1)) / h), carried through
the forward kinematics to second order in h. The reading is the one at
t_(n-1): the rig stamps it with that instant (see
``triadcal.diagrams.calibration_rig.simulate_rig``).

The output is part of the discrete state, computed in the periodic update:
one Python call per step. Seen from the rest of the diagram, a reading
describes the arm ``latency_steps`` = 1 plant step before: what a logger
publishes at t_n is the specific force of the pose the plant's state
logger publishes at t_(n-1) (tests/diagrams/test_rig.py checks this to 1e-7 m/s^2).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem


class PercussionPointSpecificForce(LeafSystem):
    """Ideal specific force (m/s^2, in S) at the centres of percussion
    p_k = d e_k (m) of a sensor frame S fixed to a plant body.

    .. pydrake_system::

        name: PercussionPointSpecificForce
        input_ports:
        - body_poses
        output_ports:
        - specific_force

    - ``body_poses``: the plant's ``body_poses`` output (X_WB of every body).
    - ``specific_force`` (9): [f(p_x); f(p_y); f(p_z)], each a 3-vector in S,
      for the instant ``latency_steps`` plant steps before it is read.
    """

    #: Plant steps between the instant a reading describes and the moment
    #: the rest of the diagram reads it.
    latency_steps = 1

    def __init__(
        self,
        *,
        body_index: int,
        X_BS: RigidTransform,
        percussion_offset: float,
        gravity_vector,
        time_step: float,
    ):
        """
        Parameters
        ----------
        body_index : int
            Index of the body B in the plant's ``body_poses`` output.
        X_BS : RigidTransform
            Pose of S in B, m.
        percussion_offset : float
            d, m.
        gravity_vector : (3,)
            g_W, m/s^2.
        time_step : float
            h, the plant step, s.
        """
        super().__init__()
        if time_step <= 0:
            raise ValueError("PercussionPointSpecificForce needs the plant step, time_step > 0")
        self._body = int(body_index)
        self._X_BS = X_BS
        self._d = float(percussion_offset)
        self._g = np.asarray(gravity_vector, dtype=float).reshape(3)
        self._h = float(time_step)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        # History: percussion points (3 x 3, row k = p_k in W) at t_(n-1) and
        # t_(n-2), and R_WS at t_(n-1).
        self._history = self.DeclareDiscreteState(27)
        self._force = self.DeclareDiscreteState(9)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self.specific_force_output = self.DeclareStateOutputPort("specific_force", self._force)
        self.body_poses_input = self._poses

    def _points(self, X_WB: RigidTransform):
        X_WS = X_WB.multiply(self._X_BS)
        R = X_WS.rotation().matrix()
        return X_WS.translation()[None, :] + self._d * R.T, R

    def at_rest(self, X_WB: RigidTransform):
        """(history, specific force) of a triad that has been at rest at X_WB."""
        points, R = self._points(X_WB)
        history = np.concatenate([points.ravel(), points.ravel(), R.ravel()])
        return history, np.tile(R.T @ (-self._g), 3)

    def set_at_rest(self, context, X_WB: RigidTransform) -> None:
        """Start the history and the output at rest at X_WB (this system's
        context)."""
        history, force = self.at_rest(X_WB)
        context.SetDiscreteState(int(self._history), history)
        context.SetDiscreteState(int(self._force), force)

    def set_at_rest_from_input(self, context) -> None:
        """:meth:`set_at_rest` at the pose on the ``body_poses`` input."""
        self.set_at_rest(context, self._poses.Eval(context)[self._body])

    def _update(self, context, state):
        history = state.get_mutable_vector(int(self._history)).get_mutable_value()
        points, R = self._points(self._poses.Eval(context)[self._body])
        p1 = history[0:9].reshape(3, 3)
        p2 = history[9:18].reshape(3, 3)
        R1 = history[18:27].reshape(3, 3)
        accel = (points - 2.0 * p1 + p2) / (self._h * self._h)
        force = (accel - self._g[None, :]) @ R1  # row k: R1^T (a_k - g)
        state.get_mutable_vector(int(self._force)).SetFromVector(force.ravel())
        history[9:18] = history[0:9]
        history[0:9] = points.ravel()
        history[18:27] = R.ravel()


def specific_forces_from_poses(T_WS, percussion_offset: float, gravity_vector, time_step: float):
    """The readings of `PercussionPointSpecificForce`, from a whole record of
    poses at once.

    Parameters
    ----------
    T_WS : array (N, 4, 4)
        Pose of the sensor frame S in the world W (m) at N consecutive plant
        steps t_0 .. t_(N-1), ``time_step`` (s) apart.
    percussion_offset : float
        d, m.
    gravity_vector : (3,)
        g_W, m/s^2.
    time_step : float
        h, s.

    Returns
    -------
    array (N - 2, 9)
        Row m: [f(p_x); f(p_y); f(p_z)] (m/s^2, each in S) for the instant
        t_(m+1), the central second difference of the points' positions
        rotated by R_WS(t_(m+1))^T, as the LeafSystem's update computes it.
    """
    T = np.asarray(T_WS, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or T.shape[0] < 3:
        raise ValueError("T_WS must be an (N, 4, 4) record of at least 3 poses")
    g = np.asarray(gravity_vector, dtype=float).reshape(3)
    h2 = float(time_step) ** 2
    R = T[:, :3, :3]
    R1 = R[1:-1]
    out = np.empty((T.shape[0] - 2, 9))
    for k in range(3):
        p = T[:, :3, 3] + float(percussion_offset) * R[:, :, k]  # p_k = o + d R e_k
        accel = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / h2
        out[:, 3 * k : 3 * k + 3] = np.einsum("tji,tj->ti", R1, accel - g)
    return out
