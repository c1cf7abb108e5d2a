"""Servo sizing checked on the coupled closed loop of the whole arm.

`triadcal.systems.servo_sizing.servo_params_for_inertia` sizes each joint's
servo from the inertia about its own axis, as if the other joints were
rigid.  Two joints whose axes line up (joints 1 and 3 of the Sarcos-like arm
at q2 = 0, 5 and 7 at q6 = 0) can also turn in opposition, against only the
small inertia of the link between them: that coupled oil-column mode has a
much higher frequency than either joint's own designed one, and a sampled
loop at a 1 ms plant step need not hold it.

`servo_params_for_arm` sizes per joint first, then checks the linearised
sampled loop of all servos and the arm together
(`triadcal.systems.hydraulic_servo.arm_loop_matrix`: the full mass matrix, gravity
stiffness, joint damping, the plant step) at every configuration it is
given.  Where the slowest mode decays more slowly than the margin, it lowers
the oil-column frequency of the joints that take part in that mode, a step
at a time, and sizes again.  `range_configurations` gives configurations
spread over the joint ranges, with the ones where joints sit at multiples of
90 degrees (where axes of a DH chain with +-90 degree twists line up).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from scipy.stats import qmc

from triadcal.systems.hydraulic_servo import arm_loop_matrix
from triadcal.systems.hydraulic_servo_params import HydraulicServoParams
from triadcal.systems.servo_sizing import ServoSizing, servo_params_for_inertia


@dc.dataclass(frozen=True)
class ArmLoopMargin:
    """How `servo_params_for_arm` checks and corrects the coupled loop.

    Attributes
    ----------
    min_decay_rate_per_s : float
        Every mode of the sampled loop must decay at least this fast (1/s):
        every eigenvalue z of the loop's transition matrix has
        |z| <= exp(-min_decay_rate_per_s h).  ASSUMPTION: 2 1/s, a time
        constant of at most 0.5 s (the slowest modes are the position loops
        where gravity softens them, well within it on the shipped arm).
    frequency_step : float
        Factor (< 1) on the oil-column frequency of the joints in the
        slowest mode, per correction.  ASSUMPTION.
    share : float
        A joint takes part in a mode when its rate share (|v_i| sqrt(M_ii),
        the largest being 1) is at least this.  ASSUMPTION.
    min_frequency_ratio : float
        The oil-column frequency is never lowered below this multiple of the
        position bandwidth; past it the sizing gives up and says so.
        ASSUMPTION: 2.
    """

    min_decay_rate_per_s: float = 2.0
    frequency_step: float = 0.9
    share: float = 0.3
    min_frequency_ratio: float = 2.0


@dc.dataclass(frozen=True)
class ArmLoop:
    """The linearised arm at one configuration: mass matrix (n, n; kg m^2),
    gravity stiffness d tau_g / dq (n, n; N m/rad), joint damping (n,;
    N m s/rad), and the configuration q (n,; rad)."""

    q: np.ndarray
    mass_matrix: np.ndarray
    gravity_stiffness: np.ndarray
    damping: np.ndarray

    def transition_matrix(self, params: HydraulicServoParams, time_step: float) -> np.ndarray:
        """The sampled loop's transition matrix with ``params`` at
        ``time_step`` (s): `triadcal.systems.hydraulic_servo.arm_loop_matrix`,
        the plant's state seen after its step (SAP), (4n, 4n)."""
        return arm_loop_matrix(
            params,
            self.mass_matrix,
            time_step,
            gravity_stiffness=self.gravity_stiffness,
            damping=self.damping,
            plant_first=True,
        )

    def slowest_mode(self, params: HydraulicServoParams, time_step: float):
        """The slowest mode of `transition_matrix`: its decay rate -log|z|/h
        (1/s; negative: the loop is unstable), its joint-rate shares
        |v_i| sqrt(M_ii), scaled to a largest of 1 (n,), and its frequency
        |arg z| / (2 pi h) (Hz)."""
        z, vectors = np.linalg.eig(self.transition_matrix(params, time_step))
        i = int(np.argmax(np.abs(z)))
        n = len(self.q)
        share = np.abs(vectors[3 * n :, i]) * np.sqrt(np.diag(self.mass_matrix))
        return (
            float(-np.log(np.abs(z[i])) / time_step),
            share / max(share.max(), 1e-300),
            float(abs(np.angle(z[i])) / (2 * np.pi * time_step)),
        )


def range_configurations(q_min, q_max, count: int = 512, seed: int = 0) -> np.ndarray:
    """Configurations (rad) spread over the joint ranges [q_min, q_max]
    (n,): ``count`` points of a scrambled Sobol sequence drawn with
    ``seed``, then the same points again with one joint each (in turn)
    moved to the nearest multiple of 90 degrees within its range.  Returns
    (2 count, n)."""
    lo = np.asarray(q_min, dtype=float)
    hi = np.asarray(q_max, dtype=float)
    n = lo.size
    Q = lo + qmc.Sobol(n, seed=seed).random(count) * (hi - lo)
    snapped = Q.copy()
    for k in range(count):
        j = k % n
        x = np.round(Q[k, j] / (np.pi / 2)) * (np.pi / 2)
        if lo[j] <= x <= hi[j]:
            snapped[k, j] = x
    return np.vstack([Q, snapped])


