"""Anomaly sources: analytic dipole, closed-form prism, random potential field, superposition."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvsim.errors import FieldModelError, ScenarioError
from asvsim.field import Dipole, Prism, RandomField, SourceSet, dipole_field
from asvsim.field.sources import prism_tensor

# CODATA 2018 vacuum permeability (N/A^2), written out here independently of the kernels;
# the pre-2019 exact value 4 pi 1e-7 differs by 5.5e-10 relative, more than these tests allow.
MU0 = 1.25663706212e-6
T_TO_NT = 1e9

finite = st.floats(-50.0, 50.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)


def analytic_dipole(m, r_vec):
    """B = mu0 / (4 pi r^3) (3 (m . r_hat) r_hat - m), in nT."""
    r = np.linalg.norm(r_vec)
    rh = r_vec / r
    return MU0 / (4 * np.pi * r**3) * (3 * np.dot(m, rh) * rh - m) * T_TO_NT


def jacobian(src, p, h):
    """Central-difference Jacobian J[i, j] = dB_i / dx_j at point p."""
    pts = np.array([p + s * h * e for e in np.eye(3) for s in (1.0, -1.0)])
    b = src.field_ned(pts)
    return np.stack([(b[2 * j] - b[2 * j + 1]) / (2 * h) for j in range(3)], axis=1)


def assert_div_curl_free(src, p, h, rel=1e-6):
    J = jacobian(src, p, h)
    scale = np.abs(J).max()
    assert scale > 0
    assert abs(np.trace(J)) < rel * scale, f"divergence {np.trace(J)} vs {scale}"
    assert np.abs(J - J.T).max() < rel * scale, f"curl {J - J.T} vs {scale}"


# ------------------------------------------------------------------------------ dipole
def test_dipole_on_axis_known_value():
    # m = 1e4 A m^2 pointing down, 10 m below the point: B = mu0 2 m / (4 pi r^3) = 2000 nT down
    # (times mu0 / (4 pi 1e-7) = 1.00000000055 with CODATA 2018's mu0)
    k = MU0 / (4e-7 * np.pi)
    d = Dipole([0.0, 0.0, 10.0], [0.0, 0.0, 1e4])
    np.testing.assert_allclose(d.field_ned([[0.0, 0.0, 0.0]])[0], [0, 0, 2000.0 * k], atol=1e-9)
    # on the equatorial plane: -mu0 m / (4 pi r^3) = -1000 nT
    np.testing.assert_allclose(d.field_ned([[10.0, 0.0, 10.0]])[0], [0, 0, -1000.0 * k], atol=1e-9)


def test_mu0_is_codata_2018():
    from asvsim.field import kernels

    assert kernels.MU0 == 1.25663706212e-6
    assert kernels.MU0_NT == pytest.approx(1256.63706212, rel=1e-15)
    assert kernels.MU0_4PI_NT == pytest.approx(100.000000055, rel=1e-11)
    assert abs(kernels.MU0 / (4e-7 * np.pi) - 1.0 - 5.5e-10) < 1e-11


@settings(max_examples=40, deadline=None)
@given(pos=vec3, m=vec3, p=vec3)
def test_dipole_matches_analytic_formula(pos, m, p):
    r = p - pos
    if np.linalg.norm(r) < 1.0:
        return
    got = Dipole(pos, m).field_ned(p[None])[0]
    np.testing.assert_allclose(got, analytic_dipole(m, r), rtol=1e-10, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(m=vec3, direction=vec3, r=st.floats(1.0, 1e3))
def test_dipole_inverse_cube_falloff(m, direction, r):
    if np.linalg.norm(direction) < 1e-3 or np.linalg.norm(m) < 1e-3:
        return
    u = direction / np.linalg.norm(direction)
    d = Dipole([1.0, 2.0, 3.0], m)
    b1, b2 = d.field_ned(np.array([[1, 2, 3]]) + [r * u, 2 * r * u])
    np.testing.assert_allclose(b2 * 8.0, b1, rtol=1e-9, atol=1e-12 * np.abs(b1).max())


@settings(max_examples=25, deadline=None)
@given(pos=vec3, m=vec3, p=vec3)
def test_dipole_divergence_and_curl_free(pos, m, p):
    r = np.linalg.norm(p - pos)
    if r < 2.0 or np.linalg.norm(m) < 1e-2:
        return
    assert_div_curl_free(Dipole(pos, m), p, h=1e-4 * r, rel=1e-5)


def test_dipole_batch_matches_loop_and_chunks():
    rng = np.random.default_rng(0)
    pos, mom = rng.normal(0, 30, (250, 3)), rng.normal(0, 100, (250, 3))
    pts = rng.normal(0, 30, (300, 3)) + [0, 0, -100]  # well away from the dipoles
    # naive per-point, per-dipole loop; 250 dipoles span several vectorised chunks
    loop = np.zeros_like(pts)
    for p, m in zip(pos, mom, strict=True):
        loop += np.array([analytic_dipole(m, q - p) for q in pts])
    np.testing.assert_allclose(dipole_field(pos, mom, pts), loop, rtol=1e-9)


def test_dipole_at_its_own_position_is_nan_without_warning():
    b = Dipole([0, 0, 5], [0, 0, 1]).field_ned([[0, 0, 5], [0, 0, 0]])
    assert np.all(np.isnan(b[0])) and np.all(np.isfinite(b[1]))


# ------------------------------------------------------------------------------- prism
PRISM = Prism(north_m=(-5.0, 5.0), east_m=(-3.0, 4.0), down_m=(10.0, 20.0), magnetization_Am=(1.0, -2.0, 3.0))


def test_prism_far_field_is_its_dipole():
    d = Dipole(PRISM.centre_m, PRISM.moment_Am2)
    errs = []
    for r in (200.0, 400.0):
        u = np.array([0.6, -0.48, -0.64])
        p = PRISM.centre_m + r * u
        bp, bd = PRISM.field_ned(p[None])[0], d.field_ned(p[None])[0]
        errs.append(np.linalg.norm(bp - bd) / np.linalg.norm(bd))
    assert errs[0] < 1e-3
    # the leading correction is a quadrupole-like (size / r)^2 term: 4x smaller at 2r
    assert errs[1] < errs[0] / 3.0


def test_prism_matches_sum_of_small_dipoles_near_the_body():
    # Midpoint-rule discretisation into 20^3 cells converges to the closed form, O(h^2).
    n = 20
    edges = [np.linspace(a, b, n + 1) for a, b in (PRISM.north_m, PRISM.east_m, PRISM.down_m)]
    mids = [0.5 * (e[1:] + e[:-1]) for e in edges]
    cells = np.stack(np.meshgrid(*mids, indexing="ij"), -1).reshape(-1, 3)
    moment = PRISM.magnetization_Am * PRISM.volume_m3 / len(cells)
    pts = np.array([[0.0, 0.0, 0.0], [8.0, 6.0, 5.0], [0.0, 0.0, 25.0], [-9.0, 0.5, 15.0]])
    want = dipole_field(cells, np.broadcast_to(moment, cells.shape), pts)
    got = PRISM.field_ned(pts)
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-3 * np.abs(want).max())


def test_prism_tensor_laplace_and_poisson():
    outside = np.array([[0.0, 0.0, 0.0], [30.0, 10.0, 15.0], [0.0, 0.0, 25.0], [5.0, 0.0, 0.0]])
    inside = np.array([[0.0, 0.0, 15.0], [4.9, 3.9, 10.1]])
    args = (PRISM.north_m, PRISM.east_m, PRISM.down_m)
    np.testing.assert_allclose(np.trace(prism_tensor(outside, *args), axis1=1, axis2=2), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        np.trace(prism_tensor(inside, *args), axis1=1, axis2=2), -4 * np.pi, atol=1e-12
    )


def test_prism_symmetry_above_centre():
    cube = Prism((-1, 1), (-1, 1), (4, 6), (0.0, 0.0, 2.0))
    b = cube.field_ned([[0.0, 0.0, 0.0]])[0]
    np.testing.assert_allclose(b[:2], 0.0, atol=1e-12)
    assert b[2] > 0  # above a down-magnetised body the anomaly points down


@settings(max_examples=25, deadline=None)
@given(p=vec3)
def test_prism_divergence_and_curl_free_outside(p):
    # distance to the prism's box
    lo = np.array([PRISM.north_m[0], PRISM.east_m[0], PRISM.down_m[0]])
    hi = np.array([PRISM.north_m[1], PRISM.east_m[1], PRISM.down_m[1]])
    dist = np.linalg.norm(np.maximum(0, np.maximum(lo - p, p - hi)))
    if dist < 1.0:
        return
    assert_div_curl_free(PRISM, p, h=1e-4 * dist, rel=1e-5)


def test_prism_bad_interval():
    with pytest.raises(FieldModelError, match="east_m"):
        Prism((0, 1), (2, 1), (0, 1), (0, 0, 1))


# -------------------------------------------------------------------------- random field
RF = dict(
    amplitude_nT=50.0,
    correlation_length_m=150.0,
    spectral_exponent=3.0,
    depth_m=20.0,
    extent_m=3000.0,
)


def test_random_field_reproducible_from_seed():
    pts = np.random.default_rng(1).uniform(-500, 500, (50, 3)) * [1, 1, 0]
    a = RandomField(**RF, seed=7).field_ned(pts)
    b = RandomField(**RF, seed=7).field_ned(pts)
    c = RandomField(**RF, seed=8).field_ned(pts)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1.0
    # built from a Generator: the drawn seed is recorded and rebuilds the field
    g = RandomField(**RF, rng=np.random.default_rng(3))
    again = RandomField.from_config(g.to_dict())
    np.testing.assert_array_equal(g.field_ned(pts), again.field_ned(pts))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_field_has_requested_rms(seed):
    rf = RandomField(**RF, inclination_deg=50.0, declination_deg=-8.0, seed=seed)
    x = np.linspace(-15000.0, 15000.0, 151)
    nn, ee = np.meshgrid(x, x)
    pts = np.stack([nn.ravel(), ee.ravel(), np.zeros(nn.size)], -1)
    t = rf.field_ned(pts) @ rf.magnetization_direction_ned
    assert np.sqrt(np.mean(t**2)) == pytest.approx(RF["amplitude_nT"], rel=0.1)
    assert abs(t.mean()) < 0.1 * RF["amplitude_nT"]


def test_random_field_decays_upward_and_rejects_points_in_sources():
    rf = RandomField(**RF, seed=4)
    x = np.linspace(-3000.0, 3000.0, 61)
    nn, ee = np.meshgrid(x, x)
    plane = np.stack([nn.ravel(), ee.ravel(), np.zeros(nn.size)], -1)
    rms = [np.sqrt(np.mean(rf.field_ned(plane + [0, 0, d]) ** 2)) for d in (10.0, 0.0, -20.0, -60.0)]
    assert rms[0] > rms[1] > rms[2] > rms[3]
    with pytest.raises(FieldModelError, match="depth"):
        rf.field_ned([[0.0, 0.0, 20.0]])


@settings(max_examples=25, deadline=None)
@given(n=st.floats(-2000, 2000), e=st.floats(-2000, 2000), d=st.floats(-50.0, 10.0))
def test_random_field_divergence_and_curl_free(n, e, d):
    rf = RandomField(**RF, inclination_deg=60.0, declination_deg=10.0, seed=11)
    assert_div_curl_free(rf, np.array([n, e, d]), h=0.001, rel=1e-5)


def test_random_field_config_errors():
    with pytest.raises(ScenarioError, match=r"world.random_field.depth_m"):
        RandomField.from_config({**RF, "depth_m": -1.0}, "world.random_field")
    with pytest.raises(ScenarioError, match=r"world.random_field.amplitude: unknown key"):
        RandomField.from_config({"amplitude": 1.0, "correlation_length_m": 1.0}, "world.random_field")


# ------------------------------------------------------------------------- superposition
@settings(max_examples=25, deadline=None)
@given(a=st.floats(-3, 3), b=st.floats(-3, 3), p=vec3)
def test_superposition_is_linear(a, b, p):
    p = p + [0.0, 0.0, -60.0]  # above every source
    d1 = Dipole([1, 2, 5], [10, -20, 30])
    pr = Prism((-5, 5), (-5, 5), (10, 12), (0.0, 0.0, 1.0))
    rf = RandomField(**RF, seed=2)
    pts = p[None]
    total = SourceSet([d1, pr, rf]).field_ned(pts)
    np.testing.assert_allclose(
        total, d1.field_ned(pts) + pr.field_ned(pts) + rf.field_ned(pts), rtol=1e-12, atol=1e-12
    )
    scaled = SourceSet(
        [
            Dipole(d1.position_m, a * d1.moment_Am2),
            Prism(pr.north_m, pr.east_m, pr.down_m, b * pr.magnetization_Am),
        ]
    )
    np.testing.assert_allclose(
        scaled.field_ned(pts), a * d1.field_ned(pts) + b * pr.field_ned(pts), rtol=1e-9, atol=1e-12
    )


def test_source_set_round_trip_and_errors():
    s = SourceSet(
        [
            Dipole([1, 2, 5], [10, -20, 30]),
            Prism((-5, 5), (-5, 5), (10, 12), (0, 0, 1)),
            RandomField(**RF, seed=2),
        ]
    )
    pts = np.random.default_rng(0).uniform(-100, 100, (20, 3)) * [1, 1, 0]
    back = SourceSet.from_config(s.to_dict())
    np.testing.assert_array_equal(back.field_ned(pts), s.field_ned(pts))
    assert SourceSet().field_ned(pts).shape == (20, 3) and not SourceSet().field_ned(pts).any()
    with pytest.raises(ScenarioError, match=r"sources\[0\].type"):
        SourceSet.from_config([{"type": "monopole"}])
    with pytest.raises(ScenarioError, match=r"d\[0\].moment_Am2"):
        Dipole.from_config({"position_m": [0, 0, 1], "moment_Am2": [1, 2]}, "d[0]")
    with pytest.raises(ScenarioError, match=r"missing key p.down_m"):
        Prism.from_config({"north_m": [0, 1], "east_m": [0, 1], "magnetization_Am": [0, 0, 1]}, "p")


def test_grid_evaluation_equals_pointwise_evaluation():
    """field_ned_grid (separable for the random field, meshgrid for the others) gives the
    field_ned values at the grid's points, in (ny, nx, 3) layout."""
    sources = SourceSet(
        [
            RandomField(25.0, 20.0, depth_m=8.0, extent_m=300.0, seed=11),
            Dipole([10.0, -5.0, 6.0], [0.0, 300.0, 900.0]),
            Prism([30.0, 50.0], [-20.0, 0.0], [5.0, 9.0], [0.4, 0.0, 0.6]),
        ]
    )
    nn = np.linspace(-40.0, 60.0, 17)
    ee = np.linspace(-30.0, 45.0, 13)
    grid = sources.field_ned_grid(nn, ee, 1.5)
    gn, ge = np.meshgrid(nn, ee, indexing="ij")
    pts = np.column_stack([gn.ravel(), ge.ravel(), np.full(gn.size, 1.5)])
    ref = sources.field_ned(pts).reshape(len(nn), len(ee), 3)
    assert grid.shape == (17, 13, 3)
    np.testing.assert_allclose(grid, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    rf = sources.sources[0]
    np.testing.assert_allclose(
        rf.field_ned_grid(nn, ee, 1.5), rf.field_ned(pts).reshape(17, 13, 3), rtol=0, atol=1e-12 * 25.0
    )
