"""``asvsim tune SCENARIO --out DIR [--objective ...] [--budget K] [--seeds S] [--method ...]``:
tune the heading gains and guidance parameters by simulation, starting from the model-based design."""

from __future__ import annotations

import argparse
import sys

from asvsim.commands import add_output_options, check_output, check_scenario_file, output_folder

OBJECTIVE_HELP = (
    "metric to minimise, mean over the seeds: cross_track_rmse_m (default), heading_rmse_deg, energy_Wh, "
    "or weighted (the sum of the three, each relative to the scenario's own settings)"
)
METHOD_HELP = "scipy optimiser: nelder-mead (default, local, from the design) or differential-evolution"
NAVIGATION_HELP = (
    "scenario (default): missions run as `asvsim run` runs them (the EKF in the loop for "
    "sensor-equipped scenarios); perfect: guidance on the true state, batched (much faster)"
)


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "tune",
        help="tune heading gains and guidance parameters by simulation over several seeds",
        description="Identify the vessel's Nomoto model, design the heading and cross-track gains by "
        "pole placement (python-control), then search the gains and the guidance parameters by "
        "simulating the scenario over several seeds. Writes DIR/tuned.toml, DIR/tuning.csv, "
        "DIR/summary.json and DIR/figures/.",
    )
    p.add_argument("scenario", help="scenario TOML file")
    add_output_options(p)
    p.add_argument("--objective", default="cross_track_rmse_m", metavar="NAME", help=OBJECTIVE_HELP)
    p.add_argument("--budget", type=int, default=60, help="objective evaluations of the search")
    p.add_argument("--seeds", type=int, default=4, help="seeds per evaluation: scenario seed + 0..S-1")
    p.add_argument("--method", default="nelder-mead", metavar="NAME", help=METHOD_HELP)
    p.add_argument("--navigation", default="scenario", metavar="scenario|perfect", help=NAVIGATION_HELP)
    p.add_argument("--workers", type=int, default=None, help="processes for EKF-in-the-loop missions")
    p.add_argument("--rng-seed", type=int, default=0, help="seed of the optimiser's own randomness")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    return p


def run(args) -> int:
    import numpy as np

    from asvsim.mission.scenario import Scenario
    from asvsim.sweep.missions import check_navigation_mode
    from asvsim.tuning import OPTIMISERS, TuningError, tune, write_tuning
    from asvsim.tuning.objective import check_objective

    if args.workers is not None and args.workers < 1:
        raise TuningError(f"--workers {args.workers}: need at least 1")
    if args.budget < 1 or args.seeds < 1:
        raise TuningError(f"--budget {args.budget} and --seeds {args.seeds} must be at least 1")
    if args.method not in OPTIMISERS:
        raise TuningError(f"--method {args.method!r}: allowed {', '.join(OPTIMISERS)}")
    check_objective(args.objective)
    check_navigation_mode(args.navigation, TuningError)
    if args.rng_seed < 0:
        raise TuningError(f"--rng-seed {args.rng_seed}: must be >= 0")
    check_output(args, inputs=(args.scenario,))
    check_scenario_file(args.scenario)
    scenario = Scenario.load(args.scenario)
    bar = None
    progress = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=args.budget + 2, unit="eval", desc=f"tune {scenario.name}", file=sys.stderr)

        def progress(done: int) -> None:
            bar.update(min(done, bar.total) - bar.n)

    try:
        rng = np.random.default_rng(args.rng_seed)
        result = tune(scenario, args.objective, args.budget, args.seeds, args.method, rng, progress,
                      args.navigation, args.workers)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    with output_folder(args, inputs=(args.scenario,)) as tmp:
        write_tuning(result, tmp)
    if not args.quiet:
        print(
            f"{scenario.name}: {args.objective} default {result.default_objective:.4g}, designed "
            f"{result.designed_objective:.4g}, tuned {result.tuned_objective:.4g} "
            f"({len(result.history)} evaluations x {len(result.seeds)} seeds, navigation "
            f"{result.evaluator.navigation}) -> {args.out}"
        )
    return 0
