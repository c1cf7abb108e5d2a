"""Throughput of ``triadcal study`` with 1 and 2 local workers.

Runs the same study (the ``quick`` scenario, every joint, the ``direct``
method; ``--trials`` trials) into fresh temporary folders with each worker
count and prints trials per minute, the speed-up, the machine's load
average before and after, and whether both runs gave the same rows apart
from the wall times.

    python -m benchmarks.study_throughput [--trials 6] [--workers 1,2] [--scenario quick]
"""

import argparse
import math
import os
import shutil
import sys
import tempfile

import pyarrow.parquet as pq

from triadcal.study import run_study
from triadcal.study_spec import StudySpec


def _rows(folder):
    rows = pq.read_table(os.path.join(folder, "results.parquet")).to_pylist()
    return [
        {
            k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in r.items()
            if not k.endswith("wall_s")
        }
        for r in rows
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--scenario", default="quick")
    parser.add_argument("--methods", default="direct")
    args = parser.parse_args()
    spec = StudySpec(scenario=args.scenario, trials=args.trials, methods=args.methods.split(","))
    base = tempfile.mkdtemp(prefix="study-throughput-")
    results = {}
    try:
        for k in [int(w) for w in args.workers.split(",")]:
            load = os.getloadavg()
            out = os.path.join(base, f"w{k}")
            o = run_study(spec, out, workers=k, progress=False)
            after = os.getloadavg()
            results[k] = (o, _rows(out))
            print(
                f"{k} worker(s): {o.ran} trials in {o.wall_s:.1f} s wall "
                f"(+{o.startup_s:.1f} s cluster start): {o.trials_per_minute:.2f} trials/min; "
                f"load average {load[0]:.2f} before, {after[0]:.2f} after"
            )
        ks = sorted(results)
        if len(ks) >= 2:
            first = results[ks[0]]
            for k in ks[1:]:
                ratio = results[k][0].trials_per_minute / first[0].trials_per_minute
                same = results[k][1] == first[1]
                print(
                    f"{k} vs {ks[0]} workers: {ratio:.2f}x throughput; rows identical apart "
                    f"from wall times: {same}"
                )
    finally:
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
