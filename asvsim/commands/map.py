"""``asvsim map``: grid calibrated survey CSVs into F/D/I maps with uncertainty.

Reads one or more calibrated CSVs (columns lat_deg, lon_deg, F_nT, D_deg, I_deg, optional
F_ref_nT and line_id; easting_m/northing_m are recomputed from lat/lon of all files in one UTM zone),
drops rows whose F_nT, D_deg or I_deg is not finite, and writes into DIR:

* ``map.nc``: the CF netCDF map (see docs/mapping.md);
* ``map_metrics.json``: settings, hyperparameters, cross-validation and, with
  ``--truth-grid``, errors against the truth;
* ``figures/track_map.png`` and ``figures/map.png``.

Everything is computed first and written into a temporary folder inside DIR, then moved
into place: a failing run leaves DIR as it was.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

REQUIRED = ("lat_deg", "lon_deg")
VALUE_COLUMNS = ("F_nT", "D_deg", "I_deg")
#: Optional heading column (degrees) for the GP's calibration heading-error model; without
#: it the course over ground (from the positions) stands in.
HEADING_COLUMN = "yaw_deg"


#: Gridding methods offered (the keys of ``asvsim.mapping.GRIDDERS``; kept literal so the
#: CLI starts without importing the mapping machinery, a test checks they agree).
METHODS = ("gp", "linear", "spline")
#: GP kernel families offered (``asvsim.mapping.gp.KERNELS`` plus "auto"; a test checks).
KERNEL_CHOICES = ("auto", "se", "matern32", "matern52")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``asvsim map``."""
    p = subparsers.add_parser(
        "map",
        help="grid calibrated CSVs into F/D/I maps (GP with uncertainty, or a baseline)",
        description="Grid calibrated survey CSVs into F/D/I maps with uncertainty.",
    )
    p.add_argument("csv", nargs="+", help="calibrated CSV file(s) from asvsim calibrate")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--resolution-m", type=float, default=None, help="cell size in metres (default: automatic)"
    )
    p.add_argument("--method", choices=METHODS, default="gp", help="gridding method (default gp)")
    p.add_argument("--truth-grid", default=None, help="truth_grid.nc to evaluate the map against")
    p.add_argument(
        "--mask-distance-m",
        type=float,
        default=None,
        help="mapped area: cells within this distance of the track (default 0.5 x line spacing)",
    )
    p.add_argument(
        "--margin-m",
        type=float,
        default=None,
        help="grid border around the samples (default: mask distance)",
    )
    p.add_argument(
        "--utm-zone",
        type=int,
        default=None,
        help="force this UTM zone (default: zone of the survey centre)",
    )
    p.add_argument("--no-cv", action="store_true", help="skip the cross-validation")
    p.add_argument(
        "--no-level",
        action="store_true",
        help="do not level merged files against each other at their crossovers",
    )
    p.add_argument(
        "--kernel",
        choices=KERNEL_CHOICES,
        default="auto",
        help="GP correlation family; auto picks SE or Matern 3/2 by marginal likelihood (default auto)",
    )
    p.add_argument(
        "--no-heading-model",
        action="store_true",
        help="GP: do not model per-file calibration heading error (constant + 2 heading harmonics)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of subsamples and CV folds (default 0)")
    return p


