"""``calibrate``: pick a method, find the reference field, fit — the library face of
``asvsim calibrate``.

The reference field is either given (``reference_ned``: NED components in nT, e.g. a
simulated run's ``truth.reference_ned_nT``) or computed from a core-field model (WMM/IGRF,
:func:`asvsim.field.reference_field`) at the log's mean position and the survey date.
"""

from __future__ import annotations

import datetime as _dt
import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.calibration.base import Calibrator, as_reference
from asvsim.data import SurveyLog
from asvsim.errors import CalibrationError, FieldModelError, ModelValidityError

#: Core-field model used when ``calibrate`` is given a date but no model: the WMM release
#: valid at the date, IGRF14 outside every WMM (:func:`asvsim.field.resolve_model`).
DEFAULT_MODEL = "auto"


def as_log(log: SurveyLog | str | os.PathLike) -> SurveyLog:
    """A :class:`~asvsim.data.SurveyLog` from a log or the path of a survey-log CSV."""
    if isinstance(log, SurveyLog):
        return log
    if isinstance(log, (str, os.PathLike)):
        return SurveyLog.read_csv(log)
    raise CalibrationError(f"expected a SurveyLog or the path of a survey-log CSV, got {type(log).__name__}")


def model_reference(
    log: SurveyLog, date: _dt.date | str | None, model: str = DEFAULT_MODEL
) -> tuple[NDArray, dict[str, Any]]:
    """Reference field of ``model`` at the log's mean position on ``date``.

    The height is minus the mean ``depth_m`` when the log has that column (finite
    throughout), else 0 (sea level).

    Returns
    -------
    (ndarray (3,), dict)
        The field (NED, nT) and a record of how it was obtained for calibration.json:
        ``source`` (the model used, e.g. ``"WMM2015"`` for ``model="auto"`` in 2018),
        ``model_requested`` (``model`` as given), ``date``, ``lat_deg``, ``lon_deg``,
        ``alt_m``.

    Raises
    ------
    FieldModelError
        No date, a malformed date, or a date/position the model does not cover
        (:class:`~asvsim.errors.ModelValidityError` for a date outside its validity).
    """
    from asvsim.field import reference_field, resolve_model

    if date is None or date == "":
        raise FieldModelError("give the survey date (YYYY-MM-DD) for the reference model, or reference_ned")
    if isinstance(date, str):
        try:
            date = _dt.date.fromisoformat(date)
        except ValueError:
            raise FieldModelError(f"date {date!r} is not a date YYYY-MM-DD") from None
    c = log.columns
    lat, lon = float(np.mean(c["lat_deg"])), float(np.mean(c["lon_deg"]))
    alt = -float(np.mean(c["depth_m"])) if "depth_m" in c and np.all(np.isfinite(c["depth_m"])) else 0.0
    try:
        ref = np.asarray(reference_field(lat, lon, alt, date, model), float).reshape(3)
    except ModelValidityError as exc:
        raise ModelValidityError(
            exc.problem, "pick a model that covers it (model='auto' covers 1900-2030) or give reference_ned"
        ) from None
    day = date.date() if isinstance(date, _dt.datetime) else date
    return ref, {
        "source": resolve_model(model, date),
        "model_requested": str(model),
        "date": day.isoformat(),
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_m": alt,
    }


