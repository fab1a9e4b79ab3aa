"""What the survey motion lets a calibration see: heading coverage, tilt excitation,
observability of the linear problem, residuals against the reference.

All functions are pure; the calibrators assemble their outputs into ``diagnostics_``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import CalibrationWarning, caller_stacklevel

#: Width of one heading histogram bin, degrees.
HEADING_BIN_DEG = 10.0
#: A heading bin counts as seen when it holds at least this many samples ...
HEADING_BIN_MIN_COUNT = 2
#: ... and at least this fraction of all samples (so a few glitches do not count as coverage).
HEADING_BIN_MIN_FRACTION = 1e-4
#: A direction of the readings is weakly observed when their RMS spread along it is below
#: this many times the residual noise sigma: what varies there is mostly noise, and least
#: squares would shrink W toward zero along it (errors in variables). Independent of n.
DEFAULT_WEAK_SPREAD_FACTOR = 3.0
#: Ridge strength on the weak directions, in units of the noise energy n sigma^2 along one
#: direction: the prior W = I then weighs at least 0.9 at the threshold, ~1 on pure noise.
DEFAULT_RIDGE_FACTOR = 100.0
#: Condition number (of the column-scaled normal matrix) above which a fit is flagged.
CONDITION_WARN = 1e6
#: Median absolute deviation of a normal variable over its standard deviation, inverted:
#: ``std = MAD_TO_STD * MAD``.
MAD_TO_STD = 1.482602218505602


def warn(message: str, store: list[str]) -> None:
    """Emit a :class:`CalibrationWarning` and record its one-line message in ``store``."""
    msg = " ".join(message.split())
    store.append(msg)
    warnings.warn(msg, CalibrationWarning, stacklevel=caller_stacklevel())


def heading_coverage_deg(yaw_rad: NDArray, bin_deg: float = HEADING_BIN_DEG) -> float:
    """Degrees of the heading circle actually seen.

    Parameters
    ----------
    yaw_rad : ndarray (n,)
        Headings in radians.
    bin_deg : float
        Histogram bin width in degrees.

    Returns
    -------
    float
        Number of occupied bins times ``bin_deg``. A bin is occupied when it holds at least
        ``HEADING_BIN_MIN_COUNT`` samples and ``HEADING_BIN_MIN_FRACTION`` of all samples.
    """
    nbins = int(round(360.0 / bin_deg))
    deg = np.mod(np.rad2deg(np.asarray(yaw_rad, float)), 360.0)
    counts = np.bincount(np.minimum((deg / bin_deg).astype(int), nbins - 1), minlength=nbins)
    need = max(HEADING_BIN_MIN_COUNT, HEADING_BIN_MIN_FRACTION * deg.size)
    return float(np.count_nonzero(counts >= need) * bin_deg)


def motion_summary(euler_rad: NDArray) -> dict[str, float]:
    """Heading coverage and tilt excitation of a log.

    Parameters
    ----------
    euler_rad : ndarray (n, 3)
        Roll, pitch, yaw in radians.

    Returns
    -------
    dict
        ``n_samples``, ``heading_coverage_deg``, ``roll_std_deg``, ``pitch_std_deg``,
        ``roll_mean_deg``, ``pitch_mean_deg`` and ``tilt_std_deg`` (RMS of the roll and
        pitch spreads: the excitation out of the mean plane).
    """
    roll, pitch, yaw = np.asarray(euler_rad, float).T
    rs, ps = float(np.rad2deg(np.std(roll))), float(np.rad2deg(np.std(pitch)))
    return {
        "n_samples": int(roll.size),
        "heading_coverage_deg": heading_coverage_deg(yaw),
        "roll_std_deg": rs,
        "pitch_std_deg": ps,
        "roll_mean_deg": float(np.rad2deg(np.mean(roll))),
        "pitch_mean_deg": float(np.rad2deg(np.mean(pitch))),
        "tilt_std_deg": float(np.hypot(rs, ps)),
    }


@dataclass(frozen=True)
class Observability:
    """Observability analysis of the centred linear problem ``Y ~ X Theta``.

    Attributes
    ----------
    n : int
        Number of samples.
    scale : ndarray (p,)
        Column scales used (common RMS for the three magnetometer columns, own RMS for
        each current column).
    eigenvalues : ndarray (p,)
        Eigenvalues of the scaled normal matrix ``X'^T X'``, ascending.
    eigenvectors : ndarray (p, p)
        Matching eigenvectors (columns), in scaled parameter space.
    sigma : float
        Residual noise per component of the unregularised fit (unit of Y).
    spread : ndarray (p,)
        RMS spread of the data along each eigen-direction, in the magnetometer unit
        (``scale_m sqrt(eigenvalue / n)``).
    weak : ndarray (p,) of bool
        Directions whose spread is below ``weak_spread_factor * sigma``.
    ridge : float
        Ridge strength on the weak directions in scaled space,
        ``ridge_factor n sigma^2 / scale_m^2``.
    condition_number : float
        Largest over smallest eigenvalue of the scaled normal matrix.
    """

    n: int
    scale: NDArray
    eigenvalues: NDArray
    eigenvectors: NDArray
    sigma: float
    spread: NDArray
    weak: NDArray
    ridge: float
    condition_number: float

    @property
    def ridge_nT2(self) -> float:
        """Ridge strength on the weak directions in unscaled units (nT^2)."""
        return float(self.ridge * self.scale[0] ** 2)

    @property
    def ridge_over_signal(self) -> float:
        """Ridge strength relative to the largest signal energy of the normal matrix."""
        return float(self.ridge / max(self.eigenvalues[-1], np.finfo(float).tiny))

    def weak_directions(self, names: list[str]) -> list[dict]:
        """The weakly observed directions as JSON-ready dicts: unit vector over ``names``,
        RMS spread of the data along it (nT) and that spread over the noise sigma."""
        out = []
        for j in np.flatnonzero(self.weak):
            v = self.eigenvectors[:, j] / self.scale
            v = v / np.linalg.norm(v)
            v = v * np.sign(v[np.argmax(np.abs(v))])
            out.append(
                {
                    "direction": {n: float(c) for n, c in zip(names, v, strict=True)},
                    "spread_nT": float(self.spread[j]),
                    "spread_over_noise": float(self.spread[j] / self.sigma),
                }
            )
        return out


def column_scale(X: NDArray, n_mag: int = 3) -> NDArray:
    """Column scales: one common RMS for the first ``n_mag`` (magnetometer) columns so the
    problem stays isotropic in field space, each other column's own RMS."""
    rms = np.sqrt(np.mean(X**2, axis=0))
    s = rms.copy()
    s[:n_mag] = np.sqrt(np.mean(rms[:n_mag] ** 2))
    tiny = np.finfo(float).tiny
    s[s <= tiny] = 1.0
    return s


