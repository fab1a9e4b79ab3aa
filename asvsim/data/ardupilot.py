"""ArduPilot DataFlash (.bin) and MAVLink telemetry (.tlog) logs as sensor streams
(docs/data.md, "Autopilot logs").

Reads the log through pymavlink (the optional extra ``io``: ``pip install 'asvsim[io]'``;
imported inside the functions, so asvsim works without it) and returns the streams that
:func:`asvsim.data.streams.merge_streams` takes. Messages, fields and units:

=========  ==========================================  ===============================================
stream     DataFlash (.bin)                            MAVLink telemetry (.tlog)
=========  ==========================================  ===============================================
gnss       ``GPS`` (instance ``I``): Lat, Lng (deg;    ``GPS_RAW_INT``: lat, lon (degE7), alt (mm),
           stored as 1e-7 deg integers, pymavlink      fix_type; time_usec (us since boot)
           scales them), Alt (m), Status; TimeUS
attitude   ``ATT``: Roll, Pitch, Yaw (deg, yaw 0-360)  ``ATTITUDE``: roll, pitch, yaw (rad);
                                                       time_boot_ms
mag        ``MAG`` instance ``I`` = compass (older     compass 0 ``RAW_IMU`` (time_usec), 1
           logs: MAG, MAG2, MAG3): MagX, MagY, MagZ    ``SCALED_IMU2``, 2 ``SCALED_IMU3``
           (milligauss)                                (time_boot_ms): xmag, ymag, zmag (mgauss)
currents   ``ESC`` (Instance): Curr (A), or ``BAT``    ``ESC_TELEMETRY_1_TO_4``: current[i] (cA),
           (Inst): Curr (A), one instance per          or ``BATTERY_STATUS`` (id):
           thruster                                    current_battery (cA)
=========  ==========================================  ===============================================

Units on output: degrees, metres, nT (1 milligauss = 100 nT, :data:`NT_PER_MILLIGAUSS`),
amperes; ``time_s`` is the autopilot's time since boot (DataFlash ``TimeUS`` / 1e6, MAVLink
``time_boot_ms`` / 1e3 or ``time_usec`` / 1e6). Telemetry messages without a boot time
(``BATTERY_STATUS``, ``ESC_TELEMETRY_1_TO_4``) are placed on the boot clock by the median
offset between the log's receive stamps and ``time_boot_ms`` of the ``ATTITUDE`` messages.
GNSS fix status (DataFlash ``Status``, MAVLink ``fix_type``, both GPS_FIX_TYPE: 0 no GPS,
1 no fix, 2 2D, 3 3D, 4 DGPS, 5 RTK float, 6 RTK fixed) becomes the NMEA GGA
``fix_quality`` by :data:`FIX_TYPE_TO_QUALITY` (0 invalid, 1 GPS, 2 DGPS, 5 float, 4 fixed).

ArduPilot logs the compass with its offsets (``COMPASS_OFS*``) and board rotation applied: a
constant the calibration absorbs, provided the offsets do not change during the survey
(set ``COMPASS_LEARN = 0``). A separate magnetometer logged under its own message name
(a Lua script's ``logger:write``, a companion computer's MAVLink message) is read with
``mag_message``, ``mag_fields`` and ``mag_scale_nT``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from asvsim.data.table import Table
from asvsim.errors import StreamError

#: nT per milligauss: 1 G = 1e-4 T, so 1 mG = 1e-7 T = 100 nT.
NT_PER_MILLIGAUSS = 100.0
#: MAVLink GPS_FIX_TYPE (also ArduPilot's DataFlash GPS Status) -> NMEA GGA quality indicator.
FIX_TYPE_TO_QUALITY = {0: 0, 1: 0, 2: 0, 3: 1, 4: 2, 5: 5, 6: 4, 7: 0, 8: 0}
#: GPS_FIX_TYPE of a 3D fix: fixes at least this good date the boot (GPS week and time of week).
GPS_FIX_3D = 3
#: MAVLink integer scalings: degE7 positions, mm altitudes, cA currents.
DEG_PER_DEGE7 = 1e-7
M_PER_MM = 1e-3
A_PER_CA = 1e-2
#: Telemetry magnetometer message of each compass instance (ArduPilot's GCS sends compass 0
#: in RAW_IMU, compass 1 in SCALED_IMU2, compass 2 in SCALED_IMU3).
TLOG_COMPASS_MESSAGES = ("RAW_IMU", "SCALED_IMU2", "SCALED_IMU3")
#: Extensions read as MAVLink telemetry; anything else is read as DataFlash.
TLOG_SUFFIXES = (".tlog", ".mavlink")
#: Unix time of the GPS epoch (1980-01-06 00:00:00 UTC), s, and the seconds of a GPS week.
GPS_EPOCH_UNIX_S = 315_964_800.0
GPS_WEEK_S = 604_800.0
#: GPS time minus UTC, s: 18 leap seconds since 2017-01-01 (IERS Bulletin C; none added since).
GPS_MINUS_UTC_S = 18.0
#: Current sources accepted by :func:`read_autopilot_log`.
CURRENT_SOURCES = ("auto", "esc", "bat", "none")


@dataclass
class AutopilotLog:
    """Streams read from an autopilot log.

    Attributes
    ----------
    streams : dict
        ``"gnss"``, ``"attitude"``, ``"mag"`` and, when found, ``"currents"``: each a dict of
        column arrays with the columns of :data:`asvsim.data.streams.STREAMS`.
    messages : dict
        The message (and instance) each stream came from, e.g. ``{"mag": "MAG I=0"}``.
    duplicates : dict
        Rows dropped per stream for repeating the previous row's time (a telemetry link that
        delivered a message twice).
    source : str
        The log's path.
    boot_unix_s : float or None
        Unix time (UTC, s) of the autopilot's boot, so ``time_s + boot_unix_s`` is the UTC
        time of a row (for a base station's record): from the GPS week and time of week of the
        fixes in DataFlash (``GWk``, ``GMS``; to within the receiver's reporting delay, tenths
        of a second), from ``SYSTEM_TIME`` in telemetry, else from the ground station's receive
        stamps; None when the log has neither.
    boot_unix_source : str
        Where ``boot_unix_s`` came from.
    """

    streams: dict[str, dict[str, NDArray]]
    messages: dict[str, str]
    source: str
    duplicates: dict[str, int] = field(default_factory=dict)
    boot_unix_s: float | None = None
    boot_unix_source: str = "none"

    def tables(self) -> dict[str, Table]:
        """The streams as :class:`~asvsim.data.Table` objects whose ``source`` names the log and
        the message (so a stream error names both)."""
        return {k: Table(v, source=f"{self.source} ({self.messages[k]})") for k, v in self.streams.items()}


def _mavutil():
    try:
        from pymavlink import mavutil
    except ImportError:
        raise StreamError(
            "reading autopilot logs needs pymavlink, the optional extra io: pip install 'asvsim[io]'"
        ) from None
    return mavutil


def _get(m, name: str, default=None):
    return getattr(m, name, default)


def _instance(m, names=("I", "Instance", "Inst", "C")) -> int | None:
    for n in names:
        v = getattr(m, n, None)
        if v is not None:
            return int(v)
    return None


def _finish(
    path: str, kind: str, message: str, rows: list[tuple], names: tuple[str, ...]
) -> tuple[dict, int]:
    """Column arrays of one stream from its rows (time first); times must not go back."""
    if len(rows) == 0:
        raise StreamError(f"{path}: no {message} messages for the {kind} stream")
    a = np.asarray(rows, float)
    t = a[:, 0]
    step = np.diff(t)
    if np.any(step < 0):
        j = int(np.flatnonzero(step < 0)[0])
        raise StreamError(
            f"{path}: {message} time goes back from {t[j]:g} s to {t[j + 1]:g} s (message {j + 2}); "
            "did the autopilot reboot? split the log there"
        )
    keep = np.concatenate([[True], step > 0])
    return {n: a[keep, k] for k, n in enumerate(names)}, int((~keep).sum())


def _dataflash_time(m) -> float:
    us = _get(m, "TimeUS")
    if us is not None:
        return float(us) * 1e-6
    return float(_get(m, "TimeMS")) * 1e-3


def _read_dataflash(
    path: str,
    conn,
    compass: int,
    gps: int,
    mag_message: str | None,
    mag_fields,
    mag_scale_nT: float,
    currents: str,
    ports: tuple[int, int],
) -> AutopilotLog:
    if mag_message is None:
        mag_names = {"MAG", f"MAG{compass + 1}"} if compass > 0 else {"MAG"}
        mag_fields, mag_scale_nT = ("MagX", "MagY", "MagZ"), NT_PER_MILLIGAUSS
    else:
        mag_names = {mag_message}
    wanted = sorted({"GPS", "GPS2", "ATT", "ESC", "BAT", "BAT2", *mag_names})
    gnss, att, mag, boot_unix = [], [], [], []
    cur: dict[str, dict[int, list]] = {"esc": {}, "bat": {}}
    while True:
        m = conn.recv_match(type=wanted)
        if m is None:
            break
        name = m.get_type()
        t = _dataflash_time(m)
        if name in ("GPS", "GPS2"):
            inst = _instance(m, ("I", "Instance"))
            inst = (1 if name == "GPS2" else 0) if inst is None else inst
            if inst == gps:
                status = int(_get(m, "Status", 3))
                gnss.append((t, m.Lat, m.Lng, _get(m, "Alt", np.nan), FIX_TYPE_TO_QUALITY.get(status, 0)))
                week, tow_ms = _get(m, "GWk", 0), _get(m, "GMS", 0)
                if status >= GPS_FIX_3D and week > 0:
                    gps_s = GPS_EPOCH_UNIX_S + week * GPS_WEEK_S + tow_ms * 1e-3
                    boot_unix.append(gps_s - GPS_MINUS_UTC_S - t)
        elif name == "ATT":
            att.append((t, m.Roll, m.Pitch, m.Yaw))
        elif name in mag_names:
            if mag_message is None:  # MAG2/MAG3 in older logs, MAG with instance I in newer ones
                inst = int(name[3:]) - 1 if len(name) > 3 else (_instance(m, ("I", "Instance")) or 0)
                if inst != compass:
                    continue
            mag.append((t, *_fields(path, m, mag_fields, mag_scale_nT)))
        elif name in ("ESC", "BAT", "BAT2"):
            group = "esc" if name == "ESC" else "bat"
            inst = _instance(m, ("Instance", "Inst", "I"))
            inst = (1 if name == "BAT2" else 0) if inst is None else inst
            cur[group].setdefault(inst, []).append((t, float(m.Curr)))
    boot = np.asarray(boot_unix, float)
    return _assemble_dataflash(
        path, gnss, att, mag, cur, currents, ports, gps, compass, mag_message, mag_fields, boot
    )


def _decode_records(conn, name: str) -> dict[str, NDArray] | None:
    """Every record of DataFlash message ``name`` at once, ``{column: float array}``, scaled as
    pymavlink scales them (its FORMAT_TO_STRUCT multipliers: 1e-7 for ``L``, 0.01 for
    ``c``/``C``/``e``/``E``), decoded by numpy from pymavlink's own index of the log (the byte
    offsets of each message type and its FMT definition); None when the log has no such record.
    String columns are left out."""
    from pymavlink.DFReader import FORMAT_TO_STRUCT

    mid = conn.name_to_id.get(name)
    if mid is None or mid not in conn.formats or len(conn.offsets[mid]) == 0:
        return None
    fmt = conn.formats[mid]
    fields, scales = [], {}
    for col, ch in zip(fmt.columns, fmt.format, strict=True):
        code, mul, _ = FORMAT_TO_STRUCT[ch]
        fields.append((col, f"S{code[:-1]}" if code.endswith("s") else "<" + code))
        if mul is not None:
            scales[col] = mul
    dtype = np.dtype(fields)
    if dtype.itemsize != fmt.len - 3:
        raise StreamError(
            f"{getattr(conn, 'filename', 'log')}: message {name}: FMT length {fmt.len} "
            "does not match its format"
        )
    data = np.frombuffer(conn.data_map, np.uint8)
    offs = np.asarray(conn.offsets[mid], np.int64)
    offs = offs[offs + fmt.len <= len(data)]  # a record cut short at the end of the log
    body = np.ascontiguousarray(data[(offs + 3)[:, None] + np.arange(fmt.len - 3)])
    del data  # the mmap is closed after reading: no view of it may outlive this function
    rec = body.reshape(-1).view(dtype)
    return {c: rec[c].astype(float) * scales.get(c, 1.0) for c, code in fields if not code.startswith("S")}


def _column(r: dict, names: tuple[str, ...], default: float, n: int) -> NDArray:
    for c in names:
        if c in r:
            return r[c]
    return np.full(n, float(default))


def _read_dataflash_indexed(
    path: str,
    conn,
    compass: int,
    gps: int,
    mag_message: str | None,
    mag_fields,
    mag_scale_nT: float,
    currents: str,
    ports: tuple[int, int],
) -> AutopilotLog:
    """:func:`_read_dataflash` on a binary log, every message type decoded at once."""

    def time_of(r):
        return r["TimeUS"] * 1e-6 if "TimeUS" in r else r["TimeMS"] * 1e-3

    quality = np.array([FIX_TYPE_TO_QUALITY.get(k, 0) for k in range(256)], float)
    gnss, boot_unix = [], []
    for name, default in (("GPS", 0), ("GPS2", 1)):
        r = _decode_records(conn, name)
        if r is None:
            continue
        t = time_of(r)
        sel = _column(r, ("I", "Instance"), default, len(t)) == gps
        status = np.clip(_column(r, ("Status",), GPS_FIX_3D, len(t)), 0, 255).astype(int)[sel]
        alt = _column(r, ("Alt",), np.nan, len(t))[sel]
        gnss.append(np.column_stack([t[sel], r["Lat"][sel], r["Lng"][sel], alt, quality[status]]))
        if "GWk" in r and "GMS" in r:
            week, tow = r["GWk"][sel], r["GMS"][sel] * 1e-3
            good = (status >= GPS_FIX_3D) & (week > 0)
            boot_unix.append((GPS_EPOCH_UNIX_S + week * GPS_WEEK_S + tow - GPS_MINUS_UTC_S - t[sel])[good])
    gnss = np.vstack(gnss) if gnss else []
    r = _decode_records(conn, "ATT")
    att = [] if r is None else np.column_stack([time_of(r), r["Roll"], r["Pitch"], r["Yaw"]])
    if mag_message is None:
        mag_fields, mag_scale_nT = ("MagX", "MagY", "MagZ"), NT_PER_MILLIGAUSS
        sources = [("MAG", True)] + ([(f"MAG{compass + 1}", False)] if compass > 0 else [])
    else:
        sources = [(mag_message, False)]
    mag = []
    for name, by_instance in sources:
        r = _decode_records(conn, name)
        if r is None:
            continue
        missing = [f for f in mag_fields if f not in r]
        if missing:
            raise StreamError(
                f"{path}: message {name} has no field(s) {','.join(missing)}; it has {','.join(r)}"
            )
        t = time_of(r)
        sel = _column(r, ("I", "Instance"), 0, len(t)) == compass if by_instance else np.ones(len(t), bool)
        mag.append(np.column_stack([t[sel], *(r[f][sel] * mag_scale_nT for f in mag_fields)]))
    mag = np.vstack(mag) if mag else []
    cur: dict[str, dict[int, list]] = {"esc": {}, "bat": {}}
    for name, group, default in (("ESC", "esc", 0), ("BAT", "bat", 0), ("BAT2", "bat", 1)):
        r = _decode_records(conn, name)
        if r is None:
            continue
        t = time_of(r)
        inst = _column(r, ("Instance", "Inst", "I"), default, len(t)).astype(int)
        for k in np.unique(inst):
            cur[group][int(k)] = np.column_stack([t[inst == k], r["Curr"][inst == k]])
    boot = np.concatenate(boot_unix) if boot_unix else np.zeros(0)
    return _assemble_dataflash(
        path, gnss, att, mag, cur, currents, ports, gps, compass, mag_message, mag_fields, boot
    )


def _assemble_dataflash(
    path, gnss, att, mag, cur, currents, ports, gps, compass, mag_message, mag_fields, boot_unix
) -> AutopilotLog:
    """The AutopilotLog of a DataFlash log's streams (both readers): the message labels, and
    the boot time in Unix seconds (median of the GPS week/time-of-week estimates, if any)."""
    mag_label = f"{mag_message} {','.join(mag_fields)}" if mag_message else f"MAG I={compass}"
    log = _assemble(
        path,
        gnss,
        att,
        mag,
        cur,
        currents,
        ports,
        {"gnss": f"GPS I={gps}", "attitude": "ATT", "mag": mag_label},
        {"esc": "ESC", "bat": "BAT"},
        attitude_deg=True,
    )
    if len(boot_unix):
        log.boot_unix_s, log.boot_unix_source = float(np.median(boot_unix)), "GPS GWk/GMS"
    return log


def _assemble(
    path, gnss, att, mag, cur, currents, ports, labels, cur_names, attitude_deg: bool
) -> AutopilotLog:
    streams, dups, messages = {}, {}, dict(labels)
    streams["gnss"], dups["gnss"] = _finish(
        path, "gnss", labels["gnss"], gnss, ("time_s", "lat_deg", "lon_deg", "alt_m", "fix_quality")
    )
    if not np.all(np.isfinite(streams["gnss"]["alt_m"])):
        del streams["gnss"]["alt_m"]
    a, dups["attitude"] = _finish(
        path, "attitude", labels["attitude"], att, ("time_s", "roll_deg", "pitch_deg", "yaw_deg")
    )
    if not attitude_deg:
        for k in ("roll_deg", "pitch_deg", "yaw_deg"):
            a[k] = np.degrees(a[k])
    streams["attitude"] = a
    streams["mag"], dups["mag"] = _finish(
        path, "mag", labels["mag"], mag, ("time_s", "mag_x_nT", "mag_y_nT", "mag_z_nT")
    )
    group = currents
    if currents == "auto":
        group = next((g for g in ("esc", "bat") if all(p in cur[g] for p in ports)), "none")
    if group != "none":
        missing = [p for p in ports if p not in cur[group]]
        if missing:
            raise StreamError(
                f"{path}: no {cur_names[group]} instance {missing[0]} for the thruster currents; "
                f"instances in the log: {sorted(cur[group]) or 'none'}"
            )
        port, dp = _finish(
            path, "currents", f"{cur_names[group]} {ports[0]}", cur[group][ports[0]], ("time_s", "i")
        )
        stbd, ds = _finish(
            path, "currents", f"{cur_names[group]} {ports[1]}", cur[group][ports[1]], ("time_s", "i")
        )
        # one stream on the port instance's times, the starboard current interpolated onto them
        streams["currents"] = {
            "time_s": port["time_s"],
            "current_port_A": port["i"],
            "current_stbd_A": np.interp(port["time_s"], stbd["time_s"], stbd["i"]),
        }
        dups["currents"] = dp + ds
        messages["currents"] = f"{cur_names[group]} port={ports[0]} stbd={ports[1]}"
    return AutopilotLog(streams, messages, path, dups)


def _read_tlog(
    path: str,
    conn,
    compass: int,
    mag_message: str | None,
    mag_fields,
    mag_scale_nT: float,
    currents: str,
    ports: tuple[int, int],
) -> AutopilotLog:
    if mag_message is None and not 0 <= compass < len(TLOG_COMPASS_MESSAGES):
        raise StreamError(
            f"compass {compass}: a telemetry log carries compasses 0 to {len(TLOG_COMPASS_MESSAGES) - 1}"
        )
    mag_name = mag_message or TLOG_COMPASS_MESSAGES[compass]
    if mag_message is None:
        mag_fields, mag_scale_nT = ("xmag", "ymag", "zmag"), NT_PER_MILLIGAUSS
    wanted = sorted(
        {"GPS_RAW_INT", "ATTITUDE", "BATTERY_STATUS", "ESC_TELEMETRY_1_TO_4", "SYSTEM_TIME", mag_name}
    )
    rows: dict[str, list] = {"gnss": [], "attitude": [], "mag": []}
    offsets = []  # receive stamp minus boot time, from ATTITUDE
    cur_rows = []  # (group, instance, boot time or None, receive stamp, current A)
    system_time = []  # Unix time minus boot time, from SYSTEM_TIME
    while True:
        m = conn.recv_match(type=wanted)
        if m is None:
            break
        name = m.get_type()
        t = _boot_time(m)
        if name == "GPS_RAW_INT":
            rows["gnss"].append(
                (
                    t,
                    m._timestamp,
                    m.lat * DEG_PER_DEGE7,
                    m.lon * DEG_PER_DEGE7,
                    m.alt * M_PER_MM,
                    FIX_TYPE_TO_QUALITY.get(int(m.fix_type), 0),
                )
            )
        elif name == "ATTITUDE":
            rows["attitude"].append((t, m._timestamp, m.roll, m.pitch, m.yaw))
            if t is not None:
                offsets.append(m._timestamp - t)
        elif name == mag_name:
            rows["mag"].append((t, m._timestamp, *_fields(path, m, mag_fields, mag_scale_nT)))
        elif name == "BATTERY_STATUS" and m.current_battery >= 0:
            cur_rows.append(("bat", int(m.id), t, m._timestamp, m.current_battery * A_PER_CA))
        elif name == "ESC_TELEMETRY_1_TO_4":
            for k, c in enumerate(m.current):
                cur_rows.append(("esc", k, t, m._timestamp, c * A_PER_CA))
        elif name == "SYSTEM_TIME" and m.time_unix_usec > 0 and t is not None:
            system_time.append(m.time_unix_usec * 1e-6 - t)
    if not offsets:
        raise StreamError(f"{path}: no ATTITUDE messages with time_boot_ms for the attitude stream")
    offset = float(np.median(offsets))

    def on_boot_clock(t, stamp):
        return stamp - offset if t is None else t

    gnss, att, mag = (
        [(on_boot_clock(r[0], r[1]), *r[2:]) for r in rows[k]] for k in ("gnss", "attitude", "mag")
    )
    cur: dict[str, dict[int, list]] = {"esc": {}, "bat": {}}
    for group, inst, t, stamp, amps in cur_rows:
        cur[group].setdefault(inst, []).append((on_boot_clock(t, stamp), amps))
    labels = {
        "gnss": "GPS_RAW_INT",
        "attitude": "ATTITUDE",
        "mag": f"{mag_name} {','.join(mag_fields)}" if mag_message else f"{mag_name} (compass {compass})",
    }
    log = _assemble(
        path,
        gnss,
        att,
        mag,
        cur,
        currents,
        ports,
        labels,
        {"esc": "ESC_TELEMETRY_1_TO_4", "bat": "BATTERY_STATUS"},
        attitude_deg=False,
    )
    if system_time:
        log.boot_unix_s, log.boot_unix_source = float(np.median(system_time)), "SYSTEM_TIME"
    else:
        log.boot_unix_s, log.boot_unix_source = offset, "tlog receive stamps"
    return log


#: A MAVLink ``time_usec`` above this (us) is a Unix time, not a time since boot (1e15 us is
#: 31.7 years after 1970, 2001-09-09; no autopilot runs that long between boots).
UNIX_TIME_USEC_MIN = 1e15


def _boot_time(m) -> float | None:
    """A MAVLink message's time since boot, s, or None when it carries none."""
    if _get(m, "time_boot_ms") is not None:
        return float(m.time_boot_ms) * 1e-3
    us = _get(m, "time_usec")
    if us is not None and 0 < us < UNIX_TIME_USEC_MIN:
        return float(us) * 1e-6
    return None


