"""Parameters of the per-joint hydraulic position servo.

The model (per joint i, all quantities SI):

    u      = Kp (thd - th) + Kd (thd_dot - th_dot) + u_ff        valve command (1)
    tau_v dx_v/dt = -x_v + sat(u, -x_max, x_max)                   spool (1 = full stroke)
    (V / 4 beta) dP/dt = Kq x_v - Kc P - Dm th_dot - Ctl P         load pressure (Pa)
    torque = Dm P                                                  N m

Units: Kp [1/rad], Kd [s/rad], tau_v [s], x_max [1], Kq [m^3/s per full
stroke], Kc and Ctl [m^3/(s Pa)], Dm [m^3/rad], V [m^3], beta [Pa].

The parameters are a commented dataclass, loadable with
``pydrake.common.yaml.yaml_load_typed``; `triadcal.systems.servo_sizing`
sizes them from the inertia each joint drives.
"""

import dataclasses as dc
import math

import numpy as np


@dc.dataclass
class HydraulicServoParams:
    """Per-joint servo constants; every list has one entry per joint, in
    joint order 1..n.  Units in the module docstring."""

    # Kp: valve command per rad of position error (1/rad).
    proportional_gain: list[float] = dc.field(default_factory=list)
    # Kd: valve command per rad/s of velocity error (s/rad).
    derivative_gain: list[float] = dc.field(default_factory=list)
    # tau_v: servo-valve spool time constant (s).  Assumption: about 100 Hz
    # valve bandwidth, typical of flow-control servo valves.
    spool_time_constant: list[float] = dc.field(default_factory=list)
    # x_max: spool stroke limit (normalised, full stroke = 1).
    spool_limit: list[float] = dc.field(default_factory=list)
    # Kq: flow gain (m^3/s at full stroke).
    flow_gain: list[float] = dc.field(default_factory=list)
    # Kc: flow-pressure coefficient of the valve (m^3/(s Pa)).
    flow_pressure_coefficient: list[float] = dc.field(default_factory=list)
    # Ctl: total leakage coefficient of the actuator (m^3/(s Pa)).
    leakage_coefficient: list[float] = dc.field(default_factory=list)
    # Dm: actuator displacement (m^3/rad); torque = Dm * P.
    displacement: list[float] = dc.field(default_factory=list)
    # V: total oil volume under compression (m^3).
    volume: list[float] = dc.field(default_factory=list)
    # beta: effective bulk modulus of the oil (Pa), hoses included.
    bulk_modulus: list[float] = dc.field(default_factory=list)

    @property
    def num_joints(self) -> int:
        """Number of joints n."""
        return len(self.proportional_gain)

    def arrays(self) -> dict[str, np.ndarray]:
        """All fields as float arrays of shape (n,), after a consistency check."""
        out = {}
        n = self.num_joints
        for f in dc.fields(self):
            a = np.asarray(getattr(self, f.name), dtype=float).reshape(-1)
            if a.shape != (n,):
                raise ValueError(
                    f"HydraulicServoParams.{f.name} has {a.size} entries, expected {n}"
                )
            out[f.name] = a
        return out

    @staticmethod
    def concatenate(parts: list["HydraulicServoParams"]) -> "HydraulicServoParams":
        """Joins per-joint parameter sets into one, keeping the order."""
        kw = {f.name: [] for f in dc.fields(HydraulicServoParams)}
        for p in parts:
            for f in dc.fields(HydraulicServoParams):
                kw[f.name] += list(getattr(p, f.name))
        return HydraulicServoParams(**kw)


def oil_spring_frequency_hz(params: HydraulicServoParams, inertia) -> np.ndarray:
    """Natural frequency sqrt(K/J)/(2 pi) (Hz) of the oil spring
    K = Dm^2 4 beta / V (N m/rad) against the inertia J (kg m^2), per joint."""
    a = params.arrays()
    K = a["displacement"] ** 2 * 4 * a["bulk_modulus"] / a["volume"]
    return np.sqrt(K / np.asarray(inertia, dtype=float)) / (2 * math.pi)


def static_stiffness(params: HydraulicServoParams) -> np.ndarray:
    """Static stiffness of the closed loop against an external torque
    (N m/rad), per joint: Dm Kq Kp / (Kc + Ctl)."""
    a = params.arrays()
    return (
        a["displacement"]
        * a["flow_gain"]
        * a["proportional_gain"]
        / (a["flow_pressure_coefficient"] + a["leakage_coefficient"])
    )
