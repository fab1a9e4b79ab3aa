"""Compiled (numba) forward kernels of dipoles and prisms, parallel over points.

The public functions are :func:`asvsim.field.kernels.dipole_field`,
:func:`~asvsim.field.kernels.prism_field` and :func:`~asvsim.field.kernels.prism_tensor`,
which check and convert their arguments and call the drivers here; the numpy versions in
:mod:`asvsim.field.kernels` are the reference these are tested against
(``tests/test_field_kernels_jit.py``). Frames: local NED metres (down positive), fields NED,
without the factor mu0 / (4 pi) (the caller applies it).

How they are fast (2 cores, no SVML):

- **Dipoles.** ``B = sum_k (3 (m_k . r) r / r^5 - m_k / r^3)``, ``r = point - dipole``. The
  points are split into blocks of :data:`DIPOLE_BLOCK`; threads take blocks (``prange``) and,
  for each dipole in turn, update the block's three output columns in an inner loop over
  points that LLVM vectorises (AVX2: four points per ``vsqrtpd`` / ``vdivpd``). The loop
  runs over contiguous 1-D slices from index 0, so numba's negative-index wraparound is
  provably dead and the loads are consecutive; with the loop over points innermost each
  point still sums its dipoles in their order, so no reassociation is needed (the
  :data:`asvsim.jit.FAST_MATH_FLAGS` only).
- **Prisms.** ``T = sum over the 8 corners of s (...)`` (see :func:`prism_tensor_point`).
  The eight log terms of an off-diagonal component are one log of a ratio of products,
  ``sum_c s_c log g_c = log(prod_{s=+1} g_c / prod_{s=-1} g_c)``. The eight arctangents of a
  diagonal component are the argument of a product of complex numbers: ``atan(y / x) =
  arg z`` with ``z = sign(x) (x + i y)``, a corner pair's difference is ``arg(z1 conj(z0))``
  (in [-pi, pi]), and the four pair products are multiplied with a count of the turns past
  +-pi (:func:`_wind`), so one ``atan2`` gives the sum. Per prism and point: 8 sqrt, 3 atan2
  and 3 log instead of the 8 sqrt, 24 atan and 24 log of a corner-by-corner sum. The loop
  over points is ``prange``; all prisms are summed per point.

The drivers are ``njit(parallel=True, cache=True)`` with the fast-math flags and numpy's error
model of :func:`asvsim.jit.kernel` (which compiles the allocation-free inner kernels);
:mod:`asvsim.jit` has no parallel variant, hence the explicit ``njit`` here as in
``asvsim/envs/tracking_kernel.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from asvsim.jit import FAST_MATH_FLAGS, kernel

#: Points per block of the dipole driver: 3 x 512 doubles of output (12 kB) stay in L1 while
#: the dipoles stream past; 1e5 points give ~200 blocks to share between the threads.
DIPOLE_BLOCK = 512

_PARALLEL = {"cache": True, "parallel": True, "fastmath": set(FAST_MATH_FLAGS), "error_model": "numpy"}
#: Below these numbers of source-point pairs the callers run the row kernels
#: (:func:`dipole_blocks`, :func:`prism_rows`, :func:`prism_tensor_rows`) on the calling
#: thread, directly from Python (no second driver to compile):
#: waking the worker threads costs tens of microseconds on an idle machine and milliseconds
#: on a loaded one, more than the work (about 1 ns per dipole pair and 0.2 us per prism pair
#: on one core, measured with benchmarks/bench_peers.py). Either driver gives equal results.
PARALLEL_MIN_DIPOLE_PAIRS = 2**17
PARALLEL_MIN_PRISM_PAIRS = 2**10


# ------------------------------------------------------------------------- dipoles
@kernel
def dipole_block(px, py, pz, qx, qy, qz, mx, my, mz, bx, by, bz):
    """Add one dipole's ``3 (m . r) r / r^5 - m / r^3`` (no mu0 / 4 pi) to ``b`` at points ``p``.

    ``px, py, pz`` and ``bx, by, bz`` are contiguous 1-D arrays of the same length (NED
    components of points and field), ``q`` the dipole position and ``m`` its moment.
    """
    for i in range(px.size):
        dx = px[i] - qx
        dy = py[i] - qy
        dz = pz[i] - qz
        ir2 = 1.0 / (dx * dx + dy * dy + dz * dz)
        ir3 = ir2 * np.sqrt(ir2)
        a = 3.0 * (dx * mx + dy * my + dz * mz) * ir2
        bx[i] += (a * dx - mx) * ir3
        by[i] += (a * dy - my) * ir3
        bz[i] += (a * dz - mz) * ir3


@kernel
def dipole_blocks(px, py, pz, positions, moments, bx, by, bz, first, last):
    """:func:`dipole_block` of every dipole on the blocks ``first`` to ``last - 1`` of
    :data:`DIPOLE_BLOCK` points (the dipoles stream past a block's outputs, kept in L1); the
    serial path (called from Python on all blocks) and the body of :func:`dipole_sum`."""
    n = px.size
    for c in range(first, last):
        lo = c * DIPOLE_BLOCK
        hi = min(n, lo + DIPOLE_BLOCK)
        sx, sy, sz = px[lo:hi], py[lo:hi], pz[lo:hi]
        ox, oy, oz = bx[lo:hi], by[lo:hi], bz[lo:hi]
        for k in range(positions.shape[0]):
            q = positions[k]
            m = moments[k]
            dipole_block(sx, sy, sz, q[0], q[1], q[2], m[0], m[1], m[2], ox, oy, oz)


@njit(**_PARALLEL)
def dipole_sum(px, py, pz, positions, moments, bx, by, bz):
    """``b += sum over dipoles`` of :func:`dipole_block`, blocks of points spread over threads.

    ``positions``, ``moments``: (k, 3) C-contiguous NED arrays; points and outputs as in
    :func:`dipole_block` (length n).
    """
    for c in prange((px.size + DIPOLE_BLOCK - 1) // DIPOLE_BLOCK):
        dipole_blocks(px, py, pz, positions, moments, bx, by, bz, c, c + 1)


# -------------------------------------------------------------------------- prisms
@kernel
def _arg_factor(y, x):
    """``z`` with ``arg z = atan(y / x)`` on the principal branch: ``sign(x) (x, y)``; for
    ``x = 0`` the limit ``+-pi/2`` (``(0, y)``) and 0 when ``y = 0`` too (``(1, 0)``)."""
    if x > 0.0:
        return x, y
    if x < 0.0:
        return -x, -y
    if y != 0.0:
        return 0.0, y
    return 1.0, 0.0


@kernel
def _log_factor(a, r, rho2):
    """``g`` with ``log g = log(a + r)``, ``r = sqrt(a^2 + rho2)``, without cancellation for
    ``a < 0`` (``g = rho2 / (r - a)``; ``1 / (r - a)`` when ``rho2 = 0``, the ``log rho2``
    cancelling between the two corners that share it), as ``kernels._safe_log_sum``."""
    if a >= 0.0:
        return a + r
    if rho2 > 0.0:
        return rho2 / (r - a)
    return 1.0 / (r - a)


@kernel
def _wind(re, im, turns, wr, wi):
    """Multiply the unit-scaled running product ``(re, im)``, whose argument is
    ``atan2(im, re) + 2 pi turns``, by ``(wr, wi)`` of argument in [-pi, pi]; return the new
    product (rescaled to ``|re| + |im| = 1``) and turn count, so the argument is the sum.

    ``atan2`` of a product wraps into (-pi, pi]: the sum of two arguments in [0, pi] (both
    imaginary parts of sign bit 0) passes +pi exactly when the product's imaginary part has
    its sign bit set, and two in [-pi, 0] pass -pi when it has not. The sign bits of zeros
    carry the limits +-pi of a pair whose two arctangents are both at +-pi/2 (a point on a
    face plane), so faces and edges come out as in the numpy reference.
    """
    nr = re * wr - im * wi
    ni = re * wi + im * wr
    up = math.copysign(1.0, im) > 0.0
    if up == (math.copysign(1.0, wi) > 0.0) and up != (math.copysign(1.0, ni) > 0.0):
        turns += 1 if up else -1
    scale = 1.0 / (abs(nr) + abs(ni))
    return nr * scale, ni * scale, turns


@kernel
def _pair(y0, x0, y1, x1, sign):
    """``z1 conj(z0)`` (``sign`` > 0) or its conjugate, ``z = _arg_factor(y, x)``: argument
    ``sign (atan(y1 / x1) - atan(y0 / x0))`` in [-pi, pi]."""
    ax0, ay0 = _arg_factor(y0, x0)
    ax1, ay1 = _arg_factor(y1, x1)
    if sign > 0.0:
        return ax1 * ax0 + ay1 * ay0, ay1 * ax0 - ax1 * ay0
    return ax1 * ax0 + ay1 * ay0, ax1 * ay0 - ay1 * ax0


@kernel
def prism_tensor_point(x, y, z, n0, n1, e0, e1, d0, d1):
    """Tensor ``T_ij = d^2/dx_i dx_j integral dV' / |r - r'|`` of the prism
    ``[n0, n1] x [e0, e1] x [d0, d1]`` at the NED point (x, y, z).

    With corner offsets ``(u, v, w) = corner - point``, ``R = |(u, v, w)|`` and sign s (+1 at
    an upper bound, -1 at a lower one, per axis): ``T_xx = -sum s atan(v w / (u R))``
    (cyclic for yy, zz) and ``T_xy = sum s log(w + R)`` (cyclic for xz, yz), as
    :func:`asvsim.field.kernels.prism_tensor`. Each diagonal sum is the argument of a product
    of complex numbers (:func:`_pair`, :func:`_wind`: one atan2), each off-diagonal sum the
    log of a ratio of products (:func:`_log_factor`: one log). Returns
    ``(Txx, Tyy, Tzz, Txy, Txz, Tyz)``.
    """
    # diagonal: unit-scaled running products (re, im) and their turn counts
    xr, xi, xt = 1.0, 0.0, 0
    yr, yi, yt = 1.0, 0.0, 0
    zr, zi, zt = 1.0, 0.0, 0
    # off-diagonal: products of g over corners with s = +1 (num) and s = -1 (den)
    nxy = dxy = nxz = dxz = nyz = dyz = 1.0
    w0 = d0 - z
    w1 = d1 - z
    ww0 = w0 * w0
    ww1 = w1 * w1
    for i in range(2):
        u = (n1 if i == 1 else n0) - x
        su = 1.0 if i == 1 else -1.0
        for j in range(2):
            v = (e1 if j == 1 else e0) - y
            sv = su if j == 1 else -su  # sign of the corner (i, j, upper w); (i, j, lower w) has -sv
            uu = u * u
            vv = v * v
            uv = u * v
            r0 = np.sqrt(uu + vv + ww0)
            r1 = np.sqrt(uu + vv + ww1)
            wr, wi = _pair(v * w0, u * r0, v * w1, u * r1, sv)
            xr, xi, xt = _wind(xr, xi, xt, wr, wi)
            wr, wi = _pair(u * w0, v * r0, u * w1, v * r1, sv)
            yr, yi, yt = _wind(yr, yi, yt, wr, wi)
            wr, wi = _pair(uv, w0 * r0, uv, w1 * r1, sv)
            zr, zi, zt = _wind(zr, zi, zt, wr, wi)
            gxy0 = _log_factor(w0, r0, uu + vv)
            gxy1 = _log_factor(w1, r1, uu + vv)
            gxz0 = _log_factor(v, r0, uu + ww0)
            gxz1 = _log_factor(v, r1, uu + ww1)
            gyz0 = _log_factor(u, r0, vv + ww0)
            gyz1 = _log_factor(u, r1, vv + ww1)
            if sv > 0.0:
                nxy *= gxy1
                dxy *= gxy0
                nxz *= gxz1
                dxz *= gxz0
                nyz *= gyz1
                dyz *= gyz0
            else:
                nxy *= gxy0
                dxy *= gxy1
                nxz *= gxz0
                dxz *= gxz1
                nyz *= gyz0
                dyz *= gyz1
    two_pi = 2.0 * math.pi
    txx = -(np.arctan2(xi, xr) + two_pi * xt)
    tyy = -(np.arctan2(yi, yr) + two_pi * yt)
    tzz = -(np.arctan2(zi, zr) + two_pi * zt)
    return txx, tyy, tzz, np.log(nxy / dxy), np.log(nxz / dxz), np.log(nyz / dyz)


@kernel
def prism_point_sum(x, y, z, bounds, magnetization, mu0_4pi, mu0):
    """Field ``sum_k mu0_4pi T_k M_k`` (+ ``mu0 M_k`` strictly inside prism k) at (x, y, z).

    ``bounds`` (k, 6) as (n0, n1, e0, e1, d0, d1), ``magnetization`` (k, 3) NED.
    """
    bx = 0.0
    by = 0.0
    bz = 0.0
    for k in range(bounds.shape[0]):
        b = bounds[k]
        n0, n1, e0, e1, d0, d1 = b[0], b[1], b[2], b[3], b[4], b[5]
        txx, tyy, tzz, txy, txz, tyz = prism_tensor_point(x, y, z, n0, n1, e0, e1, d0, d1)
        mx = magnetization[k, 0]
        my = magnetization[k, 1]
        mz = magnetization[k, 2]
        bx += mu0_4pi * (txx * mx + txy * my + txz * mz)
        by += mu0_4pi * (txy * mx + tyy * my + tyz * mz)
        bz += mu0_4pi * (txz * mx + tyz * my + tzz * mz)
        if n0 < x < n1 and e0 < y < e1 and d0 < z < d1:
            bx += mu0 * mx
            by += mu0 * my
            bz += mu0 * mz
    return bx, by, bz


@kernel
def prism_rows(points, bounds, magnetization, mu0_4pi, mu0, out, first, last):
    """``out[p] +=`` :func:`prism_point_sum` at the NED ``points[p]``, p in [first, last)."""
    for p in range(first, last):
        q = points[p]
        bx, by, bz = prism_point_sum(q[0], q[1], q[2], bounds, magnetization, mu0_4pi, mu0)
        out[p, 0] += bx
        out[p, 1] += by
        out[p, 2] += bz


@njit(**_PARALLEL)
def prism_sum(points, bounds, magnetization, mu0_4pi, mu0, out):
    """``out += sum over prisms`` (:func:`prism_rows`), parallel over the (n, 3) NED
    ``points``; ``out`` (n, 3)."""
    for p in prange(points.shape[0]):
        prism_rows(points, bounds, magnetization, mu0_4pi, mu0, out, p, p + 1)


@kernel
def prism_tensor_rows(points, bound, out, first, last):
    """``out[p] = T`` (3, 3) of the prism ``bound`` = (n0, n1, e0, e1, d0, d1) at the NED
    ``points[p]``, for p in [first, last)."""
    for p in range(first, last):
        q = points[p]
        b = bound
        t = prism_tensor_point(q[0], q[1], q[2], b[0], b[1], b[2], b[3], b[4], b[5])
        txx, tyy, tzz, txy, txz, tyz = t
        out[p, 0, 0] = txx
        out[p, 1, 1] = tyy
        out[p, 2, 2] = tzz
        out[p, 0, 1] = out[p, 1, 0] = txy
        out[p, 0, 2] = out[p, 2, 0] = txz
        out[p, 1, 2] = out[p, 2, 1] = tyz


@njit(**_PARALLEL)
def prism_tensor_points(points, bound, out):
    """:func:`prism_tensor_rows` of all (n, 3) ``points`` into ``out`` (n, 3, 3), in parallel."""
    for p in prange(points.shape[0]):
        prism_tensor_rows(points, bound, out, p, p + 1)
