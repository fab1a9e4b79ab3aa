"""``asvsim report RUN_DIR... [--map MAP_DIR]... [--qc QC_DIR]... --out DIR``: the survey report
(md + html)."""

from __future__ import annotations

import argparse
from pathlib import Path

from asvsim.commands import add_output_options, check_output, output_folder


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("report", help="write report.md and report.html from run, calibration and map folders")
    p.add_argument(
        "runs",
        nargs="+",
        metavar="RUN_DIR",
        help="folders written by asvsim run "
        "(with calibration/<method>/ sub-folders written by asvsim calibrate)",
    )
    p.add_argument(
        "--map", action="append", default=[], metavar="MAP_DIR", help="a folder written by asvsim map"
    )
    p.add_argument(
        "--qc", action="append", default=[], metavar="QC_DIR", help="a folder written by asvsim qc"
    )
    add_output_options(p)
    return p


def run(args) -> int:
    from asvsim.report import collect, collect_maps, collect_qc, write_report

    inputs = (*args.runs, *args.map, *args.qc)
    check_output(args, inputs=inputs)
    collect(args.runs)  # every input error before any output
    collect_maps(args.map)
    collect_qc(args.qc)
    with output_folder(args, inputs=inputs) as tmp:
        write_report(args.runs, args.map, tmp, qc_dirs=args.qc)
    print(f"report: {Path(args.out) / 'report.html'}")
    return 0
