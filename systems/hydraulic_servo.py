"""Valve-controlled hydraulic position servo, one per joint, as a Drake Diagram.

Physics and parameters: `triadcal.systems.hydraulic_servo_params`.  The servo is an
analog PD position loop on a servo valve driving a rotary actuator:

    u      = Kp (thd - th) + Kd (thd_dot - th_dot) [+ u_ff]
    tau_v dx_v/dt = -x_v + sat(u)                         (spool, saturated stroke)
    (V/4 beta) dP/dt = Kq x_v - Kc P - Dm th_dot - Ctl P  (load pressure)
    torque = Dm P

The saturation acts on the spool command, so the spool (a first-order lag of
a bounded signal) never leaves its stroke.  The linear part (spool and
pressure) is discretised exactly (zero-order hold on u and th_dot) at the
plant's time step and realised as a discrete Drake ``LinearSystem``; the PD
law is a ``MatrixGain`` and the stroke limit a ``Saturation``: C++
primitives rather than one Python LeafSystem, because this system is
evaluated at every plant step, where a Python callback would cost a good
share of the arm's own step.

Coupling to a discrete MultibodyPlant is explicit (one torque per step from
the servo's current state) and costs the oil-column mode damping:
`coupled_loop_poles` gives one joint's sampled loop poles, which
`triadcal.systems.servo_sizing.servo_params_for_inertia(..., time_step=h)`
corrects the design for, and `arm_loop_matrix` the sampled loop of all the
servos and the arm together, which `triadcal.systems.arm_servo_sizing`
checks the design on.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LinearSystem, MatrixGain, Multiplexer, Saturation

from triadcal.systems.hydraulic_servo_params import HydraulicServoParams


def continuous_servo_matrices(params: HydraulicServoParams):
    """Continuous-time matrices of the servo's linear part.

    State x = [x_v (n, stroke); P (n, Pa)], input w = [u_sat (n); th (n, rad);
    th_dot (n, rad/s)], output torque = Dm P (n, N m):

        dx/dt = A x + B w,   torque = C x.

    Returns (A, B, C) with shapes (2n, 2n), (2n, 3n), (n, 2n).
    """
    a = params.arrays()
    n = params.num_joints
    tau = a["spool_time_constant"]
    Ch = a["volume"] / (4 * a["bulk_modulus"])
    Kce = a["flow_pressure_coefficient"] + a["leakage_coefficient"]
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 3 * n))
    C = np.zeros((n, 2 * n))
    i = np.arange(n)
    A[i, i] = -1.0 / tau
    A[n + i, i] = a["flow_gain"] / Ch
    A[n + i, n + i] = -Kce / Ch
    B[i, i] = 1.0 / tau
    B[n + i, 2 * n + i] = -a["displacement"] / Ch
    C[i, n + i] = a["displacement"]
    return A, B, C


def discretize_zoh(A, B, time_step):
    """Exact zero-order-hold discretisation: x[k+1] = Ad x[k] + Bd w[k]."""
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    E = scipy.linalg.expm(M * time_step)
    return E[:nx, :nx], E[:nx, nx:]


def pd_gain_matrix(params: HydraulicServoParams, *, with_feedforward: bool):
    """The valve-command gain G: u = G [desired_state; measured_state (; tau_ff)].

    Feed-forward torque enters as u_ff = (Kc + Ctl) tau_ff / (Dm Kq), the
    command whose steady-state pressure is exactly tau_ff / Dm.
    """
    a = params.arrays()
    Kpd = np.hstack([np.diag(a["proportional_gain"]), np.diag(a["derivative_gain"])])
    blocks = [Kpd, -Kpd]
    if with_feedforward:
        Kce = a["flow_pressure_coefficient"] + a["leakage_coefficient"]
        blocks.append(np.diag(Kce / (a["displacement"] * a["flow_gain"])))
    return np.hstack(blocks)


def coupled_loop_matrix(
    params: HydraulicServoParams, joint: int, inertia: float, time_step: float, *, plant_first: bool
) -> np.ndarray:
    """Transition matrix of the sampled loop servo + rigid inertia, one joint.

    State z = [x_v, P, q, v]; regulation about zero, no saturation, no
    gravity, no damping: `arm_loop_matrix` for the one joint ``joint``
    (0-based) alone on an inertia J (kg m^2), time step h (s).
    """
    a = params.arrays()
    one = HydraulicServoParams(**{k: [float(v[joint])] for k, v in a.items()})
    return arm_loop_matrix(one, [[float(inertia)]], time_step, plant_first=plant_first)


def arm_loop_matrix(
    params: HydraulicServoParams,
    mass_matrix,
    time_step: float,
    *,
    gravity_stiffness=None,
    damping=None,
    plant_first: bool = True,
) -> np.ndarray:
    """Transition matrix of the sampled closed loop of n servos and the arm.

    The loop linearised about a configuration at rest, regulating about it
    (u = -Kp q - Kd v, no saturation). State z = [x_v (n); P (n, Pa);
    q (n, rad); v (n, rad/s)], z[k+1] = T z[k].  The servo is discretised
    exactly (zero-order hold); the arm advances like a discrete
    MultibodyPlant with the torque of the servo's current state: joint
    damping implicit, gravity and actuation explicit,

        (M + h D) v+ = M v + h (Dm P + G q),   q+ = q + h v+,

    with M the mass matrix (n, n; kg m^2) at that configuration, G the
    gravity stiffness d tau_g / dq (n, n; N m/rad) and D the joint damping
    (n,; N m s/rad).  Which plant state the servo's update sees depends on
    the plant's discretisation:

    - ``plant_first=True``: the state after the plant's step.  This is a
      MultibodyPlant with the SAP solver (``kLagged``, the rig's), checked
      against a finite-difference linearisation of Drake's step by
      tests/systems/test_servo_arm_loop.py;
    - ``plant_first=False``: the state before it, one step more delay, the
      less damped of the two.

    Returns T, shape (4n, 4n).
    """
    a = params.arrays()
    n = params.num_joints
    h = float(time_step)
    M = np.asarray(mass_matrix, dtype=float).reshape(n, n)
    G = np.zeros((n, n)) if gravity_stiffness is None else np.asarray(gravity_stiffness, float)
    D = np.zeros(n) if damping is None else np.broadcast_to(np.asarray(damping, float), (n,))
    A, B, C = continuous_servo_matrices(params)
    Ad, Bd = discretize_zoh(A, B, h)
    Bu, Bq, Bv = Bd[:, :n], Bd[:, n : 2 * n], Bd[:, 2 * n :]
    Kp, Kd = np.diag(a["proportional_gain"]), np.diag(a["derivative_gain"])
    solve = np.linalg.inv(M + h * np.diag(D))
    # Rows v+ and q+ as functions of z = [servo (2n); q; v].
    v_next = np.hstack([h * solve @ C, h * solve @ G, solve @ M])
    q_next = np.hstack([np.zeros((n, 2 * n)), np.eye(n), np.zeros((n, n))]) + h * v_next
    plant = np.vstack([q_next, v_next])
    feed = np.hstack([-Bu @ Kp + Bq, -Bu @ Kd + Bv])  # the servo's input from [q; v]
    T = np.zeros((4 * n, 4 * n))
    T[2 * n :] = plant
    if plant_first:
        T[: 2 * n] = np.hstack([Ad, np.zeros((2 * n, 2 * n))]) + feed @ plant
    else:
        T[: 2 * n, : 2 * n] = Ad
        T[: 2 * n, 2 * n :] = feed
    return T


def coupled_loop_poles(
    params: HydraulicServoParams, inertia, time_step: float, *, plant_first: bool = False
) -> np.ndarray:
    """Continuous-equivalent poles log(z)/h (1/s) of the sampled servo + inertia
    loop, per joint: array (n, 4), sorted by imaginary part.  See
    `coupled_loop_matrix`; a negative real part everywhere means the explicit
    coupling is stable at ``time_step`` (s)."""
    J = np.broadcast_to(np.asarray(inertia, dtype=float), (params.num_joints,))
    out = []
    for i in range(params.num_joints):
        z = np.linalg.eigvals(
            coupled_loop_matrix(params, i, J[i], time_step, plant_first=plant_first)
        )
        s = np.log(z.astype(complex)) / time_step
        out.append(s[np.argsort(s.imag)])
    return np.array(out)


class HydraulicServo(Diagram):
    """Per-joint hydraulic PD position servos (valve, spool, oil column).

    .. pydrake_system::

        name: HydraulicServo
        input_ports:
        - desired_state
        - measured_state
        - feedforward_torque (only if with_feedforward)
        output_ports:
        - torque

    Ports (n = number of joints):

    - ``desired_state`` (2n): desired joint angles (rad) then rates (rad/s).
    - ``measured_state`` (2n): the plant's joint angles (rad) then rates (rad/s),
      e.g. ``MultibodyPlant.get_state_output_port(model)``.
    - ``feedforward_torque`` (n, N m): optional, e.g. gravity torque at the
      desired configuration; added as the valve command that holds that
      torque in steady state.
    - ``torque`` (n, N m): Dm P, to the plant's actuation input.  It depends
      only on the discrete state (no direct feedthrough), so the loop with a
      discrete plant is explicit: the torque of step k uses the pressure of
      step k.

    The state is [x_v (n); P (n, Pa)], discrete, updated every
    ``time_step`` seconds (the plant's step, s) with the exact
    zero-order-hold discretisation.
    """

    def __init__(
        self, *, params: HydraulicServoParams, time_step: float, with_feedforward: bool = False
    ):
        super().__init__()
        if not time_step > 0:
            raise ValueError(f"HydraulicServo needs the plant step, time_step > 0, got {time_step}")
        self._params = params
        n = params.num_joints
        self._n = n
        a = params.arrays()
        self._a = a
        A, B, C = continuous_servo_matrices(params)
        Ad, Bd = discretize_zoh(A, B, time_step)
        # Input of the discrete part: [u_sat (n); measured_state (2n)].
        builder = DiagramBuilder()
        sizes = [2 * n, 2 * n] + ([n] if with_feedforward else [])
        cmd_mux = builder.AddNamedSystem("command_mux", Multiplexer(sizes))
        pd = builder.AddNamedSystem(
            "pd_law", MatrixGain(pd_gain_matrix(params, with_feedforward=with_feedforward))
        )
        lim = a["spool_limit"]
        sat = builder.AddNamedSystem("spool_limit", Saturation(-lim, lim))
        lin_mux = builder.AddNamedSystem("valve_mux", Multiplexer([n, 2 * n]))
        lin = builder.AddNamedSystem(
            "spool_and_oil", LinearSystem(Ad, Bd, C, np.zeros((n, 3 * n)), time_step)
        )
        builder.Connect(cmd_mux.get_output_port(), pd.get_input_port())
        builder.Connect(pd.get_output_port(), sat.get_input_port())
        builder.Connect(sat.get_output_port(), lin_mux.get_input_port(0))
        builder.Connect(lin_mux.get_output_port(), lin.get_input_port())
        builder.ExportInput(cmd_mux.get_input_port(0), "desired_state")
        builder.ExportInput(cmd_mux.get_input_port(1), "measured_state")
        builder.ConnectInput("measured_state", lin_mux.get_input_port(1))
        if with_feedforward:
            builder.ExportInput(cmd_mux.get_input_port(2), "feedforward_torque")
        builder.ExportOutput(lin.get_output_port(), "torque")
        builder.BuildInto(self)
        self._lin = lin
        self.desired_state_input = self.GetInputPort("desired_state")
        self.measured_state_input = self.GetInputPort("measured_state")
        self.feedforward_torque_input = (
            self.GetInputPort("feedforward_torque") if with_feedforward else None
        )
        self.torque_output = self.GetOutputPort("torque")

    @property
    def params(self) -> HydraulicServoParams:
        """The parameters this servo was built with."""
        return self._params

    def set_holding_torque(self, context, torque) -> None:
        """Puts the servo in the steady state that delivers ``torque`` (n, N m)
        with the joint at rest: P = torque/Dm, x_v = (Kc+Ctl) P / Kq.

        ``context`` is the root context of the diagram that holds this servo
        (or the servo's own context when it is the root).  Use it with a
        gravity feed-forward equal to the same torque to start a simulation
        without a transient.  Call it after ``SetRandomContext``, which resets
        every discrete state to its default (zero pressure).
        """
        a = self._a
        tau = np.asarray(torque, dtype=float).reshape(self._n)
        P = tau / a["displacement"]
        xv = (a["flow_pressure_coefficient"] + a["leakage_coefficient"]) * P / a["flow_gain"]
        sub = self._lin.GetMyMutableContextFromRoot(context)
        sub.SetDiscreteState(np.concatenate([xv, P]))

    def get_spool_position(self, context) -> np.ndarray:
        """Spool positions x_v (n, fraction of full stroke), from the root context."""
        sub = self._lin.GetMyContextFromRoot(context)
        return np.array(sub.get_discrete_state_vector().value())[: self._n]
