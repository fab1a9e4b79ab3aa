"""The compiled dipole and prism kernels (asvsim/field/kernels_jit.py) against the numpy
reference, against independent implementations written here from the equations (the dipole
sum; the prism as a Gauss-Legendre volume integral of dipoles) and against physics (the
cube's demagnetising factor 1/3, the jump conditions of B across a face, Laplace)."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from asvsim.errors import FieldModelError
from asvsim.field import kernels as K
from asvsim.field import kernels_jit as J

# CODATA 2018 vacuum permeability (N/A^2) in nT m / A, written out independently of the kernels.
MU0_NT = 1.25663706212e-6 * 1e9
#: Relative agreement required between the compiled kernels and the numpy reference: both
#: evaluate the same closed forms in double precision (differences are rounding).
REF_RTOL = 1e-12


def close_to_reference(got, ref, rtol=REF_RTOL):
    """|got - ref| <= rtol * max|ref| elementwise (rounding of sums whose terms cancel)."""
    scale = np.nanmax(np.abs(ref))
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    np.testing.assert_allclose(got, ref, rtol=0.0, atol=rtol * scale)


def dipoles_from_equation(pos, mom, pts):
    """B = mu0 / (4 pi) sum_k (3 (m_k . r) r / |r|^5 - m_k / |r|^3), r = point - dipole, in nT."""
    out = np.zeros((len(pts), 3))
    for q, m in zip(pos, mom, strict=True):
        r = pts - q
        d = np.sqrt(np.sum(r * r, axis=1))[:, None]
        out += 3.0 * (r @ m)[:, None] * r / d**5 - m / d**3
    return MU0_NT / (4.0 * np.pi) * out


def prism_by_quadrature(pts, north, east, down, m, n=14):
    """Field of a uniformly magnetised prism as the volume integral of dipoles m dV, by an
    n^3-node Gauss-Legendre rule (exponentially accurate for points away from the prism)."""
    x, w = np.polynomial.legendre.leggauss(n)
    axes, weights = [], []
    for lo, hi in (north, east, down):
        axes.append(0.5 * (hi - lo) * x + 0.5 * (hi + lo))
        weights.append(0.5 * (hi - lo) * w)
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    dv = np.einsum("i,j,k->ijk", *weights).reshape(-1)
    return dipoles_from_equation(nodes, dv[:, None] * np.asarray(m)[None, :], pts)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(19)


# ------------------------------------------------------------------------- dipoles
def test_dipoles_match_the_equation_and_the_numpy_reference(rng):
    # not a multiple of the SIMD block, so the last partial block is exercised
    n = 2 * J.DIPOLE_BLOCK + 13
    pos = np.column_stack([rng.uniform(-300, 300, (40, 2)), rng.uniform(2, 60, 40)])
    mom = rng.normal(0.0, 1e3, (40, 3))
    pts = np.column_stack([rng.uniform(-400, 400, (n, 2)), rng.uniform(-5, 1, n)])
    got = K.dipole_field(pos, mom, pts)
    np.testing.assert_allclose(got, dipoles_from_equation(pos, mom, pts), rtol=1e-12, atol=1e-9)
    close_to_reference(got, K.dipole_field(pos, mom, pts, backend="numpy"))


def test_dipole_on_axis_value_and_singular_point():
    # 10 m above a 1e4 A m^2 downward dipole: B_down = mu0 2 m / (4 pi r^3) = 2000 nT (x mu0 / 4pi 1e-7)
    got = K.dipole_field([[0.0, 0.0, 10.0]], [[0.0, 0.0, 1e4]], [[0.0, 0.0, 0.0], [0.0, 0.0, 10.0]])
    np.testing.assert_allclose(got[0], [0.0, 0.0, 2000.0 * MU0_NT / (4e2 * np.pi)], atol=1e-10)
    assert np.isnan(got[1]).all()  # at the dipole itself, as the numpy reference


def test_dipoles_empty_inputs_and_one_point():
    assert K.dipole_field(np.zeros((0, 3)), np.zeros((0, 3)), [[1.0, 2.0, 3.0]]).tolist() == [[0.0, 0.0, 0.0]]
    assert K.dipole_field([[0, 0, 5.0]], [[1.0, 0, 0]], np.zeros((0, 3))).shape == (0, 3)
    one = K.dipole_field([0, 0, 5.0], [1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert one.shape == (1, 3)
    close_to_reference(
        one, dipoles_from_equation(np.array([[0, 0, 5.0]]), np.array([[1.0, 2.0, 3.0]]), [[1, 2, 3]])
    )


def test_serial_and_parallel_drivers_and_thread_counts_agree_bit_for_bit(rng):
    # every point sums its sources in the same order whatever thread takes it, and the serial
    # driver (small calls) does the same arithmetic: the results are equal bit for bit
    pos, mom = rng.normal(0, 50, (7, 3)), rng.normal(0, 1e3, (7, 3))
    pts = rng.uniform(-200, 200, (3 * J.DIPOLE_BLOCK + 5, 3))
    bounds = np.array([[0.0, 30.0, -10.0, 25.0, 5.0, 40.0], [-50.0, -20.0, 0.0, 10.0, 1.0, 9.0]])
    mag = rng.normal(0, 2, (2, 3))

    def run(dip, prism, tensor):
        b = np.zeros((3, len(pts)))
        dip(*np.ascontiguousarray(pts.T), pos, mom, *b)
        f = np.zeros((len(pts), 3))
        prism(pts, bounds, mag, 100.0, 1256.0, f)
        t = np.empty((len(pts), 3, 3))
        tensor(pts, bounds[0], t)
        return b, f, t

    def dip_serial(*args):
        J.dipole_blocks(*args, 0, (len(pts) + J.DIPOLE_BLOCK - 1) // J.DIPOLE_BLOCK)

    def prism_serial(*args):
        J.prism_rows(*args, 0, len(pts))

    def tensor_serial(*args):
        J.prism_tensor_rows(*args, 0, len(pts))

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run(J.dipole_sum, J.prism_sum, J.prism_tensor_points)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = run(J.dipole_sum, J.prism_sum, J.prism_tensor_points)
    finally:
        numba.set_num_threads(before)
    serial = run(dip_serial, prism_serial, tensor_serial)
    for a, b, c in zip(one, many, serial, strict=True):
        assert np.array_equal(a, b) and np.array_equal(a, c)
    assert np.abs(one[0]).max() > 0 and np.abs(one[1]).max() > 0


# -------------------------------------------------------------------------- prisms
PRISM = ((-20.0, 30.0), (-10.0, 40.0), (5.0, 60.0))


def test_prism_matches_a_volume_integral_of_dipoles(rng):
    # points at least one prism size away, on all sides (above, below, beside)
    centre = np.array([5.0, 15.0, 32.5])
    d = rng.normal(size=(60, 3))
    pts = centre + d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(110.0, 400.0, (60, 1))
    m = np.array([1.5, -0.7, 2.2])
    want = prism_by_quadrature(pts, *PRISM, m)
    for backend in K.BACKENDS:
        got = K.prism_field(pts, *PRISM, m, backend=backend)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_prism_tensor_matches_the_numpy_reference_everywhere(rng):
    inside_or_near = rng.uniform([-40, -30, -10], [50, 60, 80], (400, 3))
    far = rng.uniform(-3000, 3000, (100, 3))
    # faces, edges and corners: every combination of a bound, the middle and outside
    grid = np.stack(
        np.meshgrid([-20, 5, 30, 50], [-10, 15, 40, -25], [5, 32.5, 60, 0], indexing="ij"), -1
    ).reshape(-1, 3)
    pts = np.vstack([inside_or_near, far, grid.astype(float)])
    got = K.prism_tensor(pts, *PRISM)
    ref = K.prism_tensor(pts, *PRISM, backend="numpy")
    corner = np.isnan(ref).any(axis=(1, 2)) | np.isinf(ref).any(axis=(1, 2))  # singular: both inf or nan
    assert corner.sum() <= 8
    assert np.array_equal(np.isfinite(got), np.isfinite(ref))
    close_to_reference(got[~corner], ref[~corner])
    # Laplace outside, Poisson (-4 pi) strictly inside, symmetric
    inside = K.prism_contains(pts, *PRISM)
    trace = np.trace(got[~corner], axis1=1, axis2=2)
    np.testing.assert_allclose(trace, np.where(inside[~corner], -4.0 * np.pi, trace), atol=1e-12)
    outside = ~inside & ~corner & (np.abs(pts - [5.0, 15.0, 32.5]) > [25.0, 25.0, 27.5]).any(axis=1)
    np.testing.assert_allclose(np.trace(got[outside], axis1=1, axis2=2), 0.0, atol=1e-12)
    np.testing.assert_array_equal(got, np.swapaxes(got, 1, 2))


def test_cube_centre_demagnetising_factor_one_third():
    # by symmetry T = -(4 pi / 3) I at a cube's centre: B = mu0 (M - M / 3) = 2/3 mu0 M
    m = np.array([3.0, -1.0, 2.0])
    b = K.prism_field([[0.0, 0.0, 0.0]], (-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0), m)[0]
    np.testing.assert_allclose(b, 2.0 / 3.0 * MU0_NT * m, rtol=1e-13)
    t = K.prism_tensor([[0.0, 0.0, 0.0]], (-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0))[0]
    np.testing.assert_allclose(t, -4.0 * np.pi / 3.0 * np.eye(3), atol=1e-13)


def test_jump_conditions_across_the_top_face():
    # just above / below the top face (down = 5): B_normal is continuous, B_tangential jumps by
    # mu0 M_tangential (the surface pole density of the face): checks the inside term and signs
    m = np.array([1.0, -2.0, 3.0])
    eps = 1e-7
    above = K.prism_field([[0.0, 5.0, 5.0 - eps]], *PRISM, m)[0]
    below = K.prism_field([[0.0, 5.0, 5.0 + eps]], *PRISM, m)[0]
    np.testing.assert_allclose(below - above, [MU0_NT * m[0], MU0_NT * m[1], 0.0], atol=1e-4)


def test_many_prisms_sum_and_the_reference_agree(rng):
    k = 5
    lo = rng.uniform(-100, 100, (k, 3))
    ext = lo[:, :, None] + np.stack([np.zeros((k, 3)), rng.uniform(5, 40, (k, 3))], -1)  # (k, 3, 2)
    mag = rng.normal(0, 2, (k, 3))
    pts = rng.uniform(-150, 150, (700, 3))
    both = K.prism_field(pts, ext[:, 0], ext[:, 1], ext[:, 2], mag)
    one_by_one = sum(K.prism_field(pts, ext[i, 0], ext[i, 1], ext[i, 2], mag[i]) for i in range(k))
    np.testing.assert_allclose(both, one_by_one, rtol=0, atol=1e-12 * np.abs(both).max())
    close_to_reference(both, K.prism_field(pts, ext[:, 0], ext[:, 1], ext[:, 2], mag, backend="numpy"))


def test_bad_backend_and_prism_counts_are_refused():
    with pytest.raises(FieldModelError, match="backend"):
        K.dipole_field([[0, 0, 1.0]], [[1.0, 0, 0]], [[0, 0, 0.0]], backend="fortran")
    with pytest.raises(FieldModelError, match="prism counts"):
        K.prism_field([[0, 0, 0.0]], [[0, 1.0], [2, 3.0]], (0, 1.0), (0, 1.0), [1.0, 0, 0])


def test_inner_kernels_are_compiled_without_nrt_and_cached():
    for f in (J.dipole_block, J.dipole_blocks, J.prism_tensor_point, J.prism_point_sum, J.prism_rows):
        assert f.targetoptions["_nrt"] is False, f.py_func.__qualname__
    for f in (J.dipole_sum, J.prism_sum, J.prism_tensor_points):
        assert f.targetoptions["parallel"] is True
    for f in (J.dipole_sum, J.prism_sum, J.prism_tensor_points, J.dipole_blocks, J.prism_rows):
        assert f._cache.__class__.__name__ != "NullCache", f.py_func.__qualname__
