"""``asvsim env-eval``: evaluate baseline policies on a gymnasium environment."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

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
        metavar="NAME_OR_DIR",
        help="baseline policy, or a folder written by `asvsim train` (keyed by the folder's name); "
        "repeat or comma-separate for several (default: all of the env's baselines)",
    )
    p.add_argument(
        "--json",
        metavar="F",
        help='also write F: {policy: {"mean_return", "std_return", "map_rmse_nT" or '
        '"cross_track_rmse_m", "energy_kJ"}}',
    )
    p.add_argument(
        "--video",
        metavar="DIR",
        help="also write DIR/<policy>.gif: the first episode (seed S) of each policy from the env's "
        "rgb_array renderer (written whole; an existing asvsim folder is replaced)",
    )
    p.add_argument("--force", action="store_true", help="with --video: replace a non-asvsim DIR")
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
    from asvsim.io import atomic_path
    from asvsim.train.evaluate import evaluate_folder, is_policy_folder

    episodes = _int(args.episodes, "--episodes", 1)
    seed = _int(args.seed, "--seed", 0)
    if args.env_id not in POLICIES:
        raise ScenarioError(f"ENV_ID {args.env_id!r} unknown; allowed: {', '.join(POLICIES)}")
    names = [n for item in (args.policy or [",".join(POLICIES[args.env_id])]) for n in item.split(",") if n]
    trained = {n: Path(n).name for n in names if n not in POLICIES[args.env_id] and is_policy_folder(n)}
    for n in names:
        if n not in POLICIES[args.env_id] and n not in trained:
            raise ScenarioError(
                f"--policy {n!r} unknown for {args.env_id}; allowed: {', '.join(POLICIES[args.env_id])} "
                "or a folder written by asvsim train"
            )
    if args.video:
        from asvsim.io import check_output_folder

        check_output_folder(args.video, args.force, tuple(trained), option="--video")
    survey = "Survey" in args.env_id
    err_name = "map_rmse_nT" if survey else "cross_track_rmse_m"
    print(f"{args.env_id}: {episodes} episode(s) per policy, seeds {seed}..{seed + episodes - 1}")
    head = f"{'policy':<12} {'mean_return':>12} {'std_return':>11} {err_name:>19}"
    print(f"{head} {'energy_kJ':>10} {'steps':>7}  endings")
    scores: dict[str, dict[str, float]] = {}
    for name in names:
        if name in trained:
            res = evaluate_folder(args.env_id, name, episodes, seed)
            name = trained[name]
        else:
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
        scores[name] = {"mean_return": float(ret.mean()), "std_return": float(ret.std()),
                        err_name: float(np.mean(err)), "energy_kJ": float(energy)}  # fmt: skip
    if args.json:
        with atomic_path(args.json) as tmp:
            Path(tmp).write_text(json.dumps(scores, indent=2) + "\n")
    if args.video:
        _videos(args, names, trained, seed)
    return 0


def _videos(args: argparse.Namespace, names: list[str], trained: dict[str, str], seed: int) -> None:
    """One GIF per policy of its first episode, into the folder ``args.video`` (whole or none)."""
    from asvsim import __version__
    from asvsim.envs.baselines import make_policy
    from asvsim.io import output_folder
    from asvsim.train.policy import load_policy
    from asvsim.train.video import episode_frames, write_gif

    command = ["asvsim", *getattr(args, "_argv", [])]
    with output_folder(args.video, args.force, command, __version__, tuple(trained)) as tmp:
        for name in names:
            policy = load_policy(name) if name in trained else make_policy(args.env_id, name, seed=seed)
            frames = episode_frames(args.env_id, policy, seed=seed)
            write_gif(frames, Path(tmp) / f"{trained.get(name, name)}.gif")
    print(f"videos: {', '.join(trained.get(n, n) + '.gif' for n in names)} in {args.video}")
