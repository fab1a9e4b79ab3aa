"""Survey logs: the raw log, the calibrated log and the simulated truth (docs/data.md).

A survey log has one row per magnetometer sample. Required columns: time_s, lat_deg,
lon_deg, roll_deg, pitch_deg, yaw_deg (ZYX Euler angles of the body frame FRD in NED, yaw from
true north), mag_x_nT, mag_y_nT, mag_z_nT (the raw reading in the sensor's own axes). Optional:
current_port_A, current_stbd_A, thrust_port_N, thrust_stbd_N, depth_m, and the absolute time
``time_utc`` (ISO 8601, UTC: ``2018-05-25T02:00:00.250Z``, the Z optional; held in memory as
POSIX seconds, written back as ISO 8601), which lets other instruments' records (a base
station) be matched to the samples. Unknown extra columns are kept in order and passed through
every stage. The same class serves a simulated run and a real boat's log.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data import table as _table
from asvsim.data.table import Table, read_table, read_text
from asvsim.errors import LogFormatError
from asvsim.frames import euler_to_dcm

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
#: Columns a calibrated log adds, in this order.
CALIBRATED_COLUMNS = (
    "mag_cal_x_nT",
    "mag_cal_y_nT",
    "mag_cal_z_nT",
    "mag_n_nT",
    "mag_e_nT",
    "mag_d_nT",
    "F_nT",
    "D_deg",
    "I_deg",
    "easting_m",
    "northing_m",
    "F_ref_nT",
)
#: Columns of truth.csv (the true field at the sensor).
TRUTH_COLUMNS = ("time_s", "mag_n_nT", "mag_e_nT", "mag_d_nT", "F_nT", "D_deg", "I_deg")
CURRENT_COLUMNS = ("current_port_A", "current_stbd_A")
#: The optional absolute-time column: ISO 8601 UTC in files, POSIX seconds (float) in memory.
TIME_UTC_COLUMN = "time_utc"
#: Decimals of the seconds written in ``time_utc`` (milliseconds: a 100 Hz log's interval is 10 ms).
UTC_DECIMALS = 3
_EPOCH = _dt.datetime(1970, 1, 1, tzinfo=_dt.UTC)


def parse_utc(text: str, what: str = "time", error: type = LogFormatError) -> float:
    """POSIX seconds (UTC) of an ISO 8601 date-time.

    ``2018-05-25T02:00:00``, ``2018-05-25T02:00:00.250Z``, ``2018-05-25 02:00:00+09:00`` (an
    offset is converted to UTC; no offset or ``Z`` means UTC) and a bare date (midnight UTC).

    Raises
    ------
    error (LogFormatError by default)
        One line naming ``what`` and the text, for anything else.
    """
    t = str(text).strip()
    try:
        if not t or not t[0].isdigit():
            raise ValueError(t)
        d = _dt.datetime.fromisoformat(t[:-1] + "+00:00" if t[-1:] in "Zz" and t else t)
    except ValueError:
        raise error(
            f"{what}: {str(text)!r} is not an ISO 8601 date-time (e.g. 2018-05-25T02:00:00Z, UTC)"
        ) from None
    if d.tzinfo is None:
        d = d.replace(tzinfo=_dt.UTC)
    return (d - _EPOCH).total_seconds()


def format_utc(posix_s: ArrayLike) -> NDArray:
    """ISO 8601 UTC strings (``YYYY-MM-DDTHH:MM:SS.sssZ``) of POSIX seconds, as a str array."""
    t = np.atleast_1d(np.asarray(posix_s, float))
    out = []
    for v in t:
        ms = int(round(float(v) * 10**UTC_DECIMALS))
        d = _EPOCH + _dt.timedelta(milliseconds=ms)
        out.append(d.strftime("%Y-%m-%dT%H:%M:%S") + f".{ms % 1000:03d}Z")
    return np.array(out, dtype=str)


def read_utc_column(path: str | os.PathLike, column: str = TIME_UTC_COLUMN) -> NDArray | None:
    """The ISO 8601 column ``column`` of a CSV as POSIX seconds, or None when it has none.

    Every cell must be a date-time and the times must increase strictly (LogFormatError naming
    the file, row and column otherwise).
    """
    text = read_text(path, "CSV file")
    reader = csv.reader(io.StringIO(text, newline=""))
    header = [h.strip() for h in next(reader, [])]
    if column not in header:
        return None
    k = header.index(column)
    rows = [r for r in reader if r and any(c.strip() for c in r)]
    out = np.empty(len(rows))
    for j, r in enumerate(rows):
        out[j] = parse_utc(r[k] if k < len(r) else "", f"{path}: column {column}, row {j + 2}")
    step = np.diff(out)
    if np.any(step <= 0):
        j = int(np.flatnonzero(step <= 0)[0]) + 1
        raise LogFormatError(
            f"{path}: column {column}, row {j + 2}: {rows[j][k].strip()} does not follow "
            f"{rows[j - 1][k].strip()}; times must increase strictly (sort the file)"
        )
    return out


class SurveyLog(Table):
    """A survey log in memory: the documented columns plus any others, and SI/radian views.

    Every column is stored as float64 (degrees where the name says ``_deg``).

    Examples
    --------
    >>> log = SurveyLog.read_csv("out/calm/log.csv")          # doctest: +SKIP
    >>> len(log), log["mag_x_nT"][:3], log.R_nb.shape          # doctest: +SKIP
    """

    required = LOG_REQUIRED

    def __init__(self, columns: Mapping[str, ArrayLike], source: str = "memory") -> None:
        super().__init__({k: np.asarray(v, float) for k, v in columns.items()}, source)
        self._R: NDArray | None = None

    @classmethod
    def read_csv(cls, path: str | os.PathLike, **kwargs: Any):
        """Read and validate a log CSV (:func:`~asvsim.data.read_table`); a ``time_utc`` column
        is parsed as ISO 8601 (:func:`read_utc_column`) and held as POSIX seconds."""
        cols = read_table(path, cls.required)
        if TIME_UTC_COLUMN in cols:
            cols[TIME_UTC_COLUMN] = read_utc_column(path)
        return cls(cols, source=str(path), **kwargs)

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write every column, in order, atomically; ``time_utc`` as ISO 8601 UTC."""
        if TIME_UTC_COLUMN not in self.columns:
            return super().to_csv(path)
        cols: dict[str, Any] = dict(self.columns)
        cols[TIME_UTC_COLUMN] = format_utc(cols[TIME_UTC_COLUMN])
        _table.write_table(path, cols)  # looked up on the module (tests interrupt it there)
        return Path(path)

    def utc_s(self, start_utc: str | float | None = None) -> NDArray | None:
        """Absolute time of each sample, POSIX seconds (UTC), or None when unknown.

        ``t_utc = time_utc`` when the log has that column, else ``start_utc + time_s``
        (``start_utc``: an ISO 8601 text or POSIX seconds: the instant ``time_s`` counts from).

        Raises
        ------
        LogFormatError
            Both a ``time_utc`` column and ``start_utc`` (one of them, not two clocks).
        """
        if TIME_UTC_COLUMN in self.columns:
            if start_utc is not None:
                raise LogFormatError(
                    f"{self.source}: the log has a time_utc column; give no start time as well "
                    "(--start-utc is for logs without one)"
                )
            return self.columns[TIME_UTC_COLUMN]
        if start_utc is None:
            return None
        t0 = start_utc if isinstance(start_utc, (int, float)) else parse_utc(start_utc, "start time")
        return float(t0) + self.time_s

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
        """Body (FRD) to NED rotation matrices from the logged attitude, shape (n, 3, 3)."""
        if self._R is None:
            e = self.euler_rad
            self._R = euler_to_dcm(e[:, 0], e[:, 1], e[:, 2])
        return self._R

    def currents_A(self) -> NDArray | None:
        """Thruster currents (port, starboard) in A, shape (n, 2), or None when not logged
        or not finite throughout."""
        c = self.columns
        if all(k in c for k in CURRENT_COLUMNS):
            cur = np.column_stack([c[k] for k in CURRENT_COLUMNS])
            if np.all(np.isfinite(cur)):
                return cur
        return None

    def write_csv(self, path: str | os.PathLike) -> Path:
        """Alias of :meth:`to_csv` (kept for earlier callers)."""
        return self.to_csv(path)


