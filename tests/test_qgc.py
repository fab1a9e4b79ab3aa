"""Missions both ways: QGroundControl .plan and QGC WPL 110 in scenarios, and `asvsim plan export`.

Known answers: hand-written files (from the QGroundControl plan-format docs and the MAVLink
plain-text mission format) read back to the positions written in them; a survey ComplexItem over
a rectangle gives the transects its spacing and angle define (checked from the geometry, not from
asvsim's lawnmower); the round trip scenario -> file -> scenario returns the same waypoints and speed.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from asvsim.cli import main
from asvsim.errors import MissionFileError, MissionFileWarning, ScenarioError
from asvsim.geo import LocalFrame
from asvsim.guidance.qgc import read_mission, read_plan, read_wpl
from asvsim.mission.scenario import Scenario
from asvsim.vessel.params import KNOT_MPS

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
LAT0, LON0 = 35.358389, 126.821583  # the scenarios' default [location] (Jangseong)


def run_cli(argv, capsys):
    capsys.readouterr()
    code = main([str(a) for a in argv])
    return code, capsys.readouterr()


def scenario_with_plan(tmp_path: Path, plan: Path, extra: str = "") -> Scenario:
    p = tmp_path / "s.toml"
    p.write_text(
        f'[location]\nlat_deg = {LAT0}\nlon_deg = {LON0}\n\n[mission]\nplan = "{plan.name}"\n{extra}'
    )
    return Scenario.load(p)


def simple(cmd, lat=0.0, lon=0.0, p1=0, p2=0, frame=3, jump_id=1):
    return {"autoContinue": True, "command": cmd, "doJumpId": jump_id, "frame": frame,
            "params": [p1, p2, 0, None, lat, lon, 50], "type": "SimpleItem"}  # fmt: skip


def plan_doc(items, home=(LAT0, LON0, 10.0)):
    return {"fileType": "Plan", "geoFence": {"circles": [], "polygons": [], "version": 2},
            "groundStation": "QGroundControl",
            "mission": {"cruiseSpeed": 15, "firmwareType": 3, "hoverSpeed": 5, "items": items,
                        "plannedHomePosition": list(home), "vehicleType": 10, "version": 2},
            "rallyPoints": {"points": [], "version": 2}, "version": 1}  # fmt: skip


# -- hand-written files -------------------------------------------------------------------------------
def test_hand_written_plan_simple_items(tmp_path):
    pts = [(35.3590, 126.8220), (35.3600, 126.8230), (35.3610, 126.8215)]
    items = [simple(178, p1=1, p2=1.2, frame=2)] + [simple(16, la, lo, p2=4.0) for la, lo in pts]
    items.insert(2, simple(206, p1=5, frame=2))  # camera trigger distance: does not move the craft
    items.append(simple(20, frame=2))  # RTL: back to the planned home
    path = tmp_path / "m.plan"
    path.write_text(json.dumps(plan_doc(items)))
    with pytest.warns(MissionFileWarning, match="206 x1"):
        m = read_plan(path)
    np.testing.assert_array_equal(m.lat_deg, [p[0] for p in pts] + [LAT0])
    np.testing.assert_array_equal(m.lon_deg, [p[1] for p in pts] + [LON0])
    assert m.speed_mps == 1.2 and m.acceptance_radius_m == 4.0 and m.home_deg == (LAT0, LON0)
    # in a scenario without speed_kn the plan's speed is the set-point; speed_kn overrides it
    with pytest.warns(MissionFileWarning):
        s = scenario_with_plan(tmp_path, path)
    assert s.speed_mps == pytest.approx(1.2, rel=1e-12)
    n, e = LocalFrame(LAT0, LON0).to_ned(m.lat_deg, m.lon_deg)
    np.testing.assert_allclose(s.waypoints(), np.column_stack([n, e]), atol=1e-9)
    with pytest.warns(MissionFileWarning):
        s2 = scenario_with_plan(tmp_path, path, "speed_kn = 2.0\n")
    assert s2.speed_mps == pytest.approx(2.0 * KNOT_MPS)


def test_hand_written_wpl(tmp_path):
    # the MAVLink plain-text mission format: tab-separated, row 0 = home
    rows = [
        "0\t1\t0\t16\t0\t0\t0\t0\t35.358389\t126.821583\t12.5\t1",
        "1\t0\t3\t178\t1\t0.9\t-1\t0\t0\t0\t0\t1",
        "2\t0\t3\t16\t0\t2.5\t0\t0\t35.3591234567\t126.8224567891\t0\t1",
        "3\t0\t3\t203\t0\t0\t0\t0\t0\t0\t0\t1",
        "4\t0\t3\t16\t0\t2.5\t0\t0\t35.3601\t126.8231\t0\t1",
        "5\t0\t3\t178\t1\t1.4\t-1\t0\t0\t0\t0\t1",
        "6\t0\t3\t16\t0\t2.5\t0\t0\t35.3611\t126.8211\t0\t1",
    ]
    path = tmp_path / "m.waypoints"
    path.write_text("QGC WPL 110\r\n" + "\r\n".join(rows) + "\r\n")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        m = read_wpl(path)
    text = " | ".join(str(x.message) for x in w)
    assert "203 x1" in text and "1.4 m/s" in text and "line 7" in text  # the ignored second speed
    np.testing.assert_array_equal(m.lat_deg, [35.3591234567, 35.3601, 35.3611])
    np.testing.assert_array_equal(m.lon_deg, [126.8224567891, 126.8231, 126.8211])
    assert m.speed_mps == 0.9 and m.home_deg == (35.358389, 126.821583) and m.acceptance_radius_m == 2.5
    # space-separated and a .txt name work too (read by content)
    alt = tmp_path / "m.txt"
    alt.write_text("QGC WPL 110\n" + "\n".join(r.replace("\t", "  ") for r in rows) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m2 = read_mission(alt)
    np.testing.assert_array_equal(m2.lat_deg, m.lat_deg)


def _rectangle(frame: LocalFrame, north_m: float, east_m: float) -> list[list[float]]:
    corners = np.array([[0, 0], [north_m, 0], [north_m, east_m], [0, east_m]], float)
    lat, lon = frame.to_geodetic(corners[:, 0], corners[:, 1])
    return [[float(a), float(b)] for a, b in zip(lat, lon, strict=True)]


def survey_item(polygon, spacing, angle, items=None):
    camera = {"AdjustedFootprintSide": spacing, "DistanceToSurface": 0,
              "CameraName": "Manual (no camera specs)", "version": 1}  # fmt: skip
    transects = {"CameraCalc": camera, "Items": items or [], "TurnAroundDistance": 0, "version": 1}
    return {"TransectStyleComplexItem": transects, "angle": angle, "complexItemType": "survey",
            "entryLocation": 0, "flyAlternateTransects": False, "polygon": polygon,
            "splitConcavePolygons": False, "type": "ComplexItem", "version": 5}  # fmt: skip


def test_survey_north_south_transects_are_the_known_ones(tmp_path):
    frame = LocalFrame(LAT0, LON0)
    path = tmp_path / "s.plan"
    path.write_text(json.dumps(plan_doc([survey_item(_rectangle(frame, 200.0, 100.0), 20.0, 0.0)])))
    m = read_plan(path)
    n, e = frame.to_ned(m.lat_deg, m.lon_deg)
    # angle 0: north-south transects 20 m apart, the first 10 m inside the west edge, flown
    # northward first, each from the south edge to the north edge
    east_lines = [10, 10, 30, 30, 50, 50, 70, 70, 90, 90]
    north = [0, 200, 200, 0, 0, 200, 200, 0, 0, 200]
    np.testing.assert_allclose(e, east_lines, atol=1e-6)
    np.testing.assert_allclose(n, north, atol=1e-6)


@pytest.mark.parametrize("angle", [30.0, -60.0, 90.0])
def test_survey_transects_follow_angle_and_spacing(tmp_path, angle):
    frame = LocalFrame(LAT0, LON0)
    path = tmp_path / "s.plan"
    spacing = 15.0
    path.write_text(json.dumps(plan_doc([survey_item(_rectangle(frame, 150.0, 120.0), spacing, angle)])))
    m = read_plan(path)
    n, e = frame.to_ned(m.lat_deg, m.lon_deg)
    p = np.column_stack([n, e])
    seg = p[1::2] - p[0::2]  # the transects (first, third, ... leg)
    heading = np.degrees(np.arctan2(seg[:, 1], seg[:, 0]))
    d = (heading - angle + 90.0) % 180.0 - 90.0  # transects along +-angle, clockwise from north
    np.testing.assert_allclose(d, 0.0, atol=1e-6)
    normal = np.array([-math.sin(math.radians(angle)), math.cos(math.radians(angle))])
    offsets = p[0::2] @ normal
    np.testing.assert_allclose(np.abs(np.diff(offsets)), spacing, atol=1e-6)
    # every end point lies on the rectangle's border
    on_edge = np.isclose(n, 0, atol=1e-6) | np.isclose(n, 150, atol=1e-6)
    on_edge |= np.isclose(e, 0, atol=1e-6) | np.isclose(e, 120, atol=1e-6)
    assert on_edge.all() and len(p) >= 2 * int(120 // spacing)


def test_survey_without_spacing_flies_its_precomputed_items(tmp_path):
    pts = [(35.3590, 126.8220), (35.3595, 126.8220), (35.3595, 126.8225)]
    inner = [simple(16, a, b) for a, b in pts] + [simple(206, p1=10, frame=2)]
    item = survey_item([], 0, 0.0, items=inner)
    del item["TransectStyleComplexItem"]["CameraCalc"]["AdjustedFootprintSide"]
    path = tmp_path / "s.plan"
    path.write_text(json.dumps(plan_doc([item])))
    with pytest.warns(MissionFileWarning):
        m = read_plan(path)
    np.testing.assert_array_equal(m.lat_deg, [p[0] for p in pts])
    # the items are also used on request, even with a polygon and spacing
    item2 = survey_item(_rectangle(LocalFrame(LAT0, LON0), 100, 100), 20.0, 0.0, items=inner)
    path.write_text(json.dumps(plan_doc([item2])))
    with pytest.warns(MissionFileWarning):
        m2 = read_plan(path, survey="items")
    np.testing.assert_array_equal(m2.lon_deg, [p[1] for p in pts])


# -- the round trip -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["calm_lawnmower", "jangseong_2", "calib_racetrack"])
@pytest.mark.parametrize("fmt", ["plan", "wpl"])
def test_export_then_load_gives_the_same_waypoints_and_speed(name, fmt, tmp_path, capsys):
    src = Scenario.load(SCEN / f"{name}.toml")
    out = tmp_path / f"x.{'plan' if fmt == 'plan' else 'waypoints'}"
    code, io = run_cli(["plan", "export", SCEN / f"{name}.toml", "--format", fmt, "--out", out], capsys)
    assert code == 0, io.err
    m = read_mission(out)
    lat, lon = src.frame.to_geodetic(src.waypoints()[:, 0], src.waypoints()[:, 1])
    assert len(m.lat_deg) == len(lat)
    assert np.max(np.abs(m.lat_deg - lat)) < 1e-7 and np.max(np.abs(m.lon_deg - lon)) < 1e-7
    assert m.speed_mps == pytest.approx(src.speed_mps, rel=1e-12)
    assert m.acceptance_radius_m == src.cfg["guidance"]["acceptance_radius_m"]
    # and as a scenario's plan: the same local waypoints and the same set-point speed
    back = Scenario.from_dict(
        {"location": src.raw.get("location", {}), "mission": {"plan": str(out)}}, tmp_path, "back.toml"
    )
    np.testing.assert_allclose(back.waypoints(), src.waypoints(), atol=1e-6)
    assert back.speed_mps == pytest.approx(src.speed_mps, rel=1e-12)


def test_exported_plan_is_what_qgroundcontrol_reads(tmp_path, capsys):
    out = tmp_path / "c.plan"
    assert run_cli(["plan", "export", SCEN / "calm_lawnmower.toml", "--out", out], capsys)[0] == 0
    doc = json.loads(out.read_text())
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and doc["mission"]["version"] == 2
    items = doc["mission"]["items"]
    assert items[0]["command"] == 178 and items[0]["params"][1] == pytest.approx(1.5 * KNOT_MPS)
    assert all(i["type"] == "SimpleItem" and len(i["params"]) == 7 for i in items)
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
    assert {i["command"] for i in items[1:]} == {16} and {i["frame"] for i in items[1:]} == {3}
    home = doc["mission"]["plannedHomePosition"]
    assert home[:2] == items[1]["params"][4:6]  # start = first waypoint


# -- refusals -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "items, needle",
    [
        ([simple(16, 35.36, 126.82), simple(177, p1=1, p2=-1, frame=2), simple(16, 35.361, 126.82)],
         "mission.items[1]: DO_JUMP (177) repeat -1"),
        ([simple(16, 35.36, 126.82), simple(177, p1=9, p2=1, frame=2), simple(16, 35.361, 126.82)],
         "mission.items[1]: DO_JUMP (177) to item 9, which is not in the mission"),
        ([simple(16, 35.36, 126.82), simple(16, 35.361, 126.82, frame=1)],
         "mission.items[1]: command 16 in MAV_FRAME 1"),
        ([simple(16, 35.36, 126.82), simple(16, 0.0, 0.0)], "mission.items[1]: position 0, 0"),
        ([simple(16, 35.36, 126.82), simple(16, 95.0, 126.0)], "is not a latitude/longitude"),
        ([simple(16, 35.36, 126.82)], "at least two waypoints, found 1"),
        ([simple(16, 35.36, 126.82), {"type": "ComplexItem", "complexItemType": "StructureScan"}],
         "mission.items[1]: complex item 'StructureScan' is not supported"),
        ([simple(16, 35.36, 126.82), simple(21, 35.361, 126.82)], "command 21 (NAV_LAND)"),
    ],
)  # fmt: skip
def test_bad_plans_are_refused_naming_item_and_command(items, needle, tmp_path):
    path = tmp_path / "bad.plan"
    path.write_text(json.dumps(plan_doc(items)))
    with pytest.raises(MissionFileError) as exc:
        read_plan(path)
    assert needle in str(exc.value) and str(path) in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("QGC WPL 100\n", "line 1"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t35\t126\t0\n", "line 2: 11 fields, expected 12"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t35\tabc\t0\t1\n", "line 2, LON: 'abc' is not a number"),
        ("QGC WPL 110\n0\t1\t0\tnan\t0\t0\t0\t0\t35\t126\t0\t1\n", "COMMAND: 'nan' is not an integer"),
        ("QGC WPL 110\n0\t1\t3.5\t16\t0\t0\t0\t0\t35\t126\t0\t1\n", "COORD_FRAME: '3.5' is not an integer"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t35\t126\t0\t1\n1\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1\n"
         "2\t0\t3\t16\t0\t0\t0\t0\t35.1\t126\t0\t1\n3\t0\t3\t84\t0\t0\t0\t0\t35.1\t126\t0\t1\n",
         "line 5 (index 3): command 84 is not supported"),
    ],
)  # fmt: skip
def test_bad_wpl_is_refused_naming_the_line(text, needle, tmp_path):
    path = tmp_path / "bad.waypoints"
    path.write_text(text)
    with pytest.raises(MissionFileError, match=None) as exc:
        read_wpl(path)
    assert needle in str(exc.value), str(exc.value)


def test_plan_far_from_location_and_too_fast_are_scenario_errors(tmp_path):
    far = tmp_path / "far.plan"
    far.write_text(json.dumps(plan_doc([simple(16, 47.37, 8.54), simple(16, 47.38, 8.54)])))
    with pytest.raises(ScenarioError, match=r"s.toml: .*far.plan: waypoint 1 .* km from \[location\]"):
        scenario_with_plan(tmp_path, far)
    fast = tmp_path / "fast.plan"
    fast.write_text(json.dumps(plan_doc([simple(178, p2=15.0, frame=2), simple(16, 35.36, 126.82),
                                         simple(16, 35.361, 126.82)])))  # fmt: skip
    with pytest.raises(ScenarioError, match="DO_CHANGE_SPEED .15 m/s. as speed_kn = 29.1.*allowed range"):
        scenario_with_plan(tmp_path, fast)
    assert scenario_with_plan(tmp_path, fast, "speed_kn = 1.0\n").speed_mps == pytest.approx(KNOT_MPS)
    broken = tmp_path / "broken.plan"
    broken.write_text('{"fileType": "Plan", "mission": {"items": [}')
    with pytest.raises(ScenarioError, match="broken.plan: line 1: not JSON"):
        scenario_with_plan(tmp_path, broken)


def test_plan_export_bad_input_exits_2_one_line_nothing_written(tmp_path, capsys):
    (tmp_path / "exists.plan").write_text("x")
    (tmp_path / "folder").mkdir()
    calm = SCEN / "calm_lawnmower.toml"
    cases = [
        (["plan", "export", tmp_path / "nope.toml", "--out", tmp_path / "a.plan"], "no such file"),
        (["plan", "export", calm, "--out", tmp_path / "a.gpx"], "give --format plan or wpl"),
        (["plan", "export", calm, "--out", tmp_path / "exists.plan"], "exists; use --force"),
        (["plan", "export", calm, "--out", tmp_path / "folder"], "is a folder"),
        (["plan", "export", calm, "--out", tmp_path / "exists.plan" / "x.plan"], "is a file, not a folder"),
        (["plan", "export", calm, "--format", "kml", "--out", tmp_path / "a.plan"], "invalid choice"),
        (["plan", "export", calm, "--out", calm, "--force"], "is the input"),
    ]
    before = sorted(os.listdir(tmp_path))
    for argv, needle in cases:
        code, io = run_cli(argv, capsys)
        lines = io.err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and needle in lines[0], (argv, io.err)
        assert lines[0].startswith("asvsim plan")
    assert sorted(os.listdir(tmp_path)) == before and (tmp_path / "exists.plan").read_text() == "x"
    code, io = run_cli(["plan", "export", calm, "--out", tmp_path / "exists.plan", "--force"], capsys)
    assert code == 0 and json.loads((tmp_path / "exists.plan").read_text())["fileType"] == "Plan"


def test_example_qgc_scenario_loads_its_plan():
    s = Scenario.load(SCEN / "qgc_survey.toml")
    assert s.cfg["mission"]["plan"].endswith(".plan") and len(s.waypoints()) >= 4
    m = read_plan(ROOT / "missions" / "survey_example.plan")
    assert s.speed_mps == pytest.approx(m.speed_mps)


def test_run_with_a_bad_plan_exits_2_naming_scenario_plan_item_and_command(tmp_path, capsys):
    plan = tmp_path / "jump.plan"
    items = [simple(16, 35.36, 126.82), simple(16, 35.361, 126.82), simple(84, 35.362, 126.82)]
    plan.write_text(json.dumps(plan_doc(items)))
    (tmp_path / "s.toml").write_text(f'[mission]\nplan = "{plan.name}"\n')
    code, io = run_cli(["run", tmp_path / "s.toml", "--out", tmp_path / "out"], capsys)
    lines = io.err.strip().splitlines()
    assert code == 2 and len(lines) == 1, io.err
    for needle in ("s.toml", "jump.plan", "mission.items[2]", "command 84"):
        assert needle in lines[0]
    assert not (tmp_path / "out").exists()


def test_do_jump_is_unrolled_as_the_autopilot_flies_it(tmp_path):
    # A B C, jump to B twice (the section B C is flown three times), then D
    a, b, c, d = (35.3590, 126.8220), (35.3595, 126.8221), (35.3600, 126.8222), (35.3605, 126.8223)
    items = [simple(16, *a, jump_id=1), simple(16, *b, jump_id=2), simple(16, *c, jump_id=3),
             simple(177, p1=2, p2=2, frame=2, jump_id=4), simple(16, *d, jump_id=5)]  # fmt: skip
    path = tmp_path / "j.plan"
    path.write_text(json.dumps(plan_doc(items)))
    expect = [a, b, c, b, c, b, c, d]
    m = read_plan(path)
    assert list(zip(m.lat_deg, m.lon_deg, strict=True)) == expect
    wpl = tmp_path / "j.waypoints"
    rows = ["0\t1\t0\t16\t0\t0\t0\t0\t35.358389\t126.821583\t0\t1"]
    for k, (la, lo) in enumerate([a, b, c], start=1):
        rows.append(f"{k}\t0\t3\t16\t0\t0\t0\t0\t{la}\t{lo}\t0\t1")
    rows.append("4\t0\t2\t177\t2\t2\t0\t0\t0\t0\t0\t1")  # to INDEX 2, twice
    rows.append(f"5\t0\t3\t16\t0\t0\t0\t0\t{d[0]}\t{d[1]}\t0\t1")
    wpl.write_text("QGC WPL 110\n" + "\n".join(rows) + "\n")
    m2 = read_wpl(wpl)
    assert list(zip(m2.lat_deg, m2.lon_deg, strict=True)) == expect


@pytest.mark.parametrize(
    "polygon, spacing, needle",
    [
        ([1, 2, 3], 10.0, "polygon[0]: latitude/longitude 1, None are not numbers"),
        ([[35.0, 126.0], [35.001, 126.0], [35.001, 126.001]], 1e-9, "spacing 1e-09 m is below 0.5 m"),
        ([[35.0, 126.0]] * 3, 10.0, "no survey transect 10 m apart fits inside the polygon"),
        ([[35.0, 126.0], [35.5, 126.0], [35.5, 126.5]], 0.6, "survey of more than 100000 waypoints"),
    ],
)
def test_degenerate_surveys_are_refused_not_crashed(polygon, spacing, needle, tmp_path):
    path = tmp_path / "s.plan"
    path.write_text(json.dumps(plan_doc([survey_item(polygon, spacing, 0.0)])))
    with pytest.raises(MissionFileError, match=None) as exc:
        read_plan(path)
    assert "mission.items[0]" in str(exc.value) and needle in str(exc.value)
