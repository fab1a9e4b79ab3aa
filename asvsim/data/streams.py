"""Multi-rate sensor streams onto the magnetometer's sample times (docs/data.md, "Stream import").

A survey boat records its sensors as separate streams, each at its own rate and on its own
clock: GNSS (about 10 Hz), attitude (about 100 Hz), the magnetometer (0.6-10 Hz) and the
thruster currents. :func:`merge_streams` turns them into the survey log that
:class:`~asvsim.data.SurveyLog` (and ``asvsim calibrate``) reads: one row per magnetometer
sample, every other stream interpolated onto the sample's true time.

Time convention: the magnetometer time stamps are ``t_mag``; with a clock lag ``L`` (s) of the
magnetometer behind the other streams, the true time of a sample is ``t = t_mag - L``. A
positive ``L`` means the magnetometer stamps its samples late (it says 10.3 s for what
happened at 10.0 s when L = 0.3 s). The output ``time_s`` is the true time.

Interpolation, per stream:

* attitude on SO(3): each ZYX Euler sample becomes a unit quaternion, the two samples that
  bracket ``t`` are blended by :func:`asvsim.frames.slerp` (constant rate about one axis), and
  the result goes back to roll, pitch, yaw; never component-wise on wrapped angles;
* positions in the local tangent plane (:class:`asvsim.geo.LocalFrame` at the first fix):
  north, east (and ``alt_m``) linearly, then back to latitude and longitude;
* currents linearly.

A magnetometer sample is dropped, and counted, when its true time lies outside a stream's
span, or inside a gap of a stream longer than that stream's limit
(:data:`DEFAULT_MAX_GAP_S`). GNSS rows whose ``fix_quality`` is below ``min_fix_quality``
are removed first (so they make gaps).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data.surveylog import SurveyLog
from asvsim.data.table import Table, column_range, read_table
from asvsim.errors import StreamError
from asvsim.frames import body_to_ned, euler_to_dcm, euler_to_quat, quat_to_euler, slerp
from asvsim.geo import LocalFrame


@dataclass(frozen=True)
class StreamSpec:
    """The documented columns of one stream kind: required (finite in every row) and optional."""

    required: tuple[str, ...]
    optional: tuple[str, ...] = ()


#: The stream kinds and their columns (docs/data.md, "Stream import"). Every stream has
#: ``time_s`` on its own clock, strictly increasing.
STREAMS: dict[str, StreamSpec] = {
    "gnss": StreamSpec(("time_s", "lat_deg", "lon_deg"), ("alt_m", "fix_quality")),
    "attitude": StreamSpec(("time_s", "roll_deg", "pitch_deg", "yaw_deg")),
    "mag": StreamSpec(("time_s", "mag_x_nT", "mag_y_nT", "mag_z_nT")),
    "currents": StreamSpec(("time_s", "current_port_A", "current_stbd_A")),
}

#: Longest interval between two samples of a stream that is interpolated across, s; a
#: magnetometer sample inside a longer gap is dropped. Linear interpolation of a motion
#: ``A sin(w t)`` over an interval ``h`` errs by at most ``A w^2 h^2 / 8``:
#: * gnss 2 s: two missed fixes of a 1 Hz receiver; a boat at 0.8 m/s turning at 6 deg/s
#:   (0.1 rad/s) moves off the chord by ``v w h^2 / 8`` = 0.04 m, below GNSS noise;
#: * attitude 0.5 s: five missed samples of ArduPilot's 10 Hz ATT; a 3 deg roll at 0.5 Hz
#:   errs by at most 0.9 deg there (0.15 deg across 0.2 s);
#: * currents 2 s: ESC telemetry arrives at 1-10 Hz and currents change with the throttle.
DEFAULT_MAX_GAP_S = {"gnss": 2.0, "attitude": 0.5, "currents": 2.0}
#: GNSS rows with ``fix_quality`` below this are not used: the NMEA GGA quality indicator is
#: 0 for "fix not valid", 1 GPS fix, 2 DGPS, 4/5 RTK (ArduPilot's GPS Status: 0 no GPS,
#: 1 no fix, 2 2D, 3 3D fix; :mod:`asvsim.data.ardupilot` maps it to 0/1).
DEFAULT_MIN_FIX_QUALITY = 1
#: Accepted ranges of the attitude columns, degrees: ZYX pitch is within +-90 deg by
#: definition, roll within +-180 deg; yaw is any finite angle (wrapped on output to [0, 360)).
ATTITUDE_RANGES = {"roll_deg": (-180.0, 180.0), "pitch_deg": (-90.0, 90.0)}
#: Fewest rows a stream must have (two samples bracket an interpolation).
MIN_STREAM_ROWS = 2


@dataclass
class StreamImport:
    """What :func:`merge_streams` returns.

    Attributes
    ----------
    log : SurveyLog
        One row per kept magnetometer sample: time_s (true time ``t_mag - L``), lat_deg,
        lon_deg, roll_deg, pitch_deg, yaw_deg (in [0, 360)), mag_x_nT, mag_y_nT, mag_z_nT,
        then current_port_A, current_stbd_A (with a currents stream), alt_m, fix_quality
        (when the GNSS stream has them) and the magnetometer stream's extra columns.
    mag_lag_s : float
        The magnetometer clock lag applied, s.
    counts : dict
        ``mag_samples`` (rows of the magnetometer stream), ``kept``, and the dropped samples
        by cause: ``outside_<stream>`` (true time outside the stream's span),
        ``gap_<stream>`` (inside a gap longer than the limit), and ``gnss_rows_no_fix``
        (GNSS rows removed for their fix quality). A sample is counted under the first
        cause that applies, in the order gnss, attitude, currents.
    max_gap_s : dict
        The gap limits used, s.
    sources : dict
        Where each stream came from (a path, or "<kind> stream" for one made in memory).
    lag_estimate : object or None
        The :class:`asvsim.calibration.lag.LagEstimate` when the lag was estimated
        (:func:`asvsim.calibration.lag.import_streams`), else None.
    """

    log: SurveyLog
    mag_lag_s: float
    counts: dict[str, int]
    max_gap_s: dict[str, float]
    sources: dict[str, str] = field(default_factory=dict)
    lag_estimate: Any = None

    def summary(self) -> str:
        """One line: samples kept of the total, the lag, each nonzero drop count, and the GNSS
        rows ignored for their fix quality."""
        c = self.counts
        skip = ("mag_samples", "kept", "gnss_rows_no_fix")
        drops = ", ".join(f"{k} {v}" for k, v in c.items() if k not in skip and v)
        nofix = c.get("gnss_rows_no_fix", 0)
        return (
            f"{c['kept']} of {c['mag_samples']} magnetometer samples kept, magnetometer lag "
            f"{self.mag_lag_s:.3f} s"
            + (f"; dropped: {drops}" if drops else "")
            + (f"; {nofix} GNSS rows without a fix ignored" if nofix else "")
        )


def _source(stream: Any, kind: str) -> str:
    src = getattr(stream, "source", None)
    return str(src) if src not in (None, "memory") else f"{kind} stream"


def check_stream(stream: Mapping[str, ArrayLike] | Table, kind: str) -> dict[str, NDArray]:
    """Validate one stream held in memory and return its columns as float arrays.

    Parameters
    ----------
    stream : Table or mapping of str to array_like
        The stream's columns (:data:`STREAMS` ``[kind]``); other columns are kept.
    kind : str
        ``"gnss"``, ``"attitude"``, ``"mag"`` or ``"currents"``.

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    StreamError
        One line naming the stream (its ``source`` when a :class:`~asvsim.data.Table`), the
        column and the first bad row: a missing column, columns of unequal length, fewer than
        :data:`MIN_STREAM_ROWS` rows, a NaN or infinite value in a required column or a
        present optional one, a value out of range (latitude, longitude, ``*_nT``,
        :data:`ATTITUDE_RANGES`), or times that do not increase strictly.
    """
    if kind not in STREAMS:
        raise StreamError(f"unknown stream kind {kind!r}; allowed: {', '.join(STREAMS)}")
    spec = STREAMS[kind]
    src = _source(stream, kind)
    raw = stream.columns if isinstance(stream, Table) else stream
    cols = {str(k): np.asarray(v, float).reshape(-1) for k, v in raw.items()}
    missing = [c for c in spec.required if c not in cols]
    if missing:
        raise StreamError(
            f"{src}: missing column(s) {', '.join(missing)} (a {kind} stream needs "
            f"{', '.join(spec.required)})"
        )
    lengths = {len(v) for v in cols.values()}
    if len(lengths) > 1:
        raise StreamError(f"{src}: columns have different lengths {sorted(lengths)}")
    n = lengths.pop()
    if n < MIN_STREAM_ROWS:
        raise StreamError(f"{src}: {n} row(s); a {kind} stream needs at least {MIN_STREAM_ROWS}")
    for c in (*spec.required, *(o for o in spec.optional if o in cols)):
        v = cols[c]
        bad = ~np.isfinite(v)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise StreamError(
                f"{src}: column {c}, row {j + 2}: {'NaN' if np.isnan(v[j]) else 'infinite'} value"
            )
        lohi = ATTITUDE_RANGES.get(c) if kind == "attitude" else column_range(c)
        if lohi is not None and (np.any(v < lohi[0]) or np.any(v > lohi[1])):
            j = int(np.flatnonzero((v < lohi[0]) | (v > lohi[1]))[0])
            raise StreamError(
                f"{src}: column {c}, row {j + 2}: {v[j]:g} is outside [{lohi[0]:g}, {lohi[1]:g}]"
            )
    step = np.diff(cols["time_s"])
    if np.any(step <= 0):
        j = int(np.flatnonzero(step <= 0)[0]) + 1
        what = "repeats" if step[j - 1] == 0 else "is before"
        raise StreamError(
            f"{src}: column time_s, row {j + 2}: {cols['time_s'][j]:g} {what} {cols['time_s'][j - 1]:g} "
            "of the row before; times must increase strictly (sort the stream, drop duplicates)"
        )
    return cols


def read_stream(path: str | os.PathLike, kind: str) -> Table:
    """Read and validate one stream CSV (``time_s`` and the columns of :data:`STREAMS`).

    The file is read by :func:`~asvsim.data.read_table` (UTF-8, comma-separated, BOM and CRLF
    fine, binary data refused, ``time_s`` strictly increasing, lat/lon and ``*_nT`` in range);
    then :func:`check_stream` applies the stream's own checks.

    Returns
    -------
    Table
        The stream, with ``source`` the path.

    Raises
    ------
    LogFormatError
        One line naming the file and the problem (a :class:`~asvsim.errors.StreamError` for the
        stream checks).
    """
    if kind not in STREAMS:
        raise StreamError(f"unknown stream kind {kind!r}; allowed: {', '.join(STREAMS)}")
    table = Table(read_table(path, STREAMS[kind].required), source=str(path))
    return Table(check_stream(table, kind), source=str(path))


def bracket(t_src: NDArray, t_new: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """For each ``t_new``: index ``i`` of the source interval ``[t_src[i], t_src[i+1]]`` that
    holds it, the fraction ``f = (t - t_src[i]) / (t_src[i+1] - t_src[i])`` and whether it lies
    inside ``[t_src[0], t_src[-1]]`` at all (outside: ``i`` and ``f`` are clipped)."""
    t_src = np.asarray(t_src, float)
    t_new = np.asarray(t_new, float)
    inside = (t_new >= t_src[0]) & (t_new <= t_src[-1])
    i = np.clip(np.searchsorted(t_src, t_new, side="right") - 1, 0, len(t_src) - 2)
    f = np.clip((t_new - t_src[i]) / (t_src[i + 1] - t_src[i]), 0.0, 1.0)
    return i, f, inside


def gap_mask(t_src: ArrayLike, t_new: ArrayLike, max_gap_s: float) -> NDArray:
    """True where ``t_new`` falls in an interval of ``t_src`` longer than ``max_gap_s`` (s).

    A time equal to a source sample is never in a gap (it needs no interpolation).
    """
    t_src = np.asarray(t_src, float)
    t_new = np.asarray(t_new, float)
    i, f, _ = bracket(t_src, t_new)
    on_sample = (f == 0.0) | (f == 1.0)
    return (np.diff(t_src)[i] > max_gap_s) & ~on_sample


def interpolate_attitude(
    t_src: ArrayLike, roll_deg: ArrayLike, pitch_deg: ArrayLike, yaw_deg: ArrayLike, t_new: ArrayLike
) -> tuple[NDArray, NDArray, NDArray]:
    """ZYX attitude at ``t_new`` by quaternion slerp between the bracketing samples.

    ``q(t) = slerp(q_i, q_{i+1}, (t - t_i) / (t_{i+1} - t_i))`` with ``q_i`` the quaternion of
    sample i (:func:`asvsim.frames.euler_to_quat`, :func:`asvsim.frames.slerp`, which takes
    the shorter arc): the body turns at a constant rate about one axis between two samples,
    whatever the wrap of the yaw (359 deg to 1 deg is a 2 deg turn) and however roll and yaw
    couple. Times outside the span take the end samples. Only the bracketing samples are
    converted, so a 100 Hz stream onto 10 Hz costs what the 10 Hz output does.

    Returns
    -------
    (roll_deg, pitch_deg, yaw_deg)
        Degrees; roll in (-180, 180], pitch in [-90, 90], yaw in [0, 360).
    """
    i, f, _ = bracket(t_src, t_new)
    r, p, y = (np.radians(np.asarray(a, float)) for a in (roll_deg, pitch_deg, yaw_deg))
    q = slerp(euler_to_quat(r[i], p[i], y[i]), euler_to_quat(r[i + 1], p[i + 1], y[i + 1]), f)
    roll, pitch, yaw = quat_to_euler(q)
    return np.degrees(roll), np.degrees(pitch), np.mod(np.degrees(yaw), 360.0)


def interpolate_positions(
    t_src: ArrayLike,
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    t_new: ArrayLike,
    frame: LocalFrame | None = None,
    offset_ne_m: ArrayLike | None = None,
) -> tuple[NDArray, NDArray]:
    """Latitude and longitude at ``t_new``, interpolated linearly in a local tangent plane.

    The fixes go to north/east metres in ``frame`` (default: the local frame at the first fix),
    each coordinate is interpolated linearly in time, ``offset_ne_m`` (shape ``(len(t_new), 2)``,
    north and east metres, e.g. a lever arm rotated to NED) is added, and the result returns to
    WGS84: the straight line between fixes, which interpolating degrees bends (by 0.06 m at
    the middle of 2 km north-east at 35 deg N; a degree of longitude is shorter than one of
    latitude). Longitudes come back in the input's convention (0..360 when any input
    longitude exceeds 180).
    """
    lat = np.asarray(lat_deg, float)
    lon = np.asarray(lon_deg, float)
    frame = frame or LocalFrame(float(lat[0]), float(lon[0]))
    north, east = frame.to_ned(lat, lon)
    t_src = np.asarray(t_src, float)
    t_new = np.asarray(t_new, float)
    n, e = np.interp(t_new, t_src, north), np.interp(t_new, t_src, east)
    if offset_ne_m is not None:
        off = np.asarray(offset_ne_m, float).reshape(len(t_new), 2)
        n, e = n + off[:, 0], e + off[:, 1]
    out_lat, out_lon = frame.to_geodetic(n, e)
    if np.any(lon > 180.0):
        out_lon = np.mod(out_lon, 360.0)
    return np.asarray(out_lat, float), np.asarray(out_lon, float)


def _span(t: NDArray) -> str:
    return f"{t[0]:g} to {t[-1]:g} s"


def check_overlap(
    streams: Mapping[str, Mapping[str, NDArray]], sources: Mapping[str, str], mag_lag_s: float = 0.0
) -> None:
    """Raise :class:`~asvsim.errors.StreamError` naming both files when the magnetometer's true
    times (``t_mag - mag_lag_s``) do not overlap the span of another stream in ``streams``
    (validated columns by kind, as :func:`check_stream` returns them)."""
    t = np.asarray(streams["mag"]["time_s"], float) - float(mag_lag_s)
    for kind in ("gnss", "attitude", "currents"):
        if kind not in streams:
            continue
        ts = np.asarray(streams[kind]["time_s"], float)
        if t[-1] < ts[0] or t[0] > ts[-1]:
            raise StreamError(
                f"{sources['mag']}: no time overlap with {sources[kind]} (magnetometer {_span(t)} after "
                f"the lag of {mag_lag_s:g} s, {kind} {_span(ts)}); are both on the same clock?"
            )


def merge_streams(
    gnss: Mapping[str, ArrayLike] | Table,
    attitude: Mapping[str, ArrayLike] | Table,
    mag: Mapping[str, ArrayLike] | Table,
    currents: Mapping[str, ArrayLike] | Table | None = None,
    *,
    mag_lag_s: float = 0.0,
    max_gap_s: Mapping[str, float] | None = None,
    min_fix_quality: float = DEFAULT_MIN_FIX_QUALITY,
    sensor_offset_m: ArrayLike | None = None,
) -> StreamImport:
    """Interpolate the GNSS, attitude and current streams onto the magnetometer's true times.

    Parameters
    ----------
    gnss, attitude, mag, currents : Table or mapping of str to array_like
        The streams with the columns of :data:`STREAMS` (``currents`` optional), each with
        ``time_s`` on the common clock (the magnetometer's up to ``mag_lag_s``).
    mag_lag_s : float
        Clock lag ``L`` of the magnetometer, s: a sample stamped ``t_mag`` was taken at
        ``t = t_mag - L`` (:func:`asvsim.calibration.lag.estimate_mag_lag` estimates it).
    max_gap_s : mapping, optional
        Gap limits per stream (``"gnss"``, ``"attitude"``, ``"currents"``), s; missing keys take
        :data:`DEFAULT_MAX_GAP_S`.
    min_fix_quality : float
        GNSS rows with a ``fix_quality`` below this are removed before interpolation.
    sensor_offset_m : array_like (3,), optional
        Position of the magnetometer relative to the GNSS antenna in the body frame FRD
        (forward, starboard, down), m. The logged position is then the magnetometer's:
        ``p_sensor = p_antenna + R_nb r`` (north and east; ``R_nb`` the interpolated attitude).
        None: the GNSS positions as they are.

    Returns
    -------
    StreamImport
        The survey log (see the module doc for the interpolation of each stream) and the
        counts of kept and dropped samples.

    Raises
    ------
    StreamError
        A bad stream (:func:`check_stream`), no time overlap between the magnetometer's true
        times and another stream, no GNSS row with a good fix, or no sample left.
    """
    if not np.isfinite(mag_lag_s):
        raise StreamError(f"magnetometer lag {mag_lag_s!r} s is not finite")
    if sensor_offset_m is not None:
        lever = np.asarray(sensor_offset_m, float).reshape(-1)
        if lever.shape != (3,) or not np.all(np.isfinite(lever)):
            raise StreamError(
                f"sensor offset {sensor_offset_m!r}: three finite numbers (forward, starboard, down) m"
            )
    limits = dict(DEFAULT_MAX_GAP_S)
    for k, v in dict(max_gap_s or {}).items():
        if k not in limits:
            raise StreamError(f"max_gap_s: unknown stream {k!r}; allowed: {', '.join(limits)}")
        if not (np.isfinite(v) and v > 0):
            raise StreamError(f"max_gap_s[{k!r}] {v!r} must be a positive number of seconds")
        limits[k] = float(v)
    given = {"gnss": gnss, "attitude": attitude, "mag": mag}
    if currents is not None:
        given["currents"] = currents
    sources = {k: _source(v, k) for k, v in given.items()}
    cols = {k: check_stream(v, k) for k, v in given.items()}
    g = cols["gnss"]
    counts: dict[str, int] = {"mag_samples": len(cols["mag"]["time_s"])}
    if "fix_quality" in g:
        good = g["fix_quality"] >= min_fix_quality
        counts["gnss_rows_no_fix"] = int((~good).sum())
        if good.sum() < MIN_STREAM_ROWS:
            raise StreamError(
                f"{sources['gnss']}: {int(good.sum())} row(s) with fix_quality >= {min_fix_quality:g}; "
                f"need at least {MIN_STREAM_ROWS}"
            )
        g = {k: v[good] for k, v in g.items()}
        cols["gnss"] = g
    check_overlap(cols, sources, mag_lag_s)
    m = cols["mag"]
    t = m["time_s"] - float(mag_lag_s)
    keep = np.ones(len(t), bool)
    for kind in ("gnss", "attitude", "currents"):
        if kind not in cols:
            continue
        ts = cols[kind]["time_s"]
        _, _, inside = bracket(ts, t)
        counts[f"outside_{kind}"] = int((keep & ~inside).sum())
        keep &= inside
        gap = gap_mask(ts, t, limits[kind])
        counts[f"gap_{kind}"] = int((keep & gap).sum())
        keep &= ~gap
    counts["kept"] = int(keep.sum())
    if not keep.any():
        raise StreamError(
            f"{sources['mag']}: no magnetometer sample lies within every stream outside its gaps"
        )
    tk = t[keep]
    a = cols["attitude"]
    roll, pitch, yaw = interpolate_attitude(a["time_s"], a["roll_deg"], a["pitch_deg"], a["yaw_deg"], tk)
    offset = None
    if sensor_offset_m is not None:  # the lever arm, body FRD, rotated to NED at each sample
        R = euler_to_dcm(np.radians(roll), np.radians(pitch), np.radians(yaw))
        offset = body_to_ned(R, lever)[:, :2]
    lat, lon = interpolate_positions(g["time_s"], g["lat_deg"], g["lon_deg"], tk, offset_ne_m=offset)
    out: dict[str, NDArray] = {
        "time_s": tk,
        "lat_deg": lat,
        "lon_deg": lon,
        "roll_deg": roll,
        "pitch_deg": pitch,
        "yaw_deg": yaw,
        "mag_x_nT": m["mag_x_nT"][keep],
        "mag_y_nT": m["mag_y_nT"][keep],
        "mag_z_nT": m["mag_z_nT"][keep],
    }
    if "currents" in cols:
        c = cols["currents"]
        for name in STREAMS["currents"].required[1:]:
            out[name] = np.interp(tk, c["time_s"], c[name])
    if "alt_m" in g:
        out["alt_m"] = np.interp(tk, g["time_s"], g["alt_m"])
    if "fix_quality" in g:  # the worse of the two bracketing fixes
        i, _, _ = bracket(g["time_s"], tk)
        out["fix_quality"] = np.minimum(g["fix_quality"][i], g["fix_quality"][i + 1])
    for name, v in m.items():
        if name not in out and name != "time_s":
            out[name] = v[keep]
    log = SurveyLog(out, source=f"streams ({sources['mag']})")
    return StreamImport(log, float(mag_lag_s), counts, limits, sources)


__all__ = [
    "ATTITUDE_RANGES",
    "DEFAULT_MAX_GAP_S",
    "DEFAULT_MIN_FIX_QUALITY",
    "STREAMS",
    "StreamImport",
    "StreamSpec",
    "check_overlap",
    "check_stream",
    "gap_mask",
    "interpolate_attitude",
    "interpolate_positions",
    "merge_streams",
    "read_stream",
]
