"""Parameter sweeps: the cartesian grid of dotted scenario keys times K seeds.

A sweep is planned and validated in full before anything runs (:func:`plan_sweep`): every
grid point is built with :meth:`Scenario.with_overrides`, so an unknown key or a value the
schema rejects stops it with the scenario's one-line :class:`~asvsim.errors.ScenarioError`.
Runs are then grouped into tasks of several missions that are stepped together in one
batched kernel call (:func:`asvsim.mission.simulate.run_batch`, bit-identical to single runs)
and handed to an executor from :data:`EXECUTORS`:

- ``local``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``workers`` processes
  (spawned, one numba thread each: the processes are the parallelism);
- ``dask``: a Dask ``LocalCluster`` of ``workers`` single-threaded processes, or, with a
  scheduler address, the workers of a running Dask cluster (``asvsim[dask]`` extra).

Run i has its own seed (``scenario seed + j`` for seed slot j) and nothing else varies, so a
sweep's rows do not depend on the executor, the worker count or how runs are grouped into
tasks. A run that raises (a value the schema accepts but the physics does not, such as a
centre of gravity high enough to capsize the hydrostatics; a diverging integration) is
recorded with its error and the sweep goes on. ``sweep.csv`` is rewritten atomically as tasks
finish, so an interrupted sweep keeps what it did; running the same sweep again skips the
rows that finished without error and retries the rest.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from asvsim.errors import ScenarioError, SweepError
from asvsim.io import atomic_open, write_json
from asvsim.mission.metrics import tracking_metrics
from asvsim.mission.scenario import Scenario
from asvsim.mission.schema import EXTERNAL_TABLES, SCHEMA

SWEEP_CSV = "sweep.csv"
MANIFEST = "sweep.json"
SUMMARY_FIGURE = "figures/sweep_summary.png"
SEED_COLUMN = "seed"
STATUS_COLUMNS = ("completed", "error")
MAX_RUNS_PER_TASK = 16
RECORD_BUDGET_BYTES = 512 * 2**20  # cap on the record buffers of one batch (run_batch keeps every row)
TASKS_PER_WORKER = 4  # aim for this many tasks per worker (load balance vs batching)
SCHEDULER_TIMEOUT_S = 10.0
SAVE_INTERVAL_S = 2.0  # at most one rewrite of sweep.csv per interval while running
THREADS_PER_TASK = 1
SUMMARY_METRICS = ("cross_track_rmse_m", "heading_rmse_deg", "energy_Wh")
NAV_METRICS = ("nav_position_rmse_m", "nav_heading_rmse_deg")


def metric_names() -> tuple[str, ...]:
    """Names of the per-run metric columns: those of :func:`tracking_metrics`, then the
    navigation mode and its estimate errors (NaN on perfect navigation)."""
    dummy = {
        "t": np.zeros(2),
        "north": np.zeros(2),
        "east": np.zeros(2),
        "psi_e": np.zeros(2),
        "cross_track": np.zeros(2),
        "energy_J": np.zeros(2),
    }
    return (*tracking_metrics(dummy, 0, 0), "navigation", *NAV_METRICS)


# --- parameters -----------------------------------------------------------------------------


def parse_value(token: str) -> Any:
    """A command-line value as a TOML scalar (number, string, boolean); a bare word is a string."""
    token = token.strip()
    try:
        return tomllib.loads(f"v = {token}")["v"]
    except tomllib.TOMLDecodeError:
        return token


def _split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` on commas outside double or single quotes."""
    out, cur, quote = [], [], ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == ",":
            out.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur))
    return out


def parse_param(text: str) -> tuple[str, list[Any]]:
    """``table.key=V1,V2,...`` -> (key, [values]) (SweepError on bad syntax)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SweepError(f"--param {text!r}: expected table.key=V1,V2,...")
    tokens = _split_values(values)
    if any(not t.strip() for t in tokens):
        raise SweepError(f"--param {text!r}: empty value in the list")
    return key, [parse_value(t) for t in tokens]


def format_value(v: Any) -> str:
    """Canonical CSV text of a parameter value (floats by repr, so rows round-trip exactly)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


