"""Incremental joint encoders read at a fixed rate: angle -> integer counts.

The reference arm's first five joints carry encoders with interpolation boxes
of 400,000 counts per revolution, read at 1 kHz (paper, Section 3.2).  The
campaign format keeps the resolution per joint, so the wrist joints (analog
sensing on the real arm) may be given a coarser equivalent resolution.

Implementation note (speed): the sampler runs at 1 kHz, once per plant step,
so the quantizer is made of Drake C++ primitives (a ``SymbolicVectorSystem``
evaluating ``floor``, several times cheaper a call than a Python
``LeafSystem`` update) inside a small Diagram that gives its ports their
names.
"""

import dataclasses as dc
import math

import numpy as np
import pydrake.symbolic as sym
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, SymbolicVectorSystem, ZeroOrderHold

# Paper, Section 3.2: "encoders with interpolation boxes capable of a
# resolution of 400,000 counts per revolution", "encoder data read at a
# frequency of 1 kHz".
DEFAULT_COUNTS_PER_REVOLUTION = 400_000
DEFAULT_SAMPLE_PERIOD = 1e-3


@dc.dataclass
class JointSensorParams:
    """Joint sensors, one entry per joint (joint order 1..n)."""

    # Counts per revolution of each joint's sensor (counts/rev).
    counts_per_revolution: list[float] = dc.field(default_factory=list)
    # Angle (rad, plant coordinates) at which each sensor reads zero, e.g.
    # the mechanical stop it was zeroed at.
    zero_angle: list[float] = dc.field(default_factory=list)
    # Sampling period (s).
    sample_period: float = DEFAULT_SAMPLE_PERIOD

    @staticmethod
    def uniform(
        num_joints: int,
        *,
        counts_per_revolution: float = DEFAULT_COUNTS_PER_REVOLUTION,
        sample_period: float = DEFAULT_SAMPLE_PERIOD,
    ) -> "JointSensorParams":
        """n identical sensors zeroed at angle 0."""
        return JointSensorParams(
            counts_per_revolution=[float(counts_per_revolution)] * num_joints,
            zero_angle=[0.0] * num_joints,
            sample_period=float(sample_period),
        )


def angles_to_counts(angles, counts_per_revolution, zero_angle=0.0):
    """floor((theta - theta0) cpr / 2 pi) per joint: rad -> counts (float64
    array of integer values), with the arithmetic of the ``counts`` output
    of `JointSensorQuantizer` (bit for bit).  Works on arrays of any leading
    shape."""
    cpr = np.asarray(counts_per_revolution, dtype=float)
    return np.floor((np.asarray(angles, dtype=float) - zero_angle) * (cpr / (2 * math.pi)))


class JointSensorQuantizer(Diagram):
    """Samples joint angles and floors them to integer encoder counts.

    .. pydrake_system::

        name: JointSensorQuantizer
        input_ports:
        - joint_state
        output_ports:
        - counts
        - sampled_angles

    - ``joint_state`` (2n, or n if ``positions_only``): joint angles (rad) and,
      for 2n, then rates (rad/s, ignored) -- the plant's state output fits.
    - ``counts`` (n): floor(cpr_i (theta_i - zero_i) / 2 pi) as float64 values
      that are integers (counts), zero-order held: sampled at
      t_k = k * sample_period and held until the next sample (Drake event
      order: a logger publishing at exactly t_k still sees the sample of
      t_k-1).  Before the first sample it is 0, or what `set_counts` set.
    - ``sampled_angles`` (n, rad): the sampled and held angles before the
      floor; `angles_to_counts` turns a log of them into exactly the
      ``counts`` values, so a rig may log this port and floor afterwards
      instead of evaluating the floor at every sample.
    """

    def __init__(self, *, params: JointSensorParams, positions_only: bool = False):
        super().__init__()
        cpr = np.asarray(params.counts_per_revolution, dtype=float)
        zero = np.asarray(params.zero_angle, dtype=float)
        n = cpr.size
        if zero.shape != (n,):
            raise ValueError("zero_angle needs one entry per joint")
        if np.any(cpr <= 0):
            raise ValueError("counts_per_revolution must be positive")
        self._params = params
        width = n if positions_only else 2 * n
        self._n = n
        u = sym.MakeVectorVariable(n, "theta")
        counts = [sym.floor((u[i] - zero[i]) * (cpr[i] / (2 * math.pi))) for i in range(n)]
        builder = DiagramBuilder()
        # Angles only (a C++ MatrixGain drops the rates), sampled and held in
        # C++ (ZeroOrderHold), then floored to counts in a stateless
        # SymbolicVectorSystem of n inputs (its cost grows with its inputs).
        # Stateless SymbolicVectorSystems refuse CalcTimeDerivatives, so the
        # diagram must have no continuous state (a discrete plant).
        select = builder.AddNamedSystem("angles", MatrixGain(np.eye(n, width)))
        hold = builder.AddNamedSystem("encoder_sampler", ZeroOrderHold(params.sample_period, n))
        floor = builder.AddNamedSystem(
            "encoder_floor", SymbolicVectorSystem(input=u, output=counts)
        )
        builder.Connect(select.get_output_port(), hold.get_input_port())
        builder.Connect(hold.get_output_port(), floor.get_input_port())
        builder.ExportInput(select.get_input_port(), "joint_state")
        builder.ExportOutput(floor.get_output_port(), "counts")
        builder.ExportOutput(hold.get_output_port(), "sampled_angles")
        builder.BuildInto(self)
        self._sampler = hold
        self._cpr, self._zero = cpr, zero
        self.joint_state_input = self.GetInputPort("joint_state")
        self.counts_output = self.GetOutputPort("counts")
        self.sampled_angles_output = self.GetOutputPort("sampled_angles")

    @property
    def params(self) -> JointSensorParams:
        """The parameters this quantizer was built with."""
        return self._params

    def set_counts(self, context, counts) -> None:
        """Sets the held counts (n) in the root ``context``, e.g. to the
        reading at the initial configuration."""
        angles = (np.asarray(counts, dtype=float) + 0.5) * 2 * math.pi / self._cpr + self._zero
        self._sampler.GetMyMutableContextFromRoot(context).SetDiscreteState(angles)
