"""Synthetic survey tracks and anomaly fields for tests and benchmarks of the mapping chain.

These are deliberately simple and independent of the simulator: a lawnmower track of
straight lines, a field made of Gaussian bumps and of vertical-dipole-like anomalies.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


def lawnmower(
    width_m: float,
    height_m: float,
    line_spacing_m: float,
    sample_spacing_m: float,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> tuple[NDArray, NDArray]:
    """Positions of a north-south lawnmower survey with straight turns.

    Parameters
    ----------
    width_m, height_m : float
        Extent in easting and northing (metres).
    line_spacing_m, sample_spacing_m : float
        Distance between lines and between samples along a line (metres).
    origin_m : (float, float)
        South-west corner (easting_m, northing_m).

    Returns
    -------
    xy : ndarray (n, 2)
        Positions (easting_m, northing_m) in survey order.
    line_id : ndarray (n,)
        Index of the line of each sample (0, 1, ...).
    """
    xs = np.arange(0.0, width_m + 1e-9, line_spacing_m)
    ys = np.arange(0.0, height_m + 1e-9, sample_spacing_m)
    pts, ids = [], []
    for k, x in enumerate(xs):
        yy = ys if k % 2 == 0 else ys[::-1]
        pts.append(np.column_stack([np.full_like(yy, x), yy]))
        ids.append(np.full(yy.size, k))
    xy = np.vstack(pts) + np.asarray(origin_m, float)
    return xy, np.concatenate(ids)


@dataclass(frozen=True)
class BumpField:
    """Sum of isotropic Gaussian bumps: ``sum_k a_k exp(-|x - c_k|^2 / (2 w_k^2))`` (nT)."""

    centres_m: NDArray
    amplitudes_nT: NDArray
    widths_m: NDArray

    def __call__(self, xy: NDArray) -> NDArray:
        d2 = ((np.asarray(xy, float)[:, None, :] - self.centres_m[None]) ** 2).sum(-1)
        return (self.amplitudes_nT * np.exp(-0.5 * d2 / self.widths_m**2)).sum(-1)


def random_bumps(
    rng: np.random.Generator,
    extent_m: tuple[float, float, float, float],
    n_bumps: int = 12,
    amplitude_nT: float = 50.0,
    width_m: tuple[float, float] = (20.0, 60.0),
) -> BumpField:
    """A random :class:`BumpField` over ``extent_m = (xmin, xmax, ymin, ymax)``."""
    x0, x1, y0, y1 = extent_m
    c = np.column_stack([rng.uniform(x0, x1, n_bumps), rng.uniform(y0, y1, n_bumps)])
    a = amplitude_nT * rng.standard_normal(n_bumps)
    w = rng.uniform(*width_m, n_bumps)
    return BumpField(c, a, w)


def dipole_anomaly(centres_m: NDArray, depths_m: NDArray, strengths: NDArray) -> Callable[[NDArray], NDArray]:
    """Total-field-like anomaly of vertical dipoles at depth (pole at the magnetic pole):
    ``a(r) = k (2 z^2 - rho^2) / (rho^2 + z^2)^(5/2)`` scaled so ``strengths`` are the peak nT.
    """
    centres_m = np.asarray(centres_m, float)
    depths_m = np.asarray(depths_m, float)
    strengths = np.asarray(strengths, float)

    def field(xy: NDArray) -> NDArray:
        rho2 = ((np.asarray(xy, float)[:, None, :] - centres_m[None]) ** 2).sum(-1)
        z2 = depths_m**2
        shape = (2 * z2 - rho2) / (rho2 + z2) ** 2.5 * (z2**1.5 / 2.0)
        return (strengths * shape).sum(-1)

    return field