NAVIGATION_TABLES = ("sensors.attitude", "sensors.gnss", "navigation")  # they shape the EKF loop


def _check_key(key: str) -> None:
    """Refuse keys that cannot change a sweep's tracking runs (the survey is not built)."""
    table = key.split(".", 1)[0]
    if table in EXTERNAL_TABLES and not any(key.startswith(t + ".") for t in NAVIGATION_TABLES):
        raise ScenarioError(
            f"parameter {key!r}: does not change the tracking runs of a sweep (no survey is built); "
            f"sweepable: the tables {', '.join(SCHEMA)} and {', '.join(NAVIGATION_TABLES)}"
        )


def _check_navigation(s: Scenario, keys: list[str]) -> None:
    """Validate the sensor and EKF tables the way the navigation loop will read them."""
    if any(k.startswith(t + ".") for k in keys for t in NAVIGATION_TABLES):
        from asvsim.mission.navigation_loop import navigation_params

        navigation_params(s, s.seed)


# --- plan -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    """One mission of a sweep: grid point ``point`` with seed ``seed``."""

    index: int
    point: int
    seed: int


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep.

    Attributes
    ----------
    base : Scenario
        The scenario every grid point overrides.
    keys : tuple of str
        The swept dotted keys, in command-line order.
    points : list of Scenario
        One validated scenario per grid point (cartesian product, last key fastest).
    labels : list of tuple of str
        Canonical text of each point's values (the parameter columns of sweep.csv).
    n_seeds : int
        K: grid point p runs with seeds ``points[p].seed + 0 .. K-1`` (the scenario's seed,
        unless ``scenario.seed`` itself is swept).
    """

    base: Scenario
    keys: tuple
    points: list
    labels: list
    n_seeds: int

    @property
    def runs(self) -> list[Run]:
        """Every run, grid point major, seed minor."""
        k = self.n_seeds
        return [Run(p * k + j, p, pt.seed + j) for p, pt in enumerate(self.points) for j in range(k)]

    def row_key(self, run: Run) -> tuple[str, ...]:
        """The identity of a run's row: parameter texts and seed."""
        return (*self.labels[run.point], str(run.seed))

    @property
    def columns(self) -> list[str]:
        """Header of sweep.csv."""
        return [*self.keys, SEED_COLUMN, *metric_names(), *STATUS_COLUMNS]

    def fingerprint(self) -> str:
        """SHA-256 of the base scenario (raw document and waypoints): what rows depend on."""
        h = hashlib.sha256(self.base.to_toml().encode())
        h.update(np.ascontiguousarray(self.base.waypoints()).tobytes())
        return h.hexdigest()


def plan_sweep(scenario: Scenario, params: list[tuple[str, list[Any]]], n_seeds: int = 1) -> SweepPlan:
    """Validate every grid point of a sweep before anything runs.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    params : list of (key, values)
        Dotted scenario keys and their values (see :func:`parse_param`).
    n_seeds : int
        Seeds per grid point (>= 1).

    Returns
    -------
    SweepPlan

    Raises
    ------
    ScenarioError
        Unknown key, a value the schema rejects (the scenario's one-line message).
    SweepError
        Repeated key or a bad seed count.
    """
    if n_seeds < 1:
        raise SweepError(f"--seeds {n_seeds}: need at least 1")
    keys = [k for k, _ in params]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise SweepError(f"--param {dup[0]} given more than once")
    for k in keys:
        _check_key(k)
    points, labels = [], []
    for combo in itertools.product(*[vals for _, vals in params]):
        s = scenario.with_overrides(dict(zip(keys, combo, strict=True)))
        _check_navigation(s, keys)
        s.waypoints()  # cached: workers never need the plan file
        points.append(s)
        labels.append(tuple(format_value(_validated(s, k)) for k in keys))
    return SweepPlan(scenario, tuple(keys), points, labels, int(n_seeds))


def _validated(s: Scenario, key: str) -> Any:
    node: Any = s.cfg
    for part in key.split("."):
        node = node[part]
    if isinstance(node, (list, tuple)):  # e.g. sensors.gnss.noise_m = [0.5, 1.0]: not a scalar
        raise ScenarioError(f"parameter {key!r}: sweeps take scalar values, got {node!r}")
    return node


