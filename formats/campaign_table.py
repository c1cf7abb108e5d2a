"""One data file of a campaign test (CSV, or Parquet with the same columns)
read into numpy columns, with the file's own line numbers for messages.

The CSV dialect of ``triadcal-campaign/1`` (``docs/formats/campaign.md``):
UTF-8 or ASCII text, a header line of column names, then one row a sample,
fields separated by commas, ``.`` as the decimal point, no quotes, numbers
written as ``-1.25``, ``3e-4`` or ``+7`` (spaces around a field are allowed),
LF or CR LF line ends, blank lines only at the end. Integer columns (joint
counts) hold integers; ``1000`` and ``1000.0`` are both accepted.

Clean files are parsed by ``pyarrow.csv`` (columnar, with explicit column
types so nothing is inferred); a file it refuses is scanned line by line to
report the first bad line and column exactly. A Parquet file
(``<test>.accel.parquet``, ``<test>.joints.parquet``) holds the same columns
with numeric types; its messages name rows (1-based) instead of lines.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np

from triadcal.formats.campaign_errors import CampaignFormatError

#: Bytes read to find the header line; a longer first line is refused.
MAX_HEADER_BYTES = 65536

#: The decimal number syntax of a field (after stripping spaces). NaN and
#: infinity parse too, and are then refused as non-finite with their line.
NUMBER_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.I)

_UTF8_BOM = b"\xef\xbb\xbf"


@dataclass
class Table:
    """The columns of one data file.

    Attributes
    ----------
    fname : str
        File name (no folder), for messages.
    header : list of str
        Column names in file order.
    columns : dict of str -> ndarray, shape (rows,)
        float64 columns, and int64 for the integer columns asked for.
    integers : (list of str, ndarray of shape (rows, k), int64)
        The integer columns' names in file order and the matrix (column-major)
        whose columns the integer entries of ``columns`` are views of.
    vectors : (list of str, ndarray of shape (rows, k), float64)
        The vector columns' names in the order asked for and the matrix
        (row-major) whose columns those entries of ``columns`` are views of.
    parquet : bool
        Whether the file is Parquet (messages name rows, not lines).

    The checks ask the same summaries of a column more than once (a column's
    extremes, the steps between time stamps): :meth:`extremes` and
    :meth:`steps` compute each once per table.
    """

    fname: str
    header: list
    columns: dict
    integers: tuple = ((), None)
    vectors: tuple = ((), None)
    parquet: bool = False
    _summaries: dict = field(default_factory=dict, repr=False, compare=False)

    def extremes(self, name):
        """(min, max) of column ``name`` (NaN when the column holds one),
        as numpy scalars of the column's type."""
        key = ("extremes", name)
        if key not in self._summaries:
            x = self.columns[name]
            self._summaries[key] = (x.min(), x.max())
        return self._summaries[key]

    def steps(self, name="t"):
        """``np.diff`` of column ``name`` (s for the time column), shape (rows - 1,)."""
        key = ("steps", name)
        if key not in self._summaries:
            self._summaries[key] = np.diff(self.columns[name])
        return self._summaries[key]

    def integer_matrix(self, names):
        """The integer columns ``names`` as one (rows, k) int64 array; no copy
        when they are all the file's integer columns in file order."""
        have, matrix = self.integers
        if list(names) == list(have) and matrix is not None:
            return matrix
        return np.column_stack([self.columns[n] for n in names]).astype(np.int64)

    def vector_matrix(self, names):
        """The float columns ``names`` as one (rows, k) float64 row-major
        array; no copy when they are the vector columns asked for, in order."""
        have, matrix = self.vectors
        if list(names) == list(have) and matrix is not None:
            return matrix
        return np.column_stack([self.columns[n] for n in names]).astype(np.float64)

    @property
    def rows(self) -> int:
        """Number of data rows."""
        return len(next(iter(self.columns.values())))

    def line(self, row) -> str:
        """Where data row ``row`` (0-based) is: ``line N`` of a CSV (the
        header is line 1) or ``row N`` (1-based) of a Parquet file."""
        return f"row {int(row) + 1}" if self.parquet else f"line {int(row) + 2}"

    def column(self, name) -> str:
        """``column K ('name')``, K 1-based in file order."""
        return f"column {self.header.index(name) + 1} ('{name}')"

    def at(self, row, name) -> str:
        """``fname: line N, column K ('name')``."""
        return f"{self.fname}: {self.line(row)}, {self.column(name)}"


