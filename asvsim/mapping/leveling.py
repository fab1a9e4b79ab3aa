"""Crossover levelling of merged tracks: one constant offset per track, from where they cross.

Tracks calibrated one by one each absorb the mean anomaly under their own path into their
hard-iron estimate (a uniform offset is unobservable to a calibration), and real logs add
diurnal drift and day-to-day sensor changes; merged as they are, they disagree by several nT
where they cross, and a gridder reads the steps as structure. Levelling estimates per-track
offsets o_k from the crossover differences and removes them:

    F_a(x) - o_a = F_b(x) - o_b   at every crossover point x of tracks a and b

For each pair of tracks with samples within ``radius_m`` of each other, the median of the
differences (robust to the few samples near sharp anomalies) gives one equation
o_a - o_b = d_ab, weighted by the square root of the number of crossing samples; the offsets
are the weighted least-squares solution with zero mean over each connected group of tracks
(the common level stays that of the inputs: levelling cannot observe it either).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

CROSSOVER_RADIUS_M = 1.5
MIN_CROSSOVER_SAMPLES = 5


@dataclass(frozen=True)
class Leveling:
    """Per-track offsets (nT) and the crossover statistics behind them.

    Attributes
    ----------
    offsets_nT : (K,) offset of each track, to be subtracted.
    pairs : list of (a, b, median difference nT, samples) per crossing pair of tracks.
    rms_before_nT, rms_after_nT : RMS of the crossover differences before and after.
    """

    offsets_nT: NDArray
    pairs: list
    rms_before_nT: float
    rms_after_nT: float

    def to_dict(self) -> dict:
        """JSON-safe summary."""
        return {
            "offsets_nT": self.offsets_nT.tolist(),
            "crossing_pairs": [
                {"a": int(a), "b": int(b), "median_difference_nT": float(d), "samples": int(c)}
                for a, b, d, c in self.pairs
            ],
            "crossover_rms_before_nT": self.rms_before_nT,
            "crossover_rms_after_nT": self.rms_after_nT,
        }


def crossover_leveling(
    xy: ArrayLike, values: ArrayLike, track: ArrayLike, radius_m: float = CROSSOVER_RADIUS_M
) -> Leveling:
    """Estimate per-track offsets from crossovers (see the module doc).

    Parameters
    ----------
    xy : (n, 2) sample positions in metres (UTM).
    values : (n,) the quantity to level (F or its anomaly, nT).
    track : (n,) integer track id of each sample, 0..K-1.
    radius_m : samples of two tracks closer than this count as a crossover.

    Returns
    -------
    Leveling
    """
    xy = np.asarray(xy, float)
    v = np.asarray(values, float)
    tid = np.asarray(track).astype(int)
    K = int(tid.max()) + 1 if tid.size else 0
    trees = {k: cKDTree(xy[tid == k]) for k in range(K) if np.any(tid == k)}
    vals = {k: v[tid == k] for k in trees}
    pairs, rows, rhs, w, all_d = [], [], [], [], []
    for a in trees:
        for b in trees:
            if b <= a:
                continue
            d, j = trees[b].query(trees[a].data, distance_upper_bound=radius_m)
            hit = np.isfinite(d)
            if hit.sum() < MIN_CROSSOVER_SAMPLES:
                continue
            diff = vals[a][hit] - vals[b][j[hit]]
            med = float(np.median(diff))
            pairs.append((a, b, med, int(hit.sum())))
            row = np.zeros(K)
            row[a], row[b] = 1.0, -1.0
            rows.append(row)
            rhs.append(med)
            w.append(np.sqrt(hit.sum()))
            all_d.append((a, b, diff))
    offsets = np.zeros(K)
    if rows:
        A = np.asarray(rows) * np.asarray(w)[:, None]
        y = np.asarray(rhs) * np.asarray(w)
        # zero mean within each connected component of the crossing graph
        comp = _components(K, [(a, b) for a, b, _, _ in pairs])
        for c in np.unique(comp):
            row = (comp == c).astype(float)
            A = np.vstack([A, row * A.max()])
            y = np.append(y, 0.0)
        offsets = np.linalg.lstsq(A, y, rcond=None)[0]
    before = np.concatenate([d for _, _, d in all_d]) if all_d else np.zeros(0)
    after = np.concatenate([d - (offsets[a] - offsets[b]) for a, b, d in all_d]) if all_d else np.zeros(0)
    rms = lambda x: float(np.sqrt(np.mean(x**2))) if x.size else float("nan")  # noqa: E731
    return Leveling(offsets, pairs, rms(before), rms(after))


def _components(K: int, edges: list) -> NDArray:
    comp = np.arange(K)

    def find(i: int) -> int:
        while comp[i] != i:
            comp[i] = comp[comp[i]]
            i = comp[i]
        return i

    for a, b in edges:
        ra, rb = find(a), find(b)
        if ra != rb:
            comp[rb] = ra
    return np.array([find(i) for i in range(K)])
