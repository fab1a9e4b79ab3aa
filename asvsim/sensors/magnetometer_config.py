"""The [sensors.magnetometer] table of a scenario: its defaults, allowed ranges and keys, and
the drawing of the distortion parameters it does not give.

:func:`magnetometer_args` returns the keyword arguments of
:class:`~asvsim.sensors.magnetometer.MagnetometerParams` (whose ``from_config`` calls it).
The distortion parameters are always drawn in the same order from ``rng`` (rotation of the
soft-iron axes, axis scales, misalignment, hard-iron magnitudes and signs, current
coefficients), then replaced by any explicit value, so giving one parameter never changes the
draw of another.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.config import check_table, get_array, get_choice, get_float, get_int, show
from asvsim.errors import ScenarioError

# Defaults of the scenario table (docs/sensors.md, "Magnetometer").
DEFAULT_HARD_IRON_RANGE_NT = (1600.0, 2600.0)  # per-axis magnitude, uniform, random sign
DEFAULT_SOFT_IRON_AXIS_SPREAD = 0.005  # ellipsoid semi-axes within 0.5 % of each other
DEFAULT_MISALIGNMENT_STD_DEG = (1.72, 1.72, 2.86)  # 0.03 rad roll/pitch, 0.05 rad yaw
DEFAULT_CURRENT_COEFF_STD_NT_PER_A = 3.0  # per axis and thruster
DEFAULT_N_THRUSTERS = 2  # port, starboard
DEFAULT_NOISE_DENSITY_NT_RTHZ = 0.3  # one-sided ASD, 0.67 nT per sample at 10 Hz
DEFAULT_RATE_HZ = 10.0
DEFAULT_LEVER_ARM_M = (0.0, 0.0, 0.5)  # on the centreline, 0.5 m below the reference point

# Allowed ranges of the scenario keys.
MAX_HARD_IRON_NT = 1.0e5
SOFT_IRON_EIG_RANGE = (0.5, 2.0)
SOFT_IRON_SYMMETRY_TOL = 1e-9
MAX_MISALIGNMENT_RAD = 0.5
MAX_MISALIGNMENT_STD_DEG = 10.0
MAX_SOFT_IRON_SPREAD = 0.5
MAX_CURRENT_COEFF_NT_PER_A = 1.0e4
MAX_THRUSTERS = 8
MAX_NOISE_NT = 1.0e4
MAX_DRIFT_NT_RTHZ = 1.0e3
MAX_RATE_HZ = 1000.0
MAX_LEVER_ARM_M = 50.0

SECTION = "sensors.magnetometer"
DISTORTION_MODES = ("random", "none")
_DISTORTION_KEYS = (
    "soft_iron",
    "misalignment_rotvec_rad",
    "misalignment_rotvec_deg",
    "hard_iron_nT",
    "current_coeffs_nT_per_A",
    "hard_iron_range_nT",
    "soft_iron_axis_spread",
    "misalignment_std_deg",
    "current_coeff_std_nT_per_A",
)
CONFIG_KEYS = (
    "distortion",
    *_DISTORTION_KEYS,
    "n_thrusters",
    "noise_density_nT_rtHz",
    "noise_std_nT",
    "bias_drift_nT_rtHz",
    "quantisation_nT",
    "rate_Hz",
    "lever_arm_m",
)


def magnetometer_args(
    cfg: Mapping[str, Any], rng: np.random.Generator, section: str = SECTION
) -> dict[str, Any]:
    """The MagnetometerParams keywords of a scenario table (keys in docs/sensors.md); what is
    not given is drawn from ``rng``. ScenarioError on an unknown key, a wrong shape or type,
    a value out of range or conflicting keys."""
    check_table(cfg, section, CONFIG_KEYS)
    mode = get_choice(cfg, "distortion", section, "random", DISTORTION_MODES)
    if mode == "none":
        for key in _DISTORTION_KEYS:
            if key in cfg:
                raise ScenarioError(
                    f"{section}.{key}: not allowed with distortion = 'none' "
                    "(remove the key or use distortion = 'random')"
                )
    drawn = _draw_distortion(cfg, rng, section)
    explicit = _explicit_distortion(cfg, section, drawn["current_coeffs_nT_per_A"].shape[1])
    if mode == "none":
        k = drawn["current_coeffs_nT_per_A"].shape[1]
        distortion = {
            "soft_iron": np.eye(3),
            "misalignment_rotvec_rad": np.zeros(3),
            "hard_iron_nT": np.zeros(3),
            "current_coeffs_nT_per_A": np.zeros((3, k)),
        }
    else:
        distortion = {**drawn, **explicit}
    rate = get_float(cfg, "rate_Hz", section, DEFAULT_RATE_HZ, 0.0, MAX_RATE_HZ, lo_open=True)
    if "noise_std_nT" in cfg and "noise_density_nT_rtHz" in cfg:
        raise ScenarioError(f"{section}.noise_std_nT: give either noise_std_nT or noise_density_nT_rtHz")
    if "noise_std_nT" in cfg:
        std = get_float(cfg, "noise_std_nT", section, 0.0, 0.0, MAX_NOISE_NT)
        density = std / np.sqrt(0.5 * rate)
    else:
        density = get_float(
            cfg,
            "noise_density_nT_rtHz",
            section,
            DEFAULT_NOISE_DENSITY_NT_RTHZ,
            0.0,
            MAX_NOISE_NT,
        )
    return dict(
        **distortion,
        noise_density_nT_rtHz=density,
        bias_drift_nT_rtHz=get_float(cfg, "bias_drift_nT_rtHz", section, 0.0, 0.0, MAX_DRIFT_NT_RTHZ),
        quantisation_nT=get_float(cfg, "quantisation_nT", section, 0.0, 0.0, MAX_NOISE_NT),
        rate_Hz=rate,
        lever_arm_m=get_array(
            cfg,
            "lever_arm_m",
            section,
            (3,),
            DEFAULT_LEVER_ARM_M,
            -MAX_LEVER_ARM_M,
            MAX_LEVER_ARM_M,
        ),
    )


def _random_rotation(rng: np.random.Generator) -> NDArray[np.float64]:
    """A rotation matrix drawn uniformly (Haar measure) by QR of a Gaussian matrix."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0.0:
        q[:, 0] = -q[:, 0]
    return q


