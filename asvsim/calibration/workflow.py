"""``calibrate``: pick a method, find the reference field, fit — the library face of
``asvsim calibrate``.

The reference field is either given (``reference_ned``: NED components in nT, e.g. a
simulated run's ``truth.reference_ned_nT``) or computed from a core-field model (WMM/IGRF,
:func:`asvsim.field.reference_field`) at the log's mean position and the survey date.

With a base station (``base_station``: IAGA-2002 or asvsim's base_station.csv) the diurnal
variation is removed twice over (docs/processing.md): from the raw readings before the fit, to
first order (``m - R_nb^T dB(t)``), so the time-varying field does not bias the fitted
distortion; and exactly from the calibrated NED vector after it (:func:`apply_calibration`).
Every calibrated log then carries the anomaly ``anomaly_nT = F_nT - F_core`` beside F.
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
    *,
    base_station: Any = None,
    start_utc: str | float | None = None,
    base_level_nT: float | ArrayLike | None = None,
    correct_before_fit: bool = True,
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
    base_station : path or BaseStation, optional
        A base-station record (:func:`asvsim.processing.diurnal.read_base_station`); its
        variation at the log's times is kept in ``diurnal_`` and removed by
        :func:`apply_calibration`.
    start_utc : str or float, optional
        The instant (ISO 8601, UTC) the log's ``time_s`` counts from, when it has no
        ``time_utc`` column: matches a UTC base record and dates the core model.
    base_level_nT : float or array_like (3,), optional
        Quiet-time level of the base (default its mean over the survey window).
    correct_before_fit : bool
        Remove the variation from the raw readings before the fit (default True).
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
    from asvsim.processing.anomaly import survey_epoch
    from asvsim.processing.diurnal import correct_diurnal, diurnal_variation

    estimator = METHODS[method](**params)
    log = as_log(log)
    epoch, _ = survey_epoch(log, date, start_utc)
    if reference_ned is not None:
        ref, info = as_reference(reference_ned), {"source": "reference_ned"}
    else:
        ref, info = model_reference(log, epoch, model)
    diurnal = None
    fit_log = log
    if base_station is not None:
        diurnal = diurnal_variation(log, base_station, start_utc, base_level_nT)
        if correct_before_fit:
            fit_log = correct_diurnal(log, diurnal)
    estimator.fit(fit_log, ref)
    estimator.reference_info_ = {**info, "ned_nT": ref.tolist(), "F_nT": float(np.linalg.norm(ref))}
    estimator.diurnal_ = diurnal
    estimator.survey_time_ = {"date": date, "model": model, "start_utc": start_utc}
    if diurnal is not None:
        estimator.diurnal_info_ = {
            **diurnal.info,
            "applied": ("raw readings before the fit (first order) and " if correct_before_fit else "")
            + "calibrated NED vector after it",
        }
    return estimator


def apply_calibration(calibrator: Calibrator, log: SurveyLog) -> tuple[Any, dict[str, Any]]:
    """``calibrator.transform(log)``, the diurnal correction of :func:`calibrate`'s base station
    (when it had one) and the anomaly: the calibrated log ``asvsim calibrate`` writes.

    Returns
    -------
    (CalibratedLog, dict)
        The log (with ``diurnal_nT`` ... when corrected; ``F_ref_nT`` the core model's F at each
        sample and ``anomaly_nT = F_nT - F_ref_nT``) and
        the record for calibration.json: ``diurnal`` (or None) and ``anomaly``.
    """
    from asvsim.errors import BaseStationError
    from asvsim.processing.anomaly import add_anomaly
    from asvsim.processing.diurnal import correct_diurnal

    out = calibrator.transform(log)
    diurnal = getattr(calibrator, "diurnal_", None)
    if diurnal is not None:
        if len(diurnal.dF_nT) != len(log):
            raise BaseStationError(
                f"{log.source}: the base-station correction was computed for another log "
                f"({len(diurnal.dF_nT)} rows); call asvsim.correct_diurnal on this one"
            )
        out = correct_diurnal(out, diurnal)
    when = getattr(calibrator, "survey_time_", {})
    out, anomaly = add_anomaly(
        out, when.get("date"), when.get("model", DEFAULT_MODEL), when.get("start_utc"),
        reference_ned=calibrator.reference_ned_,
    )  # fmt: skip
    return out, {"diurnal": getattr(calibrator, "diurnal_info_", None), "anomaly": anomaly}


def static_truth(truth: Any) -> Any:
    """The truth with the simulated diurnal variation removed (core + anomaly only), rebuilt
    from truth.json's ``world.config.diurnal``; the truth itself when it records none."""
    from asvsim.field import Diurnal
    from asvsim.frames import field_elements

    cfg = ((truth.params or {}).get("world") or {}).get("config") or {}
    if not cfg.get("diurnal"):
        return truth
    dB = Diurnal.from_config(cfg["diurnal"], "truth.json world.config.diurnal").field_ned(truth["time_s"])
    b = truth.field_ned_nT - dB.reshape(-1, 3)
    el = field_elements(b)
    return truth.with_columns(
        {"mag_n_nT": b[:, 0], "mag_e_nT": b[:, 1], "mag_d_nT": b[:, 2], "F_nT": el["F"],
         "D_deg": np.rad2deg(el["D"]), "I_deg": np.rad2deg(el["I"])}
    )  # fmt: skip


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
    """Apply a fitted calibrator (:func:`apply_calibration`: diurnal correction, anomaly) and
    write what ``asvsim calibrate`` writes into ``out_dir``: calibrated.csv, calibration.json,
    metrics.json (with a ``truth``: a :class:`~asvsim.data.Truth`) and figures/*.png.
    Everything is computed before the first file is written, and each file is written atomically.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from pathlib import Path

    from asvsim.calibration.evaluate import evaluate
    from asvsim.figure import save_figure
    from asvsim.io import write_json

    out, processing = apply_calibration(calibrator, log)
    report = calibration_report(calibrator, log.source if log_name is None else log_name)
    report.update(processing)
    metrics = None
    if truth is not None:
        if len(truth) != len(log):
            raise CalibrationError(f"{truth.source}: {len(truth)} rows, the log has {len(log)}")
        # a corrected log is compared with the static truth (the true variation removed)
        ref_truth = static_truth(truth) if processing["diurnal"] is not None else truth
        metrics = evaluate(out, ref_truth.columns, truth.params.get("magnetometer") if truth.params else None)
        metrics["truth_compared"] = (
            "static field (core + anomaly; the simulated diurnal removed)"
            if ref_truth is not truth
            else "field at the sensor (truth.csv)"
        )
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
