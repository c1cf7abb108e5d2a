"""Scenarios: everything a simulated calibration campaign is made of, as
commented dataclasses loaded from YAML with ``yaml_load_typed``.

Shipped scenarios live in ``diagrams/scenarios/NAME.yaml``: ``default`` (the
paper's protocol on the Sarcos-like true robot with a QA700 triad) and
``quick`` (the same rig, short tests, for tests and smoke runs).
"""

import dataclasses
import os
from dataclasses import dataclass, field

from pydrake.common.yaml import yaml_load_typed

from diagrams.test_plan import DynamicTestConfig, StaticTestConfig
from kinematics.sarcos import DHErrors

SCENARIO_FOLDER = os.path.join(os.path.dirname(__file__), "scenarios")


class ScenarioError(ValueError):
    """A scenario name or file is unknown or malformed."""


@dataclass
class RobotConfig:
    """The simulated true robot: the Sarcos-like nominal model plus seeded
    kinematic errors (``kinematics.sarcos.true_robot``)."""

    # Seed of the true robot's kinematic errors.
    true_robot_seed: int = 1
    # Error standard deviations (m, rad); defaults: kinematics.sarcos.DHErrors.
    a_std_m: float = DHErrors.a_std_m
    d_std_m: float = DHErrors.d_std_m
    alpha_std_rad: float = DHErrors.alpha_std_rad
    theta_offset_std_rad: float = DHErrors.theta_offset_std_rad
    tool_position_std_m: float = DHErrors.tool_position_std_m
    tool_rotation_std_rad: float = DHErrors.tool_rotation_std_rad
    # Optional DH model file (format triadcal-dh/1) used as the true robot
    # instead; empty: Sarcos-like nominal plus errors.
    true_model_file: str = ""


@dataclass
class TriadConfig:
    """The triad: a preset of ``systems.triaxial_accelerometer_params`` and the
    seed that draws this instance's errors within the data-sheet bounds."""

    # ideal | qa700 | qa3000
    preset: str = "qa700"
    # Seed of this triad's individual errors (bias, scale, misalignment, d).
    instance_seed: int = 0


@dataclass
class ADConfig:
    """Conditioning and A/D of the triad (paper Section 3.1: 250 Hz and 1 Hz
    analog filters, 500 Hz sampling). Range and bits are ASSUMPTIONS."""

    accel_range_m_s2: float = 50.0
    accel_bits: int = 16
    sample_rate_hz: float = 500.0
    accel_cutoff_hz: float = 250.0
    temperature_cutoff_hz: float = 1.0


@dataclass
class JointSensorConfig:
    """Joint sensors: encoders at 400,000 counts/rev read at 1 kHz (paper
    Section 3.2)."""

    counts_per_revolution: int = 400_000
    sample_rate_hz: float = 1000.0


@dataclass
class Scenario:
    """One simulated calibration campaign."""

    # Free text, written into campaign.yaml.
    name: str = "default"
    robot: RobotConfig = field(default_factory=RobotConfig)
    triad: TriadConfig = field(default_factory=TriadConfig)
    ad: ADConfig = field(default_factory=ADConfig)
    joint_sensors: JointSensorConfig = field(default_factory=JointSensorConfig)
    static: StaticTestConfig = field(default_factory=StaticTestConfig)
    dynamic: DynamicTestConfig = field(default_factory=DynamicTestConfig)
    # MultibodyPlant and servo step (s). ASSUMPTION: 1 ms, the rate of the
    # joint sensors.
    plant_time_step_s: float = 0.001
    # Seed of the run's noise (RandomSource inputs, via SetRandomContext).
    seed: int = 0
    # Joints to test (1-based); empty: all.
    joints: list[int] = field(default_factory=list)


def scenario_names():
    """Names of the shipped scenarios."""
    return sorted(f[:-5] for f in os.listdir(SCENARIO_FOLDER) if f.endswith(".yaml"))


def load_scenario(name_or_file: str) -> Scenario:
    """A shipped scenario by name, or a scenario YAML file by path. Unknown
    keys are errors that name the key and the file."""
    if os.path.exists(name_or_file):
        path = name_or_file
    else:
        path = os.path.join(SCENARIO_FOLDER, f"{name_or_file}.yaml")
        if not os.path.exists(path):
            raise ScenarioError(
                f"unknown scenario {name_or_file!r}: not a file, and not one of {scenario_names()}"
            )
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=path, defaults=Scenario())
    except RuntimeError as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    check_scenario(scenario, path)
    return scenario


def check_scenario(scenario: Scenario, source: str = "scenario") -> None:
    """Raise ``ScenarioError`` for values that cannot be simulated."""
    if scenario.triad.preset not in ("ideal", "qa700", "qa3000"):
        raise ScenarioError(
            f"{source}: triad.preset {scenario.triad.preset!r} is not ideal, qa700 or qa3000"
        )
    positive = {
        "plant_time_step_s": scenario.plant_time_step_s,
        "ad.sample_rate_hz": scenario.ad.sample_rate_hz,
        "ad.accel_range_m_s2": scenario.ad.accel_range_m_s2,
        "joint_sensors.sample_rate_hz": scenario.joint_sensors.sample_rate_hz,
        "joint_sensors.counts_per_revolution": scenario.joint_sensors.counts_per_revolution,
        "static.step_deg": scenario.static.step_deg,
        "dynamic.frequency_hz": scenario.dynamic.frequency_hz,
        "dynamic.cycles": scenario.dynamic.cycles,
    }
    for key, value in positive.items():
        if not value > 0:
            raise ScenarioError(f"{source}: {key} must be positive, got {value!r}")
    for key, rate in (
        ("ad.sample_rate_hz", scenario.ad.sample_rate_hz),
        ("joint_sensors.sample_rate_hz", scenario.joint_sensors.sample_rate_hz),
    ):
        ratio = 1.0 / (rate * scenario.plant_time_step_s)
        if abs(ratio - round(ratio)) > 1e-9:
            raise ScenarioError(f"{source}: {key} must divide the plant rate 1/plant_time_step_s")


def with_overrides(scenario: Scenario, **changes) -> Scenario:
    """A copy of ``scenario`` with top-level fields replaced."""
    return dataclasses.replace(scenario, **changes)
