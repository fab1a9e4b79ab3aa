"""The simulated magnetometer survey written by `asvsim run` (issue 3 outputs)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from asvsim.data import LOG_REQUIRED, SurveyLog, read_table
from asvsim.frames import euler_to_dcm
from asvsim.mission.runner import run_mission
from asvsim.mission.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
SHORT = {"scenario.max_duration_s": 240.0}


def _survey(overrides=None):
    s = Scenario.load(ROOT / "scenarios" / "calm_lawnmower.toml").with_overrides(
        {**SHORT, **(overrides or {})}
    )
    return run_mission(s)


def test_ideal_sensors_read_the_rotated_true_field():
    sv = _survey(
        {
            "sensors.magnetometer": {"distortion": "none", "noise_density_nT_rtHz": 0.0},
            "sensors.attitude": {"noise_deg": [0.0, 0.0, 0.0], "bias_deg": [0.0, 0.0, 0.0]},
        }
    )
    log, truth = sv.log, sv.truth
    R = euler_to_dcm(*np.radians([log["roll_deg"], log["pitch_deg"], log["yaw_deg"]]))
    B = np.column_stack([truth["mag_n_nT"], truth["mag_e_nT"], truth["mag_d_nT"]])
    raw = np.column_stack([log["mag_x_nT"], log["mag_y_nT"], log["mag_z_nT"]])
    assert np.allclose(raw, np.einsum("nji,nj->ni", R, B), atol=1e-6)


def test_known_inverse_distortion_returns_the_truth_within_noise():
    sv = _survey({"sensors.attitude": {"noise_deg": [0.0, 0.0, 0.0], "bias_deg": [0.0, 0.0, 0.0]}})
    ct = sv.truth.params["calibration_truth"]
    W, k, g = np.asarray(ct["W"]), np.asarray(ct["k_nT"]), np.asarray(ct["current_terms_nT_per_A"])
    log, truth = sv.log, sv.truth
    raw = np.column_stack([log["mag_x_nT"], log["mag_y_nT"], log["mag_z_nT"]])
    cur = np.column_stack([log["current_port_A"], log["current_stbd_A"]])
    body = raw @ W.T + k + cur @ g.T
    R = euler_to_dcm(*np.radians([log["roll_deg"], log["pitch_deg"], log["yaw_deg"]]))
    B = np.column_stack([truth["mag_n_nT"], truth["mag_e_nT"], truth["mag_d_nT"]])
    resid = np.einsum("nij,nj->ni", R, body) - B
    noise = sv.truth.params["magnetometer"]["noise_density_nT_rtHz"] * np.sqrt(
        sv.truth.params["magnetometer"]["rate_Hz"] / 2
    )
    assert np.sqrt(np.mean(resid**2)) < 1.2 * noise + 1e-9
    raw_err = np.einsum("nij,nj->ni", R, raw) - B
    assert np.sqrt(np.mean(raw_err**2)) > 100 * noise  # the distortion was really there


def test_truth_is_the_world_at_the_sensor_on_the_same_rows():
    sv = _survey()
    assert np.array_equal(sv.log["time_s"], sv.truth["time_s"])
    pts = np.column_stack([sv.truth["north_m"], sv.truth["east_m"], sv.truth["down_m"]])
    B = sv.world.field_ned(pts, sv.truth["time_s"])
    assert np.allclose(B[:, 0], sv.truth["mag_n_nT"]) and np.allclose(B[:, 2], sv.truth["mag_d_nT"])
    assert np.allclose(np.linalg.norm(B, axis=1), sv.truth["F_nT"])
    assert np.all(sv.truth["down_m"] > 0.3)  # the sensor hangs below the hull


def test_run_writes_the_survey_files(tmp_path):
    out = tmp_path / "run"
    scen = tmp_path / "s.toml"
    scen.write_text(
        (ROOT / "scenarios" / "calm_lawnmower.toml")
        .read_text()
        .replace(
            'description = "calm-water lawnmower, 20 m line spacing"',
            'description = "short"\nmax_duration_s = 200.0',
        )
    )
    (tmp_path / "missions").mkdir()
    r = subprocess.run(
        [sys.executable, "-m", "asvsim", "run", str(scen), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    log = SurveyLog.read_csv(out / "log.csv")
    cols = list(log.columns)
    assert cols[: len(LOG_REQUIRED)] == list(LOG_REQUIRED)
    truth = read_table(
        out / "truth.csv", ("time_s", "mag_n_nT", "mag_e_nT", "mag_d_nT", "F_nT", "D_deg", "I_deg")
    )
    assert len(truth["time_s"]) == len(log)
    params = json.loads((out / "truth.json").read_text())
    assert {"magnetometer", "attitude", "gnss", "world"} <= set(params)
    ds = xr.open_dataset(out / "truth_grid.nc")
    assert {"F_nT", "D_deg", "I_deg", "anomaly_nT"} <= set(ds.data_vars)
    assert ds["F_nT"].attrs["units"] == "nT"
    for fig in ("mag_components.png", "mag_body_scatter.png"):
        assert (out / "figures" / fig).stat().st_size > 1000


@pytest.mark.parametrize(
    "table,needle",
    [
        ("[world]\nmodel = 'WMM1900'\ndate = '2025-01-01'\n", "WMM1900"),
        ("[world]\ndate = '2025-01-01'\n[sensors.magnetometer]\nbogus = 1\n", "bogus"),
    ],
)
def test_bad_world_or_sensor_keys_exit_2_and_write_nothing(tmp_path, table, needle):
    scen = tmp_path / "bad.toml"
    scen.write_text("[mission]\npattern = 'racetrack'\nlaps = 1\n" + table)
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "asvsim", "run", str(scen), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr
    assert not out.exists()


def test_diurnal_world_writes_a_base_station_record(tmp_path):
    from asvsim.data import read_table

    sv = _survey({"world.diurnal": {"amplitude_nT": 25.0, "period_s": 3600.0, "seed": 1}})
    sv.write(tmp_path, figures=False)
    base = read_table(tmp_path / "base_station.csv", ("time_s", "F_nT"))
    assert np.allclose(base["time_s"], sv.log["time_s"], rtol=0, atol=1e-6)
    # the base station sees exactly the world's diurnal variation on top of a static field
    expected = sv.world.diurnal_ned(sv.log["time_s"])
    assert np.allclose(base["diurnal_n_nT"], expected[:, 0])
    assert np.ptp(base["F_nT"]) > 1.0
