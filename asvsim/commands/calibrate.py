"""``asvsim calibrate LOG.csv --method M --out DIR``: calibrate a survey log.

A thin face on :func:`asvsim.calibrate`. Writes ``DIR/calibrated.csv`` (every log column plus
the calibrated ones), ``DIR/calibration.json`` (method, parameters, diagnostics, the reference
used), ``DIR/metrics.json`` with ``--truth`` (and truth.json beside TRUTH.csv is read for
parameter recovery when present) and figures under ``DIR/figures/``. With ``--base-station FILE``
(IAGA-2002 or asvsim's base_station.csv) the diurnal variation FILE records is removed
(docs/processing.md); ``--start-utc ISO`` says when the log's time_s starts (for a UTC base record and
the core model's date). calibrated.csv always carries ``anomaly_nT`` (F minus the core model).
Everything is computed and validated before the first file is written; every file is written
atomically.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from asvsim.commands import add_output_options, check_output, output_folder

#: Reference models offered: ``"auto"`` and ``asvsim.field.MODELS`` (= ``MODEL_CHOICES``;
#: literal so the CLI starts without importing the field models, a test checks they agree).
FIELD_MODELS = (
    "auto",
    "WMM2010",
    "WMM2015",
    "WMM2015v2",
    "WMM2020",
    "WMM2025",
    "WMMHR2025",
    "IGRF13",
    "IGRF14",
    "IGRF",
)


#: Calibration methods offered (the keys of ``asvsim.calibration.METHODS``; literal for the
#: same reason, a test checks they agree).
CALIBRATION_METHODS = ("2d", "3d", "affine", "ellipsoid", "joint")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``calibrate``."""
    p = subparsers.add_parser(
        "calibrate",
        help="calibrate a survey log's magnetometer",
        description="Calibrate the magnetometer of a survey log (see docs/calibration.md).",
    )
    p.add_argument("log", metavar="LOG.csv", help="survey log CSV (documented columns)")
    p.add_argument("--method", choices=list(CALIBRATION_METHODS), required=True, help="calibration method")
    add_output_options(p)
    p.add_argument("--date", metavar="YYYY-MM-DD", help="survey date for the reference model")
    p.add_argument(
        "--model",
        choices=FIELD_MODELS,
        default="auto",
        help="reference model (default auto: the WMM release valid at --date, IGRF14 outside every WMM)",
    )
    p.add_argument(
        "--reference-ned",
        metavar="X,Y,Z",
        help="reference field (north,east,down nT); overrides --date/--model",
    )
    p.add_argument("--truth", metavar="TRUTH.csv", help="truth of a simulated run: writes metrics.json")
    p.add_argument(
        "--base-station",
        metavar="FILE",
        help="base-station magnetometer record (IAGA-2002, or asvsim's base_station.csv): its diurnal "
        "variation is removed from the log (docs/processing.md)",
    )
    p.add_argument(
        "--start-utc",
        metavar="ISO8601",
        help="the UTC instant the log's time_s counts from (e.g. 2018-05-25T02:00:00), for a log "
        "without a time_utc column: matches a UTC base record and dates the core model",
    )
    p.add_argument(
        "--base-level",
        metavar="F|X,Y,Z",
        help="quiet-time level of the base station in nT (a total field F, or X,Y,Z); default: the "
        "base's mean over the survey window",
    )
    return p


def parse_level(text: str):
    """``--base-level``: one number (F) or three (X,Y,Z), nT, finite, within +-MAX_FIELD_NT."""
    import numpy as np

    from asvsim.commands import number
    from asvsim.data.table import MAX_FIELD_NT
    from asvsim.errors import BaseStationError

    parts = text.split(",")
    if len(parts) not in (1, 3):
        raise BaseStationError(f"--base-level: expected F or X,Y,Z in nT, got {text!r}")
    v = [number(x, "--base-level", -MAX_FIELD_NT, MAX_FIELD_NT, BaseStationError) for x in parts]
    return v[0] if len(v) == 1 else np.array(v)


