"""The ``[navigation]`` scenario table: EKF tuning in scenario units, and building the filter.

Angles are in degrees in the table (house rule for file boundaries) and converted to radians
here. Measurement noises default to the sensors' own parameters, so a scenario that changes
the GNSS noise retunes the filter too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import as_vector, check_table, get_array, get_bool, get_choice, get_float
from asvsim.errors import ConfigError
from asvsim.navigation.ekf import NavigationEKF
from asvsim.navigation.process import INTEGRATORS, AccelFn, JacFn
from asvsim.sensors.attitude import AttitudeSensorParams
from asvsim.sensors.gnss import GNSSParams

SECTION = "navigation"
DEG2 = (math.pi / 180.0) ** 2
DEFAULT_ACCEL_PSD_M2_S3 = (1e-3, 1e-3)  # surge, sway: std of dv over 1 s about 3 cm/s
DEFAULT_YAW_ACCEL_PSD_DEG2_S3 = 0.3  # std of dr over 1 s about 0.55 deg/s
DEFAULT_POSITION_PSD_M2_S = 5e-3  # unmodelled current / drift (0.07 m/s per sqrt(s))
DEFAULT_HEADING_PSD_DEG2_S = 0.0
DEFAULT_INITIAL_STD = {
    "position_m": 2.0,
    "heading_deg": 5.0,
    "speed_mps": 0.3,
    "yaw_rate_deg_s": 2.0,
}
MAX_PSD = 1.0e3
MAX_STD = 1.0e3
CONFIG_KEYS = (
    "enabled",
    "accel_noise_psd_m2_s3",
    "yaw_accel_noise_psd_deg2_s3",
    "position_noise_psd_m2_s",
    "heading_noise_psd_deg2_s",
    "gnss_std_m",
    "heading_std_deg",
    "yaw_rate_std_deg_s",
    "integrator",
    "initial_position_std_m",
    "initial_heading_std_deg",
    "initial_speed_std_mps",
    "initial_yaw_rate_std_deg_s",
)


@dataclass(frozen=True, eq=False)
class NavigationParams:
    """EKF tuning (see :class:`~asvsim.navigation.ekf.NavigationEKF` for the model).

    Parameters
    ----------
    enabled : bool
        Whether guidance and control run on the estimate (False: on the truth).
    accel_noise_psd_m2_s3 : array_like, shape (2,)
        PSD of the white surge and sway acceleration noise, m^2/s^3.
    yaw_accel_noise_psd_deg2_s3 : float
        PSD of the white yaw acceleration noise, deg^2/s^3.
    position_noise_psd_m2_s : float
        PSD of a white velocity noise on north and east, m^2/s.
    heading_noise_psd_deg2_s : float
        PSD of a white rate noise on the heading, deg^2/s.
    gnss_std_m : array_like, shape (2,)
        GNSS north/east measurement std assumed by the filter, m.
    heading_std_deg, yaw_rate_std_deg_s : float
        Heading (deg) and yaw-rate (deg/s) measurement std assumed by the filter.
    antenna_offset_m : array_like, shape (3,)
        GNSS antenna offset in body FRD, m.
    integrator : str
        Mean propagation scheme, a key of :data:`~asvsim.navigation.ekf.INTEGRATORS`.
    initial_std : array_like, shape (6,)
        Initial standard deviations of the six states in filter units (m, m, rad, m/s, m/s,
        rad/s).
    """

    enabled: bool = True
    accel_noise_psd_m2_s3: NDArray[np.float64] = DEFAULT_ACCEL_PSD_M2_S3  # type: ignore[assignment]
    yaw_accel_noise_psd_deg2_s3: float = DEFAULT_YAW_ACCEL_PSD_DEG2_S3
    position_noise_psd_m2_s: float = DEFAULT_POSITION_PSD_M2_S
    heading_noise_psd_deg2_s: float = DEFAULT_HEADING_PSD_DEG2_S
    gnss_std_m: NDArray[np.float64] = (0.5, 0.5)  # type: ignore[assignment]
    heading_std_deg: float = 0.05
    yaw_rate_std_deg_s: float = 0.05
    antenna_offset_m: NDArray[np.float64] = (0.0, 0.0, 0.0)  # type: ignore[assignment]
    integrator: str = "heun"
    initial_std: NDArray[np.float64] = (  # type: ignore[assignment]
        2.0, 2.0, math.radians(5.0), 0.3, 0.3, math.radians(2.0),
    )  # fmt: skip

    def __post_init__(self) -> None:
        for name, size in (
            ("accel_noise_psd_m2_s3", 2),
            ("gnss_std_m", 2),
            ("antenna_offset_m", 3),
            ("initial_std", 6),
        ):
            object.__setattr__(self, name, as_vector(getattr(self, name), size, name))
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"integrator must be one of {list(INTEGRATORS)}")

    @property
    def P0(self) -> NDArray[np.float64]:
        """Initial covariance (6, 6), diagonal."""
        return np.diag(self.initial_std**2)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict of the tuning (the ``navigation`` entry of truth.json)."""
        return {
            "enabled": self.enabled,
            "accel_noise_psd_m2_s3": self.accel_noise_psd_m2_s3.tolist(),
            "yaw_accel_noise_psd_deg2_s3": self.yaw_accel_noise_psd_deg2_s3,
            "position_noise_psd_m2_s": self.position_noise_psd_m2_s,
            "heading_noise_psd_deg2_s": self.heading_noise_psd_deg2_s,
            "gnss_std_m": self.gnss_std_m.tolist(),
            "heading_std_deg": self.heading_std_deg,
            "yaw_rate_std_deg_s": self.yaw_rate_std_deg_s,
            "antenna_offset_m": self.antenna_offset_m.tolist(),
            "integrator": self.integrator,
            "initial_std": self.initial_std.tolist(),
        }

    @classmethod
    def from_config(
        cls,
        cfg: Mapping[str, Any],
        gnss: GNSSParams | None = None,
        attitude: AttitudeSensorParams | None = None,
        section: str = SECTION,
    ) -> NavigationParams:
        """Build from the ``[navigation]`` table; measurement noises default to the sensors'.

        Parameters
        ----------
        cfg : mapping
            The table (keys in :data:`CONFIG_KEYS`, documented in docs/sensors.md).
        gnss, attitude : sensor parameters, optional
            Defaults for ``gnss_std_m``, the antenna offset and ``heading_std_deg``.
        section : str
            Table name in error messages.

        Raises
        ------
        ScenarioError
            Unknown key, wrong type or out-of-range value.
        """
        check_table(cfg, section, CONFIG_KEYS)
        enabled = get_bool(cfg, "enabled", section, True)
        gnss = gnss if gnss is not None else GNSSParams(noise_m=(0.5, 0.5))
        head_default = float(attitude.noise_deg[2]) if attitude is not None else 0.05
        # a filter that believes a noise-free sensor is brittle: floor the assumed noises
        head_default = max(head_default, 1e-3)
        gnss_default = np.maximum(gnss.noise_m, 1e-3)

        def psd(key: str, default: float) -> float:
            return get_float(cfg, key, section, default, 0.0, MAX_PSD)

        def std(key: str, default: float) -> float:
            return get_float(cfg, key, section, default, 0.0, MAX_STD, lo_open=True)

        return cls(
            enabled=enabled,
            accel_noise_psd_m2_s3=get_array(
                cfg, "accel_noise_psd_m2_s3", section, (2,), DEFAULT_ACCEL_PSD_M2_S3, 0.0, MAX_PSD
            ),
            yaw_accel_noise_psd_deg2_s3=psd("yaw_accel_noise_psd_deg2_s3", DEFAULT_YAW_ACCEL_PSD_DEG2_S3),
            position_noise_psd_m2_s=psd("position_noise_psd_m2_s", DEFAULT_POSITION_PSD_M2_S),
            heading_noise_psd_deg2_s=psd("heading_noise_psd_deg2_s", DEFAULT_HEADING_PSD_DEG2_S),
            gnss_std_m=get_array(cfg, "gnss_std_m", section, (2,), gnss_default, 0.0, MAX_STD, lo_open=True),
            heading_std_deg=std("heading_std_deg", head_default),
            yaw_rate_std_deg_s=std("yaw_rate_std_deg_s", 0.05),
            antenna_offset_m=gnss.antenna_offset_m,
            integrator=get_choice(cfg, "integrator", section, "heun", tuple(INTEGRATORS)),
            initial_std=np.array(
                [
                    std("initial_position_std_m", DEFAULT_INITIAL_STD["position_m"]),
                    std("initial_position_std_m", DEFAULT_INITIAL_STD["position_m"]),
                    math.radians(std("initial_heading_std_deg", DEFAULT_INITIAL_STD["heading_deg"])),
                    std("initial_speed_std_mps", DEFAULT_INITIAL_STD["speed_mps"]),
                    std("initial_speed_std_mps", DEFAULT_INITIAL_STD["speed_mps"]),
                    math.radians(std("initial_yaw_rate_std_deg_s", DEFAULT_INITIAL_STD["yaw_rate_deg_s"])),
                ]
            ),
        )