class CalibratedLog(SurveyLog):
    """A calibrated survey log: every column of the raw log plus :data:`CALIBRATED_COLUMNS`.

    Made by a calibrator's ``transform(log)``; also read back from a ``calibrated.csv``
    (then the affine map is unknown unless given). The calibrated body vector ``mag_cal`` is
    ``W (m_raw - c i) + k`` (docs/calibration.md), rotated to NED with the logged attitude.

    Attributes
    ----------
    reference_ned_nT : ndarray (3,) or None
        The reference field the calibration used, NED, nT.
    W, k, current_coeffs_nT_per_A : ndarray or None
        The affine map that produced it (3x3; (3,) nT; 3xK nT/A).
    weak_directions_body : ndarray (j, 3)
        Unit reading-space directions the motion did not excite (for evaluation).
    """

    required = LOG_REQUIRED + CALIBRATED_COLUMNS[:9]

    def __init__(
        self,
        columns: Mapping[str, ArrayLike],
        source: str = "memory",
        *,
        reference_ned_nT: ArrayLike | None = None,
        W: ArrayLike | None = None,
        k: ArrayLike | None = None,
        current_coeffs_nT_per_A: ArrayLike | None = None,
        weak_directions_body: ArrayLike | None = None,
        angles_rad: tuple[NDArray, NDArray] | None = None,
    ) -> None:
        super().__init__(columns, source)
        self.reference_ned_nT = None if reference_ned_nT is None else np.asarray(reference_ned_nT, float)
        self.W = None if W is None else np.asarray(W, float)
        self.k = None if k is None else np.asarray(k, float)
        self.current_coeffs_nT_per_A = (
            np.zeros((3, 0))
            if current_coeffs_nT_per_A is None
            else np.asarray(current_coeffs_nT_per_A, float)
        )
        self.weak_directions_body = (
            np.zeros((0, 3)) if weak_directions_body is None else np.asarray(weak_directions_body, float)
        )
        # D and I in radians exactly as computed (the _deg columns round-trip with a last-bit error)
        self._angles_rad = angles_rad

    @classmethod
    def from_arrays(
        cls,
        log: SurveyLog,
        mag_cal_nT: NDArray,
        mag_ned_nT: NDArray,
        elements: Mapping[str, NDArray],
        reference_ned_nT: NDArray,
        W: NDArray,
        k: NDArray,
        current_coeffs_nT_per_A: NDArray,
        weak_directions_body: NDArray,
    ) -> CalibratedLog:
        """Every column of ``log`` (in order) followed by :data:`CALIBRATED_COLUMNS`.

        A log column with the name of a calibrated column is replaced (dropped from its place,
        the new value appended), so a calibrated log can be calibrated again. ``elements`` holds
        ``F`` (nT), ``D`` and ``I`` (rad); UTM coordinates are in the zone of the survey centre.
        """
        from asvsim.geo import UTMProjection

        if len(log) != len(mag_cal_nT):
            raise LogFormatError(
                f"{log.source}: {len(log)} rows, the calibrated values have {len(mag_cal_nT)}"
            )
        lat, lon = log.columns["lat_deg"], log.columns["lon_deg"]
        easting, northing = UTMProjection.for_points(lat, lon).forward(lat, lon)
        c, b = mag_cal_nT, mag_ned_nT
        F_ref = float(np.linalg.norm(reference_ned_nT))
        values = (
            c[:, 0], c[:, 1], c[:, 2], b[:, 0], b[:, 1], b[:, 2], elements["F"],
            np.rad2deg(elements["D"]), np.rad2deg(elements["I"]), easting, northing,
            np.full(len(c), F_ref),
        )  # fmt: skip
        new = dict(zip(CALIBRATED_COLUMNS, values, strict=True))
        cols = {k_: v for k_, v in log.columns.items() if k_ not in new}
        cols.update(new)
        return cls(
            cols, log.source, reference_ned_nT=reference_ned_nT, W=W, k=k,
            current_coeffs_nT_per_A=current_coeffs_nT_per_A, weak_directions_body=weak_directions_body,
            angles_rad=(np.asarray(elements["D"]), np.asarray(elements["I"])),
        )  # fmt: skip

    def _new(self, columns: dict[str, NDArray], index=None) -> CalibratedLog:
        angles = None
        if self._angles_rad is not None and all(c in columns for c in ("D_deg", "I_deg")):
            angles = tuple(a if index is None else a[index] for a in self._angles_rad)
            if len(angles[0]) != len(next(iter(columns.values()))):
                angles = None
        return type(self)(
            columns, self.source, reference_ned_nT=self.reference_ned_nT, W=self.W, k=self.k,
            current_coeffs_nT_per_A=self.current_coeffs_nT_per_A,
            weak_directions_body=self.weak_directions_body, angles_rad=angles,
        )  # fmt: skip

    def with_columns(self, columns: Mapping[str, ArrayLike]) -> CalibratedLog:
        """A new log with ``columns`` added or replaced (exact D/I dropped when those change)."""
        out = super().with_columns(columns)
        if {"D_deg", "I_deg"} & set(columns):
            out._angles_rad = None
        return out

    def _vector(self, prefix: str, axes: str) -> NDArray:
        c = self.columns
        return np.column_stack([c[f"{prefix}_{a}_nT"] for a in axes])

    @property
    def mag_cal_nT(self) -> NDArray:
        """Calibrated field in the body frame (FRD), nT, shape (n, 3)."""
        return self._vector("mag_cal", "xyz")

    @property
    def mag_ned_nT(self) -> NDArray:
        """Calibrated field in NED, ``R_nb @ mag_cal``, nT, shape (n, 3)."""
        return self._vector("mag", "ned")

    @property
    def F_nT(self) -> NDArray:
        """Total intensity, nT."""
        return self.columns["F_nT"]

    @property
    def D_rad(self) -> NDArray:
        """Declination from true north (east positive), radians."""
        return self._angles_rad[0] if self._angles_rad is not None else np.deg2rad(self.columns["D_deg"])

    @property
    def I_rad(self) -> NDArray:
        """Inclination (down positive), radians."""
        return self._angles_rad[1] if self._angles_rad is not None else np.deg2rad(self.columns["I_deg"])

    @property
    def F_ref_nT(self) -> float:
        """Intensity of the reference field, nT."""
        if self.reference_ned_nT is not None:
            return float(np.linalg.norm(self.reference_ned_nT))
        return float(np.median(self.columns["F_ref_nT"])) if "F_ref_nT" in self.columns else float("nan")

    def to_columns(self, log: SurveyLog | None = None) -> dict[str, NDArray]:
        """The columns as a dict (``log`` is accepted for earlier callers and must match in length)."""
        if log is not None and len(log) != len(self):
            raise LogFormatError(f"{log.source}: {len(log)} rows, the calibrated log has {len(self)}")
        return dict(self.columns)


