"""Triaxial accelerometer (triad) on a MultibodyPlant body, with its errors.

Geometry: three single-axis accelerometers; accelerometer k senses along e_k
of the sensor frame S at its centre of percussion p_k = d e_k (paper,
Section 2.2 and Figure 4).  The specific force f(p_k) = R_SW (a_W(p_k) - g_W)
in S at the three points comes from one of two ``KINEMATICS``, and
accelerometer k keeps its m_k component:

- ``second-difference`` (`triadcal.systems.percussion_point_kinematics`): second
  differences of the points' sampled positions, every term at one instant;
- ``drake-accelerometer``: three Drake ``sensors.Accelerometer``s fed with
  the pose held for one step, so that gravity and the tangential term
  describe the same instant as the plant's body acceleration; its
  velocity-product (centripetal) term is half a step late. Exact at rest.

Both describe the arm one plant step before the reading is sampled. The
second costs one Python update a step, the first none, so the campaign
runner uses the second only in dynamic tests.  The error model (`apply_sensor_errors`, parameters in
`triadcal.systems.triaxial_accelerometer_params`) acts on those ideal readings, before
the conditioning filter of the A/D (`triadcal.systems.ad_sampler`), as on the rig.

The same models apply to a whole recorded motion at once, after a
simulation (`sensor_readings`, `temperature_record`, `vibration_record`,
`white_noise_std`; `triadcal.diagrams.calibration_rig.sensors_after_run`), with the
noise drawn by numpy instead of the ``RandomSource`` systems below.

Implementation note (speed): the Diagram is evaluated once per 1 ms plant
step.  The error model's linear parts (misalignment, noise, vibration,
clipping) are Drake C++ primitives; its scale, bias and second-order terms
are one small ``SymbolicVectorSystem`` built by calling
`scale_bias_nonlinearity` on symbolic variables, the same function
`apply_sensor_errors` uses, so the tested numeric model and the simulated
system are the same code.  A SymbolicVectorSystem's cost grows with its
number of inputs (it fills a symbolic environment each call), so it gets
only the 4 it needs; a Python LeafSystem output calling the same function
would cost more than the whole symbolic chain.  Noise comes
from Drake ``RandomSource`` systems (Gaussian), seeded by
``Diagram.SetRandomContext``; the temperature is a discrete ``AffineSystem``
(drift plus Gauss-Markov term); the vibration a Drake ``Sine``.
"""

from __future__ import annotations

import math

import numpy as np
import pydrake.symbolic as sym
from pydrake.common import RandomDistribution
from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    AffineSystem,
    MatrixGain,
    Multiplexer,
    RandomSource,
    Saturation,
    Sine,
    SymbolicVectorSystem,
    ZeroOrderHold,
)
from pydrake.systems.sensors import Accelerometer
from scipy.signal import lfilter

from triadcal.systems.discrete_time import steps_per_period
from triadcal.systems.percussion_point_kinematics import PercussionPointSpecificForce
from triadcal.systems.triaxial_accelerometer_params import TriadParams

_AXES = np.eye(3)


def misaligned_axes(misalignment) -> np.ndarray:
    """Sensing directions m_k (rows, unit vectors in S) from the six tilts
    [x->y, x->z, y->z, y->x, z->x, z->y] (rad)."""
    t = np.asarray(misalignment, dtype=float).reshape(3, 2)
    M = np.zeros((3, 3))
    for k in range(3):
        v = _AXES[k] + t[k, 0] * _AXES[(k + 1) % 3] + t[k, 1] * _AXES[(k + 2) % 3]
        M[k] = v / np.linalg.norm(v)
    return M


