"""``asvsim calibrate LOG.csv --method M --out DIR``: calibrate a survey log.

Writes ``DIR/calibrated.csv`` (every log column plus the calibrated ones),
``DIR/calibration.json`` (method, parameters, diagnostics, the reference used),
``DIR/metrics.json`` with ``--truth`` (and truth.json beside TRUTH.csv is read for parameter
recovery when present) and figures under ``DIR/figures/``. Everything is computed and
validated before the first file is written; every file is written atomically.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from asvsim.errors import CalibrationError, FieldModelError, LogFormatError

FIELD_MODELS = ("WMM2015", "WMM2020", "WMM2025", "IGRF")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``calibrate``."""
    from asvsim.calibration import METHODS

    p = subparsers.add_parser(
        "calibrate",
        help="calibrate a survey log's magnetometer",
        description="Calibrate the magnetometer of a survey log (see docs/calibration.md).",
    )
    p.add_argument("log", metavar="LOG.csv", help="survey log CSV (documented columns)")
    p.add_argument("--method", choices=list(METHODS), required=True, help="calibration method")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--date", metavar="YYYY-MM-DD", help="survey date for the reference model")
    p.add_argument("--model", choices=FIELD_MODELS, default="WMM2025", help="reference model")
    p.add_argument(
        "--reference-ned",
        metavar="X,Y,Z",
        help="reference field (north,east,down nT); overrides --date/--model",
    )
    p.add_argument("--truth", metavar="TRUTH.csv", help="truth of a simulated run: writes metrics.json")
    return p


def parse_reference(text: str) -> np.ndarray:
    """Three comma-separated finite numbers (nT) -> (3,) array."""
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        v = np.array([])
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.any(v):
        raise CalibrationError(f"--reference-ned: expected three finite numbers X,Y,Z in nT, got {text!r}")
    return v


def model_reference(log: Any, date_text: str | None, model: str) -> tuple[np.ndarray, dict]:
    """Reference field of ``model`` at the log's mean position on ``date_text``."""
    if not date_text:
        raise FieldModelError("give --date YYYY-MM-DD (the survey date) or --reference-ned X,Y,Z")
    try:
        date = _dt.date.fromisoformat(date_text)
    except ValueError:
        raise FieldModelError(f"--date: {date_text!r} is not a date YYYY-MM-DD") from None
    try:
        from asvsim.field import reference_field
    except ImportError as exc:
        raise FieldModelError(f"reference-field models unavailable ({exc}); pass --reference-ned") from None
    c = log.columns
    lat, lon = float(np.mean(c["lat_deg"])), float(np.mean(c["lon_deg"]))
    alt = -float(np.mean(c["depth_m"])) if "depth_m" in c and np.all(np.isfinite(c["depth_m"])) else 0.0
    ref = np.asarray(reference_field(lat, lon, alt, date, model), float).reshape(3)
    return ref, {
        "source": model,
        "date": date.isoformat(),
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_m": alt,
    }


def read_truth(path: str, n_rows: int) -> tuple[dict, dict | None]:
    """truth.csv columns, and truth.json's "magnetometer" dict beside it when present."""
    from asvsim.data import TRUTH_COLUMNS, read_table

    truth = read_table(path, TRUTH_COLUMNS)
    if len(truth["time_s"]) != n_rows:
        raise LogFormatError(f"{path}: {len(truth['time_s'])} rows, the log has {n_rows}")
    params = None
    tj = Path(path).with_name("truth.json")
    if tj.is_file():
        try:
            params = json.loads(tj.read_text()).get("magnetometer")
        except (json.JSONDecodeError, AttributeError) as exc:
            raise LogFormatError(f"{tj}: not a JSON object ({exc})") from None
    return truth, params


def run(args: argparse.Namespace) -> int:
    """Calibrate, validate everything, then write the outputs."""
    from asvsim.calibration import METHODS, evaluate
    from asvsim.calibration.diagnostics import CalibrationWarning
    from asvsim.calibration.figures import FIG_DPI, build_figures
    from asvsim.data import SurveyLog, write_table
    from asvsim.io import atomic_path, write_json

    log = SurveyLog.read_csv(args.log)
    if args.reference_ned:
        ref = parse_reference(args.reference_ned)
        ref_info: dict = {"source": "--reference-ned"}
    else:
        ref, ref_info = model_reference(log, args.date, args.model)
    truth = truth_params = None
    if args.truth:
        truth, truth_params = read_truth(args.truth, len(log))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        cal = METHODS[args.method]().fit(log, ref)
    for w in caught:
        if issubclass(w.category, CalibrationWarning):
            print(f"asvsim calibrate: warning: {w.message}", file=sys.stderr)
    out = cal.transform(log)
    columns = out.to_columns(log)
    report = cal.to_dict()
    report["reference"] = {**ref_info, "ned_nT": ref.tolist(), "F_nT": float(np.linalg.norm(ref))}
    report["log"] = str(args.log)
    metrics = evaluate(out, truth, truth_params) if truth is not None else None
    figures = build_figures(log, out)

    dest = Path(args.out)
    write_table(dest / "calibrated.csv", columns)
    write_json(dest / "calibration.json", report)
    if metrics is not None:
        write_json(dest / "metrics.json", metrics)
    for name, fig in figures.items():
        with atomic_path(dest / "figures" / name) as tmp:
            fig.savefig(tmp, dpi=FIG_DPI, format="png")
    return 0
