"""Numeric tables with named columns: CSV reading, validation and byte-stable writing.

A :class:`Table` holds columns of equal length under their documented names (units in the
name: ``time_s``, ``lat_deg``, ``mag_x_nT``). Readers validate: a missing file, a folder,
binary or non-UTF-8 data, another delimiter, a missing header or required column, ragged rows,
non-numeric, empty, NaN or infinite values in required columns, physically absurd values
(fields beyond +-200 000 nT, latitudes beyond the poles) and times that do not increase
strictly raise :class:`~asvsim.errors.LogFormatError` naming the file, the column and the
first bad row. A UTF-8 BOM and CRLF line ends are read as usual.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import LogFormatError
from asvsim.io import atomic_open

#: Largest magnitude accepted in a magnetic-field column (``*_nT``). Earth's main field is below
#: 70 000 nT everywhere (about 67 000 nT near the south magnetic pole) and a vessel's distortion
#: adds at most a few 10 000 nT at a hull-mounted sensor; a value beyond 200 000 nT is a unit or
#: parsing error (a reading in pT, or a sentinel like 1e30), not a field.
MAX_FIELD_NT = 2.0e5
#: Accepted ranges of position columns, degrees (longitudes east, either -180..180 or 0..360).
COLUMN_RANGES = {"lat_deg": (-90.0, 90.0), "lon_deg": (-180.0, 360.0)}
#: Columns that must increase strictly from row to row.
TIME_COLUMNS = ("time_s",)
_SNIFF_BYTES = 8192


def column_range(name: str) -> tuple[float, float] | None:
    """The accepted [lo, hi] of column ``name`` (None: any finite value)."""
    if name in COLUMN_RANGES:
        return COLUMN_RANGES[name]
    if name.endswith("_nT"):
        return (-MAX_FIELD_NT, MAX_FIELD_NT)
    return None


def read_text(path: str | os.PathLike, what: str = "file", error: type = LogFormatError) -> str:
    """The UTF-8 text of ``path`` (a UTF-8 BOM dropped); ``error`` (LogFormatError), one line,
    for a missing path, a folder, binary data or text in another encoding."""
    path = Path(path)
    if path.is_dir():
        raise error(f"{path}: is a folder, expected a {what}")
    if not path.exists():
        raise error(f"{path}: no such file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    if b"\x00" in data[:_SNIFF_BYTES]:
        raise error(f"{path}: binary data (NUL bytes), expected a UTF-8 text {what}")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise error(
            f"{path}: line {line}: byte 0x{data[exc.start]:02x} is not UTF-8; asvsim reads UTF-8 text"
        ) from None
    return text


def _delimiter_hint(header_line: str) -> str:
    for sep, name in ((";", "semicolon"), ("\t", "tab")):
        if header_line.count(sep) > header_line.count(","):
            return f"the header looks {name}-delimited; asvsim reads comma-separated CSV"
    return ""


def _num(v: float) -> str:
    return f"{float(v):g}"


def read_table(path: str | os.PathLike, required: tuple[str, ...] = ()) -> dict[str, NDArray]:
    """Read a numeric CSV with a header row into ``{column: float array}`` (file order kept).

    The file must be UTF-8 text (a BOM is dropped; LF or CRLF line ends), comma-separated.

    Parameters
    ----------
    path : path-like
        CSV file with a header row.
    required : tuple of str
        Columns that must be present and hold finite numbers in every row.

    Returns
    -------
    dict of str to ndarray
        One float64 array per column; non-numeric cells of optional columns become NaN.

    Raises
    ------
    LogFormatError
        One line naming the file, and the row and column where there is one: a missing file, a
        folder, binary or non-UTF-8 data, another delimiter, a missing header or required
        column, ragged rows, a required column with a non-numeric, empty, NaN or infinite
        value, a value outside its column's range (:func:`column_range`: latitudes in
        [-90, 90], longitudes in [-180, 360], ``*_nT`` within +-:data:`MAX_FIELD_NT`), or a
        ``time_s`` column that does not increase strictly.
    """
    path = Path(path)
    text = read_text(path, "CSV file")
    fast = _read_plain_numeric(path, text, required)
    if fast is not None:
        return fast
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise LogFormatError(f"{path}: empty file, expected a header row") from None
    except csv.Error as exc:
        raise LogFormatError(f"{path}: line 1: not CSV ({exc})") from None
    hint = _delimiter_hint(text.splitlines()[0] if text else "")
    try:
        rows = [r for r in reader if r and any(c.strip() for c in r)]
    except csv.Error as exc:
        raise LogFormatError(f"{path}: line {reader.line_num}: not CSV ({exc})") from None
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise LogFormatError(f"{path}: duplicate column(s) {', '.join(dup)}")
    missing = [c for c in required if c not in header]
    if missing:
        if hint:
            raise LogFormatError(f"{path}: {hint}")
        raise LogFormatError(f"{path}: missing column(s) {', '.join(missing)}")
    for i, r in enumerate(rows):
        if len(r) != len(header):
            raise LogFormatError(f"{path}: row {i + 2} has {len(r)} fields, the header has {len(header)}")
    if not rows:
        raise LogFormatError(f"{path}: no data rows")
    cols = list(zip(*rows, strict=True))
    out: dict[str, NDArray] = {}
    for name, raw in zip(header, cols, strict=True):
        vals = np.empty(len(raw))
        for j, cell in enumerate(raw):
            try:
                vals[j] = float(cell) if cell.strip() else np.nan
            except ValueError:
                if name in required:
                    raise LogFormatError(
                        f"{path}: column {name}, row {j + 2}: {cell.strip()!r} is not a number"
                    ) from None
                vals[j] = np.nan
        if name in required and not np.all(np.isfinite(vals)):
            j = int(np.flatnonzero(~np.isfinite(vals))[0])
            what = (
                "empty value" if not raw[j].strip()
                else "NaN value" if np.isnan(vals[j])
                else f"infinite value ({raw[j].strip()})"
            )  # fmt: skip
            raise LogFormatError(f"{path}: column {name}, row {j + 2}: {what}")
        _check_values(path, name, vals)
        out[name] = vals
    return out


def _check_values(path: Path, name: str, vals: NDArray) -> None:
    """The range and time-order checks of :func:`read_table` on one parsed column."""
    bounds = column_range(name)
    if bounds is not None:
        lo, hi = bounds
        bad = np.isinf(vals) | (np.isfinite(vals) & ((vals < lo) | (vals > hi)))
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise LogFormatError(
                f"{path}: column {name}, row {j + 2}: {_num(vals[j])} is outside [{_num(lo)}, {_num(hi)}]"
            )
    if name in TIME_COLUMNS and np.all(np.isfinite(vals)) and len(vals) > 1:
        step = np.diff(vals)
        if np.any(step <= 0):
            j = int(np.flatnonzero(step <= 0)[0]) + 1
            raise LogFormatError(
                f"{path}: column {name}, row {j + 2}: {_num(vals[j])} does not follow "
                f"{_num(vals[j - 1])} of the row before; times must increase strictly "
                "(sort the file, and remove duplicate rows)"
            )


def _parse_numeric(body: str, header: list[str]) -> NDArray:
    """The rows of ``body`` as a float array by a C parser: pandas' (installed with xarray),
    else numpy's ``loadtxt``. Empty cells, text, ragged rows raise ValueError or warn."""
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - pandas comes with xarray
        return np.loadtxt(io.StringIO(body), delimiter=",", comments=None, ndmin=2, dtype=float)
    df = pd.read_csv(
        io.StringIO(body),
        header=None,
        names=header,
        index_col=False,
        dtype=float,
        na_filter=False,
        engine="c",
    )
    return df.to_numpy(dtype=float)


