"""Diurnal correction from a base station (issue #15 item 2): IAGA-2002, absolute time, the
correction itself, the calibrate command and its bad input.

Known answers: an IAGA-2002 text written here by hand from the format's published layout; a
variation injected into a synthetic survey (tests/synthetic_survey.py, an independent forward
model) and recovered; the correction re-implemented from its equations with numpy.
"""

from __future__ import annotations

import datetime as dt
import json
import math

import numpy as np
import pytest
from synthetic_survey import B_REF, make_survey, typical_distortion
from test_bad_input import call, snapshot, write_csv

import asvsim
from asvsim.calibration.evaluate import evaluate
from asvsim.calibration.workflow import apply_calibration
from asvsim.cli import main
from asvsim.data import CalibratedLog, SurveyLog
from asvsim.data.iaga import read_iaga2002, write_iaga2002
from asvsim.data.surveylog import format_utc, parse_utc
from asvsim.errors import BaseStationError, LogFormatError
from asvsim.field import Diurnal
from asvsim.processing.diurnal import BaseStation, correct_diurnal, diurnal_variation, read_base_station

START = "2018-05-25T02:00:00"
T0 = (dt.datetime(2018, 5, 25, 2, tzinfo=dt.UTC) - dt.datetime(1970, 1, 1, tzinfo=dt.UTC)).total_seconds()
#: A 30 nT variation that changes during a 10-minute survey: a 40-minute "bay" plus pulsations.
VARIATION = Diurnal(30.0, period_s=2400.0, phase_deg=-90.0, pulsation_rms_nT=2.0,
                    pulsation_min_period_s=30.0, seed=3)  # fmt: skip


def rec(label: str, value: str) -> str:
    """One IAGA-2002 header record: space, label from column 2, value from column 25, | at 70."""
    return (" " + label.ljust(23) + value).ljust(69) + "|"


HAND_XYZF = "\n".join(
    [
        rec("Format", "IAGA-2002"),
        rec("Source of Data", "Test Institute"),
        rec("Station Name", "Lakeside"),
        rec("IAGA CODE", "LKS"),
        rec("Geodetic Latitude", "35.358"),
        rec("Geodetic Longitude", "126.822"),
        rec("Elevation", "10"),
        rec("Reported", "XYZF"),
        rec("Sensor Orientation", "HDZF"),
        rec("Digital Sampling", "0.1 second"),
        rec("Data Interval Type", "1-second (00:00.5-00:01.5)"),
        rec("Data Type", "variation"),
        " # a comment record: values are variations on a baseline".ljust(69) + "|",
        " # 99999.00 marks a missing value".ljust(69) + "|",
        "DATE       TIME         DOY     LKSX      LKSY      LKSZ      LKSF   |",
        "2018-05-25 02:00:00.000 145     30626.34  -4193.71  39291.36  49993.00",
        "2018-05-25 02:00:01.000 145     30627.34  -4193.21  39290.86  99999.00",
        "2018-05-25 02:00:02.000 145     99999.00  99999.00  99999.00  49994.50",
        "2018-05-25 02:00:03.000 145     30629.00  -4192.00  39290.00  88888.00",
    ]
)


def test_iaga_reader_on_a_hand_written_xyzf_file(tmp_path):
    p = tmp_path / "lks20180525vsec.sec"
    p.write_text(HAND_XYZF + "\n")
    r = read_iaga2002(p)
    assert r.reported == "XYZF" and r.header["IAGA Code"] == "LKS" and r.header["Station Name"] == "Lakeside"
    assert "99999.00 marks a missing value" in r.header["comments"]
    assert np.allclose(r.time_utc_s - T0, [0, 1, 2, 3])
    assert np.allclose(r.ned_nT[0], [30626.34, -4193.71, 39291.36])
    assert np.all(np.isnan(r.ned_nT[2])) and np.isnan(r.F_nT[1]) and np.isnan(r.F_nT[3])
    assert r.F_nT[0] == 49993.00 and r.F_nT[2] == 49994.50