# --- tasks ------------------------------------------------------------------------------------


def _one_line(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())


NAVIGATION_MODES = ("scenario", "perfect")  # as `asvsim run` does it / true state, fully batched


def mission_metrics(track, nav_record=None) -> dict[str, Any]:
    """The tracking metrics `asvsim run` reports for a track (true pose against the leg).

    Raises FloatingPointError when the run diverged (non-finite state).
    """
    from asvsim.mission.metrics import true_tracking_errors

    cols = track.columns
    bad = [k for k, v in cols.items() if not np.all(np.isfinite(v))]
    if bad:
        t = cols["t"][np.flatnonzero(~np.isfinite(cols[bad[0]]))[0]]
        raise FloatingPointError(f"simulation diverged: non-finite {bad[0]} at t = {t:.2f} s")
    psi_e, cross = true_tracking_errors(
        cols["north"],
        cols["east"],
        cols["psi"],
        cols["psi_d"],
        cols["waypoint_index"],
        track.waypoints,
        track.extras["start"],
    )
    psi_e = np.radians(np.degrees(psi_e))  # as run_mission, via track.csv's heading_error_deg
    errors = {
        "t": cols["t"],
        "north": cols["north"],
        "east": cols["east"],
        "psi_e": psi_e,
        "cross_track": cross,
        "energy_J": cols["energy_J"],
    }
    m = tracking_metrics(errors, track.waypoints_reached, len(track.waypoints))
    if nav_record is not None:
        from asvsim.mission.navigation_loop import navigation_metrics

        m.update(navigation_metrics(nav_record))
        m["navigation"] = "ekf"
    else:
        m.update({name: float("nan") for name in NAV_METRICS})
        m["navigation"] = "perfect"
    m["completed"] = bool(track.completed)
    return m


def run_missions(scenarios: list[Scenario], seeds: list[int], navigation: str = "scenario") -> list[tuple]:
    """Simulate missions the way `asvsim run` does, batching those on perfect navigation.

    Parameters
    ----------
    scenarios, seeds : one scenario and seed per mission.
    navigation : str
        ``scenario``: sensor-equipped scenarios run guidance on the EKF estimate
        (:func:`asvsim.mission.navigation_loop.run_navigated`, one mission at a time), the
        others on the true state; ``perfect``: every mission on the true state.

    Returns
    -------
    list of (Track, NavigationRecord or None), in input order
    """
    from asvsim.mission.runner import uses_navigation
    from asvsim.mission.simulate import build_batch, run_batch

    if navigation not in NAVIGATION_MODES:
        raise SweepError(f"--navigation {navigation!r}: allowed {', '.join(NAVIGATION_MODES)}")
    out: list[tuple | None] = [None] * len(scenarios)
    plain = []
    for i, (s, seed) in enumerate(zip(scenarios, seeds, strict=True)):
        if navigation == "scenario" and uses_navigation(s):
            from asvsim.mission.navigation_loop import run_navigated

            out[i] = run_navigated(s, seed)
        else:
            plain.append(i)
    if plain:
        tracks = run_batch(build_batch([scenarios[i] for i in plain], [seeds[i] for i in plain]))
        for i, t in zip(plain, tracks, strict=True):
            out[i] = (t, None)
    return out  # type: ignore[return-value]


