"""``asvsim import``: sensor streams or an autopilot log -> the survey-log CSV ``calibrate`` reads.

A thin face on :func:`asvsim.calibration.lag.import_streams` (streams given as CSVs) and
:func:`asvsim.data.ardupilot.read_autopilot_log` (``--ardupilot LOG.bin|LOG.tlog``). Every input,
every option and ``--out`` are checked before any work; the log is written atomically, so a
failure leaves the old file or nothing. See docs/data.md ("Stream import", "Autopilot logs").
"""

from __future__ import annotations

import argparse
from typing import Any

from asvsim.commands import FORCE_HELP, number

#: printf formats of the log's times beyond the tables' default %.10g: a time keeps its
#: microseconds even when it is a Unix time (~1.7e9 s: loggers often stamp streams so, and
#: ``time_unix_s`` is one), which %.10g would round to whole seconds.
LOG_FORMATS = {"time_s": "%.6f", "time_unix_s": "%.6f"}
LAG_HELP = (
    "magnetometer clock lag L in s: a sample stamped t_mag was taken at t_mag - L (L > 0: the "
    "magnetometer stamps late). Default 0"
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``import``."""
    p = subparsers.add_parser(
        "import",
        help="merge GNSS, attitude, magnetometer and current streams (or an ArduPilot log) into a survey log",
        description=(
            "Interpolate GNSS (local-frame linear), attitude (quaternion slerp) and thruster currents "
            "(linear) onto the magnetometer's true sample times and write the survey-log CSV that "
            "asvsim calibrate reads (docs/data.md)."
        ),
    )
    src = p.add_argument_group("streams (CSV files with time_s on one clock)")
    src.add_argument("--gnss", metavar="G.csv", help="time_s, lat_deg, lon_deg[, alt_m, fix_quality]")
    src.add_argument(
        "--attitude", metavar="A.csv", help="time_s, roll_deg, pitch_deg, yaw_deg (ZYX, yaw from north)"
    )
    src.add_argument(
        "--mag", metavar="M.csv", help="time_s, mag_x_nT, mag_y_nT, mag_z_nT (extra columns kept)"
    )
    src.add_argument("--currents", metavar="C.csv", help="time_s, current_port_A, current_stbd_A (optional)")
    ap = p.add_argument_group(
        "autopilot log (instead of the stream CSVs; needs pymavlink: pip install 'asvsim[io]')"
    )
    ap.add_argument("--ardupilot", metavar="LOG", help="ArduPilot DataFlash .bin or MAVLink telemetry .tlog")
    ap.add_argument(
        "--compass", default="0", metavar="N", help="compass instance for the mag columns (default 0)"
    )
    ap.add_argument("--gps", default="0", metavar="N", help="GPS instance (DataFlash; default 0)")
    ap.add_argument(
        "--mag-message",
        metavar="NAME",
        help="read the magnetometer from this message (an external sensor) instead of the compass",
    )
    ap.add_argument("--mag-fields", metavar="X,Y,Z", help="its x, y, z field names (with --mag-message)")
    ap.add_argument(
        "--mag-scale-nT",
        metavar="S",
        help="nT per unit of those fields (with --mag-message; default 100: mgauss)",
    )
    ap.add_argument(
        "--currents-from",
        choices=("auto", "esc", "bat", "none"),
        default="auto",
        help="thruster currents from ESC telemetry, battery monitors or none (default auto: ESC, else BAT)",
    )
    ap.add_argument(
        "--current-instances",
        default="0,1",
        metavar="P,S",
        help="port,starboard ESC/BAT instances (default 0,1)",
    )
    lag = p.add_mutually_exclusive_group()
    lag.add_argument("--mag-lag-s", metavar="L", help=LAG_HELP)
    lag.add_argument(
        "--estimate-lag",
        action="store_true",
        help="estimate L: the lag that minimises the residual of the linear fit m = W vec(R) + c",
    )
    p.add_argument("--max-lag-s", default="2", metavar="S", help="--estimate-lag scans -S..S (default 2)")
    for kind, default in (("gnss", 2.0), ("attitude", 0.5), ("currents", 2.0)):
        p.add_argument(
            f"--max-{kind}-gap-s",
            default=None,
            metavar="S",
            help=f"drop samples inside {kind} gaps longer than S seconds (default {default:g})",
        )
    p.add_argument(
        "--sensor-offset-m",
        metavar="X,Y,Z",
        help="magnetometer position relative to the GNSS antenna, body frame FRD (forward, starboard, "
        "down), m: the log's positions become the magnetometer's (default: the antenna's)",
    )
    p.add_argument(
        "--min-fix-quality", default="1", metavar="Q", help="ignore GNSS rows below this fix quality"
    )
    p.add_argument("--out", required=True, metavar="LOG.csv", help="the survey-log CSV to write (atomically)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP.replace("folder", "file"))
    return p


def _options(args: argparse.Namespace) -> dict:
    """Every numeric option parsed and range-checked (StreamError naming the option)."""
    from asvsim.data.streams import DEFAULT_MAX_GAP_S
    from asvsim.errors import StreamError

    o: dict[str, Any] = {
        "max_lag_s": number(args.max_lag_s, "--max-lag-s", 0.0, error=StreamError),
        "min_fix_quality": number(args.min_fix_quality, "--min-fix-quality", error=StreamError),
        "mag_lag_s": None,
    }
    if o["max_lag_s"] <= 0:
        raise StreamError("--max-lag-s must be > 0")
    if args.mag_lag_s is not None:
        o["mag_lag_s"] = number(args.mag_lag_s, "--mag-lag-s", error=StreamError)
    elif not args.estimate_lag:
        o["mag_lag_s"] = 0.0
    gaps = {}
    for kind in DEFAULT_MAX_GAP_S:
        v = getattr(args, f"max_{kind}_gap_s")
        if v is not None:
            gaps[kind] = number(v, f"--max-{kind}-gap-s", 0.0, error=StreamError)
            if gaps[kind] <= 0:
                raise StreamError(f"--max-{kind}-gap-s must be > 0")
    o["max_gap_s"] = gaps
    for name in ("compass", "gps"):
        v = number(getattr(args, name), f"--{name}", 0, 255, StreamError)
        if v != int(v):
            raise StreamError(f"--{name} {getattr(args, name)!r} is not an instance number")
        o[name] = int(v)
    parts = args.current_instances.split(",")
    if len(parts) != 2:
        raise StreamError(f"--current-instances {args.current_instances!r}: expected two numbers P,S")
    inst = [number(x, "--current-instances", 0, 255, StreamError) for x in parts]
    if any(v != int(v) for v in inst) or inst[0] == inst[1]:
        raise StreamError(f"--current-instances {args.current_instances!r}: two different instance numbers")
    o["current_instances"] = (int(inst[0]), int(inst[1]))
    o["sensor_offset_m"] = None
    if args.sensor_offset_m is not None:
        parts = args.sensor_offset_m.split(",")
        if len(parts) != 3:
            raise StreamError(
                f"--sensor-offset-m {args.sensor_offset_m!r}: expected three numbers X,Y,Z in m"
            )
        o["sensor_offset_m"] = [number(x, "--sensor-offset-m", error=StreamError) for x in parts]
    return o


def run(args: argparse.Namespace) -> int:
    """Check everything, import, write the log, print a one-line summary."""
    from asvsim.errors import StreamError

    streams = [f for f in ("gnss", "attitude", "mag", "currents") if getattr(args, f)]
    if args.ardupilot and streams:
        raise StreamError(f"give either --ardupilot or the stream CSVs, not both (got --{streams[0]})")
    if not args.ardupilot:
        missing = [f"--{f}" for f in ("gnss", "attitude", "mag") if not getattr(args, f)]
        if missing:
            raise StreamError(f"missing {' '.join(missing)} (or give --ardupilot LOG)")
    ap_only = [n for n in ("mag_message", "mag_fields", "mag_scale_nT") if getattr(args, n) is not None]
    if not args.ardupilot and ap_only:
        raise StreamError(f"--{ap_only[0].replace('_', '-')} applies to --ardupilot logs only")
    if args.mag_message is None and (args.mag_fields or args.mag_scale_nT):
        raise StreamError("--mag-fields and --mag-scale-nT need --mag-message NAME")
    opts = _options(args)
    mag_fields = ("MagX", "MagY", "MagZ")
    if args.mag_fields is not None:
        mag_fields = tuple(f.strip() for f in args.mag_fields.split(","))
        if len(mag_fields) != 3 or not all(mag_fields):
            raise StreamError(f"--mag-fields {args.mag_fields!r}: expected three field names X,Y,Z")
    from asvsim.data.ardupilot import NT_PER_MILLIGAUSS

    scale = NT_PER_MILLIGAUSS
    if args.mag_scale_nT is not None:
        scale = number(args.mag_scale_nT, "--mag-scale-nT", error=StreamError)
    if scale == 0:
        raise StreamError("--mag-scale-nT must not be 0")
    inputs = [args.ardupilot] if args.ardupilot else [getattr(args, f) for f in streams]
    from asvsim.io import check_output_file

    out = check_output_file(args.out, args.force, tuple(inputs))

    from asvsim.calibration.lag import import_streams
    from asvsim.data import write_table
    from asvsim.processing.lines import segment_lines

    if args.ardupilot:
        from asvsim.data.ardupilot import read_autopilot_log

        log = read_autopilot_log(
            args.ardupilot,
            compass=opts["compass"],
            gps=opts["gps"],
            mag_message=args.mag_message,
            mag_fields=mag_fields,
            mag_scale_nT=scale,
            currents=args.currents_from,
            current_instances=opts["current_instances"],
        )
        tables = log.tables()
        sources = [tables.get(k) for k in ("gnss", "attitude", "mag", "currents")]
        boot_unix_s = log.boot_unix_s
    else:
        sources = [getattr(args, f) for f in ("gnss", "attitude", "mag", "currents")]
        boot_unix_s = None
    result = import_streams(
        *sources,
        mag_lag_s=opts["mag_lag_s"],
        max_lag_s=opts["max_lag_s"],
        max_gap_s=opts["max_gap_s"],
        min_fix_quality=opts["min_fix_quality"],
        sensor_offset_m=opts["sensor_offset_m"],
    )
    table = result.log
    if boot_unix_s is not None:  # UTC of each row, for a base station's record
        table = table.with_columns({"time_unix_s": table["time_s"] + boot_unix_s})
    # the survey's lines, ties and turns (docs/processing.md): line_id -1 on turns, is_tie 0/1
    lines = segment_lines(table, time_s=table["time_s"])
    table = table.with_columns({k: lines[k] for k in ("line_id", "is_tie")})
    write_table(out, table.columns, formats=LOG_FORMATS)
    print(f"import: {result.summary()}")
    if result.lag_estimate is not None:
        e = result.lag_estimate
        print(
            f"estimated magnetometer lag {e.lag_s:.3f} s "
            f"(fit residual {e.residual_nT:.1f} nT, {e.n_samples} samples)"
        )
    ids = lines["line_id"]
    n_lines = len(set(ids[ids >= 0].tolist()))
    n_ties = len(set(ids[(ids >= 0) & (lines["is_tie"] == 1)].tolist()))
    print(f"wrote {out} ({n_lines} straight lines, {n_ties} of them ties)")
    return 0
