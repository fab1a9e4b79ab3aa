"""Decorrugation (micro-levelling): remove the line-parallel stripes levelling leaves.

Residual level errors are nearly constant along a line and change from line to line: on a grid
they are stripes parallel to the lines, whose energy sits at wavenumbers k nearly
perpendicular to the lines with across-line wavelengths of two to a few line spacings. The
corrugation grid is the levelled grid filtered by (Minty 1991, "Simple micro-levelling for
aeromagnetic data", Exploration Geophysics 22, 591-592; Geosoft's DECORR)

    N(k) = B(k_across) * |cos theta|^p,     B(k) = 1 / (1 + (k_c / |k|)^(2 n))

with ``k_across`` the wavenumber component across the lines, theta the angle between k and the
across-line direction (the directional cosine filter: only structure elongated along the lines
passes), B a high-pass Butterworth filter of order ``n`` with cut-off wavenumber
``k_c = 1 / (cutoff_factor x line spacing)`` (only across-line wavelengths shorter than a few
spacings, i.e. line-to-line steps, not regional trends) and ``p`` the cosine power. The
corrugation grid is sampled back at the samples (bilinear), smoothed along each line by a
running mean over the cut-off wavelength (levelling errors vary slowly along a line), clipped
to ``limit_nT`` when given, and subtracted.

The grid is a linear interpolation of the survey lines' cell means (nearest-value fill outside
their hull, mirror padding against wrap-around) with ``CELLS_PER_SPACING`` cells per line
spacing. Anomalies that are themselves elongated along the lines and narrower than the cut-off
pass the filter too:
decorrugation is an optional step, and the crossover RMS before and after it says what it did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import LevellingError
from asvsim.processing.lines import axis_difference_rad

#: Cut-off wavelength across the lines as a multiple of the line spacing (Minty 1991 suggests
#: a few line spacings; 4 keeps the steps between neighbouring lines and leaves regional trends).
CUTOFF_FACTOR = 4.0
#: Butterworth order and directional-cosine power (Geosoft DECORR defaults are of this size).
BUTTERWORTH_ORDER = 8
COSINE_POWER = 2.0
#: Grid cells per line spacing for the corrugation grid.
CELLS_PER_SPACING = 4


@dataclass(frozen=True)
class Decorrugation:
    """Result of :func:`decorrugate`: the per-sample correction and the filter's settings."""

    correction_nT: NDArray
    line_spacing_m: float
    line_direction_deg: float
    cutoff_wavelength_m: float
    cell_m: float

    def to_dict(self) -> dict:
        c = self.correction_nT
        return {
            "line_spacing_m": self.line_spacing_m,
            "line_direction_deg": self.line_direction_deg,
            "cutoff_wavelength_m": self.cutoff_wavelength_m,
            "cell_m": self.cell_m,
            "correction_rms_nT": float(np.sqrt(np.mean(c**2))) if c.size else float("nan"),
            "correction_max_abs_nT": float(np.max(np.abs(c))) if c.size else float("nan"),
        }


def survey_geometry(xy: ArrayLike, lines: dict) -> tuple[float, float]:
    """(line spacing m, dominant line direction deg) of the non-tie lines.

    The direction is the length-weighted axial mean of the lines' courses; the spacing the
    median distance between the mid-points of lines adjacent across that direction (only
    parallel lines, within 20 degrees, of the dominant axis count).
    """
    xy = np.asarray(xy, float)
    lid, tie = np.asarray(lines["line_id"]), np.asarray(lines["is_tie"])
    course = np.deg2rad(np.asarray(lines["course_deg"]))
    ids = np.unique(lid[(lid >= 0) & (tie == 0)])
    if ids.size < 2:
        raise LevellingError("decorrugation needs at least two parallel survey lines")
    mids, axes, weights = [], [], []
    for k in ids:
        m = lid == k
        mids.append(xy[m].mean(axis=0))
        axes.append(np.angle(np.mean(np.exp(1j * course[m]))))
        weights.append(m.sum())
    axes, mids = np.asarray(axes), np.asarray(mids)
    dom = float(np.mod(0.5 * np.angle(np.sum(np.asarray(weights) * np.exp(2j * axes))), np.pi))
    par = axis_difference_rad(axes, dom) < np.deg2rad(20.0)
    across = np.array([np.cos(dom), -np.sin(dom)])  # unit vector (east, north) across the axis
    pos = np.sort(mids[par] @ across)
    gaps = np.diff(pos)
    gaps = gaps[gaps > 1e-6 * max(np.ptp(pos), 1.0)]
    if gaps.size == 0:
        raise LevellingError("decorrugation: the survey lines do not lie side by side")
    return float(np.median(gaps)), float(np.rad2deg(dom))


def corrugation_filter(kx: NDArray, ky: NDArray, direction_rad: float, kc: float, order: int, power: float):
    """N(k) of the module doc on wavenumbers (cycles/m) ``kx`` east, ``ky`` north, for lines
    along ``direction_rad`` (clockwise from north)."""
    along = np.array([np.sin(direction_rad), np.cos(direction_rad)])  # (east, north)
    k_al = kx * along[0] + ky * along[1]
    k_ac = kx * along[1] - ky * along[0]
    kk = np.hypot(k_al, k_ac)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_t = np.where(kk > 0, np.abs(k_ac) / kk, 0.0)
        hp = np.where(np.abs(k_ac) > 0, 1.0 / (1.0 + (kc / np.abs(k_ac)) ** (2 * order)), 0.0)
    return hp * cos_t**power


