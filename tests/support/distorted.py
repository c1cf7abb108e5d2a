"""A distorted triad's campaigns for the whole-campaign fit's tests: three
generic lines, a QA700-like triad and its thermal variant, the errors a fit
is judged by. Units: m, rad, s, m/s^2, degC; lines in S0."""

import numpy as np

from triadcal.identification.testing.synthetic import SyntheticProtocol
from triadcal.kinematics.transforms import angle_between

LINES = [
    (np.array([0.9, 0.3, 0.3]), np.array([0.1, -0.4, -0.5])),
    (np.array([-0.2, 0.95, 0.2]), np.array([0.3, 0.1, -0.45])),
    (np.array([0.3, -0.1, 0.9]), np.array([-0.35, 0.2, -0.2])),
]
LINES = [(z / np.linalg.norm(z), p) for z, p in LINES]
# A QA700-like triad (Canepa et al., Table 1): symmetric gain error of a few
# 1e-4, second order near its 4.8e-6 s^2/m bound, bias of tens of mm/s^2.
TRIAD = dict(
    gain=np.eye(3) + np.array([[2e-4, 3e-4, -2e-4], [3e-4, -1.5e-4, 1e-4], [-2e-4, 1e-4, 1e-4]]),
    second_order=np.array([4e-6, -3e-6, 2e-6]),
    bias=np.array([0.05, -0.03, 0.02]),
)
NOISE = 0.5e-3  # m/s^2 per sample, the paper's environmental noise (sec. 4)
PROTOCOL = SyntheticProtocol(
    n_steps=24, settle_s=0.2, collect_s=1.0, settle_amplitude_m_s2=0.0, rest_s=1.0, f0_hz=0.25
)


THERMAL_TRIAD = dict(
    TRIAD,
    thermal_bias=np.array([6e-4, -5e-4, 4e-4]),
    thermal_scale=np.array([1.5e-4, -1e-4, 2e-4]),
    reference_temperature=25.0,
)


def warming(index, t):
    """A triad warming by 0.3 degC a test and 1.5 degC over each, degC at t (s)."""
    return 25.0 + 0.3 * index + 1.5 * t / max(float(t[-1]), 1.0)


def worst_ratio(cam, estimates):
    """The largest error / reported std over the lines' axes and points."""
    out = 0.0
    for e in estimates:
        tj = cam.truth.joint(e.joint)
        out = max(out, angle_between(e.direction, tj.axis_direction) / e.direction_std_rad)
        out = max(out, np.linalg.norm(e.point - tj.axis_point) / e.point_std_m)
    return out


def line_errors(cam, estimates):
    """RMS over the joints of the axis error (rad) plus the point error (m)."""
    e = [
        angle_between(e.direction, cam.truth.joint(e.joint).axis_direction)
        + np.linalg.norm(e.point - cam.truth.joint(e.joint).axis_point)
        for e in estimates
    ]
    return float(np.sqrt(np.mean(np.square(e))))
