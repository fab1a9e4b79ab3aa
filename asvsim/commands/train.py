"""``asvsim train ENV_ID --algo es|cem [--num-envs N] [--budget-steps S] [--seed K] --out DIR``:
train a numpy policy on the native vector env and write policy.npz, config.json, curve.csv
and curve.png into DIR."""

from __future__ import annotations

import argparse
import sys

#: defaults shown in --help (the trainer's own defaults, repeated here so the parser needs no
#: import of it; a test ties them together)
DEFAULT_ALGO = "es"
DEFAULT_NUM_ENVS = 264
DEFAULT_BUDGET_STEPS = 2_000_000
DEFAULT_EPISODES_PER_MEMBER = 4
DEFAULT_THREADS = 1
ALGOS = ("es", "cem")


def add_parser(sub) -> argparse.ArgumentParser:
    """Register ``asvsim train``."""
    p = sub.add_parser(
        "train",
        help="train a linear/MLP policy with evolution strategies or the cross-entropy method",
        description=(
            "Train a policy (numpy; linear or one hidden layer, on the normalised observation) on "
            "ENV_ID's native vector env: each generation every population member plays "
            "--episodes-per-member episodes in its own block of rows, all in one vectorised rollout. "
            "Writes DIR/policy.npz, DIR/config.json, DIR/curve.csv and DIR/curve.png; "
            "`asvsim env-eval ENV_ID --policy DIR` evaluates the result."
        ),
    )
    p.add_argument("env_id", metavar="ENV_ID", help="asvsim/SurveyPlanning-v0 or asvsim/WaypointTracking-v0")
    p.add_argument("--algo", default=DEFAULT_ALGO, metavar="es|cem", help=f"algorithm: {', '.join(ALGOS)}")
    p.add_argument(
        "--num-envs", type=int, default=DEFAULT_NUM_ENVS, metavar="N",
        help=f"rows of the vector env; population = N // episodes-per-member (default {DEFAULT_NUM_ENVS})",
    )  # fmt: skip
    p.add_argument(
        "--budget-steps", type=int, default=DEFAULT_BUDGET_STEPS, metavar="S",
        help=f"env steps to train for (default {DEFAULT_BUDGET_STEPS})",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, metavar="K", help="seed of the trainer (default 0)")
    p.add_argument(
        "--episodes-per-member", type=int, default=DEFAULT_EPISODES_PER_MEMBER, metavar="E",
        help=f"episodes each member is scored on (default {DEFAULT_EPISODES_PER_MEMBER})",
    )  # fmt: skip
    p.add_argument("--hidden", type=int, default=0, metavar="H", help="hidden units (default 0: linear)")
    p.add_argument(
        "--threads", type=int, default=DEFAULT_THREADS, metavar="T",
        help="numba threads of the env kernel (default 1: fastest on a shared machine)",
    )  # fmt: skip
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    return p


def run(args: argparse.Namespace) -> int:
    """Validate (TrainingError before any work), train, write the outputs."""
    from asvsim.errors import TrainingError

    for option, value, lo in (
        ("--budget-steps", args.budget_steps, 1),
        ("--num-envs", args.num_envs, 1),
        ("--episodes-per-member", args.episodes_per_member, 1),
        ("--hidden", args.hidden, 0),
        ("--threads", args.threads, 1),
        ("--seed", args.seed, 0),
    ):
        if value < lo:
            raise TrainingError(f"{option} {value} must be >= {lo}")
    if args.algo not in ALGOS:
        raise TrainingError(f"--algo {args.algo!r} unknown; allowed: {', '.join(ALGOS)}")

    from asvsim.train.output import write_outputs
    from asvsim.train.trainer import TrainConfig, train

    config = TrainConfig(
        env_id=args.env_id,
        algo=args.algo,
        budget_steps=args.budget_steps,
        seed=args.seed,
        num_envs=args.num_envs,
        episodes_per_member=args.episodes_per_member,
        hidden=args.hidden,
        threads=args.threads,
    )
    bar = progress = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=config.budget_steps, unit="step", unit_scale=True, desc=f"train {config.algo}",
                   file=sys.stderr)  # fmt: skip

        def progress(steps: int, row: dict) -> None:
            bar.update(min(steps, bar.total) - bar.n)
            bar.set_postfix(center=f"{row['center_return']:.1f}", best=f"{row['best_return']:.1f}")

    try:
        result = train(config, progress)
    finally:
        if bar is not None:
            bar.close()
    write_outputs(result, args.out)
    if not args.quiet:
        last = result.curve[-1]
        print(
            f"{config.env_id}: {config.algo}, {len(result.curve)} generations, {last['env_steps']} env "
            f"steps in {last['wall_s']:.1f} s, centre return {last['center_return']:.2f} -> {args.out}"
        )
    return 0
