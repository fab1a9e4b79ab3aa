"""Crossovers: where two survey lines (or a line and a tie) cross, the classic x2sys way.

Each line (from :func:`asvsim.processing.lines.segment_lines`) becomes a polyline: its positions
are smoothed (as for the segmentation, so GNSS fix noise makes no zigzags that cross a line
several times) and decimated to vertices ``DECIMATE_M`` apart along the track. Every pair of
polyline segments of two different lines is intersected in the plane: with segments
``p + t (p' - p)`` and ``q + u (q' - q)``,

    t = ((q - p) x (q' - q)) / ((p' - p) x (q' - q)),   u = ((q - p) x (p' - p)) / ((p' - p) x (q' - q))

(``x`` the 2-D cross product); they cross when both lie in [0, 1). The crossing point's place
along each line is a fractional sample index (``i + t (i' - i)`` between the vertices'
samples), and a line's value there is the linear interpolation between its two bracketing
samples. Crossings at an angle under ``MIN_CROSSING_ANGLE_DEG`` are dropped (along nearly
parallel lines a position error of a decimetre moves the crossing by metres), and one pair of
lines keeps one crossing within ``DEDUPE_M``.

The crossover difference is ``value_a - value_b``, line a being the earlier sample of the two.
With white noise of standard deviation sigma on the samples, the interpolated value at
fraction f has variance ``sigma^2 ((1 - f)^2 + f^2)``, so the noise-only crossover RMS is
``sigma sqrt(mean over crossings of ((1 - f_a)^2 + f_a^2 + (1 - f_b)^2 + f_b^2))``
(:meth:`Crossovers.noise_floor_nT`; about 1.15 sigma for uniform fractions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from asvsim.errors import LogFormatError
from asvsim.processing.lines import (
    COURSE_CHORD_M,
    axis_difference_rad,
    smooth_within_groups,
    smoothing_samples,
)

#: Polyline vertex spacing along a line (metres): a few sample spacings of a craft at 1-2 m/s
#: and 10 Hz, short against the line, long against the decimetre fix noise left after smoothing.
DECIMATE_M = 2.0
#: Crossings at a smaller angle are dropped (degrees).
MIN_CROSSING_ANGLE_DEG = 30.0
#: One crossing per pair of lines within this distance (metres).
DEDUPE_M = 5.0


@dataclass(frozen=True)
class Crossovers:
    """Crossings of survey lines and the sample values there.

    Attributes
    ----------
    x_m, y_m : (m,) easting_m, northing_m of each crossing.
    line_a, line_b : (m,) line ids (line a holds the earlier sample).
    index_a, index_b : (m,) fractional sample index of the crossing on each line, into the
        sample arrays the crossovers were found on.
    angle_deg : (m,) crossing angle between the two lines' axes, in [MIN_CROSSING_ANGLE_DEG, 90].
    """

    x_m: NDArray
    y_m: NDArray
    line_a: NDArray
    line_b: NDArray
    index_a: NDArray
    index_b: NDArray
    angle_deg: NDArray

    @property
    def count(self) -> int:
        """Number of crossings."""
        return int(self.x_m.size)

    def values_at(self, values: ArrayLike) -> tuple[NDArray, NDArray]:
        """Per-sample ``values`` linearly interpolated at each crossing, on line a and line b."""
        v = np.asarray(values, float)
        return _interp(v, self.index_a), _interp(v, self.index_b)

    def differences(self, values: ArrayLike) -> NDArray:
        """Crossover differences ``value_a - value_b`` (nT) of the per-sample ``values``."""
        a, b = self.values_at(values)
        return a - b

    def statistics(self, values: ArrayLike) -> dict:
        """``count``, ``mean_nT``, ``rms_nT``, ``max_abs_nT`` and ``median_abs_nT`` of the
        crossover differences of ``values`` (NaN statistics without crossings)."""
        d = self.differences(values)
        if d.size == 0:
            nan = float("nan")
            return {"count": 0, "mean_nT": nan, "rms_nT": nan, "max_abs_nT": nan, "median_abs_nT": nan}
        return {
            "count": int(d.size),
            "mean_nT": float(np.mean(d)),
            "rms_nT": float(np.sqrt(np.mean(d**2))),
            "max_abs_nT": float(np.max(np.abs(d))),
            "median_abs_nT": float(np.median(np.abs(d))),
        }

    def rms_nT(self, values: ArrayLike) -> float:
        """RMS of the crossover differences of ``values`` (nT)."""
        return self.statistics(values)["rms_nT"]

    def noise_floor_nT(self, sigma_nT: float) -> float:
        """Expected crossover RMS (nT) of white sample noise of std ``sigma_nT`` alone (module doc)."""
        if self.count == 0:
            return float("nan")
        fa, fb = self.index_a % 1.0, self.index_b % 1.0
        g = (1 - fa) ** 2 + fa**2 + (1 - fb) ** 2 + fb**2
        return float(sigma_nT * np.sqrt(np.mean(g)))

    def subset(self, keep: ArrayLike) -> Crossovers:
        """The crossings where ``keep`` is true."""
        k = np.asarray(keep)
        return Crossovers(*(getattr(self, f)[k] for f in self.__dataclass_fields__))

    def to_dict(self) -> dict:
        """JSON-safe arrays."""
        return {f: getattr(self, f).tolist() for f in self.__dataclass_fields__}


def _interp(v: NDArray, index: NDArray) -> NDArray:
    if index.size == 0:
        return np.zeros(0)
    i0 = np.clip(np.floor(index).astype(int), 0, len(v) - 1)
    i1 = np.clip(i0 + 1, 0, len(v) - 1)
    f = index - np.floor(index)
    return (1.0 - f) * v[i0] + f * v[i1]


def _polylines(xy: NDArray, line_id: NDArray, decimate_m: float) -> tuple[NDArray, NDArray, NDArray]:
    """Vertices of every line: positions (smoothed), sample index and line id of each."""
    on = line_id >= 0
    sm = xy.copy()
    if on.sum() > 1:
        sm[on] = smooth_within_groups(xy[on], line_id[on], smoothing_samples(xy[on], COURSE_CHORD_M))
    P, I, L = [], [], []
    for k in np.unique(line_id[on]):
        idx = np.flatnonzero(line_id == k)
        if idx.size < 2:
            continue
        p = sm[idx]
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        marks = np.arange(0.0, s[-1], decimate_m)
        pick = np.unique(np.append(np.searchsorted(s, marks), idx.size - 1))
        P.append(p[pick])
        I.append(idx[pick])
        L.append(np.full(pick.size, k))
    if not P:
        return np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int)
    return np.vstack(P), np.concatenate(I), np.concatenate(L)


def find_crossovers(
    xy: ArrayLike,
    line_id: ArrayLike,
    decimate_m: float = DECIMATE_M,
    min_angle_deg: float = MIN_CROSSING_ANGLE_DEG,
    dedupe_m: float = DEDUPE_M,
) -> Crossovers:
    """Intersections of the survey lines in the plane (module doc).

    Parameters
    ----------
    xy : (n, 2) easting_m, northing_m of the samples in time order (all files merged).
    line_id : (n,) line id of each sample (-1 on turns), unique over the merged files, each
        line one contiguous run of samples.
    decimate_m, min_angle_deg, dedupe_m : float
        Vertex spacing, smallest crossing angle, one crossing per line pair within this.

    Returns
    -------
    Crossovers
    """
    xy = np.asarray(xy, float)
    lid = np.asarray(line_id).astype(int)
    if xy.ndim != 2 or xy.shape[1] != 2 or lid.shape != (len(xy),):
        raise LogFormatError(
            f"find_crossovers: xy must be (n, 2) and line_id (n,), got {xy.shape}, {lid.shape}"
        )
    P, I, L = _polylines(xy, lid, decimate_m)
    empty = Crossovers(*(np.zeros(0) for _ in range(7)))
    if len(P) < 4:
        return empty
    # segments: consecutive vertices of the same line
    same = L[1:] == L[:-1]
    s0, s1 = np.flatnonzero(same), np.flatnonzero(same) + 1
    p, r = P[s0], P[s1] - P[s0]
    seg_len = np.hypot(*r.T)
    mid = p + 0.5 * r
    pairs = cKDTree(mid).query_pairs(float(seg_len.max()) + 1e-9, output_type="ndarray")
    if pairs.size == 0:
        return empty
    a, b = pairs[:, 0], pairs[:, 1]
    a, b = a[L[s0[a]] != L[s0[b]]], b[L[s0[a]] != L[s0[b]]]
    cross = lambda u, v: u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]  # noqa: E731
    den = cross(r[a], r[b])
    qp = p[b] - p[a]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(qp, r[b]) / den
        u = cross(qp, r[a]) / den
    hit = (den != 0) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)
    a, b, t, u = a[hit], b[hit], t[hit], u[hit]
    ang = np.rad2deg(axis_difference_rad(np.arctan2(*r[a].T[::-1]), np.arctan2(*r[b].T[::-1])))
    ok = ang >= min_angle_deg
    a, b, t, u, ang = a[ok], b[ok], t[ok], u[ok], ang[ok]
    ia = I[s0[a]] + t * (I[s1[a]] - I[s0[a]])
    ib = I[s0[b]] + u * (I[s1[b]] - I[s0[b]])
    xyc = p[a] + t[:, None] * r[a]
    # line a holds the earlier sample
    swap = ib < ia
    ia, ib = np.where(swap, ib, ia), np.where(swap, ia, ib)
    la, lb = lid[np.floor(ia).astype(int)], lid[np.floor(ib).astype(int)]
    order = np.lexsort((ia, lb, la))
    keep = np.ones(order.size, bool)
    last: dict = {}
    for j, k in enumerate(order):
        key = (la[k], lb[k])
        if key in last and any(np.hypot(*(xyc[k] - xyc[m])) < dedupe_m for m in last[key]):
            keep[j] = False
            continue
        last.setdefault(key, []).append(k)
    o = np.sort(order[keep])
    return Crossovers(xyc[o, 0], xyc[o, 1], la[o], lb[o], ia[o], ib[o], ang[o])