def _draw_distortion(
    cfg: Mapping[str, Any], rng: np.random.Generator, section: str
) -> dict[str, NDArray[np.float64]]:
    """Draw every distortion parameter from the configured distributions (fixed order)."""
    lo_hi = get_array(
        cfg,
        "hard_iron_range_nT",
        section,
        (2,),
        DEFAULT_HARD_IRON_RANGE_NT,
        0.0,
        MAX_HARD_IRON_NT,
    )
    if lo_hi[0] > lo_hi[1]:
        raise ScenarioError(
            f"{section}.hard_iron_range_nT: {lo_hi.tolist()} must be [low, high] with low <= high"
        )
    spread = get_float(
        cfg,
        "soft_iron_axis_spread",
        section,
        DEFAULT_SOFT_IRON_AXIS_SPREAD,
        0.0,
        MAX_SOFT_IRON_SPREAD,
    )
    mis_std_rad = np.deg2rad(
        get_array(
            cfg,
            "misalignment_std_deg",
            section,
            (3,),
            DEFAULT_MISALIGNMENT_STD_DEG,
            0.0,
            MAX_MISALIGNMENT_STD_DEG,
        )
    )
    c_std = get_float(
        cfg,
        "current_coeff_std_nT_per_A",
        section,
        DEFAULT_CURRENT_COEFF_STD_NT_PER_A,
        0.0,
        MAX_CURRENT_COEFF_NT_PER_A,
    )
    n_k = _n_thrusters(cfg, section)

    axes = _random_rotation(rng)
    scales = 1.0 + spread * (rng.uniform(size=3) - 0.5)
    misalignment = np.clip(rng.standard_normal(3) * mis_std_rad, -MAX_MISALIGNMENT_RAD, MAX_MISALIGNMENT_RAD)
    magnitude = rng.uniform(lo_hi[0], lo_hi[1], size=3)
    sign = np.where(rng.uniform(size=3) < 0.5, -1.0, 1.0)
    coeffs = rng.standard_normal((3, n_k)) * c_std
    soft = axes @ np.diag(scales) @ axes.T
    return {
        "soft_iron": 0.5 * (soft + soft.T),
        "misalignment_rotvec_rad": misalignment,
        "hard_iron_nT": magnitude * sign,
        "current_coeffs_nT_per_A": coeffs,
    }


