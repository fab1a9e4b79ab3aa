"""Field benchmarks: vectorised dipole superposition against a naive Python loop.

Run: ``.venv/bin/python benchmarks/bench_field.py``. Prints wall times and ratios against
baselines measured in the same process (never absolute pass/fail in the unit tests).

``bench_dipoles`` times 100 dipoles at 1e5 points (target < 0.5 s) and a per-point,
per-dipole pure-Python loop on a small subset, scaled to the full size. Other timings
(random field, truth grid) are printed for information. The lead adds the full-loop
timing of issue 3 (jangseong_5 with sensors and EKF) beside these.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from asvsim.field import MagneticWorld, RandomField, dipole_field
from asvsim.geo import LocalFrame, UTMProjection

#: Target wall time of 100 dipoles at 1e5 points (issue 3).
DIPOLE_TARGET_S = 0.5
#: mu0 / (4 pi) in nT m / A.
MU0_4PI_NT = 100.0


def _best_of(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def naive_dipole_field(positions, moments, points) -> np.ndarray:
    """Baseline: a per-point, per-dipole pure-Python loop of the analytic formula."""
    out = np.zeros((len(points), 3))
    pos = positions.tolist()
    mom = moments.tolist()
    for i, (px, py, pz) in enumerate(points.tolist()):
        bx = by = bz = 0.0
        for (qx, qy, qz), (mx, my, mz) in zip(pos, mom, strict=True):
            dx, dy, dz = px - qx, py - qy, pz - qz
            r2 = dx * dx + dy * dy + dz * dz
            r = math.sqrt(r2)
            ir3 = 1.0 / (r2 * r)
            a = 3.0 * (mx * dx + my * dy + mz * dz) / r2
            bx += (a * dx - mx) * ir3
            by += (a * dy - my) * ir3
            bz += (a * dz - mz) * ir3
        out[i] = (bx, by, bz)
    return out * MU0_4PI_NT


def bench_dipoles(
    n_dipoles: int = 100,
    n_points: int = 100_000,
    n_naive: int = 1000,
    repeats: int = 3,
    seed: int = 0,
) -> dict[str, float]:
    """Time the vectorised dipole field and a naive loop (scaled) in the same run.

    Returns
    -------
    dict
        ``vectorised_s`` (best of ``repeats``), ``naive_scaled_s`` (naive loop time on
        ``n_naive`` points times ``n_points / n_naive``), ``speedup`` and
        ``max_abs_diff_nT`` between the two on the subset.
    """
    rng = np.random.default_rng(seed)
    positions = np.column_stack(
        [
            rng.uniform(-1000, 1000, n_dipoles),
            rng.uniform(-1000, 1000, n_dipoles),
            rng.uniform(5, 50, n_dipoles),
        ]
    )
    moments = rng.normal(0.0, 1e3, (n_dipoles, 3))
    points = np.column_stack(
        [
            rng.uniform(-1000, 1000, n_points),
            rng.uniform(-1000, 1000, n_points),
            np.full(n_points, 0.5),
        ]
    )
    vec_s = _best_of(lambda: dipole_field(positions, moments, points), repeats)
    sub = points[:n_naive]
    t0 = time.perf_counter()
    naive = naive_dipole_field(positions, moments, sub)
    naive_s = (time.perf_counter() - t0) * n_points / n_naive
    diff = float(np.abs(naive - dipole_field(positions, moments, sub)).max())
    return {
        "vectorised_s": vec_s,
        "naive_scaled_s": naive_s,
        "speedup": naive_s / vec_s,
        "max_abs_diff_nT": diff,
    }


def bench_random_field(n_points: int = 100_000, n_modes: int = 400, repeats: int = 2) -> dict[str, float]:
    """Time a random geology field (n_modes spectral modes) at n_points points."""
    rf = RandomField(30.0, 150.0, 3.0, 20.0, 3000.0, n_modes=n_modes, seed=1)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-1500, 1500, (n_points, 2)), np.full(n_points, 0.5)])
    return {"random_field_s": _best_of(lambda: rf.field_ned(pts), repeats)}


def bench_truth_grid(n_side: int = 200) -> dict[str, float]:
    """Time a truth grid of n_side^2 cells with dipoles, a prism and a random field."""
    frame = LocalFrame(35.30, 126.80, 0.0)
    cfg = {
        "date": "2026-05-01",
        "dipoles": [
            {"position_m": [float(k) * 50, 0.0, 10.0], "moment_Am2": [0.0, 0.0, 1e3]} for k in range(20)
        ],
        "prisms": [
            {
                "north_m": [0, 50],
                "east_m": [0, 50],
                "down_m": [30, 60],
                "magnetization_Am": [0, 0, 1],
            }
        ],
        "random_field": {"amplitude_nT": 20.0, "correlation_length_m": 100.0, "depth_m": 25.0},
    }
    world = MagneticWorld.from_config(cfg, frame, np.random.default_rng(0))
    utm = UTMProjection.for_points(frame.lat0_deg, frame.lon0_deg)
    e0, n0 = utm.forward(frame.lat0_deg, frame.lon0_deg)
    axis = np.linspace(-1000.0, 1000.0, n_side)
    t0 = time.perf_counter()
    world.truth_grid(e0 + axis, n0 + axis, utm, 0.5)
    return {"truth_grid_s": time.perf_counter() - t0, "truth_grid_cells": float(n_side * n_side)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=100_000)
    p.add_argument("--dipoles", type=int, default=100)
    args = p.parse_args()
    d = bench_dipoles(args.dipoles, args.points)
    print(f"dipoles: {args.dipoles} dipoles x {args.points} points")
    print(
        f"  vectorised           {d['vectorised_s']:.3f} s  (target < {DIPOLE_TARGET_S} s: "
        f"{'met' if d['vectorised_s'] < DIPOLE_TARGET_S else 'MISSED'})"
    )
    print(f"  naive loop (scaled)  {d['naive_scaled_s']:.2f} s")
    print(f"  ratio naive/vector   {d['speedup']:.0f}x   (max |diff| {d['max_abs_diff_nT']:.2e} nT)")
    r = bench_random_field(args.points)
    print(f"random field: 400 modes x {args.points} points  {r['random_field_s']:.3f} s")
    g = bench_truth_grid()
    print(
        f"truth grid: {g['truth_grid_cells']:.0f} cells (20 dipoles, prism, random field)  "
        f"{g['truth_grid_s']:.3f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
