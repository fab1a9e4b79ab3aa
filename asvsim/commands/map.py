"""``asvsim map``: grid calibrated survey CSVs into F/D/I maps with uncertainty.

A thin face on :func:`asvsim.mapping.workflow.make_map` (``asvsim.grid`` in Python). Reads
one or more calibrated CSVs (columns lat_deg, lon_deg, F_nT, D_deg, I_deg, optional
F_ref_nT and line_id; easting_m/northing_m are recomputed from lat/lon of all files in one UTM zone),
drops rows whose F_nT, D_deg or I_deg is not finite, and writes into DIR:

* ``map.nc``: the CF netCDF map (see docs/mapping.md);
* ``map_metrics.json``: settings, levelling, hyperparameters, cross-validation and, with
  ``--truth-grid``, errors against the truth;
* ``levelling.json``: the levelling model's solved corrections and the crossover statistics
  before and after each step (docs/processing.md);
* ``figures/track_map.png`` and ``figures/map.png``.

Every input and DIR are checked before the work; everything is written into a temporary folder
beside DIR, renamed into place when complete: a failing or interrupted run leaves DIR as it was.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from asvsim.commands import add_output_options, check_output, output_folder

#: Gridding methods offered (the keys of ``asvsim.mapping.GRIDDERS``; kept literal so the
#: CLI starts without importing the mapping machinery, a test checks they agree).
METHODS = ("gp", "linear", "spline")
#: Levelling models offered (``asvsim.processing.leveling.LEVELS``; literal for a fast start,
#: a test checks they agree) and the default (``asvsim.mapping.workflow.DEFAULT_LEVEL``).
LEVEL_CHOICES = ("auto", "none", "files", "lines", "drift", "heading", "heading-lines", "heading-current")
DEFAULT_LEVEL = "auto"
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
    add_output_options(p)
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
        "--level",
        choices=LEVEL_CHOICES,
        default=DEFAULT_LEVEL,
        help="levelling model solved from the crossovers of the survey lines: none; files (a constant "
        "per file); lines (per file plus per line); drift (constant plus drift in time per file); "
        "heading (a + b cos H + c sin H + d cos 2H + e sin 2H per file); heading-lines; "
        "heading-current (heading plus thruster-current terms); auto: heading-current when every "
        f"input has current_port_A and current_stbd_A, else heading. Default {DEFAULT_LEVEL}, "
        "chosen by measurement (docs/processing.md)",
    )
    p.add_argument(
        "--no-level", action="store_true", help="the same as --level none (kept for older scripts)"
    )
    p.add_argument(
        "--decorrugate",
        action="store_true",
        help="after the levelling, remove line-parallel stripes (directional cosine x Butterworth "
        "filter, cut-off 4 line spacings; docs/processing.md)",
    )
    p.add_argument(
        "--keep-turns",
        action="store_true",
        help="also map the turns (left out by default: the levelling models fit them least)",
    )
    p.add_argument(
        "--keep-unchecked",
        action="store_true",
        help="also map the lines no crossover reaches (left out by default: their levelling is unchecked)",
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


def run(args: argparse.Namespace) -> int:
    """Build the map, its metrics and figures (:func:`asvsim.mapping.workflow.make_map`);
    write them into ``args.out``."""
    from asvsim.errors import MappingError
    from asvsim.mapping.workflow import make_map, write_map_product

    for opt in ("resolution_m", "mask_distance_m", "margin_m"):
        v = getattr(args, opt)
        name = "--" + opt.replace("_", "-")
        if v is not None and not math.isfinite(v):
            raise MappingError(f"{name} {v:g} is not finite")
        if v is not None and (v < 0 or (v == 0 and opt != "margin_m")):
            raise MappingError(f"{name} {v:g} must be {'>= 0' if opt == 'margin_m' else '> 0'}")
    if args.utm_zone is not None and not 1 <= args.utm_zone <= 60:
        raise MappingError(f"--utm-zone {args.utm_zone}: UTM zones are 1 to 60")
    if args.seed < 0:
        raise MappingError(f"--seed {args.seed}: must be >= 0")
    inputs = (*args.csv, *((args.truth_grid,) if args.truth_grid else ()))
    check_output(args, inputs=inputs)
    if args.truth_grid:  # read now: a bad grid is named before the gridding, not after it
        from asvsim.data import read_grid

        if Path(args.truth_grid).is_dir():
            raise MappingError(f"--truth-grid {args.truth_grid}: is a folder, expected a netCDF grid file")
        read_grid(args.truth_grid)
    product = make_map(
        args.csv,
        method=args.method,
        resolution_m=args.resolution_m,
        level="none" if args.no_level else args.level,
        decorrugate=args.decorrugate,
        drop_unchecked=not args.keep_unchecked,
        lines_only=not args.keep_turns,
        heading_model=args.method == "gp" and not args.no_heading_model,
        kernel=args.kernel,
        mask_distance_m=args.mask_distance_m,
        margin_m=args.margin_m,
        utm_zone=args.utm_zone,
        cross_validation=not args.no_cv,
        truth=args.truth_grid,
        seed=args.seed,
    )
    out = Path(args.out)
    with output_folder(args, inputs=inputs) as tmp:
        write_map_product(product, tmp)
    _summary(product.metrics, out)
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
    lev = m.get("leveling") or {}
    if lev.get("steps"):
        steps = ", ".join(f"{st['step']} {st['rms_nT']:.2f} nT" for st in lev["steps"])
        print(f"crossovers: {lev['crossovers']}, RMS after each step: {steps}")
    if "truth" in m and "F_nT" in m["truth"]:
        t = m["truth"]["F_nT"]
        cov = f", 95 % coverage {t['coverage_95']:.3f}" if "coverage_95" in t else ""
        print(f"F against truth in the mask: RMSE {t['rmse_nT']:.3f} nT, max {t['max_abs_nT']:.3f} nT{cov}")
    print(f"wrote {out / 'map.nc'}, {out / 'map_metrics.json'}, {out / 'levelling.json'}, {out / 'figures'}")
