"""Baseline gridders beside the GP: linear (Delaunay) interpolation and a thin-plate spline.

Both follow the gridder interface of :mod:`asvsim.mapping.base` (``fit(coordinates, data,
weights=None, effects=None) -> self``, ``predict(coordinates, return_std=False)``,
``grid``, ``score``) but have no error model: with ``return_std=True`` they return a
standard deviation of NaN everywhere.

Samples at (numerically) identical positions are averaged before either fit, since both
interpolants need distinct nodes.

Effects
-------
With ``effects`` (design ``H``, model ``data = f(x) + H beta + noise``) both estimate
``beta`` jointly with a smooth field by a *partial thin-plate spline* (Wahba): ``f`` a
thin-plate spline with a linear polynomial, ``beta`` unpenalised but for a tiny ridge
(``EFFECTS_RIDGE``, which resolves the common constant of per-track offsets, confounded with
the field's own level, to zero). The spline's roughness penalty is what separates them: a
heading or per-track error makes the field rough where tracks cross, so it goes to
``H beta``. The fit uses samples averaged in cells (rows of ``H`` averaged alike, exact for
the linear model) until at most ``GLOBAL_SPLINE_MAX`` remain, and the spline's
``smoothing`` (0, interpolation, for the linear gridder or when the smoothing is chosen).
The gridder is then fitted as usual to ``data - H beta``; ``effects_coef_`` holds
``beta``. The GP instead models the effects as random effects (see
:mod:`asvsim.mapping.effects`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import LinearNDInterpolator, RBFInterpolator
from scipy.linalg import LinAlgError, solve
from scipy.spatial import QhullError
from scipy.spatial.distance import cdist

from asvsim.errors import MappingError
from asvsim.mapping.base import BaseGridder, param_number, thin_by_cells
from asvsim.mapping.effects import Effects

#: Positions closer than this are merged (metres).
DUPLICATE_TOLERANCE_M = 1e-3
#: Candidate spline smoothing values (scipy's ``smoothing``, on extent-scaled coordinates).
SMOOTHING_GRID = (0.0, 1e-3, 1e-2, 1e-1, 1.0, 10.0)
#: Samples used to choose the smoothing, and the fraction held out.
SMOOTHING_SUBSET = 1200
SMOOTHING_HOLDOUT = 0.2
#: Above this many nodes the spline uses local neighbourhoods instead of one global solve.
GLOBAL_SPLINE_MAX = 2000
SPLINE_NEIGHBORS = 64
# growth factor of the thinning cell while too many samples remain for a global spline
THIN_GROWTH = 1.25
#: Ridge on the effect coefficients of the partial spline (scaled units; see the module doc).
EFFECTS_RIDGE = 1e-6


def _average(xy: NDArray, v: NDArray, cell: float, H: NDArray | None, w: NDArray | None) -> tuple:
    """Cell averages ``(xy, v, H, w)`` (``H`` rows averaged alike; with weights ``w`` the
    averages are weighted and a cell's weight is their sum; None stays None)."""
    out = thin_by_cells(xy, v, cell, H, weights=w)
    return out[0], out[1], (None if H is None else out[3]), (None if w is None else out[2])


def _dedupe(xy: NDArray, v: NDArray, H: NDArray | None = None, w: NDArray | None = None) -> tuple:
    return _average(xy, v, DUPLICATE_TOLERANCE_M, H, w)


def _thin_to(
    xy: NDArray, v: NDArray, n_max: int, H: NDArray | None = None, w: NDArray | None = None
) -> tuple:
    """Average in square cells, the cell growing by ``THIN_GROWTH`` until at most ``n_max``
    remain; returns ``(xy, v, cell, H, w)`` (see :func:`_average`; cell 0 when none was
    needed)."""
    if v.size <= n_max:
        return xy, v, 0.0, H, w
    cell = float(np.ptp(xy, axis=0).max()) / np.sqrt(n_max)
    while True:
        out = _average(xy, v, cell, H, w)
        if out[1].size <= n_max:
            break
        cell *= THIN_GROWTH
    return out[0], out[1], cell, out[2], out[3]


def _tps(r: NDArray) -> NDArray:
    """The thin-plate kernel ``r^2 log r`` (scipy's ``thin_plate_spline``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r > 0, r * r * np.log(np.where(r > 0, r, 1.0)), 0.0)


def partial_spline_effects(
    xy: NDArray, v: NDArray, H: NDArray, smoothing: float = 0.0, w: NDArray | None = None
) -> NDArray:
    """Effect coefficients ``beta`` of ``v = f(x) + H beta + e`` with ``f`` a thin-plate
    spline (see the module doc).

    Solves ``(Phi + smoothing I) c + P a + H beta = v``, ``P^T c = 0``,
    ``H^T c = EFFECTS_RIDGE beta`` on at most ``GLOBAL_SPLINE_MAX`` cell averages
    (coordinates scaled by the extent, ``P = [1, x, y]``); with weights ``w`` the
    smoothing of each average is ``smoothing / w``.
    """
    X, y, _cell, Hc, wc = _thin_to(xy, v, GLOBAL_SPLINE_MAX, H, w)
    Z = (X - X.mean(0)) / float(np.ptp(X, axis=0).max())
    n, p = y.size, Hc.shape[1]
    P = np.column_stack([np.ones(n), Z])
    A = np.zeros((n + 3 + p, n + 3 + p))
    A[:n, :n] = _tps(cdist(Z, Z))
    A[np.arange(n), np.arange(n)] += smoothing if wc is None else smoothing / wc
    A[:n, n : n + 3], A[n : n + 3, :n] = P, P.T
    A[:n, n + 3 :], A[n + 3 :, :n] = Hc, Hc.T
    A[n + 3 :, n + 3 :] = -EFFECTS_RIDGE * np.eye(p)
    try:
        sol = solve(A, np.concatenate([y, np.zeros(3 + p)]), assume_a="sym", check_finite=False)
    except (LinAlgError, ValueError) as exc:
        raise MappingError(f"the effects could not be estimated with the field: {exc}") from None
    return sol[n + 3 :]


class _Baseline(BaseGridder):
    def _remove_effects(
        self, xy: NDArray, v: NDArray, effects: Effects | None, w: NDArray | None, smoothing: float
    ) -> tuple[NDArray, NDArray, NDArray | None]:
        """Deduplicated samples (positions, values, weights) with the estimated effects
        subtracted (see the module doc)."""
        if effects is None:
            self.effects_coef_ = np.zeros(0)
            xy, v, _H, w = _dedupe(xy, v, None, w)
            return xy, v, w
        xy, v, H, w = _dedupe(xy, v, effects.design, w)
        self.effects_coef_ = partial_spline_effects(xy, v, H, smoothing, w)
        return xy, v - H @ self.effects_coef_, w

    @staticmethod
    def _with_std(mean: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        return mean, (np.full(mean.shape, np.nan) if return_std else None)


class LinearGridder(_Baseline):
    """Piecewise-linear interpolation on the Delaunay triangulation (scipy ``griddata``).

    Outside the convex hull of the samples the prediction is NaN; ``std`` is NaN. It has no
    parameters. With ``effects`` the interpolated data are those minus the effects estimated
    by the partial thin-plate spline with smoothing 0 (see the module doc). The
    interpolant passes through the data, so ``weights`` only weight the averaging of
    coincident samples.
    """

    def _fit(self, xy: NDArray, v: NDArray, effects: Effects | None, weights: NDArray | None) -> None:
        """Triangulate the samples (see :meth:`BaseGridder.fit`)."""
        xy, v, _w = self._remove_effects(xy, v, effects, weights, 0.0)
        self.origin_ = xy.mean(0)
        try:
            self._interp = LinearNDInterpolator(xy - self.origin_, v)
        except QhullError:
            raise MappingError("linear gridding needs samples that are not all on one line") from None
        self.n_train_ = int(v.size)

    def _predict(self, xy: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        """Interpolated values (NaN outside the hull); std NaN when asked."""
        return self._with_std(np.asarray(self._interp(xy - self.origin_), float), return_std)

    def frozen(self) -> LinearGridder:
        """An unfitted copy (the linear gridder learns nothing)."""
        return LinearGridder()

    def to_dict(self) -> dict:
        """JSON-ready description."""
        return {"method": "linear", "n_train": getattr(self, "n_train_", None)}


class SplineGridder(_Baseline):
    """Thin-plate spline (scipy ``RBFInterpolator``, kernel ``thin_plate_spline``).

    Parameters
    ----------
    smoothing : float or None
        scipy's ``smoothing`` (coordinates are scaled by the survey extent first). None
        chooses it from ``SMOOTHING_GRID`` by a random hold-out on a subsample (random
        hold-out is optimistic on dense lines, so it leans to little smoothing).
    neighbors : int or None
        Local neighbourhood size; None is a global solve up to ``GLOBAL_SPLINE_MAX`` nodes
        and ``SPLINE_NEIGHBORS`` neighbours above.
    rng : numpy.random.Generator, int or None
        Randomness of the smoothing choice; None is seed 0.

    ``weights`` scale the smoothing of each sample (cell average) by ``1 / w`` (and weight
    the hold-out error of the smoothing choice); with a smoothing of 0 (interpolation) they
    only weight the cell averages.

    With ``effects`` the spline is fitted to the data minus the effects estimated by the
    partial thin-plate spline with ``smoothing`` (0 when it is chosen; see the module doc),
    and a chosen smoothing is chosen on those corrected data.
    """

    def __init__(
        self,
        smoothing: float | None = None,
        neighbors: int | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        self.smoothing = smoothing
        self.neighbors = neighbors
        self.rng = rng

    def _make(self, X: NDArray, v: NDArray, smoothing: float | NDArray) -> RBFInterpolator:
        nb = (
            self.neighbors
            if self.neighbors is not None
            else (None if v.size <= GLOBAL_SPLINE_MAX else SPLINE_NEIGHBORS)
        )
        if nb is not None and nb >= v.size:
            nb = None
        try:
            return RBFInterpolator(X, v, kernel="thin_plate_spline", smoothing=smoothing, neighbors=nb)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise MappingError(f"thin-plate spline fit failed: {exc}") from None

    def _choose_smoothing(self, X: NDArray, v: NDArray, w: NDArray | None = None) -> float:
        rng = (
            self.rng
            if isinstance(self.rng, np.random.Generator)
            else np.random.default_rng(0 if self.rng is None else self.rng)
        )
        idx = rng.permutation(v.size)[:SMOOTHING_SUBSET]
        n_out = max(1, int(SMOOTHING_HOLDOUT * idx.size))
        test, train = idx[:n_out], idx[n_out:]
        best, best_err = SMOOTHING_GRID[0], np.inf
        for s in SMOOTHING_GRID:
            try:
                st = s if w is None else s / w[train]
                pred = RBFInterpolator(X[train], v[train], kernel="thin_plate_spline", smoothing=st)(X[test])
            except (np.linalg.LinAlgError, ValueError):
                continue
            err = float(np.average((pred - v[test]) ** 2, weights=None if w is None else w[test]))
            if err < best_err:
                best, best_err = s, err
        return float(best)

    def _validate_params(self) -> None:
        o = "SplineGridder"
        if self.smoothing is not None:
            param_number(o, "smoothing", self.smoothing, 0.0)
        if self.neighbors is not None:
            param_number(o, "neighbors", self.neighbors, 1, integer=True)
        r = self.rng
        if r is not None and (
            isinstance(r, bool) or not isinstance(r, (np.random.Generator, int, np.integer))
        ):
            raise MappingError(f"{o}: rng={r!r} must be None, an integer seed or a numpy Generator")

    def _fit(self, xy: NDArray, v: NDArray, effects: Effects | None, weights: NDArray | None) -> None:
        """Fit the spline (see :meth:`BaseGridder.fit`).

        Dense track data are first averaged in square cells, the cell doubling until at most
        ``GLOBAL_SPLINE_MAX`` remain (unless ``neighbors`` is given): a local spline whose
        neighbourhood is a run of nearly collinear samples along one line is ill-conditioned
        across the line and overshoots wildly between lines.
        """
        s0 = 0.0 if self.smoothing is None else float(self.smoothing)
        xy, v, w = self._remove_effects(xy, v, effects, weights, s0)
        self.cell_m_ = 0.0
        if self.neighbors is None:
            xy, v, self.cell_m_, _H, w = _thin_to(xy, v, GLOBAL_SPLINE_MAX, None, w)
        self.origin_ = xy.mean(0)
        self._scale = float(np.ptp(xy, axis=0).max())
        X = (xy - self.origin_) / self._scale
        if v.size < 4:
            raise MappingError(f"a thin-plate spline needs at least 4 distinct positions, got {v.size}")
        self.smoothing_ = self._choose_smoothing(X, v, w) if self.smoothing is None else float(self.smoothing)
        self._interp = self._make(X, v, self.smoothing_ if w is None else self.smoothing_ / w)
        self.n_train_ = int(v.size)

    def _predict(self, xy: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        """Spline values; std NaN when asked."""
        X = (xy - self.origin_) / self._scale
        return self._with_std(np.asarray(self._interp(X), float), return_std)

    def frozen(self) -> SplineGridder:
        """An unfitted copy with the chosen smoothing fixed."""
        return SplineGridder(smoothing=self.smoothing_, neighbors=self.neighbors, rng=self.rng)

    def to_dict(self) -> dict:
        """JSON-ready description."""
        return {
            "method": "spline",
            "smoothing": getattr(self, "smoothing_", None),
            "n_train": getattr(self, "n_train_", None),
        }
