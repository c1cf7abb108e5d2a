"""A study's results on disk: one parquet file per finished trial, the
whole table ``results.parquet`` rebuilt from them, ``summary.md`` and the
figures.

Every file is written through a temporary file and a rename, so a study
killed at any moment leaves only whole files, and a trial is either
finished (its file exists) or missing.
"""

from __future__ import annotations

import io
import math
import os
import re

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from triadcal.formats.atomic import write_bytes_atomic, write_text_atomic

TRIALS_FOLDER = "trials"
RESULTS_FILE = "results.parquet"
SUMMARY_FILE = "summary.md"
FIGURES_FOLDER = "figures"

#: Columns every row has, first in the table.
BASE_COLUMNS = ("trial", "point", "replicate", "seed", "method")
_TRIAL_FILE = re.compile(r"^trial-(\d{6})\.parquet$")
# Per-joint measure columns: name_j<joint>.
_PER_JOINT = ("axis_error_mrad", "point_error_mm", "axis_std_mrad", "point_std_mm")
# Then these, in this order.
_AFTER_JOINTS = (
    "endpoint_rms_mm",
    "endpoint_max_mm",
    "orientation_rms_mrad",
    "orientation_max_mrad",
    "nominal_endpoint_rms_mm",
    "simulated_s",
    "simulate_wall_s",
    "identify_wall_s",
    "trial_wall_s",
    "warnings",
)


def trial_file(study_dir, index: int) -> str:
    """Path of trial ``index``'s row file in ``study_dir``."""
    return os.path.join(study_dir, TRIALS_FOLDER, f"trial-{index:06d}.parquet")


def finished_trials(study_dir) -> set[int]:
    """Indices of the trials whose row file exists; removes temporary files
    that a killed run left in the trials folder."""
    folder = os.path.join(study_dir, TRIALS_FOLDER)
    done = set()
    if not os.path.isdir(folder):
        return done
    for name in os.listdir(folder):
        m = _TRIAL_FILE.match(name)
        if m:
            done.add(int(m.group(1)))
        elif name.startswith(".tmp-"):
            os.unlink(os.path.join(folder, name))
    return done


def failed_trials(study_dir, indices) -> set[int]:
    """Those of the finished trials ``indices`` that have a row with an error."""
    failed = set()
    for i in indices:
        errors = pq.read_table(trial_file(study_dir, i), columns=["error"]).column("error")
        if any(e for e in errors.to_pylist()):
            failed.add(i)
    return failed


