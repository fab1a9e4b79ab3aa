"""GNSS receiver: horizontal antenna position with noise, lever arm and dropouts.

``p_meas = p_ref + Rz(psi) [x_a, y_a] + e``, where ``(x_a, y_a)`` is the horizontal part of the
antenna offset in body FRD, ``Rz(psi)`` the heading rotation (roll/pitch are neglected for the
horizontal lever arm, a second-order effect of the metre-scale offset) and ``e`` the position
error: white with per-sample std ``noise_m`` or, with ``correlation_time_s > 0``, a first-order
Gauss-Markov process with the same stationary std. Dropouts start as a Poisson process of rate
``dropout_rate_per_s`` and last ``dropout_duration_s``; dropped samples are NaN, valid=False.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import as_scalar, as_vector, check_table, get_array, get_float
from asvsim.errors import ConfigError

DEFAULT_RATE_HZ = 10.0
DEFAULT_NOISE_M = (0.5, 0.5)  # north, east; SBAS-class receiver
DEFAULT_ANTENNA_OFFSET_M = (0.0, 0.0, -1.0)  # on the centreline, 1 m above the reference point
MAX_NOISE_M = 100.0
MAX_OFFSET_M = 50.0
MAX_RATE_HZ = 100.0
MAX_DROPOUT_RATE_PER_S = 1.0
MAX_DROPOUT_S = 3600.0
MAX_CORRELATION_S = 3600.0
SECTION = "sensors.gnss"
CONFIG_KEYS = (
    "rate_Hz",
    "noise_m",
    "antenna_offset_m",
    "dropout_rate_per_s",
    "dropout_duration_s",
    "correlation_time_s",
)


@dataclass(frozen=True, eq=False)
class GNSSParams:
    """GNSS receiver parameters.

    Parameters
    ----------
    rate_Hz : float
        Fix rate, Hz.
    noise_m : array_like, shape (2,)
        Standard deviation of the north and east position error, m.
    antenna_offset_m : array_like, shape (3,)
        Antenna position in body FRD relative to the vessel reference point, m.
    dropout_rate_per_s : float
        Mean number of outage starts per second (Poisson). 0 disables dropouts.
    dropout_duration_s : float
        Length of each outage, s.
    correlation_time_s : float
        Correlation time of the position error (first-order Gauss-Markov), s; 0 = white.
    """

    rate_Hz: float = DEFAULT_RATE_HZ
    noise_m: NDArray[np.float64] = (0.0, 0.0)  # type: ignore[assignment]
    antenna_offset_m: NDArray[np.float64] = (0.0, 0.0, 0.0)  # type: ignore[assignment]
    dropout_rate_per_s: float = 0.0
    dropout_duration_s: float = 0.0
    correlation_time_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_m", as_vector(self.noise_m, 2, "noise_m"))
        object.__setattr__(self, "antenna_offset_m", as_vector(self.antenna_offset_m, 3, "antenna_offset_m"))
        if np.any(self.noise_m < 0.0):
            raise ConfigError("noise_m must be >= 0")
        for name in ("dropout_rate_per_s", "dropout_duration_s", "correlation_time_s"):
            object.__setattr__(self, name, as_scalar(getattr(self, name), name))
        object.__setattr__(self, "rate_Hz", as_scalar(self.rate_Hz, "rate_Hz", lo_open=True))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (the ``gnss`` entry of truth.json)."""
        return {
            "rate_Hz": self.rate_Hz,
            "noise_m": self.noise_m.tolist(),
            "antenna_offset_m": self.antenna_offset_m.tolist(),
            "dropout_rate_per_s": self.dropout_rate_per_s,
            "dropout_duration_s": self.dropout_duration_s,
            "correlation_time_s": self.correlation_time_s,
        }

    @classmethod
    def from_config(
        cls, cfg: Mapping[str, Any], rng: np.random.Generator | None = None, section: str = SECTION
    ) -> GNSSParams:
        """Build from a scenario table (nothing is drawn; ``rng`` is accepted for symmetry).

        Raises
        ------
        ScenarioError
            Unknown key, wrong shape or out-of-range value.
        """
        check_table(cfg, section, CONFIG_KEYS)
        return cls(
            rate_Hz=get_float(cfg, "rate_Hz", section, DEFAULT_RATE_HZ, 0.0, MAX_RATE_HZ, True),
            noise_m=get_array(cfg, "noise_m", section, (2,), DEFAULT_NOISE_M, 0.0, MAX_NOISE_M),
            antenna_offset_m=get_array(
                cfg,
                "antenna_offset_m",
                section,
                (3,),
                DEFAULT_ANTENNA_OFFSET_M,
                -MAX_OFFSET_M,
                MAX_OFFSET_M,
            ),
            dropout_rate_per_s=get_float(
                cfg, "dropout_rate_per_s", section, 0.0, 0.0, MAX_DROPOUT_RATE_PER_S
            ),
            dropout_duration_s=get_float(cfg, "dropout_duration_s", section, 0.0, 0.0, MAX_DROPOUT_S),
            correlation_time_s=get_float(cfg, "correlation_time_s", section, 0.0, 0.0, MAX_CORRELATION_S),
        )


