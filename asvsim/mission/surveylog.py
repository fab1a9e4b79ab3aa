"""The survey-log CSV format (ARCHITECTURE.md) and its in-memory form.

One row per magnetometer sample. Required columns: time_s, lat_deg, lon_deg, roll_deg,
pitch_deg, yaw_deg, mag_x_nT, mag_y_nT, mag_z_nT. Optional: current_port_A,
current_stbd_A, thrust_port_N, thrust_stbd_N, depth_m. Unknown extra columns are kept in
order and passed through every stage. Readers validate: missing columns, non-numeric
values and NaNs in required columns raise :class:`~asvsim.errors.LogFormatError` naming the
file, the column and the first bad row.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import LogFormatError
from asvsim.frames import euler_to_dcm
from asvsim.io import atomic_open

LOG_REQUIRED = (
    "time_s",
    "lat_deg",
    "lon_deg",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "mag_x_nT",
    "mag_y_nT",
    "mag_z_nT",
)
LOG_OPTIONAL = ("current_port_A", "current_stbd_A", "thrust_port_N", "thrust_stbd_N", "depth_m")
TRUTH_COLUMNS = ("time_s", "mag_n_nT", "mag_e_nT", "mag_d_nT", "F_nT", "D_deg", "I_deg")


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


def write_table(path: str | os.PathLike, columns: dict[str, NDArray], fmt: str = "%.10g") -> None:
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


@dataclass
class SurveyLog:
    """A survey log in memory: SI/radian views of the documented columns plus the rest.

    Attributes
    ----------
    columns : dict of str to ndarray
        Every column of the file, as read (degrees where the name says ``_deg``).
    source : str
        Where the log came from (a path, or ``"memory"``).
    """

    columns: dict[str, NDArray]
    source: str = "memory"
    _R: NDArray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        missing = [c for c in LOG_REQUIRED if c not in self.columns]
        if missing:
            raise LogFormatError(f"{self.source}: missing column(s) {', '.join(missing)}")
        n = {len(np.asarray(v)) for v in self.columns.values()}
        if len(n) != 1:
            raise LogFormatError(f"{self.source}: columns have different lengths {sorted(n)}")
        self.columns = {k: np.asarray(v, float) for k, v in self.columns.items()}
        for c in LOG_REQUIRED:
            if not np.all(np.isfinite(self.columns[c])):
                j = int(np.flatnonzero(~np.isfinite(self.columns[c]))[0])
                raise LogFormatError(f"{self.source}: column {c}, row {j + 2}: NaN value")

    @classmethod
    def read_csv(cls, path: str | os.PathLike) -> SurveyLog:
        """Read and validate a survey-log CSV (see the module docstring)."""
        return cls(read_table(path, LOG_REQUIRED), source=str(path))

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write every column, in order, atomically."""
        write_table(path, self.columns)

    def __len__(self) -> int:
        return len(self.columns["time_s"])

    @property
    def time_s(self) -> NDArray:
        """Sample times in seconds, shape (n,)."""
        return self.columns["time_s"]

    @property
    def mag_body_nT(self) -> NDArray:
        """Raw magnetometer readings in the sensor's own body axes, nT, shape (n, 3)."""
        c = self.columns
        return np.column_stack([c["mag_x_nT"], c["mag_y_nT"], c["mag_z_nT"]])

    @property
    def euler_rad(self) -> NDArray:
        """Roll, pitch, yaw in radians (ZYX, yaw from true north), shape (n, 3)."""
        c = self.columns
        return np.deg2rad(np.column_stack([c["roll_deg"], c["pitch_deg"], c["yaw_deg"]]))

    @property
    def R_nb(self) -> NDArray:
        """Body-to-NED rotation matrices from the logged attitude, shape (n, 3, 3)."""
        if self._R is None:
            e = self.euler_rad
            self._R = euler_to_dcm(e[:, 0], e[:, 1], e[:, 2])
        return self._R

    def currents_A(self) -> NDArray | None:
        """Thruster currents (port, starboard) in A, shape (n, 2), or None when not logged
        or not finite throughout."""
        c = self.columns
        if "current_port_A" in c and "current_stbd_A" in c:
            cur = np.column_stack([c["current_port_A"], c["current_stbd_A"]])
            if np.all(np.isfinite(cur)):
                return cur
        return None

    def subset(self, index: NDArray) -> SurveyLog:
        """A new log with the rows selected by ``index`` (boolean mask or integer indices)."""
        return SurveyLog({k: v[index] for k, v in self.columns.items()}, source=self.source)

    @classmethod
    def concatenate(cls, logs: list[SurveyLog]) -> SurveyLog:
        """Stack logs row-wise; only columns present in every log are kept."""
        if not logs:
            raise LogFormatError("no logs to concatenate")
        keys = [k for k in logs[0].columns if all(k in lg.columns for lg in logs)]
        return cls(
            {k: np.concatenate([lg.columns[k] for lg in logs]) for k in keys},
            source="+".join(lg.source for lg in logs),
        )
