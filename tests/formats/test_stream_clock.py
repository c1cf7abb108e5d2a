"""A stream's sample clock recovered from its stamps (formats/stream_clock.py),
against seeded stamps made from known instants, losses and delays."""

import numpy as np
import pytest
from support.campaigns import write_synthetic

from triadcal.diagrams.log_timing import in_order
from triadcal.formats.campaign import read_campaign
from triadcal.formats.stream_clock import recover_clock


def _lose(rng, n, share):
    """Indices 0..n-1 less a seeded ``share`` of them (the first kept)."""
    keep = rng.random(n) >= share
    keep[0] = True
    return np.flatnonzero(keep)


def test_stamps_on_a_fixed_rate_keep_their_bits():
    t = np.arange(20_000) * 0.002
    clock = recover_clock(t)
    assert clock.fixed_rate and clock.stamps_kept and clock.lost == 0
    np.testing.assert_array_equal(clock.instants(t), t)
    assert clock.period_s == pytest.approx(0.002, rel=1e-12)


@pytest.mark.parametrize("drift_ppm", [0.0, 200.0])
def test_controller_jitter_and_lost_samples_are_undone(drift_ppm):
    # A 1 kHz joint stream, 50 us of Gaussian stamp jitter (a real-time
    # controller's), 0.5 % of the samples lost, the device's clock off by
    # drift_ppm.
    rng = np.random.default_rng(4)
    period = 1e-3 * (1 + 1e-6 * drift_ppm)
    index = _lose(rng, 30_000, 0.005)
    true = 0.25 + period * index
    stamps = true + rng.normal(0.0, 50e-6, index.size)
    clock = recover_clock(stamps)
    assert clock.fixed_rate and not clock.batched
    np.testing.assert_array_equal(clock.index, index - index[0])
    assert clock.lost == index[-1] - index[0] + 1 - index.size
    # The fitted line's error: the jitter over the root of the samples, a
    # few times over (assumption: 1 us bounds it with a wide margin).
    assert np.max(np.abs(clock.instants(stamps) - true)) < 1e-6
    assert clock.period_s == pytest.approx(period, rel=1e-7)
    assert clock.jitter_rms_s == pytest.approx(50e-6, rel=0.05)


def test_a_late_jittered_triad_with_losses_is_put_on_its_clock():
    # A 500 Hz triad stamped on arrival: 5 ms late, plus a half-normal
    # 0.5 ms delay, in order; 0.5 % lost; 100 ppm fast.
    rng = np.random.default_rng(1)
    period = 2e-3 * (1 + 1e-4)
    index = _lose(rng, 30_000, 0.005)
    true = period * index
    stamps = in_order(true + 5e-3 + np.abs(rng.normal(0.0, 0.5e-3, index.size)))
    clock = recover_clock(stamps)
    assert clock.fixed_rate
    np.testing.assert_array_equal(clock.index, index - index[0])
    # The instants carry the mean delay; about it they are the true ones
    # to far less than the delay's own scatter (0.3 ms).
    err = clock.instants(stamps) - true
    assert np.std(err) < 30e-6
    assert clock.period_s == pytest.approx(period, rel=5e-6)


def test_a_triad_late_by_a_period_s_scatter_is_put_on_its_clock():
    # As above with a delay that scatters by half the period (RMS; the
    # half-normal's scale 1.66 ms, delays up to about 3 periods): the
    # period from the stamps' phases, the losses counted; a loss inside
    # a run of long delays may land a few samples off, which moves those
    # samples by one period.
    rng = np.random.default_rng(1)
    period = 2e-3 * (1 + 1e-4)
    index = _lose(rng, 30_000, 0.005)
    true = period * index
    scale = 1e-3 / np.sqrt(1 - 2 / np.pi)
    stamps = in_order(true + 5e-3 + np.abs(rng.normal(0.0, scale, index.size)))
    clock = recover_clock(stamps)
    assert clock.fixed_rate and clock.batched
    assert clock.lost == index[-1] - index[0] + 1 - index.size
    assert clock.period_s == pytest.approx(period, rel=5e-6)
    err = clock.instants(stamps) - true
    err = err - np.median(err)
    # Where the delays bunch arrivals 1 us apart, which of them followed a
    # loss is not in the stamps (assumption: under half a percent of them).
    assert np.mean(np.abs(err) < 0.1e-3) > 0.995
    assert np.max(np.abs(err)) < 1.5 * period
    # The clock knows which stamps may be off: no more are than it says.
    off = np.abs(err) > 0.5 * period
    assert np.all(clock.doubtful[off]) and clock.uncertain < 0.02 * index.size
    assert clock.missing_share == pytest.approx(
        (clock.lost + clock.uncertain) / (index[-1] - index[0] + 1), rel=1e-12
    )
    # Left out, the doubtful ones: the instants kept within a microsecond.
    assert np.max(np.abs(err[~clock.doubtful])) < 1e-6


