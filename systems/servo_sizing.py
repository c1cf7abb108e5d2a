"""Sizing of the per-joint hydraulic position servo (the model, its
parameters and their units: `triadcal.systems.hydraulic_servo_params`).

No data sheet of the real arm's servos was available: every number here is an
assumption, chosen so that the closed loop has the behaviour the reference
paper reports (a position loop of a few Hz, an oil-column oscillation of tens
of Hz that has died out within the 3 s the paper waited after each 1 degree
step).  `servo_params_for_inertia` sizes one joint from the inertia it drives
by exact pole placement of the linearised closed loop (joint inertia J, no
gravity stiffness, no coupling between joints):

    closed-loop characteristic polynomial
        (s + p)(s + q)(s^2 + 2 sigma s + Omega^2)
    p      = 2 pi bandwidth_hz          dominant real pole (position bandwidth)
    Omega  = 2 pi hydraulic_frequency_hz  closed-loop oil-column mode
    sigma  = decay_rate_per_s           its decay rate (1/s)
    q      = 1 / tau_v                  spool pole, left where it is

Every parameter is returned in a commented dataclass, loadable with
``pydrake.common.yaml.yaml_load_typed``.
"""

import dataclasses as dc
import math

import numpy as np
from scipy.optimize import brentq

from triadcal.systems.hydraulic_servo import coupled_loop_poles
from triadcal.systems.hydraulic_servo_params import HydraulicServoParams

# Defaults of the sizing rule; all are assumptions (see module docstring).
DEFAULT_BANDWIDTH_HZ = 6.0  # position loop, "roughly 5-10 Hz"
DEFAULT_HYDRAULIC_FREQUENCY_HZ = 25.0  # oil-column mode, "tens of Hz"
DEFAULT_DECAY_RATE_PER_S = 12.0  # closed-loop damping ratio ~0.08 at 25 Hz
DEFAULT_SPOOL_BANDWIDTH_HZ = 100.0  # servo valve
DEFAULT_NO_LOAD_SPEED = 6.0  # rad/s at full stroke; the paper's cosine
# law (150 deg at 0.5 Hz) peaks at 4.1 rad/s
DEFAULT_SUPPLY_PRESSURE = 21.0e6  # Pa (3000 psi), used only to size Dm
DEFAULT_BULK_MODULUS = 1.0e9  # Pa, effective, oil plus hoses
DEFAULT_TORQUE_PER_INERTIA = 500.0  # rad/s^2: Dm * supply pressure = J * this
DEFAULT_LEAKAGE_FRACTION = 0.3  # share of Kc + Ctl that is actuator leakage


@dc.dataclass(frozen=True)
class ServoSizing:
    """Targets and hardware constants of `servo_params_for_inertia`; every
    default is an assumption (module docstring).  Scalars apply to every
    joint; entries marked (n,) may also give one value per joint.

    Attributes
    ----------
    bandwidth_hz, hydraulic_frequency_hz, decay_rate_per_s : float or (n,)
        Closed-loop targets: dominant real pole p = 2 pi bandwidth_hz (rad/s),
        oil-column mode at Omega = 2 pi hydraulic_frequency_hz with decay rate
        sigma (1/s).
    spool_bandwidth_hz : float or (n,)
        Valve corner frequency; tau_v = 1 / (2 pi f).
    no_load_speed : float or (n,)
        Joint speed at full spool stroke and no load (rad/s); sets Kq.
    supply_pressure : float
        Pa; with ``torque_capacity`` sets Dm = torque_capacity / supply_pressure.
    bulk_modulus : float
        Effective oil bulk modulus beta (Pa).
    torque_capacity : array_like (n,) or None
        N m; default J * 500 rad/s^2 (assumption).  Dm only scales the
        pressure; it does not change the closed-loop dynamics.
    leakage_fraction : float
        Split of the total flow-pressure coefficient Kce = Kc + Ctl.
    """

    bandwidth_hz: object = DEFAULT_BANDWIDTH_HZ
    hydraulic_frequency_hz: object = DEFAULT_HYDRAULIC_FREQUENCY_HZ
    decay_rate_per_s: object = DEFAULT_DECAY_RATE_PER_S
    spool_bandwidth_hz: object = DEFAULT_SPOOL_BANDWIDTH_HZ
    no_load_speed: object = DEFAULT_NO_LOAD_SPEED
    supply_pressure: float = DEFAULT_SUPPLY_PRESSURE
    bulk_modulus: float = DEFAULT_BULK_MODULUS
    torque_capacity: object = None
    leakage_fraction: float = DEFAULT_LEAKAGE_FRACTION


#: Fields of `ServoSizing` that are one number for all joints.
_SHARED_SIZING_FIELDS = ("supply_pressure", "bulk_modulus", "leakage_fraction")


