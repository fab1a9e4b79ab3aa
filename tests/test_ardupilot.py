"""ArduPilot logs (asvsim.data.ardupilot, asvsim import --ardupilot) on logs written in the test.

A MAVLink telemetry log is written as ground stations write .tlog files (an 8-byte big-endian
microsecond receive stamp before each packet, packets made by pymavlink's own ``pack``); a
DataFlash .bin from the documented format (an FMT record describing FMT, one FMT per message
type, then the data records, little-endian, scaled integer types as ArduPilot stores them).
Known motion goes in, and the streams read back must hold it in the documented units.
"""

from __future__ import annotations

import datetime
import struct

import numpy as np
import pytest

pytest.importorskip("pymavlink")

from asvsim.cli import main  # noqa: E402
from asvsim.data import SurveyLog  # noqa: E402
from asvsim.data.ardupilot import read_autopilot_log  # noqa: E402
from asvsim.errors import StreamError  # noqa: E402

LAT0, LON0 = 35.3584, 126.8216
#: The autopilot booted at 2025-05-20 03:00:00 UTC ...
BOOT_UTC = datetime.datetime(2025, 5, 20, 3, 0, 0, tzinfo=datetime.UTC)
BOOT_UNIX_S = BOOT_UTC.timestamp()
#: ... which is this GPS week and second of week (GPS time runs 18 leap seconds ahead of UTC
#: since 2017; its epoch is 1980-01-06 00:00 UTC).
_GPS_S = (BOOT_UTC - datetime.datetime(1980, 1, 6, tzinfo=datetime.UTC)).total_seconds() + 18.0
BOOT_GPS_WEEK, BOOT_GPS_TOW_S = divmod(_GPS_S, 7 * 86400.0)
DURATION_S = 40.0


def motion(t):
    """Known truth: yaw turning at 5 deg/s through north (wraps), wave roll and pitch, a track east."""
    yaw = np.mod(350.0 + 5.0 * t, 360.0)
    roll = 3.0 * np.sin(2 * np.pi * 0.3 * t)
    pitch = -2.0 * np.sin(2 * np.pi * 0.2 * t + 0.5)
    lat = LAT0 + 1e-5 * t
    lon = LON0 + 2e-5 * t
    mag = np.column_stack([30000.0 + 500 * np.cos(t), -4000.0 + 300 * np.sin(t), 39000.0 + 0 * t])
    cur = np.column_stack([10.0 + np.sin(0.1 * t), 12.0 + np.cos(0.1 * t)])
    return roll, pitch, yaw, lat, lon, mag, cur


# -- MAVLink telemetry (.tlog) ---------------------------------------------------------------------
def write_tlog(path, latency_s: float = 0.05, compass1_offset_mG=(7, -3, 5), system_time: bool = True):
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    recs = []

    def add(t_boot, msg):
        recs.append((BOOT_UNIX_S + t_boot + latency_s, msg))

    for t in np.arange(0.0, DURATION_S, 0.1):  # ATTITUDE 10 Hz
        r, p, y, *_ = motion(t)
        yr = np.radians(y)
        yr = yr - 2 * np.pi if yr > np.pi else yr  # MAVLink yaw is -pi..pi
        add(
            t,
            mavlink.MAVLink_attitude_message(int(round(t * 1e3)), np.radians(r), np.radians(p), yr, 0, 0, 0),
        )
    for t in np.arange(0.0, DURATION_S, 0.2):  # GPS 5 Hz, compasses 5 Hz
        _, _, _, lat, lon, mag, cur = motion(t)
        mag, cur = mag[0], cur[0]
        add(
            t,
            mavlink.MAVLink_gps_raw_int_message(
                int(t * 1e6), 3, int(round(lat * 1e7)), int(round(lon * 1e7)), 12345, 100, 100, 0, 0, 10
            ),
        )
        mg = np.rint(mag / 100.0).astype(int)  # milligauss
        add(t, mavlink.MAVLink_raw_imu_message(int(t * 1e6), 0, 0, 0, 0, 0, 0, *mg))
        m2 = mg + np.array(compass1_offset_mG)
        add(t, mavlink.MAVLink_scaled_imu2_message(int(t * 1e3), 0, 0, 0, 0, 0, 0, *m2))
        ca = np.rint(cur * 100).astype(int)  # centiamperes
        add(
            t,
            mavlink.MAVLink_esc_telemetry_1_to_4_message(
                [0] * 4, [0] * 4, [ca[0], ca[1], 0, 0], [0] * 4, [0] * 4, [0] * 4
            ),
        )
        for k in range(2):
            add(t, mavlink.MAVLink_battery_status_message(k, 0, 0, 0, [0] * 10, int(ca[k] + 100), -1, -1, 50))
        if system_time:
            add(
                t,
                mavlink.MAVLink_system_time_message(int(round((BOOT_UNIX_S + t) * 1e6)), int(round(t * 1e3))),
            )
    recs.sort(key=lambda r: r[0])
    with open(path, "wb") as f:
        for stamp, msg in recs:
            f.write(struct.pack(">Q", int(round(stamp * 1e6))) + msg.pack(mav))
    return path


