"""Signal conditioning and A/D conversion of the triad's channels.

Per channel: an analog low-pass filter (first order, an assumption: the paper
gives only the bandwidth, 250 Hz on the acceleration channels and 1 Hz on the
temperature channel, Section 3.1), then sampling at a fixed rate (500 Hz in
the paper, Section 3.1), saturation at the converter's range and rounding to
an integer code, scaled back to the channel's physical unit.

The filter sees the upstream signals as they exist in the simulation: one
value per plant step.  It is therefore a discrete filter at that step,
``filter_period`` (1 ms by default), obtained from the analog one by the
bilinear transform with pre-warping at the corner, so that the discrete
filter's gain is exactly 1 at DC and -3 dB at the configured corner.

`filtered_record` and `quantize` are the same filter and converter for a
whole record of inputs at once, after a simulation.

Implementation note (speed): the filter is a Drake ``LinearSystem`` (C++)
updated every plant step; the converter is a ``SymbolicVectorSystem`` (C++,
``floor``/``min``/``max``) updated at the sampling rate; both cost a fraction
of a Python ``LeafSystem`` discrete update.
"""

import dataclasses as dc
import math

import numpy as np
import pydrake.symbolic as sym
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    AffineSystem,
    LinearSystem,
    SymbolicVectorSystem,
    ZeroOrderHold,
)
from scipy.signal import lfilter

from triadcal.systems.discrete_time import steps_per_period


@dc.dataclass
class ADChannelParams:
    """One conditioned and converted channel."""

    # Free-text channel name.
    name: str = "channel"
    # Analog low-pass corner (-3 dB), Hz.
    cutoff_hz: float = 250.0
    # Converter input range (physical units of the channel, e.g. m/s^2 or degC).
    range_min: float = -50.0
    range_max: float = 50.0
    # Converter resolution (bits); codes 0 .. 2^bits - 1.
    bits: int = 16


@dc.dataclass
class ADSamplerParams:
    """The converter: its channels and rates."""

    channels: list[ADChannelParams] = dc.field(default_factory=list)
    # Sampling period of the converter (s); paper Section 3.1: 500 Hz.
    sample_period: float = 0.002
    # Step of the discrete model of the analog filter (s): the plant step.
    filter_period: float = 0.001


def triad_ad_params(
    *,
    accel_range: float = 50.0,
    accel_bits: int = 16,
    temperature_range=(-20.0, 80.0),
    temperature_bits: int = 16,
    sample_period: float = 0.002,
    filter_period: float = 0.001,
    accel_cutoff_hz: float = 250.0,
    temperature_cutoff_hz: float = 1.0,
) -> ADSamplerParams:
    """Channels ax, ay, az (m/s^2) and temperature (degC) of the reference rig.

    Corners and rate from the paper (Section 3.1: 250 Hz, 1 Hz, 500 Hz).
    Ranges and bits are assumptions (the DT5741 module's programmable gain
    sets the range): +-50 m/s^2 covers gravity plus the dynamic tests'
    centripetal terms; 16 bits gives an acceleration step of 1.5 mm/s^2.
    """
    acc = [
        ADChannelParams(
            name=nm,
            cutoff_hz=accel_cutoff_hz,
            range_min=-accel_range,
            range_max=accel_range,
            bits=accel_bits,
        )
        for nm in ("ax", "ay", "az")
    ]
    tmp = ADChannelParams(
        name="temperature",
        cutoff_hz=temperature_cutoff_hz,
        range_min=float(temperature_range[0]),
        range_max=float(temperature_range[1]),
        bits=temperature_bits,
    )
    return ADSamplerParams(
        channels=acc + [tmp], sample_period=sample_period, filter_period=filter_period
    )


