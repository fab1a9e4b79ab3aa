"""Survey logs: the raw log, the calibrated log and the simulated truth (docs/data.md).

A survey log has one row per magnetometer sample. Required columns: time_s, lat_deg,
lon_deg, roll_deg, pitch_deg, yaw_deg (ZYX Euler angles of the body frame FRD in NED, yaw from
true north), mag_x_nT, mag_y_nT, mag_z_nT (the raw reading in the sensor's own axes). Optional:
current_port_A, current_stbd_A, thrust_port_N, thrust_stbd_N, depth_m. Unknown extra columns
are kept in order and passed through every stage. The same class serves a simulated run and a
real boat's log.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data.table import Table, read_table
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
