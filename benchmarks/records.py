"""The benchmarks' output files: one JSON record per measurement, in
``benchmarks/results/``, from which ``python -m benchmarks.report`` writes
docs/results.md.

A record holds a title, the command that made it, the machine (CPU, cores,
memory, Python, numpy's BLAS kernel), the load average (read by the
benchmark before it runs, or said as text), the date (UTC), a table (header
and rows of text) and notes. Records are written through a temporary file
and a rename.
"""

from __future__ import annotations

import datetime
import json
import os
import platform

from triadcal.formats.atomic import write_text_atomic

RESULTS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
RECORD_FORMAT = "triadcal-benchmark-record/1"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gib() -> float | None:
    try:
        with open("/proc/meminfo", encoding="utf-8") as f:
            kib = int(f.readline().split()[1])
        return round(kib / 2**20, 1)
    except (OSError, ValueError, IndexError):
        return None


def _blas_kernel() -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return os.environ.get("OPENBLAS_CORETYPE", "") or "unknown"
    import numpy  # noqa: F401  (loads numpy's BLAS for threadpoolctl to see)

    kernels = {i.get("architecture") for i in threadpool_info() if i.get("architecture")}
    return ",".join(sorted(kernels)) or "unknown"


def machine() -> str:
    """One line naming this machine: CPU model, cores, memory, Python, BLAS kernel."""
    memory = _memory_gib()
    return (
        f"{_cpu_model()}, {os.cpu_count()} cores, "
        + (f"{memory} GiB, " if memory else "")
        + f"Python {platform.python_version()}, BLAS kernel {_blas_kernel()}"
    )


def load() -> str:
    """The 1, 5 and 15 minute load averages, as text."""
    try:
        return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average unknown"


def write_record(name: str, *, title: str, command: str, header, rows, notes=(), load_text=None):
    """Writes ``benchmarks/results/NAME.json``: ``title``, ``command`` (the
    command line that made the figures), this machine, the load (text: read
    with `load` before the measurement; default: now), the date, the table
    (``header``: column names; ``rows``: lists of text) and ``notes``
    (lines). Returns the path."""
    record = {
        "format": RECORD_FORMAT,
        "name": name,
        "title": title,
        "command": command,
        "machine": machine(),
        "load": load_text or load(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "header": [str(h) for h in header],
        "rows": [[str(c) for c in row] for row in rows],
        "notes": [str(n) for n in notes],
    }
    os.makedirs(RESULTS_DIR, exist_ok=True)
    path = os.path.join(RESULTS_DIR, f"{name}.json")
    write_text_atomic(path, json.dumps(record, indent=1) + "\n")
    return path


def read_records(folder: str = RESULTS_DIR) -> list[dict]:
    """Every record of ``folder``, sorted by name; a file that is not a
    record is a ValueError naming it."""
    out = []
    for fname in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        if not fname.endswith(".json"):
            continue
        path = os.path.join(folder, fname)
        with open(path, encoding="utf-8") as f:
            record = json.load(f)
        if record.get("format") != RECORD_FORMAT:
            raise ValueError(f"{path}: not a {RECORD_FORMAT} file")
        out.append(record)
    return out
