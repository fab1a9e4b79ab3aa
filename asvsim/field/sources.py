"""Magnetic anomaly sources in the mission's local NED frame.

Positions are metres north, east and down of the mission origin (down positive, so a
source below the water surface has a positive down coordinate); field vectors are NED in
nT. Every source has ``field_ned(points_m) -> (n, 3)``, ``to_dict()`` and
``from_config(dict)``; :class:`SourceSet` superposes any number of them. The classes hold and
check the parameters; the field arithmetic is in :mod:`asvsim.field.kernels`, the parsing of
scenario tables in :mod:`asvsim.field.source_config`.

Sources
-------
:class:`Dipole`
    Point dipole, ``B = mu0 / (4 pi r^3) (3 (m . r_hat) r_hat - m)``.
:class:`Prism`
    Uniformly magnetised rectangular prism, closed form (Bhattacharyya 1964; the
    prism-gravity-gradient kernels of Plouff 1976 / Nagy et al. 2000 via Poisson's relation).
:class:`RandomField`
    Band-limited random "geology": a magnetised sheet at a depth with a random,
    power-law magnetisation, synthesised by random spectral modes; every mode is an exact
    potential field, so the vector field is divergence- and curl-free at every point above
    the sheet.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import show
from asvsim.errors import FieldModelError, ScenarioError
from asvsim.field.kernels import (
    as_points,
    dipole_field,
    direction_ned,
    draw_modes,
    grid_points,
    modes_field,
    modes_field_grid,
    prism_contains,
    prism_field,
    prism_tensor,
)
from asvsim.field.source_config import (
    RANDOM_FIELD_KEYS,
    dipole_args,
    prism_args,
    random_field_args,
    typed_items,
)


def _vec3(value: ArrayLike, name: str) -> NDArray[np.float64]:
    v = np.asarray(value, float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise FieldModelError(f"{name} must be 3 finite numbers (north, east, down), got {show(value)}")
    return v


class Source(ABC):
    """A magnetic anomaly source in the local NED frame."""

    #: Name of the source type in scenario files and truth.json.
    kind: ClassVar[str]

    @abstractmethod
    def field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        """Anomaly field at points.

        Parameters
        ----------
        points_m : array_like, shape (n, 3)
            Local NED positions in metres (down positive).

        Returns
        -------
        ndarray, shape (n, 3)
            Field (north, east, down) in nT.
        """

    def field_ned_grid(self, north_m: ArrayLike, east_m: ArrayLike, down_m: float) -> NDArray[np.float64]:
        """Anomaly field on the grid ``north_m`` x ``east_m`` at one depth.

        Parameters
        ----------
        north_m, east_m : array_like, shapes (ny,) and (nx,)
            Grid lines, local NED metres.
        down_m : float
            Depth of the grid (m, down positive).

        Returns
        -------
        ndarray, shape (ny, nx, 3)
            Field (north, east, down) in nT at (north_m[i], east_m[j], down_m).
        """
        nn, ee = np.asarray(north_m, float), np.asarray(east_m, float)
        return self.field_ned(grid_points(nn, ee, down_m)).reshape(len(nn), len(ee), 3)

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description; ``from_config(to_dict())`` rebuilds the same source."""

    @classmethod
    @abstractmethod
    def from_config(cls, cfg: Mapping, where: str = "source") -> Source:
        """Build from a scenario table; bad keys or values raise ScenarioError naming ``where``."""


# --------------------------------------------------------------------------- dipole
class Dipole(Source):
    """A point magnetic dipole.

    Parameters
    ----------
    position_m : array_like, shape (3,)
        Local NED position in metres (down positive).
    moment_Am2 : array_like, shape (3,)
        Moment in A m^2, NED components. A steel hull of a few tonnes is of order
        1e3-1e4 A m^2; a car about 100-200 A m^2.
    """

    kind = "dipole"

    def __init__(self, position_m: ArrayLike, moment_Am2: ArrayLike) -> None:
        self.position_m = _vec3(position_m, "position_m")
        self.moment_Am2 = _vec3(moment_Am2, "moment_Am2")

    def field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        return dipole_field(self.position_m[None], self.moment_Am2[None], points_m)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": self.kind,
            "position_m": self.position_m.tolist(),
            "moment_Am2": self.moment_Am2.tolist(),
        }

    @classmethod
    def from_config(cls, cfg: Mapping, where: str = "dipole") -> Dipole:
        return cls(**dipole_args(cfg, where, cls.kind))

    def __repr__(self) -> str:
        return f"Dipole(position_m={self.position_m.tolist()}, moment_Am2={self.moment_Am2.tolist()})"


