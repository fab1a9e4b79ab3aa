"""Geosoft XYZ line data from a calibrated survey log (the deliverable of a marine survey).

Layout of the file :func:`write_xyz` writes (plain ASCII, LF line ends):

* header comment lines starting with ``/``: the writer and source, the coordinate reference,
  the dummy value, then, last, the channel names aligned over their columns;
* one block per survey line, in the order the lines are first flown: a block header
  ``Line <n>`` (or ``Tie <n>`` for a tie line), then one row per sample in time order,
  whitespace-separated, right-aligned in fixed-width columns; a missing value is ``*``.

Channels, in this order (those that the log allows):

=================  =========================================================================
``fid``            fiducial: the sample's index in the source CSV (0 = first data row)
``time_s``         time of the sample (when the log has ``time_s``)
``easting_m``      X: UTM easting (the log's ``easting_m``; else from lat/lon, zone of the centre)
``northing_m``     Y: UTM northing
``F_raw_nT``       raw total field ``sqrt(mag_x^2 + mag_y^2 + mag_z^2)`` of the raw components
``F_nodiurnal_nT`` calibrated F before the diurnal correction, ``F_nT + diurnal_nT`` (with diurnal)
``diurnal_nT``     the diurnal variation removed (when the log has ``diurnal_nT``)
``F_nT``           calibrated total field (diurnal-corrected when the log has ``diurnal_nT``)
``F_levelled_nT``  levelled total field (when present)
``anomaly_nT``     magnetic anomaly (when present)
=================  =========================================================================

Lines: with a ``line_id`` column each distinct id is one block (``Line <id>``, or ``Tie <id>``
when any of its samples has a non-zero ``is_tie``); samples whose ``line_id`` is missing or
negative (turns, transits) are left out and counted in the header. Without ``line_id`` the whole
log is ``Line 1``. Precision: coordinates 1 mm, fields 0.001 nT, time 0.0001 s.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import ExportError
from asvsim.geo import UTMProjection
from asvsim.io import atomic_open

#: Geosoft's dummy (missing value) in ASCII XYZ.
XYZ_DUMMY = "*"
#: Decimals written per channel kind (coordinates to the millimetre, fields to 0.001 nT).
DECIMALS = {"time_s": 4, "easting_m": 3, "northing_m": 3}
FIELD_DECIMALS = 3
COLUMN_WIDTH = 14
#: Largest line number written: a signed 32-bit integer, which every XYZ reader can hold.
MAX_LINE_NUMBER = 2**31 - 1
#: Column names of the raw magnetometer components.
RAW_COMPONENTS = ("mag_x_nT", "mag_y_nT", "mag_z_nT")


@dataclass(frozen=True)
class XYZData:
    """What a Geosoft XYZ file holds.

    Attributes
    ----------
    channels : dict of str to ndarray (n,)
        Channel name to values (NaN = dummy), in column order, one value per log sample.
    lines : list of (kind, number, indices)
        One entry per block: ``"Line"`` or ``"Tie"``, the line number and the sample indices.
    crs : str
        The coordinate reference of easting_m/northing_m (text for the header).
    dropped : int
        Samples left out (missing or negative line_id).
    """

    channels: dict[str, NDArray]
    lines: list[tuple[str, int, NDArray]]
    crs: str
    dropped: int


def _lines(cols: Mapping[str, NDArray], n: int) -> tuple[list[tuple[str, int, NDArray]], int]:
    if "line_id" not in cols:
        return [("Line", 1, np.arange(n))], 0
    lid = np.asarray(cols["line_id"], float)
    on = np.isfinite(lid) & (lid >= 0)
    bad = on & ((lid != np.round(lid)) | (lid > MAX_LINE_NUMBER))
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise ExportError(
            f"column line_id, row {j + 2}: {lid[j]:g} is not a line number "
            f"(an integer up to {MAX_LINE_NUMBER})"
        )
    tie = np.asarray(cols["is_tie"], float) if "is_tie" in cols else np.zeros(n)
    ids = lid[on].astype(np.int64)
    if ids.size == 0:
        raise ExportError("column line_id: no sample is on a line (every line_id is missing or negative)")
    _, first = np.unique(ids, return_index=True)
    order = ids[np.sort(first)]
    idx = np.flatnonzero(on)
    out = []
    for k in order:
        rows = idx[ids == k]
        kind = "Tie" if np.any(np.nan_to_num(tie[rows]) != 0) else "Line"
        out.append((kind, int(k), rows))
    return out, int((~on).sum())


def xyz_data(cols: Mapping[str, NDArray]) -> XYZData:
    """The channels and line blocks of a calibrated log's columns (see the module docstring).

    Raises
    ------
    ExportError
        No positions (easting_m/northing_m or lat_deg/lon_deg), no field channel, or a
        ``line_id`` that is not an integer.
    """
    n = len(next(iter(cols.values()))) if cols else 0
    if n == 0:
        raise ExportError("the log has no samples")
    ch: dict[str, NDArray] = {"fid": np.arange(n, dtype=float)}
    if "time_s" in cols:
        ch["time_s"] = np.asarray(cols["time_s"], float)
    has_ll = "lat_deg" in cols and "lon_deg" in cols
    if has_ll:
        lat, lon = np.asarray(cols["lat_deg"], float), np.asarray(cols["lon_deg"], float)
        ok = np.isfinite(lat) & np.isfinite(lon)
        utm = UTMProjection.for_points(lat[ok], lon[ok]) if ok.any() else None
    if "easting_m" in cols and "northing_m" in cols:
        e, nn = np.asarray(cols["easting_m"], float), np.asarray(cols["northing_m"], float)
        crs = "the log's easting_m/northing_m columns"
        if has_ll and utm is not None:
            crs += f" (UTM zone of the survey centre: {utm.crs.name}, EPSG:{utm.crs.to_epsg()})"
    elif has_ll and utm is not None:
        e, nn = np.full(n, np.nan), np.full(n, np.nan)
        e[ok], nn[ok] = utm.forward(lat[ok], lon[ok])
        crs = f"{utm.crs.name} (EPSG:{utm.crs.to_epsg()}), from lat_deg/lon_deg"
    else:
        raise ExportError("the log has no positions: columns easting_m,northing_m or lat_deg,lon_deg")
    ch["easting_m"], ch["northing_m"] = e, nn
    if all(c in cols for c in RAW_COMPONENTS):
        ch["F_raw_nT"] = np.sqrt(sum(np.asarray(cols[c], float) ** 2 for c in RAW_COMPONENTS))
    if "F_nT" in cols:
        F = np.asarray(cols["F_nT"], float)
        if "diurnal_nT" in cols:
            dv = np.asarray(cols["diurnal_nT"], float)
            ch["F_nodiurnal_nT"] = F + dv
            ch["diurnal_nT"] = dv
        ch["F_nT"] = F
    for c in ("F_levelled_nT", "anomaly_nT"):
        if c in cols:
            ch[c] = np.asarray(cols[c], float)
    if not any(k.endswith("_nT") for k in ch):
        raise ExportError("the log has no field channel (F_nT, mag_x/y/z_nT, F_levelled_nT or anomaly_nT)")
    lines, dropped = _lines(cols, n)
    return XYZData(ch, lines, crs, dropped)


def _cell(name: str, v: float) -> str:
    if not np.isfinite(v):
        return XYZ_DUMMY
    if name == "fid":
        return str(int(v))
    return f"{v:.{DECIMALS.get(name, FIELD_DECIMALS)}f}"


def xyz_text(data: XYZData, source: str = "", version: str = "") -> str:
    """The Geosoft XYZ text of :class:`XYZData` (see the module docstring)."""
    names = list(data.channels)
    w = max(COLUMN_WIDTH, *(len(s) + 1 for s in names))
    head = [
        f"/ Geosoft XYZ line data written by asvsim {version}".rstrip(),
        f"/ source: {source}" if source else "/ source: memory",
        f"/ X = easting_m, Y = northing_m: {data.crs}",
        f"/ fid = sample index in the source (0 = first data row); dummy (missing) value: {XYZ_DUMMY}",
    ]
    if data.dropped:
        head.append(
            f"/ {data.dropped} samples off the survey lines (line_id missing or negative) not written"
        )
    head.append("/" + "".join(s.rjust(w) for s in names)[1:])
    body = []
    cols = [data.channels[k] for k in names]
    for kind, number, rows in data.lines:
        body.append(f"{kind} {number}")
        for r in rows:
            body.append("".join(_cell(k, c[r]).rjust(w) for k, c in zip(names, cols, strict=True)))
    return "\n".join(head + body) + "\n"


def write_xyz(
    path: str | os.PathLike, cols: Mapping[str, NDArray], source: str = "", version: str = ""
) -> XYZData:
    """Write a calibrated log's columns (``read_table`` of calibrated.csv) as Geosoft XYZ,
    atomically; returns what was written."""
    data = xyz_data(cols)
    text = xyz_text(data, source, version)
    with atomic_open(path, "w", newline="\n") as f:
        f.write(text)
    return data