def _table_bytes(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def write_trial_rows(study_dir, index: int, rows: list[dict]) -> None:
    """Write one trial's rows (one dict per method) atomically."""
    os.makedirs(os.path.join(study_dir, TRIALS_FOLDER), exist_ok=True)
    write_bytes_atomic(trial_file(study_dir, index), _table_bytes(pa.Table.from_pylist(rows)))


def _column_order(names, design_keys) -> list[str]:
    def measure_key(name):
        m = re.match(r"^(.*)_j(\d+)$", name)
        if m and m.group(1) in _PER_JOINT:
            return (1, _PER_JOINT.index(m.group(1)), int(m.group(2)), name)
        if name in _AFTER_JOINTS:
            return (2, _AFTER_JOINTS.index(name), 0, name)
        return (0 if name == "error" else 3, 0, 0, name)

    first = [c for c in BASE_COLUMNS if c in names] + [k for k in design_keys if k in names]
    rest = sorted((n for n in names if n not in first), key=measure_key)
    return first + rest


def read_all_trials(study_dir, design_keys=(), methods=()) -> pa.Table | None:
    """Every finished trial's rows as one table, sorted by trial and method
    (in ``methods`` order), or None when no trial has finished."""
    folder = os.path.join(study_dir, TRIALS_FOLDER)
    indices = sorted(finished_trials(study_dir))
    if not indices:
        return None
    tables = [pq.read_table(os.path.join(folder, f"trial-{i:06d}.parquet")) for i in indices]
    table = pa.concat_tables(tables, promote_options="permissive")
    order = {m: k for k, m in enumerate(methods)}
    rows = table.to_pylist()
    rows.sort(key=lambda r: (r["trial"], order.get(r["method"], len(order)), r["method"]))
    table = pa.Table.from_pylist(rows, schema=table.schema)
    return table.select(_column_order(table.column_names, design_keys))


def write_results(study_dir, design_keys=(), methods=()) -> pa.Table | None:
    """Rebuild ``results.parquet`` atomically from the trial files; returns
    the table (None when no trial has finished)."""
    table = read_all_trials(study_dir, design_keys, methods)
    if table is not None:
        write_bytes_atomic(os.path.join(study_dir, RESULTS_FILE), _table_bytes(table))
    return table


# --- summary -----------------------------------------------------------------


def _values(rows, prefix) -> np.ndarray:
    """Every finite per-joint value of columns ``prefix_j*`` over ``rows``."""
    out = []
    for r in rows:
        for k, v in r.items():
            if k.startswith(prefix + "_j") and v is not None and math.isfinite(v):
                out.append(v)
    return np.asarray(out, dtype=float)


def _column(rows, name) -> np.ndarray:
    return np.asarray(
        [r[name] for r in rows if r.get(name) is not None and math.isfinite(r[name])], dtype=float
    )


def _stats(v: np.ndarray) -> tuple[float, float, float]:
    if v.size == 0:
        return (math.nan, math.nan, math.nan)
    return (float(np.mean(v)), float(np.std(v, ddof=1)) if v.size > 1 else 0.0, float(np.max(v)))


def group_summary(table: pa.Table, design_keys, methods) -> list[dict]:
    """Per design point and method: trial counts and (mean, std, max) of the
    per-joint axis error (mrad), point error (mm), their reported std, and
    the end-point RMS (mm) and max (mm), over the successful trials (std
    with ddof=1; per-joint measures pooled over joints and trials)."""
    rows = table.to_pylist()
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["point"], r["method"]), []).append(r)
    order = {m: k for k, m in enumerate(methods)}
    out = []
    for (point, method), members in sorted(
        groups.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 99))
    ):
        ok = [r for r in members if not r.get("error")]
        out.append(
            {
                "point": point,
                "method": method,
                "design": {k: members[0].get(k) for k in design_keys},
                "trials": len(members),
                "failed": len(members) - len(ok),
                "axis_error_mrad": _stats(_values(ok, "axis_error_mrad")),
                "point_error_mm": _stats(_values(ok, "point_error_mm")),
                "axis_std_mrad": _stats(_values(ok, "axis_std_mrad")),
                "point_std_mm": _stats(_values(ok, "point_std_mm")),
                "endpoint_rms_mm": _stats(_column(ok, "endpoint_rms_mm")),
                "endpoint_max_mm": _stats(_column(ok, "endpoint_max_mm")),
                "errors": sorted({r["error"] for r in members if r.get("error")}),
            }
        )
    return out


