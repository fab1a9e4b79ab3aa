"""MagneticWorld: core expansion, superposition with anomaly and diurnal, config, truth grid."""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import CRS

from asvsim.errors import ScenarioError
from asvsim.field import (
    Dipole,
    Diurnal,
    MagneticWorld,
    Prism,
    SourceSet,
    reference_field,
    write_truth_grid,
)
from asvsim.frames import field_elements
from asvsim.geo import LocalFrame, UTMProjection
from asvsim.io import to_jsonable

FRAME = LocalFrame(35.30, 126.80, 0.0)
DATE = dt.date(2026, 5, 1)

CONFIG = {
    "date": "2026-05-01",
    "model": "WMM2025",
    "dipoles": [{"position_m": [100.0, 50.0, 15.0], "moment_Am2": [0.0, 0.0, 5000.0]}],
    "prisms": [
        {
            "north_m": [-50.0, 50.0],
            "east_m": [-20.0, 20.0],
            "down_m": [30.0, 60.0],
            "magnetization_Am": [0.5, 0.0, 1.0],
        }
    ],
    "random_field": {
        "amplitude_nT": 20.0,
        "correlation_length_m": 100.0,
        "depth_m": 25.0,
        "n_modes": 200,
    },
    "diurnal": {"amplitude_nT": 30.0, "pulsation_rms_nT": 1.0},
}


@pytest.fixture(scope="module")
def world():
    return MagneticWorld.from_config(CONFIG, FRAME, np.random.default_rng(42))


def test_core_at_origin_is_the_model():
    w = MagneticWorld(FRAME, DATE)
    np.testing.assert_array_equal(w.core_ned, reference_field(35.30, 126.80, 0.0, DATE))
    np.testing.assert_allclose(w.core_field_ned([[0.0, 0.0, 0.0]])[0], w.core_ned)


@pytest.mark.parametrize("offset", [(10_000.0, 0.0, 0.0), (0.0, -10_000.0, 0.0), (-7071.0, 7071.0, -50.0)])
def test_first_order_core_within_documented_truncation_at_10_km(offset):
    w = MagneticWorld(FRAME, DATE, model="IGRF")
    lat, lon = FRAME.to_geodetic(offset[0], offset[1], offset[2])
    full = reference_field(lat, lon, -offset[2], DATE, model="IGRF")
    approx = w.core_field_ned(np.array([offset]))[0]
    drift = np.abs(full - w.core_ned).max()
    assert drift > 20.0  # the gradient matters over 10 km ...
    assert np.abs(approx - full).max() < 0.7  # ... and its first-order model holds (docs)


@settings(max_examples=25, deadline=None)
@given(
    n=st.floats(-3000, 3000),
    e=st.floats(-3000, 3000),
    d=st.floats(-5.0, 5.0),
    t=st.floats(0.0, 86400.0),
)
def test_world_field_is_core_plus_anomaly_plus_diurnal(world, n, e, d, t):
    p = np.array([[n, e, d]])
    total = world.field_ned(p, [t])
    parts = world.core_field_ned(p) + world.sources.field_ned(p) + world.diurnal.field_ned([t])
    np.testing.assert_allclose(total, parts, rtol=1e-12)
    np.testing.assert_allclose(world.field_ned(p), total - world.diurnal_ned([t]), rtol=1e-12)
    np.testing.assert_allclose(world.anomaly_ned(p), world.sources.field_ned(p))


def test_world_accepts_plain_source_list_and_fixed_core():
    d = Dipole([0, 0, 10], [0, 0, 1e4])
    w = MagneticWorld(FRAME, DATE, sources=[d], core_ned_nT=[30000.0, -4000.0, 40000.0])
    p = np.array([[0.0, 0.0, 0.0], [500.0, 0.0, 0.0]])
    np.testing.assert_allclose(w.field_ned(p), [30000.0, -4000.0, 40000.0] + d.field_ned(p))


def test_config_round_trip_rebuilds_same_world(world):
    blob = json.loads(json.dumps(to_jsonable(world.to_dict())))
    again = MagneticWorld.from_config(blob["config"], FRAME)  # seeds recorded: no rng needed
    pts = np.random.default_rng(0).uniform(-800, 800, (40, 3)) * [1, 1, 0.001]
    t = np.linspace(0, 3000, 40)
    np.testing.assert_allclose(again.field_ned(pts, t), world.field_ned(pts, t), rtol=1e-12)
    assert blob["core_F_nT"] == pytest.approx(np.linalg.norm(world.core_ned))


