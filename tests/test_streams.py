"""Stream import (asvsim.data.streams, asvsim import): resampling, gaps, the lag's sign, validation.

Known answers come from scipy's own rotations (``Rotation``, ``Slerp``), pyproj's geodesics and
motions whose value at any time is known in closed form.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from asvsim.cli import main
from asvsim.data import SurveyLog, read_table, write_table
from asvsim.data.streams import (
    DEFAULT_MAX_GAP_S,
    check_stream,
    gap_mask,
    interpolate_attitude,
    interpolate_positions,
    merge_streams,
)
from asvsim.errors import LogFormatError, StreamError
from asvsim.frames import euler_to_dcm, euler_to_quat, quat_to_dcm, quat_to_euler, slerp
from asvsim.geo import LocalFrame

LAT0, LON0 = 35.3584, 126.8216


def scipy_quat(roll, pitch, yaw):
    """[w, x, y, z] of intrinsic ZYX (yaw, pitch, roll) from scipy."""
    return Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll])).as_quat()[:, [3, 0, 1, 2]]


# -- frames: quaternions and slerp -------------------------------------------------------------------
def test_quaternion_helpers_agree_with_scipy_and_the_dcm():
    rng = np.random.default_rng(0)
    e = rng.uniform(-1, 1, (200, 3)) * [np.pi, np.pi / 2 - 1e-3, np.pi]
    q = euler_to_quat(e[:, 0], e[:, 1], e[:, 2])
    np.testing.assert_allclose(np.abs(np.sum(q * scipy_quat(*e.T), axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(quat_to_dcm(q), euler_to_dcm(e[:, 0], e[:, 1], e[:, 2]), atol=1e-12)
    np.testing.assert_allclose(np.column_stack(quat_to_euler(q)), e, atol=1e-9)
    np.testing.assert_allclose(quat_to_dcm(-q), quat_to_dcm(q), atol=1e-15)  # q and -q: one rotation


def test_slerp_matches_scipy_and_turns_at_a_constant_rate():
    rng = np.random.default_rng(1)
    r0, r1 = Rotation.random(50, random_state=2), Rotation.random(50, random_state=3)
    f = rng.uniform(0, 1, 50)
    q0, q1 = r0.as_quat()[:, [3, 0, 1, 2]], r1.as_quat()[:, [3, 0, 1, 2]]
    got = quat_to_dcm(slerp(q0, -q1, f))  # the sign of q1 must not matter
    want = np.stack(
        [
            Slerp([0, 1], Rotation.concatenate([a, b]))(x).as_matrix()
            for a, b, x in zip(r0, r1, f, strict=True)
        ]
    )
    np.testing.assert_allclose(got, want, atol=1e-12)
    # the angle from q0 grows linearly with f
    total = (r0.inv() * r1).magnitude()
    part = (r0.inv() * Rotation.from_matrix(got)).magnitude()
    np.testing.assert_allclose(part, f * total, atol=1e-9)
    np.testing.assert_allclose(slerp(q0, q0, f), q0, atol=1e-15)  # the degenerate arc


# -- resampling ----------------------------------------------------------------------------------------
def test_attitude_is_interpolated_on_so3_across_the_yaw_wrap():
    # yaw 359 -> 1 deg: half way is north (0 deg), not 180 deg as the mean of the numbers is
    r, p, y = interpolate_attitude([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [359.0, 1.0], [0.5])
    assert abs((y[0] + 180.0) % 360.0 - 180.0) < 1e-9 and abs(r[0]) < 1e-12
    # random attitudes: equal to scipy's Slerp on the same key rotations
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.005, 0.02, 300))
    roll, pitch = rng.normal(0, 10, 300), rng.normal(0, 5, 300)
    yaw = np.cumsum(rng.normal(0, 20, 300)) % 360.0 - 180.0
    tn = rng.uniform(t[0], t[-1], 400)
    out = np.column_stack(interpolate_attitude(t, roll, pitch, yaw, tn))
    key = Rotation.from_euler("ZYX", np.radians(np.column_stack([yaw, pitch, roll])))
    want = Slerp(t, key)(tn).as_euler("ZYX", degrees=True)
    np.testing.assert_allclose(out[:, :2], want[:, [2, 1]], atol=1e-8)
    np.testing.assert_allclose((out[:, 2] - want[:, 0] + 180.0) % 360.0 - 180.0, 0.0, atol=1e-8)
    assert np.all((out[:, 2] >= 0) & (out[:, 2] < 360.0))


def test_positions_are_interpolated_along_the_straight_line_between_fixes():
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    # two fixes 2 km apart to the north-east: the midpoint in time is the geodesic midpoint
    lon1, lat1, _ = geod.fwd(LON0, LAT0, 45.0, 2000.0)
    lat, lon = interpolate_positions([0.0, 10.0], [LAT0, lat1], [LON0, lon1], [5.0, 2.5])
    mid = geod.npts(LON0, LAT0, lon1, lat1, 1)[0]
    _, _, d = geod.inv(lon[0], lat[0], mid[0], mid[1])
    assert d < 0.01  # metres; interpolating the degrees is off by 0.06 m here (6 m over 20 km)
    _, _, d1 = geod.inv(LON0, LAT0, lon[1], lat[1])
    assert abs(d1 - 500.0) < 0.01
    lat2, lon2 = interpolate_positions([0.0, 1.0], [LAT0, LAT0], [359.9, 359.9001], [0.5])
    assert 359.9 < lon2[0] < 360.0  # the 0..360 convention of the input is kept


def test_gap_mask_marks_only_samples_inside_long_intervals():
    t = np.array([0.0, 1.0, 2.0, 5.0, 6.0])
    got = gap_mask(t, [0.5, 1.5, 2.0, 3.0, 4.9, 5.0, 5.5], 2.0)
    assert got.tolist() == [False, False, False, True, True, False, False]


# -- the merge: a known motion split into streams ---------------------------------------------------
def truth(t):
    """Closed-form motion: a turn at 8 deg/s through north, waves, a straight track east."""
    yaw = np.mod(340.0 + 8.0 * t, 360.0)
    roll = 4.0 * np.sin(2 * np.pi * 0.25 * t)
    pitch = 2.0 * np.cos(2 * np.pi * 0.4 * t)
    north, east = 0.1 * t, 0.7 * t
    lat, lon = LocalFrame(LAT0, LON0).to_geodetic(north, east)
    cur = np.column_stack([10.0 + 0.2 * t, 8.0 - 0.1 * t])
    return roll, pitch, yaw, lat, lon, cur


def make_streams(duration_s=60.0, lag_s=0.0, att_hz=100.0, gnss_hz=10.0, mag_hz=1.0):
    ta = np.arange(0.0, duration_s, 1.0 / att_hz)
    tg = np.arange(0.0, duration_s, 1.0 / gnss_hz)
    tm = np.arange(1.0, duration_s - 1.0, 1.0 / mag_hz)  # true sample times
    r, p, y, *_ = truth(ta)
    _, _, _, lat, lon, _ = truth(tg)
    _, _, _, _, _, cur = truth(tg)
    mag = np.column_stack([np.cos(tm), np.sin(tm), tm]) * 1000.0
    return (
        {"time_s": tg, "lat_deg": lat, "lon_deg": lon, "alt_m": 2.0 + 0 * tg, "fix_quality": 1.0 + 0 * tg},
        {"time_s": ta, "roll_deg": r, "pitch_deg": p, "yaw_deg": y},
        {
            "time_s": tm + lag_s,
            "mag_x_nT": mag[:, 0],
            "mag_y_nT": mag[:, 1],
            "mag_z_nT": mag[:, 2],
            "sample": np.arange(len(tm), dtype=float),
        },
        {"time_s": tg, "current_port_A": cur[:, 0], "current_stbd_A": cur[:, 1]},
        tm,
    )


@pytest.mark.parametrize("lag_s", [0.35, -0.4])
def test_the_lag_is_subtracted_from_the_magnetometer_stamps(lag_s):
    """t = t_mag - L: with the right lag every stream matches the truth at the true time; with the
    opposite sign it does not (this would catch a flipped convention)."""
    g, a, m, c, tm = make_streams(lag_s=lag_s)
    res = merge_streams(g, a, m, c, mag_lag_s=lag_s)
    log = res.log
    np.testing.assert_allclose(log["time_s"], tm, atol=1e-12)
    r, p, y, lat, lon, cur = truth(tm)
    np.testing.assert_allclose(log["roll_deg"], r, atol=0.01)  # linear-in-time truth: slerp error only
    np.testing.assert_allclose(log["pitch_deg"], p, atol=0.01)
    assert np.max(np.abs((log["yaw_deg"] - y + 180.0) % 360.0 - 180.0)) < 1e-6  # constant turn: exact
    np.testing.assert_allclose(log["lat_deg"], lat, atol=1e-10)
    np.testing.assert_allclose(log["lon_deg"], lon, atol=1e-10)
    np.testing.assert_allclose(log["current_port_A"], cur[:, 0], atol=1e-9)
    np.testing.assert_allclose(log["sample"], np.arange(len(tm)))  # extra mag columns pass through
    assert res.counts["kept"] == len(tm) and res.mag_lag_s == lag_s
    wrong = merge_streams(g, a, m, c, mag_lag_s=-lag_s).log
    dy = (wrong["yaw_deg"] - truth(wrong["time_s"] + 0 * wrong["time_s"])[2] + 180) % 360 - 180
    assert np.allclose(dy, 0.0, atol=1e-6)  # consistent with its own times...
    assert (
        np.max(np.abs((wrong["yaw_deg"] - y[: len(wrong)] + 180.0) % 360.0 - 180.0)) > 5.0
    )  # ...not the truth


def test_gnss_gaps_and_no_fix_rows_drop_and_count_samples():
    g, a, m, c, tm = make_streams()
    gap = (g["time_s"] > 20.0) & (g["time_s"] < 25.05)  # fixes 20.0 and 25.1 bracket a 5.1 s gap
    nofix = (g["time_s"] > 40.0) & (g["time_s"] < 43.0)
    g2 = {k: v[~gap] for k, v in g.items()}
    g2["fix_quality"][(g2["time_s"] > 40.0) & (g2["time_s"] < 43.0)] = 0.0
    res = merge_streams(g2, a, m, c)
    t = res.log["time_s"]
    assert res.counts["gnss_rows_no_fix"] == int(nofix.sum())
    inside = ((tm > 20.0) & (tm < 25.1)) | ((tm > 40.0) & (tm < 43.0))
    assert res.counts["gap_gnss"] == int(inside.sum()) == 7  # 21..25 and 41, 42
    np.testing.assert_array_equal(t, tm[~inside])
    assert res.counts["kept"] + res.counts["gap_gnss"] == res.counts["mag_samples"]
    loose = merge_streams(g2, a, m, c, max_gap_s={"gnss": 6.0}, min_fix_quality=0)
    assert loose.counts["kept"] == len(tm) and "gap_gnss 7" in res.summary()


def test_samples_outside_a_stream_are_dropped_and_counted():
    g, a, m, c, tm = make_streams()
    c_short = {k: v[g["time_s"] <= 30.0] for k, v in c.items()}
    res = merge_streams(g, a, m, c_short)
    assert res.counts["outside_currents"] == int((tm > 30.0).sum())
    assert res.log["time_s"][-1] <= 30.0


# -- validation ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kind, edit, needle",
    [
        ("mag", lambda s: s.pop("mag_z_nT"), "missing column(s) mag_z_nT"),
        ("attitude", lambda s: s["time_s"].__setitem__(5, s["time_s"][4]), "row 7: 0.04 repeats"),
        ("gnss", lambda s: s["time_s"].__setitem__(3, -1.0), "is before"),
        ("attitude", lambda s: s["pitch_deg"].__setitem__(2, 95.0), "pitch_deg, row 4: 95 is outside"),
        ("gnss", lambda s: s["lat_deg"].__setitem__(0, np.nan), "lat_deg, row 2: NaN"),
        ("currents", lambda s: s["current_stbd_A"].__setitem__(1, np.inf), "row 3: infinite"),
    ],
)
def test_bad_streams_are_refused_naming_the_column_and_row(kind, edit, needle):
    streams = dict(zip(("gnss", "attitude", "mag", "currents"), make_streams()[:4], strict=True))
    s = {k: np.array(v, float) for k, v in streams[kind].items()}
    edit(s)
    streams[kind] = s
    with pytest.raises(StreamError) as exc:
        merge_streams(**streams)
    assert needle in str(exc.value) and f"{kind} stream" in str(exc.value)


def test_no_time_overlap_names_both_streams():
    g, a, m, c, _ = make_streams()
    m = {**m, "time_s": m["time_s"] + 1000.0}
    with pytest.raises(StreamError, match="mag stream: no time overlap with gnss stream"):
        merge_streams(g, a, m, c)


def test_check_stream_refuses_too_short_and_unknown_kinds():
    with pytest.raises(StreamError, match="at least 2"):
        check_stream({"time_s": [0.0], "mag_x_nT": [1.0], "mag_y_nT": [1.0], "mag_z_nT": [1.0]}, "mag")
    with pytest.raises(StreamError, match="unknown stream kind"):
        check_stream({}, "sonar")


# -- read_table's fast path reads what the row loop reads ----------------------------------------------
def test_fast_numeric_reader_equals_the_row_loop(tmp_path, monkeypatch):
    import asvsim.data.table as table

    rng = np.random.default_rng(5)
    v = rng.normal(0, 1, (20_000, 3)) * 10.0 ** rng.integers(-8, 5, (20_000, 3))  # 17 digits each
    path = tmp_path / "m.csv"
    path.write_text(
        "time_s,mag_x_nT,note\r\n" + "".join(f"{i},{x!r},{y!r}\r\n" for i, (x, y, _) in enumerate(v.tolist()))
    )
    ragged = tmp_path / "ragged.csv"
    ragged.write_text("time_s,mag_x_nT\n0,1\n1,2,3\n")
    fast = read_table(path, ("time_s", "mag_x_nT"))
    with pytest.raises(LogFormatError, match="row 3 has 3 fields"):  # refused by the C parser too
        read_table(ragged)
    monkeypatch.setattr(table, "_read_plain_numeric", lambda *args: None)
    slow = read_table(path, ("time_s", "mag_x_nT"))
    assert list(fast) == list(slow) == ["time_s", "mag_x_nT", "note"]
    for k in slow:
        np.testing.assert_array_equal(fast[k], slow[k])  # bit for bit, as Python's float() reads
    np.testing.assert_array_equal(fast["mag_x_nT"], v[:, 0])


# -- the command -------------------------------------------------------------------------------------------
def write_streams(folder, **kw):
    g, a, m, c, tm = make_streams(**kw)
    paths = {}
    for name, cols in (("gnss", g), ("attitude", a), ("mag", m), ("currents", c)):
        paths[name] = folder / f"{name}.csv"
        write_table(paths[name], cols)
    return paths, tm


def test_help_names_the_contract_options(capsys):
    assert main(["import", "--help"]) == 0
    out = capsys.readouterr().out
    for opt in (
        "--gnss",
        "--attitude",
        "--mag",
        "--currents",
        "--estimate-lag",
        "--ardupilot",
        "--mag-lag-s",
    ):
        assert opt in out
    assert "t_mag - L" in out


def test_gap_defaults_in_the_help_are_the_library_defaults():
    import argparse

    from asvsim.commands import import_log

    sub = argparse.ArgumentParser().add_subparsers()
    p = import_log.add_parser(sub)
    helps = {a.dest: a.help for a in p._actions}
    for kind, v in DEFAULT_MAX_GAP_S.items():
        assert f"(default {v:g})" in helps[f"max_{kind}_gap_s"]


def test_import_writes_the_survey_log_that_calibrate_reads(tmp_path, capsys):
    paths, tm = write_streams(tmp_path, lag_s=0.25)
    out = tmp_path / "log.csv"
    argv = ["import", *(f"--{k}={v}" for k, v in paths.items()), "--mag-lag-s", "0.25", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"{len(tm)} of {len(tm)} magnetometer samples kept, magnetometer lag 0.250 s" in text
    log = SurveyLog.read_csv(out)
    np.testing.assert_allclose(log["time_s"], tm, atol=1e-6)  # written to the microsecond
    assert list(log)[:9] == [
        "time_s",
        "lat_deg",
        "lon_deg",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "mag_x_nT",
        "mag_y_nT",
        "mag_z_nT",
    ]
    assert main(argv) == 2  # exists: needs --force
    assert "use --force" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 0


def _bad(tmp_path, paths, edit_kind, text_edit):
    p = paths[edit_kind]
    lines = p.read_text().splitlines()
    p.write_text("\n".join(text_edit(lines)) + "\n")
    return p


@pytest.mark.parametrize(
    "kind, text_edit, needle",
    [
        ("mag", lambda ls: [ls[0]] + ls[1:][::-1], "does not follow"),
        ("attitude", lambda ls: ls[:3] + [ls[2]] + ls[3:], "does not follow"),
        ("gnss", lambda ls: [ls[0].replace("lon_deg", "longitude")] + ls[1:], "missing column(s) lon_deg"),
        (
            "mag",
            lambda ls: (
                [ls[0]]
                + [",".join([str(float(r.split(",")[0]) + 5000.0), *r.split(",")[1:]]) for r in ls[1:]]
            ),
            "no time overlap",
        ),
        ("currents", lambda ls: ls[:4] + [ls[4].replace(ls[4].split(",")[1], "nan", 1)] + ls[5:], "NaN"),
    ],
)
def test_bad_stream_exits_2_with_one_line_naming_the_file_and_writes_nothing(
    tmp_path, capsys, kind, text_edit, needle
):
    paths, _ = write_streams(tmp_path, duration_s=20.0)
    bad = _bad(tmp_path, paths, kind, text_edit)
    out = tmp_path / "o" / "log.csv"
    before = sorted(tmp_path.rglob("*"))
    code = main(["import", *(f"--{k}={v}" for k, v in paths.items()), "--estimate-lag", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("asvsim import: error: ") and str(bad) in err[0] and needle in err[0], err
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--ardupilot", "x.bin"], "either --ardupilot or the stream CSVs"),
        (["--mag-lag-s", "abc"], "--mag-lag-s 'abc' is not a number"),
        (["--max-gnss-gap-s", "0"], "--max-gnss-gap-s must be > 0"),
        (["--mag-fields", "a,b,c"], "applies to --ardupilot logs only"),
        (["--max-lag-s", "-1"], "--max-lag-s -1 is outside"),
    ],
)
def test_bad_options_exit_2_before_any_work(tmp_path, capsys, extra, needle):
    paths, _ = write_streams(tmp_path, duration_s=10.0)
    out = tmp_path / "log.csv"
    code = main(["import", *(f"--{k}={v}" for k, v in paths.items()), *extra, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_out_that_is_a_folder_or_an_input_is_refused(tmp_path, capsys):
    paths, _ = write_streams(tmp_path, duration_s=10.0)
    base = ["import", *(f"--{k}={v}" for k, v in paths.items())]
    assert main([*base, "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main([*base, "--out", str(paths["mag"]), "--force"]) == 2
    assert "is the input" in capsys.readouterr().err


def test_sensor_offset_puts_the_position_at_the_magnetometer():
    """p_sensor = p_antenna + R_nb r: the shift between the runs with and without the lever arm is
    the arm rotated by scipy's rotation of the true attitude (turning through every heading)."""
    g, a, m, c, tm = make_streams()
    arm = np.array([2.0, -0.5, 0.3])  # forward, starboard, down, m
    plain = merge_streams(g, a, m, c).log
    moved = merge_streams(g, a, m, c, sensor_offset_m=arm).log
    frame = LocalFrame(LAT0, LON0)
    n0, e0 = frame.to_ned(plain["lat_deg"], plain["lon_deg"])
    n1, e1 = frame.to_ned(moved["lat_deg"], moved["lon_deg"])
    r, p, y, *_ = truth(tm)
    want = Rotation.from_euler("ZYX", np.column_stack([y, p, r]), degrees=True).apply(arm)
    np.testing.assert_allclose(np.column_stack([n1 - n0, e1 - e0]), want[:, :2], atol=2e-3)
    with pytest.raises(StreamError, match="three finite numbers"):
        merge_streams(g, a, m, c, sensor_offset_m=[1.0, 2.0])


