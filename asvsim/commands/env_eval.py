"""``asvsim env-eval``: evaluate baseline policies on a gymnasium environment."""

from __future__ import annotations

import argparse
import math

import numpy as np

from asvsim.errors import ScenarioError


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``asvsim env-eval``."""
    p = subparsers.add_parser(
        "env-eval",
        help="run baseline policies on an asvsim gymnasium environment and print their scores",
        description=(
            "Run K episodes of each named baseline policy (asvsim.envs.baselines) on ENV_ID, episode k "
            "reset with seed S + k, and print per policy: mean and std of the return, the final map "
            "RMSE against the truth (SurveyPlanning) or the cross-track RMSE (WaypointTracking), the "
            "energy drawn and how the episodes ended."
        ),
    )
    p.add_argument("env_id", metavar="ENV_ID", help="asvsim/SurveyPlanning-v0 or asvsim/WaypointTracking-v0")
    p.add_argument(
        "--policy",
        action="append",
        metavar="NAME",
        help="baseline policy (repeat or comma-separate for several; default: all of the env's)",
    )
    p.add_argument("--episodes", default="5", metavar="K", help="episodes per policy (default 5)")
    p.add_argument("--seed", default="0", metavar="S", help="seed of the first episode (default 0)")
    return p


def _int(text: str, option: str, lo: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ScenarioError(f"{option} {text!r} is not an integer") from None
    if v < lo:
        raise ScenarioError(f"{option} {v} must be >= {lo}")
    return v


def run(args: argparse.Namespace) -> int:
    """Evaluate and print one line per policy; ScenarioError on a bad id or policy name."""
    from asvsim.envs.baselines import POLICIES, evaluate

    episodes = _int(args.episodes, "--episodes", 1)
    seed = _int(args.seed, "--seed", 0)
    if args.env_id not in POLICIES:
        raise ScenarioError(f"ENV_ID {args.env_id!r} unknown; allowed: {', '.join(POLICIES)}")
    names = [n for item in (args.policy or [",".join(POLICIES[args.env_id])]) for n in item.split(",") if n]
    for n in names:
        if n not in POLICIES[args.env_id]:
            raise ScenarioError(
                f"--policy {n!r} unknown for {args.env_id}; allowed: {', '.join(POLICIES[args.env_id])}"
            )
    survey = "Survey" in args.env_id
    err_name = "map_rmse_nT" if survey else "cross_track_rmse_m"
    print(f"{args.env_id}: {episodes} episode(s) per policy, seeds {seed}..{seed + episodes - 1}")
    head = f"{'policy':<12} {'mean_return':>12} {'std_return':>11} {err_name:>19}"
    print(f"{head} {'energy_kJ':>10} {'steps':>7}  endings")
    for name in names:
        res = evaluate(args.env_id, name, episodes, seed)
        ret = np.array([r.episode_return for r in res])
        err = np.array([r.map_rmse_nT if survey else r.cross_track_rmse_m for r in res])
        energy = np.mean([r.energy_J for r in res]) / 1e3
        steps = np.mean([r.steps for r in res])
        endings: dict[str, int] = {}
        for r in res:
            endings[r.termination] = endings.get(r.termination, 0) + 1
        ends = ", ".join(f"{k} {v}" for k, v in sorted(endings.items()))
        err_txt = f"{np.mean(err):19.3f}" if np.all(np.isfinite(err)) else f"{math.nan:19}"
        print(
            f"{name:<12} {ret.mean():12.2f} {ret.std():11.2f} {err_txt} {energy:10.1f} {steps:7.0f}  {ends}"
        )
    return 0