def antenna_position(
    offset_m: ArrayLike, north_m: ArrayLike, east_m: ArrayLike, psi_rad: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """North and east of the antenna: reference point plus the heading-rotated lever arm.

    Parameters
    ----------
    offset_m : array_like, shape (3,)
        Antenna offset in body FRD, m (only x and y are used).
    north_m, east_m, psi_rad : array_like
        Reference-point position (m) and heading (rad), broadcast together.

    Returns
    -------
    tuple of ndarray
        Antenna north and east, m.
    """
    off = np.asarray(offset_m, float)
    c, s = np.cos(psi_rad), np.sin(psi_rad)
    return (
        np.asarray(north_m, float) + c * off[0] - s * off[1],
        np.asarray(east_m, float) + s * off[0] + c * off[1],
    )


def _position_error(
    params: GNSSParams, t: NDArray[np.float64], rng: np.random.Generator
) -> NDArray[np.float64]:
    w = rng.standard_normal((t.size, 2))
    if params.correlation_time_s == 0.0 or t.size == 0:
        return w * params.noise_m
    a = np.exp(-np.diff(t) / params.correlation_time_s)
    b = np.sqrt(1.0 - a**2)
    e = np.empty_like(w)
    e[0] = w[0]
    for i in range(1, t.size):
        e[i] = a[i - 1] * e[i - 1] + b[i - 1] * w[i]
    return e * params.noise_m


def dropout_mask(params: GNSSParams, time_s: ArrayLike, rng: np.random.Generator) -> NDArray[np.bool_]:
    """True where a sample falls inside an outage.

    Outage starts are a Poisson process on [t0 - duration, t_end] (so the run may begin
    inside an outage), each outage covering [start, start + duration).
    """
    t = np.asarray(time_s, float)
    if t.size == 0 or params.dropout_rate_per_s == 0.0 or params.dropout_duration_s == 0.0:
        return np.zeros(t.shape, bool)
    lo, hi = t.min() - params.dropout_duration_s, t.max()
    starts = np.sort(rng.uniform(lo, hi, size=rng.poisson(params.dropout_rate_per_s * (hi - lo))))
    if starts.size == 0:
        return np.zeros(t.shape, bool)
    # the latest outage start at or before each sample
    idx = np.searchsorted(starts, t, side="right") - 1
    last = np.where(idx >= 0, starts[np.maximum(idx, 0)], -np.inf)
    return t - last < params.dropout_duration_s


def measure_gnss(
    params: GNSSParams,
    north_m: ArrayLike,
    east_m: ArrayLike,
    psi_rad: ArrayLike,
    time_s: ArrayLike,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """GNSS fixes of the antenna at the given true poses.

    Parameters
    ----------
    params : GNSSParams
        Receiver parameters.
    north_m, east_m : array_like, shape (n,)
        True position of the vessel reference point, local NED, m.
    psi_rad : array_like, shape (n,)
        True heading, rad.
    time_s : array_like, shape (n,)
        Sample times, s, non-decreasing.
    rng : numpy.random.Generator
        Noise source (``2 n`` normals first, then the outage draws).

    Returns
    -------
    north_meas, east_meas : ndarray, shape (n,)
        Measured antenna north and east, m; NaN where invalid.
    valid : ndarray of bool, shape (n,)
        False during dropouts.
    """
    n_true = np.asarray(north_m, float).reshape(-1)
    t = np.asarray(time_s, float).reshape(-1)
    if not (n_true.shape == t.shape == np.shape(east_m) == np.shape(psi_rad)):
        raise ConfigError("north_m, east_m, psi_rad and time_s must have the same shape (n,)")
    if t.size and np.any(np.diff(t) < 0.0):
        raise ConfigError("time_s must be non-decreasing")
    north, east = antenna_position(params.antenna_offset_m, n_true, east_m, psi_rad)
    err = _position_error(params, t, rng)
    valid = ~dropout_mask(params, t, rng)
    north = np.where(valid, north + err[:, 0], np.nan)
    east = np.where(valid, east + err[:, 1], np.nan)
    return north, east, valid


__all__ = ["GNSSParams", "antenna_position", "dropout_mask", "measure_gnss"]
