"""Magnetic anomaly sources in the mission's local NED frame.

Positions are metres north, east and down of the mission origin (down positive, so a
source below the water surface has a positive down coordinate); field vectors are NED in
nT. Every source has ``field_ned(points_m) -> (n, 3)``, ``to_dict()`` and
``from_config(dict)``; :class:`SourceSet` superposes any number of them.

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

from asvsim.config import (
    check_table,
    get_float,
    get_int,
    get_interval,
    get_vector,
    show,
)
from asvsim.errors import FieldModelError, ScenarioError

#: mu0 / (4 pi) in nT m / A: ``B[nT] = MU0_4PI_NT * m[A m^2] / r[m]^3`` for a dipole.
MU0_4PI_NT = 1e-7 * 1e9
#: mu0 in nT m / A: ``B = mu0 M`` inside a magnetised body adds this times M [A/m].
MU0_NT = 4.0 * math.pi * MU0_4PI_NT
#: Source-point pairs evaluated per vectorised chunk (bounds memory, keeps data in cache).
PAIR_CHUNK = 2**14
#: Spectral modes evaluated per chunk of points, same purpose.
MODE_CHUNK = 2**16


def _as_points(points_m: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(points_m, float)
    if p.ndim == 1 and p.shape == (3,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise FieldModelError(f"points_m must have shape (n, 3), got {np.shape(points_m)}")
    return p


def _grid_points(north_m: NDArray, east_m: NDArray, down_m: float) -> NDArray[np.float64]:
    """(ny * nx, 3) NED points of the grid north_m x east_m at one depth, rows north-major."""
    gn, ge = np.meshgrid(north_m, east_m, indexing="ij")
    return np.column_stack([gn.ravel(), ge.ravel(), np.full(gn.size, float(down_m))])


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
        return self.field_ned(_grid_points(nn, ee, down_m)).reshape(len(nn), len(ee), 3)

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description; ``from_config(to_dict())`` rebuilds the same source."""

    @classmethod
    @abstractmethod
    def from_config(cls, cfg: Mapping, where: str = "source") -> Source:
        """Build from a scenario table; bad keys or values raise ScenarioError naming ``where``."""


