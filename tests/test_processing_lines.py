"""Segmentation into lines, ties and turns (asvsim.processing.lines) and the tie/cloverleaf
patterns of the planners."""

from __future__ import annotations

import math

import numpy as np
import pytest
from processing_survey import survey

from asvsim.guidance.patterns import cloverleaf, lawnmower
from asvsim.processing.lines import line_summary, segment_lines

N_LINES, TIES = 6, (10.0, 40.0)


def _match(found: np.ndarray, true: np.ndarray) -> dict:
    """true line id -> the found line id holding most of its samples, and that fraction."""
    out = {}
    for k in np.unique(true[true >= 0]):
        v = found[true == k]
        on = v[v >= 0]
        out[int(k)] = (int(np.bincount(on).argmax()) if on.size else -1, on.size / v.size)
    return out


@pytest.mark.parametrize("noise_m", [0.0, 0.3])
def test_lawnmower_with_ties_gives_the_true_lines_and_ties(noise_m):
    xy, t, _h, line, tie = survey(
        N_LINES, ties=TIES, noise_m=noise_m, step_m=0.1, rng=np.random.default_rng(2)
    )
    c = segment_lines(xy, time_s=t)
    lid = c["line_id"]
    assert np.unique(lid[lid >= 0]).size == N_LINES + len(TIES)
    m = _match(lid, line)
    # one found line per true line, distinct, each holding nearly all of its samples
    assert len({v[0] for v in m.values()}) == N_LINES + len(TIES)
    assert min(v[1] for v in m.values()) > 0.95
    # the ties (and only they) are flagged
    for k, (found, _f) in m.items():
        assert c["is_tie"][lid == found][0] == int(k >= N_LINES)
    # turns are turns: the half circles are not lines
    assert np.mean((lid >= 0) == (line >= 0)) > 0.97
    assert set(np.unique(c["segment"])) == {"line", "turn"}
    assert np.all((c["segment"] == "line") == (lid >= 0))
    assert np.all(c["is_tie"][lid < 0] == 0)


def test_speed_changes_and_time_gaps():
    """Along-track speed varying by a factor 3 does not split lines; a time gap does."""
    xy, t, _h, line, _tie = survey(N_LINES, step_m=0.1)
    rng = np.random.default_rng(0)
    dt = 0.1 * (1.0 + 0.5 * np.sin(np.arange(len(t)) / 300.0)) * rng.uniform(0.9, 1.1, len(t))
    t = np.cumsum(dt)
    c = segment_lines(xy + rng.normal(0, 0.2, xy.shape), time_s=t)
    assert np.unique(c["line_id"][c["line_id"] >= 0]).size == N_LINES
    # a gap of 100 s in the middle of line 2 splits it into two lines
    mid = np.flatnonzero(line == 2)[len(np.flatnonzero(line == 2)) // 2]
    t2 = t.copy()
    t2[mid:] += 100.0
    c2 = segment_lines(xy, time_s=t2)
    assert np.unique(c2["line_id"][c2["line_id"] >= 0]).size == N_LINES + 1


def test_a_line_never_spans_two_files_and_plan_ties_override():
    xy, t, _h, line, _tie = survey(N_LINES, step_m=0.2)
    both = np.vstack([xy, xy])
    group = np.repeat([0, 1], len(xy))
    c = segment_lines({"easting_m": both[:, 0], "northing_m": both[:, 1], "file_index": group})
    lid = c["line_id"]
    assert np.unique(lid[lid >= 0]).size == 2 * N_LINES
    for k in np.unique(lid[lid >= 0]):
        assert np.unique(group[lid == k]).size == 1
    # no ties by direction (all lines parallel); a plan marking true line 3 makes it a tie
    assert c["is_tie"].max() == 0
    marks = (line == 3).astype(int)
    c3 = segment_lines(xy, is_tie=marks)
    tied = np.unique(c3["line_id"][c3["is_tie"] == 1])
    assert tied.size == 1 and _match(c3["line_id"], line)[3][0] == tied[0]


def test_line_summary_lengths_and_courses():
    xy, t, _h, line, _tie = survey(4, length_m=160.0, step_m=0.1)
    c = segment_lines(xy, time_s=t)
    rows = line_summary(xy, c, t)
    assert len(rows) == 4
    for r in rows:
        # the lines lose at most the course chord at each end
        assert 150.0 < r["length_m"] <= 160.0
        assert min(abs(r["course_deg"]), abs(abs(r["course_deg"]) - 180.0)) < 1.0
    # lines alternate north, south
    assert [abs(r["course_deg"]) < 90 for r in rows] == [True, False, True, False]


def test_lat_lon_input_is_projected():
    xy, t, _h, _line, _tie = survey(N_LINES, ties=TIES, step_m=0.2)
    from asvsim.geo import UTMProjection

    utm = UTMProjection(52, True)
    lat, lon = utm.inverse(xy[:, 0] + 300000.0, xy[:, 1] + 3900000.0)
    a = segment_lines({"lat_deg": lat, "lon_deg": lon, "time_s": t})
    b = segment_lines(xy, time_s=t)
    assert np.mean(a["line_id"] == b["line_id"]) > 0.99


def test_lawnmower_tie_lines_are_perpendicular_and_span_the_area():
    poly = [[0, 0], [0, 100], [200, 100], [200, 0]]
    plain = lawnmower(poly, 20.0, 0.0)
    wp = lawnmower(poly, 20.0, 0.0, tie_spacing_m=50.0)
    assert np.array_equal(wp[: len(plain)], plain)
    ties = wp[len(plain) :]
    assert len(ties) == 2 * 4  # northings 25, 75, 125, 175
    d = ties[1::2] - ties[0::2]
    # east-west legs across the whole width, at the expected northings
    assert np.allclose(d[:, 0], 0.0) and np.allclose(np.abs(d[:, 1]), 100.0)
    assert sorted(ties[::2, 0]) == [25.0, 75.0, 125.0, 175.0]
    # the ties start at the end nearer to the last survey line's end
    assert np.hypot(*(ties[0] - plain[-1])) <= np.hypot(*(ties[-1] - plain[-1]))


def test_cloverleaf_legs_cross_at_the_centre_at_equal_heading_steps():
    wp = cloverleaf((10.0, -5.0), 60.0, math.radians(0.0), legs=4)
    assert wp.shape == (8, 2)
    mids = 0.5 * (wp[0::2] + wp[1::2])
    assert np.allclose(mids, [10.0, -5.0])
    d = wp[1::2] - wp[0::2]
    heading = np.rad2deg(np.arctan2(d[:, 1], d[:, 0])) % 360
    assert np.allclose(heading, [0, 90, 180, 270])
    assert np.allclose(np.hypot(*d.T), 60.0)


def test_scenario_offers_the_tie_and_cloverleaf_patterns():
    from asvsim.mission.scenario import Scenario

    base = {"mission": {"pattern": "lawnmower", "polygon_m": [[0, 0], [0, 60], [100, 60], [100, 0]]}}
    s = Scenario.from_dict(base)
    plain = s.waypoints()
    s2 = Scenario.from_dict({"mission": {**base["mission"], "tie_spacing_m": 50.0}})
    assert len(s2.waypoints()) == len(plain) + 4
    c = Scenario.from_dict({"mission": {"pattern": "cloverleaf", "center_m": [[0, 0]], "length_m": 40.0}})
    assert c.waypoints().shape == (8, 2)