def load_samples(paths: list[str], use_heading: bool = True) -> dict:
    """Read and merge calibrated CSVs; keep rows with finite F, D and I (and F_ref_nT when
    every file has it).

    Parameters
    ----------
    paths : list of str
        Calibrated CSV files.
    use_heading : bool
        The heading column ``yaw_deg`` is wanted (GP with the heading-error model): when
        every file has it, it is returned and rows where it is not finite are dropped too.
        When False it is neither read nor filtered on.

    Returns
    -------
    dict
        lat_deg, lon_deg, F_nT, D_deg, I_deg, F_ref_nT (or None), yaw_deg (or None),
        file_index, group, and n_dropped (rows dropped for non-finite values).
    """
    import numpy as np

    from asvsim.data import read_table
    from asvsim.errors import LogFormatError, MappingError

    parts = []
    for k, path in enumerate(paths):
        t = read_table(path, REQUIRED)
        missing = [c for c in VALUE_COLUMNS if c not in t]
        if missing:
            raise LogFormatError(f"{path}: missing column(s) {', '.join(missing)}")
        t["file_index"] = np.full(len(t["lat_deg"]), k, float)
        parts.append(t)
    has_ref = all("F_ref_nT" in t for t in parts)
    has_line = all("line_id" in t for t in parts)
    has_yaw = use_heading and all(HEADING_COLUMN in t for t in parts)
    cols = ["lat_deg", "lon_deg", *VALUE_COLUMNS, "file_index"]
    cols += (["F_ref_nT"] if has_ref else []) + (["line_id"] if has_line else [])
    cols += [HEADING_COLUMN] if has_yaw else []
    out = {c: np.concatenate([t[c] for t in parts]) for c in cols}
    checked = [*VALUE_COLUMNS] + (["F_ref_nT"] if has_ref else []) + ([HEADING_COLUMN] if has_yaw else [])
    keep = np.ones(len(out["F_nT"]), bool)
    for c in checked:
        keep &= np.isfinite(out[c])
    if not keep.any():
        if has_yaw and np.isfinite(out[HEADING_COLUMN]).sum() == 0:
            raise MappingError(
                f"{', '.join(paths)}: every {HEADING_COLUMN} is NaN and the GP's heading-error model "
                "needs it; pass --no-heading-model to map without that model"
            )
        raise MappingError(
            f"{', '.join(paths)}: no row has finite {', '.join(checked[:-1])} and {checked[-1]}"
        )
    res = {c: v[keep] for c, v in out.items()}
    res.setdefault("F_ref_nT", None)
    res.setdefault(HEADING_COLUMN, None)
    # segmentation groups: the file, and the given line ids when every file has them
    group = res["file_index"].copy()
    if has_line:
        lid = np.nan_to_num(res.pop("line_id"), nan=-1.0)
        _u, inv = np.unique(np.column_stack([group, lid]), axis=0, return_inverse=True)
        group = inv.ravel().astype(float)
    res["group"] = group
    res["n_dropped"] = int((~keep).sum())
    return res


