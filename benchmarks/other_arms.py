"""Accuracy and honesty of the default identification on arms other than the
shipped Sarcos-like one.

Usage::

    python -m benchmarks.other_arms OUT_DIR [--trials N] [--arms parallel-234,vertical-1] [--reuse]

Two 7-joint arms of standard DH tables (``ARMS``), each simulated with the
``default`` scenario's rig (QA700 triad instance, deflecting held joints):

* ``parallel-234``: joints 2, 3 and 4 about parallel axes (as in many
  six-joint industrial arms), the base laid on its side as the shipped arm's;
* ``vertical-1``: the same arm standing upright, joint 1 about the vertical,
  so its static test turns gravity not at all and its axis comes from the
  dynamic test alone.

Trial k draws its true robot from the nominal table with seed k
(``triadcal.kinematics.sarcos.true_robot``'s DH errors), the triad instance k and the
noise seed k; it is identified (``triadcal identify`` with the arm's nominal
model) and compared with its truth. Prints per arm the RMS axis and point
errors, the RMS of error / reported std (over all lines and per joint), the
end point's RMS over 1,000 configurations and the warnings; trial folders
stay in OUT_DIR.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

import numpy as np

from triadcal.diagrams.campaign_runner import run_campaign
from triadcal.diagrams.scenario import load_scenario
from triadcal.formats.dh_model import save_model
from triadcal.identification.calibrate import calibrate
from triadcal.kinematics.sarcos import nominal_model, true_robot
from triadcal.systems.triaxial_accelerometer_params import TriadPreset

DEG = math.pi / 180.0

#: Per arm: (a m, alpha rad, d m) of joints 1-7 (standard DH, joint i about
#: z_(i-1)), whether the base stands upright (frame 0's z up) instead of on
#: its side (the shipped arm's base), and q_ref (deg). Assumed link sizes of
#: a mid-size arm; alpha_2 = alpha_3 = 0 makes z_1, z_2, z_3 parallel.
_PARALLEL_234 = [
    (0.0, 90 * DEG, 0.0),
    (0.40, 0.0, 0.0),
    (0.35, 0.0, 0.12),
    (0.0, 90 * DEG, 0.10),
    (0.0, -90 * DEG, 0.10),
    (0.0, 90 * DEG, 0.0),
    (0.0, 0.0, 0.10),
]
#: q_ref (deg, assumption): every axis at least 60 deg from the vertical on
#: the side-laid base (joint 1 vertical on the upright one).
_Q_REF_DEG = [10.0, -40.0, 60.0, -30.0, 40.0, 30.0, -20.0]
ARMS = {
    "parallel-234": (_PARALLEL_234, False),
    "vertical-1": (_PARALLEL_234, True),
}


def nominal_arm(name):
    """The nominal DHModel of arm ``name``: its DH table, joint ranges of
    +-120 deg (assumption), and the shipped arm's encoders, tool (the 0.5 m
    handle) and, unless upright, base."""
    table, upright = ARMS[name]
    shipped = nominal_model()
    joints = tuple(
        dataclasses.replace(
            j, a=a, alpha=alpha, d=d, theta_offset=0.0, range=(-120 * DEG, 120 * DEG)
        )
        for j, (a, alpha, d) in zip(shipped.joints, table)
    )
    base = tuple(map(tuple, np.eye(4))) if upright else shipped.base
    return dataclasses.replace(shipped, joints=joints, base=base, name=name)


def run_trial(name, seed, out_dir, reuse=False):
    """Simulate and identify trial ``seed`` of arm ``name`` in ``out_dir``:
    the CalibrationResult. ``reuse``: identify a campaign an earlier run left
    there again instead of simulating it anew (the same campaign: the
    simulation is seeded)."""
    folder = os.path.join(out_dir, f"{name}-{seed:03d}")
    os.makedirs(folder, exist_ok=True)
    nominal = nominal_arm(name)
    true_file = os.path.join(folder, "true.yaml")
    save_model(
        dataclasses.replace(true_robot(seed, nominal=nominal), name=f"{name}-true-{seed}"),
        true_file,
    )
    scenario = dataclasses.replace(
        load_scenario("default"),
        name=name,
        true_model_file=true_file,
        q_ref_deg=list(_Q_REF_DEG),
        triad=TriadPreset("qa700", instance_seed=seed),
        seed=seed,
    )
    campaign = os.path.join(folder, "campaign")
    if not (reuse and os.path.isfile(os.path.join(campaign, "campaign.yaml"))):
        run_campaign(scenario, campaign, progress=False, force=True)
    return calibrate(campaign, nominal=nominal)


def _rms(values):
    v = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(v * v))) if v.size else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="folder for the trials' campaigns and models")
    ap.add_argument("--trials", type=int, default=5, help="trials per arm (seeds 1..N)")
    ap.add_argument("--arms", default=",".join(ARMS), help="comma-separated arms of ARMS")
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="identify the campaigns an earlier run left in OUT again (after a change to the "
        "identification) instead of simulating them anew",
    )
    args = ap.parse_args(argv)
    for name in args.arms.split(","):
        t0 = time.perf_counter()
        ea, ep, ra, rp, end, warned, per_joint = [], [], [], [], [], [], {}
        for seed in range(1, args.trials + 1):
            result = run_trial(name, seed, args.out, args.reuse)
            std = {e.joint: e for e in result.estimates}
            for err in result.errors:
                e = std[err.joint]
                ea.append(err.axis_error_rad)
                ep.append(err.point_error_m)
                ra.append(err.axis_error_rad / e.direction_std_rad)
                rp.append(err.point_error_m / e.point_std_m)
                per_joint.setdefault(err.joint, []).append((ra[-1], rp[-1]))
            if result.validation is not None:
                end.append(result.validation.position.rms)  # mm
            warned += [f"trial {seed}: {w}" for w in result.warnings]
        print(
            f"{name}: {args.trials} trials, {len(ea)} lines, {time.perf_counter() - t0:.0f} s; "
            f"RMS error axes {1e3 * _rms(ea):.4f} mrad (max {1e3 * max(ea):.4f}), points "
            f"{1e3 * _rms(ep):.4f} mm (max {1e3 * max(ep):.4f}); RMS error/std axes "
            f"{_rms(ra):.2f}, points {_rms(rp):.2f}; end point RMS {np.mean(end):.4f} mm "
            f"(mean over {len(end)} trials)"
        )
        print(
            "    per joint error/std (axis, point): "
            + ", ".join(
                f"{j}: {_rms([a for a, _ in v]):.2f} {_rms([p for _, p in v]):.2f}"
                for j, v in sorted(per_joint.items())
            )
        )
        for w in warned:
            print(f"    warning, {w}")


if __name__ == "__main__":
    main()
