"""Levelling models on the demo's merged Jangseong survey (the table of docs/processing.md).

Reads the five affine-calibrated tracks of an ``asvsim demo`` output folder
(``DIR/runs/jangseong_*/calibration/affine/calibrated.csv``) and their ``truth.csv``, segments
them into lines, finds the crossovers and solves every levelling model; prints per model the
crossover RMS, its ratio to the noise-only floor (the fourth-difference noise of the calibrated
F, median over the files, through :meth:`Crossovers.noise_floor_nT`) and the levelled F's
error against the true F on the lines that crossovers check.

Run: ``.venv/bin/python benchmarks/bench_levelling.py DEMO_DIR [--decorrugate]``. A few
seconds per model; no map is made (the GP maps of the table are ``asvsim map`` runs, see
docs/processing.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from asvsim.data import read_table
from asvsim.processing.leveling import LEVELS, level_survey
from asvsim.processing.lines import segment_lines
from asvsim.processing.qc import noise_from_fourth_difference


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("demo_dir", help="an asvsim demo output folder")
    ap.add_argument("--decorrugate", action="store_true", help="also each model followed by decorrugation")
    args = ap.parse_args()
    runs = sorted(Path(args.demo_dir).glob("runs/jangseong_*"))
    parts = [(read_table(r / "calibration/affine/calibrated.csv"), read_table(r / "truth.csv")) for r in runs]

    def cat(fn):
        return np.concatenate([fn(c, t) for c, t in parts])

    xy = np.column_stack([cat(lambda c, t: c["easting_m"]), cat(lambda c, t: c["northing_m"])])
    v = cat(lambda c, t: c["F_nT"] - c["F_ref_nT"])
    true = cat(lambda c, t: t["F_nT"] - c["F_ref_nT"])
    f = np.concatenate([np.full(len(c["F_nT"]), k) for k, (c, _t) in enumerate(parts)])
    time_s, yaw = cat(lambda c, t: c["time_s"]), cat(lambda c, t: c["yaw_deg"])
    cur = np.column_stack([cat(lambda c, t: c["current_port_A"]), cat(lambda c, t: c["current_stbd_A"])])
    lines = segment_lines(xy, group=f, time_s=time_s)
    sigma = float(np.median([noise_from_fourth_difference(v[f == k])["sigma_nT"] for k in range(len(parts))]))
    n_lines = int(lines["line_id"].max() + 1)
    print(f"{len(parts)} files, {len(v)} samples, {n_lines} lines, noise (4th difference) {sigma:.3f} nT")
    print("| model | crossover RMS (nT) | / floor | error std (nT) | error mean (nT) |")
    print("|---|---|---|---|---|")
    for model in LEVELS:
        for dec in (False, True) if args.decorrugate else (False,):
            r = level_survey(
                xy, v, f, model, time_s=time_s, heading_deg=yaw, lines=lines, currents_A=cur, decorrugate=dec
            )
            floor = r.crossovers.noise_floor_nT(sigma)
            ok = r.checked & (lines["line_id"] >= 0)
            e = (r.F_levelled_nT - true)[ok]
            rms = " -> ".join(f"{s['rms_nT']:.2f}" for s in r.steps)
            name = model + (" + decorrugation" if dec else "")
            print(
                f"| {name} | {rms} | {r.steps[-1]['rms_nT'] / floor:.2f} | {e.std():.2f} | {e.mean():.2f} |"
                + (f" (floor {floor:.2f} nT, {r.crossovers.count} crossovers)" if model == "none" else "")
            )


if __name__ == "__main__":
    main()
