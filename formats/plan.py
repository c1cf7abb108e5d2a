"""A calibration plan folder: what ``triadcal plan`` writes (docs/calibrating-your-arm.md).

```
<plan>/
  campaign.yaml            # robot, sensor, tests (as a campaign's), plus a `plan:` block
  <test>.command.csv       # one per test: t,q1..qn, the commanded joint angles
  nominal.yaml             # the nominal model the plan was made for (triadcal-dh/1)
```

``campaign.yaml`` has every key of a campaign's (``triadcal-campaign/1``:
``robot.reference_counts`` is q_ref), so the logs of the tests, written as
``<test>.accel.csv`` and ``<test>.joints.csv`` next to it, make the folder a
campaign. The extra ``plan:`` block records the protocol, the margins of
q_ref and the predicted accuracy; readers keep and ignore it.

``<test>.command.csv``: header ``t,q1,...,qn``, then one row per controller
period: t in s from the start of the test, q_i in rad (the joint angle,
q_i = 2 pi counts_i / counts_per_revolution_i, so q_ref is
2 pi reference_counts / counts_per_revolution).
"""

from __future__ import annotations

import io
import os

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from triadcal.formats.atomic import write_bytes_atomic
from triadcal.formats.campaign import read_campaign_header
from triadcal.formats.campaign_data import CampaignHeader

CAMPAIGN_FORMAT = "triadcal-campaign/1"
COMMAND_SUFFIX = ".command.csv"


class PlanFormatError(ValueError):
    """A plan folder or command file is malformed; the message names the
    file, the line or key, and what was expected."""


def command_path(folder, test_name) -> str:
    """Path of a test's commanded trajectory."""
    return os.path.join(os.fspath(folder), f"{test_name}{COMMAND_SUFFIX}")


def write_command(path, t, q) -> None:
    """Write a commanded trajectory (atomically).

    Parameters
    ----------
    path : str
    t : ndarray, shape (N,)
        s from the start of the test, increasing.
    q : ndarray, shape (N, n)
        Commanded joint angles, rad.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[0] != t.size:
        raise ValueError(f"q has shape {q.shape}, expected ({t.size}, n)")
    names = ["t"] + [f"q{i}" for i in range(1, q.shape[1] + 1)]
    # Rounded to 1e-9 s and 1e-9 rad (far below a 400,000 counts/rev
    # encoder's 1.6e-5 rad), printed in the shortest form that reads back.
    columns = [np.round(t, 9)] + [np.round(q[:, i], 9) for i in range(q.shape[1])]
    table = pa.table([pa.array(c) for c in columns], names=names)
    buffer = io.BytesIO()
    buffer.write((",".join(names) + "\n").encode("ascii"))
    pacsv.write_csv(table, buffer, pacsv.WriteOptions(include_header=False, quoting_style="none"))
    write_bytes_atomic(path, buffer.getvalue())


def read_command(path, joints):
    """Read a commanded trajectory.

    Parameters
    ----------
    path : str
    joints : int
        n, the number of joint columns expected.

    Returns
    -------
    t : ndarray, shape (N,)
        s.
    q : ndarray, shape (N, n)
        rad.

    Raises
    ------
    PlanFormatError
        Missing file, wrong header, a field that is not a finite number,
        time that does not increase; the message names file, line, column.
    """
    name = os.path.basename(path)
    expected = ["t"] + [f"q{i}" for i in range(1, joints + 1)]
    if not os.path.exists(path):
        raise PlanFormatError(f"{name}: missing (expected the commanded trajectory of the test)")
    with open(path, "rb") as f:
        header = f.readline().decode("utf-8", errors="replace").strip().split(",")
    if header != expected:
        raise PlanFormatError(
            f"{name}: line 1: header {','.join(header)!r}, expected {','.join(expected)!r}"
        )
    try:
        table = pacsv.read_csv(
            path,
            convert_options=pacsv.ConvertOptions(
                column_types={h: pa.float64() for h in expected}, strings_can_be_null=False
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise PlanFormatError(f"{name}: {_first_bad_field(path, expected, exc)}") from None
    values = np.column_stack([table.column(h).to_numpy() for h in expected])
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise PlanFormatError(
            f"{name}: line {row + 2}, column {col + 1} ('{expected[col]}'): expected a finite "
            f"number, found {values[row, col]}"
        )
    if values.shape[0] < 2:
        raise PlanFormatError(f"{name}: fewer than two rows")
    steps = np.diff(values[:, 0])
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise PlanFormatError(
            f"{name}: line {row + 2}, column 1 ('t'): time {values[row, 0]} does not increase "
            f"(previous {values[row - 1, 0]})"
        )
    return values[:, 0], values[:, 1:]


def _first_bad_field(path, expected, exc) -> str:
    """Where the columnar parser failed, found by a line-by-line scan: the
    line, the column and what was expected."""
    with open(path, "rb") as f:
        for number, raw in enumerate(f, start=1):
            if number == 1:
                continue
            line = raw.decode("utf-8", errors="replace").rstrip("\r\n")
            if not line:
                continue
            fields = line.split(",")
            if len(fields) != len(expected):
                return f"line {number}: {len(fields)} fields, expected {len(expected)}"
            for col, text in enumerate(fields):
                try:
                    float(text)
                except ValueError:
                    return (
                        f"line {number}, column {col + 1} ('{expected[col]}'): expected a "
                        f"number, found {text!r}"
                    )
    return str(exc).replace("\n", " ")


def read_plan(folder) -> CampaignHeader:
    """``campaign.yaml`` of a plan folder (read as a campaign's, without the
    logs: :func:`triadcal.formats.campaign.read_campaign_header`).

    Raises
    ------
    triadcal.formats.campaign_errors.CampaignFormatError
        The message names the file, the line and the key.
    """
    return read_campaign_header(os.fspath(folder))
