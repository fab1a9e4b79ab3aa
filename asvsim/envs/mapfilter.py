"""Per-cell Bayesian map estimator with local updates (numba), and grid sampling helpers.

The map is a regular grid of cells (centre of cell (i, j) at ``n0 + (i + 1/2) h``,
``e0 + (j + 1/2) h``). Each cell carries an independent Gaussian belief (mean m_c, variance
P_c) about the anomaly at its centre, prior N(0, sigma_p^2). A sample z taken at p updates
only the cells of a footprint around p (a square of ``radius`` cells each side), each by a
scalar Kalman step in which z observes the cell value through the spatial correlation of the
field: with rho_c = exp(-|c - p|^2 / (2 l^2)) the prior correlation between the field at the
cell centre and at p, the field difference has variance 2 sigma_p^2 (1 - rho_c), so

    r_c = sigma_z^2 + 2 sigma_p^2 (1 - rho_c),   K = P_c / (P_c + r_c),
    m_c <- m_c + K (z - m_c),                    P_c <- (1 - K) P_c.

Cells with rho_c below ``rho_min`` are skipped. This is the cheap local approximation of a
Gaussian-process posterior (cost: footprint size per sample, not map size). Its known
weakness: the field-difference error of nearby samples is correlated, not independent, so
repeated samples around one point make the neighbouring cells overconfident; the mean is
still a sensible local weighted average, and the env reports the true map error beside the
posterior variance.

The update also returns the change of the summed variance and of the summed squared error
against the truth grid, so rewards need no pass over the whole map.
"""

from __future__ import annotations

import math

import numpy as np

from asvsim.jit import kernel


@kernel(inline="always")
def cell_coords(n0, e0, cell, pn, pe):
    """Continuous cell coordinates (fi, fj) of a point: cell centres sit at integers."""
    return (pn - n0) / cell - 0.5, (pe - e0) / cell - 0.5


@kernel
def bilinear(grid, n0, e0, cell, pn, pe):
    """Bilinear interpolation of ``grid`` (values at cell centres) at (pn, pe), clamped."""
    ny, nx = grid.shape
    fi, fj = cell_coords(n0, e0, cell, pn, pe)
    fi = min(max(fi, 0.0), ny - 1.0)
    fj = min(max(fj, 0.0), nx - 1.0)
    i0 = min(int(fi), ny - 2)
    j0 = min(int(fj), nx - 2)
    ti = fi - i0
    tj = fj - j0
    return (1.0 - ti) * ((1.0 - tj) * grid[i0, j0] + tj * grid[i0, j0 + 1]) + ti * (
        (1.0 - tj) * grid[i0 + 1, j0] + tj * grid[i0 + 1, j0 + 1]
    )