def _read_plain_numeric(path: Path, text: str, required: tuple[str, ...]) -> dict[str, NDArray] | None:
    """The columns of a CSV whose every cell is a plain number, parsed by a C reader
    (:func:`_parse_numeric`; a 360 000-row attitude stream in 0.2 s instead of the row loop's 3 s),
    or None when the file is anything else: a quoted or non-numeric cell, an empty cell,
    a ragged row, a header problem or a value the checks refuse. :func:`read_table` then
    reads it with its row loop, which names the problem (or accepts it) exactly as before."""
    import warnings

    first, _, body = text.partition("\n")
    header = [h.strip() for h in first.split(",")]
    if '"' in first or len(set(header)) != len(header) or any(c not in header for c in required):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a parser warning (extra fields, no rows) refuses the file
            a = _parse_numeric(body, header)
    except (ValueError, Warning):
        return None
    if a.shape[0] == 0 or a.shape[1] != len(header):
        return None
    out = {name: np.ascontiguousarray(a[:, k]) for k, name in enumerate(header)}
    if any(not np.all(np.isfinite(out[c])) for c in required):
        return None  # the row loop names the cell and what it holds
    try:
        for name, vals in out.items():
            _check_values(path, name, vals)
    except LogFormatError:
        return None
    return out


def write_table(
    path: str | os.PathLike,
    columns: Mapping[str, ArrayLike],
    fmt: str = "%.10g",
    formats: Mapping[str, str] | None = None,
) -> None:
    """Write ``{column: array}`` as a CSV with a header row, atomically.

    Values are written with ``fmt`` (a printf format), or with ``formats[name]`` for the
    columns it names (e.g. ``{"time_unix_s": "%.6f"}``: a Unix time keeps its microseconds,
    which %.10g would round to seconds); integer-valued columns whose dtype is an integer are
    written as integers, string columns (e.g. ISO 8601 ``time_utc``) as they are. The output is
    byte-identical for equal inputs.
    """
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    n = {len(a) for a in arrays}
    if len(n) > 1:
        raise ValueError(f"columns have different lengths: {sorted(n)}")
    per = dict(formats or {})
    fmts = [
        per.get(name, "%d" if np.issubdtype(a.dtype, np.integer) else "%s" if a.dtype.kind in "US" else fmt)
        for name, a in zip(names, arrays, strict=True)
    ]
    line = ",".join(fmts) + "\n"
    rows = zip(*(a.tolist() for a in arrays), strict=True)  # Python scalars: as numpy ones, faster
    with atomic_open(path, "w", newline="") as f:
        f.write(",".join(names) + "\n")
        f.writelines(map(line.__mod__, rows))