def run_task(
    scenarios: list[Scenario],
    seeds: list[int],
    threads: int | None = THREADS_PER_TASK,
    navigation: str = "scenario",
) -> list[dict[str, Any]]:
    """Run several missions (batched where possible); a failing one is retried alone to isolate it.

    Parameters
    ----------
    scenarios, seeds : one scenario and seed per mission (scenarios share dt_s and record rate).
    threads : int or None
        numba threads for the kernel (1: the executor's processes are the parallelism;
        None: leave the setting alone).
    navigation : str
        See :func:`run_missions`.

    Returns
    -------
    list of dict
        Per mission: the metrics of :func:`mission_metrics` and ``error`` ("" when it ran).
    """
    if threads is not None:
        import numba

        with contextlib.suppress(ValueError):
            numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))

    def run(sc: list[Scenario], sd: list[int]) -> list[dict[str, Any]]:
        return [{**mission_metrics(t, rec), "error": ""} for t, rec in run_missions(sc, sd, navigation)]

    try:
        return run(scenarios, seeds)
    except Exception:  # noqa: BLE001 - isolate which mission fails, keep the others
        out = []
        for s, seed in zip(scenarios, seeds, strict=True):
            try:
                out.extend(run([s], [seed]))
            except Exception as exc:  # noqa: BLE001 - recorded in the error column
                out.append({"completed": False, "error": _one_line(exc)})
        return out


