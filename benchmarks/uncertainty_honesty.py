"""Is the reported uncertainty a promise? RMS of error / reported std over trials.

Usage::

    python -m benchmarks.uncertainty_honesty --synthetic 100        # closed-form trials
    python -m benchmarks.uncertainty_honesty --synthetic 100 --parallel  # joints 2-4 parallel
    python -m benchmarks.uncertainty_honesty --synthetic 100 --parallel --joints 6
    python -m benchmarks.uncertainty_honesty --study STUDY_DIR      # a triadcal study
    python -m benchmarks.uncertainty_honesty --campaigns STUDY_DIR/campaigns  # identified again

``--synthetic N`` runs N closed-form campaigns (identification/testing/synthetic_triad.py:
rigid rotation about one line at a time, no simulator) of four (``--joints``) random joint
lines, each read by a triad drawn within QA700-like tolerances (Canepa et
al., Table 1: bias 80 mm/s^2, residual scale 200 ppm, second order
4.8e-6 s^2/m; a symmetric misalignment of up to 1 mrad, assumption), with d
drawn from the prior 18.2 +- 0.25 mm, a lag of 0.2-1 ms (assumption) and
0.5 mm/s^2 white noise (the paper's environmental noise, sec. 4), and
identifies each with the default ``campaign`` method. ``--study`` reads the
per-joint errors and reported standard deviations of every trial of a
study's results.parquet (``triadcal study``); ``--campaigns`` identifies
every simulated campaign of a folder again with the current code (a study
run with ``--keep-campaigns``, after a change to the identification).

Prints, for axes and for points, the RMS over trials and joints of
error / std (an honest std gives 1; the target is 0.8-1.25), the same
against the white-noise Cramer-Rao bound (synthetic trials), and the RMS
errors themselves. For a 2-D error e with covariance C, E|e|^2 = trace(C),
so |e| / sqrt(trace C) has an RMS of 1.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from triadcal.formats.campaign_data import Campaign
from triadcal.identification.identify import identify_campaign
from triadcal.identification.testing.synthetic import SyntheticProtocol
from triadcal.identification.testing.synthetic_triad import distorted_campaign
from triadcal.kinematics.transforms import angle_between

G = 9.80665
PROTOCOL = SyntheticProtocol(
    n_steps=30, settle_s=1.0, collect_s=1.0, settle_amplitude_m_s2=0.0, rest_s=1.0, f0_hz=0.25
)


def _random_lines(rng, f0, n=4, parallel=False):
    """n random lines; with ``parallel``, lines 2..4 share one direction (an
    arm whose joints 2, 3 and 4 are parallel)."""
    lines = []
    while len(lines) < n:
        z = rng.standard_normal(3)
        z /= np.linalg.norm(z)
        if parallel and 2 <= len(lines) <= 3:
            z = lines[1][0]
        if np.linalg.norm(np.cross(z, f0 / G)) < 0.6:  # gravity must see the axis
            continue
        p = rng.uniform(-0.6, 0.6, 3)
        p -= (p @ z) * z
        if np.linalg.norm(p) > 0.2:  # the triad well away from the axis
            lines.append((z, p))
    return lines


def synthetic_trial(seed, parallel=False, joints=4):
    """One closed-form trial of ``joints`` random lines: (axis ratios, point
    ratios, axis crlb ratios, point crlb ratios, axis errors rad, point
    errors m) per joint, and the fit's warnings; with ``parallel``, joints
    2-4 parallel."""
    rng = np.random.default_rng(seed)
    f0 = rng.standard_normal(3)
    f0 = G * f0 / np.linalg.norm(f0)
    sym = rng.uniform(-1, 1, (3, 3)) * 0.5e-3
    gain = np.eye(3) + (sym + sym.T) / 2 + np.diag(rng.uniform(-2e-4, 2e-4, 3))
    triad = dict(
        gain=gain,
        second_order=rng.uniform(-4.8e-6, 4.8e-6, 3),
        bias=rng.uniform(-0.08, 0.08, 3),
    )
    d = 0.0182 + 0.00025 * rng.standard_normal()
    lines = _random_lines(rng, f0, n=joints, parallel=parallel)
    robot, sensor, tests, truth = distorted_campaign(
        lines,
        f0=f0,
        d=d,
        triad=triad,
        noise_std=0.5e-3,
        seed=seed,
        lag_s=rng.uniform(0.0002, 0.001),
        protocol=PROTOCOL,
    )
    sensor.percussion_offset_m = 0.0182  # the prior, not the truth
    cam = Campaign(
        path=f"trial {seed}", robot=robot, sensor=sensor, tests=tests, truth=truth, raw={}
    )
    out = []
    estimates = identify_campaign(cam, "campaign")
    for e in estimates:
        tj = truth.joint(e.joint)
        fit = e.campaign_fit
        ea = angle_between(e.direction, tj.axis_direction)
        ep = float(np.linalg.norm(e.point - tj.axis_point))
        out.append(
            (
                ea / e.direction_std_rad,
                ep / e.point_std_m,
                ea / np.sqrt(np.trace(fit.direction_crlb[e.joint])),
                ep / np.sqrt(np.trace(fit.point_crlb[e.joint])),
                ea,
                ep,
            )
        )
    return out, estimates[0].campaign_fit.warnings


def _rms(values):
    v = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(v * v)))


def _ratio_text(value) -> str:
    return f"{value:.2f}" if np.isfinite(value) else "n/a"


def _rms_finite(values):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return _rms(v) if v.size else float("nan")


def from_study(folder):
    """RMS error / std per method over a study's trials and joints, per joint
    too, and the RMS errors themselves (axis mrad, point mm, end point mm)."""
    import pyarrow.parquet as pq

    table = pq.read_table(os.path.join(folder, "results.parquet")).to_pydict()
    methods = np.asarray(table["method"])
    joints = sorted(int(c.rsplit("_j", 1)[1]) for c in table if c.startswith("axis_error_mrad_j"))
    for method in sorted(set(methods)):
        rows = methods == method
        ra, rp, ea, ep, per_joint = [], [], [], [], []
        for j in joints:
            col = {k: np.asarray(table[f"{k}_j{j}"], dtype=float)[rows] for k in _STUDY_COLUMNS}
            a = col["axis_error_mrad"] / col["axis_std_mrad"]
            p = col["point_error_mm"] / col["point_std_mm"]
            per_joint.append((j, _rms_finite(a), _rms_finite(p)))
            ra += list(a)
            rp += list(p)
            ea += list(col["axis_error_mrad"])
            ep += list(col["point_error_mm"])
        ra = [v for v in ra if np.isfinite(v)]
        rp = [v for v in rp if np.isfinite(v)]
        ea = [v for v in ea if np.isfinite(v)]
        ep = [v for v in ep if np.isfinite(v)]
        end = np.asarray(table["endpoint_rms_mm"], dtype=float)[rows]
        end = end[np.isfinite(end)]
        axes = f"{_rms(ra):.3f}" if ra else "withheld"
        points = f"{_rms(rp):.3f}" if rp else "withheld"
        print(
            f"{method:>20}: {int(rows.sum())} trials, {len(ea)} joints, RMS error/std "
            f"axes {axes}, points {points}; RMS error axes {_rms(ea):.4f} mrad, "
            f"points {_rms(ep):.4f} mm; end point RMS {np.mean(end):.4f} mm (mean over "
            f"{end.size} trials)"
        )
        print(
            "    per joint error/std (axis, point): "
            + ", ".join(f"{j}: {_ratio_text(a)} {_ratio_text(p)}" for j, a, p in per_joint)
        )


_STUDY_COLUMNS = ("axis_error_mrad", "axis_std_mrad", "point_error_mm", "point_std_mm")


def _identify_again(folder):
    """(folder, per-joint (joint, axis error rad, axis std rad, point error
    m, point std m), end point RMS mm or nan, warnings) of one simulated
    campaign identified with the current default method; None where the
    reader refuses it."""
    from triadcal.formats.campaign_errors import CampaignFormatError
    from triadcal.identification.calibrate import calibrate

    try:
        result = calibrate(folder)
    except CampaignFormatError:
        return None
    std = {e.joint: e for e in result.estimates}
    rows = [
        (
            err.joint,
            err.axis_error_rad,
            std[err.joint].direction_std_rad,
            err.point_error_m,
            std[err.joint].point_std_m,
        )
        for err in result.errors
    ]
    end = result.validation.position.rms if result.validation is not None else float("nan")
    return folder, rows, end, list(result.warnings)


def from_campaigns(folder, workers):
    """Every campaign folder directly under ``folder`` (simulated: with its
    truth.yaml, on the shipped arm; a study's ``campaigns/`` kept with
    ``--keep-campaigns``) identified again with the current code: the same
    figures as :func:`from_study`."""
    from concurrent.futures import ProcessPoolExecutor

    folders = sorted(
        os.path.join(folder, name)
        for name in os.listdir(folder)
        if os.path.isfile(os.path.join(folder, name, "campaign.yaml"))
    )
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = list(pool.map(_identify_again, folders))
    done = [r for r in results if r is not None]
    rows = [row for _, trial, _, _ in done for row in trial]
    ra = [a / sa for _, a, sa, _, _ in rows]
    rp = [p / sp for _, _, _, p, sp in rows]
    end = [e for _, _, e, _ in done if np.isfinite(e)]
    print(
        f"{len(folders)} campaigns, {len(done)} identified ({len(folders) - len(done)} refused "
        f"by the reader), {len(rows)} joints, {time.perf_counter() - t0:.0f} s; RMS error/std "
        f"axes {_rms(ra):.3f}, points {_rms(rp):.3f}; RMS error axes "
        f"{1e3 * _rms([r[1] for r in rows]):.4f} mrad, points "
        f"{1e3 * _rms([r[3] for r in rows]):.4f} mm; end point RMS {np.mean(end):.4f} mm "
        f"(mean over {len(end)} trials)"
    )
    joints = sorted({r[0] for r in rows})
    print(
        "    per joint error/std (axis, point): "
        + ", ".join(
            f"{j}: {_rms([r[1] / r[2] for r in rows if r[0] == j]):.2f} "
            f"{_rms([r[3] / r[4] for r in rows if r[0] == j]):.2f}"
            for j in joints
        )
    )
    warned = [(f, w) for f, _, _, ws in done for w in ws]
    print(f"    warnings: {len(warned)} in {len({f for f, _ in warned})} campaigns")
    for f, w in warned:
        print(f"    {os.path.basename(f)}: {w}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", type=int, metavar="N", help="run N closed-form trials")
    ap.add_argument("--study", help="a triadcal study folder (results.parquet)")
    ap.add_argument(
        "--campaigns",
        help="a folder of simulated campaigns (a study's campaigns/) to identify again",
    )
    ap.add_argument("--workers", type=int, default=2, help="processes for --campaigns")
    ap.add_argument("--seed", type=int, default=0, help="first trial's seed")
    ap.add_argument(
        "--parallel", action="store_true", help="synthetic trials with joints 2-4 parallel"
    )
    ap.add_argument("--joints", type=int, default=4, help="lines of a synthetic trial")
    args = ap.parse_args(argv)
    if args.study:
        from_study(args.study)
        return
    if args.campaigns:
        from_campaigns(args.campaigns, args.workers)
        return
    n = args.synthetic or 100
    t0 = time.perf_counter()
    trials = [synthetic_trial(args.seed + k, args.parallel, args.joints) for k in range(n)]
    rows = [r for trial_rows, _ in trials for r in trial_rows]
    a = np.array(rows)
    kind = " (joints 2-4 parallel)" if args.parallel else ""
    print(
        f"{n} closed-form trials of {args.joints} joints{kind}, {len(rows)} joints, "
        f"{time.perf_counter() - t0:.0f} s"
    )
    print(f"axes:   RMS error/std {_rms(a[:, 0]):.3f}, error/CRLB {_rms(a[:, 2]):.3f}, ", end="")
    print(f"RMS error {1e3 * _rms(a[:, 4]):.4f} mrad")
    print(f"points: RMS error/std {_rms(a[:, 1]):.3f}, error/CRLB {_rms(a[:, 3]):.3f}, ", end="")
    print(f"RMS error {1e3 * _rms(a[:, 5]):.4f} mm")
    warned = [w for _, ws in trials for w in ws]
    print(
        f"trials with warnings: {sum(1 for _, ws in trials if ws)} of {n} "
        f"(did not converge: {sum('did not converge' in w for w in warned)}, "
        f"gain hardly told: {sum('hardly tells' in w for w in warned)})"
    )


if __name__ == "__main__":
    main()