def gravity_stiffness(plant, context, q, step_rad: float = 1e-6) -> np.ndarray:
    """d tau_g / dq (n, n; N m/rad) of ``plant`` at q (rad), by central
    differences of ``CalcGravityGeneralizedForces`` (sets ``context``'s
    positions)."""
    q = np.asarray(q, dtype=float)
    n = q.size
    G = np.empty((n, n))
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = step_rad
        plant.SetPositions(context, q + dq)
        up = plant.CalcGravityGeneralizedForces(context)
        plant.SetPositions(context, q - dq)
        down = plant.CalcGravityGeneralizedForces(context)
        G[:, j] = (up - down) / (2 * step_rad)
    return G


def arm_loops(plant, configurations) -> list[ArmLoop]:
    """The linearised ``plant`` (a finalized MultibodyPlant whose
    positions are its revolute joints' angles) at each configuration (rad)."""
    context = plant.CreateDefaultContext()
    damping = np.array(
        [
            plant.get_joint(j).default_damping()
            for j in plant.GetJointIndices()
            if plant.get_joint(j).num_velocities() == 1
        ]
    )
    loops = []
    for q in np.atleast_2d(np.asarray(configurations, dtype=float)):
        G = gravity_stiffness(plant, context, q)
        plant.SetPositions(context, q)
        loops.append(ArmLoop(q.copy(), plant.CalcMassMatrix(context), G, damping))
    return loops


def slowest_decay(params: HydraulicServoParams, loops, time_step: float):
    """The slowest decay rate (1/s) of the sampled loop over ``loops``, the
    loop where it occurs, that mode's joint shares and its frequency (Hz)
    (`ArmLoop.slowest_mode`)."""
    worst = (np.inf, None, None, 0.0)
    for loop in loops:
        rate, share, frequency = loop.slowest_mode(params, time_step)
        if rate < worst[0]:
            worst = (rate, loop, share, frequency)
    return worst


def servo_params_for_arm(
    inertia,
    loops,
    time_step: float,
    sizing: ServoSizing = ServoSizing(),
    margin: ArmLoopMargin = ArmLoopMargin(),
) -> HydraulicServoParams:
    """Servos sized per joint for ``inertia`` (n,; kg m^2, see
    `servo_params_for_inertia`) and then corrected until the coupled
    sampled loop (plant and servo step ``time_step``, s) decays at least at
    ``margin.min_decay_rate_per_s`` at every one of ``loops`` (`arm_loops`).

    Raises ValueError naming the configuration, the frequency and the
    joints of the mode when that needs an oil-column frequency below the
    margin's floor (the plant step is then too long for this arm), when the
    slowest mode is slower than that floor (a position loop too soft against
    gravity there, which a softer oil column cannot help), or when the loop
    is not finite.
    """
    J = np.atleast_1d(np.asarray(inertia, dtype=float))
    n = J.size
    freq = np.broadcast_to(np.asarray(sizing.hydraulic_frequency_hz, dtype=float), (n,)).copy()
    floor = margin.min_frequency_ratio * np.broadcast_to(
        np.asarray(sizing.bandwidth_hz, dtype=float), (n,)
    )
    while True:
        params = servo_params_for_inertia(
            J,
            dc.replace(sizing, hydraulic_frequency_hz=freq.tolist()),
            time_step=time_step,
            plant_first=True,
        )
        rate, loop, share, frequency = slowest_decay(params, loops, time_step)
        if rate >= margin.min_decay_rate_per_s:
            return params
        where = f"at q = {np.round(np.degrees(loop.q), 1).tolist()} deg" if loop else ""
        if not np.isfinite(rate) or not np.all(np.isfinite(share)):
            raise ValueError(f"the arm's servo loop is not finite {where} (check the arm's masses)")
        joints = share >= margin.share
        if frequency < floor.min():
            # A slow mode (a position loop that gravity softens): a softer
            # oil column would only slow it further.
            names = ", ".join(str(j + 1) for j in np.flatnonzero(joints))
            raise ValueError(
                f"the arm's servo loop decays at only {rate:.3g} 1/s (needs "
                f"{margin.min_decay_rate_per_s:g}) {where}, in a slow mode of joints {names} "
                f"at {frequency:.3g} Hz: the position loops are too soft against gravity there "
                "(raise the servo's bandwidth_hz)"
            )
        lowered = np.where(joints, freq * margin.frequency_step, freq)
        if np.any(lowered[joints] < floor[joints]):
            names = ", ".join(str(j + 1) for j in np.flatnonzero(joints))
            raise ValueError(
                f"the arm's servo loop decays at only {rate:.3g} 1/s (needs "
                f"{margin.min_decay_rate_per_s:g}) {where}, in a mode of joints "
                f"{names} at {frequency:.3g} Hz, even with their oil-column frequency lowered "
                f"to {margin.min_frequency_ratio:g} x the position bandwidth; a shorter "
                f"plant step than {time_step} s may hold it"
            )
        freq = lowered
