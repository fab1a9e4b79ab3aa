"""``grid``: calibrated logs in, an F/D/I map out — everything ``asvsim map`` does, as a library call.

Steps (docs/mapping.md): read and merge the calibrated logs (CalibratedLog objects, any table
with the columns below, or calibrated CSV paths), drop rows whose F, D or I is not finite,
project every position into one UTM zone (the survey centre's unless forced), level the merged
files at the crossovers of their lines (:func:`asvsim.processing.leveling.level_survey`, the
model chosen by ``level``; docs/processing.md), segment the survey into lines, grid the anomaly
F - F_ref with the chosen gridder (the GP with its per-file heading-error model by default),
and D and I with gridders of their own. :func:`make_map` returns the dataset with the fitted
gridders and the metrics that ``map_metrics.json`` records; :func:`grid` returns the dataset.

Input columns: lat_deg, lon_deg, F_nT, D_deg, I_deg; optional F_ref_nT (per-sample reference
intensity), line_id and is_tie (survey lines and ties; segmented here when absent), yaw_deg
(heading, for the heading-error model and the heading levelling; without it the course over
ground stands in), time_s (for the drift levelling and turns), current_port_A and
current_stbd_A (for the heading-current levelling).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from asvsim.data import Table, read_grid, read_table
from asvsim.errors import LogFormatError, MappingError
from asvsim.processing.leveling import CHOICES as _CHOICES
from asvsim.processing.leveling import DEFAULT as _DEFAULT

REQUIRED = ("lat_deg", "lon_deg")
VALUE_COLUMNS = ("F_nT", "D_deg", "I_deg")
#: Optional heading column (degrees) for the GP's calibration heading-error model; without
#: it the course over ground (from the positions) stands in.
HEADING_COLUMN = "yaw_deg"
#: Levelling models offered (asvsim.processing.leveling.LEVELS) and the default, chosen by the
#: measurement on the demo's merged Jangseong survey in docs/processing.md ("Levelling").
#: "auto" is heading-current when every input has thruster currents, else heading.
LEVELS = _CHOICES
DEFAULT_LEVEL = _DEFAULT
#: Optional columns carried for the levelling when every input has them.
LEVELLING_COLUMNS = ("time_s", "is_tie", "current_port_A", "current_stbd_A")


@dataclass
class MapProduct:
    """A map and how it was made.

    Attributes
    ----------
    dataset : xarray.Dataset
        The CF map (F_nT, F_std_nT, anomaly_nT, F_ref_nT, D_deg, I_deg, their stds, mask, ...).
    gridders : dict
        The fitted gridders ``{"anomaly", "D", "I"}``.
    metrics : dict
        What ``map_metrics.json`` records: inputs, UTM zone, levelling, grid, hyperparameters,
        cross-validation and, with a truth grid, the errors against it.
    samples : dict
        The merged samples actually gridded (easting_m, northing_m, F_nT after levelling, ...).
    truth_F_nT : ndarray or None
        With a truth grid: its F on the map's grid (nT, northing x easting), for the error figure.
    """

    dataset: Any
    gridders: dict
    metrics: dict
    samples: dict
    truth_F_nT: Any = None


def _as_table(item: Any, k: int) -> tuple[dict, str]:
    if isinstance(item, (str, os.PathLike)):
        return read_table(item, REQUIRED), str(item)
    if isinstance(item, Table):
        cols, name = item.columns, item.source
    elif isinstance(item, dict):
        cols, name = item, f"table {k}"
    else:
        raise MappingError(
            f"input {k}: expected a calibrated log, a table or a CSV path, got {type(item).__name__}"
        )
    missing = [c for c in REQUIRED if c not in cols]
    if missing:
        raise LogFormatError(f"{name}: missing column(s) {', '.join(missing)}")
    return {c: np.asarray(v, float) for c, v in cols.items()}, name


def load_samples(logs: Sequence[Any], use_heading: bool = True) -> dict:
    """Merge calibrated logs; keep rows with finite F, D and I (and F_ref_nT when every input
    has it).

    Parameters
    ----------
    logs : sequence of CalibratedLog, Table, dict of columns, or CSV path
        The calibrated surveys, one per file (each is one calibration in the heading model).
    use_heading : bool
        The heading column ``yaw_deg`` is wanted (GP with the heading-error model): when
        every input has it, it is returned and rows where it is not finite are dropped too.
        When False it is neither read nor filtered on.

    Returns
    -------
    dict
        lat_deg, lon_deg, F_nT, D_deg, I_deg, F_ref_nT (or None), yaw_deg (or None),
        file_index, group, names (one per input), n_dropped (rows dropped for non-finite values),
        and for the levelling time_s, is_tie, current_port_A, current_stbd_A, input_line_id and
        levelling_yaw_deg (each None unless every input has it; yaw_deg is None unless
        ``use_heading``).
    """
    if isinstance(logs, (str, os.PathLike, Table)):
        logs = [logs]
    if len(logs) == 0:
        raise MappingError("no calibrated logs to map")
    parts, names = [], []
    for k, item in enumerate(logs):
        t, name = _as_table(item, k)
        missing = [c for c in VALUE_COLUMNS if c not in t]
        if missing:
            raise LogFormatError(f"{name}: missing column(s) {', '.join(missing)}")
        t["file_index"] = np.full(len(t["lat_deg"]), k, float)
        parts.append(t)
        names.append(name)
    has_ref = all("F_ref_nT" in t for t in parts)
    has_line = all("line_id" in t for t in parts)
    has_yaw = all(HEADING_COLUMN in t for t in parts)
    extra = [c for c in LEVELLING_COLUMNS if all(c in t for t in parts)]
    cols = ["lat_deg", "lon_deg", *VALUE_COLUMNS, "file_index", *extra]
    cols += (["F_ref_nT"] if has_ref else []) + (["line_id"] if has_line else [])
    cols += [HEADING_COLUMN] if has_yaw else []
    out = {c: np.concatenate([t[c] for t in parts]) for c in cols}
    use_yaw = use_heading and has_yaw
    checked = [*VALUE_COLUMNS] + (["F_ref_nT"] if has_ref else []) + ([HEADING_COLUMN] if use_yaw else [])
    keep = np.ones(len(out["F_nT"]), bool)
    for c in checked:
        keep &= np.isfinite(out[c])
    if not keep.any():
        if use_yaw and np.isfinite(out[HEADING_COLUMN]).sum() == 0:
            raise MappingError(
                f"{', '.join(names)}: every {HEADING_COLUMN} is NaN and the GP's heading-error model "
                "needs it; pass --no-heading-model to map without that model"
            )
        raise MappingError(
            f"{', '.join(names)}: no row has finite {', '.join(checked[:-1])} and {checked[-1]}"
        )
    res: dict[str, Any] = {c: v[keep] for c, v in out.items()}
    res.setdefault("F_ref_nT", None)
    res.setdefault(HEADING_COLUMN, None)
    # the levelling's heading: the yaw whenever every input has it (non-finite values stand
    # for the course over ground there); the GP's heading-error model only when use_heading
    res["levelling_yaw_deg"] = res[HEADING_COLUMN]
    if not use_yaw:
        res[HEADING_COLUMN] = None
    for c in LEVELLING_COLUMNS:
        res.setdefault(c, None)
    if has_line:
        res["input_line_id"] = np.nan_to_num(res["line_id"], nan=-1.0).astype(int)
    # segmentation groups: the file, and the given line ids when every file has them
    group = res["file_index"].copy()
    if has_line:
        lid = np.nan_to_num(res.pop("line_id"), nan=-1.0)
        _u, inv = np.unique(np.column_stack([group, lid]), axis=0, return_inverse=True)
        group = inv.ravel().astype(float)
    res["group"] = group
    res["names"] = names
    res["n_dropped"] = int((~keep).sum())
    return res


def level_samples(s: dict, xy: Any, level: str, decorrugate: bool = False):
    """Level merged samples (:func:`load_samples` output, positions ``xy`` in UTM metres):
    :func:`asvsim.processing.leveling.level_survey` on F - F_ref (or F minus its median),
    with the given lines or a segmentation, yaw_deg (or the course over ground) as heading,
    time_s and the thruster currents when present. Returns the LevellingReport (its
    ``F_levelled_nT`` is of F - reference; subtract its ``correction_nT`` from F)."""
    from asvsim.processing.leveling import level_survey
    from asvsim.processing.lines import segment_lines

    ref = s["F_ref_nT"] if s["F_ref_nT"] is not None else float(np.median(s["F_nT"]))
    f = s["file_index"].astype(int)
    lines = segment_lines(xy, group=f, time_s=s["time_s"], is_tie=s["is_tie"])
    if s.get("input_line_id") is not None:  # the given lines, numbered over the merged files
        given = s["input_line_id"]
        _u, inv = np.unique(np.column_stack([f, given]), axis=0, return_inverse=True)
        lines["line_id"] = np.where(given >= 0, inv.ravel(), -1)
        lines["segment"] = np.where(given >= 0, "line", "turn")
        if s["is_tie"] is None:
            lines["is_tie"] = np.zeros(len(f), int)
    heading = s.get("levelling_yaw_deg")
    if heading is None or not np.all(np.isfinite(heading)):
        heading = (
            lines["course_deg"]
            if heading is None
            else np.where(np.isfinite(heading), heading, lines["course_deg"])
        )
    cur = None
    if s["current_port_A"] is not None and s["current_stbd_A"] is not None:
        cur = np.column_stack([s["current_port_A"], s["current_stbd_A"]])
    if level == "heading-current" and cur is None:
        raise MappingError("level 'heading-current' needs current_port_A and current_stbd_A in every input")
    if level == "drift" and s["time_s"] is None:
        raise MappingError("level 'drift' needs time_s in every input")
    report = level_survey(
        xy, s["F_nT"] - ref, f, level, time_s=s["time_s"], heading_deg=heading, lines=lines,
        currents_A=cur, decorrugate=decorrugate,
    )  # fmt: skip
    return report


def _subset(s: dict, keep: Any) -> dict:
    out = {}
    for k, v in s.items():
        out[k] = v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == keep.shape else v
    return out


def _check_options(method: str, level: str, kernel: str, utm_zone: int | None) -> None:
    from asvsim.mapping import GRIDDERS
    from asvsim.mapping.gp import KERNELS

    if method not in GRIDDERS:
        raise MappingError(f"method {method!r} unknown; allowed: {', '.join(GRIDDERS)}")
    if level not in LEVELS:
        raise MappingError(f"level {level!r} unknown; allowed: {', '.join(LEVELS)}")
    kernels = ("auto", *KERNELS)
    if kernel not in kernels:
        raise MappingError(f"kernel {kernel!r} unknown; allowed: {', '.join(kernels)}")
    if utm_zone is not None and not (isinstance(utm_zone, int) and 1 <= utm_zone <= 60):
        raise MappingError(f"utm_zone {utm_zone!r} must be an integer from 1 to 60")


def make_map(
    logs: Sequence[Any],
    method: str = "gp",
    resolution_m: float | None = None,
    level: str = DEFAULT_LEVEL,
    heading_model: bool | None = None,
    kernel: str = "auto",
    mask_distance_m: float | None = None,
    margin_m: float | None = None,
    utm_zone: int | None = None,
    cross_validation: bool = True,
    truth: Any = None,
    seed: int = 0,
    decorrugate: bool = False,
    drop_unchecked: bool = True,
    lines_only: bool = True,
) -> MapProduct:
    """Grid calibrated logs into an F/D/I map with uncertainty (see the module doc).

    Parameters
    ----------
    logs : sequence of CalibratedLog, Table or CSV path
        The calibrated surveys (one per file).
    method : {"gp", "linear", "spline"}
        Gridder (``asvsim.mapping.GRIDDERS``).
    resolution_m : float, optional
        Cell size in metres (default: about 200 cells along the longer side).
    level : one of :data:`LEVELS`
        Levelling model solved from the crossovers of the survey lines
        (:func:`asvsim.processing.leveling.level_survey`): ``none``, ``files`` (a constant per
        file), ``lines`` (per file plus per line), ``drift`` (constant plus drift in time per
        file), ``heading`` (a + b cos H + c sin H + d cos 2H + e sin 2H per file),
        ``heading-lines``, ``heading-current`` (heading plus thruster-current terms), or
        ``auto`` (the default, by the measurement in docs/processing.md): heading-current
        when every input has current_port_A and current_stbd_A, else heading.
    heading_model : bool, optional
        GP: model each file's calibration heading error (constant + two heading harmonics)
        as correlated sample error. Default: on for the GP, off (and refused) otherwise.
    kernel : {"auto", "se", "matern32", "matern52"}
        GP correlation family (auto: by marginal likelihood).
    mask_distance_m, margin_m : float, optional
        Mapped area around the track (default 0.5 x line spacing) and grid border.
    utm_zone : int, optional
        Force this UTM zone (default: the survey centre's).
    cross_validation : bool
        Also cross-validate the anomaly gridder (random, line and block folds).
    truth : xarray.Dataset or path, optional
        A truth grid: the metrics then hold the errors against it.
    seed : int
        Seed of subsamples and CV folds.
    decorrugate : bool
        After the levelling, decorrugate (:mod:`asvsim.processing.decorrugation`).
    drop_unchecked : bool
        Leave out of the map the samples of lines that no crossover checks (their correction
        is an extrapolation of their file's model; listed in the metrics).
    lines_only : bool
        Map the samples on survey lines and ties only, leaving out the turns (whose heading,
        roll and thruster load the levelling models fit least; aeromagnetic practice grids
        the lines only). Default True (measured in docs/processing.md).

    Returns
    -------
    MapProduct
    """
    from asvsim.mapping.effects import heading_effects
    from asvsim.mapping.evaluate import cross_validate, evaluate_map, truth_on_map_grid
    from asvsim.mapping.georef import georeference
    from asvsim.mapping.grid import course_over_ground_deg, segment_lines
    from asvsim.mapping.product import build_map

    t0 = time.perf_counter()
    if heading_model is None:
        heading_model = method == "gp"
    _check_options(method, level, kernel, utm_zone)
    if heading_model and method != "gp":
        raise MappingError(f"the heading-error model needs method 'gp', not {method!r}")
    s = load_samples(logs, use_heading=heading_model)
    if isinstance(truth, (str, os.PathLike)):
        truth = read_grid(truth)
    e, n, utm = georeference(s["lat_deg"], s["lon_deg"], utm_zone)
    xy = np.column_stack([e, n])
    report = level_samples(s, xy, level, decorrugate=decorrugate)
    s["F_nT"] = s["F_nT"] - report.correction_nT
    s["F_levelled_nT"] = s["F_nT"]
    s["levelling_correction_nT"] = report.correction_nT
    s.update({k: report.lines[k] for k in ("line_id", "is_tie")})  # "segment" stays the gridder's
    keep = np.ones(len(e), bool)
    if drop_unchecked and level != "none":
        keep &= report.checked
    if lines_only:
        keep &= np.asarray(report.lines["line_id"]) >= 0
    n_left_out = int((~keep).sum()) if keep.any() else 0
    if keep.any() and not keep.all():
        s = _subset(s, keep)
        e, n, xy = e[keep], n[keep], xy[keep]
    seg = segment_lines(xy, group=s["group"])
    params: dict[str, Any] = {"rng": seed} if method in ("gp", "spline") else {}
    if method == "gp":
        params["kernel"] = kernel
    heading, heading_source = s[HEADING_COLUMN], HEADING_COLUMN
    if not heading_model:
        heading, heading_source = None, None
    elif heading is None:
        heading = course_over_ground_deg(xy, s["file_index"])
        heading_source = "course over ground"
    ds, gridders = build_map(
        e, n, s["F_nT"], s["D_deg"], s["I_deg"], utm=utm, F_ref_nT=s["F_ref_nT"],
        resolution_m=resolution_m, margin_m=margin_m, mask_distance_m=mask_distance_m,
        method=method, gridder_params=params, segments=seg, group=s["file_index"],
        heading_deg=heading, return_gridders=True,
    )  # fmt: skip
    t_map = time.perf_counter() - t0
    metrics: dict[str, Any] = {
        "method": method,
        "inputs": list(s["names"]),
        "n_samples": int(len(e)),
        "n_dropped_nonfinite": s["n_dropped"],
        "n_left_out": {
            "samples": n_left_out,
            "unchecked_lines": bool(drop_unchecked and level != "none"),
            "turns": bool(lines_only),
        },  # fmt: skip
        "utm": {"zone": utm.zone, "north": utm.north, "epsg": utm.crs.to_epsg()},
        "convergence_deg_centre": ds.attrs["convergence_deg"],
        "convergence_deg_range": [
            float(ds["grid_convergence_deg"].min()),
            float(ds["grid_convergence_deg"].max()),
        ],
        "anomaly_reference": ds.attrs["anomaly_reference"],
        "leveling": report.to_dict(),
        "crossover_rms_nT": {st["step"]: st["rms_nT"] for st in report.steps},
        "heading_error_model": (
            {"heading_source": heading_source, "per": "input file"} if heading_model else None
        ),
        "kernel": kernel if method == "gp" else None,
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
    if cross_validation:
        ref = s["F_ref_nT"] if s["F_ref_nT"] is not None else float(np.median(s["F_nT"]))
        metrics["cross_validation_F"] = cross_validate(
            gridders["anomaly"], xy, s["F_nT"] - ref, seg, spacing, np.random.default_rng(seed),
            unit="nT", effects=heading_effects(heading, s["file_index"]) if heading_model else None,
        )  # fmt: skip
    truth_F = None
    if truth is not None:
        metrics["truth"] = evaluate_map(ds, truth, xy)
        truth_F = truth_on_map_grid(ds, truth, "F_nT")
    metrics["total_time_s"] = time.perf_counter() - t0
    samples = {**s, "easting_m": e, "northing_m": n, "segment": seg}
    return MapProduct(ds, gridders, metrics, samples, truth_F)


def grid(
    logs: Sequence[Any],
    method: str = "gp",
    resolution_m: float | None = None,
    level: str = DEFAULT_LEVEL,
    heading_model: bool | None = None,
    **options: Any,
):
    """Grid calibrated logs into F/D/I maps with uncertainty; returns the ``xarray.Dataset``.

    The same as :func:`make_map` (which also returns the gridders and metrics) without the
    cross-validation unless ``cross_validation=True`` is passed. Variables: ``F_nT``,
    ``F_std_nT``, ``anomaly_nT``, ``F_ref_nT``, ``D_deg``, ``D_std_deg``, ``I_deg``,
    ``I_std_deg``, ``mask``, ``distance_to_track_m``, ``grid_convergence_deg``, ``lat_deg``,
    ``lon_deg`` on dims ``(northing_m, easting_m)``, and ``crs`` (the UTM CRS, CF form).

    Examples
    --------
    >>> ds = asvsim.grid([cal.transform(log)])          # doctest: +SKIP
    >>> ds["F_nT"].plot()                                 # doctest: +SKIP
    """
    options.setdefault("cross_validation", False)
    return make_map(logs, method, resolution_m, level, heading_model, **options).dataset


#: The files :func:`write_map_product` writes, relative to its folder.
#: The map's F error against the truth grid, drawn when the map was made with one.
ERROR_FIGURE = "error.png"
MAP_FILES = ("map.nc", "map_metrics.json", "levelling.json", "figures/track_map.png", "figures/map.png")


def write_map_product(product: MapProduct, out_dir: str | os.PathLike) -> list:
    """Write what ``asvsim map`` writes (:data:`MAP_FILES`): everything is written into a
    temporary folder inside ``out_dir`` first, then moved into place, so a failure leaves
    ``out_dir`` as it was.

    Returns
    -------
    list of pathlib.Path
    """
    import shutil
    import tempfile
    from pathlib import Path

    from asvsim.data import write_grid
    from asvsim.io import write_json
    from asvsim.mapping.figures import error_figure, map_figure, track_map_figure

    s = product.samples
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".map-", dir=out))
    try:
        write_grid(product.dataset, tmp / "map.nc")
        write_json(tmp / "map_metrics.json", product.metrics)
        write_json(tmp / "levelling.json", product.metrics["leveling"])
        track_map_figure(tmp / "figures" / "track_map.png", s["easting_m"], s["northing_m"], s["F_nT"])
        xy = np.column_stack([s["easting_m"], s["northing_m"]])
        map_figure(tmp / "figures" / "map.png", product.dataset, xy)
        files = list(MAP_FILES)
        if product.truth_F_nT is not None:
            error_figure(tmp / "figures" / ERROR_FIGURE, product.dataset, product.truth_F_nT, xy)
            files.append(f"figures/{ERROR_FIGURE}")
        (out / "figures").mkdir(exist_ok=True)
        for rel in files:
            os.replace(tmp / rel, out / rel)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return [out / rel for rel in files]