def test_same_rng_seed_same_world_different_seed_different():
    pts = np.array([[10.0, 20.0, 0.5], [300.0, -200.0, 0.5]])
    a = MagneticWorld.from_config(CONFIG, FRAME, np.random.default_rng(5)).field_ned(pts, [1.0, 2.0])
    b = MagneticWorld.from_config(CONFIG, FRAME, np.random.default_rng(5)).field_ned(pts, [1.0, 2.0])
    c = MagneticWorld.from_config(CONFIG, FRAME, np.random.default_rng(6)).field_ned(pts, [1.0, 2.0])
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.01


def test_random_field_defaults_to_induced_magnetisation(world):
    rf = [s for s in world.sources if s.kind == "random_field"][0]
    np.testing.assert_allclose(
        rf.magnetization_direction_ned, world.core_ned / np.linalg.norm(world.core_ned), atol=1e-12
    )


@pytest.mark.parametrize(
    ("patch", "needle"),
    [
        ({"colour": "red"}, "world.colour: unknown key"),
        ({"date": "2026-02-30"}, "world.date"),
        ({"date": "2019-01-01"}, "world.date"),
        ({"model": "WMM1990"}, "world.model"),
        ({"allow_extrapolation": "yes"}, "world.allow_extrapolation"),
        (
            {"dipoles": [{"position_m": [0, 0, 1], "moment_Am2": [1, 2, "x"]}]},
            r"world.dipoles[0].moment_Am2",
        ),
        ({"dipoles": [{"position_m": [0, 0, 1], "moment": [1, 2, 3]}]}, r"world.dipoles[0].moment"),
        (
            {
                "prisms": [
                    {
                        "north_m": [1, 0],
                        "east_m": [0, 1],
                        "down_m": [0, 1],
                        "magnetization_Am": [0, 0, 1],
                    }
                ]
            },
            "world.prisms[0].north_m",
        ),
        (
            {"random_field": {"amplitude_nT": -1.0, "correlation_length_m": 10.0}},
            "world.random_field.amplitude_nT",
        ),
        ({"diurnal": {"period_s": 0.0}}, "world.diurnal.period_s"),
        ({"diurnal": {"direction_ned": [0, 0, 0]}}, "world.diurnal.direction_ned"),
        ({"core_ned_nT": [1.0, 2.0]}, "world.core_ned_nT"),
    ],
)
def test_config_errors_name_the_key(patch, needle):
    cfg = {**CONFIG, **patch}
    with pytest.raises(ScenarioError) as exc:
        MagneticWorld.from_config(cfg, FRAME, np.random.default_rng(0))
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_missing_date_is_an_error():
    with pytest.raises(ScenarioError, match="missing key world.date"):
        MagneticWorld.from_config({"model": "IGRF"}, FRAME)


def test_model_defaults_to_auto_and_truth_records_the_model_used():
    w = MagneticWorld.from_config({"date": "2018-05-25"}, FRAME)
    assert w.model_requested == "auto" and w.model == "WMM2015"
    d = w.to_dict()
    assert d["core_model"] == "WMM2015" and d["core_model_requested"] == "auto"
    assert d["config"]["model"] == "WMM2015"  # the config rebuilds this very world
    np.testing.assert_array_equal(MagneticWorld.from_config(d["config"], FRAME).core_ned, w.core_ned)
    np.testing.assert_allclose(w.core_ned, reference_field(35.30, 126.80, 0.0, "2018-05-25", "WMM2015"))
    assert MagneticWorld(FRAME, DATE, model="IGRF").model == "IGRF14"


def test_out_of_validity_advice_names_world_keys():
    with pytest.raises(ScenarioError) as exc:
        MagneticWorld.from_config({"date": "2019-01-01", "model": "WMM2025"}, FRAME)
    msg = str(exc.value)
    assert "world.date" in msg and "WMM2025 (2025.0-2030.0)" in msg
    assert "world.model" in msg and "world.allow_extrapolation = true" in msg and "--" not in msg


def test_toml_native_date_and_extrapolation():
    w = MagneticWorld.from_config({"date": dt.date(2031, 1, 1), "allow_extrapolation": True}, FRAME)
    assert w.year == pytest.approx(2031.0)


# ------------------------------------------------------------------------------ diurnal
def test_diurnal_smooth_part_and_pulsations():
    smooth = Diurnal(
        amplitude_nT=40.0, period_s=86400.0, phase_deg=0.0, direction_ned=[2.0, 0.0, 0.0], seed=1
    )
    np.testing.assert_allclose(
        smooth.field_ned([0.0, 21600.0, 43200.0]), [[40, 0, 0], [0, 0, 0], [-40, 0, 0]], atol=1e-9
    )
    pulse = Diurnal(amplitude_nT=0.0, pulsation_rms_nT=2.0, seed=3)
    t = np.arange(0.0, 50_000.0, 1.0)
    b = pulse.field_ned(t)
    assert np.sqrt(np.mean(np.sum(b**2, axis=1))) == pytest.approx(2.0, rel=0.15)
    np.testing.assert_allclose(
        Diurnal(amplitude_nT=0.0, pulsation_rms_nT=2.0, seed=3).field_ned(t[:10]),
        b[:10],
        rtol=1e-12,
    )
    # a 1 s step changes the pulsations smoothly (periods >= 10 s)
    assert np.abs(np.diff(b, axis=0)).max() < 2.0