def test_tlog_streams_hold_the_written_values_in_documented_units(tmp_path):
    path = write_tlog(tmp_path / "flight.tlog")
    log = read_autopilot_log(path)
    s = log.streams
    t = s["attitude"]["time_s"]
    roll, pitch, yaw, *_ = motion(t)
    assert len(t) == int(DURATION_S / 0.1)
    np.testing.assert_allclose(s["attitude"]["roll_deg"], roll, atol=1e-4)  # float32 radians
    np.testing.assert_allclose(s["attitude"]["pitch_deg"], pitch, atol=1e-4)
    np.testing.assert_allclose(np.mod(s["attitude"]["yaw_deg"], 360.0), yaw, atol=1e-4)
    g = s["gnss"]
    _, _, _, lat, lon, mag, cur = motion(g["time_s"])
    np.testing.assert_allclose(g["lat_deg"], lat, atol=1e-7)  # degE7 integers
    np.testing.assert_allclose(g["lon_deg"], lon, atol=1e-7)
    np.testing.assert_allclose(g["alt_m"], 12.345)  # mm
    assert np.all(g["fix_quality"] == 1)  # fix_type 3 (3D) -> GGA quality 1
    m = s["mag"]
    np.testing.assert_allclose(m["time_s"], g["time_s"])  # RAW_IMU time_usec: boot clock
    np.testing.assert_allclose(np.column_stack([m["mag_x_nT"], m["mag_y_nT"], m["mag_z_nT"]]), mag, atol=50.0)
    assert np.all(np.mod(m["mag_x_nT"], 100.0) == 0)  # whole milligauss times 100 nT
    c = s["currents"]  # ESC_TELEMETRY carries no time: placed by the receive stamps' offset
    np.testing.assert_allclose(c["time_s"], g["time_s"], atol=1e-3)
    np.testing.assert_allclose(np.column_stack([c["current_port_A"], c["current_stbd_A"]]), cur, atol=0.005)
    assert log.messages["currents"].startswith("ESC_TELEMETRY_1_TO_4")


def test_tlog_compass_and_battery_choices(tmp_path):
    path = write_tlog(tmp_path / "flight.tlog")
    first = read_autopilot_log(path).streams["mag"]
    second = read_autopilot_log(path, compass=1, currents="bat").streams
    d = np.column_stack([second["mag"][k] - first[k] for k in ("mag_x_nT", "mag_y_nT", "mag_z_nT")])
    np.testing.assert_allclose(d, np.broadcast_to([700.0, -300.0, 500.0], d.shape))  # SCALED_IMU2
    _, _, _, _, _, _, cur = motion(second["currents"]["time_s"])
    np.testing.assert_allclose(second["currents"]["current_port_A"], cur[:, 0] + 1.0, atol=0.005)
    with pytest.raises(StreamError, match="compasses 0 to 2"):
        read_autopilot_log(path, compass=3)


