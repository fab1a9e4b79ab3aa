"""Rotations and geodesy: round trips and known values."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvsim.frames import (
    dcm_to_euler,
    euler_to_dcm,
    field_elements,
    ned_to_body,
    rotation_from_vector,
    wrap_angle,
)
from asvsim.geo import LocalFrame, UTMProjection, utm_zone

angles = st.floats(-math.pi + 1e-6, math.pi - 1e-6)


@settings(max_examples=50, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles)
def test_euler_round_trip_and_orthonormal(roll, pitch, yaw):
    R = euler_to_dcm(roll, pitch, yaw)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(dcm_to_euler(R), (roll, pitch, yaw), atol=1e-9)


def test_heading_convention():
    """Yaw 90 deg (east): the body x axis points east, a north field reads on body -y."""
    R = euler_to_dcm(0.0, 0.0, math.pi / 2)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(ned_to_body(R, [1.0, 0, 0]), [0, -1, 0])


def test_rotation_vector_matches_euler_for_single_axis():
    assert np.allclose(rotation_from_vector([0, 0, 0.3]), euler_to_dcm(0, 0, 0.3))
    assert np.allclose(rotation_from_vector([0.0, 0.0, 0.0]), np.eye(3))


def test_field_elements_known_vector():
    e = field_elements([30000.0, -4000.0, 39000.0])
    assert e["F"] == pytest.approx(math.sqrt(30000**2 + 4000**2 + 39000**2))
    assert math.degrees(e["D"]) == pytest.approx(math.degrees(math.atan2(-4000, 30000)))
    assert math.degrees(e["I"]) == pytest.approx(math.degrees(math.atan2(39000, math.hypot(30000, 4000))))


def test_wrap_angle():
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)
    assert np.allclose(wrap_angle(np.array([0.1, 2 * math.pi + 0.1])), [0.1, 0.1])


@settings(max_examples=40, deadline=None)
@given(st.floats(-70, 70), st.floats(-179, 179), st.floats(-5000, 5000), st.floats(-5000, 5000))
def test_local_frame_round_trip(lat0, lon0, dn, de):
    f = LocalFrame(lat0, lon0)
    lat, lon = f.to_geodetic(dn, de)
    n, e = f.to_ned(lat, lon)
    assert n == pytest.approx(dn, abs=1e-6) and e == pytest.approx(de, abs=1e-6)


def test_local_frame_metre_scale():
    f = LocalFrame(35.0, 127.0)
    lat, _ = f.to_geodetic(1000.0, 0.0)
    assert (lat - 35.0) * 110_950 == pytest.approx(1000.0, rel=2e-3)  # about 111 km per degree


def test_utm_zone_of_the_lake():
    assert utm_zone(35.358, 126.82) == (52, True)
    u = UTMProjection.for_points([35.358], [126.82])
    e, n = u.forward(35.358, 126.82)
    lat, lon = u.inverse(e, n)
    assert lat == pytest.approx(35.358, abs=1e-9) and lon == pytest.approx(126.82, abs=1e-9)