def plain(x) -> str:
    """A number as plain text for messages: integers as integers, floats by
    ``repr`` of the Python float (never a numpy repr)."""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def _check_header(header, fname, required, optional):
    if header == [""]:
        raise CampaignFormatError(f"{fname}: line 1: expected a header line '{','.join(required)}'")
    for j, h in enumerate(header):
        if h not in required and h not in optional:
            raise CampaignFormatError(
                f"{fname}: line 1, column {j + 1}: unexpected column '{h}' "
                f"(expected {', '.join(list(required) + list(optional))})"
            )
        if header.index(h) != j:
            raise CampaignFormatError(
                f"{fname}: line 1, column {j + 1}: column '{h}' appears twice"
            )
    for r in required:
        if r not in header:
            raise CampaignFormatError(f"{fname}: line 1: missing required column '{r}'")


def _read_header(path, fname):
    """(header names, byte length of the header line incl. its newline)."""
    try:
        with open(path, "rb") as f:
            head = f.read(MAX_HEADER_BYTES)
    except FileNotFoundError:
        raise CampaignFormatError(
            f"{fname}: file not found in {os.path.dirname(path) or '.'}"
        ) from None
    except IsADirectoryError:
        raise CampaignFormatError(f"{fname}: is a folder, expected a file") from None
    nl = head.find(b"\n")
    if nl < 0 and len(head) == MAX_HEADER_BYTES:
        raise CampaignFormatError(f"{fname}: line 1: no end of the header line")
    line = head if nl < 0 else head[:nl]
    if line.startswith(_UTF8_BOM):
        line = line[len(_UTF8_BOM) :]
    try:
        text = line.decode("utf-8").rstrip("\r")
    except UnicodeDecodeError as exc:
        raise CampaignFormatError(
            f"{fname}: line 1: byte {exc.start} is not UTF-8 text; the file must be UTF-8 "
            f"(or ASCII) text"
        ) from None
    return [h.strip() for h in text.split(",")], (len(head) if nl < 0 else nl + 1)


def _to_numpy(chunked, out=None):
    """A pyarrow ChunkedArray as one numpy array (copied once), or written
    into ``out``."""
    if out is None:
        if chunked.num_chunks == 1:
            return np.ascontiguousarray(chunked.chunk(0).to_numpy())
        out = np.empty(len(chunked), dtype=chunked.type.to_pandas_dtype())
    k = 0
    for chunk in chunked.chunks:
        out[k : k + len(chunk)] = chunk.to_numpy()
        k += len(chunk)
    return out


@dataclass(frozen=True)
class _Layout:
    """Which columns of a file are integers (int64) and which go into the
    vector matrix (float64, e.g. the three axes of the triad)."""

    integer_columns: frozenset
    vector_columns: tuple

    def destinations(self, header, rows):
        """(dict of name -> empty array to fill, integers, vectors) for a
        Table: the integer columns are the contiguous columns of one
        column-major int64 matrix, the vector columns (when all are in the
        file) the columns of one row-major float64 matrix, so that each is
        filled from the parser without a second copy; other columns get
        their own array when converted (no entry)."""
        ints = [h for h in header if h in self.integer_columns]
        imatrix = np.empty((len(ints), rows), dtype=np.int64).T
        vecs = list(self.vector_columns) if set(self.vector_columns) <= set(header) else []
        vecs = [h for h in vecs if h not in self.integer_columns]
        vmatrix = np.empty((rows, len(vecs)), dtype=np.float64) if vecs else None
        dest = {h: imatrix[:, k] for k, h in enumerate(ints)}
        dest.update({h: vmatrix[:, k] for k, h in enumerate(vecs)})
        return dest, (ints, imatrix), (vecs, vmatrix)


