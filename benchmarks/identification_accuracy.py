"""Accuracy and speed of the identification on a campaign with truth.yaml.

Usage::

    python -m benchmarks.identification_accuracy CAMPAIGN_DIR
    python -m benchmarks.identification_accuracy --synthetic OUT_DIR   # closed-form campaign

Prints one table, per joint and method (the whole-campaign fit
``campaign`` and the per-joint ``direct`` and paper's methods): the axis
error (mrad) and the point error (mm) against truth.yaml, the reported
standard deviations, error / std, the Cramer-Rao bound of the white noise
(``campaign`` only), the triad-to-encoder lag used (ms) and the wall time;
then RMS and max per method. The per-joint methods use the lag that
minimises the direct fit's residual; the paper's methods also run as in the
paper, with no lag ("-nolag").
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from triadcal.formats.campaign import read_campaign, write_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION
from triadcal.identification.identify import METHODS, IdentifyOptions, identify_campaign
from triadcal.identification.static.triad_calibration import (
    corrected_campaign,
    triad_correction_from_campaign,
)
from triadcal.kinematics.transforms import angle_between


def write_synthetic(folder, seed=0, steps=60, force=False):
    """A 7-joint closed-form campaign (QA700-like white noise, eq. 11 motion)."""
    from triadcal.identification.testing.synthetic import SyntheticProtocol, synthetic_campaign

    rng = np.random.default_rng(seed)
    g = 9.80665
    f0 = g * np.array([0.1, -0.15, 1.0]) / np.linalg.norm([0.1, -0.15, 1.0])
    lines = []
    for _ in range(7):
        while True:
            z = rng.standard_normal(3)
            z /= np.linalg.norm(z)
            if np.linalg.norm(np.cross(z, f0 / g)) > 0.5:  # gravity must see the axis
                break
        lines.append((z, rng.uniform(-0.8, 0.8, 3)))
    proto = SyntheticProtocol(n_steps=steps)
    robot, sensor, tests, truth = synthetic_campaign(
        lines, f0=f0, protocol=proto, noise_std_m_s2=0.8e-3, seed=seed
    )
    write_campaign(folder, robot, sensor, tests, truth, force=force, precision=EXACT_PRECISION)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", help="campaign folder (format triadcal-campaign/1) with truth.yaml")
    ap.add_argument(
        "--synthetic", action="store_true", help="first write a closed-form campaign there"
    )
    ap.add_argument(
        "--correct-triad",
        action="store_true",
        help="self-calibrate the triad's symmetric gain and bias first",
    )
    ap.add_argument(
        "--steps", type=int, default=60, help="static steps of 1 deg in the synthetic campaign"
    )
    ap.add_argument(
        "--max-other-joint-motion-counts",
        type=int,
        default=None,
        help="tolerate this much motion (counts) of the joints not under test",
    )
    args = ap.parse_args(argv)
    if args.synthetic:
        write_synthetic(args.campaign, steps=args.steps, force=True)
    t0 = time.perf_counter()
    checks = {}
    if args.max_other_joint_motion_counts is not None:
        checks["max_other_joint_motion_counts"] = args.max_other_joint_motion_counts
    cam = read_campaign(args.campaign, **checks)
    t_read = time.perf_counter() - t0
    if args.correct_triad:
        t0 = time.perf_counter()
        truth = cam.truth
        correction = triad_correction_from_campaign(cam)
        cam = corrected_campaign(cam, correction)
        cam.truth = truth
        print(
            f"triad self-calibration: {correction.n_windows} windows, residual "
            f"{1e3 * correction.residual_std:.3f} mm/s^2, {time.perf_counter() - t0:.2f} s"
        )
    if cam.truth is None:
        ap.error(f"{args.campaign}: no truth.yaml, nothing to compare against")
    print(f"campaign {args.campaign}: {len(cam.tests)} tests, read in {t_read:.2f} s")
    print(
        f"{'joint':>5} {'method':>24} {'axis mrad':>9} {'std':>7} {'err/std':>7} {'crlb':>7}"
        f" {'point mm':>9} {'std':>7} {'err/std':>7} {'crlb':>7} {'lag ms':>6} {'time s':>7}"
    )
    paper = [m for m in METHODS if m not in ("direct", "campaign")]
    runs = [(m, None) for m in METHODS] + [(m, 0.0) for m in paper]
    summary = []
    for method, delay in runs:
        t0 = time.perf_counter()
        estimates = identify_campaign(cam, method, IdentifyOptions(accel_delay_s=delay))
        wall = time.perf_counter() - t0
        label = method + ("-nolag" if delay == 0.0 else "")
        axis_err, point_err = [], []
        for e in estimates:
            tj = cam.truth.joint(e.joint)
            ea = angle_between(e.direction, tj.axis_direction)
            ep = float(np.linalg.norm(e.point - tj.axis_point))
            axis_err.append(ea)
            point_err.append(ep)
            fit = e.campaign_fit
            if fit is not None:
                ca = f"{1e3 * np.sqrt(np.trace(fit.direction_crlb[e.joint])):>7.4f}"
                cp = f"{1e3 * np.sqrt(np.trace(fit.point_crlb[e.joint])):>7.4f}"
            else:
                ca = cp = f"{'-':>7}"
            if e.std_withheld:  # the per-joint methods report no std
                astd = aratio = pstd = pratio = f"{'n/a':>7}"
            else:
                astd = f"{1e3 * e.direction_std_rad:>7.4f}"
                aratio = f"{ea / e.direction_std_rad:>7.2f}"
                pstd = f"{1e3 * e.point_std_m:>7.4f}"
                pratio = f"{ep / e.point_std_m:>7.2f}"
            print(
                f"{e.joint:>5} {label:>24} {1e3 * ea:>9.4f} {astd}"
                f" {aratio} {ca} {1e3 * ep:>9.4f}"
                f" {pstd} {pratio} {cp}"
                f" {1e3 * e.centre.delay_s:>6.2f} {e.wall_time_s:>7.3f}"
            )
        summary.append((label, axis_err, point_err, wall))
    print()
    print(
        f"{'method':>24} {'axis rms mrad':>13} {'max':>7} {'point rms mm':>12} {'max':>7}"
        f" {'time s':>7}"
    )
    for label, ea, ep, wall in summary:
        ea, ep = 1e3 * np.asarray(ea), 1e3 * np.asarray(ep)
        print(
            f"{label:>24} {np.sqrt(np.mean(ea**2)):>13.4f} {ea.max():>7.4f}"
            f" {np.sqrt(np.mean(ep**2)):>12.4f} {ep.max():>7.4f} {wall:>7.2f}"
        )


if __name__ == "__main__":
    main()
