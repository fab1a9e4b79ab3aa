"""``asvsim demo --out DIR``: the main job end to end (what ``make demo`` runs).

Runs the five Jangseong survey tracks, calibrates each with the seed's 2d and 3d methods and
the attitude-aided affine method, merges the affine-calibrated tracks, maps them with the GP
and the two baselines against the truth grid of the whole site, and writes the report:
DIR/runs/<track>/ (with calibration/<method>/), DIR/map/<method>/, DIR/truth_grid.nc,
DIR/report/report.html and report.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

TRACKS = tuple(f"jangseong_{i}" for i in range(1, 6))
CAL_METHODS = ("2d", "3d", "affine")
MAP_METHODS = ("gp", "linear", "spline")
MAP_INPUT_METHOD = "affine"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help="run, calibrate, map and report the five Jangseong tracks")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument(
        "--scenarios",
        default=str(Path(__file__).resolve().parents[2] / "scenarios"),
        help="folder holding jangseong_1..5.toml",
    )
    return p


def _step(msg: str, t0: float) -> None:
    print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)


def _cli(args: list[str]) -> None:
    from asvsim.cli import main as cli_main

    rc = cli_main(args)
    if rc != 0:
        raise SystemExit(rc)


def merged_truth_grid(scenario, logs: list[Path], out: Path) -> Path:
    """The truth grid of the site over the area all tracks cover (the world is shared)."""
    import numpy as np

    from asvsim.data import read_table
    from asvsim.field.world import write_truth_grid
    from asvsim.mission.survey import Survey, sensor_models, survey_grid

    world = sensor_models(scenario, scenario.seed)[0]
    cols = [read_table(p, ("lat_deg", "lon_deg", "depth_m")) for p in logs]
    lat = np.concatenate([c["lat_deg"] for c in cols])
    lon = np.concatenate([c["lon_deg"] for c in cols])
    depth = float(np.median(np.concatenate([c["depth_m"] for c in cols])))
    fake = Survey({"lat_deg": lat, "lon_deg": lon}, {}, {}, world, depth)
    path = out / "truth_grid.nc"
    write_truth_grid(survey_grid(fake), path)
    return path


def run(args) -> int:
    from asvsim.mission.runner import run_mission, write_outputs
    from asvsim.mission.scenario import Scenario

    t0 = time.perf_counter()
    out = Path(args.out)
    scen_dir = Path(args.scenarios)
    scenarios = [Scenario.load(scen_dir / f"{name}.toml") for name in TRACKS]  # all errors first
    run_dirs = []
    for s in scenarios:
        d = out / "runs" / s.name
        res = run_mission(s)
        write_outputs(res, d)
        run_dirs.append(d)
        m = res.metrics
        _step(
            f"{s.name}: {m['duration_s']:.0f} s, {m['distance_m']:.0f} m, cross-track RMSE "
            f"{m['cross_track_rmse_m']:.2f} m, {m.get('magnetometer_samples', 0)} samples",
            t0,
        )
    for d in run_dirs:
        ref = json_reference(d)
        for method in CAL_METHODS:
            _cli(
                [
                    "calibrate",
                    str(d / "log.csv"),
                    "--method",
                    method,
                    "--out",
                    str(d / "calibration" / method),
                    "--reference-ned",
                    ",".join(f"{v:.3f}" for v in ref),
                    "--truth",
                    str(d / "truth.csv"),
                ]
            )
        _step(f"{d.name}: calibrated with {', '.join(CAL_METHODS)}", t0)
    truth = merged_truth_grid(scenarios[-1], [d / "log.csv" for d in run_dirs], out)
    calibrated = [str(d / "calibration" / MAP_INPUT_METHOD / "calibrated.csv") for d in run_dirs]
    map_dirs = []
    for method in MAP_METHODS:
        md = out / "map" / method
        _cli(["map", *calibrated, "--out", str(md), "--method", method, "--truth-grid", str(truth)])
        map_dirs.append(md)
        _step(f"map ({method}) of the merged {MAP_INPUT_METHOD}-calibrated tracks", t0)
    from asvsim.report import write_report

    paths = write_report(run_dirs, map_dirs, out / "report")
    _step(f"report: {paths[1]}", t0)
    return 0


def json_reference(run_dir: Path) -> list[float]:
    """The reference field (NED nT) a survey at this site would use: the core field of the
    survey's date and place, as recorded in truth.json (WMM at the site)."""
    import json

    return list(json.loads((run_dir / "truth.json").read_text())["reference_ned_nT"])