class Table:
    """Named numeric columns of equal length (a minimal, dependency-free data frame).

    Parameters
    ----------
    columns : mapping of str to array_like
        The columns, in order. Integer columns keep their dtype (written as integers); every
        other column is stored as float64.
    source : str
        Where the table came from (a path, or ``"memory"``), used in error messages.

    Column access is by name (``table["time_s"]``), ``len(table)`` is the number of rows,
    ``list(table)`` the column names (as a pandas DataFrame iterates), and ``table.columns`` the
    underlying dict. Subclasses name their :attr:`required` columns, checked finite on creation.
    """

    #: Columns that must be present and finite in every row.
    required: ClassVar[tuple[str, ...]] = ()

    def __init__(self, columns: Mapping[str, ArrayLike], source: str = "memory") -> None:
        self.source = str(source)
        missing = [c for c in self.required if c not in columns]
        if missing:
            raise LogFormatError(f"{self.source}: missing column(s) {', '.join(missing)}")
        cols = {str(k): self._as_column(v) for k, v in columns.items()}
        lengths = {len(v) for v in cols.values()}
        if len(lengths) > 1:
            raise LogFormatError(f"{self.source}: columns have different lengths {sorted(lengths)}")
        for c in self.required:
            bad = ~np.isfinite(cols[c])
            if bad.any():
                j = int(np.flatnonzero(bad)[0])
                raise LogFormatError(f"{self.source}: column {c}, row {j + 2}: NaN value")
        self.columns: dict[str, NDArray] = cols

    @staticmethod
    def _as_column(values: ArrayLike) -> NDArray:
        a = np.asarray(values)
        if a.ndim != 1:
            a = a.reshape(-1)
        return a if np.issubdtype(a.dtype, np.integer) else np.asarray(a, float)

    # -- construction and output ------------------------------------------------------------
    @classmethod
    def read_csv(cls, path: str | os.PathLike, **kwargs: Any):
        """Read and validate a CSV with a header row (see :func:`read_table`)."""
        return cls(read_table(path, cls.required), source=str(path), **kwargs)

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write every column, in order, atomically (byte-identical for equal tables)."""
        write_table(path, self.columns)
        return Path(path)

    def to_pandas(self):
        """The table as a :class:`pandas.DataFrame` (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(self.columns)

    def _new(self, columns: dict[str, NDArray], index=None):
        """A table of this type with other columns (subclasses carry their extra state)."""
        return type(self)(columns, source=self.source)

    def with_columns(self, columns: Mapping[str, ArrayLike]):
        """A new table with ``columns`` added (or replaced in place, keeping the order)."""
        out = dict(self.columns)
        out.update({k: self._as_column(v) for k, v in columns.items()})
        return self._new(out)

    def drop(self, names) -> Table:
        """A new table without the named columns (unknown names are ignored)."""
        drop = {names} if isinstance(names, str) else set(names)
        return self._new({k: v for k, v in self.columns.items() if k not in drop})

    def subset(self, index: ArrayLike):
        """A new table with the rows selected by ``index`` (boolean mask or integer indices)."""
        return self._new({k: v[index] for k, v in self.columns.items()}, index)

    @classmethod
    def concatenate(cls, tables: list):
        """Stack tables row-wise; only the columns present in every table are kept."""
        if not tables:
            raise LogFormatError("no tables to concatenate")
        keys = [k for k in tables[0].columns if all(k in t.columns for t in tables)]
        return cls(
            {k: np.concatenate([t.columns[k] for t in tables]) for k in keys},
            source="+".join(t.source for t in tables),
        )

    # -- mapping-like access ----------------------------------------------------------------
    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> NDArray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"{self.source}: no column {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __iter__(self) -> Iterator[str]:
        return iter(self.columns)

    def keys(self):
        """Column names, in order."""
        return self.columns.keys()

    def get(self, name: str, default: Any = None) -> Any:
        """Column ``name``, or ``default`` when absent."""
        return self.columns.get(name, default)

    def __repr__(self) -> str:
        names = list(self.columns)
        shown = ", ".join(names[:6]) + (f", ... ({len(names)} columns)" if len(names) > 6 else "")
        return f"{type(self).__name__}({len(self)} rows: {shown}; source={self.source!r})"
