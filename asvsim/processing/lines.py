"""Segmentation of a survey track into straight lines, ties and turns.

The rule (docs/processing.md, "Lines and ties"):

1. The track breaks where the file (``group``) changes, where the position jumps by more than
   ``JUMP_FACTOR`` median steps, and where the time jumps by more than ``GAP_FACTOR`` median
   sampling intervals. Each unbroken run is handled on its own.
2. Positions are smoothed by a centred running mean over ``SMOOTH_WINDOW_FRACTION`` of the
   course chord of travel (GNSS fix noise of decimetres at 10 Hz dwarfs the centimetres a
   craft moves between fixes), and the course over ground of sample i is the direction of the
   chord of the smoothed track from ``s_i - L/2`` to ``s_i + L/2`` (s the distance along the
   track, L = ``course_chord_m``), clockwise from grid north.
3. Walking along the run, a candidate line grows while each course stays within
   ``course_tolerance_deg`` of the candidate's running mean course (the circular mean of
   its samples so far); a sample beyond it closes the candidate and starts a new one.
4. Candidates at least ``min_line_length_m`` long (along the track) are lines
   (``segment = "line"``, ``line_id`` 0, 1, ... in time order); the rest are turns
   (``segment = "turn"``, ``line_id = -1``).
5. The dominant line direction is the length-weighted axial mean of the lines' courses
   (courses doubled, averaged as unit vectors, halved: a line and its reciprocal agree). A
   line is a tie (``is_tie = 1``) when its axis is more than ``tie_angle_deg`` from the
   dominant axis, so roughly perpendicular; an ``is_tie`` column given with the samples (a
   plan that marks its tie lines) overrides the rule, line by line (majority of its samples).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import LogFormatError
from asvsim.frames import wrap_angle

#: Course chord (metres of travel) over which the course over ground is measured: long enough
#: that decimetre GNSS noise moves it by well under a degree, short against survey lines.
COURSE_CHORD_M = 10.0
#: Positions are smoothed over this fraction of the course chord of travel, at most
#: ``MAX_SMOOTH_SAMPLES`` samples; the true step is measured over ``SPEED_LAG`` samples
#: (a net displacement that fix noise cannot inflate).
SMOOTH_WINDOW_FRACTION = 0.25
MAX_SMOOTH_SAMPLES = 51
SPEED_LAG = 50
#: A line ends where the course leaves its running mean by more than this (degrees): the
#: cross-track wander of a tracking controller stays within a few degrees, a turn leaves it.
COURSE_TOLERANCE_DEG = 15.0
#: Shortest straight run counted as a line (metres along track).
MIN_LINE_LENGTH_M = 25.0
#: A line whose axis is further than this from the dominant axis is a tie (degrees; 45 is
#: "closer to perpendicular than to parallel").
TIE_ANGLE_DEG = 45.0
#: A position step larger than this many median steps, or a time step larger than this many
#: median intervals, breaks the track.
JUMP_FACTOR = 10.0
GAP_FACTOR = 10.0
#: The values of the ``segment`` column.
LINE, TURN = "line", "turn"


def smoothing_samples(xy: NDArray, chord_m: float) -> int:
    """Samples spanning ``SMOOTH_WINDOW_FRACTION`` of ``chord_m`` of true travel.

    The true step is the median net displacement over ``SPEED_LAG`` samples divided by the
    lag, which fix noise cannot inflate the way it inflates sample-to-sample steps.
    """
    xy = np.asarray(xy, float)
    lag = min(SPEED_LAG, len(xy) - 1)
    if lag < 1:
        return 1
    true_step = float(np.median(np.hypot(*(xy[lag:] - xy[:-lag]).T))) / lag
    if true_step <= 0:
        return 1
    return int(np.clip(np.floor(SMOOTH_WINDOW_FRACTION * chord_m / true_step), 1, MAX_SMOOTH_SAMPLES))


def smooth_within_groups(xy: NDArray, group: NDArray, samples: int) -> NDArray:
    """Centred running mean of the positions over ``samples`` samples, within each group
    (the window shrinks at a group's ends)."""
    xy = np.asarray(xy, float)
    out = np.empty_like(xy)
    half = samples // 2
    for gid in np.unique(group):
        idx = np.flatnonzero(group == gid)
        p = xy[idx]
        c = np.vstack([np.zeros((1, 2)), np.cumsum(p, axis=0)])
        lo = np.clip(np.arange(len(p)) - half, 0, len(p))
        hi = np.clip(np.arange(len(p)) + half + 1, 0, len(p))
        out[idx] = (c[hi] - c[lo]) / (hi - lo)[:, None]
    return out


def _breaks(xy: NDArray, group: NDArray, time_s: NDArray | None) -> NDArray:
    """Run id of each sample: a new run at a group change, a position jump or a time gap."""
    n = len(xy)
    brk = np.zeros(n, bool)
    if n < 2:
        return np.zeros(n, int)
    step = np.hypot(*np.diff(xy, axis=0).T)
    med = float(np.median(step[step > 0])) if np.any(step > 0) else 1.0
    brk[1:] = (np.diff(group) != 0) | (step > JUMP_FACTOR * med)
    if time_s is not None:
        dt = np.diff(time_s)
        same = ~brk[1:]
        med_dt = float(np.median(dt[same & (dt > 0)])) if np.any(same & (dt > 0)) else 0.0
        if med_dt > 0:
            brk[1:] |= dt > GAP_FACTOR * med_dt
    return np.cumsum(brk)


def track_course_rad(
    xy: ArrayLike, run: ArrayLike | None = None, chord_m: float = COURSE_CHORD_M
) -> tuple[NDArray, NDArray]:
    """Course over ground (rad, clockwise from grid north) and distance along the smoothed
    track (m) of each sample, within each run (step 2 of the module doc).

    Parameters
    ----------
    xy : (n, 2) easting_m, northing_m in time order.
    run : (n,) run (file or unbroken piece) id of each sample; None is one run.
    chord_m : course chord length (metres of travel).
    """
    xy = np.asarray(xy, float)
    n = len(xy)
    run = np.zeros(n, int) if run is None else np.asarray(run)
    if n < 2:
        return np.zeros(n), np.zeros(n)
    sm = smooth_within_groups(xy, run, smoothing_samples(xy, chord_m))
    step = np.hypot(*np.diff(sm, axis=0).T)
    new = np.concatenate([[True], run[1:] != run[:-1]])
    s = np.concatenate([[0.0], np.cumsum(np.where(new[1:], 0.0, step))])
    lo = np.searchsorted(s, s - 0.5 * chord_m, side="left")
    hi = np.searchsorted(s, s + 0.5 * chord_m, side="right") - 1
    idx = np.arange(n)
    lo = np.where(run[lo] == run, lo, idx)
    hi = np.where(run[np.clip(hi, 0, n - 1)] == run, np.clip(hi, 0, n - 1), idx)
    # a run's first samples have no chord behind them: fall back to the next sample's chord
    d = sm[hi] - sm[lo]
    course = np.arctan2(d[:, 0], d[:, 1])
    return course, s


def _grow_lines(course: NDArray, run: NDArray, tol_rad: float) -> NDArray:
    """Candidate id of each sample (step 3): a run of courses within ``tol_rad`` of the
    candidate's running circular mean."""
    n = len(course)
    cand = np.empty(n, int)
    cur = 0
    cs, sn = np.cos(course), np.sin(course)
    sc = ss = 0.0
    for i in range(n):
        if i and run[i] != run[i - 1]:
            cur, sc, ss = cur + 1, 0.0, 0.0
        elif i and abs(wrap_angle(course[i] - np.arctan2(ss, sc))) > tol_rad:
            cur, sc, ss = cur + 1, 0.0, 0.0
        sc += cs[i]
        ss += sn[i]
        cand[i] = cur
    return cand


def _axial_mean(angle: NDArray, weight: NDArray) -> float:
    """Weighted mean axis (rad, in [0, pi)) of directions taken modulo pi."""
    z = np.sum(weight * np.exp(2j * angle))
    return float(np.mod(0.5 * np.angle(z), np.pi))


def axis_difference_rad(a: ArrayLike, b: ArrayLike) -> NDArray:
    """Angle between two axes (directions modulo pi), in [0, pi/2]."""
    d = np.abs(wrap_angle(np.asarray(a, float) - np.asarray(b, float)))
    return np.minimum(d, np.pi - d)


def survey_positions(data: Any) -> tuple[NDArray, dict]:
    """(xy, columns) from a table, a dict of columns or an (n, 2) array."""
    if isinstance(data, np.ndarray) or isinstance(data, (list, tuple)):
        xy = np.asarray(data, float)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise LogFormatError(
                f"positions must be an (n, 2) array of easting_m, northing_m, got {xy.shape}"
            )
        return xy, {}
    cols = data.columns if hasattr(data, "columns") else data
    if "easting_m" in cols and "northing_m" in cols:
        xy = np.column_stack([np.asarray(cols["easting_m"], float), np.asarray(cols["northing_m"], float)])
    elif "lat_deg" in cols and "lon_deg" in cols:
        from asvsim.geo import UTMProjection

        utm = UTMProjection.for_points(cols["lat_deg"], cols["lon_deg"])
        xy = np.column_stack(utm.forward(cols["lat_deg"], cols["lon_deg"]))
    else:
        raise LogFormatError("segment_lines: needs easting_m/northing_m or lat_deg/lon_deg columns")
    return xy, cols


def segment_lines(
    data: Any,
    group: ArrayLike | None = None,
    time_s: ArrayLike | None = None,
    is_tie: ArrayLike | None = None,
    course_chord_m: float = COURSE_CHORD_M,
    course_tolerance_deg: float = COURSE_TOLERANCE_DEG,
    min_line_length_m: float = MIN_LINE_LENGTH_M,
    tie_angle_deg: float = TIE_ANGLE_DEG,
) -> dict[str, NDArray]:
    """Segment a survey into straight lines, ties and turns (the rule of the module doc).

    Parameters
    ----------
    data : Table, dict of columns, or (n, 2) array
        Samples in time order: columns ``easting_m``/``northing_m`` (UTM, metres) or
        ``lat_deg``/``lon_deg`` (projected to the UTM zone of their centre); optional
        ``file_index`` (group), ``time_s`` and ``is_tie`` columns are used when the matching
        argument is None. An array is the (n, 2) easting_m, northing_m.
    group : (n,) array, optional
        File (or track) id of each sample; a line never spans two groups.
    time_s : (n,) array, optional
        Sample times (s); a gap of more than ``GAP_FACTOR`` median intervals breaks a line.
    is_tie : (n,) array of 0/1, optional
        Tie marks from the plan; overrides the direction rule line by line.
    course_chord_m, course_tolerance_deg, min_line_length_m, tie_angle_deg : float
        The rule's parameters (module constants of the same names in capitals).

    Returns
    -------
    dict of ndarray
        ``line_id`` (int, -1 on turns), ``is_tie`` (int 0/1, 0 on turns), ``segment``
        ("line"/"turn") and ``course_deg`` (the course over ground of step 2, degrees
        clockwise from grid north, in [-180, 180)), one value per sample.
    """
    xy, cols = survey_positions(data)
    n = len(xy)
    if group is None and "file_index" in cols:
        group = cols["file_index"]
    if time_s is None and "time_s" in cols:
        time_s = cols["time_s"]
    if is_tie is None and "is_tie" in cols:
        is_tie = cols["is_tie"]
    g = np.zeros(n) if group is None else np.asarray(group, float)
    t = None if time_s is None else np.asarray(time_s, float)
    for name, v in (("group", g), ("time_s", t), ("is_tie", is_tie)):
        if v is not None and np.shape(v) != (n,):
            raise LogFormatError(
                f"segment_lines: {name} must have one value per sample ({n}), got {np.shape(v)}"
            )
    line_id = np.full(n, -1, int)
    tie = np.zeros(n, int)
    if n < 2:
        return {"line_id": line_id, "is_tie": tie, "segment": np.full(n, TURN), "course_deg": np.zeros(n)}
    run = _breaks(xy, g, t)
    course, s = track_course_rad(xy, run, course_chord_m)
    cand = _grow_lines(course, run, np.deg2rad(course_tolerance_deg))
    # candidate length along the smoothed track
    first = np.searchsorted(cand, np.arange(cand.max() + 1), side="left")
    last = np.searchsorted(cand, np.arange(cand.max() + 1), side="right") - 1
    length = s[last] - s[first]
    is_line = length >= min_line_length_m
    new_id = np.cumsum(is_line) - 1
    line_id = np.where(is_line[cand], new_id[cand], -1)
    n_lines = int(is_line.sum())
    if n_lines:
        # line course: the circular mean of its samples' courses
        z = np.zeros(n_lines, complex)
        on = line_id >= 0
        np.add.at(z, line_id[on], np.exp(1j * course[on]))
        line_course = np.angle(z)
        dominant = _axial_mean(line_course, length[is_line])
        tie_line = axis_difference_rad(line_course, dominant) > np.deg2rad(tie_angle_deg)
        if is_tie is not None:
            marks = np.zeros(n_lines)
            np.add.at(marks, line_id[on], np.asarray(is_tie, float)[on])
            counts = np.bincount(line_id[on], minlength=n_lines)
            tie_line = marks > 0.5 * counts
        tie = np.where(on, tie_line[np.maximum(line_id, 0)].astype(int), 0)
    segment = np.where(line_id >= 0, LINE, TURN)
    return {
        "line_id": line_id,
        "is_tie": tie,
        "segment": segment,
        "course_deg": np.rad2deg(wrap_angle(course)),
    }


def line_summary(xy: ArrayLike, columns: dict, time_s: ArrayLike | None = None) -> list[dict]:
    """One record per line of :func:`segment_lines`' output: ``line_id``, ``is_tie``,
    ``samples``, ``length_m`` (end to end), ``course_deg`` (circular mean) and, with times,
    ``start_time_s``/``end_time_s``."""
    xy = np.asarray(xy, float)
    lid = np.asarray(columns["line_id"])
    out = []
    for k in np.unique(lid[lid >= 0]):
        idx = np.flatnonzero(lid == k)
        c = np.deg2rad(np.asarray(columns["course_deg"])[idx])
        rec = {
            "line_id": int(k),
            "is_tie": int(columns["is_tie"][idx[0]]),
            "samples": int(idx.size),
            "length_m": float(np.hypot(*(xy[idx[-1]] - xy[idx[0]]))),
            "course_deg": float(np.rad2deg(np.angle(np.mean(np.exp(1j * c))))),
        }
        if time_s is not None:
            rec["start_time_s"] = float(np.asarray(time_s)[idx[0]])
            rec["end_time_s"] = float(np.asarray(time_s)[idx[-1]])
        out.append(rec)
    return out