class Truth(Table):
    """The truth of a simulated survey: the true field at the sensor for each log row, and
    the true parameters (distortion, sensors, world) of truth.json.

    Attributes
    ----------
    params : dict
        truth.json: ``magnetometer``, ``attitude``, ``gnss``, ``world``, ``calibration_truth``,
        ``reference_ned_nT``, ``seed``.
    """

    required = TRUTH_COLUMNS

    def __init__(self, columns: Mapping[str, ArrayLike], source: str = "memory", params: dict | None = None):
        super().__init__(columns, source)
        self.params: dict[str, Any] = dict(params or {})

    def _new(self, columns: dict[str, NDArray], index=None) -> Truth:
        return type(self)(columns, self.source, self.params)

    @property
    def reference_ned_nT(self) -> NDArray | None:
        """The core field at the site (NED, nT) the simulated world used: what a surveyor's
        reference model gives there."""
        ref = self.params.get("reference_ned_nT")
        return None if ref is None else np.asarray(ref, float)

    @property
    def field_ned_nT(self) -> NDArray:
        """True field at the sensor, NED, nT, shape (n, 3)."""
        c = self.columns
        return np.column_stack([c["mag_n_nT"], c["mag_e_nT"], c["mag_d_nT"]])

    @classmethod
    def read_csv(cls, path: str | os.PathLike, params: dict | None = None) -> Truth:
        """Read truth.csv; truth.json beside it supplies :attr:`params` unless given."""
        path = Path(path)
        if params is None:
            tj = path.with_name("truth.json")
            params = {}
            if tj.is_file():
                try:
                    params = json.loads(tj.read_text())
                except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                    raise LogFormatError(f"{tj}: not a JSON object ({exc})") from None
                if not isinstance(params, dict):
                    raise LogFormatError(f"{tj}: not a JSON object")
        return cls(read_table(path, cls.required), source=str(path), params=params)

    def to_json(self, path: str | os.PathLike) -> Path:
        """Write :attr:`params` as truth.json, atomically."""
        from asvsim.io import write_json

        write_json(path, self.params)
        return Path(path)