def _arrow_columns(path, header, layout, threads):
    """(columns, integers, vectors) parsed by pyarrow.csv (see
    :meth:`_Layout.destinations`), or None if it refuses the file. Each
    column's pyarrow buffers are released as soon as its numpy copy exists."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    types = {h: pa.int64() if h in layout.integer_columns else pa.float64() for h in header}
    try:
        table = pcsv.read_csv(
            path,
            read_options=pcsv.ReadOptions(skip_rows=1, column_names=header, use_threads=threads),
            parse_options=pcsv.ParseOptions(quote_char=False, ignore_empty_lines=False),
            convert_options=pcsv.ConvertOptions(
                column_types=types,
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return None
    dest, integers, vectors = layout.destinations(header, table.num_rows)
    chunked = dict(zip(header, table.columns))
    del table  # the columns alone now hold the buffers
    out = {h: _to_numpy(chunked.pop(h), dest.get(h)) for h in header}
    return out, integers, vectors


def _scan_columns(path, fname, header, layout):
    """Exact line-by-line parse; raises at the first bad line and column."""
    with open(path, "rb") as f:
        data = f.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise CampaignFormatError(
            f"{fname}: line {line}: byte {exc.start} (0x{data[exc.start]:02x}) is not UTF-8 "
            f"text; the file must be UTF-8 (or ASCII) text"
        ) from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    while len(lines) > 1 and lines[-1].strip() == "":
        lines.pop()  # blank lines at the end
    ncol = len(header)
    values = np.empty((max(0, len(lines) - 1), ncol))
    for k, line in enumerate(lines[1:]):
        lineno = k + 2
        fields = line.rstrip("\r").split(",")
        if line.strip() == "":
            raise CampaignFormatError(
                f"{fname}: line {lineno}: empty line (blank lines are allowed only at the end)"
            )
        if len(fields) != ncol:
            raise CampaignFormatError(
                f"{fname}: line {lineno}: expected {ncol} comma-separated fields "
                f"({','.join(header)}), found {len(fields)}"
            )
        for j, fstr in enumerate(fields):
            s = fstr.strip()
            if not NUMBER_RE.fullmatch(s):
                raise CampaignFormatError(
                    f"{fname}: line {lineno}, column {j + 1} ('{header[j]}'): "
                    f"expected a number, found {s!r}"
                )
            values[k, j] = float(s)
    out = {}
    dest, integers, vectors = layout.destinations(header, values.shape[0])
    for j, h in enumerate(header):
        col = values[:, j]
        if h in layout.integer_columns:
            finite = np.isfinite(col)
            frac = ~finite | (col != np.round(col)) | (np.abs(col) >= 2.0**63)
            if frac.any():
                row = int(np.flatnonzero(frac)[0])
                raise CampaignFormatError(
                    f"{fname}: line {row + 2}, column {j + 1} ('{h}'): "
                    f"expected an integer count, found {plain(col[row])}"
                )
        if h in dest:
            dest[h][:] = col
            out[h] = dest[h]
        else:
            out[h] = col.copy()
    return out, integers, vectors


def read_csv_table(
    path, required, optional=(), integer_columns=(), *, vector_columns=(), threads=True
):
    """Read a campaign CSV file.

    Parameters
    ----------
    path : str
        The CSV file.
    required : sequence of str
        Column names that must be present.
    optional : sequence of str
        Column names that may be present.
    integer_columns : sequence of str
        Columns that must hold integers (returned as int64).
    vector_columns : sequence of str
        float64 columns also returned as one (rows, k) matrix, in this order
        (:meth:`Table.vector_matrix`), when all of them are in the file.
    threads : bool
        Let pyarrow parse the file in several threads (False when the caller
        reads several files at once in its own threads).

    Returns
    -------
    Table
        float64 columns (int64 for ``integer_columns``), NaN and infinity
        included: the caller checks values.

    Raises
    ------
    CampaignFormatError
        Missing file or column, unknown or repeated column, no data rows,
        a line with the wrong number of fields, a field that is not a number
        or not an integer, bytes that are not UTF-8. The message names the
        file, line (header = line 1) and column.
    """
    fname = os.path.basename(path)
    header, header_bytes = _read_header(path, fname)
    _check_header(header, fname, required, optional)
    if os.path.getsize(path) <= header_bytes:
        raise CampaignFormatError(f"{fname}: no data rows after the header")
    layout = _Layout(frozenset(integer_columns), tuple(vector_columns))
    parsed = _arrow_columns(path, header, layout, threads)
    if parsed is None:
        parsed = _scan_columns(path, fname, header, layout)
    columns, integers, vectors = parsed
    if len(columns[header[0]]) == 0:
        raise CampaignFormatError(f"{fname}: no data rows after the header")
    return Table(fname=fname, header=header, columns=columns, integers=integers, vectors=vectors)


def read_parquet_table(path, required, optional=(), integer_columns=(), *, vector_columns=()):
    """Read a campaign Parquet file with the columns of its CSV counterpart.

    Parameters and result as :func:`read_csv_table`; numeric column types
    only (integer columns must be integers, or floats with integral values).
    Messages name rows (1-based).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    fname = os.path.basename(path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise CampaignFormatError(f"{fname}: not a readable Parquet file ({exc})") from None
    header = list(table.column_names)
    for j, h in enumerate(header):
        if h not in required and h not in optional:
            raise CampaignFormatError(
                f"{fname}: column {j + 1}: unexpected column '{h}' "
                f"(expected {', '.join(list(required) + list(optional))})"
            )
    for r in required:
        if r not in header:
            raise CampaignFormatError(f"{fname}: missing required column '{r}'")
    if table.num_rows == 0:
        raise CampaignFormatError(f"{fname}: no data rows")
    columns = {}
    layout = _Layout(frozenset(integer_columns), tuple(vector_columns))
    dest, integers, vectors = layout.destinations(header, table.num_rows)
    for j, h in enumerate(header):
        col = table.column(h)
        if not (pa.types.is_integer(col.type) or pa.types.is_floating(col.type)):
            raise CampaignFormatError(
                f"{fname}: column {j + 1} ('{h}'): expected a numeric column, found type {col.type}"
            )
        if col.null_count:
            row = int(np.flatnonzero(col.is_null().to_numpy(zero_copy_only=False))[0])
            raise CampaignFormatError(
                f"{fname}: row {row + 1}, column {j + 1} ('{h}'): expected a number, found null"
            )
        values = col.to_numpy()
        if h in integer_columns:
            if not np.issubdtype(values.dtype, np.integer):
                frac = ~np.isfinite(values) | (values != np.round(values))
                frac |= np.abs(values) >= 2.0**63
                if frac.any():
                    row = int(np.flatnonzero(frac)[0])
                    raise CampaignFormatError(
                        f"{fname}: row {row + 1}, column {j + 1} ('{h}'): "
                        f"expected an integer count, found {plain(values[row])}"
                    )
        if h in dest:
            dest[h][:] = values
            values = dest[h]
        else:
            values = np.ascontiguousarray(values, dtype=np.float64)
        columns[h] = values
    return Table(
        fname=fname,
        header=header,
        columns=columns,
        integers=integers,
        vectors=vectors,
        parquet=True,
    )


def read_table(
    folder, stem, required, optional=(), integer_columns=(), *, vector_columns=(), threads=True
):
    """Read ``<stem>.csv`` or ``<stem>.parquet`` from ``folder`` (one of the
    two must exist, not both); ``vector_columns`` and ``threads`` as
    :func:`read_csv_table` (Parquet files are read in pyarrow's threads)."""
    csv = os.path.join(folder, f"{stem}.csv")
    parquet = os.path.join(folder, f"{stem}.parquet")
    if os.path.exists(parquet):
        if os.path.exists(csv):
            raise CampaignFormatError(
                f"{stem}.csv and {stem}.parquet: both exist in {folder}; keep one"
            )
        return read_parquet_table(
            parquet, required, optional, integer_columns, vector_columns=vector_columns
        )
    return read_csv_table(
        csv, required, optional, integer_columns, vector_columns=vector_columns, threads=threads
    )
