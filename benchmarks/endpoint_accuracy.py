"""End-point accuracy of the calibrated arm for each centre-of-rotation
method, beside the nominal model and the paper's estimate.

    python -m benchmarks.endpoint_accuracy [CAMPAIGN_DIR] [--scenario default] [--seed 0]

Without CAMPAIGN_DIR the scenario is simulated into a temporary folder first.
Prints, per method, the end-point position error (mm) and orientation error
(mrad) of T(q_ref)^-1 T(q) against the simulated truth over 1,000 random
configurations (RMS, median, max), and the identification time; with
``--span-deg S``, over 1,000 configurations drawn uniformly within +-S deg
of q_ref (within the joint ranges) instead of over the whole ranges. The paper
(Canepa et al., Section 6) estimated a cumulative end-point error of 15 mm
for its experiment. Target (the project's issue): `direct` end-point RMS
<= 1 mm on the default campaign.
"""

import argparse
import os
import shutil
import sys
import tempfile
import time

import numpy as np

from triadcal.identification.calibrate import calibrate, truth_model
from triadcal.identification.identify import METHODS
from triadcal.identification.validation import validate

PAPER_ENDPOINT_ERROR_MM = 15.0  # Canepa et al., Section 6


def _within_span(result, span_deg, count=1000, seed=0):
    """The validation over configurations within +-span_deg of q_ref."""
    cam = result.campaign
    truth = truth_model(cam, result.nominal)
    ref = np.asarray(cam.robot.reference_counts, dtype=np.int64)
    cpr = np.asarray(cam.robot.counts_per_revolution, dtype=float)
    span = np.round(np.deg2rad(span_deg) * cpr / (2 * np.pi)).astype(np.int64)
    rng = np.random.default_rng(seed)
    counts = ref + rng.integers(-span, span, size=(count, ref.size), endpoint=True)
    lo = np.ceil(truth.ranges[:, 0] * cpr / (2 * np.pi)).astype(np.int64)
    hi = np.floor(truth.ranges[:, 1] * cpr / (2 * np.pi)).astype(np.int64)
    counts = np.clip(counts, lo, hi)
    return validate(result.dh.model, truth, ref, nominal=result.nominal, counts=counts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "campaign", nargs="?", help="campaign folder with truth.yaml (default: simulate)"
    )
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--correct-triad", action="store_true")
    parser.add_argument("--span-deg", type=float, help="configurations within +-S deg of q_ref")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated methods")
    args = parser.parse_args()
    tmp = None
    folder = args.campaign
    if folder is None:
        from triadcal.diagrams.campaign_runner import run_campaign
        from triadcal.diagrams.scenario import load_scenario, with_overrides

        tmp = tempfile.mkdtemp(prefix="triadcal-endpoint-")
        folder = os.path.join(tmp, "campaign")
        run_campaign(with_overrides(load_scenario(args.scenario), seed=args.seed), folder)
    rows = []
    nominal = None
    for method in args.methods.split(","):
        start = time.perf_counter()
        result = calibrate(folder, method=method, correct_triad=args.correct_triad)
        wall = time.perf_counter() - start
        v = result.validation
        if v is not None and args.span_deg is not None:
            v = _within_span(result, args.span_deg)
        if v is None:
            print("the campaign has no truth.yaml (or not every joint): nothing to compare with")
            return 2
        nominal = v
        rows.append((method, v.position, v.orientation, wall))
    print(f"campaign {folder}: end-point pose error over {len(nominal.counts)} configurations")
    print(
        f"{'model':<20} {'pos rms':>8} {'median':>8} {'max':>8} [mm]  "
        f"{'ori rms':>8} {'median':>8} {'max':>8} [mrad]  time [s]"
    )
    for method, p, o, wall in rows:
        print(
            f"{method:<20} {p.rms:8.3f} {p.median:8.3f} {p.max:8.3f}       "
            f"{o.rms:8.3f} {o.median:8.3f} {o.max:8.3f}  {wall:8.1f}"
        )
    p, o = nominal.nominal_position, nominal.nominal_orientation
    print(
        f"{'nominal (uncalib.)':<20} {p.rms:8.3f} {p.median:8.3f} {p.max:8.3f}       "
        f"{o.rms:8.3f} {o.median:8.3f} {o.max:8.3f}"
    )
    print(f"{'paper (estimate)':<20} {PAPER_ENDPOINT_ERROR_MM:8.1f}")
    if tmp:
        shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
