"""Anomaly sources against formulas written here (asvsim/field/sources.py).

The point-dipole field is written out from its definition (Blakely 1996, Potential Theory in
Gravity and Magnetic Applications, eq. 4.13): B = mu0 / (4 pi r^3) (3 (m . r_hat) r_hat - m),
mu0 = 4 pi x 1e-7 (1 - 5.5e-10) T m / A (CODATA 2018). A uniformly magnetised prism far away is
the dipole of moment M V at its centre; the core-field direction is (cos I cos D, cos I sin D,
sin I) in NED. The validation bounds are checked at their edges.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from asvsim.errors import FieldModelError, ScenarioError
from asvsim.field.sources import Dipole, Prism, RandomField, SourceSet

MU0 = 4e-7 * math.pi * (1 + 5.5e-10)  # CODATA 2018 mu0 / (4 pi 1e-7) = 1.00000000055
T_TO_NT = 1e9


def dipole_nT(position, moment, points):
    """Blakely's eq. 4.13, one dipole, written independently of asvsim.field.kernels."""
    r = np.atleast_2d(points) - np.asarray(position)
    d = np.linalg.norm(r, axis=1, keepdims=True)
    rh = r / d
    m = np.asarray(moment, float)
    return MU0 / (4 * math.pi) * (3 * (rh @ m)[:, None] * rh - m) / d**3 * T_TO_NT


def test_dipole_source_is_the_textbook_dipole():
    pos, mom = np.array([3.0, -2.0, 8.0]), np.array([120.0, -40.0, 300.0])
    pts = np.array([[0.0, 0.0, 0.0], [10.0, 5.0, -1.0], [-7.0, 2.0, 0.5], [3.0, -2.0, 0.0]])
    np.testing.assert_allclose(Dipole(pos, mom).field_ned(pts), dipole_nT(pos, mom, pts), rtol=1e-9)


def test_prism_geometry_and_far_field():
    p = Prism((10.0, 14.0), (-3.0, 2.0), (6.0, 9.0), [1.5, -0.5, 2.0])
    assert p.volume_m3 == pytest.approx(4.0 * 5.0 * 3.0)
    np.testing.assert_allclose(p.centre_m, [12.0, -0.5, 7.5])
    np.testing.assert_allclose(p.moment_Am2, np.array([1.5, -0.5, 2.0]) * 60.0)
    far = np.array([[12.0 + 300.0, -0.5 + 200.0, -150.0], [12.0 - 250.0, -0.5, -400.0]])
    # the quadrupole correction is of order (size / distance)^2 ~ 1e-4
    np.testing.assert_allclose(p.field_ned(far), dipole_nT(p.centre_m, p.moment_Am2, far), rtol=2e-3)
    assert p.contains([[12.0, -0.5, 7.5], [14.0, 0.0, 7.0], [15.0, 0.0, 7.0]]).tolist() == [
        True,
        False,
        False,
    ]


def test_prism_inside_adds_mu0_m():
    """B = mu0 (H + M) inside: across the top face (normal = down) the normal component of B
    is continuous and the tangential part jumps by mu0 M_t (H_t is continuous)."""
    M = np.array([2.0, 1.0, 3.0])
    p = Prism((-5.0, 5.0), (-5.0, 5.0), (10.0, 20.0), M)
    eps = 1e-6
    inside = p.field_ned([[0.5, 0.3, 10.0 + eps]])[0]
    outside = p.field_ned([[0.5, 0.3, 10.0 - eps]])[0]
    jump = (inside - outside) / T_TO_NT
    np.testing.assert_allclose(jump[:2], MU0 * M[:2], rtol=1e-4)
    assert abs(jump[2]) < 1e-4 * MU0 * M[2]


def test_random_field_direction_is_the_core_field_direction():
    inc, dec = 53.0, -8.5
    rf = RandomField(10.0, 15.0, depth_m=8.0, extent_m=200.0, n_modes=8, inclination_deg=inc,
                     declination_deg=dec, seed=1)  # fmt: skip
    i, d = math.radians(inc), math.radians(dec)
    expected = [math.cos(i) * math.cos(d), math.cos(i) * math.sin(d), math.sin(i)]
    np.testing.assert_allclose(rf.magnetization_direction_ned, expected, rtol=1e-12)


@pytest.mark.parametrize(
    "changes, ok",
    [
        ({"amplitude_nT": 0.0}, True),  # >= 0: a zero anomaly is allowed
        ({"amplitude_nT": -1e-9}, False),
        ({"spectral_exponent": 0.0}, True),  # >= 0: white magnetisation
        ({"spectral_exponent": -0.1}, False),
        ({"correlation_length_m": 0.0}, False),  # > 0
        ({"depth_m": 0.0}, False),  # > 0
        ({"extent_m": 0.0}, False),  # > 0
        ({"extent_m": math.inf}, False),
        ({"n_modes": 1}, True),
        ({"n_modes": 0}, False),
        ({"min_wavelength_m": 0.0}, False),
        ({"min_wavelength_m": 1.0}, True),
    ],
)
def test_random_field_parameter_bounds_at_their_edges(changes, ok):
    args = {"amplitude_nT": 5.0, "correlation_length_m": 10.0, "depth_m": 5.0, "extent_m": 100.0,
            "n_modes": 4, "seed": 3, **changes}  # fmt: skip
    if ok:
        RandomField(**args)
    else:
        with pytest.raises(FieldModelError):
            RandomField(**args)


