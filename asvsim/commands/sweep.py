"""``asvsim sweep SCENARIO [--param KEY=V1,V2,...]... [--seeds K] --out DIR [--executor local|dask]
[--scheduler ADDRESS] [--workers N]``: a parameter sweep over many missions."""

from __future__ import annotations

import argparse
import os

from asvsim.commands import add_output_options, check_output, check_scenario_file, output_folder

EXECUTOR_HELP = "local: worker processes (default); dask: a Dask LocalCluster, or the cluster of --scheduler"
NAVIGATION_HELP = (
    "scenario (default): as `asvsim run`, the EKF in the loop for sensor-equipped scenarios; "
    "perfect: guidance on the true state, every task one batch (much faster)"
)


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "sweep",
        help="run the grid of scenario parameters x seeds (local processes or Dask)",
        description="Run the cartesian grid of dotted scenario keys times K seeds and write "
        "DIR/sweep.csv (one row per run) and DIR/figures/sweep_summary.png. Running the same "
        "command again resumes: finished rows are kept, failed ones retried (the folder is then "
        "replaced as a whole by the complete new one; an interrupted run leaves it as it was).",
    )
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="dotted scenario key and its values (TOML scalars), repeatable",
    )
    p.add_argument("--seeds", type=int, default=1, help="seeds per grid point: scenario seed + 0..K-1")
    add_output_options(p)
    p.add_argument("--executor", default=None, metavar="local|dask", help=EXECUTOR_HELP)
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies --executor dask)",
    )
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: CPU count)")
    p.add_argument("--navigation", default="scenario", metavar="scenario|perfect", help=NAVIGATION_HELP)
    p.add_argument("--runs-per-task", type=int, default=None, help="missions batched in one task")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    return p


def run(args) -> int:
    from pathlib import Path

    from asvsim.mission.scenario import Scenario
    from asvsim.sweep import EXECUTORS, MANIFEST, SWEEP_CSV, SweepError, parse_param, plan_sweep, run_sweep
    from asvsim.sweep.missions import check_navigation_mode
    from asvsim.sweep.output import existing_rows

    executor = args.executor or ("dask" if args.scheduler else "local")
    if args.scheduler and executor != "dask":
        raise SweepError("--scheduler needs --executor dask")
    if args.workers is not None and args.workers < 1:
        raise SweepError(f"--workers {args.workers}: need at least 1")
    if args.runs_per_task is not None and args.runs_per_task < 1:
        raise SweepError(f"--runs-per-task {args.runs_per_task}: need at least 1")
    if args.seeds < 1:
        raise SweepError(f"--seeds {args.seeds}: need at least 1")
    if executor not in EXECUTORS:
        raise SweepError(f"--executor {executor!r}: allowed {', '.join(EXECUTORS)}")
    check_navigation_mode(args.navigation)
    check_output(args, inputs=(args.scenario,), markers=(MANIFEST,))
    check_scenario_file(args.scenario)
    scenario = Scenario.load(args.scenario)
    plan = plan_sweep(scenario, [parse_param(p) for p in args.param], args.seeds)  # all errors before any run
    try:  # a folder of another sweep, or an unreadable one: refused now
        existing_rows(plan, Path(args.out), args.navigation)
    except SweepError:
        raise
    except (ValueError, OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"{args.out}: cannot read the earlier sweep to resume it ({exc})") from None
    # resume: the earlier rows are copied into the new folder, which replaces DIR when complete
    with output_folder(args, (args.scenario,), (MANIFEST,), (SWEEP_CSV, MANIFEST)) as tmp:
        res = run_sweep(
            plan,
            tmp,
            executor,
            args.workers or os.cpu_count(),
            args.scheduler,
            args.runs_per_task,
            progress=not args.quiet,
            navigation=args.navigation,
        )
    if not args.quiet:
        print(
            f"{scenario.name}: {len(res.rows)} rows ({res.ran} run, {res.skipped} kept from {args.out}, "
            f"{res.failed} failed) -> {args.out}/sweep.csv"
        )
    return 0
