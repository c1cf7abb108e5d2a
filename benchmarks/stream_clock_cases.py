"""The stream clock (formats/stream_clock.py) on seeded stamps of known
instants: how well it recovers the indices, the instants and the period.

    python -m benchmarks.stream_clock_cases

Each case prints the clock's own description, whether the recovered
indices are the true ones, the RMS and largest error of the instants about
their mean (the mean is the stream's latency, which the identification's
lag takes), the period's error and the time taken.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from triadcal.diagrams.log_timing import in_order
from triadcal.formats.stream_clock import recover_clock


def _kept(rng, n, share):
    """Indices 0..n-1 less a seeded ``share`` (the first kept)."""
    keep = rng.random(n) >= share
    keep[0] = True
    return np.flatnonzero(keep)


def _arrivals(rng, true, latency_s, jitter_s):
    """Stamps of arrival, in order and at least 1 us apart: ``true`` +
    latency + half-normal jitter."""
    return in_order(true + latency_s + np.abs(rng.normal(0.0, jitter_s, true.size)))


def _batches(rng, true, mean_gap_s, message_s):
    """Stamps of a radio link: packets at random gaps (uniform up to twice
    ``mean_gap_s``), each carrying the samples taken since the last, its
    messages ``message_s`` apart."""
    packets = np.cumsum(rng.uniform(0.25 * mean_gap_s, 1.75 * mean_gap_s, true.size))
    which = np.searchsorted(packets, true)
    place = np.arange(true.size) - np.searchsorted(which, which)
    return packets[which] + message_s * place


def cases(rng):
    """(name, stamps, true instants, true indices) of every case."""
    out = []
    k = np.arange(60_000)
    out.append(("exact 1 kHz", 1e-3 * k, 1e-3 * k, k))
    kept = _kept(rng, 60_000, 0.005)
    true = 1e-3 * kept
    out.append(("joints 50 us, 0.5 % lost", true + rng.normal(0, 50e-6, kept.size), true, kept))
    out.append(("joints 100 us", 1e-3 * k + rng.normal(0, 100e-6, k.size), 1e-3 * k, k))
    kept = _kept(rng, 30_000, 0.005)
    true = 2e-3 * (1 + 100e-6) * kept
    for jitter in (0.5e-3, 1e-3):
        name = f"triad 5 ms + {1e3 * jitter:g} ms, 0.5 % lost, 100 ppm"
        out.append((name, _arrivals(rng, true, 5e-3, jitter), true, kept))
    kept = _kept(rng, 20_000, 0.002)
    true = 0.01 * kept
    out.append(("radio batches, 0.2 % lost", _batches(rng, true, 0.0225, 0.6e-3), true, kept))
    stamps = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 30_000))
    out.append(("irregular", stamps, stamps, np.arange(stamps.size)))
    return out


def main() -> int:
    rng = np.random.default_rng(1)
    for name, stamps, true, index in cases(rng):
        start = time.perf_counter()
        clock = recover_clock(stamps)
        wall = time.perf_counter() - start
        err = clock.instants(stamps) - true
        err = err - err.mean()
        same = np.array_equal(clock.index - clock.index[0], index - index[0])
        period = (true[-1] - true[0]) / (index[-1] - index[0])
        ppm = 1e6 * (clock.period_s / period - 1.0)
        print(
            f"{name:34s} {clock.describe()}; indices right: {same}; instants "
            f"{1e6 * np.sqrt(np.mean(err**2)):.3f} us RMS, {1e6 * np.max(np.abs(err)):.3f} us "
            f"max; period {ppm:+.2f} ppm; {1e3 * wall:.0f} ms"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