def sensor_frame_rotation(params: TriadParams) -> np.ndarray:
    """Rotation U (3, 3) from the triad's case frame to S, the orthonormal
    frame nearest its sensing axes: with the gain matrix L = diag(1 + s_k) M
    (rows: scale factor times sensing direction m_k, at the reference
    temperature), the polar decomposition L = P U, P symmetric positive
    definite. A rotation of the sensing axes as a whole cannot be told from
    a rotation of the arm (gravity and the motion turn alike), so a
    calibration recovers lines in S, not in the case frame: a vector v in
    case coordinates is U v in S. Identity for an orthonormal triad."""
    gain = np.diag(1.0 + np.asarray(params.scale_factor_error, dtype=float))
    gain = gain @ misaligned_axes(params.misalignment)
    u, _, vt = np.linalg.svd(gain)
    return u @ vt


def vibration_basis(direction) -> np.ndarray:
    """Columns [tangential, normal_1, normal_2]: a right-handed orthonormal
    basis of S whose first column is ``direction`` (normalised)."""
    t = np.asarray(direction, dtype=float)
    t = t / np.linalg.norm(t)
    least = _AXES[int(np.argmin(np.abs(t)))]
    n1 = np.cross(t, least)
    n1 /= np.linalg.norm(n1)
    n2 = np.cross(t, n1)
    return np.column_stack([t, n1, n2])


def misalignment_matrix(params: TriadParams) -> np.ndarray:
    """The (3, 9) matrix that maps the stacked ideal specific forces
    [f(p_x); f(p_y); f(p_z)] (m/s^2 in S) to the three sensed components
    m_k . f(p_k) along the (misaligned) sensing directions."""
    M = misaligned_axes(params.misalignment)
    G = np.zeros((3, 9))
    for k in range(3):
        G[k, 3 * k : 3 * k + 3] = M[k]
    return G


def cross_axis_matrix() -> np.ndarray:
    """The (6, 9) matrix that maps the stacked specific forces [f(p_x);
    f(p_y); f(p_z)] (m/s^2 in S) to the cross-axis components c_kj =
    e_(k+j) . f(p_k), ordered [x.y, x.z, y.z, y.x, z.x, z.y]."""
    C = np.zeros((6, 9))
    for k in range(3):
        for j in range(2):
            C[2 * k + j, 3 * k + (k + 1 + j) % 3] = 1.0
    return C


def has_cross_axis_terms(params: TriadParams) -> bool:
    """Whether any cross-axis second-order coefficient is non-zero."""
    return any(v != 0.0 for v in params.cross_axis_nonlinearity)


def scale_bias_nonlinearity(params: TriadParams, sensed, temperature, cross=None):
    """Readings before noise, vibration and clipping, from the sensed
    components a_k = m_k . f(p_k) (m/s^2): (1 + scale error(T)) a_k + K2 a_k^2
    + Kc_k1 a_k c_k1 + Kc_k2 a_k c_k2 + bias(T), with third-order temperature
    models. ``cross`` (6, m/s^2): the cross-axis components of
    `cross_axis_matrix`, needed when the params have cross-axis terms. Float
    or ``pydrake.symbolic`` entries."""
    kc = params.cross_axis_nonlinearity
    if cross is None and has_cross_axis_terms(params):
        raise ValueError("the triad has cross-axis terms: pass the cross-axis components")
    dT = temperature - params.reference_temperature
    sth = np.asarray(params.scale_factor_thermal, dtype=float).reshape(3, 3)
    bth = np.asarray(params.bias_thermal, dtype=float).reshape(3, 3)
    out = []
    for k in range(3):
        a = sensed[k]
        scale = 1.0 + params.scale_factor_error[k]
        bias = params.bias[k]
        dTj = 1.0
        for j in range(3):
            dTj = dTj * dT
            if sth[k, j] != 0.0:
                scale = scale + sth[k, j] * dTj
            if bth[k, j] != 0.0:
                bias = bias + bth[k, j] * dTj
        y = a if (isinstance(scale, float) and scale == 1.0) else scale * a
        if params.second_order_nonlinearity[k] != 0.0:
            y = y + params.second_order_nonlinearity[k] * a * a
        for j in range(2):
            if kc[2 * k + j] != 0.0:
                y = y + kc[2 * k + j] * a * cross[2 * k + j]
        if not (isinstance(bias, float) and bias == 0.0):
            y = y + bias
        out.append(y)
    return out


