"""The gridder interface shared by every method of ``asvsim.mapping.GRIDDERS``.

A gridder is a scikit-learn estimator (:class:`asvsim.estimator.Estimator`: constructor
arguments stored unchanged, validated at the start of ``fit``, learned attributes ending in
``_``, :func:`sklearn.base.clone` gives an equal unfitted copy) with verde's methods:

* ``fit(coordinates, data, weights=None, effects=None) -> self``;
* ``predict(coordinates, return_std=False)``: the field (and its standard deviation; NaN
  for the gridders without an error model);
* ``grid(region=None, spacing=None, shape=None, data_name="value")``: an
  :class:`xarray.Dataset` on a regular grid;
* ``score(coordinates, data, weights=None)``: the coefficient of determination R^2.

Coordinates
-----------
As in verde, ``coordinates`` is a tuple ``(easting_m, northing_m)`` of arrays of one shape
(any shape: ``predict`` then returns arrays of that shape). For backward compatibility an
(n, 2) array (or list of ``[easting, northing]`` rows) is also accepted; only a *tuple* is
read as verde's coordinate pair, so a list ``[e, n]`` of two arrays is not.

Effects
-------
``effects`` are nuisance terms of the *samples* (not of the field): an
:class:`asvsim.mapping.effects.Effects` (a design matrix with variance groups, e.g. the
per-track heading error of :func:`~asvsim.mapping.effects.heading_effects`) or a plain
(n, p) design matrix ``H`` (one variance group). The model is ``data = field(x) + H beta +
noise``; every gridder estimates ``beta`` with the field and ``predict`` returns the field
without ``H beta``. How each gridder estimates ``beta`` is documented on its class.

Weights
-------
``weights`` are relative inverse error variances of the samples (as in verde), one finite
positive number per sample, scaled to mean 1 by ``fit``. Cell averages are weighted (the
cell's weight is the sum). The GP scales the noise variance of each sample by ``1 / w``
(``noise_std_nT_`` is that of a sample of weight 1); the spline scales its smoothing
alike; the linear interpolation passes through the data, so weights only weight the
averaging of coincident samples. ``score`` accepts weights (a weighted R^2, as verde's).
"""

from __future__ import annotations

import numbers
from abc import ABC, abstractmethod

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import AsvsimError, MappingError
from asvsim.estimator import Estimator, check_choice, check_range
from asvsim.geo import GRID_DIMS, cf_grid_coords
from asvsim.mapping.effects import Effects, as_effects
from asvsim.mapping.grid import MAX_GRID_CELLS, grid_points