def _fields(path: str, m, names, scale: float) -> list[float]:
    try:
        return [float(getattr(m, f)) * scale for f in names]
    except AttributeError:
        raise StreamError(
            f"{path}: message {m.get_type()} has no field(s) {','.join(names)}; it has "
            f"{','.join(m.get_fieldnames())}"
        ) from None


def read_autopilot_log(
    path: str | os.PathLike,
    *,
    compass: int = 0,
    gps: int = 0,
    mag_message: str | None = None,
    mag_fields: tuple[str, str, str] = ("MagX", "MagY", "MagZ"),
    mag_scale_nT: float = NT_PER_MILLIGAUSS,
    currents: str = "auto",
    current_instances: tuple[int, int] = (0, 1),
) -> AutopilotLog:
    """Read an ArduPilot DataFlash (.bin) or MAVLink telemetry (.tlog) log into streams.

    Parameters
    ----------
    path : path-like
        The log; ``.tlog`` (or ``.mavlink``) is read as MAVLink telemetry, anything else as
        DataFlash (binary ``.bin``; pymavlink also reads the text ``.log`` form).
    compass : int
        Compass instance for the mag stream (0 the first; module doc for its messages).
    gps : int
        GPS instance (DataFlash; a telemetry log carries GPS_RAW_INT of the first).
    mag_message : str, optional
        Read the mag stream from this message instead (an external magnetometer), with the
        fields ``mag_fields`` (x, y, z in the sensor's axes) times ``mag_scale_nT``.
    mag_fields : tuple of 3 str
        Field names of ``mag_message``.
    mag_scale_nT : float
        nT per unit of those fields (100 for milligauss, 1 for nT).
    currents : {"auto", "esc", "bat", "none"}
        Thruster currents from ESC telemetry, from battery monitors (one per thruster), or not
        at all; ``"auto"`` takes ESC when both instances are there, else BAT, else none.
    current_instances : (int, int)
        The (port, starboard) instances of the chosen current source.

    Returns
    -------
    AutopilotLog

    Raises
    ------
    StreamError
        pymavlink missing, the file unreadable, a message missing for a stream, a field
        missing in ``mag_message``, a requested current instance absent, or message times
        that go back (a reboot inside the log).
    """
    p = Path(path)
    if p.is_dir():
        raise StreamError(f"{p}: is a folder, expected an ArduPilot .bin or .tlog log")
    if not p.is_file():
        raise StreamError(f"{p}: no such file")
    if currents not in CURRENT_SOURCES:
        raise StreamError(f"currents {currents!r}: allowed {', '.join(CURRENT_SOURCES)}")
    if len(mag_fields) != 3:
        raise StreamError(f"mag_fields: three field names (x, y, z), got {len(mag_fields)}")
    if not (np.isfinite(mag_scale_nT) and mag_scale_nT != 0):
        raise StreamError(f"mag_scale_nT {mag_scale_nT!r} must be a finite nonzero number")
    if compass < 0 or gps < 0 or min(current_instances) < 0:
        raise StreamError("compass, gps and current instances are numbered from 0")
    mavutil = _mavutil()
    tlog = p.suffix.lower() in TLOG_SUFFIXES
    try:
        conn = (
            mavutil.mavlink_connection(str(p), dialect="ardupilotmega")
            if tlog
            else mavutil.mavlink_connection(str(p))
        )
    except Exception as exc:  # pymavlink raises bare Exceptions for unreadable logs
        raise StreamError(
            f"{p}: cannot read as {'MAVLink telemetry' if tlog else 'DataFlash'} ({exc})"
        ) from None
    try:
        if tlog:
            return _read_tlog(
                str(p),
                conn,
                compass,
                mag_message,
                mag_fields,
                mag_scale_nT,
                currents,
                tuple(current_instances),
            )
        read = (
            _read_dataflash_indexed
            if hasattr(conn, "offsets") and hasattr(conn, "data_map")
            else _read_dataflash
        )
        return read(
            str(p),
            conn,
            compass,
            gps,
            mag_message,
            mag_fields,
            mag_scale_nT,
            currents,
            tuple(current_instances),
        )
    finally:
        close = getattr(conn, "close", None)
        if close is not None:
            close()


__all__ = [
    "CURRENT_SOURCES",
    "FIX_TYPE_TO_QUALITY",
    "NT_PER_MILLIGAUSS",
    "AutopilotLog",
    "read_autopilot_log",
]