def test_iaga_reader_converts_hdzf_with_d_in_minutes_of_arc(tmp_path):
    H, D_deg, Z = 30912.0, -7.8, 39291.0
    lines = HAND_XYZF.splitlines()
    lines[7] = rec("Reported", "HDZF")
    lines[14] = "DATE       TIME         DOY     LKSH      LKSD      LKSZ      LKSF   |"
    lines[15:] = [f"2018-05-25 02:00:00.000 145   {H:10.2f}{D_deg * 60:10.2f}{Z:10.2f}{50000.0:10.2f}"]
    p = tmp_path / "hdzf.sec"
    p.write_text("\r\n".join(lines) + "\r\n")  # CRLF records
    r = read_iaga2002(p)
    x, y = H * math.cos(math.radians(D_deg)), H * math.sin(math.radians(D_deg))
    assert np.allclose(r.ned_nT[0], [x, y, Z], atol=0.01)
    assert y < 0  # D west of north: Y negative


def test_iaga_writer_round_trip_and_layout(tmp_path):
    t = T0 + np.arange(5.0)
    b = B_REF + np.arange(15.0).reshape(5, 3) * 0.37
    b[2, 1] = np.nan
    p = write_iaga2002(tmp_path / "a.sec", t, b, code="abc", lat_deg=35.36, lon_deg=126.82)
    lines = p.read_text().splitlines()
    assert all(len(s) == 70 and s.endswith("|") for s in lines[:13])
    assert lines[12].startswith("DATE       TIME         DOY     ABCX      ABCY")
    assert lines[13].startswith("2018-05-25 02:00:00.000 145") and len(lines[13]) == 70
    r = read_iaga2002(p)
    assert np.allclose(r.time_utc_s, t)
    ok = np.isfinite(b)
    assert np.allclose(r.ned_nT[ok], b[ok], atol=0.005) and np.isnan(r.ned_nT[2, 1])


def test_utc_parsing_and_formatting():
    assert parse_utc(START) == T0 == parse_utc(START + "Z") == parse_utc("2018-05-25T11:00:00+09:00")
    assert parse_utc("2018-05-25T02:00:00.250Z") == T0 + 0.25
    assert format_utc(T0 + 0.25)[0] == "2018-05-25T02:00:00.250Z"
    for bad in ("yesterday", "2018-13-01T00:00:00", "", "25/05/2018"):
        with pytest.raises(LogFormatError, match="not an ISO 8601"):
            parse_utc(bad, "--start-utc")


def test_survey_log_time_utc_round_trip_and_start(tmp_path):
    sv = make_survey(np.random.default_rng(0), n=50)
    log = sv.log.with_columns({"time_utc": T0 + sv.log.time_s})
    p = log.to_csv(tmp_path / "log.csv")
    header, first = p.read_text().splitlines()[:2]
    assert "time_utc" in header.split(",") and "2018-05-25T02:00:00.000Z" in first
    back = SurveyLog.read_csv(p)
    assert np.allclose(back["time_utc"], T0 + sv.log.time_s, atol=1e-6)
    assert np.allclose(sv.log.utc_s(START), T0 + sv.log.time_s)
    assert sv.log.utc_s() is None
    with pytest.raises(LogFormatError, match="time_utc column"):
        back.utc_s(START)


# -- the correction --------------------------------------------------------------------------------
def calibrated(sv, dB: np.ndarray) -> CalibratedLog:
    """A perfectly calibrated log of ``sv`` whose field carries the variation ``dB`` (n, 3)."""
    B = sv.B_true + dB
    body = np.einsum("nji,nj->ni", sv.R_true, B)
    cols = dict(sv.log.columns)
    cols |= dict(zip(("mag_cal_x_nT", "mag_cal_y_nT", "mag_cal_z_nT"), body.T, strict=True))
    cols |= dict(zip(("mag_n_nT", "mag_e_nT", "mag_d_nT"), B.T, strict=True))
    F = np.linalg.norm(B, axis=1)
    cols |= {"F_nT": F, "D_deg": np.degrees(np.arctan2(B[:, 1], B[:, 0])),
             "I_deg": np.degrees(np.arctan2(B[:, 2], np.hypot(B[:, 0], B[:, 1])))}  # fmt: skip
    return CalibratedLog(cols)