def apply_sensor_errors(
    params: TriadParams,
    specific_forces,
    temperature,
    noise=None,
    vibration=None,
    *,
    clip: bool = True,
):
    """Readings of the three accelerometers from the ideal specific forces.

    Parameters
    ----------
    params : TriadParams
    specific_forces : array (3, 3) or (9,)
        Row k = f(p_k) = a(p_k) - g at accelerometer k's centre of percussion,
        in S (m/s^2).  Float or ``pydrake.symbolic`` entries.
    temperature : float or Expression
        Triad temperature (degC).
    noise, vibration : array (3,) or None
        Additive terms of each reading (m/s^2).
    clip : bool
        Clip to +-params.output_range.

    Returns
    -------
    array (3,)
        y_k (m/s^2), the model in `triadcal.systems.triaxial_accelerometer_params`:
        clip(scale_bias_nonlinearity(misalignment_matrix f, T,
        cross_axis_matrix f) + noise + vibration). With `ideal` parameters y_k = f(p_k)[k] exactly.
    """
    params.check()
    f = np.asarray(specific_forces).reshape(9)
    G = misalignment_matrix(params)
    sensed = [
        f[3 * k + k]
        if np.array_equal(G[k], np.eye(9)[3 * k + k])
        else sum(G[k, j] * f[j] for j in range(9) if G[k, j] != 0.0)
        for k in range(3)
    ]
    cross = [sum(c * f[j] for j, c in enumerate(row) if c != 0.0) for row in cross_axis_matrix()]
    out = []
    for k, y in enumerate(scale_bias_nonlinearity(params, sensed, temperature, cross)):
        if noise is not None:
            y = y + noise[k]
        if vibration is not None:
            y = y + vibration[k]
        if clip:
            r = params.output_range
            if isinstance(y, (float, np.floating, int)):
                y = float(min(max(y, -r), r))
            else:
                y = sym.min(sym.max(y, -r), r)
        out.append(y)
    return np.array(out)


def sensor_readings(params: TriadParams, specific_forces, temperature, noise=None, vibration=None):
    """`apply_sensor_errors` for a whole record of numeric readings at once.

    Parameters
    ----------
    params : TriadParams
    specific_forces : array (N, 9)
        Row t: [f(p_x); f(p_y); f(p_z)] (m/s^2, each in S).
    temperature : array (N,)
        Triad temperature (degC).
    noise, vibration : array (N, 3) or None
        Additive terms of each reading (m/s^2).

    Returns
    -------
    array (N, 3)
        The clipped readings y_k (m/s^2), row t equal to `apply_sensor_errors`
        of row t (to rounding).
    """
    params.check()
    f = np.asarray(specific_forces, dtype=float)
    if f.ndim != 2 or f.shape[1] != 9:
        raise ValueError("specific_forces must be (N, 9)")
    sensed = (f @ misalignment_matrix(params).T).T
    cross = (f @ cross_axis_matrix().T).T
    t = np.asarray(temperature, dtype=float)
    y = np.column_stack(
        [np.broadcast_to(v, t.shape) for v in scale_bias_nonlinearity(params, sensed, t, cross)]
    )
    if noise is not None:
        y = y + noise
    if vibration is not None:
        y = y + vibration
    r = params.output_range
    return np.clip(y, -r, r)


def white_noise_std(params: TriadParams, time_step: float) -> np.ndarray:
    """Per-sample std (3, m/s^2) of the readings' white noise at the plant
    step ``time_step`` (s): noise density (m/s^2/sqrt(Hz)) times
    sqrt(1 / (2 time_step)), the noise of a bandwidth of half the step's
    rate."""
    return np.asarray(params.noise_density, dtype=float) * math.sqrt(0.5 / time_step)


