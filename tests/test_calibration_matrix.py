"""Tests of benchmarks/calibration_matrix.py: the noise floors, the case construction and one
short simulated case end to end (affine beats 3d and recovers the hard iron)."""

from __future__ import annotations

import csv
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "calibration_matrix", ROOT / "benchmarks" / "calibration_matrix.py"
)
cm = importlib.util.module_from_spec(_spec)
sys.modules["calibration_matrix"] = cm
_spec.loader.exec_module(cm)

#: A small racetrack (full heading circle in a few minutes) for the short end-to-end case.
SMALL_RACETRACK = {
    "mission.length_m": 60.0,
    "mission.width_m": 30.0,
    "mission.laps": 3,
    "scenario.max_duration_s": 420.0,
}
SHORT_WAVE_HEIGHT_M = 0.15


def test_attitude_floor_level_attitude_analytic():
    """Level attitude, yaw 0: yaw noise rotates the horizontal field (error sigma * H), roll
    noise rotates about north (error sigma * sqrt(E^2 + Z^2))."""
    n = 5
    e = np.zeros((n, 3))
    B = np.tile([30000.0, -4000.0, 40000.0], (n, 1))
    s = 1e-3
    yaw = cm.attitude_error_ms(e, B, [0.0, 0.0, s])
    np.testing.assert_allclose(yaw, s**2 * (30000.0**2 + 4000.0**2), rtol=1e-6)
    roll = cm.attitude_error_ms(e, B, [s, 0.0, 0.0])
    np.testing.assert_allclose(roll, s**2 * (4000.0**2 + 40000.0**2), rtol=1e-6)
    both = cm.attitude_error_ms(e, B, [s, 0.0, s])
    np.testing.assert_allclose(both, yaw + roll, rtol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2))
def test_yaw_floor_is_sigma_H_at_any_attitude(psi, phi, theta):
    """A heading error rotates about the NED vertical: the error is sigma * H whatever the
    attitude (the yaw axis of ZYX Euler angles is the NED down axis)."""
    B = np.array([[30000.0, -4000.0, 40000.0]])
    s = 1e-3
    got = cm.attitude_error_ms(np.array([[phi, theta, psi]]), B, [0.0, 0.0, s])
    np.testing.assert_allclose(got, s**2 * (30000.0**2 + 4000.0**2), rtol=1e-5)


@settings(max_examples=25, deadline=None)
@given(st.floats(1.0, 500.0), st.integers(0, 2**31 - 1))
def test_current_coefficients_give_the_requested_interference(level, seed):
    rng = np.random.default_rng(seed)
    currents = 10.0 + rng.normal(0.0, 5.0, (500, 2))
    c = cm.current_coeffs_for(currents, level)
    assert cm.interference_rms(c, currents)[1] == pytest.approx(level, rel=1e-9)
    # the pattern's shape is kept (only scaled)
    p = np.asarray(cm.CURRENT_PATTERN_NT_PER_A)
    np.testing.assert_allclose(c / np.linalg.norm(c), p / np.linalg.norm(p), rtol=1e-12)


def test_misalignment_rotvec_has_the_requested_angle():
    for a in cm.MISALIGNMENT_LEVELS_DEG:
        assert np.linalg.norm(cm.misalignment_rotvec_deg(a)) == pytest.approx(a)


def test_cases_vary_one_thing_from_the_baseline():
    cases = cm.default_cases()
    base = cases[0]
    fields = (
        "scenario",
        "tilt_deg",
        "heading_noise_deg",
        "misalignment_deg",
        "anomaly_peak_nT",
        "current_interference_nT",
    )
    for c in cases[1:]:
        diff = [f for f in fields if getattr(c, f) != getattr(base, f)]
        assert len(diff) == (2 if "two things" in c.varies else 1), (c.name, diff)
    assert len({c.name for c in cases}) == len(cases)


def _fake_result(name, tilt, rows, **case_kw):
    case = cm.Case(name, "tilt excitation", tilt_deg=tilt, **case_kw)
    info = {
        "tilt_std_deg": tilt,
        "vector_floor_nT": 30.0,
        "wave_height_m": 0.1,
        "roll_std_deg": tilt,
        "pitch_std_deg": 0.5,
        "heading_coverage_deg": 360.0,
        "n_samples": 100,
        "interference_rms_nT": 0.0,
        "interference_varying_rms_nT": 100.0,
    }
    full = {m: {"status": "ok", **{k: 0.0 for k in cm.METRIC_KEYS}, **r} for m, r in rows.items()}
    return cm.CaseResult(case, info, full)