def test_sensor_offset_option(tmp_path, capsys):
    paths, tm = write_streams(tmp_path, duration_s=10.0)
    out = tmp_path / "log.csv"
    base = ["import", *(f"--{k}={v}" for k, v in paths.items()), "--out", str(out)]
    assert main([*base, "--sensor-offset-m", "1,2"]) == 2
    assert "expected three numbers" in capsys.readouterr().err and not out.exists()
    assert main([*base, "--sensor-offset-m", "0,0,0"]) == 0


def test_streams_stamped_in_unix_time_keep_their_sub_second_times(tmp_path, capsys):
    """Loggers often stamp in Unix seconds (1.7e9): the log keeps microseconds, not %.10g's seconds."""
    g, a, m, c, tm = make_streams(duration_s=20.0, mag_hz=10.0)
    t0 = 1_747_710_000.0
    paths = {}
    for name, cols in (("gnss", g), ("attitude", a), ("mag", m)):
        paths[name] = tmp_path / f"{name}.csv"
        write_table(paths[name], {**cols, "time_s": cols["time_s"] + t0}, fmt="%.17g")
    out = tmp_path / "log.csv"
    assert main(["import", *(f"--{k}={v}" for k, v in paths.items()), "--out", str(out)]) == 0
    log = SurveyLog.read_csv(out)  # strictly increasing, or this would refuse it
    np.testing.assert_allclose(log["time_s"] - t0, tm, atol=1e-6)


def test_unwritable_out_is_refused_before_reading(tmp_path, capsys, monkeypatch):
    """As root a read-only folder is writable, so the permission test stands in os.access."""
    import asvsim.io

    paths, _ = write_streams(tmp_path, duration_s=10.0)
    monkeypatch.setattr(asvsim.io.os, "access", lambda *a, **k: False)
    out = tmp_path / "new" / "log.csv"
    assert main(["import", *(f"--{k}={v}" for k, v in paths.items()), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "permission denied" in err[0] and not out.parent.exists()


def test_import_segments_the_log_into_lines(tmp_path, capsys):
    """The imported log carries the processing chain's line columns: the closed-form track is
    one straight line (course constant), so every sample is on line 0 and none is a tie."""
    paths, _ = write_streams(tmp_path, duration_s=60.0)
    out = tmp_path / "log.csv"
    assert main(["import", *(f"--{k}={v}" for k, v in paths.items()), "--out", str(out)]) == 0
    assert "(1 straight lines, 0 of them ties)" in capsys.readouterr().out
    log = SurveyLog.read_csv(out)
    assert set(np.unique(log["line_id"])) == {0} and not np.any(log["is_tie"])
