"""Magnetometer clock lag (asvsim.calibration.lag): recovery of an injected lag, and the
calibration contract of issue #14: a survey split into streams (GNSS 10 Hz, attitude 100 Hz,
magnetometer 1 Hz, a known lag of a few tenths of a second), imported with the lag estimated,
calibrates with ``affine`` to within 10 % of the F RMSE of the same survey's synchronous log.

The fast tests use the independent forward model of tests/synthetic_survey.py at 100 Hz (its
attitude noise and magnetometer noise as a real FOG and fluxgate have them); the slow test
uses the simulator's own survey (``asvsim.simulate``) and the two commands.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from synthetic_survey import B_REF, make_survey, typical_distortion

import asvsim
from asvsim.calibration import evaluate
from asvsim.calibration.lag import DEFAULT_LAG_STEP_S, estimate_mag_lag, import_streams
from asvsim.errors import CalibrationError

ATT_HZ, GNSS_HZ, MAG_HZ = 100.0, 10.0, 1.0
#: Lag recovery tolerance, s: a tenth of an attitude interval at 100 Hz (measured errors are
#: 0.1-0.2 ms; without the estimator's running mean over the attitude they were 3 ms, pulled
#: toward the middle of an interval, where blending two samples halves their noise).
LAG_TOL_S = 0.1 / ATT_HZ


@pytest.fixture(scope="module")
def survey():
    """Ten minutes at 100 Hz: box turns (every heading), 3 deg waves, a typical distortion."""
    rng = np.random.default_rng(11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_survey(
            rng, n=60_000, dt=1.0 / ATT_HZ, pattern="full", leg_s=60.0, distortion=typical_distortion(rng)
        )


def split(sv, lag_s):
    """The survey as streams; magnetometer stamps late by ``lag_s`` (t_mag = t + L)."""
    c = sv.log.columns
    im = np.arange(0, len(sv.log), int(ATT_HZ / MAG_HZ))
    ig = np.arange(0, len(sv.log), int(ATT_HZ / GNSS_HZ))
    gnss = {k: c[k][ig] for k in ("time_s", "lat_deg", "lon_deg")}
    att = {k: c[k] for k in ("time_s", "roll_deg", "pitch_deg", "yaw_deg")}
    mag = {
        "time_s": c["time_s"][im] + lag_s,
        **{k: c[k][im] for k in ("mag_x_nT", "mag_y_nT", "mag_z_nT")},
        "sample": im.astype(float),
    }
    return gnss, att, mag, im


def f_rmse(log, truth, rows):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal = asvsim.calibrate(log, "affine", reference_ned=B_REF)
    return evaluate(cal.transform(log), {k: np.asarray(v)[rows] for k, v in truth.items() if k != "time_s"})[
        "F_rmse_nT"
    ]


@pytest.mark.parametrize("lag_s", [0.3, -0.25, 0.123])
def test_an_injected_lag_is_recovered_within_a_tenth_of_an_attitude_interval(survey, lag_s):
    _, att, mag, _ = split(survey, lag_s)
    est = estimate_mag_lag(att, mag)
    assert abs(est.lag_s - lag_s) < LAG_TOL_S, est
    # the scan's lowest grid point is the one next to the truth
    assert abs(est.lags_s[np.argmin(est.residuals_nT)] - lag_s) <= DEFAULT_LAG_STEP_S / 2 + 1e-9
    # and the residual at the minimum is far below the one with no lag correction
    assert est.residual_nT < 0.2 * est.residuals_nT[np.argmin(np.abs(est.lags_s))]


def test_imported_with_estimated_lag_calibrates_within_10_percent_of_the_synchronous_log(survey):
    lag_s = 0.3
    gnss, att, mag, im = split(survey, lag_s)
    sync = f_rmse(survey.log.subset(im), survey.truth, im)
    res = import_streams(gnss, att, mag, mag_lag_s=None)
    assert res.lag_estimate is not None and abs(res.mag_lag_s - lag_s) < LAG_TOL_S
    rows = res.log["sample"].astype(int)
    assert len(rows) >= len(im) - 2  # at most the first/last sample fall outside a stream
    imported = f_rmse(res.log, survey.truth, rows)
    assert imported <= 1.10 * sync, (imported, sync)
    # the contract has teeth: ignoring the lag fails it
    ignored = import_streams(gnss, att, mag, mag_lag_s=0.0)
    assert f_rmse(ignored.log, survey.truth, ignored.log["sample"].astype(int)) > 1.5 * sync


def test_a_lag_beyond_the_scan_is_refused_not_guessed(survey):
    _, att, mag, _ = split(survey, 0.6)
    with pytest.raises(CalibrationError, match="edge of the scan"):
        estimate_mag_lag(att, mag, max_lag_s=0.3)


def test_no_rotation_no_lag():
    t = np.arange(0.0, 200.0, 0.01)
    att = {"time_s": t, "roll_deg": 0 * t, "pitch_deg": 0 * t, "yaw_deg": 0 * t + 30.0}
    tm = np.arange(5.0, 195.0, 1.0)
    rng = np.random.default_rng(0)
    mag = {
        "time_s": tm,
        **{k: 30000.0 + rng.normal(0, 5, len(tm)) for k in ("mag_x_nT", "mag_y_nT", "mag_z_nT")},
    }
    with pytest.raises(CalibrationError, match="does not change with the lag"):
        estimate_mag_lag(att, mag)


def test_too_few_samples_and_bad_scan_settings():
    t = np.arange(0.0, 20.0, 0.01)
    att = {"time_s": t, "roll_deg": 0 * t, "pitch_deg": 0 * t, "yaw_deg": 5.0 * t}
    tm = np.arange(3.0, 17.0, 1.0)
    mag = {"time_s": tm, "mag_x_nT": np.cos(tm), "mag_y_nT": np.sin(tm), "mag_z_nT": 0 * tm}
    with pytest.raises(CalibrationError, match="need at least 50"):
        estimate_mag_lag(att, mag)
    with pytest.raises(CalibrationError, match="max_lag_s"):
        estimate_mag_lag(att, mag, max_lag_s=0.0)
    with pytest.raises(CalibrationError, match="lag step"):
        estimate_mag_lag(att, mag, step_s=5.0)


# -- the contract on the simulator's own survey, through the commands ----------------------------------
def track_streams(result, lag_s, rng):
    """Streams from a simulated run: GNSS and attitude from the vessel track (10 Hz, attitude
    resampled to 100 Hz with the FOG's noise), the magnetometer from the survey log."""
    tr = result.track
    t10 = tr["time_s"]
    t100 = np.arange(t10[0], t10[-1], 1.0 / ATT_HZ)
    yaw = np.degrees(np.unwrap(np.radians(tr["yaw_deg"])))
    noise = result.scenario.cfg["sensors"]["attitude"]["noise_deg"]
    att = {"time_s": t100}
    for k, name, col in (
        (0, "roll_deg", tr["roll_deg"]),
        (1, "pitch_deg", tr["pitch_deg"]),
        (2, "yaw_deg", yaw),
    ):
        att[name] = np.interp(t100, t10, col) + rng.normal(0.0, noise[k], len(t100))
    att["yaw_deg"] = np.mod(att["yaw_deg"], 360.0)
    gnss = {"time_s": t10, "lat_deg": tr["lat_deg"], "lon_deg": tr["lon_deg"]}
    lg = result.log
    mag = {"time_s": lg["time_s"] + lag_s, **{k: lg[k] for k in ("mag_x_nT", "mag_y_nT", "mag_z_nT")}}
    return gnss, att, mag


@pytest.mark.slow
def test_contract_on_a_simulated_survey_through_the_commands(tmp_path, capsys):
    import json

    from asvsim.cli import main
    from asvsim.data import write_table

    lag_s = 0.3
    s = asvsim.Scenario.load("scenarios/calib_lawnmower.toml").with_overrides(
        {"scenario.max_duration_s": 600.0, "sensors.magnetometer.rate_Hz": MAG_HZ}
    )
    r = asvsim.simulate(s)
    gnss, att, mag = track_streams(r, lag_s, np.random.default_rng(3))
    files = {}
    for name, cols in (("gnss", gnss), ("attitude", att), ("mag", mag)):
        files[name] = tmp_path / f"{name}.csv"
        write_table(files[name], cols)
    r.log.to_csv(tmp_path / "sync.csv")
    r.truth.to_csv(tmp_path / "truth.csv")
    ref = ",".join(f"{v:.6f}" for v in r.truth.reference_ned_nT)
    assert (
        main(
            [
                "import",
                *(f"--{k}={v}" for k, v in files.items()),
                "--estimate-lag",
                "--out",
                str(tmp_path / "log.csv"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "calibrate",
                str(tmp_path / "sync.csv"),
                "--method",
                "affine",
                "--reference-ned",
                ref,
                "--truth",
                str(tmp_path / "truth.csv"),
                "--out",
                str(tmp_path / "cal_sync"),
            ]
        )
        == 0
    )
    # every sample kept, at times within calibrate's 1 ms row match of the truth's: the
    # simulated run's own truth.csv evaluates the imported log as it does the synchronous one
    imported = asvsim.SurveyLog.read_csv(tmp_path / "log.csv")
    assert len(imported) == len(r.log)
    assert np.max(np.abs(imported["time_s"] - r.truth["time_s"])) < LAG_TOL_S
    assert (
        main(
            [
                "calibrate",
                str(tmp_path / "log.csv"),
                "--method",
                "affine",
                "--reference-ned",
                ref,
                "--truth",
                str(tmp_path / "truth.csv"),
                "--out",
                str(tmp_path / "cal_imp"),
            ]
        )
        == 0
    )
    sync = json.loads((tmp_path / "cal_sync" / "metrics.json").read_text())["F_rmse_nT"]
    got = json.loads((tmp_path / "cal_imp" / "metrics.json").read_text())["F_rmse_nT"]
    assert got <= 1.10 * sync, (got, sync)
    print(f"F RMSE synchronous {sync:.3f} nT, imported with estimated lag {got:.3f} nT")


def test_a_fast_magnetometer_is_scanned_on_a_subsample_and_refined_on_all(survey):
    """20 Hz for ten minutes is 12 000 samples: the coarse scan fits every second one."""
    from asvsim.calibration.lag import SCAN_MAX_SAMPLES

    c = survey.log.columns
    im = np.arange(0, len(survey.log), 5)
    att = {k: c[k] for k in ("time_s", "roll_deg", "pitch_deg", "yaw_deg")}
    mag = {"time_s": c["time_s"][im] + 0.3, **{k: c[k][im] for k in ("mag_x_nT", "mag_y_nT", "mag_z_nT")}}
    est = estimate_mag_lag(att, mag)
    assert est.n_samples > SCAN_MAX_SAMPLES and abs(est.lag_s - 0.3) < LAG_TOL_S, est.lag_s
