"""Joint calibration and mapping (beyond the seed).

A strong local anomaly under the calibration data is imprinted on a reference-aided fit as
a bias, most of all when it is sampled mostly on some headings. ``joint`` alternates:

1. calibrate with :class:`~asvsim.calibration.affine.AffineCalibrator`;
2. map the total-field anomaly ``dF = |m_cal| - F_ref`` along the track with a gridder
   (fitted on at most ``max_map_samples`` samples taken at a regular stride, predicted at
   every sample);
3. remove the anomaly's mean over the samples (a uniform offset over the whole site is not
   observable: it is indistinguishable from a scale of the calibration, and is assigned to
   the core field);
4. per sample, adjust the reference along its own direction by the mapped anomaly,
   ``B_ref,i = B_ref (1 + a_i / F_ref)``. A total-field anomaly measures the anomaly vector's
   projection on the core-field direction; its perpendicular part is invisible in F and is
   left at zero;
5. refit with ``r_i = R_i^T B_ref,i`` and repeat until the RMS change of the mapped anomaly
   between iterations is below ``tol * F_ref`` (or ``max_iter`` is reached, with a warning).

The gridder is injected: ``gridder_factory()`` returns an object with
``fit(xy (n, 2) m, values (n,)) -> self`` and ``predict(xy (m, 2), return_std=False)``
returning the mean (or ``(mean, std)``). Positions are UTM easting/northing relative to the
survey's mean position. The default factory is ``asvsim.mapping.GRIDDERS["gp"]``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.calibration.affine import AffineCalibrator
from asvsim.calibration.base import FitData, utm_coordinates
from asvsim.calibration.diagnostics import (
    DEFAULT_RIDGE_FACTOR,
    DEFAULT_WEAK_SPREAD_FACTOR,
    Observability,
    warn,
)
from asvsim.errors import CalibrationError

#: Default convergence tolerance: RMS map change relative to F_ref (1e-5 ~ 0.5 nT).
DEFAULT_TOL = 1e-5
DEFAULT_MAX_ITER = 10
DEFAULT_MAX_MAP_SAMPLES = 4000


def default_gridder_factory() -> Any:
    """A fresh Gaussian-process gridder from :mod:`asvsim.mapping` (imported lazily)."""
    try:
        from asvsim.mapping import GRIDDERS

        return GRIDDERS["gp"]()
    except (ImportError, KeyError) as exc:
        raise CalibrationError(
            f"method 'joint' needs the gridder asvsim.mapping.GRIDDERS['gp'], unavailable: {exc}"
        ) from None


def _predict_mean(gridder: Any, xy: NDArray) -> NDArray:
    out = gridder.predict(xy)
    if isinstance(out, tuple):
        out = out[0]
    out = np.asarray(out, float).reshape(-1)
    if out.shape != (len(xy),) or not np.all(np.isfinite(out)):
        raise CalibrationError(
            "joint: the gridder returned a prediction of the wrong shape or NaNs"
        )
    return out


def local_xy(lat_deg: NDArray, lon_deg: NDArray) -> NDArray:
    """UTM (easting, northing) of positions relative to their mean, metres, shape (n, 2)."""
    xy = np.column_stack(utm_coordinates(lat_deg, lon_deg))
    return xy - xy.mean(axis=0)


class JointCalibrator(AffineCalibrator):
    """Alternate affine calibration and anomaly mapping (see the module docstring).

    Parameters
    ----------
    use_currents, weak_spread_factor, ridge_factor
        As :class:`AffineCalibrator`.
    gridder_factory : callable or None
        Returns a fresh gridder (``fit``/``predict``); None: ``asvsim.mapping.GRIDDERS["gp"]``.
    tol : float
        Stop when the RMS change of the mapped anomaly is below ``tol * F_ref``.
    max_iter : int
        Maximum number of map-and-refit iterations.
    max_map_samples : int
        At most this many samples (regular stride) are given to the gridder.

    Notes
    -----
    Minimum coverage and excitation as ``affine`` (50 samples, 60 deg of heading).
    """

    name = "joint"

    def __init__(
        self,
        use_currents: bool | None = None,
        weak_spread_factor: float = DEFAULT_WEAK_SPREAD_FACTOR,
        ridge_factor: float = DEFAULT_RIDGE_FACTOR,
        gridder_factory: Callable[[], Any] | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = DEFAULT_MAX_ITER,
        max_map_samples: int = DEFAULT_MAX_MAP_SAMPLES,
    ) -> None:
        super().__init__(use_currents, weak_spread_factor, ridge_factor)
        self.gridder_factory = gridder_factory
        self.tol = tol
        self.max_iter = max_iter
        self.max_map_samples = max_map_samples

    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> Observability:
        if not (self.tol > 0 and int(self.max_iter) >= 1 and int(self.max_map_samples) >= 10):
            raise CalibrationError(
                f"joint: need tol > 0, max_iter >= 1, max_map_samples >= 10; got {self.tol}, "
                f"{self.max_iter}, {self.max_map_samples}"
            )
        factory = self.gridder_factory or default_gridder_factory
        F_ref = float(np.linalg.norm(data.reference))
        xy = local_xy(data.log.columns["lat_deg"], data.log.columns["lon_deg"])
        stride = max(1, int(np.ceil(len(xy) / int(self.max_map_samples))))
        sub = slice(None, None, stride)
        sol = self._solve(data, data.r, diag)
        anomaly = np.zeros(len(xy))
        history: list[float] = []
        converged = False
        for _ in range(int(self.max_iter)):
            cur = data.currents if sol.current_coeffs.shape[1] else None
            F = np.linalg.norm(self._apply(data.m, cur), axis=1)
            gridder = factory().fit(xy[sub], (F - F_ref)[sub])
            new = _predict_mean(gridder, xy)
            new -= np.median(new)
            change = float(np.sqrt(np.mean((new - anomaly) ** 2)))
            history.append(change)
            anomaly = new
            sol = self._solve(data, data.r * (1.0 + anomaly / F_ref)[:, None], diag)
            if change < self.tol * F_ref:
                converged = True
                break
        if not converged:
            warn(
                f"joint: the anomaly map still changed by {history[-1]:.3g} nT after "
                f"{len(history)} iterations (tolerance {self.tol * F_ref:.3g} nT)",
                warns,
            )
        self.anomaly_nT_ = anomaly
        self.n_iter_ = len(history)
        self.converged_ = converged
        diag["joint_iterations"] = len(history)
        diag["joint_map_change_nT"] = history
        diag["joint_converged"] = converged
        diag["joint_anomaly_rms_nT"] = float(np.sqrt(np.mean(anomaly**2)))
        return sol.observability

    def _reference_body(self, data: FitData) -> NDArray:
        F_ref = float(np.linalg.norm(data.reference))
        return data.r * (1.0 + self.anomaly_nT_ / F_ref)[:, None]

    def method_parameters(self) -> dict:
        """Affine parameters plus the iteration record."""
        out = super().method_parameters()
        out.update(
            {
                "iterations": self.n_iter_,
                "converged": self.converged_,
                "anomaly_rms_nT": float(np.sqrt(np.mean(self.anomaly_nT_**2))),
                "reference_adjustment": "along B_ref by the mapped total-field anomaly",
            }
        )
        return out
