"""Real clocks: a campaign stamped as a real rig's logger would stamp it
(diagrams/log_timing.py: a late triad stamped on arrival with jitter, a
controller's jittered joint states, lost messages, a triad whose clock runs
100 ppm fast), written as ROS 2 bags and imported, identifies with the
campaign method to the lines of its exact stamps within 1.25 of their
reported std, with a std at most 1.5 times theirs."""

import dataclasses

import numpy as np
import pytest
from support.campaigns import as_campaign
from support.distorted import LINES, NOISE, PROTOCOL, TRIAD

from triadcal.diagrams.log_timing import LogTiming, StreamTiming, stamp_record
from triadcal.formats.campaign import read_campaign, write_campaign_yaml
from triadcal.formats.campaign_data import Campaign, TestEntry
from triadcal.formats.ros_bag import export_ros, import_ros
from triadcal.identification.identify import identify_campaign
from triadcal.identification.testing.synthetic_triad import distorted_campaign
from triadcal.kinematics.transforms import angle_between

F0 = np.array([0.5, -0.8, 9.75])
# The triad's converter 100 ppm fast against its nominal 500 Hz, stamped
# on the host's clock (as every ROS driver does).
FAST_TRIAD = dataclasses.replace(PROTOCOL, accel_rate_hz=500.0 * (1 + 100e-6))
# A robot's clock far from zero, ns.
EPOCH_NS = 1_700_000_000_000_000_000

# Each stated limit at its largest, and a rig's mix with the encoders'
# stamps late instead of the triad's (the fit's lag then negative).
CASES = {
    "triad 20 ms late, 1 ms jitter": LogTiming(
        accel=StreamTiming(latency_s=0.020, jitter_s=1e-3, jitter_kind="arrival"),
    ),
    "1 % lost on both, joints 100 us": LogTiming(
        accel=StreamTiming(jitter_kind="arrival", lost=0.01),
        joints=StreamTiming(jitter_s=100e-6, lost=0.01),
    ),
    "joints 50 ms late, triad 0.5 ms jitter, 0.5 % lost, joints 50 us": LogTiming(
        accel=StreamTiming(jitter_s=0.5e-3, jitter_kind="arrival", lost=0.005),
        joints=StreamTiming(latency_s=0.050, jitter_s=50e-6, lost=0.005),
    ),
}


@pytest.fixture(scope="module")
def exact():
    robot, sensor, tests, truth = distorted_campaign(
        LINES, f0=F0, d=0.0185, triad=TRIAD, noise_std=NOISE, seed=3, protocol=FAST_TRIAD
    )
    cam = as_campaign(robot, sensor, tests, truth)
    return cam, identify_campaign(cam, "campaign")


def _through_bags(folder, cam: Campaign, timing: LogTiming):
    """``cam`` stamped with ``timing`` (seeded per test), exported to ROS 2
    bags, imported back and read."""
    stamped = [stamp_record(r, timing, seed=i) for i, r in enumerate(cam.tests)]
    bags, plan, out = folder / "bags", folder / "plan", folder / "campaign"
    export_ros(dataclasses.replace(cam, tests=stamped), str(bags), epoch_ns=EPOCH_NS)
    plan.mkdir()
    entries = [TestEntry(t.name, t.joint, t.kind) for t in cam.tests]
    write_campaign_yaml(str(plan), cam.robot, cam.sensor, entries)
    import_ros(str(plan), str(bags), str(out))
    return dataclasses.replace(read_campaign(str(out)), truth=cam.truth)


@pytest.mark.parametrize("case", list(CASES))
def test_real_clocks_give_the_lines_of_exact_stamps(tmp_path, exact, case):
    cam, reference = exact
    stamped = _through_bags(tmp_path, cam, CASES[case])
    # The reader found every stream's clock and its losses (but for those
    # before its first sample or after its last, which no stamp shows).
    for rec, orig in zip(stamped.tests, cam.tests):
        for clock, n in (
            (rec.accel_clock, orig.t_accel.size),
            (rec.joints_clock, orig.t_joints.size),
        ):
            lost = n - clock.index.size
            assert clock.fixed_rate and lost - 3 <= clock.lost <= lost, rec.name
    got = identify_campaign(stamped, "campaign")
    for e, r in zip(got, reference):
        assert angle_between(e.direction, r.direction) <= 1.25 * r.direction_std_rad, e.joint
        assert np.linalg.norm(e.point - r.point) <= 1.25 * r.point_std_m, e.joint
        assert e.direction_std_rad <= 1.5 * r.direction_std_rad, e.joint
        assert e.point_std_m <= 1.5 * r.point_std_m, e.joint
    # The offset of the triad's stamps on the encoders' is the fit's lag,
    # with its std: the triad's least delay (the reader's instants lie on
    # the line under one-sided arrival delays) less the joints' latency.
    timing = CASES[case]
    offset = timing.accel.latency_s - timing.joints.latency_s
    fit, exact_fit = got[0].campaign_fit, reference[0].campaign_fit
    assert abs((fit.lag_s - exact_fit.lag_s) - offset) < 4 * fit.lag_std_s + 20e-6
