"""A plan rehearsed: ``triadcal plan`` with its default options, then
``triadcal simulate --plan`` of every test and ``triadcal identify``.

    python -m benchmarks.plan_rehearsal OUT [--record NAME]
    python -m benchmarks.plan_rehearsal OUT --reuse [--record NAME]

Writes OUT/plan, OUT/campaign and identifies the campaign; ``--reuse``
identifies an OUT/campaign rehearsed before (the plan and the simulation
are skipped). Prints per joint the line's error against the simulated truth
(mrad, mm) and the end point's RMS error over 1,000 configurations in the
joint ranges, and the wall time of each step; ``--record NAME`` also writes
them to ``benchmarks/results/NAME.json`` (``python -m benchmarks.report``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from benchmarks.records import load, write_record
from triadcal.cli import main as triadcal_main
from triadcal.identification.calibrate import calibrate


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="folder for the plan and the rehearsed campaign")
    parser.add_argument("--reuse", action="store_true", help="identify OUT/campaign only")
    parser.add_argument("--record", help="write benchmarks/results/RECORD.json")
    args = parser.parse_args(argv)
    plan, campaign = os.path.join(args.out, "plan"), os.path.join(args.out, "campaign")
    walls = {}
    before = load()
    if not args.reuse:
        for name, words in (
            ("plan", ["plan", "--out", plan, "--force"]),
            ("simulate", ["simulate", "--plan", plan, "--out", campaign, "--quiet", "--force"]),
        ):
            t0 = time.perf_counter()
            if triadcal_main(words) != 0:
                print(f"plan_rehearsal: triadcal {name} failed", file=sys.stderr)
                return 1
            walls[name] = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = calibrate(campaign)
    walls["identify"] = time.perf_counter() - t0
    header = ["joint", "axis error [mrad]", "point error [mm]"]
    rows = [
        [str(e.joint), f"{1e3 * e.axis_error_rad:.4f}", f"{1e3 * e.point_error_m:.4f}"]
        for e in result.errors
    ]
    end = result.validation.position
    rows.append(["end point RMS [mm]", "", f"{end.rms:.4f}"])
    notes = [f"{k}: {v:.0f} s wall" for k, v in walls.items()]
    notes.append(f"{len(result.campaign.tests)} tests rehearsed; method {result.method}")
    print("\n".join("  ".join(r) for r in [header, *rows]))
    print("\n".join(notes))
    if args.record:
        path = write_record(
            args.record,
            title="A plan rehearsed: triadcal plan (defaults), simulate --plan, identify",
            command=f"python -m benchmarks.plan_rehearsal OUT{' --reuse' if args.reuse else ''}",
            header=header,
            rows=rows,
            notes=notes,
            load_text=f"{before} before the run",
        )
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