def _check_xy(xy: ArrayLike, name: str = "xy") -> NDArray:
    a = np.asarray(xy, float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise MappingError(
            f"{name} must have shape (n, 2) (easting_m, northing_m), got {a.shape}; "
            "verde-style coordinates are a tuple (easting_m, northing_m)"
        )
    if not np.all(np.isfinite(a)):
        raise MappingError(f"{name} has {int((~np.isfinite(a)).any(1).sum())} non-finite position(s)")
    return a


def param_choice(owner: str, name: str, value, choices: tuple) -> None:
    """:func:`asvsim.estimator.check_choice` raising a :class:`MappingError`."""
    try:
        check_choice(owner, name, value, choices)
    except AsvsimError as exc:
        raise MappingError(str(exc)) from None


def param_number(
    owner: str, name: str, value, lo: float | None = None, lo_open: bool = False, integer: bool = False
) -> None:
    """One-line :class:`MappingError` unless ``value`` is a finite real (an integer with
    ``integer``) at least ``lo`` (above it with ``lo_open``); numpy scalars are accepted."""
    ok = isinstance(value, numbers.Integral if integer else numbers.Real) and not isinstance(
        value, (bool, np.bool_)
    )
    if not ok:
        kind = "an integer" if integer else "a finite number"
        raise MappingError(
            f"{owner}: {name}={value!r} must be {kind}"
            + ("" if lo is None else f" {'>' if lo_open else '>='} {lo:g}")
        )
    try:
        check_range(owner, name, float(value), lo, None, lo_open)
    except AsvsimError as exc:
        raise MappingError(str(exc)) from None


def as_points(coordinates: ArrayLike | tuple, name: str = "coordinates") -> tuple[NDArray, tuple[int, ...]]:
    """(n, 2) positions and the shape of the coordinate arrays (see the module doc).

    A tuple ``(easting_m, northing_m)`` of equally shaped arrays gives their shape; an (n, 2)
    array gives ``(n,)``.
    """
    if isinstance(coordinates, tuple):
        if len(coordinates) != 2:
            raise MappingError(
                f"{name} must be a tuple (easting_m, northing_m), got {len(coordinates)} arrays"
            )
        e, n = (np.asarray(c, float) for c in coordinates)
        if e.shape != n.shape:
            raise MappingError(f"{name}: easting_m {e.shape} and northing_m {n.shape} differ in shape")
        return _check_xy(np.column_stack([e.ravel(), n.ravel()]), name), e.shape
    xy = _check_xy(coordinates, name)
    return xy, (xy.shape[0],)


def check_samples(xy: ArrayLike, values: ArrayLike, min_samples: int) -> tuple[NDArray, NDArray]:
    """Validate training samples: shapes, finiteness, count and spatial spread.

    Raises
    ------
    MappingError
        With a one-line message naming the problem.
    """
    a = _check_xy(xy)
    v = np.asarray(values, float).ravel()
    if v.shape[0] != a.shape[0]:
        raise MappingError(f"{a.shape[0]} positions but {v.shape[0]} values")
    if not np.all(np.isfinite(v)):
        raise MappingError(f"values have {int((~np.isfinite(v)).sum())} non-finite entries; drop them first")
    if v.size < min_samples:
        raise MappingError(f"a map needs at least {min_samples} samples, got {v.size}")
    if np.ptp(a, axis=0).max() <= 0.0:
        raise MappingError("all samples sit at one position; a map needs spatial spread")
    return a, v


def thin_by_cells(
    xy: NDArray, values: NDArray, cell_m: float, extra: NDArray | None = None, weights: NDArray | None = None
) -> tuple[NDArray, ...]:
    """Average samples inside square cells of side ``cell_m``.

    With ``extra`` (n, p) columns (a random-effects design), their cell means are returned
    fourth: for a model linear in them the cell average stays exact. With ``weights`` the
    averages (centroid, value, extra) are weighted and the count is the sum of the weights.

    Returns
    -------
    xy_c : ndarray (k, 2)
        Centroid of the samples of each occupied cell.
    values_c : ndarray (k,)
        Their mean value.
    count : ndarray (k,)
        Samples per cell (the sum of their weights with ``weights``).
    """
    if not cell_m or cell_m <= 0:
        out = (xy, values, np.ones(len(values)) if weights is None else np.asarray(weights, float))
        return out if extra is None else (*out, extra)
    key = np.floor((xy - xy.min(0)) / cell_m).astype(np.int64)
    _u, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    k = cnt.size
    if weights is not None:
        w = np.asarray(weights, float)
        sw = np.bincount(inv, w, k)
        xy_c = (
            np.column_stack([np.bincount(inv, w * xy[:, 0], k), np.bincount(inv, w * xy[:, 1], k)])
            / sw[:, None]
        )
        out = (xy_c, np.bincount(inv, w * values, k) / sw, sw)
        if extra is None:
            return out
        he = np.column_stack([np.bincount(inv, w * extra[:, j], k) for j in range(extra.shape[1])])
        return (*out, he.reshape(k, extra.shape[1]) / sw[:, None])
    sx = np.bincount(inv, xy[:, 0], k)
    sy = np.bincount(inv, xy[:, 1], k)
    sv = np.bincount(inv, values, k)
    out = (np.column_stack([sx / cnt, sy / cnt]), sv / cnt, cnt.astype(float))
    if extra is None:
        return out
    he = np.column_stack([np.bincount(inv, extra[:, j], k) for j in range(extra.shape[1])])
    return (*out, he.reshape(k, extra.shape[1]) / cnt[:, None])


def check_weights(weights: ArrayLike | None, n: int) -> NDArray | None:
    """Sample weights (relative inverse error variances) scaled to mean 1, or None.

    Raises
    ------
    MappingError
        Unless one finite positive weight per sample.
    """
    if weights is None:
        return None
    if isinstance(weights, Effects):
        raise MappingError("fit's third argument is weights; pass effects= by keyword")
    w = np.asarray(weights, float).ravel()
    if w.shape != (n,) or not np.all(np.isfinite(w) & (w > 0)):
        raise MappingError(f"weights must be {n} finite positive numbers, one per sample")
    return w / w.mean()


def grid_axes(
    region: tuple[float, float, float, float], spacing: float | tuple[float, float] | None, shape
) -> tuple[NDArray, NDArray]:
    """1-D easting and northing node coordinates of a regular grid over ``region``.

    As verde's ``grid_coordinates`` (``adjust="spacing"``): the nodes span ``region =
    (west, east, south, north)`` edge to edge; exactly one of ``spacing`` (metres, one value
    or ``(north, east)``; adjusted to fit the region) and ``shape`` ``(n_north, n_east)``.
    """
    try:
        w, e, s, n = (float(v) for v in region)
    except (TypeError, ValueError):
        raise MappingError(f"region must be (west, east, south, north) in metres, got {region!r}") from None
    if not (np.isfinite([w, e, s, n]).all() and w <= e and s <= n):
        raise MappingError(
            "region must be finite (west, east, south, north) with west <= east and "
            f"south <= north, got {region!r}"
        )
    if (spacing is None) == (shape is None):
        raise MappingError("give exactly one of spacing= (metres) and shape= (n_north, n_east)")
    if shape is not None:
        ny, nx = (int(v) for v in np.broadcast_to(np.asarray(shape), 2))
        if min(nx, ny) < 1:
            raise MappingError(f"shape must be two positive integers (n_north, n_east), got {shape!r}")
    else:
        sy, sx = (float(v) for v in np.broadcast_to(np.asarray(spacing, float), 2))
        if not (np.isfinite([sx, sy]).all() and sx > 0 and sy > 0):
            raise MappingError(f"spacing must be positive metres, got {spacing!r}")
        nx, ny = int(round((e - w) / sx)) + 1, int(round((n - s) / sy)) + 1
    if nx * ny > MAX_GRID_CELLS:
        raise MappingError(f"a grid of {ny} x {nx} nodes exceeds {MAX_GRID_CELLS}; use a coarser spacing")
    return np.linspace(w, e, nx), np.linspace(s, n, ny)


class BaseGridder(Estimator, ABC):
    """Base class of the gridders (see the module doc for the interface).

    Subclasses implement ``_fit(xy, values, effects, weights)`` (positions (n, 2), values
    (n,), an :class:`Effects` or None, weights of mean 1 or None), ``_predict(xy,
    return_std)`` (returning ``(mean, std)``), ``frozen()`` and ``to_dict()``.
    """

    #: Fewest samples ``fit`` accepts.
    _min_samples = 3

    def _fitted_attribute(self) -> str:
        return "n_train_"

    def fit(
        self,
        coordinates: ArrayLike | tuple,
        data: ArrayLike,
        weights: ArrayLike | None = None,
        effects: Effects | ArrayLike | None = None,
    ) -> BaseGridder:
        """Fit the gridder to samples.

        Parameters
        ----------
        coordinates : tuple (easting_m, northing_m) of arrays, or array (n, 2)
            Sample positions in metres (see the module doc).
        data : array_like
            Sample values (nT for F or the anomaly; degrees for D, I), one per position.
        weights : array_like or None
            Relative weights of the samples (inverse error variances, scaled to mean 1; see
            the module doc and each gridder's class for what they do).
        effects : Effects, array_like (n, p) or None
            Nuisance effects of the samples (see the module doc); ``predict`` returns the
            field without them.

        Returns
        -------
        self
        """
        self._validate_params()
        xy, _shape = as_points(coordinates)
        xy, v = check_samples(xy, data, self._min_samples)
        w = check_weights(weights, v.size)
        eff = as_effects(effects, v.size)
        self.region_ = (
            float(xy[:, 0].min()), float(xy[:, 0].max()), float(xy[:, 1].min()), float(xy[:, 1].max())
        )  # fmt: skip
        self._fit(xy, v, eff, w)
        return self

    @abstractmethod
    def _fit(self, xy: NDArray, values: NDArray, effects: Effects | None, weights: NDArray | None) -> None:
        """Fit on validated (n, 2) positions, values, effects and weights; set the ``*_`` attributes."""

    @abstractmethod
    def _predict(self, xy: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        """Mean (and std, or None) at validated (m, 2) positions, the effects excluded."""

    def predict(
        self, coordinates: ArrayLike | tuple, return_std: bool = False
    ) -> NDArray | tuple[NDArray, NDArray]:
        """The field (without the effects) at query positions.

        Parameters
        ----------
        coordinates : tuple (easting_m, northing_m) of arrays, or array (m, 2)
            Query positions in metres, same frame as in ``fit``.
        return_std : bool
            Also return the standard deviation of the prediction (units of the values;
            NaN for gridders without an error model).

        Returns
        -------
        mean : ndarray, shaped as the coordinate arrays ((m,) for an (m, 2) array)
        std : ndarray of that shape, only when ``return_std``

        Raises
        ------
        NotFittedError
            Before ``fit``.
        """
        self._check_fitted()
        xy, shape = as_points(coordinates)
        mean, std = self._predict(xy, return_std)
        mean = np.asarray(mean, float).reshape(shape)
        if return_std:
            return mean, np.asarray(std, float).reshape(shape)
        return mean

    def grid(
        self,
        region: tuple[float, float, float, float] | None = None,
        spacing: float | tuple[float, float] | None = None,
        shape: tuple[int, int] | None = None,
        data_name: str = "value",
    ) -> xr.Dataset:
        """Predict on a regular grid.

        Parameters
        ----------
        region : (west, east, south, north) or None
            Metres; None is the bounding box of the fitted samples (``region_``).
        spacing : float or (north, east), optional
            Node spacing (metres; adjusted to fit the region, as verde does).
        shape : (n_north, n_east), optional
            Number of nodes instead of ``spacing`` (give exactly one).
        data_name : str
            Name of the predicted variable; its std is ``data_name + "_std"``.

        Returns
        -------
        xarray.Dataset
            Dims ``("northing_m", "easting_m")`` with 1-D coordinates; the nodes span the
            region edge to edge.
        """
        self._check_fitted()
        e, n = grid_axes(self.region_ if region is None else region, spacing, shape)
        mean, std = self.predict(grid_points(e, n), return_std=True)
        dims = GRID_DIMS
        return xr.Dataset(
            {
                data_name: (dims, mean.reshape(n.size, e.size)),
                f"{data_name}_std": (dims, std.reshape(n.size, e.size)),
            },
            coords=cf_grid_coords(e, n),
            attrs={"gridder": repr(self)},
        )

    def score(
        self, coordinates: ArrayLike | tuple, data: ArrayLike, weights: ArrayLike | None = None
    ) -> float:
        """Coefficient of determination R^2 of the prediction (verde's ``score``).

        ``1 - sum w (d - p)^2 / sum w (d - mean_w(d))^2``; 1 is a perfect prediction, 0
        that of the (weighted) mean. Positions predicted NaN (outside the linear
        interpolation's hull) are left out.
        """
        d = np.asarray(data, float).ravel()
        p = self.predict(coordinates).ravel()
        if p.shape != d.shape:
            raise MappingError(f"score: {p.size} positions but {d.size} data")
        w = np.ones(d.size) if weights is None else np.asarray(weights, float).ravel()
        if w.shape != d.shape or not np.all(np.isfinite(w) & (w >= 0)):
            raise MappingError("score: weights must be finite, >= 0, one per datum")
        ok = np.isfinite(p) & np.isfinite(d) & (w > 0)
        if not ok.any():
            raise MappingError("score: no finite prediction to score")
        d, p, w = d[ok], p[ok], w[ok]
        mean = np.average(d, weights=w)
        ss_tot = float(np.sum(w * (d - mean) ** 2))
        ss_res = float(np.sum(w * (d - p) ** 2))
        return 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")
