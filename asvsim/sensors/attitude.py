"""Attitude sensor (fibre-optic gyro / AHRS): roll, pitch, yaw with noise and bias.

``euler_meas = euler_true + bias + drift(t) + w``, roll and yaw wrapped to [-pi, pi).
``bias`` is constant, ``drift`` an optional random walk (zero at t = 0), ``w`` white with a
per-sample standard deviation ``noise_deg`` (per sample, NOT a density).

The magnetometer misalignment is defined relative to this sensor's frame. A constant bias of
this sensor therefore enters a reference-aided calibration exactly like extra misalignment
(see :func:`asvsim.sensors.magnetometer.calibration_truth`); only its effect on the NED map
betrays it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import as_scalar, as_vector, check_table, get_array, get_float
from asvsim.errors import ConfigError, ScenarioError
from asvsim.frames import wrap_angle
from asvsim.sensors._noise import random_walk

DEFAULT_RATE_HZ = 100.0
DEFAULT_NOISE_DEG = (0.01, 0.01, 0.05)  # roll, pitch, yaw; FOG/AHRS class
DEFAULT_BIAS_STD_DEG = (0.01, 0.01, 0.05)  # drawn constant bias, per axis
MAX_NOISE_DEG = 10.0
MAX_BIAS_DEG = 10.0
MAX_DRIFT_DEG_RTHZ = 1.0
MAX_RATE_HZ = 10000.0
SECTION = "sensors.attitude"
CONFIG_KEYS = ("rate_Hz", "noise_deg", "bias_deg", "bias_std_deg", "bias_drift_deg_rtHz")


@dataclass(frozen=True, eq=False)
class AttitudeSensorParams:
    """True parameters of the attitude sensor (angles in degrees, as their names say).

    Parameters
    ----------
    rate_Hz : float
        Output rate, Hz.
    noise_deg : array_like, shape (3,)
        Per-sample white-noise standard deviation of roll, pitch, yaw, deg.
    bias_deg : array_like, shape (3,)
        Constant bias of roll, pitch, yaw, deg.
    bias_drift_deg_rtHz : array_like, shape (3,)
        Random-walk coefficient of a slowly drifting bias (bias instability), deg/sqrt(s):
        ``Var drift(t) = coeff^2 t``. Zero disables.
    """

    rate_Hz: float = DEFAULT_RATE_HZ
    noise_deg: NDArray[np.float64] = (0.0, 0.0, 0.0)  # type: ignore[assignment]
    bias_deg: NDArray[np.float64] = (0.0, 0.0, 0.0)  # type: ignore[assignment]
    bias_drift_deg_rtHz: NDArray[np.float64] = (0.0, 0.0, 0.0)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate_Hz", as_scalar(self.rate_Hz, "rate_Hz", lo_open=True))
        for name in ("noise_deg", "bias_deg", "bias_drift_deg_rtHz"):
            object.__setattr__(self, name, as_vector(getattr(self, name), 3, name))
        for name in ("noise_deg", "bias_drift_deg_rtHz"):
            if np.any(getattr(self, name) < 0.0):
                raise ConfigError(f"{name} must be >= 0")

    @property
    def noise_rad(self) -> NDArray[np.float64]:
        """Per-sample noise std of roll, pitch, yaw, rad."""
        return np.deg2rad(self.noise_deg)

    @property
    def bias_rad(self) -> NDArray[np.float64]:
        """Constant bias of roll, pitch, yaw, rad."""
        return np.deg2rad(self.bias_deg)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict of the true parameters (the ``attitude`` entry of truth.json)."""
        return {
            "rate_Hz": self.rate_Hz,
            "noise_deg": self.noise_deg.tolist(),
            "bias_deg": self.bias_deg.tolist(),
            "bias_drift_deg_rtHz": self.bias_drift_deg_rtHz.tolist(),
        }

    @classmethod
    def from_config(
        cls, cfg: Mapping[str, Any], rng: np.random.Generator, section: str = SECTION
    ) -> AttitudeSensorParams:
        """Build from a scenario table; a missing ``bias_deg`` is drawn ~ N(0, bias_std_deg).

        Keys: ``rate_Hz``, ``noise_deg`` (3,), ``bias_deg`` (3,) or ``bias_std_deg`` (3,),
        ``bias_drift_deg_rtHz`` (3,). Three normals are always drawn for the bias, so an
        explicit bias does not shift later draws.

        Raises
        ------
        ScenarioError
            Unknown key, wrong shape, value out of range, or both bias keys given.
        """
        check_table(cfg, section, CONFIG_KEYS)
        if "bias_deg" in cfg and "bias_std_deg" in cfg:
            raise ScenarioError(f"{section}.bias_std_deg: give either bias_deg or bias_std_deg")
        std = get_array(cfg, "bias_std_deg", section, (3,), DEFAULT_BIAS_STD_DEG, 0.0, MAX_BIAS_DEG)
        drawn = rng.standard_normal(3) * std
        bias = (
            get_array(cfg, "bias_deg", section, (3,), None, -MAX_BIAS_DEG, MAX_BIAS_DEG)
            if "bias_deg" in cfg
            else drawn
        )
        return cls(
            rate_Hz=get_float(cfg, "rate_Hz", section, DEFAULT_RATE_HZ, 0.0, MAX_RATE_HZ, True),
            noise_deg=get_array(cfg, "noise_deg", section, (3,), DEFAULT_NOISE_DEG, 0.0, MAX_NOISE_DEG),
            bias_deg=bias,
            bias_drift_deg_rtHz=get_array(
                cfg,
                "bias_drift_deg_rtHz",
                section,
                (3,),
                (0.0, 0.0, 0.0),
                0.0,
                MAX_DRIFT_DEG_RTHZ,
            ),
        )


def measure_attitude(
    params: AttitudeSensorParams,
    euler_rad: ArrayLike,
    rng: np.random.Generator,
    time_s: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Attitude-sensor output for true ZYX Euler angles.

    Parameters
    ----------
    params : AttitudeSensorParams
        True sensor parameters.
    euler_rad : array_like, shape (n, 3)
        True roll, pitch, yaw, rad.
    rng : numpy.random.Generator
        Noise source (``6 n`` normals: white noise, then drift).
    time_s : array_like, shape (n,), optional
        Sample times (s, >= 0, non-decreasing) for the bias drift; default
        ``arange(n) / rate_Hz``.

    Returns
    -------
    ndarray, shape (n, 3)
        Measured roll, pitch, yaw in rad; roll and yaw wrapped to [-pi, pi).
    """
    e = np.asarray(euler_rad, float)
    if e.ndim != 2 or e.shape[1] != 3:
        raise ConfigError(f"euler_rad must have shape (n, 3), got {e.shape}")
    n = e.shape[0]
    t = np.arange(n) / params.rate_Hz if time_s is None else np.asarray(time_s, float)
    if t.shape != (n,):
        raise ConfigError(f"time_s must have shape ({n},), got {t.shape}")
    white = rng.standard_normal((n, 3)) * params.noise_rad
    drift = random_walk(t, np.deg2rad(params.bias_drift_deg_rtHz), 3, rng)
    out = e + params.bias_rad + drift + white
    out[:, 0] = wrap_angle(out[:, 0])
    out[:, 2] = wrap_angle(out[:, 2])
    return out


__all__ = ["AttitudeSensorParams", "measure_attitude"]
