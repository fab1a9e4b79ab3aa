"""``asvsim demo --out DIR``: the main job end to end (what ``make demo`` runs).

Runs the five Jangseong survey tracks, calibrates each with the seed's 2d and 3d methods and
the attitude-aided affine method (removing the base station's diurnal variation when the run
wrote a base_station.csv, and adding the anomaly F - core model to every calibrated log),
merges the affine-calibrated tracks, maps them with the GP and the two baselines against the
truth grid of the whole site, and writes the report (with the maps' anomaly):
DIR/runs/<track>/ (with calibration/<method>/), DIR/map/<method>/, DIR/truth_grid.nc,
DIR/report/report.html and report.md. DIR is written whole (a temporary folder beside it,
renamed into place when complete); each output folder inside it has its own manifest.json, as
the command that writes such a folder would leave.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

from asvsim.commands import FORCE_HELP, OUT_HELP, check_output, output_folder

TRACKS = tuple(f"jangseong_{i}" for i in range(1, 6))
CAL_METHODS = ("2d", "3d", "affine")
MAP_METHODS = ("gp", "linear", "spline")
MAP_INPUT_METHOD = "affine"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help="run, calibrate, map and report the five Jangseong tracks")
    p.add_argument("--out", default="out", metavar="DIR", help=f"{OUT_HELP} (default: out)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument(
        "--scenarios",
        default=str(Path(__file__).resolve().parents[2] / "scenarios"),
        help="folder holding jangseong_1..5.toml",
    )
    return p


def _step(msg: str, t0: float) -> None:
    print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)


def merged_truth_grid(results: list, out: Path) -> Path:
    """The truth grid of the site over the area all tracks cover (the world is shared)."""
    import numpy as np

    from asvsim.data import write_grid
    from asvsim.mission.survey import truth_grid

    lat = np.concatenate([r.log["lat_deg"] for r in results])
    lon = np.concatenate([r.log["lon_deg"] for r in results])
    depth = float(np.median(np.concatenate([r.log["depth_m"] for r in results])))
    path = out / "truth_grid.nc"
    write_grid(truth_grid(results[-1].world, lat, lon, depth), path)
    return path


def base_station_level(path: Path):
    """The quiet-time level of a simulated base station: the median of its static field
    ``mag - diurnal`` (NED nT), what a surveyor's night-time level measures; it is common to
    every track, so the tracks stay levelled with one another (a per-track mean would leave
    each track's own mean variation in it)."""
    import numpy as np

    from asvsim.data import read_table

    c = read_table(path)
    if not all(f"diurnal_{a}_nT" in c and f"mag_{a}_nT" in c for a in "ned"):
        return None
    return np.array([float(np.median(c[f"mag_{a}_nT"] - c[f"diurnal_{a}_nT"])) for a in "ned"])


def _relocate(tmp: Path, out: Path) -> None:
    """Paths recorded in the text outputs (report links, inputs) name the final folder."""
    old, new = str(tmp), str(out)
    for p in tmp.rglob("*"):
        if p.suffix in (".md", ".json") and p.is_file():
            text = p.read_text()
            if old in text:
                from asvsim.io import atomic_open

                with atomic_open(p) as f:
                    f.write(text.replace(old, new))


def run(args) -> int:
    import asvsim
    from asvsim.errors import ScenarioError

    scen_dir = Path(args.scenarios)
    if not scen_dir.is_dir():
        raise ScenarioError(
            f"--scenarios {scen_dir}: {'is a file' if scen_dir.exists() else 'no such folder'}"
        )
    scenarios = [asvsim.Scenario.load(scen_dir / f"{name}.toml") for name in TRACKS]  # all errors first
    check_output(args, inputs=(scen_dir,))
    from asvsim import __version__
    from asvsim.io import write_manifest

    with output_folder(args, inputs=(scen_dir,)) as tmp:
        folders = _demo(scenarios, tmp, Path(args.out))
        _relocate(tmp, Path(args.out))
        for d, what in folders:  # after the relocation: the checksums are of the final bytes
            write_manifest(d, ["asvsim", "demo", *what.split()], __version__)
    print(f"report: {Path(args.out) / 'report' / 'report.html'}")
    return 0


def _demo(scenarios: list, out: Path, final: Path | None = None) -> list[tuple[Path, str]]:
    """Run, calibrate, map and report into ``out``; returns the output folders made (with the
    command each stands for), to receive a manifest.json. Messages name paths as under
    ``final``, the folder ``out`` becomes when complete."""
    import asvsim
    from asvsim.calibration.workflow import write_calibration
    from asvsim.errors import CalibrationError, CalibrationWarning
    from asvsim.io import write_json
    from asvsim.mapping.workflow import make_map, write_map_product
    from asvsim.processing import qc
    from asvsim.report import write_report

    folders: list[tuple[Path, str]] = []

    def manifest(d: Path, what: str) -> None:
        folders.append((d, what))

    t0 = time.perf_counter()
    run_dirs, results = [], []
    for s in scenarios:
        d = out / "runs" / s.name
        res = asvsim.simulate(s)
        res.write(d)
        manifest(d, f"run {s.name}")
        run_dirs.append(d)
        results.append(res)
        m = res.metrics
        _step(
            f"{s.name}: {m['duration_s']:.0f} s, {m['distance_m']:.0f} m, cross-track RMSE "
            f"{m['cross_track_rmse_m']:.2f} m, {m.get('magnetometer_samples', 0)} samples",
            t0,
        )
    calibrated = []
    for d in run_dirs:
        # calibrate what was written, as `asvsim calibrate` would, against the reference a
        # survey at this site would use: the core field of the survey's date and place as the
        # simulated world recorded it (truth.json reference_ned_nT, to the nearest 0.001 nT)
        log = asvsim.SurveyLog.read_csv(d / "log.csv")
        truth = asvsim.Truth.read_csv(d / "truth.csv")
        ref = [float(f"{v:.3f}") for v in truth.reference_ned_nT]
        # the survey date for the anomaly's core model, and the base station when the world has
        # a diurnal variation (on the survey's clock: matched on time_s)
        date = ((truth.params.get("world") or {}).get("config") or {}).get("date")
        base = d / "base_station.csv"
        extra = {"base_station": base, "base_level_nT": base_station_level(base)} if base.is_file() else {}
        for method in CAL_METHODS:
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always", CalibrationWarning)
                    cal = asvsim.calibrate(log, method, reference_ned=ref, date=date, **extra)
            except CalibrationError as exc:  # the method refuses this motion: say so, go on
                reason = str(exc).replace(str(out), str(final or out))
                print(f"asvsim demo: {d.name} {method}: refused: {reason}", file=sys.stderr)
                write_json(
                    d / "calibration" / method / "refused.json", {"method": method, "reason": str(exc)}
                )
                continue
            for w in caught:
                print(f"asvsim demo: warning: {d.name} {method}: {w.message}", file=sys.stderr)
            write_calibration(cal, log, d / "calibration" / method, truth, log_name=d / "log.csv")
            manifest(d / "calibration" / method, f"calibrate {d.name} --method {method}")
            if method == MAP_INPUT_METHOD:
                calibrated.append(d / "calibration" / method / "calibrated.csv")
        what = "with the base station's diurnal correction" if extra else "no base station"
        _step(f"{d.name}: calibrated with {', '.join(CAL_METHODS)} ({what})", t0)
    # quality control of the merged survey (as `asvsim qc` writes it)
    cols = qc.read_logs(calibrated)
    qc_report, flags = qc.quality_control(cols)
    qc_report["inputs"] = [str(p) for p in calibrated]
    qc.write_qc(out / "qc", qc_report, flags, cols)
    manifest(out / "qc", "qc")
    x = qc_report["crossovers"]
    _step(
        f"qc: noise {qc_report['noise_nT']:.2f} nT, {qc_report['spikes']['count']} spikes, "
        f"{x['count']} crossovers, RMS {x['rms_before_nT']:.2f} -> {x['rms_after_nT']:.2f} nT ({x['level']})",
        t0,
    )
    truth = merged_truth_grid(results, out)
    map_dirs = []
    for method in MAP_METHODS:
        md = out / "map" / method
        product = make_map([str(p) for p in calibrated], method=method, truth=str(truth))
        write_map_product(product, md)
        manifest(md, f"map --method {method}")
        map_dirs.append(md)
        steps = ", ".join(f"{k} {v:.2f}" for k, v in product.metrics["crossover_rms_nT"].items())
        _step(
            f"map ({method}) of the merged {MAP_INPUT_METHOD}-calibrated tracks; crossover RMS [nT] by "
            f"levelling step: {steps}",
            t0,
        )
    write_report(run_dirs, map_dirs, out / "report", qc_dirs=[out / "qc"])
    manifest(out / "report", "report")
    _step("report written", t0)
    return folders