def lowpass_discrete(cutoff_hz, period):
    """First-order low-pass, bilinear transform pre-warped at the corner.

    Returns per-channel arrays (a, b, c, d) of the realisation
    x+ = a x + b u, y = c x + d u, with DC gain 1 and gain 1/sqrt(2) at
    ``cutoff_hz`` (Hz) for a signal sampled every ``period`` (s).
    """
    fc = np.asarray(cutoff_hz, dtype=float)
    if np.any(fc <= 0) or np.any(fc >= 0.5 / period):
        raise ValueError(f"cutoff {fc} Hz must lie in (0, {0.5 / period}) Hz")
    # Pre-warped analog corner, then H(z) = k (1 + z^-1) / (1 - p z^-1).
    wa = (2.0 / period) * np.tan(math.pi * fc * period)
    K = wa * period / 2.0
    p = (1 - K) / (1 + K)
    k = K / (1 + K)
    # Realisation: y = k u + x, x+ = p x + k(1 + p) u  (direct form).
    return p, k * (1 + p), np.ones_like(p), k


def filtered_record(params: ADSamplerParams, analog, steady) -> np.ndarray:
    """The analog filter's output (N, m, channel units) for a whole record of
    inputs at once: ``analog`` (N, m) at N consecutive filter steps, the
    filter started as if ``steady`` (m) had been applied forever. Row n is
    the ``filtered`` output of `ADSampler` while its input is row n, with
    the same arithmetic (x+ = a x + b u, y = c x + d u)."""
    u = np.asarray(analog, dtype=float)
    a, b, c, d = lowpass_discrete(
        np.array([ch.cutoff_hz for ch in params.channels]), params.filter_period
    )
    x0 = b * np.asarray(steady, dtype=float) / (1 - a)
    y = np.empty_like(u)
    for i in range(u.shape[1]):
        # Direct form II transposed of b z^-1 / (1 - a z^-1): state x_n, x_0 given.
        x, _ = lfilter([0.0, b[i]], [1.0, -a[i]], u[:, i], zi=[x0[i]])
        y[:, i] = c[i] * x + d[i] * u[:, i]
    return y


def sample_ratio(params: ADSamplerParams) -> int:
    """Filter steps per converter sample (sample_period / filter_period)."""
    return steps_per_period(params.sample_period, params.filter_period, "sample_period")


def quantize(params: ADSamplerParams, held):
    """(codes, values) of held samples (N, m) in channel units, the
    converter's arithmetic: code = min(max(floor(0.5 + (v - min) / lsb), 0),
    2^bits - 1), value = min + code lsb (channel units), lsb = (max - min) /
    2^bits."""
    lo = np.array([c.range_min for c in params.channels], dtype=float)
    hi = np.array([c.range_max for c in params.channels], dtype=float)
    bits = np.array([c.bits for c in params.channels], dtype=float)
    lsb = (hi - lo) / 2.0**bits
    scale = 1.0 / lsb
    codes = np.minimum(
        np.maximum(np.floor((np.asarray(held) - lo) * scale + 0.5), 0.0), 2.0**bits - 1
    )
    return codes, codes * lsb + lo


