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

Modules: :mod:`~asvsim.sweep.plan` (parameter parsing, :class:`SweepPlan`, :func:`plan_sweep`,
grouping runs into tasks), :mod:`~asvsim.sweep.missions` (running missions as `asvsim run`
does and their metrics: :func:`run_missions`, :func:`run_task`, :func:`batch_limit`),
:mod:`~asvsim.sweep.executors` (:data:`EXECUTORS`), :mod:`~asvsim.sweep.output` (sweep.csv
rows and resuming), :mod:`~asvsim.sweep.figures` (the summary figure) and
:mod:`~asvsim.sweep.run` (:func:`run_sweep`, which ties them together). The public names of
all of them are re-exported here.
"""

from asvsim.errors import SweepError
from asvsim.sweep.executors import EXECUTORS, SCHEDULER_TIMEOUT_S
from asvsim.sweep.figures import SUMMARY_FIGURE, SUMMARY_METRICS, summary_figure
from asvsim.sweep.missions import (
    NAV_METRICS,
    NAVIGATION_MODES,
    RECORD_BUDGET_BYTES,
    THREADS_PER_TASK,
    batch_limit,
    check_navigation_mode,
    metric_names,
    mission_metrics,
    run_missions,
    run_task,
)
from asvsim.sweep.output import MANIFEST, SWEEP_CSV, read_rows, write_rows
from asvsim.sweep.plan import (
    NAVIGATION_TABLES,
    SEED_COLUMN,
    STATUS_COLUMNS,
    Run,
    SweepPlan,
    format_value,
    group_runs,
    parse_param,
    parse_value,
    plan_sweep,
)
from asvsim.sweep.run import MAX_RUNS_PER_TASK, SAVE_INTERVAL_S, TASKS_PER_WORKER, SweepResult, run_sweep

__all__ = [
    "EXECUTORS",
    "MANIFEST",
    "MAX_RUNS_PER_TASK",
    "NAVIGATION_MODES",
    "NAVIGATION_TABLES",
    "NAV_METRICS",
    "RECORD_BUDGET_BYTES",
    "SAVE_INTERVAL_S",
    "SCHEDULER_TIMEOUT_S",
    "SEED_COLUMN",
    "STATUS_COLUMNS",
    "SUMMARY_FIGURE",
    "SUMMARY_METRICS",
    "SWEEP_CSV",
    "TASKS_PER_WORKER",
    "THREADS_PER_TASK",
    "Run",
    "SweepError",
    "SweepPlan",
    "SweepResult",
    "batch_limit",
    "check_navigation_mode",
    "format_value",
    "group_runs",
    "metric_names",
    "mission_metrics",
    "parse_param",
    "parse_value",
    "plan_sweep",
    "read_rows",
    "run_missions",
    "run_sweep",
    "run_task",
    "summary_figure",
    "write_rows",
]
