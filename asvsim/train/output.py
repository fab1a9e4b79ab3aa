"""The output folder of a training: policy.npz, config.json, curve.csv and curve.png."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

from asvsim import __version__
from asvsim.figure import new_figure, save_figure
from asvsim.io import atomic_path
from asvsim.train.trainer import CURVE_COLUMNS, TrainResult

#: size of the learning-curve figure, inches
CURVE_FIGSIZE = (6.4, 3.8)


def config_record(result: TrainResult) -> dict:
    """What config.json holds: env id, algorithm, hyperparameters, seed, budget, version."""
    c = result.config
    last = result.curve[-1]
    return {
        "asvsim_version": __version__,
        "env_id": c.env_id,
        "algo": c.algo,
        "hyperparameters": dataclasses.asdict(c.optimiser_config()),
        "seed": c.seed,
        "budget_steps": c.budget_steps,
        "num_envs": c.num_envs,
        "rows_used": result.rows,
        "episodes_per_member": c.episodes_per_member,
        "members": c.searched + 1,
        "policy": {"obs_dim": result.policy.spec.obs_dim, "act_dim": result.policy.spec.act_dim,
                   "hidden": c.hidden, "n_params": result.policy.spec.n_params},
        "env_kwargs": {k: repr(v) if not isinstance(v, (int, float, str, bool, list, tuple)) else v
                       for k, v in c.env_kwargs.items()},
        "generations": len(result.curve),
        "env_steps": last["env_steps"],
        "wall_s": last["wall_s"],
        "final_center_return": last["center_return"],
    }  # fmt: skip


def plot_curve(result: TrainResult, path: Path) -> Path:
    """The learning curve (mean, best and centre return against env steps) as a PNG."""
    fig = new_figure(figsize=CURVE_FIGSIZE)
    ax = fig.add_subplot(1, 1, 1)
    steps = [r["env_steps"] for r in result.curve]
    for key, style in (("best_return", ":"), ("mean_return", "-"), ("center_return", "--")):
        ax.plot(steps, [r[key] for r in result.curve], style, label=key.replace("_", " "))
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title(f"{result.config.env_id}, {result.config.algo}, seed {result.config.seed}")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def write_outputs(result: TrainResult, folder: str | Path) -> Path:
    """Write the four files into ``folder`` (created); returns the folder."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    result.policy.save(out)
    with atomic_path(out / "config.json") as tmp:
        Path(tmp).write_text(json.dumps(config_record(result), indent=2) + "\n")
    with atomic_path(out / "curve.csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CURVE_COLUMNS)
        w.writeheader()
        for row in result.curve:
            w.writerow({k: (f"{row[k]:.6g}" if isinstance(row[k], float) else row[k]) for k in CURVE_COLUMNS})
    plot_curve(result, out / "curve.png")
    return out
