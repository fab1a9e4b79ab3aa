"""Quality control (asvsim.processing.qc and ``asvsim qc``) against known answers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from processing_survey import survey

from asvsim.processing import qc


def test_fourth_difference_kills_cubics_and_has_variance_70_sigma2():
    x = np.linspace(-3, 3, 200)
    assert np.allclose(qc.fourth_difference(1 - 2 * x + 0.5 * x**2 - 0.3 * x**3), 0.0, atol=1e-10)
    # independent re-implementation: numpy's 4th difference, the same stencil
    rng = np.random.default_rng(0)
    w = rng.normal(0, 2.0, 200_000)
    assert np.allclose(qc.fourth_difference(w), np.diff(w, 4))
    assert abs(np.var(qc.fourth_difference(w)) / (70 * 4.0) - 1) < 0.02


@pytest.mark.parametrize("sigma", [0.1, 0.7, 3.0])
def test_noise_is_recovered_from_the_fourth_difference_on_a_smooth_signal(sigma):
    rng = np.random.default_rng(1)
    s = np.arange(20_000) * 0.15  # metres along a line at 10 Hz, 1.5 m/s
    signal = 40 * np.exp(-((s - 1500) ** 2) / (2 * 30.0**2)) + 5 * np.sin(s / 80.0)  # anomaly + trend
    x = signal + rng.normal(0, sigma, s.size)
    x[rng.choice(s.size, 20, replace=False)] += 50 * sigma  # spikes must not inflate it
    q = qc.noise_from_fourth_difference(x)
    assert abs(q["sigma_nT"] / sigma - 1) < 0.05
    # the normalised d4 (d4 / 16) and the conversion between the two
    assert np.isclose(q["sigma_nT"], q["normalised_d4_std_nT"] * 16 / np.sqrt(70))


def test_spikes_are_found_exactly():
    rng = np.random.default_rng(2)
    x = np.sin(np.arange(5000) / 50.0) + rng.normal(0, 0.1, 5000)
    where = np.array([100, 1000, 2500, 2503, 4000])
    x[where[:3]] += 5.0
    x[where[3:]] -= 5.0
    found = np.flatnonzero(qc.find_spikes(x))
    assert found.tolist() == where.tolist()


def test_diurnal_chord_departure_of_a_line_and_a_sine():
    t = np.arange(0.0, 7200.0, 1.0)
    assert qc.diurnal_chord_range(t, 3.0 + 0.01 * t)["max_departure_nT"] < 1e-9
    # a sine's chord over c seconds departs by at most A (1 - cos(pi c / P)) (the sagitta at a peak)
    A, P, c = 100.0, 3600.0, 300.0
    r = qc.diurnal_chord_range(t, A * np.sin(2 * np.pi * t / P), c)
    assert abs(r["max_departure_nT"] / (A * (1 - np.cos(np.pi * c / P))) - 1) < 0.02
    assert abs(r["range_nT"] - 2 * A) < 0.01


def test_minimum_detectable_anomaly():
    assert qc.minimum_detectable_anomaly_nT(1.0) == pytest.approx(3.0)
    assert qc.minimum_detectable_anomaly_nT(1.0, 2.0) == pytest.approx(3.0 * np.sqrt(1 + 2.0))


def _cloverleaf_log(err_coef=(0.0, 5.0, 0.0, 0.0, 0.0), sigma=0.05, rng=None):
    """Four 120 m legs through (0, 0) at headings 0, 90, 180, 270 joined by arcs, one file."""
    rng = rng or np.random.default_rng(3)
    pts, step = [], 0.2
    for k, a in enumerate(np.deg2rad([0, 90, 180, 270])):
        u = np.array([np.sin(a), np.cos(a)])  # (east, north)
        s = np.arange(-60, 60, step)
        pts.append(s[:, None] * u)
        if k < 3:  # a loop of radius 40 m to the next leg's start
            nxt = np.deg2rad([0, 90, 180, 270][k + 1])
            end, start = 60 * u, -60 * np.array([np.sin(nxt), np.cos(nxt)])
            c = 0.5 * (end + start)
            r = 0.5 * np.hypot(*(start - end))
            a0 = np.arctan2(*(end - c)[::-1])
            ang = a0 - np.linspace(0, np.pi, int(np.pi * r / step))
            pts.append(c + r * np.column_stack([np.cos(ang), np.sin(ang)]))
    xy = np.vstack(pts)
    d = np.gradient(xy, axis=0)
    h = np.rad2deg(np.arctan2(d[:, 0], d[:, 1]))
    hr = np.deg2rad(h)
    e = np.asarray(err_coef) @ np.vstack(
        [np.ones_like(hr), np.cos(hr), np.sin(hr), np.cos(2 * hr), np.sin(2 * hr)]
    )
    F = 50000 + 0.05 * xy[:, 0] + e + rng.normal(0, sigma, len(xy))
    return {"easting_m": xy[:, 0], "northing_m": xy[:, 1], "time_s": np.arange(len(xy)) * 0.1,
            "yaw_deg": h, "F_nT": F, "F_ref_nT": np.full(len(xy), 50000.0)}  # fmt: skip


def test_heading_error_table_from_a_cloverleaf():
    cols = _cloverleaf_log()
    report, flags = qc.quality_control(cols, level="none")
    table = {r["heading_deg"]: r["error_nT"] for r in report["heading_error"]["table"]}
    # 5 cos H about the mean: +5 north, -5 south, 0 east and west
    assert sorted(table) == [0.0, 90.0, 180.0, 270.0]
    assert table[0.0] == pytest.approx(5.0, abs=0.1)
    assert table[180.0] == pytest.approx(-5.0, abs=0.1)
    assert abs(table[90.0]) < 0.1 and abs(table[270.0]) < 0.1
    assert report["heading_error"]["peak_to_peak_nT"] == pytest.approx(10.0, abs=0.2)
    assert np.hypot(*report["heading_error"]["centre_m"]) < 1.0
    # the heading levelling of the same log removes it: crossover RMS to the noise level
    after, _ = qc.quality_control(cols, level="heading")
    # the N-E, N-W, S-E and S-W crossings differ by +-5 nT (N and S are parallel: no crossing)
    assert after["crossovers"]["count"] == 4
    assert after["crossovers"]["rms_before_nT"] == pytest.approx(5.0, abs=0.1)
    assert after["crossovers"]["rms_after_nT"] < 0.2
    assert set(flags) >= {"line_id", "is_tie", "qc_spike", "qc_noisy_line", "F_levelled_nT"}


def _survey_csv(path, sigma, spikes=0, seed=4):
    from asvsim.data import write_table

    rng = np.random.default_rng(seed)
    xy, t, h, _l, _t = survey(6, 20.0, 120.0, (10.0, 60.0, 110.0), step_m=0.15, noise_m=0.2, rng=rng)
    F = (
        50000
        + 30 * np.exp(-((xy[:, 0] - 50) ** 2 + (xy[:, 1] - 60) ** 2) / 800.0)
        + rng.normal(0, sigma, len(t))
    )
    idx = rng.choice(len(t), spikes, replace=False) if spikes else []
    F[idx] += 40 * sigma
    write_table(path, {"time_s": t, "easting_m": xy[:, 0] + 302000, "northing_m": xy[:, 1] + 3914900,
                       "yaw_deg": h, "F_nT": F, "F_ref_nT": np.full(len(t), 50000.0)})  # fmt: skip
    return np.sort(idx)


def test_cli_qc_contract_and_noise_recovery(tmp_path):
    sigma = 0.6
    spikes = _survey_csv(tmp_path / "cal.csv", sigma, spikes=4)
    out = tmp_path / "qc"
    r = subprocess.run([sys.executable, "-m", "asvsim", "qc", str(tmp_path / "cal.csv"), "--out", str(out)],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr
    q = json.loads((out / "qc.json").read_text())
    assert {"noise_nT", "spikes", "crossovers", "lines"} <= set(q)
    assert abs(q["noise_nT"] / sigma - 1) < 0.2
    assert q["spikes"]["count"] == len(spikes)
    assert {"count", "rms_before_nT", "rms_after_nT"} <= set(q["crossovers"])
    assert q["crossovers"]["count"] == 18
    assert len(q["lines"]) == 9 and sum(ln["is_tie"] for ln in q["lines"]) == 3
    assert q["minimum_detectable_anomaly_nT"] > 3 * sigma * 0.8
    from asvsim.data import read_table

    flags = read_table(out / "qc_flags.csv")
    assert np.flatnonzero(flags["qc_spike"]).tolist() == spikes.tolist()
    assert (out / "manifest.json").exists()


def test_cli_qc_help_and_bad_input(tmp_path):
    h = subprocess.run([sys.executable, "-m", "asvsim", "qc", "--help"], capture_output=True, text=True)
    assert h.returncode == 0 and "--out" in h.stdout
    from asvsim.data import write_table

    write_table(tmp_path / "bad.csv", {"time_s": np.arange(10.0), "easting_m": np.arange(10.0)})
    r = subprocess.run([sys.executable, "-m", "asvsim", "qc", str(tmp_path / "bad.csv"), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "F_nT" in r.stderr
    assert not (tmp_path / "o").exists()
    cmd = [sys.executable, "-m", "asvsim", "qc", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "o")]
    r2 = subprocess.run([*cmd, "--spike-sigma", "-1"], capture_output=True, text=True)
    assert r2.returncode == 2 and "--spike-sigma" in r2.stderr


@pytest.fixture(scope="module")
def simulated_ties():
    """A simulated 80 m x 60 m lawnmower (3 lines) with 2 tie lines, calm water, 3 kn (1.5 s)."""
    from pathlib import Path

    import asvsim

    root = Path(__file__).resolve().parents[1]
    s = asvsim.Scenario.load(root / "scenarios" / "calm_lawnmower.toml").with_overrides(
        {
            "mission.polygon_m": [[0.0, 0.0], [80.0, 0.0], [80.0, 60.0], [0.0, 60.0]],
            "mission.tie_spacing_m": 40.0,
            "mission.speed_kn": 3.0,
        }  # fmt: skip
    )
    return asvsim.simulate(s)


def test_qc_recovers_the_simulated_sensor_noise_and_finds_the_ties(simulated_ties):
    from asvsim.sensors.magnetometer import noise_std_nT

    log, truth = simulated_ties.log, simulated_ties.truth
    m = truth.params["magnetometer"]
    sigma = noise_std_nT(m["noise_density_nT_rtHz"], m["rate_Hz"])  # per axis, 0.67 nT here
    # the total intensity of the raw readings: noise per axis projects onto F one to one
    F = np.linalg.norm(np.column_stack([log["mag_x_nT"], log["mag_y_nT"], log["mag_z_nT"]]), axis=1)
    cols = {"lat_deg": log["lat_deg"], "lon_deg": log["lon_deg"], "time_s": log["time_s"], "F_nT": F}
    report, _flags = qc.quality_control(cols, level="none")
    assert abs(report["noise_nT"] / sigma - 1) < 0.2
    long_lines = [ln for ln in report["lines"] if ln["length_m"] > 45.0]
    assert sum(ln["is_tie"] == 0 for ln in long_lines) == 3  # the survey lines (72-78 m)
    assert sum(ln["is_tie"] == 1 for ln in long_lines) == 2  # the ties (53-55 m)
    assert report["crossovers"]["count"] == 6


def test_a_noisy_line_is_flagged_and_only_it():
    rng = np.random.default_rng(6)
    xy, t, h, line, _tie = survey(6, 20.0, 120.0, (10.0, 60.0, 110.0), step_m=0.15, noise_m=0.1, rng=rng)
    F = 50000 + 0.05 * xy[:, 0] + rng.normal(0, 0.2, len(t))
    F[line == 2] += rng.normal(0, 3.0, int(np.sum(line == 2)))  # d4/16 std about 1.6 nT there
    report, flags = qc.quality_control(
        {"easting_m": xy[:, 0], "northing_m": xy[:, 1], "time_s": t, "F_nT": F}
    )
    flagged = [ln for ln in report["lines"] if ln["noise_flag"]]
    assert len(flagged) == 1
    k = flagged[0]["line_id"]
    assert np.mean(line[flags["line_id"] == k] == 2) > 0.95
    assert abs(flagged[0]["noise_nT"] / np.hypot(3.0, 0.2) - 1) < 0.1
    assert np.all(flags["qc_noisy_line"] == (flags["line_id"] == k))


def test_cli_qc_refuses_a_bad_out_before_any_work(tmp_path):
    _survey_csv(tmp_path / "cal.csv", 0.5)
    (tmp_path / "afile").write_text("x")
    cmd = [sys.executable, "-m", "asvsim", "qc", str(tmp_path / "cal.csv"), "--out", str(tmp_path / "afile")]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2 and "is a file" in r.stderr
