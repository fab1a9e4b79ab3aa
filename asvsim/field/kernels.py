"""Forward kernels of the anomaly sources.

Positions are local NED metres (down positive), fields NED nT. The source classes of
:mod:`asvsim.field.sources` hold the parameters and call these; they can also be called on
raw arrays (many dipoles at once, many prisms at once, a prism's tensor, spectral modes).

- :func:`dipole_field`: summed field of point dipoles.
- :func:`prism_tensor` / :func:`prism_field`: uniformly magnetised rectangular prisms, closed
  form (Bhattacharyya 1964; the prism-gravity-gradient kernels of Plouff 1976 / Nagy et al.
  2000 via Poisson's relation).
- :class:`Modes`, :func:`draw_modes`, :func:`modes_field`, :func:`modes_field_grid`: a sum of
  random spectral modes, each an exact potential field (the random geology of
  :class:`~asvsim.field.sources.RandomField`).

The dipole and prism functions take ``backend="numba"`` (default: the compiled kernels of
:mod:`asvsim.field.kernels_jit`, parallel over points, faster than harmonica's parallel
kernels, see ``benchmarks/bench_peers.py``) or ``backend="numpy"`` (the vectorised numpy
reference they are tested against). Both give the same values to rounding.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import FieldModelError
from asvsim.field import kernels_jit as kj

#: Vacuum magnetic permeability mu0 in N / A^2 (T m / A), CODATA 2018 (Tiesinga et al.
#: 2021): 1.25663706212e-6, relative standard uncertainty 1.5e-10. Since the 2019 SI
#: redefinition mu0 is measured, no longer exactly ``4 pi 1e-7``; the CODATA value is about
#: 5.5e-10 larger (the value harmonica uses, so fields agree with it to rounding).
MU0 = 1.25663706212e-6
#: mu0 in nT m / A: ``B = mu0 M`` inside a magnetised body adds this times M [A/m].
MU0_NT = MU0 * 1e9
#: mu0 / (4 pi) in nT m / A: ``B[nT] = MU0_4PI_NT * m[A m^2] / r[m]^3`` for a dipole
#: (100.000000055, CODATA 2018).
MU0_4PI_NT = MU0_NT / (4.0 * math.pi)
#: Implementations of the dipole and prism kernels: compiled (default) and the numpy reference.
BACKENDS = ("numba", "numpy")
#: Source-point pairs evaluated per vectorised chunk (bounds memory, keeps data in cache).
PAIR_CHUNK = 2**14
#: Spectral modes evaluated per chunk of points, same purpose.
MODE_CHUNK = 2**16
#: Upper wavenumber cut as a multiple of 1/depth: the field power there is exp(-2 * this).
K_DEPTH_CUT = 20.0
#: Points of the radial wavenumber grid used to sample the spectrum.
N_SPECTRUM_GRID = 4096


def as_points(points_m: ArrayLike) -> NDArray[np.float64]:
    """``points_m`` as a float (n, 3) array (one point (3,) becomes (1, 3)); FieldModelError else."""
    p = np.asarray(points_m, float)
    if p.ndim == 1 and p.shape == (3,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise FieldModelError(f"points_m must have shape (n, 3), got {np.shape(points_m)}")
    return p


def grid_points(north_m: NDArray, east_m: NDArray, down_m: float) -> NDArray[np.float64]:
    """(ny * nx, 3) NED points of the grid north_m x east_m at one depth, rows north-major."""
    gn, ge = np.meshgrid(north_m, east_m, indexing="ij")
    return np.column_stack([gn.ravel(), ge.ravel(), np.full(gn.size, float(down_m))])


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise FieldModelError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")


def _columns(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """The three columns of an (n, 3) array as contiguous 1-D arrays."""
    return tuple(np.ascontiguousarray(a[:, c]) for c in range(3))


def direction_ned(inclination_deg: float, declination_deg: float) -> NDArray[np.float64]:
    """Unit NED vector of an inclination (down positive) and declination (east of north)."""
    i, d = math.radians(inclination_deg), math.radians(declination_deg)
    return np.array([math.cos(i) * math.cos(d), math.cos(i) * math.sin(d), math.sin(i)])


# ------------------------------------------------------------------------- dipoles
def dipole_field(
    positions_m: ArrayLike, moments_Am2: ArrayLike, points_m: ArrayLike, *, backend: str = "numba"
) -> NDArray[np.float64]:
    """Summed field of point dipoles at points.

    Parameters
    ----------
    positions_m : array_like, shape (k, 3)
        Dipole positions, local NED metres.
    moments_Am2 : array_like, shape (k, 3)
        Dipole moments, NED components in A m^2.
    points_m : array_like, shape (n, 3)
        Evaluation points, local NED metres.
    backend : {"numba", "numpy"}
        The compiled kernel (parallel over points) or the numpy reference (chunks of about
        :data:`PAIR_CHUNK` dipole-point pairs, so memory stays bounded).

    Returns
    -------
    ndarray, shape (n, 3)
        NED field in nT, ``B = sum_k mu0 / (4 pi) (3 (m_k . r) r / r^5 - m_k / r^3)`` with
        ``r`` from dipole k to the point and mu0 CODATA 2018 (:data:`MU0`). A point exactly at
        a dipole gets NaN.
    """
    _check_backend(backend)
    if backend == "numba":
        pos = np.ascontiguousarray(np.asarray(positions_m, float).reshape(-1, 3))
        mom = np.ascontiguousarray(np.asarray(moments_Am2, float).reshape(-1, 3))
        if pos.shape != mom.shape:
            raise FieldModelError(f"positions_m {pos.shape} and moments_Am2 {mom.shape} differ in shape")
        px, py, pz = _columns(as_points(points_m))
        b = np.zeros((3, px.size))
        if pos.shape[0] * px.size >= kj.PARALLEL_MIN_DIPOLE_PAIRS:
            kj.dipole_sum(px, py, pz, pos, mom, b[0], b[1], b[2])
        else:
            n_blocks = (px.size + kj.DIPOLE_BLOCK - 1) // kj.DIPOLE_BLOCK
            kj.dipole_blocks(px, py, pz, pos, mom, b[0], b[1], b[2], 0, n_blocks)
        b *= MU0_4PI_NT
        return b.T.copy()
    return _dipole_field_numpy(positions_m, moments_Am2, points_m)


def _dipole_field_numpy(positions_m: ArrayLike, moments_Am2: ArrayLike, points_m: ArrayLike) -> NDArray:
    """The numpy reference of :func:`dipole_field`, vectorised over chunks of pairs."""
    pos = np.asarray(positions_m, float).reshape(-1, 3)
    mom = np.asarray(moments_Am2, float).reshape(-1, 3)
    pts = as_points(points_m)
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


# -------------------------------------------------------------------------- prisms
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
    *,
    backend: str = "numba",
) -> NDArray[np.float64]:
    """Second derivatives of the Newtonian potential of a unit-density rectangular prism.

    ``T_ij = d^2/dx_i dx_j  integral_prism dV' / |r - r'|`` (dimensionless) at each point,
    the kernel of both the gravity gradient and (Poisson's relation) the magnetic field:
    ``H = T M / (4 pi)`` for a uniform magnetisation M. With corner offsets
    ``(u, v, w) = corner - point``, ``R = |(u, v, w)|`` and sign s (+1 upper, -1 lower
    bound per axis): ``T_xx = -sum s atan(v w / (u R))`` (cyclic for yy, zz) and
    ``T_xy = sum s log(w + R)`` (cyclic for xz, yz); the arctangent takes its limit
    ``+-pi/2`` at ``u R = 0`` and the log is evaluated as ``log(rho^2) - log(R - w)`` for
    ``w < 0`` (no cancellation; ``rho^2 = u^2 + v^2``, its log dropped when 0, where it
    cancels between two corners), so points on faces and edges get finite values.

    Parameters
    ----------
    points_m : array_like, shape (n, 3)
        Local NED points in metres.
    north_m, east_m, down_m : (float, float)
        Extent of the prism along each axis, lower < upper.
    backend : {"numba", "numpy"}
        Compiled kernel (:func:`asvsim.field.kernels_jit.prism_tensor_point`) or the numpy
        reference.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        Symmetric tensors; trace 0 outside the prism, -4 pi inside.
    """
    _check_backend(backend)
    if backend == "numba":
        p = np.ascontiguousarray(as_points(points_m))
        bound = np.ascontiguousarray(np.array([north_m, east_m, down_m], float).reshape(6))
        out = np.empty((p.shape[0], 3, 3))
        if p.shape[0] >= kj.PARALLEL_MIN_PRISM_PAIRS:
            kj.prism_tensor_points(p, bound, out)
        else:
            kj.prism_tensor_rows(p, bound, out, 0, p.shape[0])
        return out
    return _prism_tensor_numpy(points_m, north_m, east_m, down_m)


def _prism_tensor_numpy(
    points_m: ArrayLike,
    north_m: tuple[float, float],
    east_m: tuple[float, float],
    down_m: tuple[float, float],
) -> NDArray[np.float64]:
    """The numpy reference of :func:`prism_tensor`, vectorised over points and corners."""
    p = as_points(points_m)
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


def prism_contains(
    points_m: ArrayLike,
    north_m: tuple[float, float],
    east_m: tuple[float, float],
    down_m: tuple[float, float],
) -> NDArray[np.bool_]:
    """True for points strictly inside the prism ``north_m x east_m x down_m``."""
    p = as_points(points_m)
    inside = np.ones(p.shape[0], bool)
    for k, (lo, hi) in enumerate((north_m, east_m, down_m)):
        inside &= (p[:, k] > lo) & (p[:, k] < hi)
    return inside


def prism_field(
    points_m: ArrayLike,
    north_m: ArrayLike,
    east_m: ArrayLike,
    down_m: ArrayLike,
    magnetization_Am: ArrayLike,
    *,
    backend: str = "numba",
) -> NDArray[np.float64]:
    """Summed field of uniformly magnetised rectangular prisms at points.

    Parameters
    ----------
    points_m : array_like, shape (n, 3)
        Local NED points in metres.
    north_m, east_m, down_m : array_like, shape (2,) or (k, 2)
        Extents (lower, upper) of one prism or of k prisms along north, east and down.
    magnetization_Am : array_like, shape (3,) or (k, 3)
        Uniform magnetisation of each prism, NED components in A/m.
    backend : {"numba", "numpy"}
        Compiled kernel (parallel over points, :func:`asvsim.field.kernels_jit.prism_sum`)
        or the numpy reference (one :func:`prism_tensor` per prism).

    Returns
    -------
    ndarray, shape (n, 3)
        NED field in nT: outside a prism ``B = mu0 T M / (4 pi)``, strictly inside
        ``B = mu0 (T M / (4 pi) + M)``, ``T`` being :func:`prism_tensor` and mu0 CODATA 2018
        (:data:`MU0`); summed over the prisms.
    """
    _check_backend(backend)
    p = np.ascontiguousarray(as_points(points_m))
    ext = [np.asarray(e, float).reshape(-1, 2) for e in (north_m, east_m, down_m)]
    mag = np.asarray(magnetization_Am, float).reshape(-1, 3)
    if not ext[0].shape[0] == ext[1].shape[0] == ext[2].shape[0] == mag.shape[0]:
        raise FieldModelError(
            f"prism_field: north_m, east_m, down_m and magnetization_Am give different prism counts "
            f"{[e.shape[0] for e in ext] + [mag.shape[0]]}"
        )
    if backend == "numba":
        bounds = np.ascontiguousarray(np.concatenate(ext, axis=1))  # (k, 6): n0 n1 e0 e1 d0 d1
        out = np.zeros((p.shape[0], 3))
        mag = np.ascontiguousarray(mag)
        if bounds.shape[0] * p.shape[0] >= kj.PARALLEL_MIN_PRISM_PAIRS:
            kj.prism_sum(p, bounds, mag, MU0_4PI_NT, MU0_NT, out)
        else:
            kj.prism_rows(p, bounds, mag, MU0_4PI_NT, MU0_NT, out, 0, p.shape[0])
        return out
    out = np.zeros((p.shape[0], 3))
    for n_m, e_m, d_m, m in zip(*ext, mag, strict=True):
        t = _prism_tensor_numpy(p, n_m, e_m, d_m)
        out += MU0_4PI_NT * (t @ m)
        out[prism_contains(p, n_m, e_m, d_m)] += MU0_NT * m
    return out


# ------------------------------------------------------------------ spectral modes
class Modes(NamedTuple):
    """Spectral modes ``B_j = Re[c_j (i khat_j, 1) exp(i kvec_j . (n, e) + k_j d)]``.

    ``k`` (M,) wavenumbers (rad/m), ``khat`` (M, 2) unit horizontal directions, ``kvec``
    (M, 2) = ``khat * k``, ``c`` (M,) complex amplitudes (nT).
    """

    k: NDArray[np.float64]
    khat: NDArray[np.float64]
    kvec: NDArray[np.float64]
    c: NDArray[np.complex128]


def draw_modes(
    seed: int,
    n_modes: int,
    amplitude_nT: float,
    correlation_length_m: float,
    spectral_exponent: float,
    depth_m: float,
    extent_m: float,
    min_wavelength_m: float | None,
    direction_ned: NDArray[np.float64],
) -> Modes:
    """Draw the spectral modes of a random magnetised sheet (see
    :class:`~asvsim.field.sources.RandomField` for the model and the parameters).

    Wavenumbers by stratified inverse-CDF sampling of the field's radial power per unit log k,
    ``k^4 P(k) exp(-2 k depth)``, between ``2 pi / extent_m`` and ``K_DEPTH_CUT / depth_m`` (or
    ``2 pi / min_wavelength_m``); uniform directions; complex-normal amplitudes scaled so the
    RMS of the field along ``direction_ned`` over the plane down = 0 is ``amplitude_nT``.
    """
    rng = np.random.default_rng(seed)
    k_min = 2.0 * math.pi / extent_m
    k_max = K_DEPTH_CUT / depth_m
    if min_wavelength_m is not None:
        k_max = min(k_max, 2.0 * math.pi / min_wavelength_m)
    if not k_max > k_min:
        raise FieldModelError(
            f"RandomField has an empty wavenumber band: extent_m = {extent_m:g} must "
            f"exceed the shortest wavelength {2.0 * math.pi / k_max:g} m"
        )
    # Inverse-CDF sampling of log k, stratified so the realised spectrum is smooth.
    grid = np.linspace(math.log(k_min), math.log(k_max), N_SPECTRUM_GRID)
    kg = np.exp(grid)
    kl = kg * correlation_length_m
    log_p = -0.5 * spectral_exponent * np.log1p(kl * kl)
    dens = np.exp(4.0 * np.log(kg) + log_p - 2.0 * kg * depth_m)  # k^2 * k^2 P(k) e^(-2kh)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))])
    cdf /= cdf[-1]
    u = (np.arange(n_modes) + rng.random(n_modes)) / n_modes
    k = np.exp(np.interp(u, cdf, grid))
    theta = rng.uniform(0.0, 2.0 * math.pi, n_modes)
    sigma = (rng.standard_normal(n_modes) + 1j * rng.standard_normal(n_modes)) / math.sqrt(2.0)
    khat = np.stack([np.cos(theta), np.sin(theta)], -1)
    m = direction_ned
    big_theta = 1j * (khat @ m[:2]) + m[2]  # m . (i k_hat, 1)
    c = sigma * big_theta
    # m . B of mode j at down = 0 is Re[c_j Theta_j exp(i phase)]: RMS^2 = sum |c Theta|^2 / 2
    rms = math.sqrt(0.5 * float(np.sum(np.abs(c * big_theta) ** 2)))
    scale = amplitude_nT / rms if rms > 0.0 else 0.0
    return Modes(k, khat, khat * k[:, None], c * scale)


def _mode_weights(modes: Modes) -> tuple[NDArray, NDArray]:
    # B = cos(phase) g @ w_cos + sin(phase) g @ w_sin, g = exp(k down), per mode j:
    # north -g khat_n (a sin + b cos), east likewise, down g (a cos - b sin).
    a, b = modes.c.real, modes.c.imag
    kn, ke = modes.khat[:, 0], modes.khat[:, 1]
    return np.stack([-b * kn, -b * ke, a], axis=1), np.stack([-a * kn, -a * ke, -b], axis=1)


def modes_field(modes: Modes, points_m: ArrayLike) -> NDArray[np.float64]:
    """Summed field (n, 3) in nT of the modes at local NED points (n, 3).

    Work is done in chunks of about :data:`MODE_CHUNK` mode-point pairs; a chunk at one depth
    (a truth grid, a level sensor) folds the depth factor into the weights.
    """
    p = as_points(points_m)
    out = np.empty((p.shape[0], 3))
    w_cos, w_sin = _mode_weights(modes)
    step = max(1, MODE_CHUNK // len(modes.k))
    for s in range(0, p.shape[0], step):
        q = p[s : s + step]
        phase = q[:, :2] @ modes.kvec.T
        z = q[:, 2]
        if np.all(z == z[0]):
            g = np.exp(modes.k * z[0])
            out[s : s + step] = np.cos(phase) @ (w_cos * g[:, None])
            out[s : s + step] += np.sin(phase) @ (w_sin * g[:, None])
        else:
            g = np.exp(np.outer(z, modes.k))
            out[s : s + step] = (np.cos(phase) * g) @ w_cos
            out[s : s + step] += (np.sin(phase) * g) @ w_sin
    return out


def modes_field_grid(
    modes: Modes, north_m: NDArray[np.float64], east_m: NDArray[np.float64], down_m: float
) -> NDArray[np.float64]:
    """:func:`modes_field` on the grid ``north_m x east_m`` at one depth, (ny, nx, 3), separably.

    Each mode's phase k . p is k_n n + k_e e, so cos and sin of it come from the angle sums of
    ``len(north) + len(east)`` evaluations per mode rather than ``len(north) x len(east)``; the
    sum over modes is then one matrix product per component (same values to rounding).
    """
    nn, ee = np.asarray(north_m, float), np.asarray(east_m, float)
    w_cos, w_sin = _mode_weights(modes)
    g = np.exp(modes.k * down_m)
    w_cos = w_cos * g[:, None]
    w_sin = w_sin * g[:, None]
    pn, pe = np.outer(nn, modes.kvec[:, 0]), np.outer(ee, modes.kvec[:, 1])
    cn, sn, ce, se = np.cos(pn), np.sin(pn), np.cos(pe), np.sin(pe)
    # cos(pn + pe) w_c + sin(pn + pe) w_s = cn (ce w_c + se w_s) + sn (ce w_s - se w_c)
    left = np.hstack([cn, sn])  # (ny, 2M)
    out = np.empty((len(nn), len(ee), 3))
    for c in range(3):
        right = np.vstack([w_cos[:, c, None] * ce.T + w_sin[:, c, None] * se.T,
                           w_sin[:, c, None] * ce.T - w_cos[:, c, None] * se.T])  # fmt: skip
        out[:, :, c] = left @ right
    return out
