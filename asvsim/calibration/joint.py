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

The plain alternation contracts slowly where the anomaly is strongly tied to heading (a few
per cent per sweep), so a change-based stop would halt far from the fixed point. The sweeps
are therefore accelerated (Anderson mixing of the last ``ANDERSON_DEPTH`` iterates, reset when
a residual grows), and the gridder's hyperparameters are learned on the first map and then
kept, so every sweep applies the same smoother.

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

#: Default convergence tolerance: RMS map change relative to F_ref (1e-6 ~ 0.05 nT): the
#: accelerated residuals are not monotone, so a looser stop can halt before the fixed point.
DEFAULT_TOL = 1e-6
DEFAULT_MAX_ITER = 25
#: Iterates mixed by the Anderson acceleration of the calibrate-map fixed point.
ANDERSON_DEPTH = 5
#: A residual this many times larger than the last one resets the acceleration.
ANDERSON_RESET_GROWTH = 2.0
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


def _anderson_step(xs: list[NDArray], gs: list[NDArray]) -> NDArray:
    """Next iterate of the fixed point x = G(x) by Anderson acceleration (type II).

    With residuals f_j = G(x_j) - x_j over the last iterates, the mixing weights minimise the
    norm of the combined residual; with one iterate this is the plain step x = G(x).
    """
    g = gs[-1]
    if len(xs) < 2:
        return g
    f = [gj - xj for xj, gj in zip(xs, gs, strict=True)]
    dF = np.column_stack([f[j + 1] - f[j] for j in range(len(f) - 1)])
    dG = np.column_stack([gs[j + 1] - gs[j] for j in range(len(gs) - 1)])
    gamma = np.linalg.lstsq(dF, f[-1], rcond=None)[0]
    return g - dG @ gamma


def _predict_mean(gridder: Any, xy: NDArray) -> NDArray:
    out = gridder.predict(xy)
    if isinstance(out, tuple):
        out = out[0]
    out = np.asarray(out, float).reshape(-1)
    if out.shape != (len(xy),) or not np.all(np.isfinite(out)):
        raise CalibrationError("joint: the gridder returned a prediction of the wrong shape or NaNs")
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
        hyper: list = []  # the gridder whose hyperparameters are kept after the first map

        def mapped(solution) -> NDArray:
            """One sweep G: calibrate -> F -> map the anomaly (median-free) at every sample."""
            cur = data.currents if solution.current_coeffs.shape[1] else None
            F = np.linalg.norm(self._apply(data.m, cur), axis=1)
            g = hyper[0].frozen() if hyper and hasattr(hyper[0], "frozen") else factory()
            g = g.fit(xy[sub], (F - F_ref)[sub])
            if not hyper:
                hyper.append(g)
            out = _predict_mean(g, xy)
            return out - np.median(out)

        anomaly = np.zeros(len(xy))
        history: list[float] = []
        converged = False
        xs: list[NDArray] = []
        gs: list[NDArray] = []
        for _ in range(int(self.max_iter)):
            g_val = mapped(sol)
            resid = g_val - anomaly
            change = float(np.sqrt(np.mean(resid**2)))
            if history and change > ANDERSON_RESET_GROWTH * history[-1]:
                xs, gs = [], []  # the extrapolation overshot: restart from plain iteration
            history.append(change)
            xs.append(anomaly)
            gs.append(g_val)
            if change < self.tol * F_ref:
                anomaly = g_val
                converged = True
                sol = self._solve(data, data.r * (1.0 + anomaly / F_ref)[:, None], diag)
                break
            anomaly = _anderson_step(xs[-ANDERSON_DEPTH - 1 :], gs[-ANDERSON_DEPTH - 1 :])
            sol = self._solve(data, data.r * (1.0 + anomaly / F_ref)[:, None], diag)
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