@kernel
def local_update(
    mean, var, truth, water, n0, e0, cell, pn, pe, z, noise_var, prior_var, corr_len, radius, rho_min, rho_e
):
    """Kalman-update the cells around sample ``z`` taken at (pn, pe), in place.

    Parameters
    ----------
    mean, var : (ny, nx) map mean (nT) and variance (nT^2), updated.
    truth : (ny, nx) true anomaly at the cell centres (nT), for the error bookkeeping only.
    water : (ny, nx) uint8, 1 where the cell is surveyable water.
    n0, e0, cell : grid origin (m, local north/east) and cell size (m).
    z : the sample (nT); noise_var its noise variance (nT^2).
    prior_var : sigma_p^2 (nT^2); corr_len : l (m); radius : footprint half-width (cells).
    rho_min : smallest correlation that still updates a cell.
    rho_e : (>= 2 radius + 1,) scratch for the east factors of the correlation.

    Returns
    -------
    (d_var, d_se) : change of the summed variance and of the summed squared error (nT^2).
    """
    ny, nx = mean.shape
    fi, fj = cell_coords(n0, e0, cell, pn, pe)
    ic = int(math.floor(fi + 0.5))
    jc = int(math.floor(fj + 0.5))
    inv2l2 = 0.5 / (corr_len * corr_len)
    j_lo, j_hi = max(jc - radius, 0), min(jc + radius + 1, nx)
    # the squared-exponential correlation is separable: rho = rho_n(i) rho_e(j)
    for j in range(j_lo, j_hi):
        de = (j + 0.5) * cell + e0 - pe
        rho_e[j - j_lo] = math.exp(-de * de * inv2l2)
    d_var = 0.0
    d_se = 0.0
    for i in range(max(ic - radius, 0), min(ic + radius + 1, ny)):
        dn = (i + 0.5) * cell + n0 - pn
        rho_n = math.exp(-dn * dn * inv2l2)
        for j in range(j_lo, j_hi):
            if water[i, j] == 0:
                continue
            rho = rho_n * rho_e[j - j_lo]
            if rho < rho_min:
                continue
            p = var[i, j]
            r = noise_var + 2.0 * prior_var * (1.0 - rho)
            k = p / (p + r)
            m_old = mean[i, j]
            m_new = m_old + k * (z - m_old)
            e_old = m_old - truth[i, j]
            e_new = m_new - truth[i, j]
            mean[i, j] = m_new
            var[i, j] = p * r / (p + r)
            d_var += var[i, j] - p
            d_se += e_new * e_new - e_old * e_old
    return d_var, d_se


@kernel
def write_patch(mean, var, water, n0, e0, cell, pn, pe, half, sigma_p, mean_clip, out, offset):
    """Write the egocentric (north-up, vessel-centred) patch of mean and std into ``out``.

    ``(2 half + 1)^2`` cells of mean / sigma_p (clipped to +-mean_clip) from ``out[offset]``,
    then as many of std / sigma_p; cells off the grid or on land read mean 0 and std -1.
    Patch rows run from south (smallest north) to north and columns from west to east, like
    the grid; the vessel's cell is the centre.
    """
    ny, nx = mean.shape
    fi, fj = cell_coords(n0, e0, cell, pn, pe)
    ic = int(math.floor(fi + 0.5))
    jc = int(math.floor(fj + 0.5))
    w = 2 * half + 1
    inv_sigma = 1.0 / sigma_p
    k = offset
    k2 = offset + w * w
    for a in range(w):
        i = ic - half + a
        row_in = 0 <= i < ny
        for b in range(w):
            j = jc - half + b
            if row_in and 0 <= j < nx and water[i, j] != 0:
                out[k] = min(max(mean[i, j] * inv_sigma, -mean_clip), mean_clip)
                out[k2] = math.sqrt(var[i, j]) * inv_sigma
            else:
                out[k] = 0.0
                out[k2] = -1.0
            k += 1
            k2 += 1


@kernel
def point_in_polygon(pn, pe, poly, n_poly):
    """Even-odd rule: True when (pn, pe) is inside the polygon of ``n_poly`` (north, east) vertices."""
    inside = False
    j = n_poly - 1
    for i in range(n_poly):
        ni, ei = poly[i, 0], poly[i, 1]
        nj, ej = poly[j, 0], poly[j, 1]
        if (ei > pe) != (ej > pe):
            n_cross = ni + (pe - ei) * (nj - ni) / (ej - ei)
            if pn < n_cross:
                inside = not inside
        j = i
    return inside


def water_mask(
    shape: tuple[int, int], n0: float, e0: float, cell: float, polygon: np.ndarray | None
) -> np.ndarray:
    """uint8 mask of the cells whose centre lies inside ``polygon`` (all ones without one)."""
    ny, nx = shape
    if polygon is None:
        return np.ones((ny, nx), np.uint8)
    out = np.zeros((ny, nx), np.uint8)
    for i in range(ny):
        for j in range(nx):
            out[i, j] = point_in_polygon(n0 + (i + 0.5) * cell, e0 + (j + 0.5) * cell, polygon, len(polygon))
    return out
