"""Simulation-based tuning: it improves on its start, writes loadable outputs, fails cleanly."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from asvsim import tuning as tu
from asvsim.cli import main
from asvsim.mission.runner import run_mission
from asvsim.mission.scenario import Scenario
from asvsim.mission.toml_io import dumps

ROOT = Path(__file__).resolve().parents[1]
SHORT_S = 400.0  # the first legs and waypoint switches of field_disturbed


@pytest.fixture(scope="module")
def short():
    """field_disturbed cut to SHORT_S, without [world]: no sensors, so `asvsim run` (and the
    tuner) run guidance on the true state, in batches."""
    base = Scenario.load(ROOT / "scenarios" / "field_disturbed.toml")
    raw = {k: v for k, v in base.raw.items() if k != "world"}
    s = Scenario.from_dict(raw, base.base_dir, base.where)
    return s.with_overrides({"scenario.max_duration_s": SHORT_S})


@pytest.fixture(scope="module")
def result(short):
    return tu.tune(short, "cross_track_rmse_m", budget=14, n_seeds=2)


def test_tuning_improves_the_objective_on_fixed_seeds(result, short):
    assert result.seeds == [short.seed, short.seed + 1]
    assert result.tuned_objective < result.designed_objective
    assert result.tuned_objective < result.default_objective
    # the reported metrics are reproducible means over the seeds; the objective is that mean,
    # times the penalties (none for the reference itself)
    default, tuned = result.history[0], result.history[-1]
    assert default.objective == default.metrics["cross_track_rmse_m"] == result.default_objective
    assert tuned.objective >= tuned.metrics["cross_track_rmse_m"]
    for ev in (default, tuned):
        runs = [run_mission(short.with_overrides(ev.params), seed).metrics for seed in result.seeds]
        assert np.mean([m["cross_track_rmse_m"] for m in runs]) == pytest.approx(
            ev.metrics["cross_track_rmse_m"], rel=1e-12
        )
    for p in result.space:  # inside the bounds, which lie inside the schema ranges
        assert p.lo <= result.tuned_params[p.key] <= p.hi
    assert len(result.history) <= 14 + 3


def test_search_space_respects_the_schema(short):
    space = tu.search_space(short, {"control.heading_kp": 5e5, "guidance.blend_heading_scale_deg": 100.0})
    by = {p.key: p for p in space}
    assert by["control.heading_kp"].hi == 1e6  # schema maximum
    assert by["guidance.blend_heading_scale_deg"].hi == 180.0
    assert {p.key for p in space} == set(tu.CONTROL_PARAMETERS + tu.GUIDANCE_PARAMETERS["blended"])
    ilos = short.with_overrides({"guidance.law": "ilos"})
    assert {p.key for p in tu.search_space(ilos, {})} == {
        *tu.CONTROL_PARAMETERS,
        "guidance.lookahead_m",
        "guidance.ilos_gain",
    }
    p = by["control.heading_kp"]
    assert p.from_unit(p.to_unit(1.2345e5)) == pytest.approx(1.2345e5)
    assert p.from_unit(2.0) == p.hi and p.from_unit(-1.0) == p.lo


def test_weighted_objective_of_the_reference_is_the_sum_of_weights(short):
    ev = tu.Evaluator(short, [short.seed], "weighted", {"control.heading_kp": 300.0})
    assert ev.history[0].objective == pytest.approx(sum(tu.WEIGHTS.values()))
    assert ev.evaluate([{"control.heading_kp": 300.0}]) == [ev.history[0].objective]  # cached, no rerun
    assert len(ev.history) == 1


def test_energy_hungry_candidates_are_penalised(short):
    ev = tu.Evaluator(short, [short.seed], "cross_track_rmse_m", {"control.heading_kp": 300.0})
    (obj,) = ev.evaluate([{"control.heading_kp": 3e4, "control.heading_kd": 3e4}])  # bang-bang thrusters
    m, r = ev.history[-1].metrics, ev.reference_metrics[0]
    ratio = (m["energy_Wh"] / m["waypoints_reached"]) / (r["energy_Wh"] / r["waypoints_reached"])
    assert ratio > tu.ENERGY_LIMIT_FACTOR
    missed = max(0, r["waypoints_reached"] - m["waypoints_reached"]) / m["waypoints_total"]
    want = m["cross_track_rmse_m"] * (1 + tu.MISSED_WAYPOINT_PENALTY * missed)
    assert obj == pytest.approx(want * (1 + tu.ENERGY_EXCESS_PENALTY * (ratio - tu.ENERGY_LIMIT_FACTOR)))


def test_missing_waypoints_are_penalised(short):
    ev = tu.Evaluator(short, [short.seed], "cross_track_rmse_m", {"control.heading_kp": 300.0})
    # a nearly rudderless vessel drifts: fewer waypoints than the reference -> penalty factor
    (slow,) = ev.evaluate([{"control.heading_kp": 1.0, "control.heading_kd": 1.0}])
    m = ev.history[-1].metrics
    missed = (ev.reference_metrics[0]["waypoints_reached"] - m["waypoints_reached"]) / m["waypoints_total"]
    assert missed > 0
    r = ev.reference_metrics[0]
    ratio = (m["energy_Wh"] / m["waypoints_reached"]) / (r["energy_Wh"] / r["waypoints_reached"])
    energy = 1 + tu.ENERGY_EXCESS_PENALTY * max(0.0, ratio - tu.ENERGY_LIMIT_FACTOR)
    assert slow == pytest.approx(m["cross_track_rmse_m"] * (1 + tu.MISSED_WAYPOINT_PENALTY * missed) * energy)


def test_outputs_are_written_and_tuned_toml_loads(result, tmp_path):
    paths = tu.write_tuning(result, tmp_path)
    assert all(p.exists() for p in paths)
    loaded = Scenario.load(tmp_path / "tuned.toml")
    for k, v in result.tuned_params.items():
        table, name = k.split(".")
        assert loaded.cfg[table][name] == pytest.approx(v, rel=1e-15)
    assert np.array_equal(loaded.waypoints(), result.scenario.waypoints())
    rows = list(csv.DictReader(open(tmp_path / "tuning.csv")))
    assert len(rows) == len(result.history)
    assert [r["label"] for r in rows][:2] == ["default", "designed"] and rows[-1]["label"] == "tuned"
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["tuned_objective"] == pytest.approx(result.tuned_objective)
    assert set(s) >= {"default_objective", "designed_objective", "tuned_objective", "tuned_params"}
    for f in ("objective_vs_parameters.png", "tracks_before_after.png", "heading_design.png"):
        assert (tmp_path / "figures" / f).stat().st_size > 1000


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(dumps({"control": {"heading_kp": -1.0}}))
    assert main(["tune", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "heading_kp" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()
    with pytest.raises(tu.TuningError):
        tu.Evaluator(Scenario.load(ROOT / "scenarios" / "calm_lawnmower.toml"), [0], "speed", {})


def test_differential_evolution_batches_a_population(short):
    brief = short.with_overrides({"scenario.max_duration_s": 200.0})
    d = len(tu.search_space(brief, {}))
    res = tu.tune(
        brief,
        "heading_rmse_deg",
        budget=2 * tu.DE_POPSIZE * d,
        n_seeds=1,
        method="differential-evolution",
        rng=np.random.default_rng(1),
    )
    assert res.tuned_objective <= res.designed_objective  # the design seeds the population
    assert len(res.history) > tu.DE_POPSIZE * d


def test_sensor_equipped_scenario_is_tuned_with_the_ekf_in_the_loop():
    """field_disturbed has sensors: the tuner's metrics are those `asvsim run` reports with the
    EKF in the loop, missions spread over worker processes."""
    s = Scenario.load(ROOT / "scenarios" / "field_disturbed.toml").with_overrides(
        {"scenario.max_duration_s": 60.0}
    )
    res = tu.tune(s, "cross_track_rmse_m", budget=2, n_seeds=2, workers=2)
    assert res.summary()["navigation"] == "ekf"
    want = np.mean([run_mission(s, seed).metrics["cross_track_rmse_m"] for seed in res.seeds])
    assert res.history[0].metrics["cross_track_rmse_m"] == pytest.approx(want, rel=1e-12)
    assert res.tuned_objective <= res.designed_objective


def test_cli_help_names_every_registered_choice():
    """The tune command keeps numpy and the simulator out of its module top (fast CLI start),
    so its help lists the registries' names as text: they must stay in step."""
    from asvsim.commands import tune as cmd
    from asvsim.sweep import NAVIGATION_MODES

    assert all(name in cmd.OBJECTIVE_HELP for name in tu.OBJECTIVES)
    assert all(name in cmd.METHOD_HELP for name in tu.OPTIMISERS)
    assert all(name in cmd.NAVIGATION_HELP for name in NAVIGATION_MODES)


