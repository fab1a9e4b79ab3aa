"""Diurnal correction from a base-station magnetometer (docs/processing.md).

The external field (the solar-quiet daily variation, pulsations, storms) is uniform over a
survey of a few km, so a fixed base station records the same variation as the vessel. Its
record ``B_base(t)`` (NED nT, or only its total ``F_base(t)``) is interpolated linearly onto the
survey's sample times, a level is removed, and what remains is subtracted from each sample:

* **vector** (the base records X, Y, Z): ``dB(t) = B_base(t) - L`` with ``L`` the base's
  vector level; the corrected field is ``B_c = B - dB(t)`` (NED), ``F_c = |B_c|``.
* **scalar** (the base records only F, or a scalar quiet level is given):
  ``dF(t) = F_base(t) - L_F``; the corrected field is ``B_c = B (F - dF) / F``: F loses
  exactly ``dF`` (the standard marine correction) and the direction (D, I) is kept.

Either way ``diurnal_nT = F - F_c`` is the scalar variation removed from each sample, and the
NED, body, F, D and I columns are all recomputed from ``B_c``, so they stay consistent.

The level ``L`` is the base's time average over the survey window ``[t0, t1]`` (trapezoidal
mean of the interpolated record) unless a quiet-time level is given (a scalar F in nT, or a
vector X, Y, Z). With the mean level, a constant ``mean(dB)`` stays in the data: the
correction removes the variation during the survey, not the site's absolute external-field
offset (which a quiet-night level, or tie-line levelling, removes).

Time matching: a base record on the survey's clock (asvsim's ``base_station.csv`` with
``time_s``) is matched on ``time_s``; one in UTC (IAGA-2002 or a ``time_utc`` column) needs the
survey's absolute time (a ``time_utc`` log column or a start instant: ``SurveyLog.utc_s``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data import SurveyLog
from asvsim.data.iaga import read_iaga2002
from asvsim.data.surveylog import TIME_UTC_COLUMN, format_utc, read_utc_column
from asvsim.data.table import read_table, read_text
from asvsim.errors import BaseStationError, LogFormatError
from asvsim.frames import field_elements

#: Longest gap (s) between usable base samples that a survey sample may fall in: one minute,
#: the sampling of INTERMAGNET's 1-minute products (the coarsest record a marine diurnal
#: correction uses); the variation is interpolated linearly across shorter gaps.
MAX_GAP_S = 60.0
#: Least slack (s) on the coverage test, for times rounded in files (1 ms, the time_utc
#: resolution); the slack is one base sample interval when that is longer.
COVERAGE_TOL_S = 1e-3
#: Base-station vector columns of an asvsim base_station.csv (NED, nT).
BASE_VECTOR = ("mag_n_nT", "mag_e_nT", "mag_d_nT")
#: Columns the correction adds to a log: the scalar removed from F and the NED vector removed.
DIURNAL_COLUMNS = ("diurnal_nT", "diurnal_n_nT", "diurnal_e_nT", "diurnal_d_nT")
#: Calibrated columns recomputed from the corrected vector.
_NED = ("mag_n_nT", "mag_e_nT", "mag_d_nT")
_BODY = ("mag_cal_x_nT", "mag_cal_y_nT", "mag_cal_z_nT")
_RAW = ("mag_x_nT", "mag_y_nT", "mag_z_nT")


@dataclass
class BaseStation:
    """A base-station magnetometer record.

    Attributes
    ----------
    time_s : ndarray (n,)
        Sample times, strictly increasing: POSIX seconds (UTC) when ``utc``, else seconds on
        the survey's clock (the log's ``time_s``).
    F_nT : ndarray (n,)
        Total field, nT (NaN where missing).
    ned_nT : ndarray (n, 3) or None
        Vector field X north, Y east, Z down, nT (NaN where missing); None for a scalar base.
    utc : bool
        Whether ``time_s`` is absolute (UTC).
    source : str
        Where it came from (a path), for messages.
    info : dict
        Format details (``format``; the IAGA-2002 header).
    """

    time_s: NDArray
    F_nT: NDArray
    ned_nT: NDArray | None = None
    utc: bool = False
    source: str = "memory"
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.time_s = np.asarray(self.time_s, float).reshape(-1)
        self.F_nT = np.asarray(self.F_nT, float).reshape(-1)
        if self.ned_nT is not None:
            self.ned_nT = np.asarray(self.ned_nT, float).reshape(-1, 3)
        n = len(self.time_s)
        if n == 0:
            raise BaseStationError(f"{self.source}: no base-station samples")
        if len(self.F_nT) != n or (self.ned_nT is not None and len(self.ned_nT) != n):
            raise BaseStationError(f"{self.source}: times and values differ in length")
        step = np.diff(self.time_s)
        if np.any(~np.isfinite(self.time_s)) or np.any(step <= 0):
            j = int(np.flatnonzero(~(step > 0))[0]) + 1 if np.any(~(step > 0)) else 0
            raise BaseStationError(
                f"{self.source}: row {j + 2}: base-station times must increase strictly (sort the file)"
            )


def base_station_from_columns(columns: dict[str, NDArray], source: str = "memory") -> BaseStation:
    """A :class:`BaseStation` from asvsim's base-station table (``base_station.csv``).

    Time: ``time_utc`` (POSIX seconds, as :meth:`SurveyLog.read_csv` holds it) or ``time_s``
    (the survey's clock). Values: ``mag_n_nT, mag_e_nT, mag_d_nT`` (vector) and/or ``F_nT``
    (without F, ``F = |B|``).
    """
    names = set(columns)
    if TIME_UTC_COLUMN in names:
        t, utc = columns[TIME_UTC_COLUMN], True
    elif "time_s" in names:
        t, utc = columns["time_s"], False
    else:
        raise LogFormatError(f"{source}: missing column time_s (or time_utc)")
    has_vec = all(c in names for c in BASE_VECTOR)
    if not has_vec and "F_nT" not in names:
        raise LogFormatError(f"{source}: missing column(s) F_nT or {', '.join(BASE_VECTOR)}")
    ned = np.column_stack([columns[c] for c in BASE_VECTOR]) if has_vec else None
    F = np.asarray(columns["F_nT"], float) if "F_nT" in names else np.linalg.norm(ned, axis=1)
    return BaseStation(t, F, ned, utc, source, {"format": "asvsim base-station CSV"})


def _is_iaga(path: Path) -> bool:
    head = read_text(path, "base-station file", LogFormatError).lstrip("\ufeff")[:200]
    first = head.splitlines()[0] if head.strip() else ""
    return first.strip().lower().startswith("format") and "iaga" in first.lower()


def read_base_station(path: str | os.PathLike) -> BaseStation:
    """Read a base-station record: IAGA-2002 (recognised by its ``Format`` record) or an
    asvsim base-station CSV (:func:`base_station_from_columns`).

    Raises
    ------
    LogFormatError
        The file's own problems (one line naming it: missing columns, bad rows, no data,
        unsorted times).
    """
    p = Path(path)
    if _is_iaga(p):
        rec = read_iaga2002(p)
        ned = rec.ned_nT if np.any(np.all(np.isfinite(rec.ned_nT), axis=1)) else None
        F = np.where(np.isfinite(rec.F_nT), rec.F_nT, np.linalg.norm(rec.ned_nT, axis=1))
        return BaseStation(rec.time_utc_s, F, ned, True, str(p), {"format": "IAGA-2002", **rec.header})
    cols = read_table(p)
    if "time_s" not in cols and TIME_UTC_COLUMN not in cols:
        raise LogFormatError(f"{p}: missing column time_s (or time_utc)")
    if TIME_UTC_COLUMN in cols:
        cols[TIME_UTC_COLUMN] = read_utc_column(p)
    return base_station_from_columns(cols, str(p))


def as_base_station(base: BaseStation | str | os.PathLike | Any) -> BaseStation:
    """A :class:`BaseStation` from one, a path, or a table of its columns."""
    if isinstance(base, BaseStation):
        return base
    if isinstance(base, (str, os.PathLike)):
        return read_base_station(base)
    cols = getattr(base, "columns", base)
    return base_station_from_columns(dict(cols), str(getattr(base, "source", "memory")))


@dataclass(frozen=True)
class DiurnalCorrection:
    """The variation to remove from each sample of one survey log.

    Attributes
    ----------
    dF_nT : ndarray (n,)
        Scalar variation ``F_base(t) - L_F`` at each sample, nT.
    dB_ned_nT : ndarray (n, 3) or None
        Vector variation ``B_base(t) - L`` (NED, nT) in vector mode, else None.
    mode : str
        ``"vector"`` or ``"scalar"``.
    info : dict
        What calibration.json records: the base file, its format, mode, level and how it was
        chosen, the survey window, the variation's range.
    """

    dF_nT: NDArray
    dB_ned_nT: NDArray | None
    mode: str
    info: dict


def _interp(t_new: NDArray, t: NDArray, y: NDArray, what: str, source: str) -> NDArray:
    ok = np.isfinite(y)
    if ok.sum() < 2:
        raise BaseStationError(f"{source}: fewer than two usable {what} samples")
    tv, yv = t[ok], y[ok]
    k = np.clip(np.searchsorted(tv, t_new), 1, len(tv) - 1)
    gap = tv[k] - tv[k - 1]
    bad = gap > MAX_GAP_S + COVERAGE_TOL_S
    if np.any(bad):
        j = int(np.flatnonzero(bad)[0])
        raise BaseStationError(
            f"{source}: {what} has a gap of {gap[j]:.0f} s (longer than {MAX_GAP_S:.0f} s) around "
            f"survey sample {j + 1}; the base record does not cover the survey there"
        )
    return np.interp(t_new, tv, yv)


def _window_mean(t0: float, t1: float, t: NDArray, y: NDArray) -> float:
    """Trapezoidal time average over [t0, t1] of the linear interpolant of (t, y)."""
    ok = np.isfinite(y)
    tv, yv = t[ok], y[ok]
    if t1 <= t0:
        return float(np.interp(t0, tv, yv))
    inner = tv[(tv > t0) & (tv < t1)]
    g = np.concatenate([[t0], inner, [t1]])
    v = np.interp(g, tv, yv)
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(g)) / (t1 - t0))


def _clock(t: float, utc: bool) -> str:
    return str(format_utc(t)[0]) if utc else f"{t:g} s"


def diurnal_variation(
    log: SurveyLog,
    base: BaseStation | str | os.PathLike,
    start_utc: str | float | None = None,
    level_nT: float | ArrayLike | None = None,
    mode: str = "auto",
) -> DiurnalCorrection:
    """The base station's variation at each sample of ``log`` (see the module doc).

    Parameters
    ----------
    log : SurveyLog
        The survey (raw or calibrated).
    base : BaseStation or path
        The base record (:func:`read_base_station`).
    start_utc : str or float, optional
        The instant the log's ``time_s`` counts from (ISO 8601 or POSIX s), for a base in UTC
        when the log has no ``time_utc`` column.
    level_nT : float or array_like (3,), optional
        Quiet-time level: a total field ``L_F`` (scalar mode) or a vector ``L`` (X, Y, Z nT).
        Default: the base's mean over the survey window.
    mode : {"auto", "vector", "scalar"}
        ``auto``: vector when the base records the vector and no scalar level is given.

    Raises
    ------
    BaseStationError
        A base in UTC with a log of unknown absolute time (names the option needed), a base
        that does not cover the survey's times (names both spans), a gap longer than
        :data:`MAX_GAP_S`, a vector mode without a vector base, a bad level.
    """
    base = as_base_station(base)
    if base.utc:
        t = log.utc_s(start_utc)
        if t is None:
            raise BaseStationError(
                f"{base.source}: the base station's times are UTC; give the survey's absolute time "
                "(--start-utc ISO8601, the instant time_s counts from, or a time_utc column in the log)"
            )
    else:
        t = log.time_s
    tb = base.time_s
    t0, t1 = float(t[0]), float(t[-1])
    # a survey may overhang the record by up to one base sample interval (a 1-second record
    # ends on a whole second, the log a fraction later): the end value is held there
    tol = max(COVERAGE_TOL_S, float(np.median(np.diff(tb)))) if len(tb) > 1 else COVERAGE_TOL_S
    if t0 < tb[0] - tol or t1 > tb[-1] + tol:
        raise BaseStationError(
            f"{base.source}: the base record ({_clock(tb[0], base.utc)} to {_clock(tb[-1], base.utc)}) "
            f"does not cover the survey ({_clock(t0, base.utc)} to {_clock(t1, base.utc)})"
        )
    level = None if level_nT is None else np.asarray(level_nT, float).reshape(-1)
    if level is not None and (level.size not in (1, 3) or not np.all(np.isfinite(level))):
        raise BaseStationError(
            f"base level {level_nT!r}: give one total field F or three numbers X,Y,Z in nT"
        )
    if mode not in ("auto", "vector", "scalar"):
        raise BaseStationError(f"mode {mode!r}: expected auto, vector or scalar")
    has_vec = base.ned_nT is not None
    if mode == "auto":
        mode = "vector" if has_vec and (level is None or level.size == 3) else "scalar"
    if mode == "vector" and not has_vec:
        raise BaseStationError(
            f"{base.source}: a vector correction needs the base's X, Y, Z; it records F only"
        )
    if mode == "vector" and level is not None and level.size != 3:
        raise BaseStationError("a vector correction needs a vector level X,Y,Z (a scalar level is for F)")
    F_base = _interp(t, tb, base.F_nT, "F", base.source)
    info: dict[str, Any] = {
        "base_station": base.source,
        "format": base.info.get("format", "memory"),
        "mode": mode,
        "clock": "UTC" if base.utc else "survey time_s",
        "survey_window": [_clock(t0, base.utc), _clock(t1, base.utc)],
        "level_source": "mean over the survey window" if level is None else "given quiet-time level",
    }
    if mode == "vector":
        B = np.column_stack([_interp(t, tb, base.ned_nT[:, k], f"{'XYZ'[k]}", base.source) for k in range(3)])
        L = (
            level
            if level is not None
            else np.array([_window_mean(t0, t1, tb, base.ned_nT[:, k]) for k in range(3)])
        )
        dB = B - L
        dF = np.linalg.norm(B, axis=1) - float(np.linalg.norm(L))
        info["level_ned_nT"] = L.tolist()
        info["level_F_nT"] = float(np.linalg.norm(L))
    else:
        L_F = float(level[0]) if level is not None and level.size == 1 else (
            float(np.linalg.norm(level)) if level is not None else _window_mean(t0, t1, tb, base.F_nT)
        )  # fmt: skip
        dB, dF = None, F_base - L_F
        info["level_F_nT"] = L_F
    info["variation_range_nT"] = [float(np.min(dF)), float(np.max(dF))]
    info["variation_rms_nT"] = float(np.sqrt(np.mean(dF**2)))
    return DiurnalCorrection(dF, dB, mode, info)


def _has_calibrated(log: SurveyLog) -> bool:
    return all(c in log.columns for c in (*_NED, *_BODY))


def correct_diurnal(
    log: SurveyLog,
    base: BaseStation | DiurnalCorrection | str | os.PathLike,
    start_utc: str | float | None = None,
    level_nT: float | ArrayLike | None = None,
    mode: str = "auto",
) -> SurveyLog:
    """Remove a base station's variation from a survey log.

    A calibrated log (:class:`~asvsim.data.CalibratedLog`): ``B_c = B - dB(t)`` (vector) or
    ``B_c = B (F - dF) / F`` (scalar) in NED, then ``mag_cal = R_nb^T B_c`` (body FRD, ZYX
    attitude of the log), ``F = |B_c|``, ``D = atan2(Y, X)``, ``I = atan2(Z, H)`` replaced.
    A raw log: the readings ``m_c = m - R_nb^T dB(t)`` (scalar mode: ``dB = dF u`` with ``u``
    the unit mean of ``R_nb m``), first order in the sensor's distortion (what a calibration
    fit wants: the distortion scales a 30 nT variation by its few per cent).

    Both add :data:`DIURNAL_COLUMNS`: ``diurnal_nT = F - F_c`` and the NED vector removed.

    Parameters
    ----------
    log : SurveyLog or CalibratedLog
    base : BaseStation, DiurnalCorrection or path
        The base record, or a correction already computed for this log.
    start_utc, level_nT, mode
        As :func:`diurnal_variation`.

    Returns
    -------
    SurveyLog or CalibratedLog
        A new log of the same type.

    Examples
    --------
    >>> out = asvsim.correct_diurnal(cal.transform(log), "base.iaga2002",
    ...                              start_utc="2018-05-25T02:00:00")   # doctest: +SKIP
    """
    corr = (
        base
        if isinstance(base, DiurnalCorrection)
        else diurnal_variation(log, base, start_utc, level_nT, mode)
    )
    if len(corr.dF_nT) != len(log):
        raise BaseStationError(f"{log.source}: {len(log)} rows, the diurnal correction has {len(corr.dF_nT)}")
    R = log.R_nb
    if _has_calibrated(log):
        B = np.column_stack([log.columns[c] for c in _NED])
        if corr.dB_ned_nT is not None:
            Bc = B - corr.dB_ned_nT
        else:
            F = np.linalg.norm(B, axis=1)
            Bc = B * ((F - corr.dF_nT) / F)[:, None]
        removed = B - Bc
        el = field_elements(Bc)
        body = np.einsum("nji,nj->ni", R, Bc)
        new = dict(zip(_BODY, body.T, strict=True)) | dict(zip(_NED, Bc.T, strict=True))
        new |= {"F_nT": el["F"], "D_deg": np.rad2deg(el["D"]), "I_deg": np.rad2deg(el["I"])}
        new["diurnal_nT"] = np.linalg.norm(B, axis=1) - el["F"]
    else:
        m = log.mag_body_nT
        if corr.dB_ned_nT is not None:
            removed = corr.dB_ned_nT
        else:
            u = np.mean(np.einsum("nij,nj->ni", R, m), axis=0)
            removed = corr.dF_nT[:, None] * (u / np.linalg.norm(u))
        mc = m - np.einsum("nji,nj->ni", R, removed)
        new = dict(zip(_RAW, mc.T, strict=True))
        new["diurnal_nT"] = corr.dF_nT
    new |= dict(zip(DIURNAL_COLUMNS[1:], removed.T, strict=True))
    return log.with_columns(new)


__all__ = [
    "BaseStation",
    "DiurnalCorrection",
    "as_base_station",
    "base_station_from_columns",
    "correct_diurnal",
    "diurnal_variation",
    "read_base_station",
]
