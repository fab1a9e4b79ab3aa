"""Three-axis fluxgate magnetometer with the platform distortion model of docs/sensors.md.

Forward model (one row per sample, body axes of the attitude sensor):

    m_raw = S C R_nb^T B_ned + b + sum_k c_k i_k + d(t) + w,     then quantised,

with ``S`` the soft-iron matrix (symmetric, near identity), ``C`` the misalignment rotation of
the magnetometer axes relative to the attitude-sensor frame (``C = rotation_from_vector(rotvec)``),
``b`` the hard iron, ``c_k`` the field per ampere of thruster ``k``, ``d(t)`` a random-walk bias
(zero at t = 0) and ``w`` white noise. ``A = S C`` is the composite linear distortion.

Noise convention: ``noise_density_nT_rtHz`` is the one-sided amplitude spectral density of the
white noise, so the per-sample standard deviation per axis is
``noise_density_nT_rtHz * sqrt(rate_Hz / 2)`` (see :func:`noise_std_nT`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import as_scalar, freeze
from asvsim.errors import ConfigError
from asvsim.frames import euler_to_dcm, rotation_from_vector
from asvsim.sensors._noise import random_walk, white_std_from_density
from asvsim.sensors.magnetometer_config import (  # noqa: F401 - the defaults envs import from here
    DEFAULT_LEVER_ARM_M,
    DEFAULT_N_THRUSTERS,
    DEFAULT_NOISE_DENSITY_NT_RTHZ,
    DEFAULT_RATE_HZ,
    SECTION,
    magnetometer_args,
)


@dataclass(frozen=True, eq=False)
class MagnetometerParams:
    """True parameters of one magnetometer installation.

    The defaults describe an ideal, noiseless sensor at the vessel reference point; use
    :meth:`from_config` for realistic drawn parameters.

    Parameters
    ----------
    soft_iron : array_like, shape (3, 3)
        Soft-iron matrix ``S``, symmetric, near identity (dimensionless).
    misalignment_rotvec_rad : array_like, shape (3,)
        Rotation vector (rad) of the misalignment ``C`` of the magnetometer axes relative to
        the attitude-sensor body frame (FRD); components are roughly roll, pitch, yaw.
    hard_iron_nT : array_like, shape (3,)
        Hard-iron offset ``b`` in the magnetometer axes, nT.
    current_coeffs_nT_per_A : array_like, shape (3, K)
        Column ``k`` is the field (nT, magnetometer axes) per ampere of thruster ``k``
        (K = 2: port, starboard).
    noise_density_nT_rtHz : float
        One-sided amplitude spectral density of the white noise per axis, nT/sqrt(Hz).
        Per-sample std = density * sqrt(rate_Hz / 2).
    bias_drift_nT_rtHz : float
        Random-walk coefficient of the bias drift per axis, nT/sqrt(s): Var d(t) = coeff^2 t.
        0 disables it.
    quantisation_nT : float
        Output resolution (LSB), nT; readings are rounded to the nearest multiple. 0 = off.
    rate_Hz : float
        Sample rate, Hz.
    lever_arm_m : array_like, shape (3,)
        Sensor position in body FRD relative to the vessel reference point, m (z is the
        depth below the reference point).
    """

    soft_iron: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    misalignment_rotvec_rad: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    hard_iron_nT: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    current_coeffs_nT_per_A: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((3, DEFAULT_N_THRUSTERS))
    )
    noise_density_nT_rtHz: float = 0.0
    bias_drift_nT_rtHz: float = 0.0
    quantisation_nT: float = 0.0
    rate_Hz: float = DEFAULT_RATE_HZ
    lever_arm_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        coeffs = np.array(self.current_coeffs_nT_per_A, dtype=float)
        if coeffs.ndim != 2 or coeffs.shape[0] != 3:
            raise ConfigError(f"current_coeffs_nT_per_A must have shape (3, K), got {coeffs.shape}")
        for name, shape in (
            ("soft_iron", (3, 3)),
            ("misalignment_rotvec_rad", (3,)),
            ("hard_iron_nT", (3,)),
            ("current_coeffs_nT_per_A", coeffs.shape),
            ("lever_arm_m", (3,)),
        ):
            object.__setattr__(self, name, freeze(getattr(self, name), shape, name))
        for name in ("noise_density_nT_rtHz", "bias_drift_nT_rtHz", "quantisation_nT"):
            object.__setattr__(self, name, as_scalar(getattr(self, name), name))
        object.__setattr__(self, "rate_Hz", as_scalar(self.rate_Hz, "rate_Hz", lo_open=True))
        if not np.all(np.linalg.eigvalsh(0.5 * (self.soft_iron + self.soft_iron.T)) > 0.0):
            raise ConfigError("soft_iron must be positive definite")

    # ------------------------------------------------------------------ derived matrices
    @property
    def S(self) -> NDArray[np.float64]:
        """Soft-iron matrix (3, 3), dimensionless."""
        return self.soft_iron.copy()

    @property
    def C(self) -> NDArray[np.float64]:
        """Misalignment rotation (3, 3) of the magnetometer axes w.r.t. the attitude frame."""
        return rotation_from_vector(self.misalignment_rotvec_rad)

    @property
    def A(self) -> NDArray[np.float64]:
        """Composite linear distortion ``S @ C`` (3, 3)."""
        return self.soft_iron @ self.C

    @property
    def n_currents(self) -> int:
        """Number K of thruster-current terms."""
        return int(self.current_coeffs_nT_per_A.shape[1])

    @property
    def noise_std_nT(self) -> float:
        """Per-sample white-noise standard deviation per axis, nT."""
        return noise_std_nT(self.noise_density_nT_rtHz, self.rate_Hz)

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict of the true parameters (the ``magnetometer`` entry of truth.json)."""
        return {
            "soft_iron": self.soft_iron.tolist(),
            "misalignment_rotvec_rad": self.misalignment_rotvec_rad.tolist(),
            "hard_iron_nT": self.hard_iron_nT.tolist(),
            "current_coeffs_nT_per_A": self.current_coeffs_nT_per_A.tolist(),
            "noise_density_nT_rtHz": self.noise_density_nT_rtHz,
            "bias_drift_nT_rtHz": self.bias_drift_nT_rtHz,
            "quantisation_nT": self.quantisation_nT,
            "rate_Hz": self.rate_Hz,
            "lever_arm_m": self.lever_arm_m.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MagnetometerParams:
        """Inverse of :meth:`to_dict` (no drawing, no defaults beyond the dataclass ones)."""
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})

    @classmethod
    def from_config(
        cls, cfg: Mapping[str, Any], rng: np.random.Generator, section: str = SECTION
    ) -> MagnetometerParams:
        """Build the parameters from a scenario table, drawing what is not given.

        The distortion parameters are always drawn in the same order from ``rng`` (rotation
        of the soft-iron axes, axis scales, misalignment, hard-iron magnitudes and signs,
        current coefficients), then replaced by any explicit value, so giving one parameter
        never changes the draw of another. See docs/sensors.md for the keys.

        Parameters
        ----------
        cfg : mapping
            The scenario's magnetometer table. Keys: ``distortion`` ("random" default, or
            "none" for S = C = I, b = c = 0), explicit ``soft_iron``,
            ``misalignment_rotvec_rad`` or ``misalignment_rotvec_deg``, ``hard_iron_nT``,
            ``current_coeffs_nT_per_A`` (3 rows of K), the draw distributions
            ``hard_iron_range_nT`` [lo, hi] (per-axis magnitude, uniform, random sign),
            ``soft_iron_axis_spread`` (eigenvalues of S uniform in 1 +- spread/2, random
            axes), ``misalignment_std_deg`` (3,) normal, ``current_coeff_std_nT_per_A``
            normal, ``n_thrusters``; and ``noise_density_nT_rtHz`` or ``noise_std_nT``,
            ``bias_drift_nT_rtHz``, ``quantisation_nT``, ``rate_Hz``, ``lever_arm_m``.
        rng : numpy.random.Generator
            Source of the drawn parameters.
        section : str
            Name of the table in error messages.

        Returns
        -------
        MagnetometerParams

        Raises
        ------
        ScenarioError
            Unknown key, wrong shape or type, value out of range, conflicting keys.
        """
        return cls(**magnetometer_args(cfg, rng, section))