# ---------------------------------------------------------------------------- prism
class Prism(Source):
    """A uniformly magnetised right rectangular prism with faces along the NED axes.

    Parameters
    ----------
    north_m, east_m, down_m : (float, float)
        Extent (lower, upper) along north, east and down in metres, local frame.
    magnetization_Am : array_like, shape (3,)
        Uniform magnetisation in A/m, NED components (induced: susceptibility times the
        core field / mu0; basalt is about 1-10 A/m, sediments 1e-3-1e-2 A/m).

    Notes
    -----
    Outside the prism ``B = mu0 T M / (4 pi)``; inside ``B = mu0 (T M / (4 pi) + M)``. The
    field is finite on faces and diverges logarithmically on edges (NaN/inf exactly on
    an edge or corner).
    """

    kind = "prism"

    def __init__(
        self,
        north_m: Sequence[float],
        east_m: Sequence[float],
        down_m: Sequence[float],
        magnetization_Am: ArrayLike,
    ) -> None:
        self.north_m = self._interval(north_m, "north_m")
        self.east_m = self._interval(east_m, "east_m")
        self.down_m = self._interval(down_m, "down_m")
        self.magnetization_Am = _vec3(magnetization_Am, "magnetization_Am")

    @staticmethod
    def _interval(v: Sequence[float], name: str) -> tuple[float, float]:
        a = np.asarray(v, float).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)) or not a[0] < a[1]:
            raise FieldModelError(f"{name} must be (lower, upper) with lower < upper, got {show(v)}")
        return float(a[0]), float(a[1])

    @property
    def volume_m3(self) -> float:
        """Volume in m^3."""
        return (
            (self.north_m[1] - self.north_m[0])
            * (self.east_m[1] - self.east_m[0])
            * (self.down_m[1] - self.down_m[0])
        )

    @property
    def centre_m(self) -> NDArray[np.float64]:
        """Centre in local NED metres."""
        return np.array([sum(self.north_m), sum(self.east_m), sum(self.down_m)]) / 2.0

    @property
    def moment_Am2(self) -> NDArray[np.float64]:
        """Total moment M V in A m^2 (the far-field equivalent dipole)."""
        return self.magnetization_Am * self.volume_m3

    def contains(self, points_m: ArrayLike) -> NDArray[np.bool_]:
        """True for points strictly inside the prism."""
        return prism_contains(points_m, self.north_m, self.east_m, self.down_m)

    def field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        return prism_field(points_m, self.north_m, self.east_m, self.down_m, self.magnetization_Am)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": self.kind,
            "north_m": list(self.north_m),
            "east_m": list(self.east_m),
            "down_m": list(self.down_m),
            "magnetization_Am": self.magnetization_Am.tolist(),
        }

    @classmethod
    def from_config(cls, cfg: Mapping, where: str = "prism") -> Prism:
        return cls(**prism_args(cfg, where, cls.kind))

    def __repr__(self) -> str:
        return (
            f"Prism(north_m={self.north_m}, east_m={self.east_m}, down_m={self.down_m}, "
            f"magnetization_Am={self.magnetization_Am.tolist()})"
        )


# ------------------------------------------------------------------------ random field


