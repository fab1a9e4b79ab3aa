"""``asvsim export INPUT --geotiff DIR | --xyz FILE``: survey deliverables for GIS and Geosoft.

* ``asvsim export MAP_DIR --geotiff DIR``: one north-up GeoTIFF per map variable of
  ``MAP_DIR/map.nc`` (or a map .nc file given directly): F_nT, F_std_nT, anomaly_nT, D_deg,
  D_std_deg, I_deg, I_std_deg (those present, or ``--variables``), in the map's UTM CRS with the
  cells outside the mapped mask as nodata (:mod:`asvsim.data.geotiff`; needs rasterio, the
  optional extra ``io``). DIR is written whole, with a manifest.json, like every output folder.
* ``asvsim export CALIBRATED.csv --xyz FILE``: Geosoft XYZ line data (``Line``/``Tie`` blocks,
  fiducial, easting, northing and the processing-stage channels present; :mod:`asvsim.data.xyz`).
  FILE is written atomically; an existing FILE is replaced only with ``--force``.

Inputs and the output are checked before anything is written (see docs/data.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from asvsim.commands import FORCE_HELP, OUT_HELP

#: Map variables offered to --variables (``asvsim.data.geotiff.GEOTIFF_VARIABLES``; literal so
#: the CLI starts without numpy, a test checks they agree).
GEOTIFF_VARIABLES = ("F_nT", "F_std_nT", "anomaly_nT", "D_deg", "D_std_deg", "I_deg", "I_std_deg")
MAP_FILE = "map.nc"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``asvsim export``."""
    p = subparsers.add_parser(
        "export",
        help="write deliverables: GeoTIFFs of a map, Geosoft XYZ of a calibrated log",
        description="Write survey deliverables: GeoTIFF maps (--geotiff) or Geosoft XYZ line data (--xyz).",
    )
    p.add_argument(
        "input", metavar="INPUT", help="MAP_DIR (or its map.nc) for --geotiff; CALIBRATED.csv for --xyz"
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--geotiff", metavar="DIR", help=f"write one GeoTIFF per map variable into DIR; {OUT_HELP}"
    )
    what.add_argument(
        "--xyz", metavar="FILE", help="write Geosoft XYZ line data of a calibrated CSV into FILE"
    )
    p.add_argument(
        "--variables",
        default=None,
        metavar="A,B",
        help="--geotiff: comma-separated map variables (default: those present of "
        f"{', '.join(GEOTIFF_VARIABLES)})",
    )
    p.add_argument("--force", action="store_true", help=f"{FORCE_HELP}; with --xyz: replace an existing FILE")
    return p


def run(args: argparse.Namespace) -> int:
    """Write the GeoTIFFs or the XYZ file."""
    return _geotiff(args) if args.geotiff is not None else _xyz(args)


def _map_path(text: str) -> Path:
    from asvsim.errors import ExportError

    p = Path(text)
    if p.is_dir():
        if not (p / MAP_FILE).is_file():
            raise ExportError(f"{text}: folder holds no {MAP_FILE} (a map folder of asvsim map)")
        return p / MAP_FILE
    if not p.exists():
        raise ExportError(f"{text}: no such map folder or file")
    return p


def _geotiff(args: argparse.Namespace) -> int:
    from asvsim.commands import output_folder
    from asvsim.data import read_grid
    from asvsim.data.geotiff import check_geotiffs, grid_crs, write_geotiffs
    from asvsim.errors import ExportError, MappingError
    from asvsim.io import check_output_folder

    if args.variables is not None:
        names = tuple(v.strip() for v in args.variables.split(",") if v.strip())
        bad = [v for v in names if v not in GEOTIFF_VARIABLES]
        if bad or not names:
            raise ExportError(f"--variables {args.variables!r}: allowed {', '.join(GEOTIFF_VARIABLES)}")
    else:
        names = None
    path = _map_path(args.input)
    check_output_folder(args.geotiff, args.force, (str(path),), option="--geotiff")
    try:
        ds = read_grid(path)
    except MappingError as exc:
        raise ExportError(str(exc)) from None
    if names is not None:
        missing = [v for v in names if v not in ds.data_vars]
        if missing:
            raise ExportError(f"{path}: no variable {missing[0]} (--variables)")
    try:
        crs = grid_crs(ds)
        check_geotiffs(ds, names)
    except ExportError as exc:
        raise ExportError(f"{path}: {exc}") from None
    args.out = args.geotiff
    with output_folder(args, inputs=(str(path),)) as tmp:
        written = write_geotiffs(ds, tmp, names)
    print(
        f"wrote {len(written)} GeoTIFFs ({', '.join(p.stem for p in written)}) into {args.geotiff}: "
        f"{ds.sizes['easting_m']} x {ds.sizes['northing_m']} cells, {crs.name} (EPSG:{crs.to_epsg()})"
    )
    return 0


def _xyz(args: argparse.Namespace) -> int:
    from asvsim import __version__
    from asvsim.data import read_table
    from asvsim.data.xyz import write_xyz
    from asvsim.errors import ExportError

    if Path(args.input).is_dir():
        raise ExportError(f"{args.input}: is a folder; --xyz reads a calibrated CSV file")
    cols = read_table(args.input)
    from asvsim.io import check_output_file

    out = check_output_file(args.xyz, args.force, (args.input,), option="--xyz")
    try:
        data = write_xyz(out, cols, str(args.input), __version__)  # checks the columns, then writes
    except ExportError as exc:
        raise ExportError(f"{args.input}: {exc}") from None
    n = sum(len(r) for _, _, r in data.lines)
    kinds = ", ".join(f"{sum(k == kind for k, _, _ in data.lines)} {kind}" for kind in ("Line", "Tie"))
    print(
        f"wrote {args.xyz}: {n} samples in {kinds} blocks, channels {' '.join(data.channels)}"
        + (f" ({data.dropped} samples off the lines not written)" if data.dropped else "")
    )
    return 0