def base_record(t_survey: np.ndarray, static=B_REF, utc: bool = True, rate_s: float = 1.0) -> BaseStation:
    """A 1 Hz base station seeing ``static + VARIATION`` over the survey plus a minute each side."""
    tb = np.arange(t_survey[0] - 60.0, t_survey[-1] + 60.0, rate_s)
    b = static + VARIATION.field_ned(tb)
    return BaseStation(tb + (T0 if utc else 0.0), np.linalg.norm(b, axis=1), b, utc, "test base")


@pytest.fixture(scope="module")
def survey():
    return make_survey(np.random.default_rng(1), n=6000, tilt_noise_deg=0.0, heading_noise_deg=0.0)


def test_vector_correction_recovers_the_static_field_with_a_quiet_level(survey):
    t = survey.log.time_s
    log = calibrated(survey, VARIATION.field_ned(t))
    out = correct_diurnal(log, base_record(t), start_utc=START, level_nT=B_REF)
    # interpolating a 1 Hz record of >=30 s pulsations: error ~ (2 pi / 30)^2 / 8 * 2 nT ~ 0.01 nT
    assert np.max(np.abs(out.mag_ned_nT - survey.B_true)) < 0.05
    assert np.max(np.abs(out.F_nT - np.linalg.norm(survey.B_true, axis=1))) < 0.05
    body = np.einsum("nji,nj->ni", survey.R_true, survey.B_true)
    assert np.max(np.abs(out.mag_cal_nT - body)) < 0.05  # body columns follow the NED ones
    # diurnal_nT is what left F; its scale is the variation along the field (~ dB . F-hat)
    assert np.allclose(out["diurnal_nT"], log.F_nT - out.F_nT)
    proj = VARIATION.field_ned(t) @ (B_REF / np.linalg.norm(B_REF))
    assert np.max(np.abs(out["diurnal_nT"] - proj)) < 0.1


def test_mean_level_leaves_the_window_mean_of_the_variation(survey):
    t = survey.log.time_s
    dB = VARIATION.field_ned(t)
    out = correct_diurnal(calibrated(survey, dB), base_record(t), start_utc=START)
    resid = out.mag_ned_nT - survey.B_true
    assert np.max(np.abs(resid - dB.mean(axis=0))) < 0.05  # the survey is uniformly sampled
    assert np.std(out.F_nT - np.linalg.norm(survey.B_true, axis=1)) < 0.05
    # the variation really changed during the survey: without the correction F is off by tens of nT
    assert np.ptp(dB @ B_REF / np.linalg.norm(B_REF)) > 15.0


def test_scalar_correction_removes_exactly_dF_and_keeps_the_direction(survey):
    t = survey.log.time_s
    log = calibrated(survey, VARIATION.field_ned(t))
    base = base_record(t)
    scalar = BaseStation(base.time_s, base.F_nT, None, True, "F-only base")
    out = correct_diurnal(log, scalar, start_utc=START, level_nT=50000.0)
    # independent: dF = F_base(t) - L at the survey times
    dF = np.interp(T0 + t, base.time_s, base.F_nT) - 50000.0
    assert np.allclose(out.F_nT, log.F_nT - dF, atol=1e-6)
    assert np.allclose(out["diurnal_nT"], dF)
    assert np.allclose(out["D_deg"], log["D_deg"]) and np.allclose(out["I_deg"], log["I_deg"])
    assert np.allclose(np.linalg.norm(out.mag_ned_nT, axis=1), out.F_nT)


def test_survey_clock_base_and_clock_mismatch(survey):
    t = survey.log.time_s
    log = calibrated(survey, VARIATION.field_ned(t))
    good = correct_diurnal(log, base_record(t, utc=False), level_nT=B_REF)
    assert np.max(np.abs(good.F_nT - np.linalg.norm(survey.B_true, axis=1))) < 0.05
    # a start 50 s late matches the wrong base samples: the error is that of the variation's change
    late = correct_diurnal(log, base_record(t), start_utc="2018-05-25T01:59:10", level_nT=B_REF)
    assert np.max(np.abs(late.F_nT - np.linalg.norm(survey.B_true, axis=1))) > 1.0


