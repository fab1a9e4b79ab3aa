"""The public API at the top level: the README's notebook path runs, and the names compose."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import asvsim

ROOT = Path(__file__).resolve().parents[1]


def readme_snippet() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def run_snippet(code: str) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    shape, units, crs = out.stdout.strip().rsplit(" ", 2)
    assert units == "nT" and crs == "transverse_mercator"
    ny, nx = (int(v) for v in shape.strip("()").split(","))
    assert ny > 10 and nx > 10
    return out.stdout


@pytest.mark.slow
def test_readme_snippet_runs_on_a_shortened_scenario(tmp_path):
    """The README's "Python API" snippet as written, but on the first 600 s of its scenario
    (the whole run is the slow test below), so the default suite runs the notebook path."""
    code = readme_snippet()
    path = "scenarios/calm_lawnmower.toml"
    assert "asvsim.simulate(" in code and "asvsim.calibrate(" in code and "asvsim.grid(" in code
    assert f'"{path}"' in code
    short = asvsim.Scenario.load(ROOT / path).with_overrides({"scenario.max_duration_s": 600.0})
    (tmp_path / "short.toml").write_text(short.to_toml())
    run_snippet(code.replace(path, str(tmp_path / "short.toml")))


def test_top_level_chain_composes_quickly(tmp_path):
    """simulate -> calibrate -> transform -> grid with top-level names only, on a short run and
    the linear gridder (the README snippet with the GP runs in the slow tests above/below)."""
    s = asvsim.Scenario.load(ROOT / "scenarios" / "calm_lawnmower.toml").with_overrides(
        {"scenario.max_duration_s": 600.0}
    )
    r = asvsim.simulate(s)
    cal = asvsim.calibrate(r.log, method="affine", reference_ned=r.truth.reference_ned_nT)
    out = cal.transform(r.log)
    assert isinstance(out, asvsim.CalibratedLog) and len(out) == len(r.log)
    ds = asvsim.grid([out], method="linear")
    assert ds["F_nT"].dims == ("northing_m", "easting_m") and "F_std_nT" in ds
    assert ds["crs"].attrs["grid_mapping_name"] == "transverse_mercator"
    inside = ds["F_nT"].values[ds["mask"].values.astype(bool)]
    assert np.isfinite(inside).mean() > 0.5 and abs(np.nanmedian(inside) - np.median(out.F_nT)) < 200


@pytest.mark.slow
def test_readme_snippet_runs_as_written():
    """The README's "Python API" snippet, run exactly as written from the project root."""
    run_snippet(readme_snippet())


def test_import_asvsim_is_light():
    """``import asvsim`` loads none of the heavy machinery until a name is used."""
    heavy = ("numpy", "numba", "scipy", "xarray", "matplotlib")
    code = f"import sys, asvsim; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_public_names():
    for name in ("Scenario", "simulate", "MissionResult", "SurveyLog", "CalibratedLog", "Truth", "Table",
                 "reference_field", "calibrate", "grid", "read_grid", "plots", "errors"):  # fmt: skip
        assert hasattr(asvsim, name), name
    assert set(asvsim.__all__) >= {
        "Scenario",
        "simulate",
        "SurveyLog",
        "reference_field",
        "calibrate",
        "grid",
    }
    with pytest.raises(AttributeError):
        asvsim.no_such_name  # noqa: B018


def test_simulate_result_is_tables_not_dicts(tmp_path):
    s = asvsim.Scenario.load(ROOT / "scenarios" / "calm_lawnmower.toml").with_overrides(
        {"scenario.max_duration_s": 120.0}
    )
    r = asvsim.simulate(s)
    assert isinstance(r.track, asvsim.Table) and isinstance(r.log, asvsim.SurveyLog)
    assert isinstance(r.truth, asvsim.Truth) and not hasattr(r, "extras")
    assert len(r.log) == len(r.truth) and np.array_equal(r.log["time_s"], r.truth["time_s"])
    assert r.truth.reference_ned_nT.shape == (3,)
    assert r.metrics["magnetometer_samples"] == len(r.log)
    # the same run by path and by object, and the written log reads back as the same table
    again = asvsim.simulate(s)
    assert np.array_equal(again.log["mag_x_nT"], r.log["mag_x_nT"])
    written = r.write(tmp_path / "run", figures=False)
    assert (tmp_path / "run" / "log.csv") in written
    back = asvsim.SurveyLog.read_csv(tmp_path / "run" / "log.csv")
    assert list(back) == list(r.log) and np.allclose(back["mag_x_nT"], r.log["mag_x_nT"], rtol=1e-9)
    truth_back = asvsim.Truth.read_csv(tmp_path / "run" / "truth.csv")
    assert np.allclose(truth_back.reference_ned_nT, r.truth.reference_ned_nT)


def test_calibrate_from_a_date_uses_the_model_at_the_log_position():
    s = asvsim.Scenario.load(ROOT / "scenarios" / "calm_lawnmower.toml").with_overrides(
        {"scenario.max_duration_s": 400.0}
    )
    r = asvsim.simulate(s)
    date = s.cfg["world"]["date"]
    cal = asvsim.calibrate(r.log, "affine", date=date, model="WMM2025")
    lat, lon = float(np.mean(r.log["lat_deg"])), float(np.mean(r.log["lon_deg"]))
    alt = -float(np.mean(r.log["depth_m"]))
    want = asvsim.reference_field(lat, lon, alt, date, "WMM2025")
    assert np.allclose(cal.reference_ned_, want, atol=1e-9)
    assert cal.reference_info_["source"] == "WMM2025"
    # the default model is auto, and the record names what it resolved to
    auto = asvsim.calibrate(r.log, "affine", date=date)
    assert auto.reference_info_["model_requested"] == "auto"
    assert auto.reference_info_["source"] == asvsim.field.resolve_model("auto", date)
    with pytest.raises(asvsim.errors.FieldModelError, match="date"):
        asvsim.calibrate(r.log, "affine")
    with pytest.raises(asvsim.errors.CalibrationError, match="unknown calibration method"):
        asvsim.calibrate(r.log, "nope", reference_ned=want)