def observability(
    X: NDArray,
    Y: NDArray,
    weak_spread_factor: float = DEFAULT_WEAK_SPREAD_FACTOR,
    ridge_factor: float = DEFAULT_RIDGE_FACTOR,
    sigma_floor: float = 0.0,
) -> tuple[Observability, NDArray]:
    """Observability of ``Y ~ X Theta`` (both centred) and its unregularised solution.

    Parameters
    ----------
    X : ndarray (n, p)
        Centred regressors: three magnetometer columns (nT) then optional current columns (A).
    Y : ndarray (n, q)
        Centred targets (nT).
    weak_spread_factor : float
        Directions along which the data spread less than ``weak_spread_factor * sigma``
        are weak (for current columns the spread is measured in the scaled space, in the
        magnetometer unit).
    ridge_factor : float
        Ridge strength on weak directions in units of ``n sigma^2``.
    sigma_floor : float
        Lower bound on the noise estimate (unit of Y), so exact data keep a positive ridge.

    Returns
    -------
    obs : Observability
    theta_scaled : ndarray (p, q)
        Least-squares solution in scaled space (pseudo-inverse on the null space).
    """
    n, p = X.shape
    scale = column_scale(X)
    Xs = X / scale
    N = Xs.T @ Xs
    evals, evecs = np.linalg.eigh(N)
    evals = np.clip(evals, 0.0, None)
    rhs = Xs.T @ Y
    keep = evals > evals[-1] * 1e-13
    theta = evecs[:, keep] @ ((evecs[:, keep].T @ rhs) / evals[keep, None])
    resid = Y - Xs @ theta
    dof = max(n - p - 1, 1)
    sigma = float(np.sqrt(np.sum(resid**2) / (dof * Y.shape[1])))
    sigma = max(sigma, sigma_floor)
    spread = scale[0] * np.sqrt(evals / n)
    weak = spread < weak_spread_factor * sigma
    ridge = ridge_factor * n * sigma**2 / scale[0] ** 2
    cond = float(evals[-1] / evals[0]) if evals[0] > 0 else float("inf")
    return Observability(n, scale, evals, evecs, sigma, spread, weak, ridge, cond), theta


def robust_scale(residuals: NDArray) -> float:
    """Robust per-component scale of residuals: ``MAD_TO_STD`` times the median absolute
    deviation from the median, pooled over all components.

    Parameters
    ----------
    residuals : ndarray (n,) or (n, q)
        Residuals (any unit; each column centred on its own median).

    Returns
    -------
    float
        The standard deviation of the bulk of the residuals, in their unit, insensitive to a
        minority of large ones (a local anomaly touches only part of a survey).
    """
    r = np.asarray(residuals, float)
    r = r.reshape(len(r), -1)
    return float(MAD_TO_STD * np.median(np.abs(r - np.median(r, axis=0))))


def residual_summary(m_cal: NDArray, r: NDArray) -> dict[str, float]:
    """RMS misfit of calibrated body vectors against the virtual observations ``r``.

    Returns
    -------
    dict
        ``residual_x_rms_nT``, ``residual_y_rms_nT``, ``residual_z_rms_nT``,
        ``residual_vector_rms_nT`` and ``residual_F_rms_nT`` (|m_cal| against |r|).
    """
    d = m_cal - r
    comp = np.sqrt(np.mean(d**2, axis=0))
    dF = np.linalg.norm(m_cal, axis=1) - np.linalg.norm(r, axis=1)
    return {
        "residual_x_rms_nT": float(comp[0]),
        "residual_y_rms_nT": float(comp[1]),
        "residual_z_rms_nT": float(comp[2]),
        "residual_vector_rms_nT": float(np.sqrt(np.mean(np.sum(d**2, axis=1)))),
        "residual_F_rms_nT": float(np.sqrt(np.mean(dF**2))),
    }
