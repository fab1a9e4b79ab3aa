"""Guidance laws on hand-made geometries, switching, and the survey patterns."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvsim.guidance import laws as G
from asvsim.guidance.patterns import lawnmower, path_length_m, racetrack


def test_los_and_cross_track_signs():
    # path from (0,0) north to (100,0); vessel 5 m east (starboard of the line), halfway
    psi_los, alpha, d_e = G.path_errors(0.0, 0.0, 100.0, 0.0, 50.0, 5.0)
    assert alpha == 0.0
    assert psi_los == pytest.approx(math.atan2(-5.0, 50.0))
    assert d_e == pytest.approx(5.0)
    # port side: negative
    _, _, d_e = G.path_errors(0.0, 0.0, 100.0, 0.0, 50.0, -5.0)
    assert d_e == pytest.approx(-5.0)
    # an eastbound leg: vessel north of it is to port
    _, alpha, d_e = G.path_errors(0.0, 0.0, 0.0, 100.0, 3.0, 50.0)
    assert alpha == pytest.approx(math.pi / 2)
    assert d_e == pytest.approx(-3.0)


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-1e3, 1e3),
    st.floats(-1e3, 1e3),
    st.floats(0, 2 * math.pi),
    st.floats(1, 500),
    st.floats(-50, 50),
    st.floats(0.0, 0.99),
)
def test_cross_track_is_signed_distance_to_line(pn, pe, ang, length, offset, frac):
    tn, te = pn + length * math.cos(ang), pe + length * math.sin(ang)
    # a point at fraction frac along the line, offset to starboard
    cn = pn + frac * (tn - pn) - offset * math.sin(ang)
    ce = pe + frac * (te - pe) + offset * math.cos(ang)
    _, _, d_e = G.path_errors(pn, pe, tn, te, cn, ce)
    assert d_e == pytest.approx(offset, abs=1e-6 * max(1.0, length))


def _gp(law="blended"):
    gp = np.zeros(G.NG)
    gp[G.G_LAW] = G.GUIDANCE_LAWS[law]
    gp[G.G_LOOKAHEAD], gp[G.G_ILOS_GAIN], gp[G.G_CT_GAIN] = 8.0, 0.2, 0.15
    gp[G.G_BLEND_PSI], gp[G.G_BLEND_S], gp[G.G_ACCEPT] = math.radians(20), 5.0, 3.0
    return gp


@pytest.mark.parametrize("law", sorted(G.GUIDANCE_LAWS))
def test_every_law_steers_back_toward_the_line(law):
    """Starboard of a northbound line, each law asks for a heading turned to port."""
    gp = _gp(law)
    psi_los, alpha, d_e = G.path_errors(0.0, 0.0, 100.0, 0.0, 50.0, 5.0)
    psi_d, _ = G.heading_command(G.GUIDANCE_LAWS[law], psi_los, alpha, d_e, 0.0, 100.0, 0.0, gp)
    assert -math.pi / 2 < psi_d < 0.0
    # on the line and on heading: no correction
    psi_los, alpha, d_e = G.path_errors(0.0, 0.0, 100.0, 0.0, 50.0, 0.0)
    psi_d, _ = G.heading_command(G.GUIDANCE_LAWS[law], psi_los, alpha, d_e, 0.0, 100.0, 0.0, gp)
    assert psi_d == pytest.approx(0.0, abs=1e-12)


def test_blending_weight_moves_from_los_to_cross_track():
    gp = _gp()
    psi_los, alpha, d_e = G.path_errors(0.0, 0.0, 100.0, 0.0, 20.0, 10.0)
    just_switched, _ = G.heading_command(0, psi_los, alpha, d_e, 0.0, 0.0, 0.0, gp)
    assert just_switched == pytest.approx(psi_los, abs=1e-12)
    converged, _ = G.heading_command(0, psi_los, alpha, d_e, 0.0, 1e3, 0.0, gp)
    assert converged == pytest.approx(alpha - math.atan(0.15 * d_e), abs=1e-9)
    far_off, _ = G.heading_command(0, psi_los, alpha, d_e, math.pi / 2, 1e3, 0.0, gp)
    assert far_off == pytest.approx(psi_los, abs=1e-3)


def test_switching_never_skips_a_waypoint():
    """Waypoints closer together than the acceptance radius are still taken one per tick."""
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [50.0, 0.0]])
    gs = np.zeros(G.NS)
    gs[G.S_K] = 1
    gp = _gp()
    seen = []
    for _ in range(6):
        G.guidance_tick(gs, gp, wp, len(wp), 2.5, 0.0, 0.0, 0.1)
        seen.append(int(gs[G.S_K]))
    assert seen == [2, 3, 4, 4, 4, 4]


def test_passing_the_perpendicular_switches():
    assert G.passed_target(0, 0, 100, 0, 100.5, 20.0, 3.0)  # beyond the target, far to the side
    assert not G.passed_target(0, 0, 100, 0, 99.0, 20.0, 3.0)
    assert G.passed_target(0, 0, 100, 0, 98.0, 1.0, 3.0)  # inside the acceptance circle


def test_lawnmower_covers_polygon_with_spaced_lines():
    poly = [[0, 0], [100, 0], [100, 60], [0, 60]]
    wp = lawnmower(poly, 20.0, 0.0, "right")
    assert wp.shape == (6, 2)
    assert np.allclose(wp[:, 1], [10, 10, 30, 30, 50, 50])
    assert np.allclose(wp[:, 0], [0, 100, 100, 0, 0, 100])
    left = lawnmower(poly, 20.0, 0.0, "left")
    assert left[2, 1] < left[0, 1]  # first turn to port: next line to the west
    rot = lawnmower(poly, 20.0, math.pi / 2, "right")  # east-going lines step south
    assert np.allclose(rot[:2, 0], rot[0, 0]) and rot[1, 1] > rot[0, 1] and rot[2, 0] < rot[0, 0]


def test_racetrack_turns_one_way_and_closes():
    wp = racetrack((0.0, 0.0), 100.0, 40.0, 0.0, laps=2, turn_points=8)
    assert np.allclose(wp[0], wp[-1])
    heading = np.arctan2(np.diff(wp[:, 1]), np.diff(wp[:, 0]))
    turn = (np.diff(heading) + np.pi) % (2 * np.pi) - np.pi
    assert np.all(turn >= -1e-9)  # starboard turns only
    assert path_length_m(wp) == pytest.approx(2 * (2 * 100 + np.pi * 40), rel=0.02)
