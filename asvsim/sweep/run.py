"""Running (or resuming) a planned sweep on an executor, writing rows as tasks finish.

Run i has its own seed (``scenario seed + j`` for seed slot j) and nothing else varies, so a
sweep's rows do not depend on the executor, the worker count or how runs are grouped into
tasks. A run that raises is recorded with its error and the sweep goes on. ``sweep.csv`` is
rewritten atomically as tasks finish, so an interrupted sweep keeps what it did; running the
same sweep again skips the rows that finished without error and retries the rest.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from asvsim.errors import SweepError
from asvsim.io import write_json
from asvsim.sweep.executors import EXECUTORS
from asvsim.sweep.figures import SUMMARY_FIGURE, summary_figure
from asvsim.sweep.missions import THREADS_PER_TASK, check_navigation_mode, one_line_error, run_task
from asvsim.sweep.output import MANIFEST, SWEEP_CSV, existing_rows, row_text, write_rows
from asvsim.sweep.plan import SweepPlan, group_runs

MAX_RUNS_PER_TASK = 16
TASKS_PER_WORKER = 4  # aim for this many tasks per worker (load balance vs batching)
SAVE_INTERVAL_S = 2.0  # at most one rewrite of sweep.csv per interval while running


@dataclass
class SweepResult:
    """What a sweep did: rows (text, in run order), counts and the files written."""

    rows: list
    ran: int
    skipped: int
    failed: int
    paths: list


def run_sweep(
    plan: SweepPlan,
    out_dir: str | Path,
    executor: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    runs_per_task: int | None = None,
    progress: bool = True,
    figures: bool = True,
    navigation: str = "scenario",
) -> SweepResult:
    """Run (or resume) a planned sweep and write sweep.csv, sweep.json and the summary figure.

    Parameters
    ----------
    plan : SweepPlan
    out_dir : path
        Output folder; rows already there (same scenario and keys) that finished without an
        error are kept and not run again.
    executor : str
        A key of :data:`EXECUTORS`.
    workers : int, optional
        Worker processes (default: the CPU count); ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``).
    runs_per_task : int, optional
        Missions batched per task (default: enough for about TASKS_PER_WORKER tasks per worker,
        at most MAX_RUNS_PER_TASK).
    progress : bool
        Show a tqdm progress bar on stderr.
    figures : bool
        Write figures/sweep_summary.png.
    navigation : str
        ``scenario`` (as `asvsim run`: the EKF in the loop for sensor-equipped scenarios) or
        ``perfect`` (true state, every task one batch: much faster); see :func:`run_missions`.

    Returns
    -------
    SweepResult
    """
    if executor not in EXECUTORS:
        raise SweepError(f"--executor {executor!r}: allowed {', '.join(EXECUTORS)}")
    check_navigation_mode(navigation)
    out = Path(out_dir)
    workers = max(1, int(workers or os.cpu_count() or 1))
    old = existing_rows(plan, out, navigation)
    runs = plan.runs
    done: dict[int, dict[str, str]] = {}
    for r in runs:
        row = old.get(plan.row_key(r))
        if row is not None and not row["error"]:
            done[r.index] = row
    todo = [r for r in runs if r.index not in done]
    current_keys = {plan.row_key(r) for r in runs}
    foreign = [row for key, row in old.items() if key not in current_keys]  # other grids: kept
    skipped = len(done)
    if runs_per_task is None:
        runs_per_task = max(1, min(MAX_RUNS_PER_TASK, math.ceil(len(todo) / (workers * TASKS_PER_WORKER))))
    manifest = {
        "scenario": plan.base.where,
        "scenario_sha256": plan.fingerprint(),
        "keys": list(plan.keys),
        "points": [list(p) for p in plan.labels],
        "navigation": navigation,
        "seeds_per_point": plan.n_seeds,
    }

    def ordered() -> list[dict[str, str]]:
        return [done[i] for i in sorted(done)] + foreign

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(runs), initial=skipped, unit="run", desc="sweep", file=sys.stderr)
    failed = 0
    started = not todo  # nothing is written until the executor is up (a failed start leaves DIR as it was)
    try:
        if todo:
            tasks = group_runs(plan, todo, runs_per_task)
            with EXECUTORS[executor](workers, scheduler) as (submit, as_completed):
                started = True
                write_json(out / MANIFEST, manifest)
                futures = {
                    submit(
                        run_task,
                        [plan.points[r.point] for r in t],
                        [r.seed for r in t],
                        THREADS_PER_TASK,
                        navigation,
                    ): t
                    for t in tasks
                }
                last_save = time.monotonic()
                for fut in as_completed(list(futures)):
                    task = futures[fut]
                    try:
                        results = fut.result()
                    except Exception as exc:  # noqa: BLE001 - a lost worker: record and go on
                        results = [{"completed": False, "error": one_line_error(exc)}] * len(task)
                    for r, res in zip(task, results, strict=True):
                        done[r.index] = row_text(plan, r, res)
                        failed += bool(res.get("error"))
                    if bar is not None:
                        bar.update(len(task))
                    if time.monotonic() - last_save > SAVE_INTERVAL_S:
                        write_rows(out / SWEEP_CSV, plan.columns, ordered())
                        last_save = time.monotonic()
    finally:
        if bar is not None:
            bar.close()
        if started:
            write_json(out / MANIFEST, manifest)
            write_rows(out / SWEEP_CSV, plan.columns, ordered())
    rows = ordered()
    paths = [out / SWEEP_CSV, out / MANIFEST]
    if figures:
        paths.append(summary_figure(plan, rows, out / SUMMARY_FIGURE))
    return SweepResult(rows=rows, ran=len(todo), skipped=skipped, failed=failed, paths=paths)
