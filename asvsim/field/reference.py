"""Core (main) geomagnetic field from the WMM and IGRF spherical-harmonic models.

``reference_field`` returns the model field in the local NED frame of each position
(X north, Y east, Z down, nT), for geodetic WGS84 positions and a date. The models:

========  =========================================  ==================  ================
name      coefficients                               validity            evaluated by
========  =========================================  ==================  ================
WMM2015   WMM2015v2 (out-of-cycle release of 2019)   2015.0 - 2020.0     pygeomag
WMM2020   WMM2020                                    2020.0 - 2025.0     pygeomag
WMM2025   WMM2025                                    2025.0 - 2030.0     pygeomag
IGRF      IGRF-14                                    1900.0 - 2030.0     ppigrf
========  =========================================  ==================  ================

Each model is one entry of a registry (:data:`_REGISTRY`) holding its validity interval and
an evaluator; adding a model is adding an entry.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import io
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import show
from asvsim.errors import FieldModelError

#: Metres per kilometre (the models take heights in km).
M_PER_KM = 1000.0
#: Geodetic latitude limit in degrees.
LAT_LIMIT_DEG = 90.0
#: Lowest height (m above the WGS84 ellipsoid) the models are meant for (WMM: -1 km).
ALT_MIN_M = -1000.0
#: Highest height (m above the WGS84 ellipsoid) the models are meant for (WMM: 850 km).
ALT_MAX_M = 850_000.0


@dataclass(frozen=True)
class _Model:
    """One registry entry: validity interval (decimal years) and an evaluator.

    ``evaluate(lat_deg, lon_deg, alt_m, year, extrapolate) -> (n, 3)`` NED nT, inputs 1-D.
    """

    name: str
    valid_from: float
    valid_to: float
    description: str
    evaluate: Callable[[NDArray, NDArray, NDArray, float, bool], NDArray]


@lru_cache(maxsize=8)
def _geomag(cof_name: str):
    """A pygeomag evaluator for one coefficient file shipped with pygeomag (cached)."""
    from pygeomag import GeoMag

    return GeoMag(coefficients_file=f"wmm{os.sep}{cof_name}")


def _wmm_evaluator(cof_name: str) -> Callable[[NDArray, NDArray, NDArray, float, bool], NDArray]:
    def evaluate(lat, lon, alt_m, year, extrapolate):
        gm = _geomag(cof_name)
        out = np.empty((lat.size, 3))
        for k in range(lat.size):
            r = gm.calculate(
                float(lat[k]),
                float(lon[k]),
                float(alt_m[k]) / M_PER_KM,
                float(year),
                allow_date_outside_lifespan=extrapolate,
            )
            out[k] = (r.x, r.y, r.z)
        return out

    return evaluate


#: IGRF epoch spacing (years): extrapolation continues the first/last interval's trend.
IGRF_EPOCH_STEP_YEARS = 5.0
#: IGRF-14 coefficient span (decimal years).
IGRF_SPAN = (1900.0, 2030.0)


def _igrf_at(lat, lon, alt_m, year):
    import ppigrf

    # ppigrf.igrf takes (lon, lat, height_km, date) in GEODETIC coordinates and returns
    # (east, north, up) components: NED down is minus its up component.
    # ppigrf prints a warning on stdout outside its coefficients: keep stdout clean.
    with contextlib.redirect_stdout(io.StringIO()):
        be, bn, bu = ppigrf.igrf(lon, lat, alt_m / M_PER_KM, year_to_datetime(year))
    return np.stack([bn.reshape(-1), be.reshape(-1), -bu.reshape(-1)], axis=-1)


def _igrf_evaluate(lat, lon, alt_m, year, extrapolate):
    lo, hi = IGRF_SPAN
    if lo <= year <= hi:
        return _igrf_at(lat, lon, alt_m, year)
    # Outside the coefficients the field is extrapolated linearly in time from the nearest
    # 5-year interval (the model is linear in its coefficients, so this is the usual
    # secular-variation extrapolation of the coefficients).
    edge = hi if year > hi else lo
    inner = edge - IGRF_EPOCH_STEP_YEARS if year > hi else edge + IGRF_EPOCH_STEP_YEARS
    b_edge = _igrf_at(lat, lon, alt_m, edge)
    b_inner = _igrf_at(lat, lon, alt_m, inner)
    return b_edge + (year - edge) * (b_edge - b_inner) / (edge - inner)


_REGISTRY: dict[str, _Model] = {
    "WMM2015": _Model(
        "WMM2015", 2015.0, 2020.0, "WMM2015v2 (2019 revision)", _wmm_evaluator("WMM_2015v2.COF")
    ),
    "WMM2020": _Model("WMM2020", 2020.0, 2025.0, "WMM2020", _wmm_evaluator("WMM_2020.COF")),
    "WMM2025": _Model("WMM2025", 2025.0, 2030.0, "WMM2025", _wmm_evaluator("WMM_2025.COF")),
    "IGRF": _Model("IGRF", *IGRF_SPAN, "IGRF-14 (ppigrf)", _igrf_evaluate),
}

#: Names of the supported core-field models.
MODELS: tuple[str, ...] = tuple(_REGISTRY)


def model_validity(model: str) -> tuple[float, float]:
    """Validity interval ``(from, to)`` in decimal years of a model name."""
    return _get_model(model).valid_from, _get_model(model).valid_to


def _get_model(model: str) -> _Model:
    try:
        return _REGISTRY[str(model)]
    except KeyError:
        raise FieldModelError(f"unknown field model {show(model)}; allowed: {', '.join(MODELS)}") from None


def decimal_year(date: _dt.date | _dt.datetime | float | int | str) -> float:
    """Decimal year of a date.

    Parameters
    ----------
    date : datetime.date, datetime.datetime, float, int or str
        A date (midnight UTC), a datetime (naive = UTC; aware ones are converted to UTC),
        a decimal year such as ``2025.5``, or a string: ISO ``YYYY-MM-DD``,
        ``YYYY-MM-DDTHH:MM:SS`` or a decimal year.

    Returns
    -------
    float
        ``year + (t - Jan 1) / (length of that year)``, with the time of day counted.

    Raises
    ------
    FieldModelError
        If the value cannot be read as a date.
    """
    if isinstance(date, bool):
        raise FieldModelError(f"date {show(date)} is not a date or a decimal year")
    if isinstance(date, (int, float, np.integer, np.floating)):
        y = float(date)
        if not math.isfinite(y):
            raise FieldModelError(f"date {show(date)} is not a finite decimal year")
        return y
    if isinstance(date, str):
        text = date.strip()
        try:
            return decimal_year(float(text))
        except ValueError:
            pass
        try:
            parsed = _dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
        except ValueError:
            raise FieldModelError(
                f"date {show(date)} is not YYYY-MM-DD, an ISO datetime or a decimal year"
            ) from None
        return decimal_year(parsed)
    if isinstance(date, _dt.datetime):
        if date.tzinfo is not None:
            date = date.astimezone(_dt.UTC).replace(tzinfo=None)
        start = _dt.datetime(date.year, 1, 1)
        end = _dt.datetime(date.year + 1, 1, 1)
        return date.year + (date - start).total_seconds() / (end - start).total_seconds()
    if isinstance(date, _dt.date):
        return decimal_year(_dt.datetime(date.year, date.month, date.day))
    raise FieldModelError(f"date {show(date)} is not a date or a decimal year")


def year_to_datetime(year: float) -> _dt.datetime:
    """Inverse of :func:`decimal_year`: the naive UTC datetime of a decimal year."""
    y = int(math.floor(year))
    start = _dt.datetime(y, 1, 1)
    end = _dt.datetime(y + 1, 1, 1)
    return start + (end - start) * (year - y)


def check_date(model: str, date, allow_extrapolation: bool = False) -> float:
    """Decimal year of ``date``, checked against ``model``'s validity.

    Raises
    ------
    FieldModelError
        Unknown model, unreadable date, or a date outside the validity interval while
        ``allow_extrapolation`` is false.
    """
    m = _get_model(model)
    year = decimal_year(date)
    if not allow_extrapolation and not (m.valid_from <= year <= m.valid_to):
        raise FieldModelError(
            f"date {year:.4f} is outside the validity of {m.name} "
            f"({m.valid_from:.1f}-{m.valid_to:.1f}); pick another model or allow "
            "extrapolation (allow_extrapolation, --allow-extrapolation)"
        )
    return year


def reference_field(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike = 0.0,
    date: _dt.date | _dt.datetime | float | str | None = None,
    model: str = "WMM2025",
    allow_extrapolation: bool = False,
) -> NDArray[np.float64]:
    """Core geomagnetic field vector from a WMM or IGRF model.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Geodetic (WGS84) latitude in [-90, 90] and longitude in degrees (any longitude is
        wrapped to [-180, 180)). Broadcast against each other and ``alt_m``.
    alt_m : array_like, optional
        Height above the WGS84 ellipsoid in metres (negative below it), within
        [-1 km, 850 km]. Default 0.
    date : datetime.date, datetime.datetime, float or str
        Epoch of the field (required; see :func:`decimal_year`).
    model : str, optional
        One of :data:`MODELS`. Default ``"WMM2025"``.
    allow_extrapolation : bool, optional
        Evaluate outside the model's validity interval instead of raising (WMM: secular
        variation extrapolated linearly; IGRF: linear in time from the nearest 5-year
        interval of its coefficients).

    Returns
    -------
    ndarray
        Field (X north, Y east, Z down) in nT in the local NED frame of each position:
        shape ``(3,)`` for scalar inputs, ``(n, 3)`` for inputs that broadcast to ``n``
        points (multi-dimensional inputs are flattened).

    Raises
    ------
    FieldModelError
        Unknown model, date outside the validity interval, non-finite or out-of-range
        position or height.

    Notes
    -----
    The WMM models are evaluated point by point in pure Python (about 0.1 ms per point):
    do not call this per simulation sample; :class:`asvsim.field.MagneticWorld` evaluates it
    a few times and keeps a first-order expansion.
    """
    m = _get_model(model)
    if date is None:
        raise FieldModelError("reference_field needs a date (datetime.date or decimal year)")
    year = check_date(model, date, allow_extrapolation)
    lat, lon, alt = np.broadcast_arrays(
        np.asarray(lat_deg, float), np.asarray(lon_deg, float), np.asarray(alt_m, float)
    )
    scalar = lat.ndim == 0
    lat, lon, alt = (np.atleast_1d(a).reshape(-1) for a in (lat, lon, alt))
    for name, a in (("lat_deg", lat), ("lon_deg", lon), ("alt_m", alt)):
        if not np.all(np.isfinite(a)):
            raise FieldModelError(f"{name} must be finite, got {show(a[~np.isfinite(a)][0])}")
    if np.any(np.abs(lat) > LAT_LIMIT_DEG):
        bad = lat[np.abs(lat) > LAT_LIMIT_DEG][0]
        raise FieldModelError(f"lat_deg {show(bad)} is outside [-90, 90]")
    if np.any((alt < ALT_MIN_M) | (alt > ALT_MAX_M)):
        bad = alt[(alt < ALT_MIN_M) | (alt > ALT_MAX_M)][0]
        raise FieldModelError(f"alt_m {show(bad)} is outside [{ALT_MIN_M:g}, {ALT_MAX_M:g}] m")
    lon = (lon + 180.0) % 360.0 - 180.0
    out = m.evaluate(lat, lon, alt, year, allow_extrapolation)
    return out[0] if scalar else out
