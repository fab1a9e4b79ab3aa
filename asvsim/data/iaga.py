"""IAGA-2002, the INTERMAGNET exchange format of geomagnetic observatory and variometer data.

A file is text records of 70 characters (docs/processing.md has the layout):

* 12 mandatory header records (``Format``, ``Source of Data``, ``Station Name``, ``IAGA Code``,
  ``Geodetic Latitude``, ``Geodetic Longitude``, ``Elevation``, ``Reported``, ``Sensor
  Orientation``, ``Digital Sampling``, ``Data Interval Type``, ``Data Type``; optionally
  ``Publication Date``): a space in column 1, the label from column 2, the value from column
  25, a ``|`` in column 70;
* any number of comment records (`` # ...`` ending in ``|``);
* one data header record ``DATE       TIME         DOY     ABCX      ABCY      ABCZ      ABCF   |``
  naming the four elements (IAGA code + element letter);
* data records: ``YYYY-MM-DD hh:mm:ss.sss DDD`` (UTC) and four values ``F10.2``.

The four elements are those of ``Reported``: ``XYZF``, ``HDZF`` or ``DHZF`` (also with ``G``,
the difference ``F(vector) - F(scalar)``, in place of ``F``); X north, Y east, Z down and H, F
in nT, D (declination, east positive) in minutes of arc. ``99999`` marks a missing value and
``88888`` an element not recorded: both are read as NaN.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data.surveylog import format_utc, parse_utc
from asvsim.data.table import read_text
from asvsim.errors import LogFormatError
from asvsim.io import atomic_open

#: Length of every record, characters (the format's definition).
RECORD_LENGTH = 70
#: Column (0-based) where a header record's value starts (column 25 of the format).
VALUE_COLUMN = 24
#: Values at or above this are the format's missing-value markers (99999: missing, 88888: not
#: recorded; 9's and 8's fill the field).
MISSING_AT_OR_ABOVE = 88888.0
#: The value written for a missing element.
MISSING_VALUE = 99999.0
#: Minutes of arc per radian (D is reported in minutes of arc).
ARCMIN_PER_RAD = 60.0 * 180.0 / math.pi
#: The ``Reported`` orientations understood (the fourth letter F or G).
REPORTED = ("XYZF", "HDZF", "DHZF", "XYZG", "HDZG", "DHZG")
#: Header labels in the order the format lists them (the writer writes these).
HEADER_LABELS = (
    "Format",
    "Source of Data",
    "Station Name",
    "IAGA Code",
    "Geodetic Latitude",
    "Geodetic Longitude",
    "Elevation",
    "Reported",
    "Sensor Orientation",
    "Digital Sampling",
    "Data Interval Type",
    "Data Type",
)

_CANONICAL = {lab.lower(): lab for lab in (*HEADER_LABELS, "Publication Date")}


@dataclass
class IagaRecord:
    """The content of an IAGA-2002 file.

    Attributes
    ----------
    time_utc_s : ndarray (n,)
        Sample times, POSIX seconds (UTC), strictly increasing.
    ned_nT : ndarray (n, 3)
        The vector field X (north), Y (east), Z (down) in nT (converted from H, D when the file
        reports HDZ: ``X = H cos D``, ``Y = H sin D``); NaN where an element is missing.
    F_nT : ndarray (n,)
        Total field, nT: the reported F, or for a G file ``|B| - G``; NaN where missing.
    header : dict of str to str
        The header records (label -> value) and ``comments`` (the comment lines joined).
    source : str
        The file read.
    """

    time_utc_s: NDArray
    ned_nT: NDArray
    F_nT: NDArray
    header: dict = field(default_factory=dict)
    source: str = "memory"

    @property
    def reported(self) -> str:
        """The ``Reported`` header value, e.g. ``"XYZF"``."""
        return self.header.get("Reported", "XYZF")


def _elements_to_ned(reported: str, v: NDArray) -> tuple[NDArray, NDArray]:
    """(n, 3) NED and (n,) F from the (n, 4) values of a ``Reported`` orientation."""
    a, b, z, f = (v[:, k] for k in range(4))
    if reported.startswith("XYZ"):
        x, y = a, b
    else:
        h, d_arcmin = (a, b) if reported.startswith("HD") else (b, a)
        d = d_arcmin / ARCMIN_PER_RAD
        x, y = h * np.cos(d), h * np.sin(d)
    ned = np.column_stack([x, y, z])
    F = f if reported.endswith("F") else np.linalg.norm(ned, axis=1) - f
    return ned, F


def read_iaga2002(path: str | os.PathLike) -> IagaRecord:
    """Read an IAGA-2002 file.

    Parameters
    ----------
    path : path-like
        The file (UTF-8 or ASCII text; LF or CRLF record ends).

    Returns
    -------
    IagaRecord

    Raises
    ------
    LogFormatError
        One line naming the file (and line): not IAGA-2002, a ``Reported`` orientation other
        than :data:`REPORTED`, no data header record, a data record that is not a date, a time
        and four numbers, no data rows, or times that do not increase strictly.
    """
    path = Path(path)
    text = read_text(path, "IAGA-2002 file")
    lines = text.splitlines()
    header: dict[str, str] = {}
    comments: list[str] = []
    k = 0
    while k < len(lines):
        line = lines[k]
        stripped = line.strip()
        if stripped.upper().startswith("DATE") and "TIME" in stripped.upper():
            break
        if stripped.startswith("#"):
            comments.append(stripped.rstrip("|").lstrip("#").strip())
        elif stripped:
            body = line.rstrip().rstrip("|")
            if len(body) > VALUE_COLUMN and body[:VALUE_COLUMN].strip():
                label = body[:VALUE_COLUMN].strip()
                header[_CANONICAL.get(label.lower(), label)] = body[VALUE_COLUMN:].strip()
            else:
                raise LogFormatError(
                    f"{path}: line {k + 1}: not an IAGA-2002 header record: {stripped[:40]!r}"
                )
        k += 1
    fmt = header.get("Format", "")
    if "IAGA-2002" not in fmt.upper().replace(" ", ""):
        raise LogFormatError(f"{path}: not an IAGA-2002 file (its Format record is {fmt or 'missing'!r})")
    if k == len(lines):
        raise LogFormatError(f"{path}: no data header record (DATE TIME DOY ...)")
    reported = header.get("Reported", "XYZF").upper().replace(" ", "")
    if reported not in REPORTED:
        raise LogFormatError(
            f"{path}: Reported {reported!r} is not supported; asvsim reads {', '.join(REPORTED)}"
        )
    header["Reported"] = reported
    if comments:
        header["comments"] = "\n".join(comments)
    times, values = [], []
    for j in range(k + 1, len(lines)):
        parts = lines[j].split()
        if not parts:
            continue
        if len(parts) != 7:
            raise LogFormatError(
                f"{path}: line {j + 1}: expected DATE TIME DOY and four values, found {len(parts)} fields"
            )
        times.append(parse_utc(f"{parts[0]}T{parts[1]}", f"{path}: line {j + 1}: DATE TIME", LogFormatError))
        try:
            values.append([float(p) for p in parts[3:]])
        except ValueError:
            raise LogFormatError(
                f"{path}: line {j + 1}: a value is not a number: {lines[j].strip()!r}"
            ) from None
    if not times:
        raise LogFormatError(f"{path}: no data rows after the data header record")
    t = np.asarray(times)
    step = np.diff(t)
    if np.any(step <= 0):
        j = int(np.flatnonzero(step <= 0)[0]) + 1
        raise LogFormatError(
            f"{path}: data row {j + 1}: {format_utc(t[j])[0]} does not follow {format_utc(t[j - 1])[0]}; "
            "times must increase strictly (sort the file)"
        )
    v = np.asarray(values, float)
    v[~np.isfinite(v) | (v >= MISSING_AT_OR_ABOVE)] = np.nan
    ned, F = _elements_to_ned(reported, v)
    return IagaRecord(t, ned, F, header, str(path))


def _record(label: str, value: str) -> str:
    return f" {label:<{VALUE_COLUMN - 1}}{value}"[: RECORD_LENGTH - 1].ljust(RECORD_LENGTH - 1) + "|"


def write_iaga2002(
    path: str | os.PathLike,
    time_utc_s: ArrayLike,
    ned_nT: ArrayLike,
    F_nT: ArrayLike | None = None,
    *,
    code: str = "ASV",
    station: str = "Asvsim base station",
    lat_deg: float = 0.0,
    lon_deg: float = 0.0,
    elevation_m: float = 0.0,
    source: str = "asvsim",
    data_type: str = "variation",
    interval: str = "1-second",
    comments: tuple[str, ...] = (),
) -> Path:
    """Write an IAGA-2002 file reporting XYZF, atomically.

    Parameters
    ----------
    path : path-like
    time_utc_s : array_like (n,)
        POSIX seconds (UTC), strictly increasing.
    ned_nT : array_like (n, 3)
        X (north), Y (east), Z (down), nT; NaN is written as 99999.00.
    F_nT : array_like (n,), optional
        Total field, nT (default ``|B|`` of ``ned_nT``).
    code, station, lat_deg, lon_deg, elevation_m, source, data_type, interval, comments
        Header content (``code`` names the data columns: ``ASVX ASVY ASVZ ASVF``).
    """
    t = np.asarray(time_utc_s, float).reshape(-1)
    b = np.asarray(ned_nT, float).reshape(-1, 3)
    F = np.linalg.norm(b, axis=1) if F_nT is None else np.asarray(F_nT, float).reshape(-1)
    if not (len(t) == len(b) == len(F)) or len(t) == 0:
        raise LogFormatError(f"write_iaga2002: {len(t)} times, {len(b)} vectors, {len(F)} F values")
    if np.any(np.diff(t) <= 0):
        raise LogFormatError("write_iaga2002: times must increase strictly")
    values = {
        "Format": "IAGA-2002",
        "Source of Data": source,
        "Station Name": station,
        "IAGA Code": code.upper()[:3],
        "Geodetic Latitude": f"{lat_deg:.3f}",
        "Geodetic Longitude": f"{lon_deg % 360.0:.3f}",
        "Elevation": f"{elevation_m:.0f}",
        "Reported": "XYZF",
        "Sensor Orientation": "XYZ",
        "Digital Sampling": "1 second",
        "Data Interval Type": interval,
        "Data Type": data_type,
    }
    c = code.upper()[:3].ljust(3)
    cols = "".join(f"{c + e:<10}" for e in "XYZF").rstrip()
    lines = [_record(lab, values[lab]) for lab in HEADER_LABELS]
    lines += [f" # {text}"[: RECORD_LENGTH - 1].ljust(RECORD_LENGTH - 1) + "|" for text in comments]
    lines.append(f"DATE       TIME         DOY     {cols}".ljust(RECORD_LENGTH - 1) + "|")
    data = np.column_stack([b, F])
    data = np.where(np.isfinite(data), data, MISSING_VALUE)
    epoch = _dt.datetime(1970, 1, 1)
    for ti, row in zip(t, data, strict=True):
        ms = int(round(ti * 1000.0))
        d = epoch + _dt.timedelta(milliseconds=ms)
        stamp = d.strftime("%Y-%m-%d %H:%M:%S") + f".{ms % 1000:03d} {d.timetuple().tm_yday:03d}   "
        lines.append(stamp + "".join(f"{v:10.2f}" for v in row))
    with atomic_open(path, "w", newline="\n") as f:
        f.write("\n".join(lines) + "\n")
    return Path(path)


__all__ = ["IagaRecord", "read_iaga2002", "write_iaga2002"]
