"""``asvsim report RUN_DIR... [--map MAP_DIR]... --out DIR``: the survey report (md + html)."""

from __future__ import annotations

import argparse

from asvsim.report import write_report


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
    p.add_argument("--out", required=True, help="output folder")
    return p


def run(args) -> int:
    paths = write_report(args.runs, args.map, args.out)
    print(f"report: {paths[1]}")
    return 0
