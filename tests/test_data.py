"""The data layer: tables, survey logs, calibrated logs and truth, in memory and on disk."""

from __future__ import annotations

import json

import numpy as np
import pytest
from synthetic_survey import B_REF, make_survey, typical_distortion

from asvsim.calibration import METHODS
from asvsim.data import CALIBRATED_COLUMNS, LOG_REQUIRED, CalibratedLog, SurveyLog, Table, Truth
from asvsim.errors import LogFormatError


def test_table_round_trip_keeps_order_dtypes_and_bytes(tmp_path):
    t = Table({"time_s": [0.0, 0.5, 1.0], "waypoint_index": np.array([0, 1, 1]), "x_m": [1.5, np.nan, 3.0]})
    p = t.to_csv(tmp_path / "t.csv")
    text = p.read_text()
    assert text.splitlines()[0] == "time_s,waypoint_index,x_m"
    assert text.splitlines()[2] == "0.5,1,nan"  # integers stay integers
    back = Table.read_csv(p)
    assert list(back) == list(t) and len(back) == 3
    assert np.array_equal(back["x_m"], t["x_m"], equal_nan=True)
    back.to_csv(tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_bytes() == p.read_bytes()


def test_table_views_and_errors():
    t = Table({"a": [1.0, 2.0, 3.0], "b": [4.0, 5.0, 6.0]}, source="mem")
    assert "a" in t and "z" not in t and t.get("z") is None
    sub = t.subset(np.array([True, False, True]))
    assert type(sub) is Table and np.array_equal(sub["b"], [4.0, 6.0])
    assert list(t.with_columns({"c": [7, 8, 9]})) == ["a", "b", "c"]
    assert list(t.drop("a")) == ["b"]
    both = Table.concatenate([t, t.drop("b")])
    assert list(both) == ["a"] and len(both) == 6
    with pytest.raises(KeyError, match="no column 'z'"):
        t["z"]
    with pytest.raises(LogFormatError, match="different lengths"):
        Table({"a": [1.0], "b": [1.0, 2.0]})


def test_survey_log_requires_the_documented_columns_and_finite_values():
    rng = np.random.default_rng(1)
    sv = make_survey(rng, n=200)
    cols = dict(sv.log.columns)
    missing = {k: v for k, v in cols.items() if k != "yaw_deg"}
    with pytest.raises(LogFormatError, match="missing column.*yaw_deg"):
        SurveyLog(missing)
    cols["mag_x_nT"] = cols["mag_x_nT"].copy()
    cols["mag_x_nT"][5] = np.nan
    with pytest.raises(LogFormatError, match="mag_x_nT, row 7"):
        SurveyLog(cols)
    assert set(LOG_REQUIRED) <= set(sv.log)
    assert sv.log.R_nb.shape == (200, 3, 3) and sv.log.mag_body_nT.shape == (200, 3)


def test_calibrated_log_is_a_survey_log_with_the_calibrated_columns(tmp_path):
    rng = np.random.default_rng(2)
    sv = make_survey(rng, n=3000, tilt_deg=3.0, distortion=typical_distortion(rng))
    out = METHODS["affine"]().fit(sv.log, B_REF).transform(sv.log)
    assert isinstance(out, CalibratedLog) and isinstance(out, SurveyLog)
    assert list(out)[: len(sv.log.columns)] == list(sv.log.columns)
    assert list(out)[len(sv.log.columns) :] == list(CALIBRATED_COLUMNS)
    assert np.allclose(np.linalg.norm(out.mag_ned_nT, axis=1), out.F_nT)
    assert np.allclose(np.rad2deg(out.D_rad), out["D_deg"])
    # a subset keeps the type, the exact angles and the affine map
    half = out.subset(slice(0, 1500))
    assert isinstance(half, CalibratedLog) and len(half) == 1500
    assert np.array_equal(half.D_rad, out.D_rad[:1500]) and np.array_equal(half.W, out.W)
    # written and read back: the same columns, and a CalibratedLog again
    out.to_csv(tmp_path / "calibrated.csv")
    back = CalibratedLog.read_csv(tmp_path / "calibrated.csv")
    assert list(back) == list(out) and np.allclose(back.F_nT, out.F_nT, rtol=1e-9)
    assert np.allclose(back.F_ref_nT, np.linalg.norm(B_REF))


def test_truth_reads_its_parameters_beside_it(tmp_path):
    cols = {c: np.arange(4.0) + k for k, c in enumerate(("time_s", "mag_n_nT", "mag_e_nT", "mag_d_nT",
                                                         "F_nT", "D_deg", "I_deg"))}  # fmt: skip
    Truth(cols).to_csv(tmp_path / "truth.csv")
    (tmp_path / "truth.json").write_text(json.dumps({"reference_ned_nT": [1.0, 2.0, 3.0], "seed": 4}))
    t = Truth.read_csv(tmp_path / "truth.csv")
    assert np.array_equal(t.reference_ned_nT, [1.0, 2.0, 3.0]) and t.params["seed"] == 4
    assert t.field_ned_nT.shape == (4, 3) and isinstance(t.subset([0, 1]), Truth)
    (tmp_path / "truth.json").write_text("[1, 2]")
    with pytest.raises(LogFormatError, match="not a JSON object"):
        Truth.read_csv(tmp_path / "truth.csv")
