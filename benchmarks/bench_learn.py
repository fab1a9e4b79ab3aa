"""Learnability: train with asvsim.train on each environment and score it against the baselines.

WaypointTracking-v0: the trained policy's mean return against the PD controller's
(target >= 90 % of PD's return). SurveyPlanning-v0: the trained policy's final map RMSE
against the random policy's (target: at least 2x lower) and the lawnmower's (target: within
25 %), with the energy each drew beside it (the lawnmower's budget is the env's energy
budget; "at the same energy" is read as: within the same episode budget, energies printed).

Training uses the CLI's defaults (264 rows, 4 episodes per member, linear policy, one numba
thread) and stops at ``--budget-*`` env steps or ``--minutes-*`` of wall time, whichever
comes first; evaluation is on the single env, episode k seeded ``1000 + k`` (seeds the
training never drew on purpose), the baselines on the same seeds.

Run: .venv/bin/python benchmarks/bench_learn.py [--env tracking|survey|both] [--algo es|cem]
     [--budget-tracking 40000000] [--minutes-tracking 9] [--budget-survey 40000000]
     [--minutes-survey 9] [--episodes 10] [--seed 0] [--out DIR]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from asvsim.envs import SURVEY_ID, TRACKING_ID
from asvsim.envs.baselines import evaluate
from asvsim.train.evaluate import evaluate_policy
from asvsim.train.output import write_outputs
from asvsim.train.trainer import TrainConfig, train

#: first evaluation seed (episode k: EVAL_SEED + k)
EVAL_SEED = 1000
TARGET_TRACKING_RATIO = 0.9  # trained return / PD return
TARGET_SURVEY_VS_RANDOM = 2.0  # random map RMSE / trained map RMSE
TARGET_SURVEY_VS_LAWNMOWER = 1.25  # trained map RMSE / lawnmower map RMSE


def summary(results) -> dict[str, float]:
    ret = np.array([r.episode_return for r in results])
    return {
        "return": float(ret.mean()),
        "std": float(ret.std()),
        "map_rmse_nT": float(np.mean([r.map_rmse_nT for r in results])),
        "cross_track_rmse_m": float(np.mean([r.cross_track_rmse_m for r in results])),
        "energy_kJ": float(np.mean([r.energy_J for r in results]) / 1e3),
        "steps": float(np.mean([r.steps for r in results])),
    }


def trained(env_id: str, algo: str, budget: int, minutes: float, seed: int, out: str | None):
    cfg = TrainConfig(env_id, algo=algo, budget_steps=budget, seed=seed, max_wall_s=60.0 * minutes)
    t0 = time.perf_counter()
    res = train(cfg, lambda s, row: print(
        f"  gen {row['generation']:3d} steps {s:>11,d} centre {row['center_return']:9.2f} "
        f"best {row['best_return']:9.2f} {row['wall_s']:6.0f} s", flush=True))  # fmt: skip
    wall = time.perf_counter() - t0
    if out:
        write_outputs(res, f"{out}/{env_id.split('/')[1]}")
    return res, wall


def row(name: str, s: dict[str, float], err: str) -> str:
    head = f"{name:<10} {s['return']:10.2f} {s['std']:9.2f}"
    return f"{head} {s[err]:12.3f} {s['energy_kJ']:10.1f} {s['steps']:7.0f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="both", choices=("tracking", "survey", "both"))
    ap.add_argument("--algo", default="es", choices=("es", "cem"))
    ap.add_argument("--budget-tracking", type=int, default=40_000_000)
    ap.add_argument("--minutes-tracking", type=float, default=9.0)
    ap.add_argument("--budget-survey", type=int, default=40_000_000)
    ap.add_argument("--minutes-survey", type=float, default=9.0)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="also write each trained policy's folder under OUT")
    a = ap.parse_args()
    lines = []
    if a.env in ("tracking", "both"):
        print(f"{TRACKING_ID}: training {a.algo}", flush=True)
        res, wall = trained(TRACKING_ID, a.algo, a.budget_tracking, a.minutes_tracking, a.seed, a.out)
        me = summary(evaluate_policy(TRACKING_ID, res.policy, a.episodes, EVAL_SEED))
        pd = summary(evaluate(TRACKING_ID, "pd", a.episodes, EVAL_SEED))
        rnd = summary(evaluate(TRACKING_ID, "random", a.episodes, EVAL_SEED))
        ratio = me["return"] / pd["return"]
        lines += [
            f"\n{TRACKING_ID}: {a.algo}, {res.curve[-1]['env_steps']:,} env steps, "
            f"{len(res.curve)} generations, {wall:.0f} s; {a.episodes} eval episodes, seeds {EVAL_SEED}..",
            f"{'policy':<10} {'return':>10} {'std':>9} {'ct_rmse_m':>12} {'energy_kJ':>10} {'steps':>7}",
            row("trained", me, "cross_track_rmse_m"),
            row("pd", pd, "cross_track_rmse_m"),
            row("random", rnd, "cross_track_rmse_m"),
            f"trained / pd return = {ratio:.3f} (target >= {TARGET_TRACKING_RATIO}: "
            f"{'met' if ratio >= TARGET_TRACKING_RATIO else 'MISSED'})",
        ]
        print("\n".join(lines[-7:]), flush=True)
    if a.env in ("survey", "both"):
        print(f"{SURVEY_ID}: training {a.algo}", flush=True)
        res, wall = trained(SURVEY_ID, a.algo, a.budget_survey, a.minutes_survey, a.seed, a.out)
        me = summary(evaluate_policy(SURVEY_ID, res.policy, a.episodes, EVAL_SEED))
        lm = summary(evaluate(SURVEY_ID, "lawnmower", a.episodes, EVAL_SEED))
        rnd = summary(evaluate(SURVEY_ID, "random", a.episodes, EVAL_SEED))
        vs_rnd = rnd["map_rmse_nT"] / me["map_rmse_nT"]
        vs_lm = me["map_rmse_nT"] / lm["map_rmse_nT"]
        lines += [
            f"\n{SURVEY_ID}: {a.algo}, {res.curve[-1]['env_steps']:,} env steps, "
            f"{len(res.curve)} generations, {wall:.0f} s; {a.episodes} eval episodes, seeds {EVAL_SEED}..",
            f"{'policy':<10} {'return':>10} {'std':>9} {'map_rmse_nT':>12} {'energy_kJ':>10} {'steps':>7}",
            row("trained", me, "map_rmse_nT"),
            row("lawnmower", lm, "map_rmse_nT"),
            row("random", rnd, "map_rmse_nT"),
            f"random / trained map RMSE = {vs_rnd:.3f} (target >= {TARGET_SURVEY_VS_RANDOM}: "
            f"{'met' if vs_rnd >= TARGET_SURVEY_VS_RANDOM else 'MISSED'})",
            f"trained / lawnmower map RMSE = {vs_lm:.3f} (target <= {TARGET_SURVEY_VS_LAWNMOWER}: "
            f"{'met' if vs_lm <= TARGET_SURVEY_VS_LAWNMOWER else 'MISSED'}); energy trained "
            f"{me['energy_kJ']:.0f} kJ, lawnmower {lm['energy_kJ']:.0f} kJ",
        ]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
