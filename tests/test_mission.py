"""Mission runner, scenarios, the run command's file and error contract."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvsim.cli import main
from asvsim.errors import ScenarioError
from asvsim.mission.runner import TRACK_COLUMNS, run_mission
from asvsim.mission.scenario import Scenario
from asvsim.mission.schema import schema_markdown
from asvsim.mission.simulate import build_batch, run_batch
from asvsim.mission.toml_io import dumps

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"


def test_calm_lawnmower_reaches_every_waypoint_on_the_line():
    m = run_mission(Scenario.load(SCEN / "calm_lawnmower.toml")).metrics
    assert m["waypoints_reached"] == m["waypoints_total"]
    assert m["cross_track_rmse_m"] < 1.0
    assert 1.4 < m["mean_speed_kn"] < 1.6


def test_field_disturbed_lands_near_the_field_figures():
    m = run_mission(Scenario.load(SCEN / "field_disturbed.toml")).metrics
    assert m["waypoints_reached"] == m["waypoints_total"]
    assert 1.4 < m["cross_track_rmse_m"] < 2.8  # field: 2.08 m
    assert 9.0 < m["heading_rmse_deg"] < 19.0  # field: 13.8 deg


@pytest.mark.parametrize(
    "i,length,duration", [(1, 993, 1665), (2, 880, 1126), (3, 1230, 1781), (4, 759, 1083), (5, 2298, 3727)]
)
def test_jangseong_tracks_have_the_survey_lengths_and_durations(i, length, duration):
    m = run_mission(Scenario.load(SCEN / f"jangseong_{i}.toml")).metrics
    assert m["waypoints_reached"] == m["waypoints_total"]
    assert m["distance_m"] == pytest.approx(length, rel=0.03)
    assert m["duration_s"] == pytest.approx(duration, rel=0.03)


def test_batched_vessels_equal_single_runs():
    base = Scenario.load(SCEN / "field_disturbed.toml").with_overrides({"scenario.max_duration_s": 300.0})
    scen = [base.with_overrides({"control.heading_kp": kp}) for kp in (200.0, 300.0, 450.0)]
    seeds = [3, 4, 5]
    batch = run_batch(build_batch(scen, seeds))
    for s, seed, tb in zip(scen, seeds, batch, strict=True):
        single = run_batch(build_batch([s], [seed]))[0]
        for k, v in single.columns.items():
            assert np.array_equal(v, tb.columns[k]), k


def test_seed_changes_the_disturbances_only_through_the_seed():
    s = Scenario.load(SCEN / "field_disturbed.toml").with_overrides({"scenario.max_duration_s": 200.0})
    a, b = run_batch(build_batch([s, s], [1, 2]))
    assert not np.array_equal(a.columns["north"], b.columns["north"])


def test_same_seed_gives_byte_identical_track(tmp_path):
    for d in ("a", "b"):
        assert main(["run", str(SCEN / "calm_lawnmower.toml"), "--out", str(tmp_path / d), "--quiet"]) == 0
    a, b = (tmp_path / d / "track.csv" for d in "ab")
    assert a.read_bytes() == b.read_bytes()
    header = a.read_text().splitlines()[0].split(",")
    assert header[: len(TRACK_COLUMNS)] == list(TRACK_COLUMNS)
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    for key in (
        "heading_rmse_deg",
        "cross_track_rmse_m",
        "max_cross_track_m",
        "duration_s",
        "distance_m",
        "mean_speed_kn",
        "energy_Wh",
        "waypoints_reached",
        "waypoints_total",
    ):
        assert key in metrics
    assert (tmp_path / "a" / "figures" / "trajectory.png").stat().st_size > 1000
    assert (tmp_path / "a" / "figures" / "tracking_errors.png").stat().st_size > 1000


BAD = {
    "malformed": ("[mission\nplan = 1\n", "malformed TOML"),
    "unknown_key": ("[vessel]\npreset = 'kriso'\nno_such_key = 1\n", "no_such_key"),
    "unknown_table": ("[vesel]\npreset = 'kriso'\n", "vesel"),
    "wrong_type": ("[control]\nheading_kp = 'high'\n", "heading_kp"),
    "out_of_range": ("[mission]\nspeed_kn = 40.0\n", "speed_kn"),
    "bad_choice": ("[guidance]\nlaw = 'magic'\n", "law"),
    "missing_plan": ("[mission]\nplan = 'nowhere.csv'\n", "nowhere.csv"),
    "unknown_preset": ("[vessel]\npreset = 'titanic'\n", "titanic"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_exits_2_with_one_line_and_writes_nothing(tmp_path, case):
    text, needle = BAD[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "asvsim", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert needle in lines[0] and str(path) in lines[0]
    assert not out.exists()


def test_docs_scenarios_is_generated_from_the_schema():
    assert (ROOT / "docs" / "scenarios.md").read_text() == schema_markdown()


def test_every_scenario_file_validates():
    for path in sorted(SCEN.glob("*.toml")):
        Scenario.load(path)


def test_plans_in_every_format_agree(tmp_path):
    s = Scenario.load(SCEN / "jangseong_4.toml")
    wp = s.waypoints()
    lat, lon = s.frame.to_geodetic(wp[:, 0], wp[:, 1])
    (tmp_path / "ne.csv").write_text(
        "north_m,east_m\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in wp)
    )
    gj = {"type": "LineString", "coordinates": [[o, a] for a, o in zip(lat, lon, strict=True)]}
    (tmp_path / "p.geojson").write_text(json.dumps(gj))
    for name in ("ne.csv", "p.geojson"):
        other = s.with_overrides({"mission.plan": str(tmp_path / name)})
        assert np.allclose(other.waypoints(), wp, atol=1e-6)
    (tmp_path / "bad.csv").write_text("x,y\n1,2\n3,4\n")
    with pytest.raises(ScenarioError, match="lat_deg,lon_deg or north_m,east_m"):
        s.with_overrides({"mission.plan": str(tmp_path / "bad.csv")})


def test_overrides_are_validated():
    s = Scenario.load(SCEN / "calm_lawnmower.toml")
    assert s.with_overrides({"control.heading_kp": 123.0}).cfg["control"]["heading_kp"] == 123.0
    with pytest.raises(ScenarioError, match="heading_kp"):
        s.with_overrides({"control.heading_kp": -1.0})
    with pytest.raises(ScenarioError, match="nonsense"):
        s.with_overrides({"control.nonsense": 1.0})


scalars = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=False, allow_infinity=False),
    st.booleans(),
    st.text(max_size=20),
)
keys = st.text(alphabet="abcdefghij_", min_size=1, max_size=8)
tables = st.dictionaries(keys, st.one_of(scalars, st.lists(st.floats(-1e3, 1e3), max_size=4)), max_size=5)


@settings(max_examples=40, deadline=None)
@given(st.dictionaries(keys, tables, max_size=4))
def test_toml_writer_round_trips(doc):
    assert tomllib.loads(dumps(doc)) == doc