def _f(x, digits=3) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def summary_markdown(table: pa.Table, spec_dict: dict, design_keys, methods) -> str:
    """``summary.md``: the study's arguments, a table per design point and
    method, and the paper's Section 4 sentences (max and std of the axis
    and centre-of-rotation errors over the trials)."""
    groups = group_summary(table, design_keys, methods)
    lines = ["# Study summary", ""]
    lines.append(
        f"Scenario `{spec_dict['scenario']}`, {spec_dict['trials']} trials per design point, "
        f"study seed {spec_dict['seed']}, methods {', '.join(spec_dict['methods'])}"
        + (", triad self-calibrated" if spec_dict.get("correct_triad") else "")
        + "."
    )
    if spec_dict.get("set"):
        lines.append("Set: " + ", ".join(f"`{k}={v}`" for k, v in spec_dict["set"].items()) + ".")
    lines += [
        "",
        "Per-joint errors of the identified lines against the simulated truth (axis: angle "
        "between directions; point: distance between the points nearest the S0 origin), "
        "pooled over joints and successful trials, as mean / std / max; `reported std` is the "
        "mean of the methods' own standard deviations; end point: RMS over 1,000 random "
        "configurations of T(q_ref)^-1 T(q) per trial, then mean / std / max over trials "
        "(only when every joint was identified).",
        "",
    ]
    head = [*design_keys, "method", "trials ok/failed"]
    head += [
        "axis error [mrad]",
        "reported std [mrad]",
        "point error [mm]",
        "reported std [mm]",
        "end point RMS [mm]",
        "end point max [mm]",
    ]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))

    def mmm(g, key):
        m, s, x = g[key]
        return f"{_f(m)} / {_f(s)} / {_f(x)}"

    for g in groups:
        cells = [str(g["design"][k]) for k in design_keys]
        cells += [g["method"], f"{g['trials'] - g['failed']}/{g['failed']}"]
        cells += [
            mmm(g, "axis_error_mrad"),
            _f(g["axis_std_mrad"][0]),
            mmm(g, "point_error_mm"),
            _f(g["point_std_mm"][0]),
            mmm(g, "endpoint_rms_mm"),
            _f(g["endpoint_max_mm"][2]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "In the form of the paper's Section 4:", ""]
    for g in groups:
        where = ", ".join(f"{k}={g['design'][k]}" for k in design_keys)
        ok = g["trials"] - g["failed"]
        if ok == 0:
            lines.append(
                f"- `{g['method']}`{' (' + where + ')' if where else ''}: all {g['trials']} "
                "trials failed."
            )
            continue
        lines.append(
            f"- `{g['method']}`{' (' + where + ')' if where else ''}: on {ok} trials, axis "
            f"errors show a maximum of {_f(g['axis_error_mrad'][2], 2)} mrad and a standard "
            f"deviation of {_f(g['axis_error_mrad'][1], 2)} mrad; centre of rotation a maximum "
            f"of {_f(g['point_error_mm'][2], 2)} mm and a standard deviation of "
            f"{_f(g['point_error_mm'][1], 2)} mm."
        )
    lines += [
        "",
        "The paper (Section 4, 10 simulated trials, QA700): axis maximum 0.3 mrad, standard "
        "deviation 0.1 mrad; centre of rotation maximum 3 mm, standard deviation 2 mm.",
    ]
    failures = [(g, e) for g in groups for e in g["errors"]]
    if failures:
        lines += ["", "## Failed trials", ""]
        for g, e in failures:
            where = ", ".join(f"{k}={g['design'][k]}" for k in design_keys)
            lines.append(f"- `{g['method']}`{' (' + where + ')' if where else ''}: {e}")
    return "\n".join(lines) + "\n"


def write_summary(study_dir, table, spec_dict, design_keys, methods) -> str:
    """Write ``summary.md`` atomically; returns its path."""
    path = os.path.join(study_dir, SUMMARY_FILE)
    write_text_atomic(path, summary_markdown(table, spec_dict, design_keys, methods))
    return path


# --- figures -----------------------------------------------------------------


def _safe_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key)


def write_figures(study_dir, table: pa.Table, design_keys, methods) -> list[str]:
    """One PNG per varied key in ``STUDY/figures``: axis error (mrad), point
    error (mm) and end-point RMS (mm) against the key's values, mean with a
    std bar and the max as a cross, per method, pooled over the other keys.
    Returns the paths written."""
    if not design_keys:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in table.to_pylist() if not r.get("error")]
    folder = os.path.join(study_dir, FIGURES_FOLDER)
    os.makedirs(folder, exist_ok=True)
    measures = (
        ("axis_error_mrad", "axis error [mrad]", True),
        ("point_error_mm", "point error [mm]", True),
        ("endpoint_rms_mm", "end-point RMS [mm]", False),
    )
    paths = []
    for key in design_keys:
        values = []
        for r in table.to_pylist():
            if r[key] not in values:
                values.append(r[key])
        fig, axes = plt.subplots(1, len(measures), figsize=(4.2 * len(measures), 3.6))
        width = 0.8 / max(1, len(methods))
        for ax, (column, label, per_joint) in zip(axes, measures):
            for k, method in enumerate(methods):
                xs, means, stds, maxes = [], [], [], []
                for i, v in enumerate(values):
                    sel = [r for r in rows if r["method"] == method and r[key] == v]
                    data = _values(sel, column) if per_joint else _column(sel, column)
                    if data.size:
                        m, s, x = _stats(data)
                        xs.append(i + (k - (len(methods) - 1) / 2) * width)
                        means.append(m)
                        stds.append(s)
                        maxes.append(x)
                if xs:
                    ax.errorbar(xs, means, yerr=stds, fmt="o", capsize=3, label=method)
                    ax.plot(xs, maxes, "x", color=ax.lines[-1].get_color())
            if not ax.lines:
                ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
            ax.set_xlim(-0.5, len(values) - 0.5)
            ax.set_xticks(range(len(values)), [str(v) for v in values])
            ax.set_xlabel(key)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8, title="o mean, | std, x max", title_fontsize=7)
        fig.tight_layout()
        path = os.path.join(folder, f"error_vs_{_safe_name(key)}.png")
        tmp = os.path.join(folder, f".tmp-{os.path.basename(path)}")
        fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        os.replace(tmp, path)
        paths.append(path)
    return paths
