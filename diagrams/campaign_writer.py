"""Write a campaign folder (format ``triadcal-campaign/1``, see
``formats/campaign.md``): campaign.yaml, one accel and one joints CSV per
test, and truth.yaml computed from the simulated true robot.

Every file is written through a temporary file and a rename
(``kinematics.atomic_io``); the runner builds the whole folder under a
temporary name and renames it last, so a half-written campaign never looks
complete.
"""

from __future__ import annotations

import os

import numpy as np
import yaml

from kinematics.atomic_io import write_text_atomic
from kinematics.lines import joint_lines_in_s0

CAMPAIGN_FORMAT = "triadcal-campaign/1"
TRUTH_FORMAT = "triadcal-truth/1"


def accel_csv_text(t, accel, temperature=None) -> str:
    """CSV text of a triad log: t (s), ax, ay, az (m/s^2, specific force in
    S), and temperature (deg C) when given."""
    t = np.asarray(t, dtype=float)
    accel = np.asarray(accel, dtype=float)
    if temperature is None:
        header, fmt = "t,ax,ay,az\n", "%.3f,%.6f,%.6f,%.6f\n"
        rows = np.column_stack([t, accel])
    else:
        header, fmt = "t,ax,ay,az,temperature\n", "%.3f,%.6f,%.6f,%.6f,%.4f\n"
        rows = np.column_stack([t, accel, temperature])
    return header + "".join([fmt % tuple(r) for r in rows.tolist()])


def joints_csv_text(t, counts) -> str:
    """CSV text of a joint-sensor log: t (s), then q1..qn as integer counts."""
    counts = np.asarray(counts)
    if not np.issubdtype(counts.dtype, np.integer):
        raise TypeError("joint counts must be integers")
    n = counts.shape[1]
    header = "t," + ",".join(f"q{i}" for i in range(1, n + 1)) + "\n"
    fmt = "%.3f" + ",%d" * n + "\n"
    return header + "".join(
        [fmt % (a, *r) for a, r in zip(np.asarray(t, float).tolist(), counts.tolist())]
    )


def write_test_files(folder, name, *, t_accel, accel, temperature, t_joints, counts) -> None:
    """Write ``<name>.accel.csv`` and ``<name>.joints.csv`` into ``folder``."""
    write_text_atomic(
        os.path.join(folder, f"{name}.accel.csv"), accel_csv_text(t_accel, accel, temperature)
    )
    write_text_atomic(os.path.join(folder, f"{name}.joints.csv"), joints_csv_text(t_joints, counts))


def campaign_dict(
    *,
    robot_name,
    counts_per_revolution,
    reference_counts,
    sensor_name,
    percussion_offset_m,
    percussion_offset_std_m,
    local_gravity_m_s2,
    tests,
    extra=None,
) -> dict:
    """campaign.yaml content; ``tests`` is a list of (name, joint, kind)."""
    data = {
        "format": CAMPAIGN_FORMAT,
        "robot": {
            "name": robot_name,
            "joints": len(reference_counts),
            "counts_per_revolution": [int(c) for c in counts_per_revolution],
            "reference_counts": [int(c) for c in reference_counts],
        },
        "sensor": {
            "name": sensor_name,
            "percussion_offset_m": float(percussion_offset_m),
            "percussion_offset_std_m": float(percussion_offset_std_m),
            "local_gravity_m_s2": float(local_gravity_m_s2),
        },
        "tests": [{"name": n, "joint": int(j), "kind": k} for n, j, k in tests],
    }
    if extra:
        data.update(extra)
    return data


def truth_dict(true_model, q_ref, percussion_offset_m) -> dict:
    """truth.yaml content: each joint's line in S0 of ``true_model`` at its
    true reference angles ``q_ref`` (rad), and the true percussion offset (m)."""
    lines = joint_lines_in_s0(true_model, q_ref)
    return {
        "format": TRUTH_FORMAT,
        "joints": [
            {
                "joint": i,
                "axis_direction": [float(x) for x in line.direction],
                "axis_point": [float(x) for x in line.point],
            }
            for i, line in enumerate(lines, start=1)
        ],
        "percussion_offset_m": float(percussion_offset_m),
    }


def write_yaml(path, data) -> None:
    """Write ``data`` as YAML (atomically)."""
    write_text_atomic(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
