"""Read a campaign folder and print the read time and the peak memory.

    python benchmarks/read_campaign.py CAMPAIGN [--repeat N]

Prints the files' total size, the wall time of ``formats.campaign.read_campaign``
(each repetition and the best), and the peak resident memory the read added
to the process (``resource.getrusage``'s ru_maxrss before and after the
first read; pyarrow's buffers are outside Python's allocator, so tracemalloc
would not see them), in MB and as a multiple of the files' size.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
import warnings

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from formats.campaign import read_campaign  # noqa: E402


def _maxrss_mb() -> float:
    """Peak resident set size of this process so far, MB (Linux: KiB units)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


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
    import pyarrow  # noqa: F401  (imported before the baseline, as the reader does)
    import scipy.ndimage  # noqa: F401

    before = _maxrss_mb()
    times, cpu = [], []
    for k in range(max(1, args.repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            campaign = read_campaign(args.campaign)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if k == 0:
            peak = _maxrss_mb() - before
            rows = sum(r.t_accel.size + r.t_joints.size for r in campaign.tests)
        del campaign
    print(f"campaign {args.campaign}: data files {size / 1e6:.1f} MB, {rows:,} rows")
    print(
        "read wall time [s]: " + ", ".join(f"{t:.2f}" for t in times) + f"; best {min(times):.2f}"
    )
    print("read CPU time [s]:  " + ", ".join(f"{t:.2f}" for t in cpu) + f"; best {min(cpu):.2f}")
    print(
        f"peak memory added by the first read: {peak:.0f} MB "
        f"({peak * 2**20 / size:.2f} x the files)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
