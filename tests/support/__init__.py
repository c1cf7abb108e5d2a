"""What the tests share: constants here, synthetic campaigns in
``support.campaigns``, a scenario's one-test rig in ``support.rig``, the
trapezoid rule's error bounds in ``support.trapezoid``."""

import pathlib

import numpy as np

#: The repository's root folder.
ROOT = pathlib.Path(__file__).resolve().parents[2]

#: Standard gravity (m/s^2), the conventional value (3rd CGPM, 1901); the
#: simulated rig's gravity (systems.arm_plant.STANDARD_GRAVITY_M_S2).
G = 9.80665

#: A specific force at rest at q_ref, m/s^2 in S0, tilted off every axis
#: (assumption: a generic triad mounting, so that no axis is special).
REST_FORCE = G * np.array([0.2, -0.3, 0.93]) / np.linalg.norm([0.2, -0.3, 0.93])

#: A specific force at rest at q_ref nearer the vertical, m/s^2 in S0
#: (assumption: a triad mounted about level).
LEVEL_REST_FORCE = G * np.array([0.15, -0.25, 1.0]) / np.linalg.norm([0.15, -0.25, 1.0])

#: Three generic joint lines (direction, point m) in S0, neither parallel nor
#: through one point (assumption: no special geometry).
THREE_LINES = [
    (np.array([1.0, 0.1, 0.05]), np.array([0.0, 0.45, -0.1])),
    (np.array([0.2, 0.9, -0.4]), np.array([-0.3, 0.1, 0.6])),
    (np.array([-0.5, 0.4, 0.3]), np.array([0.8, -0.2, 0.2])),
]
