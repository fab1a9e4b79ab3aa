"""The total-field anomaly: F minus the core model at each sample (docs/processing.md, Anomaly).

``anomaly_nT = F_nT - F_ref_nT``, ``F_ref_nT = |B_core(lat, lon, alt, t)|`` with ``B_core`` of
:func:`asvsim.field.reference_field` (``model="auto"``: the WMM release valid at the date,
IGRF14 outside every WMM), after the diurnal correction of F. The epoch is the survey's mean
absolute time (a ``time_utc`` column or a start instant) or a given date (midnight UTC); the
core field's secular variation (about 0.01 nT per hour) is negligible within a survey.

The model costs about 0.4 ms per point in pure Python, too slow per sample (1e5 samples:
40 s), so it is evaluated on a grid of nodes over the survey's bounding box (spacing at most
:data:`NODE_SPACING_DEG`, at least 3 per axis) at the mean height and interpolated with a
bicubic spline (biquadratic on a 3-node axis); the vertical gradient from one more evaluation
carries each sample's height. The core field varies on scales of thousands of km, so the
interpolation error is far below 0.01 nT (a test holds it against the model point by point).
"""

from __future__ import annotations

import datetime as _dt
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data import SurveyLog
from asvsim.errors import FieldModelError

#: Largest spacing of the interpolation nodes, degrees (about 5 km of latitude): the core
#: field's curvature over 5 km leaves an interpolation error of ~1e-4 nT.
NODE_SPACING_DEG = 0.05
#: Half-width added to a degenerate bounding box (a survey at one point), degrees.
MIN_HALF_WIDTH_DEG = 1e-3
#: Height step for the vertical gradient, m (the field changes ~0.02 nT/m near the surface).
HEIGHT_STEP_M = 100.0
#: Columns the anomaly step sets: the core model's total field at each sample (replacing the
#: calibration's constant ``F_ref_nT``, so a map of ``F - F_ref`` is this anomaly) and the anomaly.
ANOMALY_COLUMNS = ("F_ref_nT", "anomaly_nT")


def _nodes(lo: float, hi: float) -> NDArray:
    if hi - lo < 2 * MIN_HALF_WIDTH_DEG:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - MIN_HALF_WIDTH_DEG, mid + MIN_HALF_WIDTH_DEG
    n = max(3, int(math.ceil((hi - lo) / NODE_SPACING_DEG)) + 1)
    return np.linspace(lo, hi, n)


def core_field_at(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike,
    date: _dt.date | _dt.datetime | float | str,
    model: str = "auto",
) -> NDArray:
    """The core model's NED field (nT) at many samples, interpolated from a node grid.

    Parameters
    ----------
    lat_deg, lon_deg : array_like (n,)
        WGS84 positions, degrees.
    alt_m : array_like (n,) or float
        Heights above the ellipsoid, m.
    date : date, datetime, decimal year or str
        Epoch (see :func:`asvsim.field.decimal_year`).
    model : str
        As :func:`asvsim.field.reference_field`.

    Returns
    -------
    ndarray (n, 3)
        ``B_core`` (X north, Y east, Z down) in each sample's local NED frame, nT.
    """
    from scipy.interpolate import RectBivariateSpline

    from asvsim.field import reference_field

    lat = np.asarray(lat_deg, float).reshape(-1)
    lon = np.asarray(lon_deg, float).reshape(-1)
    alt = np.broadcast_to(np.asarray(alt_m, float), lat.shape)
    glat, glon = _nodes(lat.min(), lat.max()), _nodes(lon.min(), lon.max())
    h0 = float(np.mean(alt))
    LA, LO = np.meshgrid(glat, glon, indexing="ij")
    b = reference_field(LA.ravel(), LO.ravel(), h0, date, model).reshape(len(glat), len(glon), 3)
    c_lat, c_lon = float(np.mean(lat)), float(np.mean(lon))
    up = reference_field(c_lat, c_lon, h0 + HEIGHT_STEP_M, date, model)
    here = reference_field(c_lat, c_lon, h0, date, model)
    grad = (np.asarray(up) - np.asarray(here)) / HEIGHT_STEP_M
    k_lat, k_lon = min(3, len(glat) - 1), min(3, len(glon) - 1)
    out = np.empty((lat.size, 3))
    for c in range(3):
        spline = RectBivariateSpline(glat, glon, b[:, :, c], kx=k_lat, ky=k_lon)
        out[:, c] = spline.ev(lat, lon)
    return out + (alt - h0)[:, None] * grad


