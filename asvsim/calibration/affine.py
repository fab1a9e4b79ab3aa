"""Attitude-aided affine least squares (docs/calibration.md, method 3).

Solve ``r_i ~ W m_i + k + G i_i`` for all samples at once, where ``r_i = R_i^T B_ref`` are
the virtual observations, ``m_i`` the raw readings and ``i_i`` the logged thruster currents
(the vessel-interference analogue of Tolles-Lawson). Twelve unknowns plus three per
current column. The field per ampere in the raw sensor frame is ``c = -W^-1 G``, so the map
reads ``m_cal = W (m - c i) + k``.

Regularisation toward ``W = I``, only where the motion does not excite: the problem is
solved on centred columns scaled to unit RMS (one common scale for the three magnetometer
columns). The plain fit gives the residual noise ``sigma`` (nT). A direction is weak when the
RMS spread of the readings along it is below ``weak_spread_factor * sigma``: what varies
there is mostly noise, and plain least squares would shrink ``W`` toward zero along it
(errors in variables). ONLY along weak directions a ridge of strength
``ridge_factor * n * sigma^2`` (nT^2, i.e. ``ridge_factor`` times the noise energy along one
direction) pulls ``W`` toward the identity and current terms toward zero; the prior then
weighs at least 0.9 at the threshold and ~1 on pure noise. Well-excited directions are not
penalised at all, so the fit reaches the sensor-noise floor (docs/calibration.md: keep any ridge
weak and scaled to the noise, not to the signal). Reported: ``ridge_nT2``,
``ridge_over_signal`` (its ratio to the largest signal energy) and the number of directions
it acted on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from asvsim.calibration.base import SIGMA_FLOOR_REL, Calibrator, FitData
from asvsim.calibration.diagnostics import (
    DEFAULT_RIDGE_FACTOR,
    DEFAULT_WEAK_SPREAD_FACTOR,
    Observability,
    observability,
)
from asvsim.errors import CalibrationError
from asvsim.estimator import check_range

#: Smallest |det W| accepted (a near-singular map would blow up the noise).
MIN_ABS_DET_W = 1e-6


@dataclass(frozen=True)
class AffineSolution:
    """Result of :func:`solve_affine`.

    Attributes
    ----------
    W : ndarray (3, 3)
    k : ndarray (3,) nT
    current_coeffs : ndarray (3, K) nT/A, raw sensor frame
    observability : Observability
    ridge_nT2 : float
        Ridge strength on the weak directions, ``ridge_factor n sigma^2`` (nT^2).
    n_penalised : int
        Number of eigen-directions the ridge acted on.
    """

    W: NDArray
    k: NDArray
    current_coeffs: NDArray
    observability: Observability
    ridge_nT2: float
    n_penalised: int


def solve_affine(
    m: NDArray,
    r: NDArray,
    currents: NDArray | None = None,
    weak_spread_factor: float = DEFAULT_WEAK_SPREAD_FACTOR,
    ridge_factor: float = DEFAULT_RIDGE_FACTOR,
    sigma_floor: float = 0.0,
    weights: NDArray | None = None,
) -> AffineSolution:
    """Weighted-ridge affine least squares ``r ~ W m + k + G i``.

    Parameters
    ----------
    m : ndarray (n, 3)
        Raw readings, nT.
    r : ndarray (n, 3)
        Body-frame reference vectors (virtual observations), nT.
    currents : ndarray (n, K) or None
        Thruster currents, A.
    weak_spread_factor : float
        Directions with a data spread below ``weak_spread_factor * sigma`` are weak.
    ridge_factor : float
        Ridge strength on the weak directions in units of ``n sigma^2``.
    sigma_floor : float
        Lower bound on the noise estimate, nT.
    weights : ndarray (n,) or None
        Per-sample weights (dimensionless, > 0; None: all 1). The problem becomes
        ``min sum_i w_i |r_i - W m_i - k - G i_i|^2``; the weights are normalised to a mean
        of 1, so ``sigma``, the spreads and the ridge keep their unweighted meaning.

    Returns
    -------
    AffineSolution
    """
    K = 0 if currents is None else currents.shape[1]
    w_row = None
    if weights is not None:
        weights = np.asarray(weights, float).reshape(-1)
        if weights.shape != (len(m),) or not np.all(np.isfinite(weights)) or not np.all(weights > 0):
            raise CalibrationError("affine fit: weights must be one finite positive value per sample")
        weights = weights / weights.mean()
        w_row = np.sqrt(weights)[:, None]
    m_mean, r_mean = np.average(m, axis=0, weights=weights), np.average(r, axis=0, weights=weights)
    cols = [m - m_mean]
    i_mean = np.zeros(K)
    if K:
        i_mean = np.average(currents, axis=0, weights=weights)
        cols.append(currents - i_mean)
    X = np.hstack(cols) if K else cols[0]
    Y = r - r_mean
    if w_row is not None:
        X, Y = w_row * X, w_row * Y
    obs, _ = observability(X, Y, weak_spread_factor, ridge_factor, sigma_floor)
    s, V, e = obs.scale, obs.eigenvectors, obs.eigenvalues
    rhs = (X / s).T @ Y
    theta0 = np.zeros((3 + K, 3))
    theta0[:3] = s[0] * np.eye(3)
    w = obs.weak.astype(float)
    lam = obs.ridge
    # (N + lam P) theta = rhs + lam P theta0, P = V diag(w) V^T, in the eigenbasis of N
    target = V.T @ rhs + lam * w[:, None] * (V.T @ theta0)
    denom = e + lam * w
    if np.any(denom <= 0):
        raise CalibrationError("affine fit: the readings do not vary along some direction")
    theta = (V @ (target / denom[:, None])) / s[:, None]
    W = theta[:3].T
    G = theta[3:].T
    if abs(np.linalg.det(W)) < MIN_ABS_DET_W:
        raise CalibrationError("affine fit: the estimated map is singular (det W ~ 0)")
    k = r_mean - W @ m_mean - G @ i_mean
    c = -np.linalg.solve(W, G) if K else np.zeros((3, 0))
    return AffineSolution(W, k, c, obs, obs.ridge_nT2, int(w.sum()))


class AffineCalibrator(Calibrator):
    """Attitude-aided affine least squares with optional thruster-current terms.

    Parameters
    ----------
    use_currents : bool or None
        None: use ``current_port_A``/``current_stbd_A`` when the log has them; True: require
        them; False: ignore them.
    weak_spread_factor : float
        A direction along which the readings spread less than ``weak_spread_factor`` times
        the residual noise is weak.
    ridge_factor : float
        Ridge strength on weak directions, in units of the noise energy ``n sigma^2``.

    Notes
    -----
    Minimum: 50 samples and 60 deg of heading coverage (with tilt excitation the problem is
    still well posed on a partial circle); a warning below 180 deg. No minimum tilt: without
    roll/pitch the plane-normal direction is weak, the ridge holds W there at the identity,
    and a warning says so.
    """

    name = "affine"
    min_samples = 50
    min_heading_coverage_deg = 60.0
    warn_heading_coverage_deg = 180.0
    uses_currents = True

    def __init__(
        self,
        use_currents: bool | None = None,
        weak_spread_factor: float = DEFAULT_WEAK_SPREAD_FACTOR,
        ridge_factor: float = DEFAULT_RIDGE_FACTOR,
    ) -> None:
        self.use_currents = use_currents
        self.weak_spread_factor = weak_spread_factor
        self.ridge_factor = ridge_factor

    def _validate_params(self) -> None:
        if self.use_currents not in (None, True, False):
            raise CalibrationError(f"use_currents must be None, True or False, got {self.use_currents!r}")
        for name in ("weak_spread_factor", "ridge_factor"):
            check_range(type(self).__name__, name, getattr(self, name), 0.0, None, lo_open=True)

    def _solve(self, data: FitData, r: NDArray, diag: dict, weights: NDArray | None = None) -> AffineSolution:
        """Solve against the body-frame reference ``r`` (n, 3) nT with optional per-sample
        ``weights`` (see :func:`solve_affine`) and record the fit on ``self``/``diag``."""
        sol = solve_affine(
            data.m,
            r,
            data.currents,
            self.weak_spread_factor,
            self.ridge_factor,
            SIGMA_FLOOR_REL * float(np.linalg.norm(data.reference)),
            weights,
        )
        self.W_, self.k_, self.current_coeffs_ = sol.W, sol.k, sol.current_coeffs
        self.ridge_nT2_ = sol.ridge_nT2
        self.n_penalised_ = sol.n_penalised
        diag["condition_number"] = sol.observability.condition_number
        diag["ridge_nT2"] = sol.ridge_nT2
        diag["ridge_over_signal"] = sol.observability.ridge_over_signal
        diag["ridge_directions_penalised"] = sol.n_penalised
        return sol

    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> Observability:
        return self._solve(data, data.r, diag).observability

    def method_parameters(self) -> dict:
        """Ridge strength (nT^2), directions it acted on, the current columns used."""
        return {
            "ridge_nT2": self.ridge_nT2_,
            "ridge_directions_penalised": self.n_penalised_,
            "ridge_over_signal": self.diagnostics_["ridge_over_signal"],
            "current_columns": list(self.current_columns_),
        }