def test_targets_pass_and_miss_and_the_files(tmp_path):
    good = _fake_result(
        "good",
        3.0,
        {
            "affine": {"F_rmse_nT": 5.0, "vector_rmse_nT": 33.0},
            "3d": {"F_rmse_nT": 20.0},
            "joint": {"F_rmse_nT": 5.05},
        },
    )
    bad = _fake_result(
        "bad",
        2.0,
        {
            "affine": {"F_rmse_nT": 7.0, "vector_rmse_nT": 40.0},
            "3d": {"F_rmse_nT": 20.0},
            "joint": {"F_rmse_nT": 7.2},
        },
    )
    low = _fake_result(
        "low tilt", 1.0, {"affine": {"F_rmse_nT": 9.0, "vector_rmse_nT": 90.0}, "3d": {"F_rmse_nT": 9.0}}
    )
    anom = _fake_result(
        "anom", 3.0, {"affine": {"F_rmse_nT": 12.0}, "joint": {"F_rmse_nT": 8.0}}, anomaly_peak_nT=200.0
    )
    checks = cm.check_targets([good, bad, low, anom])
    by = {(c.case, c.target.split()[0] + c.target.split()[1]): c.passed for c in checks}
    assert by[("good", "affineF")] and by[("good", "affinevector")] and by[("good", "3dF")]
    assert not by[("bad", "affineF")] and not by[("bad", "affinevector")]
    assert by[("bad", "3dF")] is False  # 20 / 7 < 3
    assert by[("good", "jointF")] and not by[("bad", "jointF")]
    assert not any(c.case == "low tilt" and c.target.startswith("affine F") for c in checks)
    assert by[("anom", "affineF")] is False  # 12 / 8 = 1.5 < 2
    cm.write_csv(tmp_path / "m.csv", [good, bad])
    rows = list(csv.DictReader(open(tmp_path / "m.csv")))
    assert {(r["case"], r["method"]) for r in rows} == {
        (n, m) for n in ("good", "bad") for m in ("affine", "3d", "joint")
    }
    assert float([r for r in rows if r["case"] == "bad" and r["method"] == "affine"][0]["F_rmse_nT"]) == 7.0
    cm.write_markdown(tmp_path / "m.md", [good, bad], checks, {"duration_s": 100.0}, "test")
    text = (tmp_path / "m.md").read_text()
    assert "**MISS**" in text and "PASS" in text and "| good |" in text


def test_short_simulated_case_affine_beats_3d_and_recovers_hard_iron():
    """One baseline survey (small racetrack, about 400 s, 2-3 deg of wave tilt): affine reaches
    the sensor-noise F floor, stays near the vector floor, beats 3d >= 3x in F and recovers
    the ~2 uT hard iron to a few tens of nT."""
    case = cm.Case("baseline", "-")
    bases = {cm.FULL_SCENARIO: cm.load_base(cm.FULL_SCENARIO, None).with_overrides(SMALL_RACETRACK)}
    scenario, info = cm.build_scenario(case, bases, SHORT_WAVE_HEIGHT_M, None)
    res = cm.run_case(case, scenario, info, ["3d", "affine"])
    i, a, t = res.info, res.rows["affine"], res.rows["3d"]
    assert i["heading_coverage_deg"] == 360.0 and i["tilt_std_deg"] > 2.0
    assert i["sensor_noise_nT"] == pytest.approx(cm.SENSOR_NOISE_NT)
    assert a["status"] == "ok" and t["status"] == "ok"
    assert a["F_rmse_nT"] < 1.2 * i["F_floor_nT"]
    assert a["vector_rmse_nT"] < 1.2 * i["vector_floor_nT"]
    assert t["F_rmse_nT"] > 3.0 * a["F_rmse_nT"]
    b = np.asarray(scenario_hard_iron(scenario))
    assert a["hard_iron_error_norm_nT"] < 0.03 * np.linalg.norm(b)


def scenario_hard_iron(scenario):
    """The drawn hard iron of a scenario's magnetometer (nT)."""
    from asvsim.mission.survey import sensor_models

    return sensor_models(scenario, scenario.seed)[1].hard_iron_nT


def test_wave_height_search_hits_the_tilt():
    s = cm.load_base(cm.FULL_SCENARIO, None).with_overrides(SMALL_RACETRACK)
    h, notes = cm.wave_height_for_tilt(s, 2.0)
    got = cm.survey_motion(cm.simulate(s.with_overrides({"environment.wave_height_m": h})))
    assert got["tilt_std_deg"] == pytest.approx(2.0, rel=0.05)
    assert h > 0 and len(notes) == 1 + cm.TILT_SEARCH_ITERATIONS


def test_benchmark_scenarios_carry_the_target_sensors():
    """Both base scenarios validate and hold the issue-4 sensors: 5 nT magnetometer noise,
    FOG [0.01, 0.01, 0.05] deg without bias, no current interference, a quiet site."""
    from asvsim.mission.survey import sensor_models

    for name in (cm.FULL_SCENARIO, cm.HALF_SCENARIO):
        s = cm.load_base(name, None)
        world, mag, att, _ = sensor_models(s, s.seed)
        assert mag.noise_std_nT == pytest.approx(cm.SENSOR_NOISE_NT)
        np.testing.assert_allclose(np.rad2deg(att.noise_rad), [0.01, 0.01, 0.05])
        np.testing.assert_allclose(att.bias_rad, 0.0)
        np.testing.assert_allclose(mag.current_coeffs_nT_per_A, 0.0)
        assert not s.cfg["world"].get("dipoles") and not s.cfg["world"].get("random_field")
        assert np.rad2deg(np.linalg.norm(mag.misalignment_rotvec_rad)) == pytest.approx(1.0, rel=1e-5)