def vibration_record(params: TriadParams, times) -> np.ndarray:
    """The vibration term (N, 3, m/s^2 in S) at ``times`` (N, s): the three
    sines of ``params`` along the tangential basis (`vibration_basis`)."""
    t = np.asarray(times, dtype=float)[:, None]
    amp = np.asarray(params.vibration_amplitude, dtype=float)
    w = 2 * math.pi * np.asarray(params.vibration_frequency_hz, dtype=float)
    sines = amp * np.sin(w * t + np.asarray(params.vibration_phase, dtype=float))
    return sines @ vibration_basis(params.vibration_tangential_direction).T


def temperature_record(params: TriadParams, steps, time_step: float, rng) -> np.ndarray:
    """The triad's temperature (degC) seen at plant steps ``steps`` (N,
    integers, t = step time_step s): the model of `TriaxialAccelerometer`
    (a drift plus a first-order Gauss-Markov term, updated every
    ``temperature_update_period``), its normal draws from ``rng`` (a numpy
    Generator). A step sees the updates made strictly before it, as a
    discrete Drake system's output does."""
    h_t = params.temperature_update_period
    ratio = steps_per_period(h_t, time_step, "temperature_update_period")
    steps = np.asarray(steps, dtype=np.int64)
    updates = -(-steps // ratio)  # ceil: updates at 0, h_t, ... strictly before each step
    n = int(updates.max()) + 1 if steps.size else 1
    phi = math.exp(-h_t / params.temperature_correlation_time)
    sig = params.temperature_fluctuation_std * math.sqrt(1 - phi * phi)
    w = rng.standard_normal(n)
    gm = np.zeros(n)
    if sig > 0:
        gm[1:] = lfilter([sig], [1.0, -phi], w[:-1])
    ramp = np.arange(n) * (params.temperature_drift_rate * h_t)
    return params.initial_temperature + ramp[updates] + gm[updates]


def percussion_poses(X_BS: RigidTransform, d: float) -> list[RigidTransform]:
    """X_BSk of the three percussion points: S translated by d e_k (m)."""
    return [X_BS.multiply(RigidTransform(d * _AXES[k])) for k in range(3)]


#: Ways to compute the ideal specific force (module docstring):
#: ``second-difference`` (`PercussionPointSpecificForce`: every term at one
#: instant) and ``drake-accelerometer`` (three Drake ``Accelerometer``s on
#: the pose one step old: gravity and tangential terms at one instant, the
#: velocity-product terms half a step later; exact at rest, about half the
#: cost a step).
KINEMATICS = ("second-difference", "drake-accelerometer")


def _add_second_difference_source(builder, params, body, X_BS, g, time_step):
    """Adds the ``second-difference`` kinematics and exports ``body_poses``;
    returns the stacked ideal specific forces (9, m/s^2 in S) and the system
    holding the pose history."""
    source = builder.AddNamedSystem(
        "percussion_points",
        PercussionPointSpecificForce(
            body_index=int(body.index()),
            X_BS=X_BS,
            percussion_offset=params.percussion_offset,
            gravity_vector=g,
            time_step=time_step,
        ),
    )
    builder.ExportInput(source.body_poses_input, "body_poses")
    return source.specific_force_output, source


def _add_drake_accelerometer_source(builder, params, body, X_BS, g, time_step):
    """Adds the ``drake-accelerometer`` kinematics and exports ``body_poses``,
    ``body_spatial_velocities`` and ``body_spatial_accelerations``; returns
    the stacked ideal specific forces (9, m/s^2 in S) and the pose hold."""
    # The pose one step old, as the body acceleration (v_n - v_(n-1)) / h.
    hold = builder.AddNamedSystem(
        "pose_hold",
        ZeroOrderHold(time_step, body.GetParentPlant().get_body_poses_output_port().Allocate()),
    )
    builder.ExportInput(hold.get_input_port(), "body_poses")
    accs = [
        builder.AddNamedSystem(f"accelerometer_{'xyz'[k]}", Accelerometer(body, X, g))
        for k, X in enumerate(percussion_poses(X_BS, params.percussion_offset))
    ]
    mux9 = builder.AddNamedSystem("percussion_mux", Multiplexer([3, 3, 3]))
    for k, a in enumerate(accs):
        builder.Connect(hold.get_output_port(), a.get_body_poses_input_port())
        builder.Connect(a.get_measurement_output_port(), mux9.get_input_port(k))
    for name, getter in (
        ("body_spatial_velocities", "get_body_velocities_input_port"),
        ("body_spatial_accelerations", "get_body_accelerations_input_port"),
    ):
        builder.ExportInput(getattr(accs[0], getter)(), name)
        for a in accs[1:]:
            builder.ConnectInput(name, getattr(a, getter)())
    return mux9.get_output_port(), hold


def _add_temperature_model(builder, params):
    """Adds the triad's temperature (degC) and its noise source; returns the
    temperature system."""
    # Temperature: x = [ramp, gauss_markov], T = T0 + ramp + gm.
    h_t = params.temperature_update_period
    phi = math.exp(-h_t / params.temperature_correlation_time)
    sig = params.temperature_fluctuation_std * math.sqrt(1 - phi * phi)
    temp = builder.AddNamedSystem(
        "temperature_model",
        AffineSystem(
            np.diag([1.0, phi]),
            np.array([[0.0], [sig]]),
            np.array([params.temperature_drift_rate * h_t, 0.0]),
            np.array([[1.0, 1.0]]),
            np.zeros((1, 1)),
            np.array([params.initial_temperature]),
            h_t,
        ),
    )
    temp_noise = builder.AddNamedSystem(
        "temperature_noise", RandomSource(RandomDistribution.kGaussian, 1, h_t)
    )
    builder.Connect(temp_noise.get_output_port(), temp.get_input_port())
    return temp


def _add_error_model(builder, params, ideal9, temperature, time_step):
    """Adds the error model from the stacked ideal specific forces ``ideal9``
    (9, m/s^2 in S) and the ``temperature`` port (degC) to the clipped
    readings; returns the clipping system."""
    # Error model (see module docstring): the linear parts in C++
    # primitives, only scale, bias and K2 (3 sensed components and T) in a
    # SymbolicVectorSystem, whose cost grows with its number of inputs.
    sensed = builder.AddNamedSystem("misalignment", MatrixGain(misalignment_matrix(params)))
    builder.Connect(ideal9, sensed.get_input_port())
    avar = sym.MakeVectorVariable(3, "a")
    tvar = sym.Variable("T")
    # The cross-axis components are inputs only when they matter.
    cvar = sym.MakeVectorVariable(6, "c") if has_cross_axis_terms(params) else None
    y = scale_bias_nonlinearity(params, avar, tvar, cvar)
    y = [e if isinstance(e, sym.Expression) else sym.Expression(e) for e in y]
    inputs = [avar] + ([cvar] if cvar is not None else []) + [[tvar]]
    # Stateless, so the diagram must have no continuous state (a discrete
    # plant): stateless SymbolicVectorSystems refuse CalcTimeDerivatives.
    errors = builder.AddNamedSystem(
        "scale_bias_nonlinearity",
        SymbolicVectorSystem(input=np.concatenate(inputs), output=y),
    )
    emux = builder.AddNamedSystem("error_mux", Multiplexer([len(v) for v in inputs]))
    builder.Connect(sensed.get_output_port(), emux.get_input_port(0))
    if cvar is not None:
        cross = builder.AddNamedSystem("cross_axis", MatrixGain(cross_axis_matrix()))
        builder.Connect(ideal9, cross.get_input_port())
        builder.Connect(cross.get_output_port(), emux.get_input_port(1))
    builder.Connect(temperature, emux.get_input_port(len(inputs) - 1))
    builder.Connect(emux.get_output_port(), errors.get_input_port())
    terms = [errors.get_output_port()] + _add_noise_and_vibration(builder, params, time_step)
    total = builder.AddNamedSystem("add_noise_vibration", Adder(len(terms), 3))
    for k, port in enumerate(terms):
        builder.Connect(port, total.get_input_port(k))
    r = params.output_range
    clip = builder.AddNamedSystem("output_range", Saturation(-r * np.ones(3), r * np.ones(3)))
    builder.Connect(total.get_output_port(), clip.get_input_port())
    return clip


def _add_noise_and_vibration(builder, params, time_step):
    """Adds the additive white noise and vibration of the readings; returns
    their output ports (3, m/s^2 in S), none for a term that is off."""
    # Additive white noise (density -> per-sample std at time_step) and
    # vibration (amplitudes along the tangential basis), then clipping.
    # A term that is off adds no systems (each one costs a little at
    # every step, even when it outputs zeros).
    terms = []
    sig_n = white_noise_std(params, time_step)
    if np.any(sig_n > 0):
        noise_src = builder.AddNamedSystem(
            "accel_noise", RandomSource(RandomDistribution.kGaussian, 3, time_step)
        )
        noise_gain = builder.AddNamedSystem("noise_std", MatrixGain(np.diag(sig_n)))
        builder.Connect(noise_src.get_output_port(), noise_gain.get_input_port())
        terms.append(noise_gain.get_output_port())
    amp = np.asarray(params.vibration_amplitude, dtype=float)
    if np.any(amp != 0):
        sine = builder.AddNamedSystem(
            "vibration",
            Sine(
                amp,
                2 * math.pi * np.asarray(params.vibration_frequency_hz, dtype=float),
                np.asarray(params.vibration_phase, dtype=float),
            ),
        )
        vib_gain = builder.AddNamedSystem(
            "vibration_axes", MatrixGain(vibration_basis(params.vibration_tangential_direction))
        )
        builder.Connect(sine.get_output_port(0), vib_gain.get_input_port())
        terms.append(vib_gain.get_output_port())
    return terms


class TriaxialAccelerometer(Diagram):
    """Three single-axis accelerometers at their centres of percussion, with
    scale, bias, nonlinearity, misalignment, thermal, noise and vibration errors.

    .. pydrake_system::

        name: TriaxialAccelerometer
        input_ports:
        - body_poses
        output_ports:
        - specific_force
        - ideal_specific_force
        - temperature

    - ``body_poses``: the plant's output of that name (use
      `add_triaxial_accelerometer` to connect it).
    - ``specific_force`` (3, m/s^2): readings y_k of the accelerometers along
      their (misaligned) axes, components in S, with every error of
      ``params``; the analog signal before conditioning and A/D.
    - ``ideal_specific_force`` (3, m/s^2): e_k . (a(p_k) - g), no error.
    - ``temperature`` (1, degC): the triad's internal temperature sensor.

    The readings describe the instant ``latency_steps`` plant steps before
    the update of the discrete system that samples them
    (`PercussionPointSpecificForce`). Call :meth:`set_at_rest` before a
    simulation that starts at rest. At rest the ideal readings are
    R_WS^T (-g_W), i.e. (0, 0, +9.81) with S level and gravity along
    world -z.
    """

    #: See `PercussionPointSpecificForce.latency_steps`.
    latency_steps = PercussionPointSpecificForce.latency_steps

    def __init__(
        self,
        *,
        params: TriadParams,
        body,
        X_BS: RigidTransform,
        gravity_vector,
        time_step: float,
        kinematics: str = "second-difference",
    ):
        """
        Parameters
        ----------
        params : TriadParams
        body : RigidBody
            The plant body B the triad is fixed to.
        X_BS : RigidTransform
            Pose of the sensor frame S in B (m).
        gravity_vector : (3,)
            g_W (m/s^2), e.g. ``plant.gravity_field().gravity_vector()``.
        time_step : float
            The plant step (s): the interval of the position differences
            and of the white noise samples.
        kinematics : str
            One of ``KINEMATICS``: how the ideal specific force is computed.
            ``drake-accelerometer`` adds the input ports
            ``body_spatial_velocities`` and ``body_spatial_accelerations``.
        """
        super().__init__()
        params.check()
        self._params = params
        g = np.asarray(gravity_vector, dtype=float)
        builder = DiagramBuilder()
        if kinematics not in KINEMATICS:
            raise ValueError(f"kinematics {kinematics!r} is not one of {', '.join(KINEMATICS)}")
        self._kinematics = kinematics
        if kinematics == "second-difference":
            ideal9, self._source = _add_second_difference_source(
                builder, params, body, X_BS, g, time_step
            )
        else:
            ideal9, self._source = _add_drake_accelerometer_source(
                builder, params, body, X_BS, g, time_step
            )
        select = np.zeros((3, 9))
        for k in range(3):
            select[k, 4 * k] = 1.0  # component k of f(p_k)
        ideal_out = builder.AddNamedSystem("ideal_readings", MatrixGain(select))
        builder.Connect(ideal9, ideal_out.get_input_port())
        temp = _add_temperature_model(builder, params)
        clip = _add_error_model(builder, params, ideal9, temp.get_output_port(), time_step)
        builder.ExportOutput(clip.get_output_port(), "specific_force")
        builder.ExportOutput(ideal_out.get_output_port(), "ideal_specific_force")
        builder.ExportOutput(temp.get_output_port(), "temperature")
        builder.BuildInto(self)
        self.body_poses_input = self.GetInputPort("body_poses")
        self.body_spatial_velocities_input = (
            self.GetInputPort("body_spatial_velocities")
            if self.HasInputPort("body_spatial_velocities")
            else None
        )
        self.body_spatial_accelerations_input = (
            self.GetInputPort("body_spatial_accelerations")
            if self.HasInputPort("body_spatial_accelerations")
            else None
        )
        self.specific_force_output = self.GetOutputPort("specific_force")
        self.ideal_specific_force_output = self.GetOutputPort("ideal_specific_force")
        self.temperature_output = self.GetOutputPort("temperature")

    def set_at_rest(self, root_context) -> None:
        """Start the pose history at rest at the pose on the ``body_poses``
        input (``root_context``: the whole diagram's)."""
        context = self._source.GetMyMutableContextFromRoot(root_context)
        if self._kinematics == "second-difference":
            self._source.set_at_rest_from_input(context)
        else:
            context.SetAbstractState(0, self._source.get_input_port().Eval(context))

    @property
    def params(self) -> TriadParams:
        """The parameters this triad was built with."""
        return self._params


def add_triaxial_accelerometer(
    builder: DiagramBuilder,
    plant,
    body,
    X_BS,
    *,
    params: TriadParams,
    time_step=None,
    name: str = "triad",
    kinematics: str = "second-difference",
) -> TriaxialAccelerometer:
    """Adds a `TriaxialAccelerometer` on ``body`` (pose X_BS of S in B, m) of
    the finalised ``plant`` to ``builder`` and connects the plant's body
    outputs it needs.  ``time_step`` defaults to the plant's step (s);
    ``kinematics`` is one of ``KINEMATICS``.  Gravity from the plant."""
    dt = plant.time_step() if time_step is None else time_step
    if dt <= 0:
        raise ValueError("need a discrete plant or an explicit time_step")
    triad = builder.AddNamedSystem(
        name,
        TriaxialAccelerometer(
            params=params,
            body=body,
            X_BS=X_BS,
            gravity_vector=plant.gravity_field().gravity_vector(),
            time_step=dt,
            kinematics=kinematics,
        ),
    )
    builder.Connect(plant.get_body_poses_output_port(), triad.body_poses_input)
    if triad.body_spatial_velocities_input is not None:
        builder.Connect(
            plant.get_body_spatial_velocities_output_port(), triad.body_spatial_velocities_input
        )
        builder.Connect(
            plant.get_body_spatial_accelerations_output_port(),
            triad.body_spatial_accelerations_input,
        )
    return triad
