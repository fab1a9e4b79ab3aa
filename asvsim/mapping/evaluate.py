"""Map accuracy against a truth grid, posterior coverage, and cross-validation three ways.

Truth errors are computed on cells inside the map's mask where both map and truth are
finite (the truth is interpolated linearly onto the map grid when the grids differ), and
also per band of distance to the nearest track sample. The default bands are the mask
distance times ``DISTANCE_BIN_FRACTIONS`` (0-25 %, 25-50 %, 50-75 %, 75-100 %).

Coverage is the fraction of those cells whose truth lies inside the central 68 % and
95 % posterior intervals, mean +- z * std with the exact normal quantiles
``z = Phi^-1(0.84)`` and ``Phi^-1(0.975)``.

Cross-validation (held-out samples against predictions from the rest) is reported three
ways, because on survey lines each misjudges the real map error (docs/mapping.md, "Cross-validation"):

* ``random_kfold``: K random folds of samples (neighbours on the same line stay in
  training: far too optimistic);
* ``spatial_blocks``: square blocks of side ``max(2 x line spacing, extent / 10)``
  assigned at random to K folds (whole areas held out: pessimistic);
* ``leave_one_line_out``: each survey line (a long straight segment, see
  :func:`asvsim.mapping.grid.segment_lines`) held out in turn, at most
  ``MAX_LINE_FOLDS`` lines drawn at random.

CV errors compare predictions with noisy samples, so they include the sample noise; for
the GP ``rmse_minus_noise`` subtracts the learned noise variance, and the coverage uses
``sqrt(std^2 + sigma_n^2)``, the map's std and the noise only. **With random effects this
coverage is too low by construction**: the map predicts the field without the effects, so
each held-out sample keeps its own heading error, which neither term contains (on a
two-track synthetic survey with 5 nT heading errors: 0.34 / 0.52 at 68 / 95 %). Adding
the effects' prior variance instead overshoots (0.98 / 1.00 there: the training samples
of the same track identify most of it); a sample-level predictive (field plus the
estimated effect, with their joint posterior) is not implemented. Judge the coverage of a
map with effects against a truth, not against these numbers. Hyperparameters stay at
the values learned on all data (``gridder.frozen()``), a slight optimism.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray
from scipy.stats import norm

from asvsim.errors import MappingError
from asvsim.mapping.effects import as_effects
from asvsim.mapping.grid import distance_to_track, grid_points, survey_lines

#: Posterior-interval levels and their normal quantiles.
COVERAGE_LEVELS = {"68": 0.68, "95": 0.95}
Z = {k: float(norm.ppf(0.5 + 0.5 * p)) for k, p in COVERAGE_LEVELS.items()}
#: Distance bands as fractions of the mask distance.
DISTANCE_BIN_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Standard-deviation variable of each mapped quantity.
STD_OF = {"F_nT": "F_std_nT", "anomaly_nT": "F_std_nT", "D_deg": "D_std_deg", "I_deg": "I_std_deg"}
ANGULAR = {"D_deg"}
#: Cross-validation settings.
N_FOLDS = 5
MAX_LINE_FOLDS = 20
BLOCK_SPACING_FACTOR = 2.0
BLOCK_EXTENT_FRACTION = 0.1
CV_MAX_SAMPLES = 20000


def _unit(name: str) -> str:
    return name.rsplit("_", 1)[-1]


def _stats(err: NDArray, unit: str) -> dict:
    if err.size == 0:
        return {
            "n_cells": 0,
            f"rmse_{unit}": float("nan"),
            f"mae_{unit}": float("nan"),
            f"max_abs_{unit}": float("nan"),
            f"bias_{unit}": float("nan"),
        }
    return {
        "n_cells": int(err.size),
        f"rmse_{unit}": float(np.sqrt(np.mean(err**2))),
        f"mae_{unit}": float(np.mean(np.abs(err))),
        f"max_abs_{unit}": float(np.max(np.abs(err))),
        f"bias_{unit}": float(np.mean(err)),
    }


def truth_on_map_grid(ds: xr.Dataset, truth: xr.Dataset, name: str) -> NDArray:
    """Truth variable ``name`` on the map's grid (linear interpolation when grids differ;
    NaN outside the truth grid)."""
    t = truth[name]
    same = (
        t.sizes.get("easting_m") == ds.sizes["easting_m"]
        and t.sizes.get("northing_m") == ds.sizes["northing_m"]
        and np.allclose(truth["easting_m"], ds["easting_m"])
        and np.allclose(truth["northing_m"], ds["northing_m"])
    )
    if not same:
        t = t.interp(easting_m=ds["easting_m"], northing_m=ds["northing_m"], method="linear")
    return np.asarray(t.transpose("northing_m", "easting_m").values, float)


def _check_crs(ds: xr.Dataset, truth: xr.Dataset) -> None:
    if "crs" in ds and "crs" in truth:
        a, b = ds["crs"].attrs.get("crs_wkt"), truth["crs"].attrs.get("crs_wkt")
        if a and b:
            from pyproj import CRS

            if not CRS.from_wkt(a).equals(CRS.from_wkt(b)):
                raise MappingError(
                    f"truth grid CRS ({CRS.from_wkt(b).name}) differs from the map CRS "
                    f"({CRS.from_wkt(a).name})"
                )


def evaluate_map(
    ds: xr.Dataset,
    truth_ds: xr.Dataset,
    track_xy: ArrayLike,
    distance_bins_m: ArrayLike | None = None,
    variables: tuple[str, ...] = ("F_nT", "anomaly_nT", "D_deg", "I_deg"),
) -> dict:
    """Errors of a map against a truth grid, masked, binned by distance, with coverage.

    Parameters
    ----------
    ds : xarray.Dataset
        A map from :func:`asvsim.mapping.build_map`.
    truth_ds : xarray.Dataset
        Truth grid with some of ``variables`` on easting_m / northing_m (same CRS).
    track_xy : array_like (n, 2)
        Sample positions (metres) for the distance bands.
    distance_bins_m : array_like or None
        Band edges in metres; None uses the mask distance times ``DISTANCE_BIN_FRACTIONS``.
    variables : tuple of str
        Variables to compare (those missing from either dataset are skipped).

    Returns
    -------
    dict
        Per variable: n_cells, rmse/mae/max_abs/bias with the unit suffix (``rmse_nT``,
        ``rmse_deg``), ``coverage_68`` and ``coverage_95`` when the map has a finite std,
        and ``by_distance`` (a list of bands with the same statistics).
    """
    _check_crs(ds, truth_ds)
    mask = ds["mask"].values.astype(bool)
    dist = distance_to_track(
        grid_points(ds["easting_m"].values, ds["northing_m"].values), np.asarray(track_xy, float)
    ).reshape(mask.shape)
    if distance_bins_m is None:
        edges = float(ds.attrs.get("mask_distance_m", np.nanmax(dist))) * np.asarray(DISTANCE_BIN_FRACTIONS)
    else:
        edges = np.asarray(distance_bins_m, float)
    out: dict = {"distance_bins_m": edges.tolist(), "z_68": Z["68"], "z_95": Z["95"]}
    for name in variables:
        if name not in ds or name not in truth_ds:
            continue
        unit = _unit(name)
        truth = truth_on_map_grid(ds, truth_ds, name)
        est = ds[name].values
        err = est - truth
        if name in ANGULAR:
            err = (err + 180.0) % 360.0 - 180.0
        ok = mask & np.isfinite(err)
        res = _stats(err[ok], unit)
        res["n_mask_cells"] = int(mask.sum())
        if name not in ANGULAR and ok.any():
            # a uniform offset over the site is unobservable from the survey alone (calibration
            # and levelling fix it against the reference model): report the errors without it
            centred = err[ok] - np.mean(err[ok])
            res[f"rmse_offset_removed_{unit}"] = float(np.sqrt(np.mean(centred**2)))
        std_name = STD_OF.get(name)
        if std_name in ds:
            sd = ds[std_name].values
            okc = ok & np.isfinite(sd) & (sd > 0)
            if okc.any():
                for k, z in Z.items():
                    res[f"coverage_{k}"] = float(np.mean(np.abs(err[okc]) <= z * sd[okc]))
                if name not in ANGULAR:
                    e0 = err[okc] - np.mean(err[okc])
                    for k, z in Z.items():
                        res[f"coverage_{k}_offset_removed"] = float(np.mean(np.abs(e0) <= z * sd[okc]))
                res[f"mean_std_{unit}"] = float(np.mean(sd[okc]))
        bands = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            sel = ok & (dist >= lo) & (dist < hi if hi < edges[-1] else dist <= hi)
            b = {"lo_m": float(lo), "hi_m": float(hi)}
            b.update(_stats(err[sel], unit))
            bands.append(b)
        res["by_distance"] = bands
        out[name] = res
    return out


# --------------------------------------------------------------------------- cross-validation
def _score(
    pred: NDArray, std: NDArray, held: NDArray, n_failed: int, y: NDArray, noise: float | None, unit: str
) -> dict:
    """Scores of the held-out samples (``held``) of one CV scheme (see :func:`_run_folds`)."""
    pred, std, y = pred[held], std[held], y[held]
    ok = np.isfinite(pred)
    e = pred[ok] - y[ok]
    res = {
        "n_held_out": int(y.size),
        "fraction_predicted": float(ok.mean()) if y.size else 0.0,
        "n_failed_folds": int(n_failed),
    }
    res.update({k: v for k, v in _stats(e, unit).items() if k != "n_cells"})
    if noise is not None and e.size:
        r2 = np.mean(e**2) - noise**2
        res[f"rmse_minus_noise_{unit}"] = float(np.sqrt(max(r2, 0.0)))
        s = np.sqrt(std[ok] ** 2 + noise**2)
        for k, z in Z.items():
            res[f"coverage_{k}"] = float(np.mean(np.abs(e) <= z * s))
    return res


def _run_folds(
    gridder, xy: NDArray, y: NDArray, folds: list[NDArray], effects=None
) -> tuple[NDArray, NDArray, NDArray, int]:
    """Refit the frozen gridder without each fold and predict it.

    Returns the predictions and the map's std at the held-out samples, the held-out mask
    and the number of folds whose fit failed.

    Raises
    ------
    MappingError
        When every fold that was tried failed (the first failure's message).
    """
    pred = np.full(y.size, np.nan)
    std = np.full(y.size, np.nan)
    held = np.zeros(y.size, bool)
    errors: list[str] = []
    tried = 0
    for test in folds:
        train = np.ones(y.size, bool)
        train[test] = False
        if train.sum() < 10 or test.size == 0:
            continue
        tried += 1
        g = gridder.frozen()
        try:
            if effects is None:
                g.fit(xy[train], y[train])
            else:
                g.fit(xy[train], y[train], effects=effects.take(np.flatnonzero(train)))
        except MappingError as exc:
            errors.append(str(exc))
            continue
        m, s = g.predict(xy[test], return_std=True)
        pred[test], std[test] = m, s
        held[test] = True
    if tried and len(errors) == tried:
        raise MappingError(f"cross-validation: every one of {tried} folds failed to fit: {errors[0]}")
    return pred, std, held, len(errors)


def cross_validate(
    gridder,
    xy: ArrayLike,
    values: ArrayLike,
    segments: ArrayLike,
    line_spacing_m: float | None,
    rng: np.random.Generator,
    unit: str = "nT",
    n_folds: int = N_FOLDS,
    max_line_folds: int = MAX_LINE_FOLDS,
    max_samples: int = CV_MAX_SAMPLES,
    effects=None,
) -> dict:
    """Cross-validation of a fitted gridder three ways (see the module docstring).

    Parameters
    ----------
    gridder : fitted gridder
        Its ``frozen()`` copy (learned hyperparameters fixed) is refitted on each fold.
    xy, values : array_like
        Samples (metres; units of the values), time order.
    segments : array_like of int
        Segment id of each sample (from :func:`asvsim.mapping.grid.segment_lines`).
    line_spacing_m : float or None
        Median line spacing, sets the block size.
    rng : numpy.random.Generator
        Fold assignment.
    unit : str
        Unit suffix of the error keys.
    max_samples : int
        Above this many samples every k-th sample is used (keeps the lines, thins along them).
    effects : asvsim.mapping.effects.Effects, array (n, p) or None
        The effects the gridder was fitted with, one row per sample (the GP refuses to
        cross-validate without the effects it learned).

    Returns
    -------
    dict
        ``random_kfold``, ``spatial_blocks``, ``leave_one_line_out``: each with n_held_out,
        fraction_predicted, rmse/mae/max_abs/bias, and for the GP rmse_minus_noise and
        coverage of the noisy held-out samples; plus the settings used.
    """
    xy = np.asarray(xy, float)
    y = np.asarray(values, float)
    seg = np.asarray(segments, int)
    fitted_effects = getattr(gridder, "effect_stds_nT_", None)
    if effects is None and fitted_effects:
        raise MappingError(
            "cross_validate: the gridder was fitted with random effects "
            f"({', '.join(fitted_effects)}); pass the same effects= (one row per sample)"
        )
    if effects is not None and np.shape(getattr(effects, "design", effects))[0] != y.size:
        raise MappingError(
            f"cross_validate: effects have {np.shape(getattr(effects, 'design', effects))[0]} rows "
            f"for {y.size} samples"
        )
    effects = as_effects(effects, y.size)
    stride = max(1, int(np.ceil(y.size / max_samples)))
    xy, y, seg = xy[::stride], y[::stride], seg[::stride]
    effects = None if effects is None else effects.take(np.arange(0, effects.design.shape[0], stride))
    noise = getattr(gridder, "noise_std_nT_", None)
    n = y.size
    out: dict = {"n_samples_used": int(n), "stride": stride, "n_folds": n_folds}

    perm = rng.permutation(n)
    folds = [perm[k::n_folds] for k in range(n_folds)]
    out["random_kfold"] = _score(*_run_folds(gridder, xy, y, folds, effects), y, noise, unit)

    extent = float(np.hypot(*np.ptp(xy, axis=0)))
    spacing = line_spacing_m if line_spacing_m and np.isfinite(line_spacing_m) else 0.0
    block = max(BLOCK_SPACING_FACTOR * spacing, BLOCK_EXTENT_FRACTION * extent)
    key = np.floor((xy - xy.min(0)) / block).astype(np.int64)
    _u, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    fold_of_block = rng.permutation(inv.max() + 1) % n_folds
    f = fold_of_block[inv]
    blocks = [np.flatnonzero(f == k) for k in range(n_folds)]
    out["spatial_blocks"] = _score(*_run_folds(gridder, xy, y, blocks, effects), y, noise, unit)
    out["spatial_blocks"]["block_size_m"] = block

    on = survey_lines(xy, seg)
    lines = np.unique(seg[on])
    if lines.size > max_line_folds:
        lines = np.sort(rng.choice(lines, size=max_line_folds, replace=False))
    line_folds = [np.flatnonzero(seg == k) for k in lines]
    out["leave_one_line_out"] = _score(*_run_folds(gridder, xy, y, line_folds, effects), y, noise, unit)
    out["leave_one_line_out"]["n_lines"] = int(lines.size)
    return out
