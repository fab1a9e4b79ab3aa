"""Baseline gridders beside the GP: linear (Delaunay) interpolation and a thin-plate spline.

Both follow the gridder interface of :class:`asvsim.mapping.gp.GPGridder`
(``fit(xy, values) -> self``, ``predict(xy, return_std=False)``) but have no error model:
with ``return_std=True`` they return a standard deviation of NaN everywhere.

Samples at (numerically) identical positions are averaged before either fit, since both
interpolants need distinct nodes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import LinearNDInterpolator, RBFInterpolator
from scipy.spatial import QhullError

from asvsim.errors import MappingError
from asvsim.mapping.gp import _check_xy, check_samples, thin_by_cells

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


def _dedupe(xy: NDArray, v: NDArray) -> tuple[NDArray, NDArray]:
    xy_c, v_c, _cnt = thin_by_cells(xy, v, DUPLICATE_TOLERANCE_M)
    return xy_c, v_c


class _Baseline:
    _PARAMS: tuple[str, ...] = ()

    def get_params(self) -> dict:
        """Constructor parameters (cheap, scikit-learn style)."""
        return {k: getattr(self, k) for k in self._PARAMS}

    def _with_std(self, mean: NDArray, return_std: bool):
        return (mean, np.full(mean.shape, np.nan)) if return_std else mean


class LinearGridder(_Baseline):
    """Piecewise-linear interpolation on the Delaunay triangulation (scipy ``griddata``).

    Outside the convex hull of the samples the prediction is NaN; ``std`` is NaN.
    """

    _PARAMS = ()

    def fit(self, xy: ArrayLike, values: ArrayLike) -> LinearGridder:
        """Triangulate the samples; see :meth:`GPGridder.fit` for the arguments."""
        xy, v = check_samples(xy, values, 3)
        xy, v = _dedupe(xy, v)
        self.origin_ = xy.mean(0)
        try:
            self._interp = LinearNDInterpolator(xy - self.origin_, v)
        except QhullError:
            raise MappingError("linear gridding needs samples that are not all on one line") from None
        self.n_train_ = int(v.size)
        return self

    def predict(self, xy: ArrayLike, return_std: bool = False):
        """Interpolated values (NaN outside the hull); std NaN when asked."""
        if not hasattr(self, "_interp"):
            raise MappingError("LinearGridder.predict called before fit")
        return self._with_std(np.asarray(self._interp(_check_xy(xy) - self.origin_), float), return_std)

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
    """

    _PARAMS = ("smoothing", "neighbors", "rng")

    def __init__(
        self,
        smoothing: float | None = None,
        neighbors: int | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        self.smoothing = smoothing
        self.neighbors = neighbors
        self.rng = rng

    def _make(self, X: NDArray, v: NDArray, smoothing: float) -> RBFInterpolator:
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

    def _choose_smoothing(self, X: NDArray, v: NDArray) -> float:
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
                pred = RBFInterpolator(X[train], v[train], kernel="thin_plate_spline", smoothing=s)(X[test])
            except (np.linalg.LinAlgError, ValueError):
                continue
            err = float(np.mean((pred - v[test]) ** 2))
            if err < best_err:
                best, best_err = s, err
        return float(best)

    def fit(self, xy: ArrayLike, values: ArrayLike) -> SplineGridder:
        """Fit the spline; see :meth:`GPGridder.fit` for the arguments.

        Dense track data are first averaged in square cells, the cell doubling until at most
        ``GLOBAL_SPLINE_MAX`` remain (unless ``neighbors`` is given): a local spline whose
        neighbourhood is a run of nearly collinear samples along one line is ill-conditioned
        across the line and overshoots wildly between lines.
        """
        xy, v = check_samples(xy, values, 3)
        xy, v = _dedupe(xy, v)
        self.cell_m_ = 0.0
        if self.neighbors is None and v.size > GLOBAL_SPLINE_MAX:
            cell = float(np.ptp(xy, axis=0).max()) / np.sqrt(GLOBAL_SPLINE_MAX)
            while True:
                xy_c, v_c, _ = thin_by_cells(xy, v, cell)
                if v_c.size <= GLOBAL_SPLINE_MAX:
                    break
                cell *= THIN_GROWTH
            xy, v, self.cell_m_ = xy_c, v_c, cell
        self.origin_ = xy.mean(0)
        self._scale = float(np.ptp(xy, axis=0).max())
        X = (xy - self.origin_) / self._scale
        if v.size < 4:
            raise MappingError(f"a thin-plate spline needs at least 4 distinct positions, got {v.size}")
        self.smoothing_ = self._choose_smoothing(X, v) if self.smoothing is None else float(self.smoothing)
        self._interp = self._make(X, v, self.smoothing_)
        self.n_train_ = int(v.size)
        return self

    def predict(self, xy: ArrayLike, return_std: bool = False):
        """Spline values; std NaN when asked."""
        if not hasattr(self, "_interp"):
            raise MappingError("SplineGridder.predict called before fit")
        X = (_check_xy(xy) - self.origin_) / self._scale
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
