"""``triadcal study`` end to end on Dask: a study killed mid-way and rerun
runs only the missing trials with no duplicate rows; 1 and 2 workers give
the same rows; a failing design point is recorded and does not stop it.

Short trials: the quick scenario's joint 1 only, 2 replicates of 2 design
points, one of which (a single static step: too few still positions for
an axis) fails in identification.
"""

import math
import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
from support import ROOT as SUPPORT_ROOT

from triadcal.study import run_study
from triadcal.study_results import RESULTS_FILE, TRIALS_FOLDER
from triadcal.study_spec import StudySpec

ROOT = str(SUPPORT_ROOT)
ARGS = [
    "--scenario",
    "quick",
    "--set",
    "joints=[1]",
    "--vary",
    "static.max_steps=1,3",
    "--trials",
    "2",
    "--methods",
    "direct,encoder-velocity",
]
SPEC = StudySpec(
    scenario="quick",
    trials=2,
    methods=["direct", "encoder-velocity"],
    set={"joints": "[1]"},
    vary={"static.max_steps": ["1", "3"]},
)
N_TRIALS = 4


def _rows(folder):
    """results.parquet rows without the wall times, NaN as None."""
    rows = pq.read_table(os.path.join(folder, RESULTS_FILE)).to_pylist()
    return [
        {
            k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in r.items()
            if not k.endswith("wall_s")
        }
        for r in rows
    ]


def _trial_files(folder):
    trials = os.path.join(folder, TRIALS_FOLDER)
    if not os.path.isdir(trials):
        return {}
    return {
        name: open(os.path.join(trials, name), "rb").read()
        for name in os.listdir(trials)
        if name.endswith(".parquet")
    }


def test_killed_study_resumes_and_matches_one_worker(tmp_path):
    killed = str(tmp_path / "killed")
    env = dict(os.environ, PYTHONPATH=ROOT)
    cmd = [sys.executable, "-m", "triadcal", "study", *ARGS, "--workers", "1", "--quiet"]
    proc = subprocess.Popen(
        [*cmd, "--out", killed],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not _trial_files(killed) and time.monotonic() < deadline:
            assert proc.poll() is None, "the study ended before it could be killed"
            time.sleep(0.05)
        # Kill the client and its cluster (scheduler, nanny, worker) at once.
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    before = _trial_files(killed)
    assert 1 <= len(before) < N_TRIALS

    outcome = run_study(SPEC, killed, workers=2, progress=False)
    assert outcome.already_done == len(before)
    assert outcome.ran == N_TRIALS - len(before)
    after = _trial_files(killed)
    assert len(after) == N_TRIALS
    # Finished trials were not run again.
    assert all(after[name] == data for name, data in before.items())
    rows = _rows(killed)
    assert sorted((r["trial"], r["method"]) for r in rows) == sorted(
        (t, m) for t in range(N_TRIALS) for m in SPEC.methods
    )
    assert not os.path.exists(os.path.join(killed, ".scratch"))
    assert os.path.exists(os.path.join(killed, "summary.md"))
    assert os.path.exists(os.path.join(killed, "figures", "error_vs_static.max_steps.png"))

    # Rerun when complete: nothing runs, nothing changes.
    again = run_study(SPEC, killed, workers=1, progress=False)
    assert again.ran == 0 and _rows(killed) == rows

    # The failing design point is recorded, the other is measured.
    for r in rows:
        if r["static.max_steps"] == 1:
            assert r["error"].startswith("identify: ")
        else:
            assert r["error"] == ""
            # Against the simulated truth: within the paper's simulated
            # maxima (Section 4: 0.3 mrad axis, 3 mm centre of rotation),
            # with a margin for the short quick test.
            assert 0 < r["axis_error_mrad_j1"] < 1.0
            assert 0 < r["point_error_mm_j1"] < 3.0

    # One worker, uninterrupted, with the campaigns kept: the same rows.
    one = str(tmp_path / "one")
    outcome = run_study(SPEC, one, workers=1, progress=False, keep_campaigns=True)
    assert outcome.ran == N_TRIALS and outcome.failed == 2
    assert _rows(one) == rows
    kept = sorted(os.listdir(os.path.join(one, "campaigns")))
    assert kept == [f"trial-{i:06d}" for i in range(N_TRIALS)]
    assert os.path.exists(os.path.join(one, "campaigns", "trial-000003", "campaign.yaml"))

    # --retry-failed runs the two failed trials again (and they fail again).
    retried = run_study(SPEC, one, workers=1, progress=False, retry_failed=True)
    assert (retried.already_done, retried.ran, retried.failed) == (2, 2, 2)
    assert _rows(one) == rows
