"""Joint calibration and mapping (beyond the seed).

A strong local anomaly under the calibration data is imprinted on a reference-aided fit as
a bias, most of all when it is sampled mostly on some headings. ``joint`` alternates
calibration and mapping:

1. calibrate with :class:`~asvsim.calibration.affine.AffineCalibrator`;
2. map the total-field anomaly ``dF = |m_cal| - F_ref`` along the track with a gridder
   (fitted on at most ``max_map_samples`` samples taken at a regular stride, predicted at
   every sample);
3. remove the map's median over the samples (a uniform offset over the whole site is not
   observable: it is indistinguishable from a scale of the calibration, and is assigned to
   the core field; the median pins it to the quiet background of a local anomaly): ``a_i``;
4. refit with sample i weighted by ``w_i = sigma^2 / (sigma^2 + kappa a_i^2)`` (below) and
   repeat until the RMS change of the map between iterations is below ``tol * F_ref`` (or
   ``max_iter`` is reached, with a warning).

With ``adjust_reference=True`` the refit also uses the reference adjusted along its own
direction by the map, ``B_ref,i = B_ref (1 + a_i / F_ref)`` (the issue's first design: the
total-field map gives the anomaly vector's projection on the core field, its perpendicular
part is left at zero). That is not the default, because it was measured to be worse: a
gridder that follows the dense track data reproduces whatever is smooth along the track,
including the calibration's own heading-tied F error (on the benchmark anomaly case the
map error at the fixed point was -5 nT heading north, +2.7 nT heading south: exactly the
calibration error), so subtracting the map from the reference throws away the F
information of every sample, quiet or not, and leaves the calibration to the residual
components across the field, which carry the anomaly's unmodelled perpendicular part.

Why the weights: the anomaly's perpendicular part, of the order of ``|a_i|`` for a compact
source (the RMS ratio is 1.0 on the benchmark dipole), and its along-field part bias every
residual component of an anomalous sample; a quiet sample is unbiased in all three. The
refit therefore counts ``kappa a_i^2`` as extra error variance of sample i beside the noise
``sigma^2``: ``sigma`` is the robust (median-absolute-deviation) scale of the plain affine
fit's residual components, computed once, so it is the noise of the quiet bulk of the
survey, not of its anomalous part; ``kappa`` is ``anomaly_weight_factor`` (1: the unmodelled
vector error as large as ``a_i``). On a quiet site the map is at the noise level, every
weight is close to 1 and joint equals ``affine``. The map is needed to find the anomalous
samples: the calibration error itself is attitude-dependent, so a robust fit on the
residuals alone cannot tell a heading-tied anomaly from it.

The model is a local anomaly on a quiet background (the median pin, the robust ``sigma``
and the weights lean on a quiet majority). When the map exceeds ``sigma`` on more than
``max_anomalous_fraction`` (default 1/3) of the samples, joint warns and returns the
``affine`` solution. Measured on synthetic box surveys (tests/synthetic_survey.py: 4 legs of
46 or 116 m flown round and round, a dipole 8-25 m deep, 8 or 20 m west of the northbound
leg, 200 nT peak; 20 cases): joint beat ``affine`` in every case up to a fraction of 0.30
but one (11.9 against 11.7 nT at 0.20, not caught), the success at 0.41 is lost to the
fallback, and every case at 0.46 or more ended worse than ``affine`` without it.

Cross-fitted maps (each block of the track predicted from the others) were measured as
well, in the reference-adjusting design, and were worse: a heading-tied calibration error is
the same on every pass over a place flown at the same heading, so leaving a pass out does
not decorrelate it and only loses map resolution (benchmark anomaly case, seed 11:
in-sample 7.6 nT, 4 time blocks 8.0 nT, 8 blocks 10.0 nT).

The alternation can contract slowly (a few per cent per sweep in the reference-adjusting
design where the anomaly is strongly tied to heading), so a change-based stop would halt far
from the fixed point. The sweeps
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
from asvsim.calibration.base import SIGMA_FLOOR_REL, FitData
from asvsim.calibration.diagnostics import (
    DEFAULT_RIDGE_FACTOR,
    DEFAULT_WEAK_SPREAD_FACTOR,
    Observability,
    robust_scale,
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
#: Error variance of a sample's refit per unit of its squared mapped anomaly (the
#: perpendicular part of the anomaly vector taken as large as the total-field anomaly).
DEFAULT_ANOMALY_WEIGHT_FACTOR = 1.0
#: Largest fraction of the samples on which the mapped anomaly may exceed the robust noise
#: scale before joint's model (a local anomaly on a quiet background) is taken as violated
#: and the affine solution is returned instead (see the module docstring for the
#: measurements behind it).
DEFAULT_MAX_ANOMALOUS_FRACTION = 1.0 / 3.0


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
    from asvsim.geo import UTMProjection

    xy = np.column_stack(UTMProjection.for_points(lat_deg, lon_deg).forward(lat_deg, lon_deg))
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
    anomaly_weight_factor : float
        ``kappa`` of the refit weights ``sigma^2 / (sigma^2 + kappa a_i^2)`` (>= 0; 0: all
        samples weigh the same: ``affine`` itself, or with ``adjust_reference`` the plain
        reference-adjusting alternation).
    max_anomalous_fraction : float
        When the mapped anomaly exceeds the robust noise scale on more than this fraction of
        the samples, joint warns and returns the ``affine`` solution (1 disables).
    adjust_reference : bool
        Also remove the mapped anomaly from the reference, along its direction (the issue's
        first design; measured worse, see the module docstring). False (default): the map
        only sets the weights.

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
        anomaly_weight_factor: float = DEFAULT_ANOMALY_WEIGHT_FACTOR,
        max_anomalous_fraction: float = DEFAULT_MAX_ANOMALOUS_FRACTION,
        adjust_reference: bool = False,
    ) -> None:
        super().__init__(use_currents, weak_spread_factor, ridge_factor)
        self.gridder_factory = gridder_factory
        self.tol = tol
        self.max_iter = max_iter
        self.max_map_samples = max_map_samples
        self.anomaly_weight_factor = anomaly_weight_factor
        self.max_anomalous_fraction = max_anomalous_fraction
        self.adjust_reference = adjust_reference

    def _validate_params(self) -> None:
        super()._validate_params()
        if not (
            self.tol > 0
            and int(self.max_iter) >= 1
            and int(self.max_map_samples) >= 10
            and self.anomaly_weight_factor >= 0
            and 0 < self.max_anomalous_fraction <= 1
        ):
            raise CalibrationError(
                "joint: need tol > 0, max_iter >= 1, max_map_samples >= 10, "
                "anomaly_weight_factor >= 0, 0 < max_anomalous_fraction <= 1; got "
                f"{self.tol}, {self.max_iter}, {self.max_map_samples}, "
                f"{self.anomaly_weight_factor}, {self.max_anomalous_fraction}"
            )
        if not isinstance(self.adjust_reference, bool):
            raise CalibrationError(
                f"joint: adjust_reference must be true or false, got {self.adjust_reference!r}"
            )
        if self.gridder_factory is not None and not callable(self.gridder_factory):
            raise CalibrationError("joint: gridder_factory must be a callable returning a gridder, or None")

    def _weights(self, anomaly: NDArray, sigma_nT: float) -> NDArray | None:
        """Refit weights ``sigma^2 / (sigma^2 + kappa a^2)`` (None when kappa is 0)."""
        kappa = float(self.anomaly_weight_factor)
        if kappa == 0:
            return None
        return sigma_nT**2 / (sigma_nT**2 + kappa * anomaly**2)

    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> Observability:
        factory = self.gridder_factory or default_gridder_factory
        F_ref = float(np.linalg.norm(data.reference))
        xy = local_xy(data.log.columns["lat_deg"], data.log.columns["lon_deg"])
        stride = max(1, int(np.ceil(len(xy) / int(self.max_map_samples))))
        sub = slice(None, None, stride)
        sol = self._solve(data, data.r, diag)
        cur0 = data.currents if sol.current_coeffs.shape[1] else None
        sigma_w = max(robust_scale(self._apply(data.m, cur0) - data.r), SIGMA_FLOOR_REL * F_ref)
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
                sol = self._refit(data, anomaly, sigma_w, diag)
                break
            anomaly = _anderson_step(xs[-ANDERSON_DEPTH - 1 :], gs[-ANDERSON_DEPTH - 1 :])
            sol = self._refit(data, anomaly, sigma_w, diag)
        if not converged:
            warn(
                f"joint: the anomaly map still changed by {history[-1]:.3g} nT after "
                f"{len(history)} iterations (tolerance {self.tol * F_ref:.3g} nT)",
                warns,
            )
        self.n_iter_ = len(history)
        self.converged_ = converged
        diag["joint_iterations"] = len(history)
        diag["joint_map_change_nT"] = history
        diag["joint_converged"] = converged
        diag["joint_anomaly_rms_nT"] = float(np.sqrt(np.mean(anomaly**2)))
        diag["joint_weight_sigma_nT"] = float(sigma_w)
        frac = float(np.mean(np.abs(anomaly) > sigma_w))
        diag["joint_anomalous_fraction"] = frac
        self.fell_back_ = frac > self.max_anomalous_fraction
        diag["joint_fell_back_to_affine"] = self.fell_back_
        if self.fell_back_:
            warn(
                f"joint: the mapped anomaly exceeds the {sigma_w:.3g} nT noise scale on "
                f"{100 * frac:.0f} % of the samples (limit {100 * self.max_anomalous_fraction:.0f} "
                "%): the survey is not a local anomaly on a quiet background, and the weights "
                "need a quiet majority of samples; returning the affine solution",
                warns,
            )
            anomaly = np.zeros(len(anomaly))
            sol = self._solve(data, data.r, diag)
        self.anomaly_nT_ = anomaly
        w = self._weights(anomaly, sigma_w)
        self.weights_ = np.ones(len(anomaly)) if w is None else w
        diag["joint_min_weight"] = float(self.weights_.min())
        return sol.observability

    def _reference(self, data: FitData, anomaly: NDArray) -> NDArray:
        """Body-frame reference of the refit: ``r_i`` scaled along itself by the mapped
        ``anomaly`` (n,) nT when ``adjust_reference``, else ``r_i`` itself."""
        if not self.adjust_reference:
            return data.r
        F_ref = float(np.linalg.norm(data.reference))
        return data.r * (1.0 + anomaly / F_ref)[:, None]

    def _refit(self, data: FitData, anomaly: NDArray, sigma_nT: float, diag: dict):
        """Affine refit against :meth:`_reference`, weighted by :meth:`_weights`."""
        return self._solve(data, self._reference(data, anomaly), diag, self._weights(anomaly, sigma_nT))

    def _reference_body(self, data: FitData) -> NDArray:
        return self._reference(data, self.anomaly_nT_)

    def method_parameters(self) -> dict:
        """Affine parameters plus the iteration record."""
        out = super().method_parameters()
        out.update(
            {
                "iterations": self.n_iter_,
                "converged": self.converged_,
                "fell_back_to_affine": self.fell_back_,
                "anomaly_rms_nT": float(np.sqrt(np.mean(self.anomaly_nT_**2))),
                "reference_adjustment": (
                    "along B_ref by the mapped total-field anomaly" if self.adjust_reference else "none"
                ),
                "anomaly_weight_factor": float(self.anomaly_weight_factor),
                "weight_sigma_nT": self.diagnostics_["joint_weight_sigma_nT"],
                "min_weight": self.diagnostics_["joint_min_weight"],
            }
        )
        return out