def survey_epoch(
    log: SurveyLog, date: _dt.date | str | None = None, start_utc: str | float | None = None
) -> tuple[_dt.datetime | _dt.date | str | None, str]:
    """The epoch of a survey for the core model and where it came from.

    The mean absolute time of the samples when the log has one (``time_utc`` or
    ``start_utc``), else ``date``, else None.
    """
    t = log.utc_s(start_utc)
    if t is not None:
        mean = _dt.datetime(1970, 1, 1) + _dt.timedelta(seconds=float(np.mean(t)))
        return mean, "survey mean UTC"
    if date is not None and date != "":
        return date, "date"
    return None, "none"


def add_anomaly(
    log: SurveyLog,
    date: _dt.date | str | None = None,
    model: str = "auto",
    start_utc: str | float | None = None,
    reference_ned: ArrayLike | None = None,
) -> tuple[SurveyLog, dict[str, Any]]:
    """Set ``F_ref_nT`` (the core model's F at each sample) and ``anomaly_nT = F_nT - F_ref_nT``.

    Parameters
    ----------
    log : CalibratedLog
        With ``F_nT`` (diurnal-corrected when a base station was applied), ``lat_deg``,
        ``lon_deg`` and optional ``depth_m`` (height = -depth).
    date, start_utc
        The epoch (:func:`survey_epoch`): the survey's absolute time wins over ``date``.
    model : str
        Core model (default ``"auto"``).
    reference_ned : array_like (3,), optional
        Used only when no epoch is known: the core field is then this constant vector (the
        calibration's reference), ``F_core = |reference_ned|`` at every sample.

    Returns
    -------
    (CalibratedLog, dict)
        The log with :data:`ANOMALY_COLUMNS` and a record for calibration.json: ``core_model``
        (the model used, or ``"reference_ned"``), ``epoch``, ``epoch_source``, the anomaly's
        mean and range.

    Raises
    ------
    FieldModelError
        No epoch and no reference, or a date/position the model does not cover.
    """
    from asvsim.field import resolve_model

    if "F_nT" not in log.columns:
        raise FieldModelError(f"{log.source}: no F_nT column; the anomaly is of a calibrated log")
    epoch, where = survey_epoch(log, date, start_utc)
    c = log.columns
    if epoch is not None:
        alt = -c["depth_m"] if "depth_m" in c and np.all(np.isfinite(c["depth_m"])) else 0.0
        F_core = np.linalg.norm(core_field_at(c["lat_deg"], c["lon_deg"], alt, epoch, model), axis=1)
        info = {
            "core_model": resolve_model(model, epoch),
            "model_requested": str(model),
            "epoch": epoch.isoformat() if hasattr(epoch, "isoformat") else str(epoch),
            "epoch_source": where,
        }
    elif reference_ned is not None:
        F_core = np.full(len(log), float(np.linalg.norm(np.asarray(reference_ned, float))))
        info = {"core_model": "reference_ned", "epoch": None, "epoch_source": "none (constant reference)"}
    else:
        raise FieldModelError(
            "the anomaly needs the core field: give the survey date (--date), its absolute time "
            "(--start-utc or a time_utc column) or a reference field"
        )
    anomaly = c["F_nT"] - F_core
    info |= {
        "anomaly_mean_nT": float(np.mean(anomaly)),
        "anomaly_range_nT": [float(np.min(anomaly)), float(np.max(anomaly))],
        "F_core_mean_nT": float(np.mean(F_core)),
    }
    return log.with_columns({"F_ref_nT": F_core, "anomaly_nT": anomaly}), info


__all__ = ["ANOMALY_COLUMNS", "add_anomaly", "core_field_at", "survey_epoch"]
