"""The hidden anomaly of a survey episode: drawn sources, evaluated once on the map grid.

Each reset draws a :class:`asvsim.field.RandomField` (band-limited "geology") plus a few
:class:`asvsim.field.Dipole` targets from the environment's Generator and evaluates their
summed NED field with numpy at the cell centres, at the sensor depth. The scalar the env
works with is the total-field anomaly Delta T = B_anomaly . f_hat, f_hat the unit direction of
the core field (first order in |B_anomaly| / |B_core|): what a calibrated magnetometer's F
minus the reference field measures. The step kernel samples this grid bilinearly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asvsim.errors import ScenarioError
from asvsim.field import Dipole, RandomField, SourceSet, direction_ned
from asvsim.sensors.magnetometer import DEFAULT_LEVER_ARM_M


@dataclass(frozen=True)
class AnomalyConfig:
    """How the hidden anomaly of an episode is drawn (ranges are uniform unless noted).

    Attributes
    ----------
    random_amplitude_nT : RMS range of the RandomField total-field anomaly.
    correlation_length_m : correlation length of the RandomField magnetisation.
    sheet_depth_m : depth range of the RandomField's magnetised sheet (sets the shortest
        wavelengths, about 2 pi depth).
    n_modes : RandomField spectral modes (reset cost is linear in it).
    dipole_count : (min, max) number of dipole targets (inclusive).
    dipole_depth_m : depth range of the dipoles.
    dipole_moment_Am2 : moment range, drawn log-uniform.
    remanence : weight of a random remanent direction added to the induced one.
    inclination_deg, declination_deg : direction of the core field (default: about that of
        the reference site of the scenarios, southern Korea) used for Delta T and induction.
    sensor_depth_m : depth of the magnetometer below the surface (the field is evaluated there).
    """

    random_amplitude_nT: tuple[float, float] = (5.0, 15.0)
    correlation_length_m: float = 15.0
    sheet_depth_m: tuple[float, float] = (6.0, 12.0)
    n_modes: int = 48
    dipole_count: tuple[int, int] = (1, 4)
    dipole_depth_m: tuple[float, float] = (6.0, 15.0)
    dipole_moment_Am2: tuple[float, float] = (50.0, 400.0)
    remanence: float = 0.5
    inclination_deg: float = 53.0
    declination_deg: float = -8.5
    sensor_depth_m: float = float(DEFAULT_LEVER_ARM_M[2])

    def __post_init__(self) -> None:
        for name in (
            "random_amplitude_nT",
            "sheet_depth_m",
            "dipole_depth_m",
            "dipole_moment_Am2",
            "dipole_count",
        ):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ScenarioError(f"env anomaly {name} = {(lo, hi)!r} must be a range 0 <= lo <= hi")
        if self.sheet_depth_m[0] <= self.sensor_depth_m or self.dipole_depth_m[0] <= self.sensor_depth_m:
            raise ScenarioError(
                f"env anomaly source depths must exceed sensor_depth_m = {self.sensor_depth_m:g} m"
            )
        if self.dipole_moment_Am2[0] <= 0:
            raise ScenarioError("env anomaly dipole_moment_Am2 must be > 0")
        if self.n_modes < 1:
            raise ScenarioError(f"env anomaly n_modes = {self.n_modes!r} must be >= 1")

    @property
    def field_direction_ned(self) -> np.ndarray:
        """Unit NED direction of the core field."""
        return direction_ned(self.inclination_deg, self.declination_deg)


def draw_sources(
    cfg: AnomalyConfig, bounds_m: tuple[float, float, float, float], rng: np.random.Generator
) -> SourceSet:
    """Draw an episode's anomaly sources over ``bounds_m = (n0, e0, n1, e1)`` from ``rng``."""
    n0, e0, n1, e1 = bounds_m
    f_hat = cfg.field_direction_ned
    extent = 2.0 * max(n1 - n0, e1 - e0)
    sources = []
    amp = rng.uniform(*cfg.random_amplitude_nT)
    depth = rng.uniform(*cfg.sheet_depth_m)
    seed = int(rng.integers(0, 2**63 - 1))
    if amp > 0:
        sources.append(
            RandomField(
                amp,
                cfg.correlation_length_m,
                depth_m=depth,
                extent_m=extent,
                n_modes=cfg.n_modes,
                inclination_deg=cfg.inclination_deg,
                declination_deg=cfg.declination_deg,
                seed=seed,
            )
        )
    k = int(rng.integers(cfg.dipole_count[0], cfg.dipole_count[1] + 1))
    lo, hi = np.log(cfg.dipole_moment_Am2)
    for _ in range(k):
        pos = np.array([rng.uniform(n0, n1), rng.uniform(e0, e1), rng.uniform(*cfg.dipole_depth_m)])
        direction = f_hat + cfg.remanence * _unit(rng.standard_normal(3))
        moment = math.exp(rng.uniform(lo, hi)) * _unit(direction)
        sources.append(Dipole(pos, moment))
    return SourceSet(sources)


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else np.array([0.0, 0.0, 1.0])


def anomaly_grid(
    sources: SourceSet, cfg: AnomalyConfig, n0: float, e0: float, cell_m: float, shape: tuple[int, int]
) -> np.ndarray:
    """Total-field anomaly Delta T (nT) of ``sources`` at the cell centres of a grid."""
    ny, nx = shape
    nn = n0 + (np.arange(ny) + 0.5) * cell_m
    ee = e0 + (np.arange(nx) + 0.5) * cell_m
    return sources.field_ned_grid(nn, ee, cfg.sensor_depth_m) @ cfg.field_direction_ned