def noise_std_nT(noise_density_nT_rtHz: float, rate_Hz: float) -> float:
    """Per-sample white-noise std (nT) from a one-sided density (nT/sqrt(Hz)) and rate (Hz)."""
    return float(white_std_from_density(noise_density_nT_rtHz, rate_Hz))


# ---------------------------------------------------------------------- measurement
def _quantise(values: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    return np.round(values / step) * step if step > 0.0 else values


def measure_magnetometer(
    params: MagnetometerParams,
    R_nb: ArrayLike,
    B_ned: ArrayLike,
    currents_A: ArrayLike | None,
    time_s: ArrayLike,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """Raw magnetometer readings for a sequence of samples.

    ``m_raw = S C R_nb^T B + b + sum_k c_k i_k + d(t) + w``, then rounded to
    ``quantisation_nT``. ``6 n`` normals are drawn from ``rng`` (noise then drift) whatever
    the noise settings, so switching noise on or off does not shift other draws.

    Parameters
    ----------
    params : MagnetometerParams
        True sensor parameters.
    R_nb : array_like, shape (n, 3, 3)
        Body (attitude-sensor frame, FRD) to NED rotations, TRUE attitude.
    B_ned : array_like, shape (n, 3)
        True field at the sensor position, NED, nT.
    currents_A : array_like, shape (n, K), or None
        Thruster currents in A (K = ``params.n_currents``); None means no current terms
        (allowed only when every coefficient is zero).
    time_s : array_like, shape (n,)
        Sample times, s, non-negative and non-decreasing (drives the bias random walk).
    rng : numpy.random.Generator
        Noise source.

    Returns
    -------
    ndarray, shape (n, 3)
        Raw readings in the magnetometer's own axes, nT.

    Raises
    ------
    ValueError
        Inconsistent shapes, or currents missing while the coefficients are non-zero.
    """
    R = np.asarray(R_nb, float)
    B = np.asarray(B_ned, float)
    t = np.asarray(time_s, float).reshape(-1)
    n = B.shape[0] if B.ndim == 2 else -1
    if B.shape != (n, 3) or R.shape != (n, 3, 3) or t.shape != (n,):
        raise ConfigError(
            f"expected R_nb (n,3,3), B_ned (n,3), time_s (n,); got {R.shape}, {B.shape}, {t.shape}"
        )
    body = np.einsum("nji,nj->ni", R, B)
    m = body @ params.A.T + params.hard_iron_nT
    coeffs = params.current_coeffs_nT_per_A
    if currents_A is None:
        if np.any(coeffs != 0.0):
            raise ConfigError("currents_A is None but current_coeffs_nT_per_A is non-zero")
    else:
        i = np.asarray(currents_A, float)
        if i.shape != (n, coeffs.shape[1]):
            raise ConfigError(f"currents_A must have shape ({n}, {coeffs.shape[1]}), got {i.shape}")
        m = m + i @ coeffs.T
    white = rng.standard_normal((n, 3)) * params.noise_std_nT
    drift = random_walk(t, params.bias_drift_nT_rtHz, 3, rng)
    return _quantise(m + white + drift, params.quantisation_nT)


def calibration_truth(
    params: MagnetometerParams, attitude_bias_rad: ArrayLike | None = None
) -> dict[str, Any]:
    """The exact inverse of the static distortion, what a perfect calibration learns.

    A calibration maps raw readings to the virtual observation ``r = R^T B``:
    ``r = W m + k + sum_k g_k i_k`` with ``W = A^-1``, ``k = -A^-1 b`` and
    ``g_k = -A^-1 c_k`` (columns of ``current_terms_nT_per_A``). The random-walk drift and
    the white noise are not invertible and remain as residual.

    If the attitude sensor has a constant Euler bias ``delta`` (roll, pitch, yaw), the
    calibration sees ``R_meas`` instead of ``R_nb`` and learns ``E W``, ``E k``, ``E g``
    with ``E = R_meas^T R_nb``; at level attitude ``E = euler_to_dcm(delta)^T`` exactly and
    for small tilts to first order, which is what is returned when ``attitude_bias_rad``
    is given. The FOG's own bias is thus indistinguishable from misalignment.

    Parameters
    ----------
    params : MagnetometerParams
        True parameters.
    attitude_bias_rad : array_like, shape (3,), optional
        Constant roll, pitch, yaw bias of the attitude sensor, rad.

    Returns
    -------
    dict
        ``W`` (3, 3), ``k_nT`` (3,), ``current_terms_nT_per_A`` (3, K) as ndarrays.
    """
    W = np.linalg.inv(params.A)
    k = -W @ params.hard_iron_nT
    g = -W @ params.current_coeffs_nT_per_A
    if attitude_bias_rad is not None:
        d = np.asarray(attitude_bias_rad, float)
        E = euler_to_dcm(d[0], d[1], d[2]).T
        W, k, g = E @ W, E @ k, E @ g
    return {"W": W, "k_nT": k, "current_terms_nT_per_A": g}


__all__: list[str] = [
    "MagnetometerParams",
    "calibration_truth",
    "measure_magnetometer",
    "noise_std_nT",
]
