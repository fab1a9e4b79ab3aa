"""``asvsim run SCENARIO --out DIR [--seed N] [--quiet]``: run one mission scenario
(a thin face on :func:`asvsim.simulate` and ``MissionResult.write``)."""

from __future__ import annotations

import argparse
import sys

from asvsim.commands import add_output_options, check_output, check_scenario_file, output_folder

PROGRESS_MIN_STEPS = 20000


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("run", help="run a mission scenario and write its track, metrics and figures")
    p.add_argument("scenario", help="scenario TOML file")
    add_output_options(p)
    p.add_argument("--seed", type=int, default=None, help="override the scenario seed")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    return p


def run(args) -> int:
    from asvsim import Scenario, simulate

    check_scenario_file(args.scenario)
    scenario = Scenario.load(args.scenario)  # every input error surfaces before any output
    if args.seed is not None and args.seed < 0:
        from asvsim.errors import ScenarioError

        raise ScenarioError(f"--seed {args.seed}: must be >= 0")
    check_output(args, inputs=(args.scenario,))
    bar = None
    progress = None
    if not args.quiet:
        from tqdm import tqdm

        def progress(done: int, total: int) -> None:
            nonlocal bar
            if bar is None and total >= PROGRESS_MIN_STEPS:
                bar = tqdm(total=total, unit="step", desc=scenario.name, leave=False, file=sys.stderr)
            if bar is not None:
                bar.update(done - bar.n)

    result = simulate(scenario, args.seed, progress)
    if bar is not None:
        bar.close()
    with output_folder(args, inputs=(args.scenario,)) as tmp:
        result.write(tmp)
    if not args.quiet:
        m = result.metrics
        print(
            f"{scenario.name}: {m['duration_s']:.0f} s, {m['distance_m']:.0f} m, heading RMSE "
            f"{m['heading_rmse_deg']:.2f} deg, cross-track RMSE {m['cross_track_rmse_m']:.2f} m, "
            f"{m['waypoints_reached']}/{m['waypoints_total']} waypoints -> {args.out}"
        )
    return 0
