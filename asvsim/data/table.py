"""Numeric tables with named columns: CSV reading, validation and byte-stable writing.

A :class:`Table` holds columns of equal length under their documented names (units in the
name: ``time_s``, ``lat_deg``, ``mag_x_nT``). Readers validate: a missing file or header,
missing required columns, ragged rows, and non-numeric or NaN values in required columns raise
:class:`~asvsim.errors.LogFormatError` naming the file, the column and the first bad row.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import LogFormatError
from asvsim.io import atomic_open


def read_table(path: str | os.PathLike, required: tuple[str, ...] = ()) -> dict[str, NDArray]:
    """Read a numeric CSV with a header row into ``{column: float array}`` (file order kept).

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
        Missing file or header, missing required columns, ragged rows, or a required
        column with a non-numeric or NaN value (the first offending row is named).
    """
    path = Path(path)
    if not path.is_file():
        raise LogFormatError(f"{path}: no such file")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise LogFormatError(f"{path}: empty file, expected a header row") from None
        rows = [r for r in reader if r and any(c.strip() for c in r)]
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise LogFormatError(f"{path}: duplicate column(s) {', '.join(dup)}")
    missing = [c for c in required if c not in header]
    if missing:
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
                        f"{path}: column {name}, row {j + 2}: {cell!r} is not a number"
                    ) from None
                vals[j] = np.nan
        if name in required and not np.all(np.isfinite(vals)):
            j = int(np.flatnonzero(~np.isfinite(vals))[0])
            raise LogFormatError(f"{path}: column {name}, row {j + 2}: NaN or empty value")
        out[name] = vals
    return out


def write_table(path: str | os.PathLike, columns: Mapping[str, ArrayLike], fmt: str = "%.10g") -> None:
    """Write ``{column: array}`` as a CSV with a header row, atomically.

    Values are written with ``fmt`` (a printf format); integer-valued columns whose dtype
    is an integer are written as integers. The output is byte-identical for equal inputs.
    """
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    n = {len(a) for a in arrays}
    if len(n) > 1:
        raise ValueError(f"columns have different lengths: {sorted(n)}")
    fmts = ["%d" if np.issubdtype(a.dtype, np.integer) else fmt for a in arrays]
    table = np.empty((len(arrays[0]) if arrays else 0, len(arrays)), dtype=object)
    for k, a in enumerate(arrays):
        table[:, k] = a
    line = ",".join(fmts) + "\n"
    with atomic_open(path, "w", newline="") as f:
        f.write(",".join(names) + "\n")
        for row in table:
            f.write(line % tuple(row))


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