def servo_params_for_inertia(
    inertia,
    sizing: ServoSizing = ServoSizing(),
    *,
    time_step=None,
    plant_first=False,
) -> HydraulicServoParams:
    """Sizes one servo per joint from the inertia it drives.

    Parameters
    ----------
    inertia : array_like, shape (n,)
        Inertia about each joint axis (kg m^2), e.g. the diagonal of the mass
        matrix at the reference configuration.
    sizing : ServoSizing
        Closed-loop targets and hardware constants (defaults: assumptions).
    time_step : float or None
        If given (s), the design is corrected for the sampled, explicit
        coupling to a discrete plant at that step: the continuous decay rate is
        raised until the sampled loop's oil-column mode decays at
        ``sizing.decay_rate_per_s`` (see
        `triadcal.systems.hydraulic_servo.coupled_loop_poles`).
    plant_first : bool
        Which coupling to correct for: True for a MultibodyPlant on SAP
        with sampled output ports (Drake's default, the rig's; nearly no
        correction needed at 1 ms),
        False for unsampled ports (one step more delay; at 1 ms and 25 Hz
        this costs ~13 1/s of decay rate and must be corrected).  Default
        False: stable either way, decaying at the target with unsampled
        ports and at about twice it (~26 1/s at the defaults) with sampled
        ones.

    Returns
    -------
    HydraulicServoParams
        With the closed loop (linearised, inertia J, ideal continuous time)
        having exactly the poles -p, -1/tau_v, -sigma +- j sqrt(Omega^2 - sigma^2);
        with ``time_step``, the sampled loop's oil-column mode decays at sigma.
    """
    J = np.atleast_1d(np.asarray(inertia, dtype=float))
    if time_step is not None:
        return _params_for_sampled_loop(J, sizing, time_step=time_step, plant_first=plant_first)
    return _params_for_continuous_loop(J, sizing)


def _params_for_continuous_loop(J, sizing: ServoSizing) -> HydraulicServoParams:
    """Exact pole placement of the linearised continuous closed loop, per
    joint of inertia J (kg m^2)."""
    if np.any(J <= 0):
        raise ValueError(f"inertias must be positive, got {J}")
    n = J.size

    def per_joint(x):
        a = np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()
        return a

    p = 2 * math.pi * per_joint(sizing.bandwidth_hz)
    Omega = 2 * math.pi * per_joint(sizing.hydraulic_frequency_hz)
    sigma = per_joint(sizing.decay_rate_per_s)
    q = 2 * math.pi * per_joint(sizing.spool_bandwidth_hz)
    if np.any(sigma >= Omega) or np.any(sigma <= 0):
        raise ValueError("need 0 < decay_rate_per_s < 2 pi hydraulic_frequency_hz")
    tau_v = 1.0 / q
    cap = (
        J * DEFAULT_TORQUE_PER_INERTIA
        if sizing.torque_capacity is None
        else per_joint(sizing.torque_capacity)
    )
    Dm = cap / sizing.supply_pressure
    Kq = per_joint(sizing.no_load_speed) * Dm  # x_max = 1

    # Match s^4 + (q + c) s^3 + (c q + w0^2) s^2 + w0^2 (1 + kd) q s + w0^2 Kv q
    # with (s + p)(s + q)(s^2 + 2 sigma s + Omega^2), where c = Kce/Ch,
    # w0^2 = Dm^2/(Ch J), kd = Kq Kd / Dm, Kv = Kq Kp / Dm.
    c = p + 2 * sigma
    w0sq = Omega**2 + 2 * sigma * p
    kd = (p / q) * Omega**2 / w0sq
    Kv = p * Omega**2 / w0sq
    Ch = Dm**2 / (J * w0sq)  # V / (4 beta)
    Kce = c * Ch
    leakage_fraction, bulk_modulus = sizing.leakage_fraction, sizing.bulk_modulus

    def fl(x):
        return [float(v) for v in np.broadcast_to(x, (n,))]

    return HydraulicServoParams(
        proportional_gain=fl(Kv * Dm / Kq),
        derivative_gain=fl(kd * Dm / Kq),
        spool_time_constant=fl(tau_v),
        spool_limit=fl(1.0),
        flow_gain=fl(Kq),
        flow_pressure_coefficient=fl((1 - leakage_fraction) * Kce),
        leakage_coefficient=fl(leakage_fraction * Kce),
        displacement=fl(Dm),
        volume=fl(4 * bulk_modulus * Ch),
        bulk_modulus=fl(bulk_modulus),
    )


def _params_for_sampled_loop(J, sizing: ServoSizing, *, time_step, plant_first):
    """Per joint, finds the continuous decay rate whose sampled loop (see
    `triadcal.systems.hydraulic_servo.coupled_loop_poles`) decays at the target."""

    n = J.size
    target = np.broadcast_to(np.asarray(sizing.decay_rate_per_s, dtype=float), (n,))
    omega = (
        2 * math.pi * np.broadcast_to(np.asarray(sizing.hydraulic_frequency_hz, dtype=float), (n,))
    )
    per = {
        f.name: np.broadcast_to(np.asarray(getattr(sizing, f.name), dtype=float), (n,))
        for f in dc.fields(sizing)
        if getattr(sizing, f.name) is not None
        and f.name not in _SHARED_SIZING_FIELDS
        and f.name != "decay_rate_per_s"
    }
    parts = []
    for i in range(n):
        one = dc.replace(sizing, **{k: float(v[i]) for k, v in per.items()})

        def make(sig, J_i=J[i], one=one):
            return servo_params_for_inertia([J_i], dc.replace(one, decay_rate_per_s=sig))

        def miss(sig, J_i=J[i], target_i=target[i]):
            s = coupled_loop_poles(make(sig), [J_i], time_step, plant_first=plant_first)[0]
            return -s[-1].real - target_i  # s[-1]: the oil mode, Im > 0

        hi = 0.95 * omega[i]
        if miss(hi) < 0:
            raise ValueError(
                f"joint {i + 1}: decay rate {target[i]} 1/s is not reachable "
                f"at time step {time_step} s; shorten the step"
            )
        lo = 1e-3 * target[i]
        sig = (
            target[i]
            if abs(miss(target[i])) < 1e-9
            else (brentq(miss, lo, hi, xtol=1e-10) if miss(lo) < 0 else lo)
        )
        parts.append(make(sig))
    return HydraulicServoParams.concatenate(parts)