# -- DataFlash (.bin) ------------------------------------------------------------------------------
STRUCT = {
    "Q": "Q",
    "B": "B",
    "b": "b",
    "h": "h",
    "H": "H",
    "i": "i",
    "I": "I",
    "f": "f",
    "d": "d",
    "c": "h",
    "C": "H",
    "e": "i",
    "E": "I",
    "L": "i",
    "n": "4s",
    "N": "16s",
    "Z": "64s",
}
#: ArduPilot's formats (libraries/*/LogStructure.h) of the messages read.
FORMATS = {
    "ATT": (129, "QccccCCCCB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF"),
    "GPS": (130, "QBBIHBcLLeffffB", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U"),
    "MAG": (131, "QBhhhhhhhhhBI", "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S"),
    "BAT": (132, "QBfffffcfBBB", "TimeUS,Inst,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct,H,SH"),
    "ESC": (133, "QBffffcfcf", "TimeUS,Instance,RPM,RawRPM,Volt,Curr,Temp,CTot,MotTemp,Err"),
    "FLUX": (134, "Qfff", "TimeUS,Bx,By,Bz"),  # an external fluxgate logged by a Lua script, nT
}


def _pack(fmt: str) -> struct.Struct:
    return struct.Struct("<" + "".join(STRUCT[c] for c in fmt))


def df_record(name: str, *values) -> bytes:
    mid, fmt, _ = FORMATS[name]
    return b"\xa3\x95" + bytes([mid]) + _pack(fmt).pack(*values)


def df_header() -> bytes:
    out = b"\xa3\x95\x80" + struct.pack(
        "<BB4s16s64s", 0x80, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns"
    )
    for name, (mid, fmt, cols) in FORMATS.items():
        out += b"\xa3\x95\x80" + struct.pack(
            "<BB4s16s64s", mid, 3 + _pack(fmt).size, name.encode(), fmt.encode(), cols.encode()
        )
    return out


def write_bin(path, reboot: bool = False):
    recs = []
    for t in np.arange(0.0, DURATION_S, 0.04):  # ATT 25 Hz
        r, p, y, *_ = motion(t)
        recs.append(
            (
                t,
                df_record(
                    "ATT",
                    int(t * 1e6),
                    0,
                    int(round(r * 100)),
                    0,
                    int(round(p * 100)),
                    0,
                    int(round(y * 100)),
                    0,
                    0,
                    3,
                ),
            )
        )
    for t in np.arange(0.0, DURATION_S, 0.2):  # GPS, MAG (two compasses), BAT, ESC at 5 Hz
        _, _, _, lat, lon, mag, cur = motion(t)
        mag, cur = mag[0], cur[0]
        us = int(t * 1e6)
        status = 1 if 10.0 <= t < 12.0 else 3  # two seconds without a fix
        tow_ms = int(round((BOOT_GPS_TOW_S + t) * 1e3))
        recs.append(
            (
                t,
                df_record(
                    "GPS",
                    us,
                    0,
                    status,
                    tow_ms,
                    int(BOOT_GPS_WEEK),
                    10,
                    90,
                    int(round(lat * 1e7)),
                    int(round(lon * 1e7)),
                    1234,
                    0.8,
                    90.0,
                    0.0,
                    0.0,
                    1,
                ),
            )
        )
        mg = np.rint(mag / 100.0).astype(int)
        for inst, off in ((0, 0), (1, 20)):
            recs.append((t, df_record("MAG", us, inst, *(mg + off), 0, 0, 0, 0, 0, 0, 1, us)))
        for inst in (0, 1):
            recs.append((t, df_record("BAT", us, inst, 16.0, 16.0, cur[inst] + 0.5, 0, 0, 0, 0, 0, 0, 0)))
            recs.append((t, df_record("ESC", us, inst, 1000.0, 1000.0, 16.0, cur[inst], 0, 0, 0, 0)))
        recs.append((t, df_record("FLUX", us, *mag[::-1])))
    recs.sort(key=lambda r: r[0])
    if reboot:  # a second boot appended: the clock starts again
        recs += [(0.0, df_record("ATT", int(t * 1e6), 0, 0, 0, 0, 0, 0, 0, 0, 3)) for t in (0.0, 0.04)]
    path.write_bytes(df_header() + b"".join(r for _, r in recs))
    return path


def test_dataflash_streams_hold_the_written_values_in_documented_units(tmp_path):
    log = read_autopilot_log(write_bin(tmp_path / "00000001.BIN"))
    s = log.streams
    a = s["attitude"]
    roll, pitch, yaw, *_ = motion(a["time_s"])
    assert len(a["time_s"]) == int(DURATION_S / 0.04)
    np.testing.assert_allclose(a["roll_deg"], roll, atol=0.006)  # centidegrees
    np.testing.assert_allclose(a["pitch_deg"], pitch, atol=0.006)
    np.testing.assert_allclose(a["yaw_deg"], yaw, atol=0.006)
    g = s["gnss"]
    _, _, _, lat, lon, mag, cur = motion(g["time_s"])
    np.testing.assert_allclose(g["lat_deg"], lat, atol=1e-7)  # 1e-7 deg integers, scaled by pymavlink
    np.testing.assert_allclose(g["alt_m"], 12.34)  # centimetres ('e')
    assert set(np.unique(g["fix_quality"])) == {0.0, 1.0}  # Status 1 (no fix) -> 0, 3 (3D) -> 1
    m = s["mag"]
    np.testing.assert_allclose(np.column_stack([m["mag_x_nT"], m["mag_y_nT"], m["mag_z_nT"]]), mag, atol=50.0)
    c = s["currents"]
    np.testing.assert_allclose(c["current_port_A"], cur[:, 0], rtol=1e-6)  # ESC preferred by auto
    np.testing.assert_allclose(c["current_stbd_A"], cur[:, 1], rtol=1e-6)
    assert log.messages == {
        "gnss": "GPS I=0",
        "attitude": "ATT",
        "mag": "MAG I=0",
        "currents": "ESC port=0 stbd=1",
    }


def test_dataflash_compass_instance_battery_and_external_magnetometer(tmp_path):
    path = write_bin(tmp_path / "log.bin")
    base = read_autopilot_log(path).streams["mag"]
    two = read_autopilot_log(path, compass=1, currents="bat").streams
    np.testing.assert_allclose(two["mag"]["mag_x_nT"] - base["mag_x_nT"], 2000.0)  # 20 mG apart
    _, _, _, _, _, _, cur = motion(two["currents"]["time_s"])
    np.testing.assert_allclose(two["currents"]["current_stbd_A"], cur[:, 1] + 0.5, rtol=1e-6)
    ext = read_autopilot_log(path, mag_message="FLUX", mag_fields=("Bz", "By", "Bx"), mag_scale_nT=1.0)
    _, _, _, _, _, mag, _ = motion(ext.streams["mag"]["time_s"])
    np.testing.assert_allclose(ext.streams["mag"]["mag_x_nT"], mag[:, 0], rtol=1e-6)  # float32 nT
    with pytest.raises(StreamError, match="has no field"):
        read_autopilot_log(path, mag_message="FLUX", mag_fields=("X", "Y", "Z"))
    with pytest.raises(StreamError, match="no BAT instance 3"):
        read_autopilot_log(path, currents="bat", current_instances=(0, 3))


def test_dataflash_reboot_is_refused_naming_the_message(tmp_path):
    with pytest.raises(StreamError, match=r"ATT time goes back .* reboot"):
        read_autopilot_log(write_bin(tmp_path / "log.bin", reboot=True))


def test_missing_file_and_not_a_log(tmp_path):
    with pytest.raises(StreamError, match="no such file"):
        read_autopilot_log(tmp_path / "none.bin")
    (tmp_path / "text.bin").write_text("time_s,lat_deg\n1,2\n")
    with pytest.raises(StreamError):
        read_autopilot_log(tmp_path / "text.bin")


# -- the command -----------------------------------------------------------------------------------
def test_import_ardupilot_writes_a_survey_log_with_the_no_fix_samples_dropped(tmp_path, capsys):
    path = write_bin(tmp_path / "log.bin")
    out = tmp_path / "log.csv"
    code = main(["import", "--ardupilot", str(path), "--max-gnss-gap-s", "1", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    log = SurveyLog.read_csv(out)
    t = log["time_s"]
    # GNSS Status 1 from 10 s to 12 s: fixes at 9.8 and 12.0 bracket a 2.2 s gap > 1 s
    assert not np.any((t > 9.8) & (t < 12.0)) and np.any((t > 9.0) & (t < 9.8))
    assert "gap_gnss 10" in text
    roll, pitch, yaw, lat, lon, mag, cur = motion(t)
    np.testing.assert_allclose(log["lat_deg"], lat, atol=2e-7)
    np.testing.assert_allclose(log["roll_deg"], roll, atol=0.05)
    np.testing.assert_allclose(log["current_port_A"], cur[:, 0], atol=1e-3)
    dyaw = (log["yaw_deg"] - yaw + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(dyaw)) < 0.05


def test_import_ardupilot_tlog_through_the_cli(tmp_path, capsys):
    path = write_tlog(tmp_path / "flight.tlog")
    out = tmp_path / "sub" / "log.csv"
    assert main(["import", "--ardupilot", str(path), "--mag-lag-s", "0", "--out", str(out)]) == 0
    log = SurveyLog.read_csv(out)
    # every magnetometer sample, but perhaps the last: the currents, placed on the boot clock
    # through the receive stamps, may end a microsecond before it
    assert len(log) >= int(DURATION_S / 0.2) - 1 and "current_port_A" in log and "alt_m" in log


def test_without_pymavlink_the_error_says_how_to_install_it(tmp_path, monkeypatch):
    import sys

    path = write_bin(tmp_path / "log.bin")
    monkeypatch.setitem(sys.modules, "pymavlink", None)  # import pymavlink now raises ImportError
    with pytest.raises(StreamError, match=r"pip install 'asvsim\[io\]'"):
        read_autopilot_log(path)


def test_boot_time_in_utc_from_gps_week_and_system_time(tmp_path, capsys):
    df = read_autopilot_log(write_bin(tmp_path / "log.bin"))
    assert df.boot_unix_source == "GPS GWk/GMS" and abs(df.boot_unix_s - BOOT_UNIX_S) < 1e-3
    tl = read_autopilot_log(write_tlog(tmp_path / "a.tlog"))
    assert tl.boot_unix_source == "SYSTEM_TIME" and abs(tl.boot_unix_s - BOOT_UNIX_S) < 1e-3
    rx = read_autopilot_log(write_tlog(tmp_path / "b.tlog", latency_s=0.05, system_time=False))
    assert rx.boot_unix_source == "tlog receive stamps" and abs(rx.boot_unix_s - (BOOT_UNIX_S + 0.05)) < 1e-3
    out = tmp_path / "log.csv"
    assert main(["import", "--ardupilot", str(tmp_path / "log.bin"), "--out", str(out)]) == 0
    log = SurveyLog.read_csv(out)
    np.testing.assert_allclose(log["time_unix_s"] - log["time_s"], BOOT_UNIX_S, atol=1e-3)
    assert np.any(log["time_unix_s"] % 1.0 > 0.1)  # sub-second UTC survives the CSV


def test_a_dataflash_survey_with_an_external_fluxgate_calibrates_like_the_synchronous_log(tmp_path, capsys):
    """The walk-through of docs/data.md on a physically consistent survey (tests/synthetic_survey.py):
    ATT at 25 Hz and GPS at 5 Hz from the autopilot, a fluxgate at 1 Hz logged as FLUX (nT) and
    stamped 0.2 s late, six minutes; import --estimate-lag, then calibrate (affine): F RMSE
    within 10 % of the log sampled synchronously."""
    import warnings

    from synthetic_survey import B_REF, make_survey, typical_distortion

    from asvsim.calibration import calibrate, evaluate

    rng = np.random.default_rng(7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sv = make_survey(
            rng, n=15_000, dt=0.04, pattern="full", leg_s=60.0, distortion=typical_distortion(rng)
        )
    c = sv.log.columns
    lag_s = 0.2
    recs = []
    for k in range(len(sv.log)):
        t = c["time_s"][k]
        us = int(round(t * 1e6))
        att = (
            int(round(c["roll_deg"][k] * 100)),
            int(round(c["pitch_deg"][k] * 100)),
            int(round(c["yaw_deg"][k] * 100)),
        )
        recs.append((t, df_record("ATT", us, 0, att[0], 0, att[1], 0, att[2] % 36000, 0, 0, 3)))
        if k % 5 == 0:
            recs.append(
                (
                    t,
                    df_record(
                        "GPS",
                        us,
                        0,
                        3,
                        0,
                        0,
                        10,
                        90,
                        int(round(c["lat_deg"][k] * 1e7)),
                        int(round(c["lon_deg"][k] * 1e7)),
                        100,
                        0.8,
                        0.0,
                        0.0,
                        0.0,
                        1,
                    ),
                )
            )
        if k % 25 == 0:
            ts = t + lag_s
            recs.append(
                (
                    ts,
                    df_record(
                        "FLUX", int(round(ts * 1e6)), c["mag_x_nT"][k], c["mag_y_nT"][k], c["mag_z_nT"][k]
                    ),
                )
            )
    recs.sort(key=lambda r: r[0])
    log_bin = tmp_path / "survey.bin"
    log_bin.write_bytes(df_header() + b"".join(r for _, r in recs))
    out = tmp_path / "log.csv"
    argv = [
        "import",
        "--ardupilot",
        str(log_bin),
        "--mag-message",
        "FLUX",
        "--mag-fields",
        "Bx,By,Bz",
        "--mag-scale-nT",
        "1",
        "--currents-from",
        "none",
        "--estimate-lag",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert "estimated magnetometer lag 0.2" in capsys.readouterr().out
    imported = SurveyLog.read_csv(out)
    rows = np.rint(imported["time_s"] / 0.04).astype(int)  # the survey's sample of each row
    assert np.max(np.abs(imported["time_s"] - c["time_s"][rows])) < 0.01 and len(rows) >= 358
    metrics = {}
    for name, log, truth_rows in (
        ("sync", sv.log.subset(np.arange(0, len(sv.log), 25)), np.arange(0, len(sv.log), 25)),
        ("imp", imported, rows),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cal = calibrate(log, "affine", reference_ned=B_REF)
        truth = {k: np.asarray(v)[truth_rows] for k, v in sv.truth.items() if k != "time_s"}
        metrics[name] = evaluate(cal.transform(log), truth)["F_rmse_nT"]
    assert metrics["imp"] <= 1.10 * metrics["sync"], metrics


def test_indexed_dataflash_decoding_equals_pymavlinks_message_loop(tmp_path, monkeypatch):
    """The numpy decoding of whole message types gives what pymavlink's recv_match loop gives."""
    import asvsim.data.ardupilot as ap

    path = write_bin(tmp_path / "log.bin")
    kwargs = [
        {},
        {"compass": 1, "currents": "bat"},
        {"mag_message": "FLUX", "mag_fields": ("Bx", "By", "Bz")},
    ]
    fast = [read_autopilot_log(path, **kw) for kw in kwargs]
    monkeypatch.setattr(ap, "_read_dataflash_indexed", ap._read_dataflash)
    slow = [read_autopilot_log(path, **kw) for kw in kwargs]
    for f, s in zip(fast, slow, strict=True):
        assert f.messages == s.messages and f.boot_unix_s == pytest.approx(s.boot_unix_s, abs=1e-6)
        for kind in s.streams:
            assert list(f.streams[kind]) == list(s.streams[kind])
            for col in s.streams[kind]:
                np.testing.assert_allclose(f.streams[kind][col], s.streams[kind][col], rtol=1e-12, atol=1e-9)