def test_raw_log_correction_is_first_order_in_the_distortion():
    rng = np.random.default_rng(2)
    dist = typical_distortion(rng)
    sv = make_survey(np.random.default_rng(3), n=3000, distortion=dist, noise_nT=0.0,
                     tilt_noise_deg=0.0, heading_noise_deg=0.0)  # fmt: skip
    t = sv.log.time_s
    dB = VARIATION.field_ned(t)
    sv_d = make_survey(np.random.default_rng(3), n=3000, distortion=dist, noise_nT=0.0, tilt_noise_deg=0.0,
                       heading_noise_deg=0.0, anomaly=lambda n, e: dB)  # fmt: skip
    out = correct_diurnal(sv_d.log, base_record(t), start_utc=START, level_nT=B_REF)
    err = out.mag_body_nT - sv.log.mag_body_nT  # (A - I) R^T dB: A within a few % of I
    size = np.linalg.norm(dB, axis=1).max()
    assert np.max(np.linalg.norm(err, axis=1)) < 0.15 * size
    assert np.max(np.linalg.norm(sv_d.log.mag_body_nT - sv.log.mag_body_nT, axis=1)) > 0.9 * size


def test_gap_and_coverage_are_refused(survey):
    t = survey.log.time_s
    base = base_record(t)
    short = BaseStation(base.time_s[:200], base.F_nT[:200], base.ned_nT[:200], True, "short.sec")
    with pytest.raises(BaseStationError, match=r"short.sec: the base record \(2018-05-25T01:59:00.000Z to .* "
                       r"does not cover the survey \(2018-05-25T02:00:00.000Z"):  # fmt: skip
        diurnal_variation(survey.log, short, START)
    holed = base.ned_nT.copy()
    holed[300:400] = np.nan
    gap = BaseStation(base.time_s, np.where(np.isnan(holed[:, 0]), np.nan, base.F_nT), holed, True, "gap")
    with pytest.raises(BaseStationError, match="gap of 101 s"):
        diurnal_variation(survey.log, gap, START)
    with pytest.raises(BaseStationError, match="--start-utc"):
        diurnal_variation(survey.log, base)


# -- the 1.2x target on the synthetic survey -------------------------------------------------------
def _f_rmse(sv_log, truth_B, ref, **kw) -> float:
    cal = asvsim.calibrate(sv_log, "affine", reference_ned=ref, **kw)
    out, _ = apply_calibration(cal, sv_log)
    return evaluate(out, {"mag_n_nT": truth_B[:, 0], "mag_e_nT": truth_B[:, 1], "mag_d_nT": truth_B[:, 2]})


@pytest.mark.filterwarnings("ignore::asvsim.errors.CalibrationWarning")
def test_corrected_f_rmse_within_1p2x_of_the_survey_without_variation():
    dist = typical_distortion(np.random.default_rng(7))
    kw = dict(n=6000, distortion=dist, tilt_deg=4.0, noise_nT=1.0)
    sv0 = make_survey(np.random.default_rng(8), **kw)
    t = sv0.log.time_s
    dB = VARIATION.field_ned(t)
    sv1 = make_survey(np.random.default_rng(8), anomaly=lambda n, e: dB, **kw)  # same noise draws
    base = base_record(t)
    plain = _f_rmse(sv0.log, sv0.B_true, B_REF)["F_rmse_nT"]
    raw = _f_rmse(sv1.log, sv0.B_true, B_REF)["F_rmse_nT"]
    fixed = _f_rmse(sv1.log, sv0.B_true, B_REF, base_station=base, start_utc=START, base_level_nT=B_REF)
    after = _f_rmse(sv1.log, sv0.B_true, B_REF, base_station=base, start_utc=START, base_level_nT=B_REF,
                    correct_before_fit=False)  # fmt: skip
    assert fixed["F_rmse_nT"] <= 1.2 * plain, (fixed["F_rmse_nT"], plain)
    assert raw > 1.5 * plain  # the variation matters on this survey
    # correcting only after the fit is worse: the fit has absorbed part of the variation (its
    # mean into the scale of F, its heading-correlated part into the matrix), and removing all
    # of it afterwards counts that part twice
    assert after["F_rmse_nT"] > raw and after["F_rmse_offset_removed_nT"] > 1.3 * fixed["F_rmse_nT"]
    # the mean level leaves the window mean of dB . F-hat as an offset, removed with the offset
    mean = _f_rmse(sv1.log, sv0.B_true, B_REF, base_station=base, start_utc=START)
    assert mean["F_rmse_offset_removed_nT"] <= 1.2 * plain


