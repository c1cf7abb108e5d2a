"""A campaign in memory (format ``triadcal-campaign/1``, ``docs/formats/campaign.md``):
the robot's and the sensor's blocks of ``campaign.yaml``, its list of tests,
and each test's samples, as :mod:`triadcal.formats.campaign` reads and writes
them.

Units and frames
----------------
Times in s; specific force in m/s^2 along the axes of the sensor frame S;
joint readings in integer encoder counts from each joint's zero; joints are
numbered 1..n from the base. Truth lines are in S0, the sensor frame at the
reference configuration q_ref.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from triadcal.formats.truth import Truth


@dataclass
class RobotInfo:
    """The ``robot`` block of ``campaign.yaml``.

    Attributes
    ----------
    name : str
    joints : int
        Number of joints n.
    counts_per_revolution : ndarray, shape (n,), int64
        Encoder counts per joint revolution.
    reference_counts : ndarray, shape (n,), int64
        Joint readings at the reference configuration q_ref (counts).
    """

    name: str
    joints: int
    counts_per_revolution: np.ndarray
    reference_counts: np.ndarray

    def counts_to_angles(self, counts, joint=None):
        """Joint angle relative to q_ref, in rad.

        Parameters
        ----------
        counts : array_like, int
            Shape (..., n) readings of all joints, or (...) readings of
            ``joint`` alone.
        joint : int, optional
            1-based joint number when ``counts`` holds one joint only.
        """
        counts = np.asarray(counts, dtype=np.int64)
        if joint is None:
            delta = counts - self.reference_counts
            return 2.0 * np.pi * delta / self.counts_per_revolution
        i = joint - 1
        delta = counts - self.reference_counts[i]
        return 2.0 * np.pi * delta / float(self.counts_per_revolution[i])


@dataclass
class SensorInfo:
    """The ``sensor`` block of ``campaign.yaml``.

    Attributes
    ----------
    name : str
    percussion_offset_m : float
        Nominal distance d (m) from the axes' meeting point (origin of S) to
        each accelerometer's center of percussion, along its sensing axis.
    percussion_offset_std_m : float
        One standard deviation of d (m).
    local_gravity_m_s2 : float
        Magnitude of gravity (m/s^2) where the data was taken.
    range_m_s2 : float or None
        Full scale (m/s^2) of the triad and its A/D, when the campaign states
        it: no reading can be larger in magnitude.
    """

    name: str
    percussion_offset_m: float
    percussion_offset_std_m: float
    local_gravity_m_s2: float
    range_m_s2: float | None = None


@dataclass
class TestRecord:
    """One test: the triad's and the joint sensors' samples.

    Attributes
    ----------
    name : str
        File stem.
    joint : int
        1-based number of the joint that moves.
    kind : str
        ``"static"`` or ``"dynamic"``.
    t_accel : ndarray, shape (N,)
        Triad sample times (s), strictly increasing.
    accel : ndarray, shape (N, 3)
        Specific force (m/s^2) along the axes of S.
    temperature : ndarray, shape (N,) or None
        Triad internal temperature (deg C) when the file has that column.
    t_joints : ndarray, shape (M,)
        Joint sample times (s) on the same clock, strictly increasing.
    counts : ndarray, shape (M, n), int64
        Joint readings (counts) of all joints.
    gaps : list of triadcal.formats.campaign_checks.Gap
        Stretches without samples found in either file (empty for data
        written here).
    accel_clock, joints_clock : StreamClock or None
        Each stream's sample clock recovered from its stamps
        (:mod:`triadcal.formats.stream_clock`): t_accel and t_joints are
        its instants (None: the stamps as written, data made here).
    """

    __test__ = False  # not a pytest test class

    name: str
    joint: int
    kind: str
    t_accel: np.ndarray
    accel: np.ndarray
    temperature: np.ndarray | None
    t_joints: np.ndarray
    counts: np.ndarray
    gaps: list = field(default_factory=list)
    accel_clock: object = None
    joints_clock: object = None


@dataclass
class Campaign:
    """A campaign folder read into memory.

    Attributes
    ----------
    path : str
        Folder that was read.
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestRecord
    truth : Truth or None
    raw : dict
        The whole ``campaign.yaml`` document (extra keys are kept).
    """

    path: str
    robot: RobotInfo
    sensor: SensorInfo
    tests: list
    truth: Truth | None
    raw: dict

    def test(self, joint, kind):
        """The first test of ``kind`` (``"static"``/``"dynamic"``) on ``joint``.

        Raises
        ------
        KeyError
            If the campaign has no such test.
        """
        for rec in self.tests:
            if rec.joint == joint and rec.kind == kind:
                return rec
        raise KeyError(f"campaign has no {kind} test of joint {joint}")

    def joints_tested(self):
        """Sorted 1-based numbers of the joints that have a static and a dynamic test."""
        static = {r.joint for r in self.tests if r.kind == "static"}
        dynamic = {r.joint for r in self.tests if r.kind == "dynamic"}
        return sorted(static & dynamic)


@dataclass
class TestEntry:
    """One entry of ``campaign.yaml``'s ``tests`` list.

    Attributes
    ----------
    name : str
        File stem of the test's two files.
    joint : int
        1-based joint under test.
    kind : str
        ``"static"`` or ``"dynamic"``.
    """

    __test__ = False  # not a pytest test class

    name: str
    joint: int
    kind: str


@dataclass
class CampaignHeader:
    """``campaign.yaml`` read and checked, without the tests' data files.

    Attributes
    ----------
    robot : RobotInfo
    sensor : SensorInfo
    tests : list of TestEntry
    raw : dict
        The whole document (extra keys are kept).
    """

    robot: RobotInfo
    sensor: SensorInfo
    tests: list
    raw: dict