def parse_reference(text: str):
    """Three comma-separated finite numbers (nT), each within +-MAX_FIELD_NT -> (3,) array."""
    import numpy as np

    from asvsim.data.table import MAX_FIELD_NT
    from asvsim.errors import CalibrationError

    parts = text.split(",")
    if len(parts) != 3:
        raise CalibrationError(f"--reference-ned: expected three numbers X,Y,Z in nT, got {text!r}")
    v = []
    for name, part in zip("XYZ", parts, strict=True):
        try:
            x = float(part)
        except ValueError:
            raise CalibrationError(f"--reference-ned: {name} {part.strip()!r} is not a number") from None
        if np.isnan(x):
            raise CalibrationError(f"--reference-ned: {name} is NaN")
        if np.isinf(x):
            raise CalibrationError(f"--reference-ned: {name} is infinite")
        if abs(x) > MAX_FIELD_NT:
            raise CalibrationError(
                f"--reference-ned: {name} {x:g} nT is beyond +-{MAX_FIELD_NT:g} nT (Earth's field is "
                "below 70000 nT; check the units)"
            )
        v.append(x)
    v = np.array(v)
    if not np.any(v):
        raise CalibrationError("--reference-ned: the reference field is zero")
    return v


def run(args: argparse.Namespace) -> int:
    """Calibrate, validate everything, then write the outputs."""
    import datetime as _dt
    import warnings

    from asvsim.calibration.workflow import calibrate, write_calibration
    from asvsim.data import SurveyLog, Truth
    from asvsim.data.surveylog import parse_utc
    from asvsim.errors import (
        BaseStationError,
        CalibrationWarning,
        FieldModelError,
        LogFormatError,
        ModelValidityError,
    )
    from asvsim.processing.diurnal import diurnal_variation, read_base_station

    extra = tuple(x for x in (args.truth, args.base_station) if x)
    check_output(args, inputs=(args.log, *extra))
    if args.start_utc is not None:
        parse_utc(args.start_utc, "--start-utc", BaseStationError)
    level = parse_level(args.base_level) if args.base_level is not None else None
    if level is not None and not args.base_station:
        raise BaseStationError("--base-level needs --base-station FILE")
    log = SurveyLog.read_csv(args.log)
    if args.start_utc is not None and "time_utc" in log.columns:
        raise BaseStationError(f"{args.log}: the log has a time_utc column; drop --start-utc")
    base = read_base_station(args.base_station) if args.base_station else None
    if base is not None:
        diurnal_variation(log, base, args.start_utc, level)  # coverage and clocks: refused now
    ref = parse_reference(args.reference_ned) if args.reference_ned else None
    if ref is None and not args.date and log.utc_s(args.start_utc) is None:
        raise FieldModelError(
            "give --date YYYY-MM-DD (the survey date), --start-utc ISO8601 or --reference-ned X,Y,Z"
        )
    if args.date:
        try:
            _dt.date.fromisoformat(args.date)
        except ValueError:
            raise FieldModelError(f"--date: {args.date!r} is not a date YYYY-MM-DD") from None
    truth = None
    if args.truth:
        truth = Truth.read_csv(args.truth)
        if len(truth) != len(log):
            raise LogFormatError(f"{args.truth}: {len(truth)} rows, the log has {len(log)}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        try:
            cal = calibrate(
                log, args.method, reference_ned=ref, date=args.date, model=args.model,
                base_station=base, start_utc=args.start_utc, base_level_nT=level,
            )  # fmt: skip
        except ModelValidityError as exc:
            raise FieldModelError(
                f"{exc.problem}; pick a --model that covers it (--model auto covers 1900-2030) "
                "or give --reference-ned X,Y,Z"
            ) from None
    for w in caught:
        if issubclass(w.category, CalibrationWarning):
            print(f"asvsim calibrate: warning: {w.message}", file=sys.stderr)
    with output_folder(args, inputs=(args.log, *extra)) as tmp:
        write_calibration(cal, log, tmp, truth, log_name=args.log)
    return 0