def decorrugate(
    xy: ArrayLike,
    values: ArrayLike,
    lines: dict,
    line_spacing_m: float | None = None,
    line_direction_deg: float | None = None,
    cutoff_factor: float = CUTOFF_FACTOR,
    order: int = BUTTERWORTH_ORDER,
    cosine_power: float = COSINE_POWER,
    limit_nT: float | None = None,
) -> Decorrugation:
    """Estimate the corrugation at each sample (module doc); subtract ``correction_nT``.

    Parameters
    ----------
    xy : (n, 2) easting_m, northing_m.
    values : (n,) levelled values (nT).
    lines : segmentation columns (line_id, is_tie, course_deg) of these samples.
    line_spacing_m, line_direction_deg : float, optional
        Spacing and direction (clockwise from grid north) of the survey lines; from
        :func:`survey_geometry` when None.
    cutoff_factor, order, cosine_power : float
        Cut-off wavelength in line spacings, Butterworth order, cosine power.
    limit_nT : float, optional
        Clip the correction to +-limit.

    Returns
    -------
    Decorrugation
    """
    from scipy.interpolate import RegularGridInterpolator, griddata

    xy = np.asarray(xy, float)
    v = np.asarray(values, float)
    if line_spacing_m is None or line_direction_deg is None:
        sp, dr = survey_geometry(xy, lines)
        line_spacing_m = sp if line_spacing_m is None else line_spacing_m
        line_direction_deg = dr if line_direction_deg is None else line_direction_deg
    if not (line_spacing_m > 0 and cutoff_factor > 0):
        raise LevellingError(f"decorrugation: line spacing {line_spacing_m} and cut-off factor must be > 0")
    cell = line_spacing_m / CELLS_PER_SPACING
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    ge = np.arange(lo[0], hi[0] + cell, cell)
    gn = np.arange(lo[1], hi[1] + cell, cell)
    E, N = np.meshgrid(ge, gn)
    on = np.asarray(lines["line_id"]) >= 0
    # the grid of the survey lines alone (ties cross the stripes and would blur them): the
    # samples are averaged per cell first, then the cell means interpolated linearly
    use = on & (np.asarray(lines["is_tie"]) == 0)
    pts, vals = _cell_means(xy[use], v[use], lo, cell)
    G = griddata(pts, vals, (E, N), method="linear")
    miss = ~np.isfinite(G)
    if miss.any():
        G[miss] = griddata(pts, vals, (E[miss], N[miss]), method="nearest")
    mean = G.mean()
    P = np.pad(G - mean, ((G.shape[0], G.shape[0]), (G.shape[1], G.shape[1])), mode="symmetric")
    ky = np.fft.fftfreq(P.shape[0], cell)[:, None]
    kx = np.fft.fftfreq(P.shape[1], cell)[None, :]
    filt = corrugation_filter(kx, ky, np.deg2rad(line_direction_deg), 1.0 / (cutoff_factor * line_spacing_m),
                              order, cosine_power)  # fmt: skip
    noise = np.real(np.fft.ifft2(np.fft.fft2(P) * filt))[
        G.shape[0] : 2 * G.shape[0], G.shape[1] : 2 * G.shape[1]
    ]
    interp = RegularGridInterpolator((gn, ge), noise, bounds_error=False, fill_value=0.0)
    raw = interp(np.column_stack([xy[:, 1], xy[:, 0]]))
    corr = np.zeros(v.size)
    lid = np.asarray(lines["line_id"])
    window_m = cutoff_factor * line_spacing_m
    for k in np.unique(lid[use]):  # the survey lines: ties do not carry the lines' stripes
        idx = np.flatnonzero(lid == k)
        corr[idx] = _running_mean_along(xy[idx], raw[idx], window_m)
    if limit_nT is not None:
        corr = np.clip(corr, -limit_nT, limit_nT)
    return Decorrugation(corr, float(line_spacing_m), float(line_direction_deg), float(window_m), float(cell))


def _cell_means(xy: NDArray, v: NDArray, origin: NDArray, cell: float) -> tuple[NDArray, NDArray]:
    """Mean position and value of the samples in each occupied cell of size ``cell``."""
    ij = np.floor((xy - origin) / cell).astype(np.int64)
    key = ij[:, 0] * (1 << 32) + ij[:, 1]
    _u, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    px = np.bincount(inv, xy[:, 0]) / cnt
    py = np.bincount(inv, xy[:, 1]) / cnt
    return np.column_stack([px, py]), np.bincount(inv, v) / cnt


def _running_mean_along(xy: NDArray, v: NDArray, window_m: float) -> NDArray:
    """Centred running mean of ``v`` over ``window_m`` of distance along the line."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    c = np.concatenate([[0.0], np.cumsum(v)])
    lo = np.searchsorted(s, s - 0.5 * window_m, side="left")
    hi = np.searchsorted(s, s + 0.5 * window_m, side="right")
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)