class RandomField(Source):
    """Band-limited random geological anomaly: a magnetised sheet with a random magnetisation.

    The sheet lies at ``depth_m`` below the origin plane (down = 0). Its magnetisation
    (direction given by ``inclination_deg``/``declination_deg``) has an isotropic
    power spectrum ``P(k) = (1 + (k * correlation_length_m)^2) ^ (-spectral_exponent / 2)``
    (a von Karman form: flat below ``1/correlation_length_m``, power law ``k^-beta`` above),
    for wavelengths up to ``extent_m`` (and down to ``min_wavelength_m`` if given). The
    field is synthesised by ``n_modes`` random spectral modes (wavenumbers drawn from the
    field's radial power spectrum ``k^3 P(k) exp(-2 k depth)``, random directions and
    phases, complex-normal amplitudes). Each mode is ``B = Re[c (i kn/k, i ke/k, 1)
    exp(i (kn n + ke e) + k d)]``, the gradient of a harmonic potential, so the field is
    exactly divergence- and curl-free; it decays upward as ``exp(-k height)`` and is
    defined for every point above the sheet (``down < depth_m``).

    Parameters
    ----------
    amplitude_nT : float
        RMS, over the plane down = 0, of the field component along the magnetisation
        direction (for induced magnetisation this is the total-field anomaly a survey
        sees, to first order). Realised exactly for the drawn modes (infinite-plane mean).
    correlation_length_m : float
        Correlation length of the magnetisation (m), > 0.
    spectral_exponent : float
        High-wavenumber power-law exponent beta of the magnetisation spectrum, >= 0.
    depth_m : float
        Depth of the magnetised sheet below down = 0 (m), > 0. Sets the shortest
        wavelengths the field keeps (about 2 pi depth_m).
    extent_m : float
        Longest wavelength (m), about the survey size; > 0.
    n_modes : int
        Number of spectral modes (cost is linear in it). Default 400.
    inclination_deg, declination_deg : float
        Magnetisation direction (default vertical, down).
    min_wavelength_m : float or None
        Optional shortest wavelength.
    seed : int or None
        Seed of the mode draw. If None, one is drawn from ``rng`` (so ``to_dict`` always
        records a seed that rebuilds the same field).
    rng : numpy.random.Generator or None
        Used only to draw ``seed`` when ``seed`` is None.
    """

    kind = "random_field"

    def __init__(
        self,
        amplitude_nT: float,
        correlation_length_m: float,
        spectral_exponent: float = 3.0,
        depth_m: float = 20.0,
        extent_m: float = 2000.0,
        n_modes: int = 400,
        inclination_deg: float = 90.0,
        declination_deg: float = 0.0,
        min_wavelength_m: float | None = None,
        seed: int | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        checks = (
            ("amplitude_nT", amplitude_nT, 0.0, False),
            ("correlation_length_m", correlation_length_m, 0.0, True),
            ("spectral_exponent", spectral_exponent, 0.0, False),
            ("depth_m", depth_m, 0.0, True),
            ("extent_m", extent_m, 0.0, True),
        )
        for name, val, lo, open_ in checks:
            v = float(val)
            if not math.isfinite(v) or v < lo or (open_ and v == lo):
                raise FieldModelError(
                    f"RandomField {name} = {show(val)} must be {'>' if open_ else '>='} {lo:g}"
                )
        if int(n_modes) < 1:
            raise FieldModelError(f"RandomField n_modes = {show(n_modes)} must be >= 1")
        if min_wavelength_m is not None and not float(min_wavelength_m) > 0.0:
            raise FieldModelError(f"RandomField min_wavelength_m = {show(min_wavelength_m)} must be > 0")
        self.amplitude_nT = float(amplitude_nT)
        self.correlation_length_m = float(correlation_length_m)
        self.spectral_exponent = float(spectral_exponent)
        self.depth_m = float(depth_m)
        self.extent_m = float(extent_m)
        self.n_modes = int(n_modes)
        self.inclination_deg = float(inclination_deg)
        self.declination_deg = float(declination_deg)
        self.min_wavelength_m = None if min_wavelength_m is None else float(min_wavelength_m)
        if seed is None:
            rng = rng if rng is not None else np.random.default_rng()
            seed = int(rng.integers(0, 2**63 - 1))
        self.seed = int(seed)
        self._draw_modes()

    @property
    def magnetization_direction_ned(self) -> NDArray[np.float64]:
        """Unit NED magnetisation direction."""
        return direction_ned(self.inclination_deg, self.declination_deg)

    def _draw_modes(self) -> None:
        self._modes = draw_modes(
            self.seed,
            self.n_modes,
            self.amplitude_nT,
            self.correlation_length_m,
            self.spectral_exponent,
            self.depth_m,
            self.extent_m,
            self.min_wavelength_m,
            self.magnetization_direction_ned,
        )

    def field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        p = as_points(points_m)
        if np.any(p[:, 2] >= self.depth_m):
            bad = p[p[:, 2] >= self.depth_m, 2][0]
            raise FieldModelError(
                f"RandomField is defined above its magnetised sheet at depth {self.depth_m:g} m; "
                f"got a point at down = {bad:g} m"
            )
        return modes_field(self._modes, p)

    def field_ned_grid(self, north_m: ArrayLike, east_m: ArrayLike, down_m: float) -> NDArray[np.float64]:
        """:meth:`Source.field_ned_grid`, separably over north and east (:func:`modes_field_grid`)."""
        nn, ee = np.asarray(north_m, float), np.asarray(east_m, float)
        if down_m >= self.depth_m:
            raise FieldModelError(
                f"RandomField is defined above its magnetised sheet at depth {self.depth_m:g} m; "
                f"got a grid at down = {down_m:g} m"
            )
        return modes_field_grid(self._modes, nn, ee, down_m)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": self.kind,
            "amplitude_nT": self.amplitude_nT,
            "correlation_length_m": self.correlation_length_m,
            "spectral_exponent": self.spectral_exponent,
            "depth_m": self.depth_m,
            "extent_m": self.extent_m,
            "n_modes": self.n_modes,
            "inclination_deg": self.inclination_deg,
            "declination_deg": self.declination_deg,
            "min_wavelength_m": self.min_wavelength_m,
            "seed": self.seed,
        }

    KEYS: ClassVar[tuple[str, ...]] = RANDOM_FIELD_KEYS

    @classmethod
    def from_config(
        cls,
        cfg: Mapping,
        where: str = "random_field",
        rng: np.random.Generator | None = None,
        default_direction_deg: tuple[float, float] = (90.0, 0.0),
    ) -> RandomField:
        """Build from a table; ``seed`` absent -> drawn from ``rng``; direction defaults to
        ``default_direction_deg`` (inclination, declination), e.g. the core field's."""
        args = random_field_args(cfg, where, default_direction_deg, cls.kind)
        try:
            return cls(**args, rng=rng)
        except FieldModelError as exc:
            raise ScenarioError(f"{where}: {exc}") from None

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items() if k != "type")
        return f"RandomField({args})"


