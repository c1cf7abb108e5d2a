"""The encoder-angle axis fit converges on a short, noisy static test
(six 1 degree steps), where rounding alone moves z by more than 1e-9 rad."""

import numpy as np

from triadcal.identification.static.axis_direction import fit_static_model
from triadcal.kinematics.transforms import angle_between, rotation_about


def test_short_noisy_static_test_converges_and_is_consistent():
    rng = np.random.default_rng(5)
    z = np.array([0.3, -0.5, 0.81])
    z /= np.linalg.norm(z)
    g0 = np.array([1.0, 9.0, -3.0])  # specific force at q_ref (m/s^2, in S)
    theta = np.radians(np.arange(6.0))
    noise = 1e-3  # m/s^2 per window mean
    errors = []
    for _ in range(20):
        s = np.array([rotation_about(z, -t) @ g0 for t in theta]) + rng.normal(0.0, noise, (6, 3))
        model = fit_static_model(s, theta)
        errors.append(angle_between(model.direction, z) / model.std_rad)
    # Each fit converged (no exception) and its error is of the size of its
    # own standard deviation (a 2-parameter error / its std: rms about 1).
    assert np.sqrt(np.mean(np.square(errors))) < 2.5
