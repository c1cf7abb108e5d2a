"""The predicted accuracy (triadcal/plan_accuracy.py) against a Monte
Carlo of seeded closed-form synthetic campaigns identified by the pipeline.

The truth is the line the synthetic generator was given; the prediction
knows only the protocol, the nominal line, gravity and the noise level.
"""

import numpy as np
import pytest
from support.campaigns import as_campaign

from benchmarks.plan_accuracy import (
    DIRECTION,
    PROTOCOL,
    REST_FORCE,
    D,
    case_campaign,
    prediction,
)
from triadcal.identification.identify import identify_joint
from triadcal.identification.testing.synthetic import (
    synthetic_campaign,
)
from triadcal.kinematics.dh import DHJoint, DHModel
from triadcal.kinematics.lines import joint_lines_in_s0
from triadcal.kinematics.transforms import rot_x, rot_y, trans
from triadcal.plan_accuracy import (
    JointGeometry,
    logged_joint_accuracy,
)

# Noise 10x the QA700's so that encoder quantisation does not matter.
SIGMA = 0.005
TRIALS = 40


def _prediction(noise_std=SIGMA, direction=DIRECTION, geometry=None):
    return prediction(noise_std, direction, geometry)


def test_prediction_matches_monte_carlo_of_the_identification():
    pred = _prediction()
    axis_errors, point_errors = [], []
    for k in range(TRIALS):
        campaign = case_campaign(SIGMA, 1000 + k)
        est = identify_joint(campaign, 1)
        true = campaign.truth.joint(1)
        axis_errors.append(np.linalg.norm(np.cross(est.direction, true.axis_direction)))
        point_errors.append(np.linalg.norm(est.point - true.axis_point))
    axis_rms = float(np.sqrt(np.mean(np.square(axis_errors))))
    point_rms = float(np.sqrt(np.mean(np.square(point_errors))))
    # 40 trials of a 2-3 dof error: the RMS itself scatters by ~8-10 %; the
    # model is first order and leaves encoder quantisation out.
    assert 0.75 < axis_rms / pred.direction_std_rad < 1.3, (axis_rms, pred.direction_std_rad)
    assert 0.75 < point_rms / pred.point_std_m < 1.35, (point_rms, pred.point_std_m)
    # The centre's own noise is only part of the point's error here.
    assert pred.centre_std_m < pred.point_std_m


def test_prediction_scales_with_the_noise():
    a, b = _prediction(SIGMA), _prediction(3 * SIGMA)
    assert b.direction_std_rad == pytest.approx(3 * a.direction_std_rad, rel=1e-6)
    assert b.point_std_m == pytest.approx(3 * a.point_std_m, rel=1e-4)


def test_vertical_axis_cannot_be_identified():
    vertical = _prediction(direction=REST_FORCE / np.linalg.norm(REST_FORCE))
    assert not np.isfinite(vertical.direction_std_rad)
    assert not np.isfinite(vertical.point_std_m)


def test_logged_accuracy_reproduces_the_planned_one():
    # A one-joint nominal arm (assumptions: a generic tool, the axis 0.9 rad
    # from vertical); the closed-form campaign is generated from its line.
    nominal = DHModel(
        "one-joint",
        (DHJoint(0.0, 0.0, 0.0, 0.0),),
        tool=trans(0.4, 0.1, 0.2) @ rot_x(0.7) @ rot_y(0.4),
        base=rot_y(0.9),
    )
    q_ref = np.zeros(1)
    line = joint_lines_in_s0(nominal, q_ref)[0]
    T = nominal.base_matrix @ nominal.forward_kinematics(q_ref)
    rest = T[:3, :3].T @ np.array([0.0, 0.0, 9.81])
    robot, sensor, tests, truth = synthetic_campaign(
        [(line.direction, line.point)],
        f0=rest,
        percussion_offset_m=D,
        protocol=PROTOCOL,
        noise_std_m_s2=SIGMA,
        seed=3,
    )
    campaign = as_campaign(robot, sensor, tests, truth)
    axis, point = logged_joint_accuracy(campaign, 1, nominal)
    planned = _prediction(geometry=JointGeometry(line.direction, line.point, rest))
    # The windows the finder keeps and the noise it measures are close to
    # the protocol's and the generator's.
    assert axis == pytest.approx(planned.direction_std_rad, rel=0.15)
    assert point == pytest.approx(planned.point_std_m, rel=0.15)