class ADSampler(Diagram):
    """Analog low-pass, sample and hold, saturating rounding converter.

    .. pydrake_system::

        name: ADSampler
        input_ports:
        - analog
        output_ports:
        - codes
        - sampled
        - filtered
        - held

    m = number of channels.

    - ``analog`` (m): the conditioned signals in channel units (m/s^2, degC).
    - ``filtered`` (m): the analog filter's output (channel units), updated
      every ``filter_period``.
    - ``codes`` (m): converter codes, integer-valued float64 in
      [0, 2^bits - 1], sampled every ``sample_period`` at t = k sample_period
      from the filter's output and held (zero-order hold).
    - ``sampled`` (m): min + code * lsb, channel units.
    - ``held`` (m): the sampled and held filter output before rounding
      (channel units); `quantize` turns a log of it into exactly the
      ``codes`` and ``sampled`` values, so a rig may log this port and round
      afterwards instead of evaluating the converter at every sample.
    """

    def __init__(self, *, params: ADSamplerParams):
        super().__init__()
        ch = params.channels
        m = len(ch)
        if m == 0:
            raise ValueError("ADSamplerParams needs at least one channel")
        sample_ratio(params)
        self._params = params
        fc = np.array([c.cutoff_hz for c in ch])
        lo = np.array([c.range_min for c in ch], dtype=float)
        hi = np.array([c.range_max for c in ch], dtype=float)
        nb = np.array([c.bits for c in ch], dtype=float)
        if np.any(hi <= lo):
            raise ValueError("each channel needs range_max > range_min")
        lsb = (hi - lo) / 2.0**nb
        self._lsb, self._lo = lsb, lo
        a, b, c, d = lowpass_discrete(fc, params.filter_period)
        builder = DiagramBuilder()
        filt = builder.AddNamedSystem(
            "analog_filter",
            LinearSystem(np.diag(a), np.diag(b), np.diag(c), np.diag(d), params.filter_period),
        )
        y = sym.MakeVectorVariable(m, "y")
        codes = [
            sym.min(
                sym.max(sym.floor((y[i] - lo[i]) * (1.0 / lsb[i]) + 0.5), 0.0), 2.0 ** nb[i] - 1
            )
            for i in range(m)
        ]
        # Sample and hold in C++ (ZeroOrderHold), then round and saturate in a
        # stateless SymbolicVectorSystem (of m inputs: its cost grows with
        # them). Stateless SymbolicVectorSystems refuse CalcTimeDerivatives,
        # so the diagram must have no continuous state (a discrete plant).
        hold = builder.AddNamedSystem("sample_and_hold", ZeroOrderHold(params.sample_period, m))
        conv = builder.AddNamedSystem("converter", SymbolicVectorSystem(input=y, output=codes))
        builder.Connect(filt.get_output_port(), hold.get_input_port())
        scale = builder.AddNamedSystem(
            "code_to_units",
            AffineSystem(
                np.zeros((0, 0)), np.zeros((0, m)), np.zeros(0), np.zeros((m, 0)), np.diag(lsb), lo
            ),
        )
        builder.Connect(hold.get_output_port(), conv.get_input_port())
        builder.Connect(conv.get_output_port(), scale.get_input_port())
        builder.ExportInput(filt.get_input_port(), "analog")
        builder.ExportOutput(conv.get_output_port(), "codes")
        builder.ExportOutput(scale.get_output_port(), "sampled")
        builder.ExportOutput(filt.get_output_port(), "filtered")
        builder.ExportOutput(hold.get_output_port(), "held")
        builder.BuildInto(self)
        self._filter = filt
        self._hold = hold
        self.analog_input = self.GetInputPort("analog")
        self.codes_output = self.GetOutputPort("codes")
        self.sampled_output = self.GetOutputPort("sampled")
        self.filtered_output = self.GetOutputPort("filtered")
        self.held_output = self.GetOutputPort("held")

    @property
    def params(self) -> ADSamplerParams:
        """The parameters this converter was built with."""
        return self._params

    @property
    def lsb(self) -> np.ndarray:
        """Code step per channel (channel units)."""
        return self._lsb.copy()

    def quantize(self, held):
        """(codes, values) of held samples (N, m) in channel units: the
        ``codes`` and ``sampled`` outputs for those inputs, bit for bit (the
        converter's own arithmetic: min(max(floor(0.5 + (v - min) / lsb), 0),
        2^bits - 1), then min + code * lsb)."""
        return quantize(self._params, held)

    def set_steady_input(self, context, values) -> None:
        """Starts filter and converter as if ``values`` (m, channel units) had
        been applied forever (root ``context``); avoids the start-up transient
        (e.g. 1 Hz temperature filter starting from 0 degC)."""
        v = np.asarray(values, dtype=float)
        a, b, c, d = lowpass_discrete(
            np.array([ch.cutoff_hz for ch in self._params.channels]), self._params.filter_period
        )
        x = b * v / (1 - a)
        self._filter.GetMyMutableContextFromRoot(context).SetDiscreteState(x)
        self._hold.GetMyMutableContextFromRoot(context).SetDiscreteState(v)
