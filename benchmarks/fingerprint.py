"""The behaviour's fingerprint: the bytes of seeded campaigns and the
numbers of every method's calibration.json, to show that a refactoring
changed nothing.

    python -m benchmarks.fingerprint OUT [--write FILE] [--compare FILE]

Simulates the ``quick`` and ``default`` scenarios (their own seeds) into
OUT, takes the SHA-256 of every campaign file, identifies each campaign with
every method and keeps calibration.json. ``--write FILE`` saves that as
JSON; ``--compare FILE`` prints, against a saved fingerprint, the campaign
files whose bytes differ and the largest difference of any number in any
calibration.json (the refactoring target: none, and at most 1e-12).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys

from triadcal.diagrams.campaign_runner import run_campaign
from triadcal.diagrams.scenario import load_scenario
from triadcal.formats.atomic import write_text_atomic
from triadcal.identification.calibrate import calibrate, write_calibration_folder
from triadcal.identification.identify import METHODS

SCENARIOS = ("quick", "default")


def _sha256(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def fingerprint(out: str) -> dict:
    """{scenario: {"files": {name: sha256}, "calibrations": {method: dict}}}."""
    result = {}
    for name in SCENARIOS:
        folder = os.path.join(out, name)
        run_campaign(load_scenario(name), folder, force=True, progress=False)
        files = {f: _sha256(os.path.join(folder, f)) for f in sorted(os.listdir(folder))}
        calibrations = {}
        for method in METHODS:
            cal = os.path.join(out, f"{name}-{method}")
            write_calibration_folder(calibrate(folder, method=method), cal, force=True, plots=False)
            with open(os.path.join(cal, "calibration.json"), encoding="utf-8") as f:
                calibrations[method] = json.load(f)
        result[name] = {"files": files, "calibrations": calibrations}
    return result


def _numbers(value, path=""):
    """(path, number) of every number in a JSON value."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path, float(value)


def compare(old: dict, new: dict) -> int:
    """Prints the differences; returns 0 when bytes match and numbers agree to 1e-12."""
    worst, bad = 0.0, 0
    for name in SCENARIOS:
        a, b = old[name], new[name]
        for f in sorted(set(a["files"]) | set(b["files"])):
            if a["files"].get(f) != b["files"].get(f):
                print(f"{name}/{f}: bytes differ")
                bad += 1
        for method in METHODS:
            x = dict(_numbers(a["calibrations"][method]))
            y = dict(_numbers(b["calibrations"][method]))
            if set(x) != set(y):
                print(f"{name} {method}: the calibration.json keys differ")
                bad += 1
                continue
            diff = max((abs(x[k] - y[k]) for k in x), default=0.0)
            worst = max(worst, diff)
            print(f"{name} {method}: largest difference {diff:.3g}")
    print(f"largest difference of any number: {worst:.3g}; files or keys differing: {bad}")
    return 0 if bad == 0 and worst <= 1e-12 else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="folder for the campaigns and calibrations")
    parser.add_argument("--write", help="save the fingerprint as JSON")
    parser.add_argument("--compare", help="a saved fingerprint to compare with")
    args = parser.parse_args(argv)
    new = fingerprint(args.out)
    if args.write:
        write_text_atomic(args.write, json.dumps(new, indent=1, sort_keys=True) + "\n")
        print(f"wrote {args.write}")
    if args.compare:
        with open(args.compare, encoding="utf-8") as f:
            return compare(json.load(f), new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