def run(args: argparse.Namespace) -> int:
    """Build the map, its metrics and figures; write them into ``args.out``."""
    import numpy as np

    from asvsim.io import write_json
    from asvsim.mapping import (
        build_map,
        evaluate_map,
        georeference,
        read_grid,
        segment_lines,
        write_map,
    )
    from asvsim.mapping.effects import heading_effects
    from asvsim.mapping.evaluate import cross_validate
    from asvsim.mapping.figures import map_figure, track_map_figure
    from asvsim.mapping.grid import course_over_ground_deg

    t0 = time.perf_counter()
    heading_model = args.method == "gp" and not args.no_heading_model
    s = load_samples(args.csv, use_heading=heading_model)
    truth = read_grid(args.truth_grid) if args.truth_grid else None
    e, n, utm = georeference(s["lat_deg"], s["lon_deg"], args.utm_zone)
    xy = np.column_stack([e, n])
    leveling = None
    if len(args.csv) > 1 and not args.no_level:
        from asvsim.mapping.leveling import crossover_leveling

        ref0 = s["F_ref_nT"] if s["F_ref_nT"] is not None else float(np.median(s["F_nT"]))
        track = s["file_index"].astype(int)
        leveling = crossover_leveling(xy, s["F_nT"] - ref0, track)
        s["F_nT"] = s["F_nT"] - leveling.offsets_nT[track]
    seg = segment_lines(xy, group=s["group"])
    params = {"rng": args.seed} if args.method in ("gp", "spline") else {}
    if args.method == "gp":
        params["kernel"] = args.kernel
    heading, heading_source = s[HEADING_COLUMN], HEADING_COLUMN
    if not heading_model:
        heading, heading_source = None, None
    elif heading is None:
        heading = course_over_ground_deg(xy, s["file_index"])
        heading_source = "course over ground"
    ds, gridders = build_map(
        e,
        n,
        s["F_nT"],
        s["D_deg"],
        s["I_deg"],
        utm=utm,
        F_ref_nT=s["F_ref_nT"],
        resolution_m=args.resolution_m,
        margin_m=args.margin_m,
        mask_distance_m=args.mask_distance_m,
        method=args.method,
        gridder_params=params,
        segments=seg,
        group=s["file_index"],
        heading_deg=heading,
        return_gridders=True,
    )
    t_map = time.perf_counter() - t0
    metrics: dict = {
        "method": args.method,
        "inputs": [str(p) for p in args.csv],
        "n_samples": int(len(e)),
        "n_dropped_nonfinite": s["n_dropped"],
        "utm": {"zone": utm.zone, "north": utm.north, "epsg": utm.crs.to_epsg()},
        "convergence_deg_centre": ds.attrs["convergence_deg"],
        "convergence_deg_range": [
            float(ds["grid_convergence_deg"].min()),
            float(ds["grid_convergence_deg"].max()),
        ],
        "anomaly_reference": ds.attrs["anomaly_reference"],
        "leveling": leveling.to_dict() if leveling is not None else None,
        "heading_error_model": (
            {"heading_source": heading_source, "per": "input file"} if heading_model else None
        ),
        "kernel": args.kernel if args.method == "gp" else None,
        "grid": {
            "resolution_m": ds.attrs["resolution_m"],
            "n_easting": ds.sizes["easting_m"],
            "n_northing": ds.sizes["northing_m"],
            "mask_cells": int(ds["mask"].sum()),
        },
        "mask_distance_m": ds.attrs["mask_distance_m"],
        "line_spacing_m": ds.attrs["line_spacing_m"],
        "gridders": {k: g.to_dict() for k, g in gridders.items()},
        "map_time_s": t_map,
    }
    spacing = float(ds.attrs["line_spacing_m"])
    spacing = spacing if np.isfinite(spacing) else None
    if not args.no_cv:
        ref = s["F_ref_nT"] if s["F_ref_nT"] is not None else float(np.median(s["F_nT"]))
        metrics["cross_validation_F"] = cross_validate(
            gridders["anomaly"],
            xy,
            s["F_nT"] - ref,
            seg,
            spacing,
            np.random.default_rng(args.seed),
            unit="nT",
            effects=heading_effects(heading, s["file_index"]) if heading_model else None,
        )
    if truth is not None:
        metrics["truth"] = evaluate_map(ds, truth, xy)
    metrics["total_time_s"] = time.perf_counter() - t0

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".map-", dir=out))
    try:
        write_map(ds, tmp / "map.nc")
        write_json(tmp / "map_metrics.json", metrics)
        track_map_figure(tmp / "figures" / "track_map.png", e, n, s["F_nT"])
        map_figure(tmp / "figures" / "map.png", ds, xy)
        (out / "figures").mkdir(exist_ok=True)
        for rel in ("map.nc", "map_metrics.json", "figures/track_map.png", "figures/map.png"):
            os.replace(tmp / rel, out / rel)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    _summary(metrics, out)
    return 0


def _summary(m: dict, out: Path) -> None:
    g = m["gridders"]["anomaly"]
    line = f"map: {m['n_samples']} samples, method {m['method']}"
    if "length_scale_m" in g:
        line += (
            f", length scale {g['length_scale_m']:.1f} m, signal {g['signal_std_nT']:.2f} nT, "
            f"noise {g['noise_std_nT']:.2f} nT ({g['scheme']})"
        )
    print(line)
    if "truth" in m and "F_nT" in m["truth"]:
        t = m["truth"]["F_nT"]
        cov = f", 95 % coverage {t['coverage_95']:.3f}" if "coverage_95" in t else ""
        print(f"F against truth in the mask: RMSE {t['rmse_nT']:.3f} nT, max {t['max_abs_nT']:.3f} nT{cov}")
    print(f"wrote {out / 'map.nc'}, {out / 'map_metrics.json'}, {out / 'figures'}")