def test_a_radio_link_s_batches_are_put_on_their_clock():
    # A 100 Hz triad over a radio link: packets at random gaps of 5.6 to
    # 39 ms (an 11.2 ms median step, as a Bluetooth LE IMU's log shows),
    # each carrying the samples taken since the last, 0.6 ms apart; 0.2 %
    # of the samples lost.
    rng = np.random.default_rng(3)
    index = _lose(rng, 20_000, 0.002)
    true = 0.01 * index
    packets = np.cumsum(rng.uniform(0.25 * 0.0225, 1.75 * 0.0225, index.size))
    which = np.searchsorted(packets, true)
    place = np.arange(index.size) - np.searchsorted(which, which)
    stamps = packets[which] + 0.6e-3 * place
    clock = recover_clock(stamps)
    assert clock.fixed_rate and clock.batched
    assert clock.lost == index[-1] - index[0] + 1 - index.size
    assert clock.period_s == pytest.approx(0.01, rel=5e-6)
    err = clock.instants(stamps) - true
    err = err - np.median(err)
    assert np.mean(np.abs(err) < 0.1e-3) > 0.99
    assert int(np.sum(np.abs(err) > 0.005)) <= clock.uncertain


def test_irregular_sampling_is_said_and_its_stamps_kept():
    rng = np.random.default_rng(2)
    stamps = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 20_000))
    clock = recover_clock(stamps)
    assert not clock.fixed_rate and clock.stamps_kept
    np.testing.assert_array_equal(clock.instants(stamps), stamps)
    assert "no fixed rate" in clock.describe()


def test_a_short_stream_is_taken_as_evenly_sampled():
    t = 0.1 + 0.002 * np.arange(5) + np.array([0.0, 1e-5, -1e-5, 0.0, 2e-5])
    clock = recover_clock(t)
    assert clock.fixed_rate and clock.lost == 0
    np.testing.assert_array_equal(clock.index, np.arange(5))


def test_the_reader_puts_jittered_joint_stamps_back_on_their_clock(tmp_path):
    # A campaign written exactly, then its joint stamps jittered by 50 us (a
    # controller loop's): read back, t_joints is the written grid again and
    # the clock reports the jitter; the triad's exact stamps keep their bits.
    lines = [(np.array([1.0, 0.2, 0.1]), np.array([0.0, 0.3, -0.2]))]
    _, _, tests, _ = write_synthetic(tmp_path, lines, seed=3)
    rng = np.random.default_rng(5)
    for rec in tests:
        path = tmp_path / f"{rec.name}.joints.csv"
        rows = path.read_text().rstrip("\n").split("\n")
        stamped = [rows[0]]
        for row in rows[1:]:
            t, rest = row.split(",", 1)
            stamped.append(f"{float(t) + rng.normal(0.0, 50e-6):.9f},{rest}")
        path.write_text("\n".join(stamped) + "\n")
    campaign = read_campaign(str(tmp_path))
    for rec, written in zip(campaign.tests, tests):
        # The line through ~2,000 stamps of 50 us scatter: within a few us.
        np.testing.assert_allclose(rec.t_joints, written.t_joints, rtol=0, atol=5e-6)
        assert rec.joints_clock.jitter_rms_s == pytest.approx(50e-6, rel=0.2)
        assert rec.accel_clock.stamps_kept
        np.testing.assert_array_equal(rec.t_accel, written.t_accel)
