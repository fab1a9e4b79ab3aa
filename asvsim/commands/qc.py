"""``asvsim qc LOG.csv [LOG.csv ...] --out DIR``: quality control of calibrated survey logs.

A thin face on :func:`asvsim.processing.qc.quality_control`. Reads one or more calibrated CSVs
(columns F_nT and easting_m/northing_m or lat_deg/lon_deg; optional time_s, yaw_deg,
F_ref_nT, diurnal_nT, line_id/is_tie, current_port_A/current_stbd_A), merges them (one file
index each) and writes into DIR:

* ``qc.json``: ``noise_nT`` (the fourth-difference noise of the whole log as a per-sample
  standard deviation), ``normalised_d4_nT``, ``spikes``, ``diurnal``, ``crossovers`` (``count``,
  ``rms_before_nT``, ``rms_after_nT``, ...), ``lines`` (one entry per line with its noise and
  flag), ``heading_error``, ``minimum_detectable_anomaly_nT``;
* ``qc_flags.csv``: per sample ``file_index``, ``time_s``, ``line_id`` (-1 on turns),
  ``is_tie``, ``qc_spike``, ``qc_noisy_line`` and ``F_levelled_nT``.

docs/processing.md gives each test's formula and source. Every input and DIR are checked
before the work; DIR is written whole.
"""

from __future__ import annotations

import argparse
import math

from asvsim.commands import add_output_options, check_output, output_folder

#: Levelling models for the "after" crossover statistics (a test checks they agree with
#: ``asvsim.processing.leveling.LEVELS``).
LEVEL_CHOICES = ("auto", "none", "files", "lines", "drift", "heading", "heading-lines", "heading-current")
DEFAULT_LEVEL = "auto"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``asvsim qc``."""
    p = subparsers.add_parser(
        "qc",
        help="quality control of calibrated logs: noise, spikes, diurnal, crossovers, heading error",
        description="Quality control of calibrated survey CSVs (docs/processing.md).",
    )
    p.add_argument("csv", nargs="+", metavar="LOG.csv", help="calibrated CSV file(s) from asvsim calibrate")
    add_output_options(p)
    p.add_argument(
        "--level",
        choices=LEVEL_CHOICES,
        default=DEFAULT_LEVEL,
        help="levelling model for the crossover statistics after levelling (as asvsim map --level; "
        f"default {DEFAULT_LEVEL})",
    )
    p.add_argument(
        "--noise-tolerance-nT",
        dest="noise_tolerance_nT",
        type=float,
        default=None,
        help="flag lines whose normalised fourth difference (d4/16) std exceeds this (default 0.5 nT)",
    )
    p.add_argument(
        "--spike-sigma",
        type=float,
        default=None,
        help="spike threshold in robust stds of the fourth difference (default 8)",
    )
    p.add_argument(
        "--chord-s", type=float, default=None, help="diurnal chord length in seconds (default 300)"
    )
    return p


def run(args: argparse.Namespace) -> int:
    """Read, check, run the tests, write qc.json and qc_flags.csv."""
    from pathlib import Path

    from asvsim.errors import LevellingError
    from asvsim.processing import qc

    for opt in ("noise_tolerance_nT", "spike_sigma", "chord_s"):
        v = getattr(args, opt)
        name = "--" + opt.replace("_", "-")
        if v is not None and not (math.isfinite(v) and v > 0):
            raise LevellingError(f"{name} {v:g} must be a finite number > 0")
    check_output(args, inputs=tuple(args.csv))
    cols = qc.read_logs(args.csv)
    kw = {
        k: getattr(args, k)
        for k in ("noise_tolerance_nT", "spike_sigma", "chord_s")
        if getattr(args, k) is not None
    }
    report, flags = qc.quality_control(cols, level=args.level, **kw)
    report["inputs"] = list(args.csv)
    with output_folder(args, inputs=tuple(args.csv)) as tmp:
        qc.write_qc(tmp, report, flags, cols)
    x = report["crossovers"]
    print(
        f"qc: noise {report['noise_nT']:.3f} nT (d4/16 std {report['normalised_d4_nT']:.3f} nT), "
        f"{report['spikes']['count']} spikes, {len(report['lines'])} lines, {x['count']} crossovers, "
        f"RMS {x['rms_before_nT']:.2f} -> {x['rms_after_nT']:.2f} nT ({x['level']}), "
        f"MDA {report['minimum_detectable_anomaly_nT']:.2f} nT"
    )
    print(f"wrote {Path(args.out) / 'qc.json'}, {Path(args.out) / 'qc_flags.csv'}")
    return 0
