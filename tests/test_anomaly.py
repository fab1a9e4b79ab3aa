"""The anomaly (issue #15 item 3): F minus the core model at each sample's position and time.

Known answers: the model evaluated point by point (the interpolation must agree with it), an
anomaly injected on top of the model's F and recovered, and a simulated world's own anomaly
(core expansion + sources) recovered from its static field.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from asvsim.data import CalibratedLog, SurveyLog
from asvsim.errors import FieldModelError
from asvsim.field import MagneticWorld, reference_field
from asvsim.geo import LocalFrame
from asvsim.processing.anomaly import add_anomaly, core_field_at, survey_epoch

LAT0, LON0 = 35.358389, 126.821583
DATE = dt.date(2018, 5, 25)


def test_interpolated_core_matches_the_model_point_by_point():
    rng = np.random.default_rng(0)
    lat = LAT0 + rng.uniform(-0.1, 0.1, 40)  # a 22 km x 18 km box
    lon = LON0 + rng.uniform(-0.1, 0.1, 40)
    alt = rng.uniform(-5.0, 5.0, 40)
    fast = core_field_at(lat, lon, alt, DATE)
    exact = reference_field(lat, lon, alt, DATE)
    assert np.max(np.abs(fast - exact)) < 0.01
    # one point (a degenerate box) works too
    one = core_field_at([LAT0], [LON0], 0.0, DATE)
    assert np.allclose(one[0], reference_field(LAT0, LON0, 0.0, DATE), atol=1e-6)


def _log(lat, lon, F, extra=None) -> CalibratedLog:
    n = len(lat)
    b = np.column_stack([np.zeros(n), np.zeros(n), F])  # only F matters here
    cols = {"time_s": np.arange(n) * 0.1, "lat_deg": lat, "lon_deg": lon, "roll_deg": np.zeros(n),
            "pitch_deg": np.zeros(n), "yaw_deg": np.zeros(n), "mag_x_nT": b[:, 0], "mag_y_nT": b[:, 1],
            "mag_z_nT": b[:, 2], "mag_cal_x_nT": b[:, 0], "mag_cal_y_nT": b[:, 1], "mag_cal_z_nT": b[:, 2],
            "mag_n_nT": b[:, 0], "mag_e_nT": b[:, 1], "mag_d_nT": b[:, 2], "F_nT": F,
            "D_deg": np.zeros(n), "I_deg": np.full(n, 90.0)}  # fmt: skip
    cols |= extra or {}
    return CalibratedLog(cols)


def test_injected_anomaly_is_recovered_with_its_sign():
    rng = np.random.default_rng(1)
    n = 200
    lat = LAT0 + np.linspace(0.0, 0.02, n)
    lon = LON0 + rng.uniform(0.0, 0.01, n)
    truth = 40.0 * np.sin(np.linspace(0.0, 6.0, n))
    F = np.linalg.norm(reference_field(lat, lon, 0.0, DATE), axis=1) + truth
    out, info = add_anomaly(_log(lat, lon, F), date=DATE)
    assert np.max(np.abs(out["anomaly_nT"] - truth)) < 0.01
    assert np.allclose(out["anomaly_nT"], out["F_nT"] - out["F_ref_nT"])
    assert info["core_model"] == "WMM2015" and info["epoch_source"] == "date"
    # with a model that differs, the anomaly changes by the models' difference (not silently auto)
    igrf, _ = add_anomaly(_log(lat, lon, F), date=DATE, model="IGRF14")
    F_igrf = np.linalg.norm(reference_field(lat, lon, 0.0, DATE, "IGRF14"), axis=1)
    assert np.allclose(igrf["anomaly_nT"], F - F_igrf, atol=0.01)


def test_epoch_comes_from_the_absolute_time_first():
    lat, lon = np.full(10, LAT0), np.full(10, LON0)
    log = _log(lat, lon, np.full(10, 50000.0))
    e, where = survey_epoch(log, "2010-01-01", "2018-05-25T02:00:00")
    assert where == "survey mean UTC" and e == dt.datetime(2018, 5, 25, 2, 0, 0, 450000)
    assert survey_epoch(log, "2018-05-25") == ("2018-05-25", "date")
    out, info = add_anomaly(log, start_utc="2018-05-25T02:00:00")
    assert info["epoch_source"] == "survey mean UTC" and info["core_model"] == "WMM2015"
    # without any epoch the constant reference is the core; without it either: one-line error
    ref = np.array([30000.0, 0.0, 40000.0])
    out, info = add_anomaly(log, reference_ned=ref)
    assert info["core_model"] == "reference_ned" and np.allclose(out["anomaly_nT"], 0.0)
    with pytest.raises(FieldModelError, match="--date"):
        add_anomaly(log)


def test_a_simulated_worlds_anomaly_is_recovered():
    frame = LocalFrame(LAT0, LON0)
    cfg = {"date": "2018-05-25", "model": "auto",
           "dipoles": [{"position_m": [60.0, 40.0, 10.0], "moment_Am2": [0.0, 0.0, 800.0]}]}  # fmt: skip
    world = MagneticWorld.from_config(cfg, frame, np.random.default_rng(0))
    north, east = np.meshgrid(np.linspace(-50, 250, 30), np.linspace(-50, 250, 30))
    p = np.column_stack([north.ravel(), east.ravel(), np.full(north.size, 0.5)])
    F = np.linalg.norm(world.field_ned(p), axis=1)
    truth = F - np.linalg.norm(world.core_field_ned(p), axis=1)
    lat, lon = frame.to_geodetic(p[:, 0], p[:, 1])
    log = _log(lat, lon, F, {"depth_m": p[:, 2]})
    out, _ = add_anomaly(log, date="2018-05-25")
    assert np.ptp(truth) > 50.0  # the dipole shows
    # the world's core is a first-order expansion (0.005 nT at 2 km, docs/field.md)
    assert np.max(np.abs(out["anomaly_nT"] - truth)) < 0.05


def test_a_raw_log_has_no_anomaly():
    sv = SurveyLog({k: np.zeros(3) + (np.arange(3) if k == "time_s" else 0) for k in
                    ("time_s", "lat_deg", "lon_deg", "roll_deg", "pitch_deg", "yaw_deg", "mag_x_nT",
                     "mag_y_nT", "mag_z_nT")})  # fmt: skip
    with pytest.raises(FieldModelError, match="no F_nT"):
        add_anomaly(sv, date=DATE)


def test_report_shows_the_correction_table_and_anomaly_maps(tmp_path):
    import json

    import xarray as xr

    from asvsim.mapping.figures import anomaly_map
    from asvsim.report import collect, markdown

    run = tmp_path / "run"
    (run / "calibration" / "affine").mkdir(parents=True)
    (run / "metrics.json").write_text("{}")
    cal = {"diurnal": {"mode": "vector", "format": "IAGA-2002", "level_F_nT": 50012.34,
                       "level_source": "mean over the survey window", "variation_range_nT": [-3.0, 4.0],
                       "variation_rms_nT": 1.5},
           "anomaly": {"core_model": "WMM2015", "anomaly_mean_nT": 0.5,
                       "anomaly_range_nT": [-20.0, 30.0]}}  # fmt: skip
    (run / "calibration" / "affine" / "calibration.json").write_text(json.dumps(cal))
    fig = tmp_path / "anomaly_m.png"
    fig.write_bytes(b"png")
    mp = tmp_path / "m"
    mp.mkdir()
    (mp / "map_metrics.json").write_text("{}")
    md, figs = markdown(collect([run]), [mp], anomaly_figures={"m": fig})
    assert "## Diurnal correction and anomaly" in md
    assert "| run | affine | vector (IAGA-2002) | 50012.3 | mean over the survey window |" in md
    assert fig in figs and "F minus the core model" in md
    # the figure: a zero-centred diverging scale over the mapped cells only
    e, n = np.arange(0.0, 50.0, 5.0), np.arange(0.0, 40.0, 5.0)
    a = np.outer(np.linspace(-1, 1, n.size), np.ones(e.size)) * 25.0
    mask = np.ones_like(a, dtype=np.int8)
    mask[0, 0] = 0
    a[0, 0] = 1000.0  # outside the mask: not shown, not in the colour range
    dims = ("northing_m", "easting_m")
    ds = xr.Dataset({"anomaly_nT": (dims, a), "mask": (dims, mask)}, coords={"northing_m": n, "easting_m": e})
    ax = anomaly_map(ds)
    lo, hi = ax.images[0].get_clim()
    assert lo == -hi and 20.0 < hi <= 25.0