def test_design_with_the_ekf_in_the_loop_meets_the_identified_navigation_error():
    """With guidance on the estimate, the designed loop gain on the cross-track error meets
    three standard deviations of the estimate's error, identified on a simulated mission,
    within the yaw-moment limit; on perfect navigation the saturation radius alone sets the
    design (a faster loop); without sensors the noise limit does not apply."""
    from asvsim.control.design import NOISE_SIGMAS

    s = Scenario.load(ROOT / "scenarios" / "field_disturbed.toml").with_overrides(
        {"scenario.max_duration_s": SHORT_S}
    )
    over, _, gains = tu.design_for_scenario(s)
    _, _, perfect = tu.design_for_scenario(s, navigation="perfect")
    assert gains.radius_radps < perfect.radius_radps
    # the error was identified on the first (GNSS-limited) design; it hardly depends on the
    # gains, so flying the final design gives nearly the same figure
    sigma = tu.identify_navigation_error(s.with_overrides(over))
    moment = over["control.heading_kp"] * over["guidance.cross_track_gain_per_m"] * NOISE_SIGMAS * sigma
    assert moment == pytest.approx(s.cfg["control"]["max_yaw_moment_Nm"], rel=0.05)
    _, _, g_short = tu.design_for_scenario(
        Scenario.from_dict({k: v for k, v in s.raw.items() if k != "world"}, s.base_dir, s.where)
    )
    assert g_short.radius_radps == pytest.approx(perfect.radius_radps)


def test_identified_navigation_error_holds_the_filter_noise_and_the_current_lag():
    """The identified error of the estimate is below the GNSS fix noise it filters in still
    water, and an unmodelled current adds its lag (the estimate trails down-current)."""
    from asvsim.mission.navigation_loop import navigation_params

    s = Scenario.load(ROOT / "scenarios" / "field_disturbed.toml").with_overrides(
        {"scenario.max_duration_s": SHORT_S}
    )
    gnss_sigma = float(np.sqrt(np.mean(np.square(navigation_params(s, s.seed)[2].noise_m))))
    still = tu.identify_navigation_error(s.with_overrides({"environment.current_speed_mps": 0.0}))
    drift = tu.identify_navigation_error(s)
    assert 0.0 < still < gnss_sigma
    assert drift > 1.5 * still