# -- the command -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("diurnal")
    kw = dict(n=3000, tilt_deg=3.0, noise_nT=1.0)
    sv = make_survey(np.random.default_rng(4), **kw)
    t = sv.log.time_s
    dB = VARIATION.field_ned(t)
    sv = make_survey(np.random.default_rng(4), anomaly=lambda n, e: dB, **kw)
    write_csv(d / "log.csv", dict(sv.log.columns))
    base = base_record(t)
    write_iaga2002(d / "base.sec", base.time_s, base.ned_nT, code="LKS")
    write_csv(d / "base.csv", {"time_s": base.time_s - T0, "F_nT": base.F_nT,
                               "mag_n_nT": base.ned_nT[:, 0], "mag_e_nT": base.ned_nT[:, 1],
                               "mag_d_nT": base.ned_nT[:, 2]})  # fmt: skip
    text = (d / "base.sec").read_text().splitlines()
    (d / "empty.sec").write_text("\n".join(text[:13]) + "\n")
    (d / "unsorted.sec").write_text("\n".join(text[:13] + [text[20], text[14]] + text[21:]) + "\n")
    (d / "short.sec").write_text("\n".join(text[:200]) + "\n")
    rows = (d / "base.csv").read_text().splitlines()
    (d / "no_f.csv").write_text("\n".join(",".join(r.split(",")[:1]) for r in rows) + "\n")
    (d / "unsorted.csv").write_text("\n".join([rows[0], rows[5], rows[2]] + rows[6:]) + "\n")
    return d, sv, dB


REF = ",".join(f"{v:g}" for v in B_REF)


def test_calibrate_with_an_iaga_base_station_removes_its_variation(files, tmp_path, capsys):
    d, sv, dB = files
    # the contract's form: an IAGA-2002 XYZF 1-second file, --start-utc, the base's mean level
    argv = ["calibrate", str(d / "log.csv"), "--method", "affine", "--reference-ned", REF,
            "--base-station", str(d / "base.sec"), "--start-utc", START]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    out = CalibratedLog.read_csv(tmp_path / "o" / "calibrated.csv")
    raw = asvsim.calibrate(sv.log, "affine", reference_ned=B_REF).transform(sv.log)  # no correction
    F_true = np.linalg.norm(sv.B_true - dB, axis=1)
    err, err_raw = out.F_nT - F_true, raw.F_nT - F_true
    assert np.std(err) < 0.5 * np.std(err_raw)  # the mean level leaves a constant: compare scatter
    assert np.allclose(out["anomaly_nT"], out.F_nT - out["F_ref_nT"])
    # what the variation does to F: (dB - its survey mean) . F-hat
    proj = (dB - dB.mean(axis=0)) @ (B_REF / np.linalg.norm(B_REF))
    assert np.max(np.abs(out["diurnal_nT"] - proj)) < 0.1
    rep = json.loads((tmp_path / "o" / "calibration.json").read_text())
    assert rep["diurnal"]["format"] == "IAGA-2002" and rep["diurnal"]["mode"] == "vector"
    assert rep["diurnal"]["level_source"] == "mean over the survey window"
    assert asvsim.correct_diurnal is correct_diurnal  # the public name
    assert rep["anomaly"]["core_model"] == "WMM2015" and rep["anomaly"]["epoch_source"] == "survey mean UTC"