def calibrate(
    log: SurveyLog | str | os.PathLike,
    method: str = "affine",
    reference_ned: ArrayLike | None = None,
    date: _dt.date | str | None = None,
    model: str = DEFAULT_MODEL,
    **params: Any,
) -> Calibrator:
    """Fit a magnetometer calibration to a survey log.

    Parameters
    ----------
    log : SurveyLog or path
        The raw survey log (simulated or real), or the path of its CSV.
    method : str
        A key of :data:`asvsim.calibration.METHODS` (``"2d"``, ``"3d"``, ``"affine"``,
        ``"ellipsoid"``, ``"joint"``); docs/calibration.md compares them.
    reference_ned : array_like (3,), optional
        Reference field at the site, NED (north, east, down) in nT. When omitted it is
        computed from ``model`` on ``date`` at the log's mean position.
    date : datetime.date or str (YYYY-MM-DD), optional
        Survey date for the reference model (required without ``reference_ned``).
    model : str
        Reference model: ``"auto"`` (default; the WMM release valid at ``date``, IGRF14
        outside every WMM) or one of :data:`asvsim.field.MODELS`. The model used is
        recorded in ``reference_info_["source"]``.
    **params
        Constructor parameters of the method (e.g. ``use_currents=False``).

    Returns
    -------
    Calibrator
        The fitted calibrator; ``transform(log)`` gives the :class:`~asvsim.data.CalibratedLog`,
        ``to_dict()`` the parameters and diagnostics, and ``reference_info_`` records where the
        reference came from.

    Examples
    --------
    >>> r = asvsim.simulate("scenarios/calm_lawnmower.toml")              # doctest: +SKIP
    >>> cal = asvsim.calibrate(r.log, reference_ned=r.truth.reference_ned_nT)  # doctest: +SKIP
    >>> out = cal.transform(r.log)                                          # doctest: +SKIP
    """
    from asvsim.calibration import METHODS

    if method not in METHODS:
        raise CalibrationError(f"unknown calibration method {method!r}; allowed: {', '.join(METHODS)}")
    estimator = METHODS[method](**params)
    log = as_log(log)
    if reference_ned is not None:
        ref, info = as_reference(reference_ned), {"source": "reference_ned"}
    else:
        ref, info = model_reference(log, date, model)
    estimator.fit(log, ref)
    estimator.reference_info_ = {**info, "ned_nT": ref.tolist(), "F_nT": float(np.linalg.norm(ref))}
    return estimator


def calibration_report(calibrator: Calibrator, log_name: str | os.PathLike | None = None) -> dict[str, Any]:
    """calibration.json: the fitted calibrator's ``to_dict()``, the reference used and the log."""
    report = calibrator.to_dict()
    info = dict(getattr(calibrator, "reference_info_", {"source": "reference_ned"}))
    if info.get("source") == "reference_ned":
        info["source"] = "--reference-ned"
    if "ned_nT" not in info:
        info["ned_nT"] = calibrator.reference_ned_.tolist()
        info["F_nT"] = float(np.linalg.norm(calibrator.reference_ned_))
    report["reference"] = info
    report["log"] = str(log_name) if log_name is not None else None
    return report


def write_calibration(
    calibrator: Calibrator,
    log: SurveyLog,
    out_dir: str | os.PathLike,
    truth: Any = None,
    log_name: str | os.PathLike | None = None,
    figures: bool = True,
) -> list:
    """Apply a fitted calibrator and write what ``asvsim calibrate`` writes into ``out_dir``:
    calibrated.csv, calibration.json, metrics.json (with a ``truth``: a
    :class:`~asvsim.data.Truth`) and figures/*.png. Everything is computed before the first
    file is written, and each file is written atomically.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from pathlib import Path

    from asvsim.calibration.evaluate import evaluate
    from asvsim.figure import save_figure
    from asvsim.io import write_json

    out = calibrator.transform(log)
    report = calibration_report(calibrator, log.source if log_name is None else log_name)
    metrics = None
    if truth is not None:
        if len(truth) != len(log):
            raise CalibrationError(f"{truth.source}: {len(truth)} rows, the log has {len(log)}")
        metrics = evaluate(out, truth.columns, truth.params.get("magnetometer") if truth.params else None)
    figs = {}
    if figures:
        from asvsim.calibration.figures import build_figures

        figs = build_figures(log, out)
    dest = Path(out_dir)
    written = [out.to_csv(dest / "calibrated.csv"), dest / "calibration.json"]
    write_json(dest / "calibration.json", report)
    if metrics is not None:
        write_json(dest / "metrics.json", metrics)
        written.append(dest / "metrics.json")
    from asvsim.calibration.figures import FIG_DPI

    for name, fig in figs.items():
        written.append(save_figure(fig, dest / "figures" / name, dpi=FIG_DPI, tight=False))
    return written
