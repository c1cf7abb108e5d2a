"""The CSV text of a campaign test's two logs (``<test>.accel.csv``,
``<test>.joints.csv``, ``docs/formats/campaign.md``) and the decimals written
per column; :mod:`triadcal.formats.campaign_table` reads them back.

Times in s, specific force in m/s^2 along the axes of the sensor frame S,
temperature in deg C, joint readings in integer encoder counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CsvPrecision:
    """Decimals written per column of the CSV files.

    Attributes
    ----------
    time_decimals : int or None
        Decimals of the time columns (s).
    accel_decimals : int or None
        Decimals of the specific force (m/s^2).
    temperature_decimals : int or None
        Decimals of the temperature (deg C).

    None writes 17 significant digits: every float64 reads back bit for bit.
    """

    time_decimals: int | None
    accel_decimals: int | None
    temperature_decimals: int | None


#: What the simulator writes (the default): times to 1 ms, the resolution of
#: its sample stamps (1 kHz encoders, 500 Hz triad); specific force to
#: 1 um/s^2, far below a 16-bit A/D step over +-50 m/s^2 (1.5 mm/s^2);
#: temperature to 0.1 mdeg C.
SIMULATOR_PRECISION = CsvPrecision(time_decimals=3, accel_decimals=6, temperature_decimals=4)
#: Every value read back exactly (synthetic campaigns with sub-millisecond
#: stamps, conversions of other logs).
EXACT_PRECISION = CsvPrecision(time_decimals=None, accel_decimals=None, temperature_decimals=None)


def _column_format(decimals) -> str:
    """printf format of a column: fixed ``decimals``, or 17 significant
    digits (every float64 read back exactly) when ``decimals`` is None."""
    return "%.17g" if decimals is None else f"%.{int(decimals)}f"


#: Most decimals a time column gets to write its stamps exactly.
MAX_TIME_DECIMALS = 9


def _time_format(t, decimals) -> str:
    """printf format of a time column: ``decimals`` (None: 17 significant
    digits), or more when that many would move a stamp, e.g. 4 for the
    0.5 ms stamps of a simulation at a 0.5 ms plant step (3 would round
    them to a non-uniform millisecond grid), at most ``MAX_TIME_DECIMALS``;
    a stamp within 1 ns of the written value counts as exact."""
    if decimals is None:
        return _column_format(None)
    t = np.asarray(t, dtype=float)
    d = int(decimals)
    while d < MAX_TIME_DECIMALS and t.size and np.max(np.abs(np.round(t, d) - t)) > 1e-9:
        d += 1
    return _column_format(d)


def accel_csv_text(t, accel, temperature=None, *, precision=SIMULATOR_PRECISION) -> str:
    """CSV text of a triad log.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s): the instant each sample describes.
    accel : array_like, shape (N, 3)
        Specific force (m/s^2) along the axes of S.
    temperature : array_like, shape (N,), optional
        Triad temperature (deg C); adds the ``temperature`` column.
    precision : CsvPrecision
        Decimals per column; the time column gets more when its stamps need
        them to be written exactly (up to ``MAX_TIME_DECIMALS``).
    """
    t = np.asarray(t, dtype=float)
    accel = np.asarray(accel, dtype=float)
    ft = _time_format(t, precision.time_decimals)
    fa = _column_format(precision.accel_decimals)
    if temperature is None:
        header, fmt = "t,ax,ay,az\n", f"{ft},{fa},{fa},{fa}\n"
        rows = np.column_stack([t, accel])
    else:
        fc = _column_format(precision.temperature_decimals)
        header, fmt = "t,ax,ay,az,temperature\n", f"{ft},{fa},{fa},{fa},{fc}\n"
        rows = np.column_stack([t, accel, np.asarray(temperature, dtype=float)])
    return header + "".join([fmt % tuple(r) for r in rows.tolist()])


def joints_csv_text(t, counts, *, precision=SIMULATOR_PRECISION) -> str:
    """CSV text of a joint-sensor log: t (s), then q1..qn as integer counts.

    Parameters
    ----------
    t : array_like, shape (M,)
        Sample times (s): the instant each reading describes.
    counts : array_like of int, shape (M, n)
        Encoder readings (counts) of all joints.
    precision : CsvPrecision
        Its ``time_decimals`` are used (more where needed, see
        ``accel_csv_text``).
    """
    counts = np.asarray(counts)
    if not np.issubdtype(counts.dtype, np.integer):
        raise TypeError("joint counts must be integers")
    n = counts.shape[1]
    header = "t," + ",".join(f"q{i}" for i in range(1, n + 1)) + "\n"
    fmt = _time_format(t, precision.time_decimals) + ",%d" * n + "\n"
    return header + "".join(
        [fmt % (a, *r) for a, r in zip(np.asarray(t, float).tolist(), counts.tolist())]
    )