def test_random_field_is_defined_strictly_above_its_sheet():
    rf = RandomField(5.0, 10.0, depth_m=5.0, extent_m=100.0, n_modes=4, seed=3)
    assert np.all(np.isfinite(rf.field_ned([[0.0, 0.0, 5.0 - 1e-6]])))
    with pytest.raises(FieldModelError, match="down = 5 m"):
        rf.field_ned([[0.0, 0.0, 5.0]])
    with pytest.raises(FieldModelError, match="grid at down = 5 m"):
        rf.field_ned_grid([0.0], [0.0], 5.0)
    assert rf.field_ned_grid([0.0, 1.0], [0.0], 5.0 - 1e-6).shape == (2, 1, 3)


def test_random_field_seed_drawn_from_rng_rebuilds_the_field():
    a = RandomField(5.0, 10.0, depth_m=5.0, extent_m=100.0, n_modes=6, rng=np.random.default_rng(7))
    b = RandomField.from_config({k: v for k, v in a.to_dict().items() if k != "type"})
    pts = np.array([[1.0, 2.0, 0.0], [30.0, -4.0, 1.0]])
    np.testing.assert_array_equal(a.field_ned(pts), b.field_ned(pts))
    assert a.to_dict() == b.to_dict()
    with pytest.raises(ScenarioError, match="depth_m"):
        RandomField.from_config({**a.to_dict(), "depth_m": -1.0}, "world.random_field")


def test_mixed_source_set_is_the_sum_of_its_parts_pointwise_and_on_a_grid():
    d1 = Dipole([0.0, 0.0, 10.0], [0.0, 0.0, 200.0])
    pr = Prism((20.0, 30.0), (-5.0, 5.0), (8.0, 12.0), [0.0, 1.0, 2.0])
    d2 = Dipole([-15.0, 10.0, 6.0], [50.0, 50.0, 0.0])
    rf = RandomField(3.0, 10.0, depth_m=6.0, extent_m=100.0, n_modes=5, seed=2)
    s = SourceSet([d1, pr, rf, d2])
    assert len(s) == 4 and list(s) == [d1, pr, rf, d2]
    nn, ee = np.array([-10.0, 0.0, 25.0]), np.array([-3.0, 4.0])
    pts = np.array([[n, e, 0.5] for n in nn for e in ee])
    parts = sum(src.field_ned(pts) for src in (d1, pr, rf, d2))
    np.testing.assert_allclose(s.field_ned(pts), parts, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(s.field_ned_grid(nn, ee, 0.5).reshape(-1, 3), parts, rtol=1e-10, atol=1e-10)
    with pytest.raises(FieldModelError, match="Source objects"):
        SourceSet([d1, "dipole"])


def test_prism_and_dipole_parameters_are_checked():
    with pytest.raises(FieldModelError, match="north_m"):
        Prism((1.0, 1.0), (0.0, 1.0), (1.0, 2.0), [0, 0, 1])
    with pytest.raises(FieldModelError, match="moment_Am2"):
        Dipole([0, 0, 1], [0, np.nan, 1])
    with pytest.raises(FieldModelError, match="position_m"):
        Dipole([0, 0], [0, 0, 1])


def test_random_field_class_defaults_are_the_scenario_defaults():
    """A RandomField made in Python with only the required arguments equals the one a scenario
    table with only the required keys gives (one set of defaults for both ways in)."""
    a = RandomField(5.0, 10.0, seed=4)
    b = RandomField.from_config({"amplitude_nT": 5.0, "correlation_length_m": 10.0, "seed": 4})
    assert a.to_dict() == b.to_dict()


@pytest.mark.parametrize("name", ["correlation_length_m", "depth_m"])
def test_random_field_open_bounds_accept_small_positive_values(name):
    """> 0, not >= 1: half a metre is a valid length (extent_m below about 1.6 m is refused by
    the wavenumber band check before its own bound matters)."""
    args = {"amplitude_nT": 5.0, "correlation_length_m": 10.0, "depth_m": 5.0, "extent_m": 100.0,
            "n_modes": 4, "seed": 3, name: 0.5}  # fmt: skip
    rf = RandomField(**args)
    assert getattr(rf, name) == 0.5
    assert np.all(np.isfinite(rf.field_ned([[0.0, 0.0, -1.0]])))
