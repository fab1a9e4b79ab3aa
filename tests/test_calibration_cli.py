"""``asvsim calibrate`` end to end on CSVs written by the test (not by asvsim)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from synthetic_survey import B_REF, make_survey, typical_distortion

from asvsim.calibration import CALIBRATED_COLUMNS
from asvsim.cli import main
from asvsim.data import LOG_REQUIRED, read_table

REF_ARG = ",".join(f"{v:g}" for v in B_REF)


def write_csv(path, columns: dict, order: list[str] | None = None, fmt: str = "{:.6f}") -> None:
    """A plain csv-module writer with its own column order and number format."""
    names = order or list(columns)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names), strict=True):
            w.writerow([fmt.format(v) if np.isfinite(v) else "" for v in row])


@pytest.fixture(scope="module")
def survey_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    rng = np.random.default_rng(5)
    dist = typical_distortion(rng, n_currents=2)
    sv = make_survey(rng, n=3000, tilt_deg=3.0, distortion=dist)
    cols = dict(sv.log.columns)
    cols["water_temp_C"] = np.linspace(18.0, 19.0, len(sv.log))
    order = ["water_temp_C"] + list(reversed(list(sv.log.columns)))
    write_csv(d / "log.csv", cols, order)
    write_csv(d / "truth.csv", sv.truth, fmt="{:.9g}")
    (d / "truth.json").write_text(json.dumps({"magnetometer": dist.truth_params()}))
    return d, order


def test_calibrate_end_to_end(survey_files, capsys):
    d, order = survey_files
    out = d / "out_affine"
    rc = main([
        "calibrate", str(d / "log.csv"), "--method", "affine", "--out", str(out),
        "--reference-ned", REF_ARG, "--truth", str(d / "truth.csv"),
    ])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    table = read_table(out / "calibrated.csv", LOG_REQUIRED)
    assert list(table) == order + list(CALIBRATED_COLUMNS) + ["anomaly_nT"]
    # (the CSV keeps 10 significant digits: 1e-5 nT at 50 000 nT)
    np.testing.assert_allclose(table["anomaly_nT"], table["F_nT"] - table["F_ref_nT"], atol=1e-4)
    assert np.allclose(table["water_temp_C"], np.linspace(18.0, 19.0, 3000), atol=1e-6)
    report = json.loads((out / "calibration.json").read_text())
    assert report["method"] == "affine"
    assert report["reference"]["source"] == "--reference-ned"
    assert np.allclose(report["reference"]["ned_nT"], B_REF)
    assert report["current_columns"] == ["current_port_A", "current_stbd_A"]
    assert report["diagnostics"]["heading_coverage_deg"] == 360.0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["F_rmse_nT"] < 6.0 and metrics["vector_rmse_nT"] < 60.0
    assert "hard_iron_error_nT" in metrics and metrics["matrix_error"] < 0.01
    for name in ("body_scatter.png", "components.png", "ned_scatter.png"):
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_calibrate_with_model_reference(survey_files, capsys):
    pytest.importorskip("asvsim.field")
    d, _ = survey_files
    out = d / "out_model"
    rc = main(["calibrate", str(d / "log.csv"), "--method", "3d", "--out", str(out),
               "--date", "2024-05-01", "--model", "WMM2020"])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    ref = json.loads((out / "calibration.json").read_text())["reference"]
    assert ref["source"] == "WMM2020" and ref["date"] == "2024-05-01"
    assert ref["model_requested"] == "WMM2020"
    assert 45000.0 < ref["F_nT"] < 55000.0  # the lake site in Korea


def test_calibrate_auto_records_the_model_it_resolved_to(survey_files, capsys):
    from asvsim.field import reference_field

    d, _ = survey_files
    out = d / "out_auto"
    # no --model: auto, which on the seed paper's survey date is the original WMM2015
    rc = main(["calibrate", str(d / "log.csv"), "--method", "3d", "--out", str(out), "--date", "2018-05-25"])
    assert rc == 0, capsys.readouterr().err
    ref = json.loads((out / "calibration.json").read_text())["reference"]
    assert ref["source"] == "WMM2015" and ref["model_requested"] == "auto"
    want = reference_field(ref["lat_deg"], ref["lon_deg"], ref["alt_m"], "2018-05-25", "WMM2015")
    np.testing.assert_allclose(ref["ned_nT"], want, atol=1e-6)


def test_field_models_literal_matches_the_field_module():
    from asvsim.commands.calibrate import FIELD_MODELS
    from asvsim.field import MODEL_CHOICES, MODELS

    assert FIELD_MODELS == MODEL_CHOICES == ("auto", *MODELS)


def test_calibration_methods_literal_matches_the_calibration_module():
    from asvsim.calibration import METHODS
    from asvsim.commands.calibrate import CALIBRATION_METHODS

    assert CALIBRATION_METHODS == tuple(METHODS)


def test_out_of_validity_advice_names_only_calibrate_flags(survey_files, capsys):
    d, _ = survey_files
    out = d / "out_old"
    rc = main(["calibrate", str(d / "log.csv"), "--method", "3d", "--out", str(out),
               "--date", "2018-05-25", "--model", "WMM2025"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "WMM2025 (2025.0-2030.0)" in err and "--model auto" in err and "--reference-ned" in err
    assert "extrapolation" not in err  # calibrate has no such flag
    assert not out.exists()


def _bad_inputs(d):
    sv = make_survey(np.random.default_rng(9), n=600, tilt_deg=3.0)
    cols = dict(sv.log.columns)
    no_mag = {k: v for k, v in cols.items() if k != "mag_z_nT"}
    write_csv(d / "missing.csv", no_mag)
    nan = dict(cols)
    nan["pitch_deg"] = nan["pitch_deg"].copy()
    nan["pitch_deg"][7] = np.nan
    write_csv(d / "nan.csv", nan)
    single = make_survey(np.random.default_rng(9), n=600, pattern="single", tilt_deg=3.0)
    write_csv(d / "single.csv", single.log.columns)
    write_csv(d / "good.csv", cols)
    return {
        "missing column": ([str(d / "missing.csv"), "--reference-ned", REF_ARG], "mag_z_nT"),
        "NaN": ([str(d / "nan.csv"), "--reference-ned", REF_ARG], "pitch_deg, row 9"),
        "single heading": ([str(d / "single.csv"), "--reference-ned", REF_ARG], "heading coverage"),
        "no reference": ([str(d / "good.csv")], "--date"),
        "bad reference": ([str(d / "good.csv"), "--reference-ned", "1,2"], "--reference-ned"),
        "bad date": ([str(d / "good.csv"), "--date", "2024-13-01"], "--date"),
        "no file": ([str(d / "nope.csv"), "--reference-ned", REF_ARG], "no such file"),
        "short truth": (
            [str(d / "good.csv"), "--reference-ned", REF_ARG, "--truth", str(d / "nan.csv")],
            "missing column",
        ),  # fmt: skip
    }


def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    for case, (args, needle) in _bad_inputs(tmp_path).items():
        out = tmp_path / f"out_{case.replace(' ', '_')}"
        rc = main(["calibrate", *args, "--method", "affine", "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert rc == 2, case
        assert len(err.splitlines()) == 1 and needle in err, (case, err)
        assert not out.exists(), case