def _n_thrusters(cfg: Mapping[str, Any], section: str) -> int:
    value = cfg.get("n_thrusters", None)
    if "current_coeffs_nT_per_A" in cfg:
        arr = np.asarray(cfg["current_coeffs_nT_per_A"], dtype=object)
        k = arr.shape[1] if arr.ndim == 2 else -1
        if value is not None and value != k:
            raise ScenarioError(
                f"{section}.n_thrusters: {show(value)} disagrees with the {k} columns of "
                "current_coeffs_nT_per_A"
            )
        if k >= 0:
            return k
    return get_int(cfg, "n_thrusters", section, DEFAULT_N_THRUSTERS, 0, MAX_THRUSTERS)


def _explicit_distortion(cfg: Mapping[str, Any], section: str, n_k: int) -> dict[str, NDArray[np.float64]]:
    """The distortion parameters given explicitly in ``cfg``, validated."""
    out: dict[str, NDArray[np.float64]] = {}
    if "soft_iron" in cfg:
        s = get_array(cfg, "soft_iron", section, (3, 3), None, -1.0, 2.0)
        if np.max(np.abs(s - s.T)) > SOFT_IRON_SYMMETRY_TOL:
            raise ScenarioError(f"{section}.soft_iron: {s.tolist()} must be symmetric")
        eig = np.linalg.eigvalsh(s)
        lo, hi = SOFT_IRON_EIG_RANGE
        if eig[0] < lo or eig[-1] > hi:
            raise ScenarioError(
                f"{section}.soft_iron: eigenvalues {np.round(eig, 6).tolist()} out of range; "
                f"allowed [{lo:g}, {hi:g}]"
            )
        out["soft_iron"] = s
    if "misalignment_rotvec_rad" in cfg and "misalignment_rotvec_deg" in cfg:
        raise ScenarioError(
            f"{section}.misalignment_rotvec_deg: give either misalignment_rotvec_rad or "
            "misalignment_rotvec_deg"
        )
    max_deg = float(np.rad2deg(MAX_MISALIGNMENT_RAD))
    if "misalignment_rotvec_rad" in cfg:
        out["misalignment_rotvec_rad"] = get_array(
            cfg,
            "misalignment_rotvec_rad",
            section,
            (3,),
            None,
            -MAX_MISALIGNMENT_RAD,
            MAX_MISALIGNMENT_RAD,
        )
    if "misalignment_rotvec_deg" in cfg:
        out["misalignment_rotvec_rad"] = np.deg2rad(
            get_array(cfg, "misalignment_rotvec_deg", section, (3,), None, -max_deg, max_deg)
        )
    if "hard_iron_nT" in cfg:
        out["hard_iron_nT"] = get_array(
            cfg, "hard_iron_nT", section, (3,), None, -MAX_HARD_IRON_NT, MAX_HARD_IRON_NT
        )
    if "current_coeffs_nT_per_A" in cfg:
        out["current_coeffs_nT_per_A"] = get_array(
            cfg,
            "current_coeffs_nT_per_A",
            section,
            (3, n_k),
            None,
            -MAX_CURRENT_COEFF_NT_PER_A,
            MAX_CURRENT_COEFF_NT_PER_A,
        )
    return out
