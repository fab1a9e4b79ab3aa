"""Map grids, survey-line segmentation and the mapped-area mask.

Grid cells are centred on multiples of the resolution, so maps of one area made at one
resolution share their cells. The mapped-area mask keeps the cells whose centre lies
within ``mask_distance_m`` of the nearest track sample; by default that distance is
``MASK_SPACING_FACTOR`` (0.5) times the median line spacing, which covers everything
between adjacent lines and a half-spacing band outside the outer ones.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from asvsim.errors import MappingError
from asvsim.frames import wrap_angle
from asvsim.processing.lines import smooth_within_groups as _smooth_within_groups
from asvsim.processing.lines import smoothing_samples as _smoothing_samples

#: Default mask distance as a multiple of the median line spacing.
MASK_SPACING_FACTOR = 0.5
#: When no line spacing can be estimated, the mask distance is this fraction of the extent.
MASK_EXTENT_FRACTION = 0.1
#: Nice resolution steps (times a power of ten) and the target cell count along the
#: longer side when the resolution is automatic.
NICE_STEPS = (1.0, 2.0, 2.5, 5.0)
AUTO_CELLS_ALONG = 200
#: Most cells a map grid may have.
MAX_GRID_CELLS = 4_000_000
#: Line segmentation: course window along track (metres), heading change that starts a new
#: segment (degrees), a position jump (multiple of the median step) that starts one too,
#: and the shortest segment counted as a survey line (fraction of the longest one).
COURSE_WINDOW_M = 10.0
# positions are smoothed before courses are measured (asvsim.processing.lines.smoothing_samples)
TURN_THRESHOLD_DEG = 30.0
JUMP_FACTOR = 10.0
MIN_LINE_FRACTION = 0.2
#: Samples used to estimate the line spacing.
SPACING_SUBSET = 5000
# lines whose courses agree this closely (either direction) count as parallel
PARALLEL_TOLERANCE_DEG = 20.0


def auto_resolution_m(easting_m: ArrayLike, northing_m: ArrayLike) -> float:
    """A nice resolution giving about ``AUTO_CELLS_ALONG`` cells along the longer side."""
    span = max(float(np.ptp(easting_m)), float(np.ptp(northing_m)), 1.0)
    raw = span / AUTO_CELLS_ALONG
    p = 10.0 ** np.floor(np.log10(raw))
    for s in NICE_STEPS:
        if s * p >= raw:
            return float(s * p)
    return float(10 * p)


def make_grid(
    easting_m: ArrayLike, northing_m: ArrayLike, resolution_m: float, margin_m: float = 0.0
) -> tuple[NDArray, NDArray]:
    """Cell-centre coordinates covering the samples plus a margin.

    Parameters
    ----------
    easting_m, northing_m : array_like
        Sample positions (metres, UTM).
    resolution_m : float
        Cell size (metres, > 0).
    margin_m : float
        Extra border around the samples' bounding box (metres, >= 0).

    Returns
    -------
    easting_m, northing_m : ndarray
        1-D ascending cell-centre coordinates, multiples of ``resolution_m``.

    Raises
    ------
    MappingError
        Non-positive resolution, negative margin, or more than ``MAX_GRID_CELLS`` cells.
    """
    e, n = np.asarray(easting_m, float), np.asarray(northing_m, float)
    if not (np.isfinite(resolution_m) and resolution_m > 0):
        raise MappingError(f"resolution_m must be > 0, got {resolution_m}")
    if not (np.isfinite(margin_m) and margin_m >= 0):
        raise MappingError(f"margin_m must be >= 0, got {margin_m}")
    r = float(resolution_m)
    ge = np.arange(np.floor((e.min() - margin_m) / r), np.ceil((e.max() + margin_m) / r) + 1) * r
    gn = np.arange(np.floor((n.min() - margin_m) / r), np.ceil((n.max() + margin_m) / r) + 1) * r
    if ge.size * gn.size > MAX_GRID_CELLS:
        raise MappingError(
            f"a {r:g} m grid over this survey has {ge.size * gn.size} cells (> {MAX_GRID_CELLS}); "
            "use a coarser --resolution-m"
        )
    return ge, gn


def grid_points(easting_m: NDArray, northing_m: NDArray) -> NDArray:
    """(m, 2) array of all cell centres, northing-major (row = northing index)."""
    E, N = np.meshgrid(easting_m, northing_m)
    return np.column_stack([E.ravel(), N.ravel()])


def distance_to_track(grid_xy: NDArray, track_xy: NDArray) -> NDArray:
    """Distance (metres) from each point to the nearest track sample."""
    return cKDTree(np.asarray(track_xy, float)).query(np.asarray(grid_xy, float), k=1)[0]


def segment_lines(
    xy: ArrayLike,
    group: ArrayLike | None = None,
    course_window_m: float = COURSE_WINDOW_M,
    turn_threshold_deg: float = TURN_THRESHOLD_DEG,
) -> NDArray:
    """Split a track (samples in time order) into straight segments.

    A new segment starts where the group (file or given line id) changes, where the
    position jumps by more than ``JUMP_FACTOR`` median steps, and where the course (the
    direction over ``course_window_m`` of track centred on the sample) has turned by more
    than ``turn_threshold_deg`` from the course at the segment start. Turns therefore
    become a few short segments.

    Returns
    -------
    ndarray of int, shape (n,)
        Segment id of each sample, 0, 1, ...
    """
    xy = np.asarray(xy, float)
    n = len(xy)
    if n < 2:
        return np.zeros(n, int)
    g = np.zeros(n) if group is None else np.asarray(group, float)
    step = np.hypot(*np.diff(xy, axis=0).T)
    med = float(np.median(step[step > 0])) if np.any(step > 0) else 1.0
    brk = np.zeros(n, bool)
    brk[1:] = (np.diff(g) != 0) | (step > JUMP_FACTOR * med)
    xy = _smooth_within_groups(xy, np.cumsum(brk), _smoothing_samples(xy, course_window_m))
    step = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(np.where(brk[1:], 0.0, step))])
    lo = np.searchsorted(s, s - 0.5 * course_window_m, side="left")
    hi = np.searchsorted(s, s + 0.5 * course_window_m, side="right") - 1
    # keep the window inside the sample's own run of unbroken samples
    run = np.cumsum(brk)
    lo = np.where(run[lo] == run, lo, np.arange(n))
    hi = np.where(run[hi] == run, hi, np.arange(n))
    d = xy[hi] - xy[lo]
    course = np.arctan2(d[:, 0], d[:, 1])
    thr = np.deg2rad(turn_threshold_deg)
    ids = np.empty(n, int)
    cur, ref = 0, course[0]
    for i in range(n):
        if i and (brk[i] or abs(wrap_angle(course[i] - ref)) > thr):
            cur += 1
            ref = course[i]
        ids[i] = cur
    return ids


def survey_lines(xy: ArrayLike, segments: NDArray) -> NDArray:
    """Boolean mask of the samples on survey lines: segments at least
    ``MIN_LINE_FRACTION`` as long (in track length) as the longest one."""
    xy = np.asarray(xy, float)
    length = np.zeros(segments.max() + 1)
    if len(xy) > 1:
        step = np.hypot(*np.diff(xy, axis=0).T)
        same = segments[1:] == segments[:-1]
        np.add.at(length, segments[1:][same], step[same])
    keep = length >= MIN_LINE_FRACTION * max(length.max(), 1e-12)
    return keep[segments] & (length[segments] > 0)


def _segment_courses(xy: NDArray, segments: NDArray) -> NDArray:
    """Course (rad, of the end-to-end chord) of every segment id."""
    n_seg = segments.max() + 1
    first = np.full(n_seg, -1)
    last = np.zeros(n_seg, int)
    idx = np.arange(len(xy))
    first[segments[::-1]] = idx[::-1]
    last[segments] = idx
    d = xy[last] - xy[np.maximum(first, 0)]
    return np.arctan2(d[:, 0], d[:, 1])


def median_line_spacing_m(xy: ArrayLike, segments: NDArray, group: ArrayLike | None = None) -> float | None:
    """Median distance from survey-line samples to the nearest sample of another PARALLEL line.

    Only lines of the same group (file) whose courses agree within ``PARALLEL_TOLERANCE_DEG``
    (either way along) count: tie lines cross the survey lines and overlapping tracks of other
    files lie anywhere, so neither says how far apart a survey's lines are.

    Returns None when no two parallel lines exist.
    """
    xy = np.asarray(xy, float)
    g = np.zeros(len(xy)) if group is None else np.asarray(group, float)
    on = survey_lines(xy, segments)
    if not np.any(on):
        return None
    course = _segment_courses(xy, segments)
    stride = max(1, int(on.sum()) // SPACING_SUBSET)
    P, S, G = xy[on][::stride], segments[on][::stride], g[on][::stride]
    tol = np.deg2rad(PARALLEL_TOLERANCE_DEG)
    dists = []
    for sid in np.unique(S):
        here = S == sid
        # parallel or anti-parallel: the course difference folded to [0, pi/2]
        diff = np.abs(wrap_angle(course[S] - course[sid]))
        diff = np.minimum(diff, np.pi - diff)
        other = (S != sid) & (G == G[here][0]) & (diff < tol)
        if np.any(other):
            dists.append(cKDTree(P[other]).query(P[here])[0])
    if not dists:
        return None
    return float(np.median(np.concatenate(dists)))


def mapped_mask(distance_m: NDArray, mask_distance_m: float) -> NDArray:
    """int8 mask: 1 where a cell is within ``mask_distance_m`` of the track, else 0."""
    return (np.asarray(distance_m) <= mask_distance_m).astype(np.int8)


def default_mask_distance_m(line_spacing_m: float | None, extent_m: float, resolution_m: float) -> float:
    """``MASK_SPACING_FACTOR`` x line spacing, or ``MASK_EXTENT_FRACTION`` x extent without
    lines; never less than two cells."""
    base = MASK_SPACING_FACTOR * line_spacing_m if line_spacing_m else MASK_EXTENT_FRACTION * extent_m
    return float(max(base, 2.0 * resolution_m))


def course_over_ground_deg(xy: ArrayLike, group: ArrayLike | None = None) -> NDArray:
    """Course over ground of each sample, from its track's positions.

    Positions are smoothed over a quarter of a course window of travel within each group
    (file), as for the segmentation, and the course is the direction of the smoothed
    track's central difference within the group (one-sided at the group's first and last
    sample, so adjacent files never mix). It stands in for the heading when a log has
    none (it differs from the heading by the crab angle).

    Parameters
    ----------
    xy : array_like (n, 2)
        Sample positions (easting_m, northing_m), metres, in time order within each group.
    group : array_like (n,) or None
        Group (file or track) id of each sample; None is one group.

    Returns
    -------
    ndarray (n,)
        Course in degrees clockwise from grid north, in (-180, 180]; 0 for a group of a
        single sample.
    """
    xy = np.asarray(xy, float)
    n = len(xy)
    g = np.zeros(n) if group is None else np.asarray(group, float)
    if g.shape != (n,):
        raise MappingError(f"group must have one value per position ({n}), got shape {g.shape}")
    if n < 2:
        return np.zeros(n)
    sm = _smooth_within_groups(xy, g, _smoothing_samples(xy, COURSE_WINDOW_M))
    d = np.zeros_like(sm)
    for gid in np.unique(g):
        idx = np.flatnonzero(g == gid)
        if idx.size < 2:
            continue
        p = sm[idx]
        dg = np.empty_like(p)
        dg[1:-1] = p[2:] - p[:-2]
        dg[0], dg[-1] = p[1] - p[0], p[-1] - p[-2]
        d[idx] = dg
    return np.rad2deg(np.arctan2(d[:, 0], d[:, 1]))