# ------------------------------------------------------------------------- superposition
#: Source types by their ``type`` name in scenario files and truth.json.
SOURCE_TYPES: dict[str, type[Source]] = {c.kind: c for c in (Dipole, Prism, RandomField)}


class SourceSet:
    """Superposition of anomaly sources; dipoles are evaluated together in one batch.

    Parameters
    ----------
    sources : iterable of Source
        The sources (any mix of types). Empty means a zero anomaly.
    """

    def __init__(self, sources: Iterable[Source] = ()) -> None:
        self.sources: tuple[Source, ...] = tuple(sources)
        for s in self.sources:
            if not isinstance(s, Source):
                raise FieldModelError(f"SourceSet takes Source objects, got {type(s).__name__}")
        dips = [s for s in self.sources if isinstance(s, Dipole)]
        self._dip_pos = np.array([d.position_m for d in dips]).reshape(-1, 3)
        self._dip_mom = np.array([d.moment_Am2 for d in dips]).reshape(-1, 3)
        self._others = tuple(s for s in self.sources if not isinstance(s, Dipole))

    def __len__(self) -> int:
        return len(self.sources)

    def __iter__(self):
        return iter(self.sources)

    def field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        """Summed anomaly field (n, 3) in nT at local NED points (n, 3) in metres."""
        p = as_points(points_m)
        out = dipole_field(self._dip_pos, self._dip_mom, p)
        for s in self._others:
            out += s.field_ned(p)
        return out

    def field_ned_grid(self, north_m: ArrayLike, east_m: ArrayLike, down_m: float) -> NDArray[np.float64]:
        """Summed anomaly field (ny, nx, 3) in nT on a grid at one depth (see
        :meth:`Source.field_ned_grid`)."""
        nn, ee = np.asarray(north_m, float), np.asarray(east_m, float)
        pts = grid_points(nn, ee, down_m)
        out = dipole_field(self._dip_pos, self._dip_mom, pts).reshape(len(nn), len(ee), 3)
        for s in self._others:
            out += s.field_ned_grid(nn, ee, down_m)
        return out

    def to_dict(self) -> list[dict[str, Any]]:
        """List of the sources' dicts (each with its ``type``)."""
        return [s.to_dict() for s in self.sources]

    @classmethod
    def from_config(
        cls,
        items: Sequence[Mapping],
        where: str = "sources",
        rng: np.random.Generator | None = None,
    ) -> SourceSet:
        """Rebuild from a list of source dicts carrying a ``type`` key (as ``to_dict`` writes)."""
        out: list[Source] = []
        for kind, item, w in typed_items(items, where, SOURCE_TYPES):
            if kind == RandomField.kind:
                out.append(RandomField.from_config(item, w, rng=rng))
            else:
                out.append(SOURCE_TYPES[kind].from_config(item, w))
        return cls(out)


__all__ = [
    "SOURCE_TYPES",
    "Dipole",
    "Prism",
    "RandomField",
    "Source",
    "SourceSet",
    # the kernels the classes use, also importable from here
    "dipole_field",
    "direction_ned",
    "prism_tensor",
]