def build_ekf(
    params: NavigationParams,
    accel_fn: AccelFn,
    dt_s: float,
    x0: ArrayLike,
    jac_fn: JacFn | None = None,
) -> NavigationEKF:
    """A :class:`NavigationEKF` configured from ``params``.

    Parameters
    ----------
    params : NavigationParams
        Tuning.
    accel_fn, jac_fn : callable
        Thrust model and optional Jacobian (see :class:`NavigationEKF`).
    dt_s : float
        Prediction step, s.
    x0 : array_like, shape (6,)
        Initial estimate (usually the first GNSS fix and heading, zero velocity or the
        scenario's start speed).

    Returns
    -------
    NavigationEKF
    """
    return NavigationEKF(
        accel_fn,
        dt_s,
        x0,
        params.P0,
        jac_fn=jac_fn,
        accel_noise_psd=(
            *params.accel_noise_psd_m2_s3,
            params.yaw_accel_noise_psd_deg2_s3 * DEG2,
        ),
        position_noise_psd_m2_per_s=params.position_noise_psd_m2_s,
        heading_noise_psd_rad2_per_s=params.heading_noise_psd_deg2_s * DEG2,
        gnss_std_m=params.gnss_std_m,
        heading_std_rad=math.radians(params.heading_std_deg),
        yaw_rate_std_radps=math.radians(params.yaw_rate_std_deg_s),
        antenna_offset_m=params.antenna_offset_m,
        integrator=params.integrator,
    )
