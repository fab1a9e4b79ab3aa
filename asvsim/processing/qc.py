"""Quality control of a magnetic survey log: noise, spikes, diurnal, crossovers, heading error.

Every test and its source (docs/processing.md, "Quality control"):

* **Noise, fourth difference.** ``d4_i = x_{i-2} - 4 x_{i-1} + 6 x_i - 4 x_{i+1} + x_{i+2}``
  removes a cubic trend (the field along a line) and leaves the noise; for white noise of
  standard deviation sigma, ``var(d4) = (1 + 16 + 36 + 16 + 1) sigma^2 = 70 sigma^2``, so
  ``sigma = std(d4) / sqrt(70)``. Aeromagnetic practice (e.g. Reeves 2005, "Aeromagnetic
  Surveys", ch. 3; Geoscience Australia's specifications) quotes the *normalised* fourth
  difference ``d4 / 16`` and a tolerance on it; then ``sigma = 16 std(d4/16) / sqrt(70)``, about
  1.91 std(d4/16). The std is robust (1.4826 x median absolute deviation, ``leveling.robust_std``), so the
  anomalies and spikes do not inflate it. Each line is flagged when its normalised
  fourth-difference std exceeds ``noise_tolerance_nT``.
* **Spikes.** A sample whose ``|d4|`` exceeds ``SPIKE_SIGMA`` robust stds of d4 and is the
  largest within +-2 samples (a spike of height A gives d4 = 6 A at it, -4 A beside it).
* **Diurnal range over a chord.** With a ``diurnal_nT`` column (a base station's variation),
  the largest departure of the variation from the straight chord joining its values
  ``chord_s`` apart (the "5 nT from a 5-minute chord" specification of aeromagnetic contracts).
* **Crossovers** before and after levelling (:mod:`asvsim.processing.leveling`): count, mean,
  RMS, max.
* **Heading error** from a cloverleaf or any lines of several headings crossing at one place:
  the levelled-before values of the lines at their crossings, each minus the mean of all
  lines there, averaged per heading (rounded to ``HEADING_BIN_DEG``).
* **Minimum detectable anomaly** ``MDA = DETECTION_SIGMA x sqrt(sigma^2 + s_x^2 / 2)`` with sigma
  the noise and s_x the crossover RMS after levelling (a crossover difference holds two lines'
  level errors): the smallest anomaly that stands out of noise and residual level at
  three standard deviations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import LevellingError
from asvsim.processing.leveling import level_survey, robust_std

#: var(d4) / sigma^2 for white noise: the sum of the squared binomial coefficients 1 4 6 4 1.
D4_VARIANCE_FACTOR = 70.0
#: The normalised fourth difference is d4 / 16 (aeromagnetic QC practice).
D4_NORMALISATION = 16.0
#: Default line tolerance on the normalised fourth difference's std (nT). Aeromagnetic
#: specifications ask 0.05 nT of a caesium vapour sensor; a fluxgate on a small craft is about
#: ten times noisier, so 0.5 nT is the flag for a fluxgate line gone bad.
NOISE_TOLERANCE_NT = 0.5
#: A spike is beyond this many robust stds of d4.
SPIKE_SIGMA = 8.0
#: Diurnal chord length (s) and its tolerance (nT): "5 nT from a 5-minute chord".
CHORD_S = 300.0
DIURNAL_TOLERANCE_NT = 5.0
#: Detection threshold of the minimum detectable anomaly (standard deviations).
DETECTION_SIGMA = 3.0
#: Heading bins of the heading-error table (degrees).
HEADING_BIN_DEG = 15.0
#: A heading test needs at least this many distinct heading bins crossing at one place.
MIN_HEADINGS = 3

__all__ = [
    "fourth_difference",
    "noise_from_fourth_difference",
    "find_spikes",
    "diurnal_chord_range",
    "heading_error_table",
    "minimum_detectable_anomaly_nT",
    "quality_control",
]


def fourth_difference(x: ArrayLike) -> NDArray:
    """``d4_i = x_{i-2} - 4 x_{i-1} + 6 x_i - 4 x_{i+1} + x_{i+2}`` for i = 2 .. n-3 (n - 4 values)."""
    x = np.asarray(x, float)
    if x.size < 5:
        return np.zeros(0)
    return x[:-4] - 4 * x[1:-3] + 6 * x[2:-2] - 4 * x[3:-1] + x[4:]


def noise_from_fourth_difference(x: ArrayLike) -> dict:
    """Noise of a series from its fourth difference (module doc).

    Returns
    -------
    dict
        ``sigma_nT`` (per-sample standard deviation, robust std(d4) / sqrt(70)),
        ``normalised_d4_std_nT`` (robust std of d4 / 16) and ``samples``.
    """
    d4 = fourth_difference(x)
    s = robust_std(d4)
    return {
        "sigma_nT": float(s / np.sqrt(D4_VARIANCE_FACTOR)),
        "normalised_d4_std_nT": float(s / D4_NORMALISATION),
        "samples": int(np.asarray(x).size),
    }


def find_spikes(x: ArrayLike, spike_sigma: float = SPIKE_SIGMA) -> NDArray:
    """Boolean mask of the spike samples (module doc)."""
    x = np.asarray(x, float)
    flag = np.zeros(x.size, bool)
    d4 = fourth_difference(x)
    if d4.size == 0:
        return flag
    s = robust_std(d4)
    a = np.abs(d4)
    big = a > spike_sigma * max(s, 1e-12)
    pad = np.pad(a, 2, constant_values=0.0)
    local_max = np.all([a >= pad[2 + k : 2 + k + a.size] for k in (-2, -1, 1, 2)], axis=0)
    flag[2:-2] = big & local_max
    return flag


def diurnal_chord_range(time_s: ArrayLike, diurnal_nT: ArrayLike, chord_s: float = CHORD_S) -> dict:
    """Largest departure (nT) of a diurnal variation from its ``chord_s`` chords (module doc).

    For each sample time t the chord joins the variation at t and t + chord_s (linearly
    interpolated); the departure is the largest ``|v - chord|`` in between.
    """
    t, v = np.asarray(time_s, float), np.asarray(diurnal_nT, float)
    ok = np.isfinite(t) & np.isfinite(v)
    t, v = t[ok], v[ok]
    if t.size < 2 or t[-1] - t[0] < chord_s:
        return {"chord_s": chord_s, "max_departure_nT": float(np.ptp(v)) if v.size else float("nan"),
                "range_nT": float(np.ptp(v)) if v.size else float("nan")}  # fmt: skip
    worst = 0.0
    starts = t[t <= t[-1] - chord_s]
    step = max(1, starts.size // 2000)
    for t0 in starts[::step]:
        m = (t >= t0) & (t <= t0 + chord_s)
        v1 = np.interp(t0 + chord_s, t, v)
        v0 = np.interp(t0, t, v)
        chord = v0 + (v1 - v0) * (t[m] - t0) / chord_s
        worst = max(worst, float(np.max(np.abs(v[m] - chord))))
    return {"chord_s": chord_s, "max_departure_nT": worst, "range_nT": float(np.ptp(v))}


def heading_error_table(
    crossovers: Any, values: ArrayLike, heading_deg: ArrayLike, line_id: ArrayLike
) -> dict:
    """Heading error from lines of several headings crossing at one place (module doc).

    The place is the densest cluster of crossings (the median position of the crossings within
    one line spacing of the crossing with most neighbours); every line crossing there gives its
    value (the mean over its crossings there) and heading.

    Returns
    -------
    dict
        ``centre_m`` [easting, northing], ``table`` (one record per heading bin: ``heading_deg``,
        ``error_nT``, ``lines``), ``peak_to_peak_nT``; or ``{"table": []}`` when fewer than
        ``MIN_HEADINGS`` headings cross at one place.
    """
    if crossovers.count == 0:
        return {"table": []}
    v = np.asarray(values, float)
    h = np.asarray(heading_deg, float)
    P = np.column_stack([crossovers.x_m, crossovers.y_m])
    d = np.hypot(*(P[:, None, :] - P[None, :, :]).transpose(2, 0, 1))
    radius = max(float(np.median(np.sort(d, axis=1)[:, 1])) * 3.0, 1.0) if len(P) > 1 else 1.0
    centre = P[np.argmax((d < radius).sum(axis=1))]
    near = np.hypot(*(P - centre).T) < radius
    rec: dict = {}
    va, vb = crossovers.values_at(v)
    for side, idx, val in (("a", crossovers.index_a, va), ("b", crossovers.index_b, vb)):
        lines = crossovers.line_a if side == "a" else crossovers.line_b
        for k in np.flatnonzero(near):
            hh = h[int(np.round(idx[k]))]
            rec.setdefault(int(lines[k]), []).append((val[k], hh))
    if not rec:
        return {"table": []}
    per_line = {}
    for k, r in rec.items():
        mean_heading = np.angle(np.mean(np.exp(1j * np.deg2rad([b for _, b in r]))))
        per_line[k] = (np.mean([a for a, _ in r]), np.rad2deg(mean_heading))
    mean = np.mean([a for a, _ in per_line.values()])
    bins: dict = {}
    for a, hh in per_line.values():
        b = float(np.mod(np.round(hh / HEADING_BIN_DEG) * HEADING_BIN_DEG, 360.0))
        bins.setdefault(b, []).append(a - mean)
    if len(bins) < MIN_HEADINGS:
        return {"table": []}
    table = [
        {"heading_deg": b, "error_nT": float(np.mean(e)), "lines": len(e)} for b, e in sorted(bins.items())
    ]
    errs = [r["error_nT"] for r in table]
    return {"centre_m": centre.tolist(), "radius_m": radius, "table": table,
            "peak_to_peak_nT": float(max(errs) - min(errs))}  # fmt: skip


def minimum_detectable_anomaly_nT(noise_nT: float, crossover_rms_nT: float | None = None) -> float:
    """``DETECTION_SIGMA x sqrt(sigma^2 + s_x^2 / 2)`` (module doc; s_x = 0 when None or NaN)."""
    sx = 0.0 if crossover_rms_nT is None or not np.isfinite(crossover_rms_nT) else crossover_rms_nT
    return float(DETECTION_SIGMA * np.sqrt(noise_nT**2 + 0.5 * sx**2))


def quality_control(
    columns: dict,
    level: str = "auto",
    noise_tolerance_nT: float = NOISE_TOLERANCE_NT,
    spike_sigma: float = SPIKE_SIGMA,
    chord_s: float = CHORD_S,
) -> tuple[dict, dict]:
    """All the tests of the module doc on a calibrated log (or merged logs).

    Parameters
    ----------
    columns : dict of arrays
        ``F_nT``, ``easting_m``, ``northing_m`` (or ``lat_deg``/``lon_deg``), optional
        ``time_s``, ``yaw_deg``, ``file_index``, ``F_ref_nT``, ``diurnal_nT``, ``line_id``/``is_tie``,
        ``current_port_A``/``current_stbd_A``.
    level : levelling model for the "after" crossover statistics (``asvsim.processing.leveling.CHOICES``).
    noise_tolerance_nT, spike_sigma, chord_s : float
        Line noise tolerance (on the normalised fourth difference), spike threshold, diurnal chord.

    Returns
    -------
    report : dict
        What ``qc.json`` holds: ``noise_nT``, ``normalised_d4_nT``, ``spikes``, ``diurnal``,
        ``crossovers`` (``count``, ``rms_before_nT``, ``rms_after_nT``, ...), ``lines``,
        ``heading_error``, ``minimum_detectable_anomaly_nT`` and the settings.
    flags : dict of arrays
        Per-sample columns: ``line_id``, ``is_tie``, ``qc_spike`` (0/1), ``qc_noisy_line`` (0/1),
        ``F_levelled_nT``.
    """
    from asvsim.processing.lines import line_summary, segment_lines, survey_positions

    if "F_nT" not in columns:
        raise LevellingError("quality control needs an F_nT column")
    xy, cols = survey_positions(columns)
    F = np.asarray(cols["F_nT"], float)
    n = F.size
    f = np.asarray(cols.get("file_index", np.zeros(n))).astype(int)
    t = np.asarray(cols["time_s"], float) if "time_s" in cols else None
    lines = segment_lines(xy, group=f, time_s=t, is_tie=cols.get("is_tie"))
    lid = lines["line_id"]
    # noise and spikes within each file (a difference across two files is no noise)
    spike = np.zeros(n, bool)
    d4_all = []
    for k in np.unique(f):
        m = np.flatnonzero(f == k)
        spike[m] = find_spikes(F[m], spike_sigma)
        d4_all.append(fourth_difference(F[m]))
    s_all = robust_std(np.concatenate(d4_all)) if d4_all else 0.0
    noise = float(s_all / np.sqrt(D4_VARIANCE_FACTOR))
    records = line_summary(xy, lines, t)
    noisy = np.zeros(n, bool)
    for r in records:
        m = lid == r["line_id"]
        q = noise_from_fourth_difference(F[m])
        r["noise_nT"] = q["sigma_nT"]
        r["normalised_d4_std_nT"] = q["normalised_d4_std_nT"]
        r["noise_flag"] = bool(q["normalised_d4_std_nT"] > noise_tolerance_nT)
        r["spikes"] = int(spike[m].sum())
        noisy[m] = r["noise_flag"]
    ref = np.asarray(cols["F_ref_nT"], float) if "F_ref_nT" in cols else np.full(n, float(np.median(F)))
    heading = np.asarray(cols["yaw_deg"], float) if "yaw_deg" in cols else lines["course_deg"]
    cur = None
    if "current_port_A" in cols and "current_stbd_A" in cols:
        cur = np.column_stack([cols["current_port_A"], cols["current_stbd_A"]])
    rep = level_survey(xy, F - ref, f, level, time_s=t, heading_deg=heading, lines=lines, currents_A=cur)
    level = rep.model
    x = rep.crossovers
    before, after = x.statistics(F - ref), x.statistics(rep.F_levelled_nT)
    xo = {
        "count": x.count,
        "rms_before_nT": before["rms_nT"],
        "rms_after_nT": after["rms_nT"],
        "mean_before_nT": before["mean_nT"],
        "mean_after_nT": after["mean_nT"],
        "max_abs_before_nT": before["max_abs_nT"],
        "max_abs_after_nT": after["max_abs_nT"],
        "noise_floor_nT": x.noise_floor_nT(noise),
        "level": level,
    }
    diurnal = {"source": None}
    if "diurnal_nT" in cols and t is not None:
        diurnal = {"source": "diurnal_nT", **diurnal_chord_range(t, cols["diurnal_nT"], chord_s)}
        diurnal["flag"] = bool(diurnal["max_departure_nT"] > DIURNAL_TOLERANCE_NT)
    report = {
        "noise_nT": noise,
        "normalised_d4_nT": float(s_all / D4_NORMALISATION),
        "noise_method": "robust std of the fourth difference / sqrt(70), per file, all samples",
        "spikes": {"count": int(spike.sum()), "threshold_sigma": spike_sigma},
        "diurnal": diurnal,
        "crossovers": xo,
        "lines": records,
        "heading_error": heading_error_table(x, F - ref, heading, lid),
        "minimum_detectable_anomaly_nT": minimum_detectable_anomaly_nT(noise, after["rms_nT"]),
        "settings": {
            "noise_tolerance_nT": noise_tolerance_nT,
            "chord_s": chord_s,
            "detection_sigma": DETECTION_SIGMA,
        },  # fmt: skip
    }
    flags = {
        "line_id": lid.astype(int),
        "is_tie": lines["is_tie"].astype(int),
        "qc_spike": spike.astype(int),
        "qc_noisy_line": noisy.astype(int),
        "F_levelled_nT": rep.F_levelled_nT + ref,
    }
    return report, flags


def read_logs(paths) -> dict[str, NDArray]:
    """The calibrated CSVs at ``paths`` merged into one set of columns for
    :func:`quality_control`: the columns every file has, and ``file_index`` (0, 1, ... per file).

    Raises
    ------
    LogFormatError
        One line naming the file: a folder, no F_nT, no positions (easting_m/northing_m or
        lat_deg/lon_deg), a position that is not a finite number.
    """
    from pathlib import Path

    from asvsim.data import read_table
    from asvsim.errors import LogFormatError

    parts = []
    for k, path in enumerate(paths):
        if Path(path).is_dir():
            raise LogFormatError(f"{path}: is a folder, expected a calibrated CSV")
        t = read_table(path, ("F_nT",))
        if not (("easting_m" in t and "northing_m" in t) or ("lat_deg" in t and "lon_deg" in t)):
            raise LogFormatError(f"{path}: missing column(s) easting_m, northing_m (or lat_deg, lon_deg)")
        for c in ("easting_m", "northing_m", "lat_deg", "lon_deg"):
            if c in t and not np.all(np.isfinite(t[c])):
                row = int(np.flatnonzero(~np.isfinite(t[c]))[0]) + 2
                raise LogFormatError(f"{path}: row {row}, column {c}: not a finite number")
        t["file_index"] = np.full(len(t["F_nT"]), float(k))
        parts.append(t)
    common = set.intersection(*(set(t) for t in parts))
    return {c: np.concatenate([t[c] for t in parts]) for c in parts[0] if c in common}


#: What :func:`write_qc` writes into a QC folder.
QC_FILES = ("qc.json", "qc_flags.csv")


def write_qc(folder, report: dict, flags: dict, cols: dict) -> list:
    """Write ``qc.json`` (``report``) and ``qc_flags.csv`` (per sample ``file_index``,
    ``time_s`` when present, and the ``flags`` of :func:`quality_control`) into ``folder``."""
    from pathlib import Path

    from asvsim.data import write_table
    from asvsim.io import write_json

    out = Path(folder)
    columns = {"file_index": np.asarray(cols["file_index"]).astype(int)}
    if "time_s" in cols:
        columns["time_s"] = cols["time_s"]
    columns.update(flags)
    write_json(out / QC_FILES[0], report)
    write_table(out / QC_FILES[1], columns)
    return [out / f for f in QC_FILES]
