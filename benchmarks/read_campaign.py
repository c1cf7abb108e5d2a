"""Read a campaign folder and print the read time and the peak memory.

    python -m benchmarks.read_campaign CAMPAIGN [--repeat N]

Prints the data files' total size and rows, the wall and CPU time of
``triadcal.formats.campaign.read_campaign`` for each repetition with their medians,
the peak resident memory the first read added to the process
(``resource.getrusage``'s ru_maxrss before and after it; pyarrow's buffers
are outside Python's allocator, so tracemalloc would not see them) in MiB and
as a multiple of the files' size, and the machine's load average before and
after (timings on a loaded machine are longer).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import time
import warnings

from triadcal.formats.campaign import read_campaign


def _maxrss_mib() -> float:
    """Peak resident set size of this process so far, MiB (Linux: KiB units)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _timed_reads(folder, repeat):
    """(wall times [s], CPU times [s], peak MiB added by the first read, rows)."""
    before = _maxrss_mib()
    wall, cpu = [], []
    for k in range(max(1, repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            campaign = read_campaign(folder)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if k == 0:
            peak = _maxrss_mib() - before
            rows = sum(r.t_accel.size + r.t_joints.size for r in campaign.tests)
        del campaign
    return wall, cpu, peak, rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", help="campaign folder (format triadcal-campaign/1)")
    ap.add_argument("--repeat", type=int, default=3, help="reads to time (default 3)")
    args = ap.parse_args(argv)
    size = sum(
        os.path.getsize(os.path.join(args.campaign, f))
        for f in os.listdir(args.campaign)
        if f.endswith((".csv", ".parquet"))
    )
    import pyarrow.csv  # noqa: F401  (imported before the baseline, as the reader does)
    import scipy.ndimage  # noqa: F401

    load_before = _load()
    wall, cpu, peak, rows = _timed_reads(args.campaign, args.repeat)
    load_after = _load()
    print(f"campaign {args.campaign}: data files {size / 2**20:.1f} MiB, {rows:,} rows")
    print(f"CPUs {os.cpu_count()}; load average (1, 5, 15 min) before {load_before}")
    print(
        "read wall time [s]: "
        + ", ".join(f"{t:.2f}" for t in wall)
        + f"; median {statistics.median(wall):.2f}"
    )
    print(
        "read CPU time [s]:  "
        + ", ".join(f"{t:.2f}" for t in cpu)
        + f"; median {statistics.median(cpu):.2f}"
    )
    print(
        f"peak memory added by the first read: {peak:.0f} MiB "
        f"({peak * 2**20 / size:.2f} x the files)"
    )
    print(f"load average after {load_after}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
