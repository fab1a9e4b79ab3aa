"""Core (main) geomagnetic field from the WMM and IGRF spherical-harmonic models.

``reference_field`` returns the model field in the local NED frame of each position
(X north, Y east, Z down, nT), for geodetic WGS84 positions and a date. The models, named as
their publishers name them:

=========  ==============================================  ===============  ==============
name       release (coefficients)                          validity         evaluated by
=========  ==============================================  ===============  ==============
WMM2010    WMM2010, Nov 2009 (WMM_2010.COF)                2010.0 - 2015.0  pygeomag
WMM2015    WMM2015, original release Dec 2014 (WMM_2015)   2015.0 - 2020.0  pygeomag
WMM2015v2  WMM2015v2, out-of-cycle revision Sep 2018 [*]_  2015.0 - 2020.0  pygeomag
WMM2020    WMM2020, Dec 2019                               2020.0 - 2025.0  pygeomag
WMM2025    WMM2025, Nov 2024                               2025.0 - 2030.0  pygeomag
WMMHR2025  WMMHR2025 high resolution (degree 133), Nov 2024  2025.0 - 2030.0  pygeomag
IGRF13     IGRF-13, Dec 2019 (IGRF13.shc)                  1900.0 - 2025.0  ppigrf
IGRF14     IGRF-14, Nov 2024 (IGRF14.shc)                  1900.0 - 2030.0  ppigrf
IGRF       the latest IGRF, i.e. IGRF14                    1900.0 - 2030.0  ppigrf
=========  ==============================================  ===============  ==============

.. [*] dated 09/18/2018 in its coefficient file, published by NOAA in February 2019.

``model="auto"`` (:data:`AUTO`, the default) picks, for the date, the newest WMM of
:data:`AUTO_WMM` whose validity covers it — the original release of each epoch, the one a
surveyor had at the time (so 2018-05-25 is WMM2015, not WMM2015v2) — and IGRF14 outside
every WMM (before 2010.0; after 2030.0 the IGRF14 range check applies).
:func:`resolve_model` returns the concrete name a request resolves to, for outputs to record.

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
from asvsim.errors import FieldModelError, ModelValidityError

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


@lru_cache(maxsize=16)
def _geomag(cof_name: str, high_resolution: bool = False):
    """A pygeomag evaluator for one coefficient file shipped with pygeomag (cached).

    pygeomag reads a file up to degree 12 unless ``high_resolution`` (degree 133, WMMHR).
    """
    from pygeomag import GeoMag

    return GeoMag(coefficients_file=f"wmm{os.sep}{cof_name}", high_resolution=high_resolution)


def _wmm_evaluator(
    cof_name: str, high_resolution: bool = False
) -> Callable[[NDArray, NDArray, NDArray, float, bool], NDArray]:
    def evaluate(lat, lon, alt_m, year, extrapolate):
        gm = _geomag(cof_name, high_resolution)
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
#: Coefficient span (decimal years) of each IGRF generation shipped with ppigrf.
IGRF_SPANS = {"IGRF13": (1900.0, 2025.0), "IGRF14": (1900.0, 2030.0)}
#: IGRF-14 coefficient span (decimal years).
IGRF_SPAN = IGRF_SPANS["IGRF14"]


def _igrf_at(lat, lon, alt_m, year, shc_name):
    import ppigrf

    shc = os.path.join(os.path.dirname(ppigrf.__file__), shc_name)
    # ppigrf.igrf takes (lon, lat, height_km, date) in GEODETIC coordinates and returns
    # (east, north, up) components: NED down is minus its up component.
    # ppigrf prints a warning on stdout outside its coefficients: keep stdout clean.
    with contextlib.redirect_stdout(io.StringIO()):
        be, bn, bu = ppigrf.igrf(lon, lat, alt_m / M_PER_KM, year_to_datetime(year), coeff_fn=shc)
    return np.stack([bn.reshape(-1), be.reshape(-1), -bu.reshape(-1)], axis=-1)


def _igrf_evaluator(generation: str) -> Callable[[NDArray, NDArray, NDArray, float, bool], NDArray]:
    lo, hi = IGRF_SPANS[generation]
    shc_name = f"{generation}.shc"

    def evaluate(lat, lon, alt_m, year, extrapolate):
        if lo <= year <= hi:
            return _igrf_at(lat, lon, alt_m, year, shc_name)
        # Outside the coefficients the field is extrapolated linearly in time from the
        # nearest 5-year interval (the model is linear in its coefficients, so this is the
        # usual secular-variation extrapolation of the coefficients).
        edge = hi if year > hi else lo
        inner = edge - IGRF_EPOCH_STEP_YEARS if year > hi else edge + IGRF_EPOCH_STEP_YEARS
        b_edge = _igrf_at(lat, lon, alt_m, edge, shc_name)
        b_inner = _igrf_at(lat, lon, alt_m, inner, shc_name)
        return b_edge + (year - edge) * (b_edge - b_inner) / (edge - inner)

    return evaluate


_REGISTRY: dict[str, _Model] = {
    "WMM2010": _Model("WMM2010", 2010.0, 2015.0, "WMM2010 (Nov 2009)", _wmm_evaluator("WMM_2010.COF")),
    "WMM2015": _Model(
        "WMM2015", 2015.0, 2020.0, "WMM2015, original release (Dec 2014)", _wmm_evaluator("WMM_2015.COF")
    ),
    "WMM2015v2": _Model(
        "WMM2015v2",
        2015.0,
        2020.0,
        "WMM2015v2, out-of-cycle revision (Sep 2018, published Feb 2019)",
        _wmm_evaluator("WMM_2015v2.COF"),
    ),
    "WMM2020": _Model("WMM2020", 2020.0, 2025.0, "WMM2020 (Dec 2019)", _wmm_evaluator("WMM_2020.COF")),
    "WMM2025": _Model("WMM2025", 2025.0, 2030.0, "WMM2025 (Nov 2024)", _wmm_evaluator("WMM_2025.COF")),
    "WMMHR2025": _Model(
        "WMMHR2025",
        2025.0,
        2030.0,
        "WMMHR2025, high resolution to degree 133 (Nov 2024)",
        _wmm_evaluator("WMMHR_2025.COF", high_resolution=True),
    ),
    "IGRF13": _Model("IGRF13", *IGRF_SPANS["IGRF13"], "IGRF-13 (Dec 2019)", _igrf_evaluator("IGRF13")),
    "IGRF14": _Model("IGRF14", *IGRF_SPANS["IGRF14"], "IGRF-14 (Nov 2024)", _igrf_evaluator("IGRF14")),
}

#: Names that stand for another model: the latest IGRF generation.
_ALIASES: dict[str, str] = {"IGRF": "IGRF14"}

#: The request that picks a model from the date (:func:`resolve_model`).
AUTO = "auto"
#: WMM releases ``auto`` chooses from, oldest first: the original release of each epoch.
AUTO_WMM: tuple[str, ...] = ("WMM2010", "WMM2015", "WMM2020", "WMM2025")
#: Model ``auto`` falls back on outside every WMM of :data:`AUTO_WMM`.
AUTO_FALLBACK = "IGRF14"

#: Names of the supported core-field models (``"auto"`` is accepted besides them).
MODELS: tuple[str, ...] = (*_REGISTRY, *_ALIASES)
#: Every accepted ``model`` value: :data:`AUTO` and :data:`MODELS`.
MODEL_CHOICES: tuple[str, ...] = (AUTO, *MODELS)


def model_validity(model: str) -> tuple[float, float]:
    """Validity interval ``(from, to)`` in decimal years of a model name (not ``auto``)."""
    m = _get_model(model)
    return m.valid_from, m.valid_to


def model_description(model: str) -> str:
    """The release a model name stands for, e.g. ``"WMM2015, original release (Dec 2014)"``."""
    return _get_model(model).description


def _check_name(model: str) -> str:
    name = str(model)
    if name != AUTO and name not in _REGISTRY and name not in _ALIASES:
        raise FieldModelError(f"unknown field model {show(model)}; allowed: {', '.join(MODEL_CHOICES)}")
    return name


def _get_model(model: str) -> _Model:
    name = _check_name(model)
    if name == AUTO:
        raise FieldModelError("model 'auto' has no fixed validity: resolve it for a date (resolve_model)")
    return _REGISTRY[_ALIASES.get(name, name)]


def resolve_model(model: str, date) -> str:
    """Concrete model name a request stands for on ``date``.

    ``"auto"`` gives the newest WMM of :data:`AUTO_WMM` whose validity covers the date
    (2010.0-2015.0 WMM2010, 2015.0-2020.0 WMM2015 — the original release, 2020.0-2025.0
    WMM2020, 2025.0-2030.0 WMM2025) and :data:`AUTO_FALLBACK` (IGRF14) outside them all;
    an alias (``"IGRF"``) gives the model it stands for; any other name is returned as is.

    Raises
    ------
    FieldModelError
        Unknown model name or unreadable date.
    """
    name = _check_name(model)
    if name != AUTO:
        return _ALIASES.get(name, name)
    year = decimal_year(date)
    for wmm in reversed(AUTO_WMM):
        m = _REGISTRY[wmm]
        if m.valid_from <= year <= m.valid_to:
            return wmm
    return AUTO_FALLBACK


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

    ``model`` may be ``"auto"`` or an alias: the check is that of :func:`resolve_model`'s
    answer.

    Raises
    ------
    FieldModelError
        Unknown model or unreadable date.
    ModelValidityError
        A date outside the validity interval while ``allow_extrapolation`` is false (a
        :class:`FieldModelError`).
    """
    year = decimal_year(date)
    m = _get_model(resolve_model(model, year))
    if not allow_extrapolation and not (m.valid_from <= year <= m.valid_to):
        raise ModelValidityError(
            f"date {year:.4f} is outside the validity of {m.name} ({m.valid_from:.1f}-{m.valid_to:.1f})",
            "pick a model that covers it (model='auto' covers 1900.0-2030.0) or allow_extrapolation=True",
        )
    return year


def reference_field(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike = 0.0,
    date: _dt.date | _dt.datetime | float | str | None = None,
    model: str = AUTO,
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
        One of :data:`MODELS`, or ``"auto"`` (default): the WMM release valid at the date,
        IGRF14 outside every WMM (see :func:`resolve_model`, which names the model used).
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
        Unknown model, date outside the validity interval (:class:`ModelValidityError`),
        non-finite or out-of-range position or height.

    Notes
    -----
    The WMM models are evaluated point by point in pure Python (about 0.4 ms per point,
    30 ms for WMMHR2025):
    do not call this per simulation sample; :class:`asvsim.field.MagneticWorld` evaluates it
    a few times and keeps a first-order expansion.
    """
    _check_name(model)
    if date is None:
        raise FieldModelError("reference_field needs a date (datetime.date or decimal year)")
    year = check_date(model, date, allow_extrapolation)
    m = _get_model(resolve_model(model, year))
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
