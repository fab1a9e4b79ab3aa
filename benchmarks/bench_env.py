"""Environment speed: single-env steps/s, native vector env-steps/s, against SyncVectorEnv.

For each environment: a single env made with ``gymnasium.make`` (random actions, reset on
episode end); the native vector env (``vectorization_mode="vector_entry_point"``) at
N envs; and, as the baseline in the same run, gymnasium's ``SyncVectorEnv`` over N single
envs (timed on fewer steps, reported per env-step so the figures compare directly). The
native and the SyncVectorEnv timings alternate over ``--rounds`` rounds and each keeps its
best, so a slow spell of a shared machine does not favour either.
Every env step is one control period (default 0.25 s = 5 RK4 steps of 0.05 s); the
``--substeps`` option measures another control period.

Targets on 2 cores: single >= 5,000 steps/s; native vector >= 500,000 env-steps/s at
N = 1024 and >= 50x the SyncVectorEnv figure. The machine may be shared: the script
prints the load average beside the figures. It leaves the OpenMP wait policy of numba's
default threading layer as the caller has it (what a user of the env gets): by default a
worker thread spins briefly after a parallel kernel call (``GOMP_SPINCOUNT``), which covers
the Python between two steps, and then sleeps. On an oversubscribed machine
``OMP_WAIT_POLICY=PASSIVE`` (sleep at once) is the better choice; the script prints the
policy in effect.

Run: .venv/bin/python benchmarks/bench_env.py [--num-envs 1024] [--env survey|tracking|both]
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numba
import numpy as np
from gymnasium.vector import SyncVectorEnv

import asvsim.envs  # noqa: F401  (registers the ids)

ENVS = {"survey": "asvsim/SurveyPlanning-v0", "tracking": "asvsim/WaypointTracking-v0"}
TARGET_SINGLE = 5_000.0
TARGET_VECTOR = 500_000.0
TARGET_RATIO = 50.0


def _actions(rng: np.random.Generator, shape: tuple[int, ...], k: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (k, *shape)).astype(np.float32)


def single_steps_per_s(env_id: str, steps: int, **kw) -> float:
    """Random-action steps per second of one env from ``gymnasium.make`` (resets included)."""
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    acts = _actions(np.random.default_rng(0), (2,), 256)
    for a in acts[:50]:  # warm-up (numba compile / cache load)
        env.step(a)
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, _ = env.step(acts[k % 256])
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def vector_env_steps_per_s(envs, steps: int) -> tuple[float, int]:
    """Env-steps per second of a vector env under random actions; also the episode ends seen."""
    n = envs.num_envs
    envs.reset(seed=0)
    acts = _actions(np.random.default_rng(1), (n, 2), 16)
    envs.step(acts[0])
    ends = 0
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, _ = envs.step(acts[k % 16])
        ends += int(np.sum(term | trunc))
    return steps * n / (time.perf_counter() - t0), ends


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one block per environment."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--single-steps", type=int, default=5000)
    ap.add_argument("--vector-steps", type=int, default=200)
    ap.add_argument("--sync-steps", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3, help="alternating native / sync rounds (best of each)")
    ap.add_argument(
        "--substeps", type=int, default=None, help="RK4 steps per control period (default: env default)"
    )
    ap.add_argument("--env", choices=(*ENVS, "both"), default="both")
    args = ap.parse_args(argv)
    kw = {} if args.substeps is None else {"substeps": args.substeps}
    n = args.num_envs
    print(
        f"cores {os.cpu_count()}, numba threads {numba.get_num_threads()}, "
        f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'default')}, "
        f"NUMBA_THREADING_LAYER={os.environ.get('NUMBA_THREADING_LAYER', 'default')}, "
        f"load average {os.getloadavg()}"
    )
    ok = True
    for key in ENVS if args.env == "both" else (args.env,):
        env_id = ENVS[key]
        single = single_steps_per_s(env_id, args.single_steps, **kw)
        vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
        sync = SyncVectorEnv([lambda env_id=env_id: gym.make(env_id, **kw) for _ in range(n)])
        # alternate the two over several rounds and keep each one's best (timeit's rule): a
        # shared machine's slow spells then hit neither figure more than the other
        rounds = [
            (vector_env_steps_per_s(vec, args.vector_steps), vector_env_steps_per_s(sync, args.sync_steps)[0])
            for _ in range(args.rounds)
        ]
        vec.close()
        sync.close()
        native, ends = max(r[0] for r in rounds)
        base = max(r[1] for r in rounds)
        ratio = native / base
        checks = (single >= TARGET_SINGLE, native >= TARGET_VECTOR, ratio >= TARGET_RATIO)
        ok &= all(checks)
        mark = ["ok" if c else "BELOW TARGET" for c in checks]
        print(f"{env_id} (substeps {kw.get('substeps', 'default')}):")
        print(
            f"  single env            {single:12,.0f} steps/s      (target {TARGET_SINGLE:,.0f}: {mark[0]})"
        )
        print(
            f"  native vector N={n:<5d} {native:12,.0f} env-steps/s  "
            f"(target {TARGET_VECTOR:,.0f}: {mark[1]}; {ends} episode ends)"
        )
        print(
            f"  SyncVectorEnv N={n:<5d} {base:12,.0f} env-steps/s  (baseline, {args.sync_steps} steps; "
            f"best of {args.rounds} rounds, each round's ratio: "
            f"{', '.join(f'{r[0][0] / r[1]:.0f}x' for r in rounds)})"
        )
        print(f"  native / sync ratio   {ratio:12.1f}x            (target {TARGET_RATIO:.0f}x: {mark[2]})")
    print(f"threading layer used: {numba.threading_layer()}; load average after {os.getloadavg()}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
