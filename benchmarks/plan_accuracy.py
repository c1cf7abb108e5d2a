"""The plan's predicted accuracy against a Monte Carlo of the identification.

    python -m benchmarks.plan_accuracy [--trials 200] [--noise 0.005] [--method direct]

Closed-form synthetic campaigns (identification/testing/synthetic.py) of one joint
with seeded white noise, the short protocol below (8 steps of 10 deg, one
eq. 11 cycle of 120 deg; tests/commands/test_plan_accuracy.py checks the
same case with fewer trials), identified by the
pipeline; prints the RMS axis and point errors against the generator's
line, the prediction of triadcal/plan_accuracy.py, their ratio, and
the identification's own mean reported standard deviations.
"""

import argparse
import sys
import time

import numpy as np

from triadcal.formats.campaign_data import Campaign
from triadcal.identification.identify import identify_joint
from triadcal.identification.testing.synthetic import (
    SyntheticProtocol,
    cosine_move,
    synthetic_campaign,
)
from triadcal.plan_accuracy import (
    DynamicMotion,
    JointGeometry,
    StillWindows,
    dynamic_fit_samples,
    predict_joint_accuracy,
)

# A generic line and gravity (assumptions: any axis well away from vertical).
# Short tests: 8 steps of 10 deg, no settling ring (every plateau sample is
# still), one eq. 11 cycle of 120 deg.
DIRECTION = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
POINT = np.array([-0.2, 0.4, -0.3])
REST_FORCE = 9.81 * np.array([2.0, -3.0, 9.0]) / np.linalg.norm([2.0, -3.0, 9.0])
D = 0.0182
PROTOCOL = SyntheticProtocol(
    step_deg=10.0,
    n_steps=8,
    move_s=0.3,
    settle_s=0.5,
    collect_s=0.5,
    settle_amplitude_m_s2=0.0,
    theta_s_deg=120.0,
    rest_s=1.0,
)


def prediction(noise_std, direction=DIRECTION, geometry=None):
    """The plan model's accuracy for PROTOCOL, with white noise of
    ``noise_std`` m/s^2 per sample, of the line (``direction``, POINT) or
    ``geometry`` (a JointGeometry)."""
    p = PROTOCOL
    rate = p.accel_rate_hz
    angles = np.deg2rad(p.step_deg) * np.arange(p.n_steps + 1)
    # First plateau: collect_s before the first step; then settle + collect.
    seconds = np.array([p.collect_s] + [p.settle_s + p.collect_s] * p.n_steps)
    t = np.arange(int(round((2 * p.rest_s + 1 / p.f0_hz) * rate)) + 1) / rate
    t = t[dynamic_fit_samples(t, p.rest_s, p.rest_s + 1 / p.f0_hz)]
    theta, omega, alpha = cosine_move(t, p.rest_s, p.f0_hz, 0.0, np.deg2rad(p.theta_s_deg))
    return predict_joint_accuracy(
        1,
        geometry or JointGeometry(direction, POINT, REST_FORCE),
        StillWindows(angles, np.round(seconds * rate)),
        DynamicMotion(t, omega, alpha, theta=theta),
        noise_std=noise_std,
        percussion_offset_m=D,
    )


def case_campaign(noise_std, seed):
    """The case's closed-form campaign (in memory) with white noise of
    ``noise_std`` m/s^2 per sample drawn from ``seed``."""
    robot, sensor, tests, truth = synthetic_campaign(
        [(DIRECTION, POINT)],
        f0=REST_FORCE,
        percussion_offset_m=D,
        protocol=PROTOCOL,
        noise_std_m_s2=noise_std,
        seed=seed,
    )
    return Campaign("synthetic", robot, sensor, tests, truth, raw={})


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--noise", type=float, default=0.005, help="m/s^2 per sample and axis")
    parser.add_argument("--method", default="direct")
    args = parser.parse_args()
    pred = prediction(args.noise)
    axis, point, axis_std, point_std = [], [], [], []
    start = time.perf_counter()
    for k in range(args.trials):
        campaign = case_campaign(args.noise, 10_000 + k)
        est = identify_joint(campaign, 1, args.method)
        true = campaign.truth.joint(1)
        axis.append(np.linalg.norm(np.cross(est.direction, true.axis_direction)))
        point.append(np.linalg.norm(est.point - true.axis_point))
        axis_std.append(est.static_model.std_rad)  # the fit's own (withheld as reported)
        point_std.append(np.sqrt(np.trace(est.point_cov)))  # the fit's own (withheld)
    wall = time.perf_counter() - start
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    print(
        f"{args.trials} trials, noise {args.noise} m/s^2, method {args.method}, "
        f"{wall:.1f} s ({wall / args.trials:.2f} s a trial)"
    )
    print(f"{'':<8} {'MC rms':>10} {'predicted':>10} {'ratio':>7} {'reported':>10}")
    print(
        f"{'axis':<8} {1e3 * rms(axis):>10.4f} {1e3 * pred.direction_std_rad:>10.4f} "
        f"{rms(axis) / pred.direction_std_rad:>7.3f} {1e3 * np.mean(axis_std):>10.4f}  mrad"
    )
    print(
        f"{'point':<8} {1e3 * rms(point):>10.4f} {1e3 * pred.point_std_m:>10.4f} "
        f"{rms(point) / pred.point_std_m:>7.3f} {1e3 * np.mean(point_std):>10.4f}  mm"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