def test_calibrate_with_the_asvsim_csv_base_on_the_survey_clock(files, tmp_path):
    d, sv, dB = files
    assert main(["calibrate", str(d / "log.csv"), "--method", "affine", "--reference-ned", REF,
                 "--base-station", str(d / "base.csv"), "--out", str(tmp_path / "o")]) == 0  # fmt: skip
    rep = json.loads((tmp_path / "o" / "calibration.json").read_text())
    assert rep["diurnal"]["clock"] == "survey time_s" and rep["anomaly"]["core_model"] == "reference_ned"
    out = CalibratedLog.read_csv(tmp_path / "o" / "calibrated.csv")
    F_true = np.linalg.norm(sv.B_true - dB, axis=1)
    assert np.std(out.F_nT - F_true) < 1.5


def test_calibrate_help_names_the_options(capsys):
    try:
        main(["calibrate", "--help"])
    except SystemExit:
        pass
    text = capsys.readouterr().out
    assert "--base-station" in text and "--start-utc" in text and "--base-level" in text


BAD = {
    "not covering": (["--base-station", "{d}/short.sec", "--start-utc", START], "does not cover the survey"),
    "no start": (["--base-station", "{d}/base.sec"], "give the survey's absolute time (--start-utc"),
    "bad start": (["--base-station", "{d}/base.sec", "--start-utc", "25.5.2018"], "--start-utc: '25.5.2018'"),
    "no rows": (["--base-station", "{d}/empty.sec", "--start-utc", START], "no data rows"),
    "unsorted iaga": (["--base-station", "{d}/unsorted.sec", "--start-utc", START], "must increase strictly"),
    "unsorted csv": (["--base-station", "{d}/unsorted.csv"], "must increase strictly"),
    "missing columns": (["--base-station", "{d}/no_f.csv"], "missing column(s) F_nT or mag_n_nT"),
    "missing file": (["--base-station", "{d}/nope.sec"], "no such file"),
    "level alone": (["--base-level", "50000"], "--base-level needs --base-station"),
    "bad level": (["--base-station", "{d}/base.csv", "--base-level", "1,2"], "expected F or X,Y,Z"),
    "late start": (
        ["--base-station", "{d}/base.sec", "--start-utc", "2018-05-25T03:00:00"],
        "does not cover",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_base_station_input_exits_2_one_line(case, files, tmp_path, capsys):
    d, _, _ = files
    extra, needle = BAD[case]
    argv = ["calibrate", str(d / "log.csv"), "--method", "affine", "--reference-ned", REF,
            *(a.format(d=d) for a in extra), "--out", str(tmp_path / "o")]  # fmt: skip
    before = snapshot(tmp_path)
    code, err = call(argv, capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("asvsim calibrate: error: ") and needle in lines[0], err
    assert snapshot(tmp_path) == before


def test_read_base_station_dispatches_on_the_format(files):
    d, _, _ = files
    a, b = read_base_station(d / "base.sec"), read_base_station(d / "base.csv")
    assert a.utc and not b.utc and a.info["format"] == "IAGA-2002"
    assert np.allclose(a.time_s - T0, b.time_s) and np.allclose(a.ned_nT, b.ned_nT, atol=0.006)


def test_a_one_second_record_may_end_up_to_one_interval_before_the_survey(survey):
    assert survey.log.time_s[-1] == pytest.approx(599.9)
    for last, ok in ((599.0, True), (598.0, False)):
        tb = np.arange(-60.0, last + 0.5, 1.0)
        b = B_REF + VARIATION.field_ned(tb)
        base = BaseStation(tb + T0, np.linalg.norm(b, axis=1), b, True, "one-second base")
        if ok:
            corr = diurnal_variation(survey.log, base, START, B_REF)
            assert np.isclose(corr.dB_ned_nT[-1], VARIATION.field_ned(last)).all()  # the end value held
        else:
            with pytest.raises(BaseStationError, match="does not cover"):
                diurnal_variation(survey.log, base, START, B_REF)