def batch_limit(scenario: Scenario, budget_bytes: int = RECORD_BUDGET_BYTES) -> int:
    """Most missions of ``scenario`` one batch may hold within ``budget_bytes`` of records.

    :func:`~asvsim.mission.simulate.run_batch` sizes its record buffer for the scenario's
    max duration at its record rate (NR float64 columns per row), so a 4 h limit at 10 Hz
    is about 25 MB per mission.
    """
    from asvsim.mission.kernel import NR

    c = scenario.cfg["scenario"]
    rows = c["max_duration_s"] * c["record_rate_Hz"] + 2
    return max(1, int(budget_bytes // (rows * NR * 8)))


def group_runs(plan: SweepPlan, runs: list[Run], runs_per_task: int) -> list[list[Run]]:
    """Chunks of at most ``runs_per_task`` runs (and :func:`batch_limit`) that can share one batch."""

    def batch_key(r: Run) -> tuple:
        c = plan.points[r.point].cfg["scenario"]
        return c["dt_s"], c["record_rate_Hz"], c["max_duration_s"]

    groups: dict[tuple, list[Run]] = {}
    for r in runs:
        groups.setdefault(batch_key(r), []).append(r)
    out = []
    for g in groups.values():
        size = min(runs_per_task, batch_limit(plan.points[g[0].point]))
        out += [g[i : i + size] for i in range(0, len(g), size)]
    return out


# --- executors --------------------------------------------------------------------------------


@contextlib.contextmanager
def _local_executor(workers: int, scheduler: str | None) -> Iterator[tuple[Callable, Callable]]:
    import concurrent.futures as cf
    import multiprocessing as mp

    if scheduler:
        raise SweepError("--scheduler needs --executor dask")
    # spawn: the parent may already run numba threads, which fork would copy half-alive
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        yield pool.submit, cf.as_completed


@contextlib.contextmanager
def _dask_executor(workers: int, scheduler: str | None) -> Iterator[tuple[Callable, Callable]]:
    try:
        import logging

        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SweepError("--executor dask needs the optional extra: pip install 'asvsim[dask]'") from None
    with contextlib.ExitStack() as stack:
        if scheduler:
            try:
                client = stack.enter_context(Client(scheduler, timeout=SCHEDULER_TIMEOUT_S))
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        else:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            )
            client = stack.enter_context(Client(cluster))

        def submit(fn, *args):
            return client.submit(fn, *args, pure=False)

        yield submit, as_completed


EXECUTORS: dict[str, Callable] = {"local": _local_executor, "dask": _dask_executor}


# --- output -----------------------------------------------------------------------------------


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """Header and rows (text) of an existing sweep.csv."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def write_rows(path: Path, columns: list[str], rows: list[dict[str, str]]) -> None:
    """Write sweep.csv atomically."""
    with atomic_open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def _row_text(plan: SweepPlan, run: Run, result: dict[str, Any]) -> dict[str, str]:
    row = dict(zip(plan.keys, plan.labels[run.point], strict=True))
    row[SEED_COLUMN] = str(run.seed)
    for name in metric_names():
        v = result.get(name, "" if name == "navigation" else float("nan"))
        row[name] = repr(float(v)) if isinstance(v, float) else str(v)
    row["completed"] = "true" if result.get("completed") else "false"
    row["error"] = result.get("error", "")
    return row


@dataclass
class SweepResult:
    """What a sweep did: rows (text, in run order), counts and the files written."""

    rows: list
    ran: int
    skipped: int
    failed: int
    paths: list


def _existing(plan: SweepPlan, out: Path, navigation: str) -> dict[tuple[str, ...], dict[str, str]]:
    """Finished rows already in ``out`` (SweepError when it holds another sweep)."""
    csv_path, man_path = out / SWEEP_CSV, out / MANIFEST
    if not csv_path.exists():
        return {}
    if man_path.exists():
        man = json.loads(man_path.read_text())
        if man.get("scenario_sha256") != plan.fingerprint():
            raise SweepError(
                f"{out}: holds a sweep of a different scenario ({man.get('scenario')}); "
                "use another --out or remove it"
            )
        if man.get("navigation", navigation) != navigation:
            raise SweepError(
                f"{out}: holds a sweep run with --navigation {man.get('navigation')}; "
                "use the same mode, another --out, or remove it"
            )
    cols, rows = read_rows(csv_path)
    if cols != plan.columns:
        raise SweepError(
            f"{csv_path}: columns {cols[: len(plan.keys)]} differ from this sweep's "
            f"{list(plan.keys)}; use another --out"
        )
    return {(*(r[k] for k in plan.keys), r[SEED_COLUMN]): r for r in rows}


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
    if navigation not in NAVIGATION_MODES:
        raise SweepError(f"--navigation {navigation!r}: allowed {', '.join(NAVIGATION_MODES)}")
    out = Path(out_dir)
    workers = max(1, int(workers or os.cpu_count() or 1))
    old = _existing(plan, out, navigation)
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
                        results = [{"completed": False, "error": _one_line(exc)}] * len(task)
                    for r, res in zip(task, results, strict=True):
                        done[r.index] = _row_text(plan, r, res)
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


def summary_figure(plan: SweepPlan, rows: list[dict[str, str]], path: Path) -> Path:
    """Mean and spread over seeds of the main metrics against each swept parameter."""
    from asvsim import plots

    plt = plots.plt
    ok = [r for r in rows if not r["error"]]
    keys = list(plan.keys) or [SEED_COLUMN]
    fig, axes = plt.subplots(
        len(SUMMARY_METRICS), len(keys), figsize=(4.2 * len(keys), 2.6 * len(SUMMARY_METRICS)), squeeze=False
    )
    for j, key in enumerate(keys):
        values = list(dict.fromkeys(r[key] for r in rows))
        numeric = all(_is_number(v) for v in values)
        xs = [float(v) for v in values] if numeric else list(range(len(values)))
        for i, metric in enumerate(SUMMARY_METRICS):
            ax = axes[i, j]
            for x, v in zip(xs, values, strict=True):
                y = np.array([float(r[metric]) for r in ok if r[key] == v])
                y = y[np.isfinite(y)]
                if y.size:
                    ax.scatter(np.full(y.size, x), y, s=8, color="0.6", zorder=1)
                    ax.errorbar(x, y.mean(), yerr=y.std(), fmt="o", color="C0", capsize=3, zorder=2)
                n_bad = sum(1 for r in rows if r[key] == v and r["error"])
                if n_bad:  # failed runs: marked on the axis, they have no metric
                    ax.plot([x], [0.02], "x", color="C3", transform=ax.get_xaxis_transform(), clip_on=False)
                    ax.annotate(
                        f"{n_bad} failed",
                        (x, 0.06),
                        xycoords=("data", "axes fraction"),
                        color="C3",
                        fontsize=7,
                        ha="center",
                    )
            if not numeric:
                ax.set_xticks(xs, values, rotation=30, fontsize=8)
            ax.set_ylabel(metric, fontsize=8)
            ax.grid(alpha=0.3)
            if i == len(SUMMARY_METRICS) - 1:
                ax.set_xlabel(key)
    n_fail = len(rows) - len(ok)
    fig.suptitle(
        f"{plan.base.name}: {len(rows)} runs ({n_fail} failed); mean +- std over seeds, "
        "marginal over the other keys",
        fontsize=9,
    )
    return plots.save(fig, path)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