def test_base_station_record(world):
    t = np.arange(0.0, 600.0, 1.0)
    rec = world.base_station_record(t)
    assert list(rec) == [
        "time_s",
        "diurnal_n_nT",
        "diurnal_e_nT",
        "diurnal_d_nT",
        "mag_n_nT",
        "mag_e_nT",
        "mag_d_nT",
        "F_nT",
    ]
    b = world.field_ned(np.zeros((t.size, 3)), t)
    np.testing.assert_allclose(
        np.stack([rec["mag_n_nT"], rec["mag_e_nT"], rec["mag_d_nT"]], 1), b, rtol=1e-12
    )
    np.testing.assert_allclose(rec["F_nT"], np.linalg.norm(b, axis=1))
    quiet = MagneticWorld(FRAME, DATE).base_station_record(t)
    assert np.all(quiet["diurnal_n_nT"] == 0.0)


# --------------------------------------------------------------------------- truth grid
def test_truth_grid_netcdf(tmp_path):
    utm = UTMProjection.for_points(FRAME.lat0_deg, FRAME.lon0_deg)
    e0, n0 = utm.forward(FRAME.lat0_deg, FRAME.lon0_deg)
    dip = Dipole([0.0, 0.0, 12.0], [0.0, 0.0, 2e4])
    w = MagneticWorld(
        FRAME,
        DATE,
        sources=SourceSet([dip, Prism((300, 340), (300, 340), (20, 40), (0.0, 0.0, 2.0))]),
    )
    e = e0 + np.arange(-100.0, 101.0, 10.0)
    n = n0 + np.arange(-80.0, 81.0, 10.0)
    ds = w.truth_grid(e, n, utm, depth_m=0.5)
    path = tmp_path / "run" / "truth_grid.nc"
    write_truth_grid(ds, path)
    assert sorted(p.name for p in path.parent.iterdir()) == ["truth_grid.nc"]  # no temp left

    back = xr.open_dataset(path, engine="scipy")
    assert back["F_nT"].dims == ("northing_m", "easting_m")
    assert back["F_nT"].shape == (n.size, e.size)
    for name, unit in (
        ("F_nT", "nT"),
        ("anomaly_nT", "nT"),
        ("D_deg", "degree"),
        ("I_deg", "degree"),
    ):
        assert back[name].attrs["units"] == unit and back[name].attrs["grid_mapping"] == "crs"
    assert back["easting_m"].attrs["standard_name"] == "projection_x_coordinate"
    assert back["northing_m"].attrs["units"] == "m"
    assert CRS.from_cf(back["crs"].attrs) == utm.crs

    # independent check of one grid point: UTM -> geodetic -> local NED -> field
    i, j = 5, 13
    lat, lon = utm.inverse(e[j], n[i])
    north, east = FRAME.to_ned(lat, lon, FRAME.h0_m - 0.5)
    p = np.array([[float(north), float(east), 0.5]])
    b = w.core_field_ned(p) + dip.field_ned(p) + w.sources.sources[1].field_ned(p)
    el = field_elements(b[0])
    assert float(back["F_nT"][i, j]) == pytest.approx(float(el["F"]), abs=1e-6)
    assert float(back["D_deg"][i, j]) == pytest.approx(np.degrees(el["D"]), abs=1e-9)
    assert float(back["I_deg"][i, j]) == pytest.approx(np.degrees(el["I"]), abs=1e-9)
    f_core = np.linalg.norm(w.core_field_ned(p)[0])
    assert float(back["anomaly_nT"][i, j]) == pytest.approx(float(el["F"]) - f_core, abs=1e-6)

    # the anomaly peaks over the dipole (at the origin) and vanishes without sources
    a = back["anomaly_nT"].values
    k = np.unravel_index(np.argmax(a), a.shape)
    assert abs(e[k[1]] - e0) <= 10.0 and abs(n[k[0]] - n0) <= 10.0
    quiet = MagneticWorld(FRAME, DATE).truth_grid(e, n, utm, 0.5)
    np.testing.assert_allclose(quiet["anomaly_nT"].values, 0.0, atol=1e-8)