# --------------------------------------------------------------------------- dipole
def dipole_field(positions_m: ArrayLike, moments_Am2: ArrayLike, points_m: ArrayLike) -> NDArray[np.float64]:
    """Summed field of point dipoles, vectorised over dipoles and points.

    Parameters
    ----------
    positions_m : array_like, shape (k, 3)
        Dipole positions, local NED metres.
    moments_Am2 : array_like, shape (k, 3)
        Dipole moments, NED components in A m^2.
    points_m : array_like, shape (n, 3)
        Evaluation points, local NED metres.

    Returns
    -------
    ndarray, shape (n, 3)
        ``sum_k mu0 / (4 pi r^3) (3 (m_k . r_hat) r_hat - m_k)`` in nT, with ``r`` from the
        dipole to the point. A point exactly at a dipole gets NaN.

    Notes
    -----
    Work is done in chunks of about :data:`PAIR_CHUNK` dipole-point pairs, so memory stays
    bounded (a few MB) for any number of points.
    """
    pos = np.asarray(positions_m, float).reshape(-1, 3)
    mom = np.asarray(moments_Am2, float).reshape(-1, 3)
    pts = _as_points(points_m)
    out = np.zeros((pts.shape[0], 3))
    if pos.shape[0] == 0 or pts.shape[0] == 0:
        return out
    mx, my, mz = mom[:, 0], mom[:, 1], mom[:, 2]
    step = max(1, PAIR_CHUNK // pos.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        for s in range(0, pts.shape[0], step):
            p = pts[s : s + step]
            dx = p[:, 0, None] - pos[:, 0]
            dy = p[:, 1, None] - pos[:, 1]
            dz = p[:, 2, None] - pos[:, 2]
            r2 = dx * dx
            r2 += dy * dy
            r2 += dz * dz
            ir2 = 1.0 / r2
            ir3 = np.sqrt(ir2)
            ir3 *= ir2
            a = dx * mx
            a += dy * my
            a += dz * mz
            a *= ir2
            a *= ir3
            a *= 3.0
            out[s : s + step, 0] = np.einsum("ij,ij->i", a, dx) - ir3 @ mx
            out[s : s + step, 1] = np.einsum("ij,ij->i", a, dy) - ir3 @ my
            out[s : s + step, 2] = np.einsum("ij,ij->i", a, dz) - ir3 @ mz
    out *= MU0_4PI_NT
    return out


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
        cfg = check_table(cfg, where, ("type", "position_m", "moment_Am2"), ("position_m", "moment_Am2"))
        _check_type(cfg, cls.kind, where)
        return cls(get_vector(cfg, "position_m", where, 3), get_vector(cfg, "moment_Am2", where, 3))

    def __repr__(self) -> str:
        return f"Dipole(position_m={self.position_m.tolist()}, moment_Am2={self.moment_Am2.tolist()})"


def _check_type(cfg: Mapping, kind: str, where: str) -> None:
    if "type" in cfg and cfg["type"] != kind:
        raise ScenarioError(f"{where}.type = {show(cfg['type'])}, expected {show(kind)}")


# ---------------------------------------------------------------------------- prism
def _safe_arctan(y: NDArray, x: NDArray) -> NDArray:
    """arctan(y / x) on the principal branch, with the x -> 0 limit +-pi/2 (0 when y = 0).

    Call inside ``np.errstate(divide="ignore", invalid="ignore")``.
    """
    return np.where(x != 0.0, np.arctan(y / x), 0.5 * np.pi * np.sign(y))


def _safe_log_sum(a: NDArray, r: NDArray, rho2: NDArray) -> NDArray:
    """log(a + r) for r = sqrt(a^2 + rho2), without cancellation when a < 0.

    For a < 0 it uses log(a + r) = log(rho2) - log(r - a); the log(rho2) term is dropped
    when rho2 = 0 (it cancels between the two corners that share it). Call inside
    ``np.errstate(divide="ignore", invalid="ignore")``.
    """
    neg = a < 0.0
    lr = np.log(np.where(rho2 > 0.0, rho2, 1.0))
    return np.where(neg, lr - np.log(np.where(neg, r - a, 1.0)), np.log(np.where(neg, 1.0, a + r)))


#: Corner signs of the prism sum, +1 at an upper bound, -1 at a lower one, (2, 2, 2) flat.
_CORNER_SIGN = np.array(
    [(2 * i - 1) * (2 * j - 1) * (2 * k - 1) for i in (0, 1) for j in (0, 1) for k in (0, 1)], float
)
_CORNER_INDEX = np.array([(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def prism_tensor(
    points_m: ArrayLike,
    north_m: tuple[float, float],
    east_m: tuple[float, float],
    down_m: tuple[float, float],
) -> NDArray[np.float64]:
    """Second derivatives of the Newtonian potential of a unit-density rectangular prism.

    ``T_ij = d^2/dx_i dx_j  integral_prism dV' / |r - r'|`` (dimensionless) at each point,
    the kernel of both the gravity gradient and (Poisson's relation) the magnetic field:
    ``H = T M / (4 pi)`` for a uniform magnetisation M. With corner offsets
    ``(u, v, w) = corner - point``, ``R = |(u, v, w)|`` and sign s (+1 upper, -1 lower
    bound per axis): ``T_xx = -sum s atan(v w / (u R))`` (cyclic for yy, zz) and
    ``T_xy = sum s log(w + R)`` (cyclic for xz, yz).

    Parameters
    ----------
    points_m : array_like, shape (n, 3)
        Local NED points in metres.
    north_m, east_m, down_m : (float, float)
        Extent of the prism along each axis, lower < upper.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        Symmetric tensors; trace 0 outside the prism, -4 pi inside.
    """
    p = _as_points(points_m)
    bounds = np.array([north_m, east_m, down_m], float)  # (3, 2)
    # corner offsets, shape (3, n, 8): axis 0 is (u, v, w)
    corners = bounds[np.arange(3)[:, None], _CORNER_INDEX.T]  # (3, 8)
    d = corners[:, None, :] - p.T[:, :, None]
    u, v, w = d
    sq = d * d
    r = np.sqrt(sq.sum(axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        # diagonal: atan(v w / (u R)), atan(u w / (v R)), atan(u v / (w R))
        num = np.stack([v * w, u * w, u * v])
        diag = -np.einsum("k,cnk->cn", _CORNER_SIGN, _safe_arctan(num, d * r))
        # off-diagonal xy, xz, yz: log(w + R), log(v + R), log(u + R)
        a = np.stack([w, v, u])
        rho2 = np.stack([sq[0] + sq[1], sq[0] + sq[2], sq[1] + sq[2]])
        off = np.einsum("k,cnk->cn", _CORNER_SIGN, _safe_log_sum(a, r, rho2))
    txx, tyy, tzz = diag
    txy, txz, tyz = off
    return np.stack(
        [
            np.stack([txx, txy, txz], -1),
            np.stack([txy, tyy, tyz], -1),
            np.stack([txz, tyz, tzz], -1),
        ],
        -2,
    )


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
        p = _as_points(points_m)
        inside = np.ones(p.shape[0], bool)
        for k, (lo, hi) in enumerate((self.north_m, self.east_m, self.down_m)):
            inside &= (p[:, k] > lo) & (p[:, k] < hi)
        return inside

    def field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        p = _as_points(points_m)
        t = prism_tensor(p, self.north_m, self.east_m, self.down_m)
        b = MU0_4PI_NT * (t @ self.magnetization_Am)
        b[self.contains(p)] += MU0_NT * self.magnetization_Am
        return b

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
        keys = ("north_m", "east_m", "down_m", "magnetization_Am")
        cfg = check_table(cfg, where, ("type", *keys), keys)
        _check_type(cfg, cls.kind, where)
        return cls(
            get_interval(cfg, "north_m", where),
            get_interval(cfg, "east_m", where),
            get_interval(cfg, "down_m", where),
            get_vector(cfg, "magnetization_Am", where, 3),
        )

    def __repr__(self) -> str:
        return (
            f"Prism(north_m={self.north_m}, east_m={self.east_m}, down_m={self.down_m}, "
            f"magnetization_Am={self.magnetization_Am.tolist()})"
        )


# ------------------------------------------------------------------------ random field
#: Upper wavenumber cut as a multiple of 1/depth: the field power there is exp(-2 * this).
K_DEPTH_CUT = 20.0
#: Points of the radial wavenumber grid used to sample the spectrum.
N_SPECTRUM_GRID = 4096


def direction_ned(inclination_deg: float, declination_deg: float) -> NDArray[np.float64]:
    """Unit NED vector of an inclination (down positive) and declination (east of north)."""
    i, d = math.radians(inclination_deg), math.radians(declination_deg)
    return np.array([math.cos(i) * math.cos(d), math.cos(i) * math.sin(d), math.sin(i)])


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

    def _radial_density(self, k: NDArray) -> NDArray:
        """Field power per unit log k at down = 0, up to a constant: k^2 * k^2 P(k) e^(-2kh)."""
        kl = k * self.correlation_length_m
        log_p = -0.5 * self.spectral_exponent * np.log1p(kl * kl)
        return np.exp(4.0 * np.log(k) + log_p - 2.0 * k * self.depth_m)

    def _draw_modes(self) -> None:
        rng = np.random.default_rng(self.seed)
        k_min = 2.0 * math.pi / self.extent_m
        k_max = K_DEPTH_CUT / self.depth_m
        if self.min_wavelength_m is not None:
            k_max = min(k_max, 2.0 * math.pi / self.min_wavelength_m)
        if not k_max > k_min:
            raise FieldModelError(
                f"RandomField has an empty wavenumber band: extent_m = {self.extent_m:g} must "
                f"exceed the shortest wavelength {2.0 * math.pi / k_max:g} m"
            )
        # Inverse-CDF sampling of log k, stratified so the realised spectrum is smooth.
        grid = np.linspace(math.log(k_min), math.log(k_max), N_SPECTRUM_GRID)
        dens = self._radial_density(np.exp(grid))
        cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))])
        cdf /= cdf[-1]
        u = (np.arange(self.n_modes) + rng.random(self.n_modes)) / self.n_modes
        k = np.exp(np.interp(u, cdf, grid))
        theta = rng.uniform(0.0, 2.0 * math.pi, self.n_modes)
        sigma = (rng.standard_normal(self.n_modes) + 1j * rng.standard_normal(self.n_modes)) / math.sqrt(2.0)
        khat = np.stack([np.cos(theta), np.sin(theta)], -1)
        m = self.magnetization_direction_ned
        big_theta = 1j * (khat @ m[:2]) + m[2]  # m . (i k_hat, 1)
        c = sigma * big_theta
        # m . B of mode j at down = 0 is Re[c_j Theta_j exp(i phase)]: RMS^2 = sum |c Theta|^2 / 2
        rms = math.sqrt(0.5 * float(np.sum(np.abs(c * big_theta) ** 2)))
        scale = self.amplitude_nT / rms if rms > 0.0 else 0.0
        self._k = k
        self._kvec = khat * k[:, None]
        self._khat = khat
        self._c = c * scale

    def field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        p = _as_points(points_m)
        if np.any(p[:, 2] >= self.depth_m):
            bad = p[p[:, 2] >= self.depth_m, 2][0]
            raise FieldModelError(
                f"RandomField is defined above its magnetised sheet at depth {self.depth_m:g} m; "
                f"got a point at down = {bad:g} m"
            )
        out = np.empty((p.shape[0], 3))
        a, b = self._c.real, self._c.imag
        kn, ke = self._khat[:, 0], self._khat[:, 1]
        # B = cos(phase) g @ w_cos + sin(phase) g @ w_sin, g = exp(k down), per mode j:
        # north -g khat_n (a sin + b cos), east likewise, down g (a cos - b sin).
        w_cos = np.stack([-b * kn, -b * ke, a], axis=1)
        w_sin = np.stack([-a * kn, -a * ke, -b], axis=1)
        step = max(1, MODE_CHUNK // self.n_modes)
        for s in range(0, p.shape[0], step):
            q = p[s : s + step]
            phase = q[:, :2] @ self._kvec.T
            z = q[:, 2]
            if np.all(z == z[0]):  # one depth (a truth grid, a level sensor): fold g in
                g = np.exp(self._k * z[0])
                out[s : s + step] = np.cos(phase) @ (w_cos * g[:, None])
                out[s : s + step] += np.sin(phase) @ (w_sin * g[:, None])
            else:
                g = np.exp(np.outer(z, self._k))
                out[s : s + step] = (np.cos(phase) * g) @ w_cos
                out[s : s + step] += (np.sin(phase) * g) @ w_sin
        return out

    def field_ned_grid(self, north_m: ArrayLike, east_m: ArrayLike, down_m: float) -> NDArray[np.float64]:
        """:meth:`Source.field_ned_grid`, separably: each mode's phase k . p is k_n n + k_e e, so
        cos and sin of it come from the angle sums of ``len(north) + len(east)`` evaluations per
        mode rather than ``len(north) x len(east)``; the sum over modes is then one matrix product
        per component (same values as :meth:`field_ned` to rounding)."""
        nn, ee = np.asarray(north_m, float), np.asarray(east_m, float)
        if down_m >= self.depth_m:
            raise FieldModelError(
                f"RandomField is defined above its magnetised sheet at depth {self.depth_m:g} m; "
                f"got a grid at down = {down_m:g} m"
            )
        a, b = self._c.real, self._c.imag
        kn, ke = self._khat[:, 0], self._khat[:, 1]
        g = np.exp(self._k * down_m)
        w_cos = np.stack([-b * kn, -b * ke, a], axis=1) * g[:, None]
        w_sin = np.stack([-a * kn, -a * ke, -b], axis=1) * g[:, None]
        pn, pe = np.outer(nn, self._kvec[:, 0]), np.outer(ee, self._kvec[:, 1])
        cn, sn, ce, se = np.cos(pn), np.sin(pn), np.cos(pe), np.sin(pe)
        # cos(pn + pe) w_c + sin(pn + pe) w_s = cn (ce w_c + se w_s) + sn (ce w_s - se w_c)
        left = np.hstack([cn, sn])  # (ny, 2M)
        out = np.empty((len(nn), len(ee), 3))
        for c in range(3):
            right = np.vstack([w_cos[:, c, None] * ce.T + w_sin[:, c, None] * se.T,
                               w_sin[:, c, None] * ce.T - w_cos[:, c, None] * se.T])  # fmt: skip
            out[:, :, c] = left @ right
        return out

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

    KEYS: ClassVar[tuple[str, ...]] = (
        "amplitude_nT",
        "correlation_length_m",
        "spectral_exponent",
        "depth_m",
        "extent_m",
        "n_modes",
        "inclination_deg",
        "declination_deg",
        "min_wavelength_m",
        "seed",
    )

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
        cfg = check_table(cfg, where, ("type", *cls.KEYS), ("amplitude_nT", "correlation_length_m"))
        _check_type(cfg, cls.kind, where)
        mw = cfg.get("min_wavelength_m")
        try:
            return cls(
                amplitude_nT=get_float(cfg, "amplitude_nT", where, lo=0.0, hi=1e6),
                correlation_length_m=get_float(
                    cfg, "correlation_length_m", where, lo=0.0, hi=1e6, lo_open=True
                ),
                spectral_exponent=get_float(cfg, "spectral_exponent", where, 3.0, lo=0.0, hi=20.0),
                depth_m=get_float(cfg, "depth_m", where, 20.0, lo=0.0, hi=1e5, lo_open=True),
                extent_m=get_float(cfg, "extent_m", where, 2000.0, lo=0.0, hi=1e7, lo_open=True),
                n_modes=get_int(cfg, "n_modes", where, 400, lo=1, hi=100_000),
                inclination_deg=get_float(
                    cfg, "inclination_deg", where, default_direction_deg[0], -90.0, 90.0
                ),
                declination_deg=get_float(
                    cfg, "declination_deg", where, default_direction_deg[1], -360.0, 360.0
                ),
                min_wavelength_m=None
                if mw is None
                else get_float(cfg, "min_wavelength_m", where, lo=0.0, hi=1e7, lo_open=True),
                seed=get_int(cfg, "seed", where, None, lo=0),
                rng=rng,
            )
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
        p = _as_points(points_m)
        out = dipole_field(self._dip_pos, self._dip_mom, p)
        for s in self._others:
            out += s.field_ned(p)
        return out

    def field_ned_grid(self, north_m: ArrayLike, east_m: ArrayLike, down_m: float) -> NDArray[np.float64]:
        """Summed anomaly field (ny, nx, 3) in nT on a grid at one depth (see
        :meth:`Source.field_ned_grid`)."""
        nn, ee = np.asarray(north_m, float), np.asarray(east_m, float)
        pts = _grid_points(nn, ee, down_m)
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
        if not isinstance(items, (list, tuple)):
            raise ScenarioError(f"{where} must be a list of tables")
        for i, item in enumerate(items):
            w = f"{where}[{i}]"
            if not isinstance(item, Mapping) or "type" not in item:
                raise ScenarioError(f"{w} must be a table with a 'type' key")
            kind = item["type"]
            if kind not in SOURCE_TYPES:
                raise ScenarioError(f"{w}.type = {show(kind)} is unknown; allowed: {', '.join(SOURCE_TYPES)}")
            if kind == RandomField.kind:
                out.append(RandomField.from_config(item, w, rng=rng))
            else:
                out.append(SOURCE_TYPES[kind].from_config(item, w))
        return cls(out)
