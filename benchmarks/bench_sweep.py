"""Sweep scaling: the same 200-run sweep with 2 local worker processes against 1, same run.

Grid: 10 heading_kp values x 5 cross-track gains x 4 seeds on scenarios/field_disturbed.toml,
each mission the whole 2.3 km survey by default (about 3700 s; --duration-s caps it). Short
missions make the fixed cost of starting each worker process (imports, numba cache) a large
part of the sweep: with 600 s missions the same machine measured 1.62x, with whole missions
1.85x. The benchmark takes about two minutes. Each worker count is timed --repeats times, alternating, and
the best time of each is compared. Every timing includes starting the worker processes, as a
user's sweep does. Each worker runs the kernel on one numba thread, so on a 2-core machine
the ideal ratio is 2; target >= 1.7x. Rows must be identical between the two runs. The
script also prints how many cores the workers actually got (their CPU seconds over the wall
time, local executor only): on a machine shared with other jobs 2 workers may not get 2 cores,
and the ratio can only be read against that.

The missions run on perfect navigation (true state, batched) by default; --navigation scenario
puts the EKF in the loop as `asvsim run` does for this sensor-equipped scenario (about 10x
slower per mission, and Python-bound, so it parallelises at least as well).

Run: .venv/bin/python benchmarks/bench_sweep.py [--duration-s S] [--executor local|dask]
     [--navigation perfect|scenario]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from asvsim.mission.scenario import Scenario
from asvsim.sweep import plan_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
TARGET_RATIO = 1.7


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--duration-s", type=float, default=None, help="mission length cap, s (default: the whole mission)"
    )
    ap.add_argument("--executor", default="local", choices=("local", "dask"))
    ap.add_argument(
        "--navigation",
        default="perfect",
        choices=("perfect", "scenario"),
        help="perfect: true-state loop, batched (default); scenario: the EKF in the loop",
    )
    ap.add_argument("--repeats", type=int, default=2, help="timings per worker count (best kept)")
    args = ap.parse_args()
    base = Scenario.load(ROOT / "scenarios" / "field_disturbed.toml")
    cap = {} if args.duration_s is None else {"scenario.max_duration_s": args.duration_s}
    scen = base.with_overrides(cap)
    length = "the whole mission" if args.duration_s is None else f"at most {args.duration_s:g} s"
    params = [
        ("control.heading_kp", [float(v) for v in np.linspace(200.0, 2000.0, 10)]),
        ("guidance.cross_track_gain_per_m", [0.1, 0.2, 0.4, 0.8, 1.6]),
    ]
    plan = plan_sweep(scen, params, n_seeds=4)
    assert len(plan.runs) == 200
    print(
        f"{len(plan.runs)} runs of {length}, "
        f"executor {args.executor}, navigation {args.navigation}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    times: dict[int, list[float]] = {1: [], 2: []}
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats):  # alternate 1, 2, 1, 2 ... so load drifts hit both alike
            for workers in (1, 2):
                cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                res = run_sweep(
                    plan,
                    Path(tmp) / f"w{workers}r{rep}",
                    args.executor,
                    workers=workers,
                    progress=False,
                    figures=False,
                    navigation=args.navigation,
                )
                wall = time.perf_counter() - t0
                cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
                times[workers].append(wall)
                rows.setdefault(workers, res.rows)
                assert res.rows == rows[workers]
                # CPU seconds of the (joined) worker processes over wall time: the cores they got
                print(
                    f"  {workers} worker(s): {wall:.2f} s, {len(res.rows) / wall:.1f} runs/s, "
                    f"{res.failed} failed, workers used {cpu / wall:.2f} cores on average"
                )
    assert rows[1] == rows[2], "rows differ between worker counts"
    best = {w: min(t) for w, t in times.items()}
    ratio = best[1] / best[2]
    print(
        f"speed-up 2 workers vs 1 (best of {args.repeats} each): {ratio:.2f}x (target >= {TARGET_RATIO}x) "
        f"{'PASS' if ratio >= TARGET_RATIO else 'BELOW TARGET'}; rows identical; "
        f"load average now {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
