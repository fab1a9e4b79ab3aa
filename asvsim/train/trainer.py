"""The training loop: a population of policies evaluated in one rollout of the native vector env.

Each generation the optimiser (:mod:`asvsim.train.es` or :mod:`asvsim.train.cem`) proposes
M - 1 parameter vectors; with the current centre they make M members, and member m drives
the block of rows [m E, (m + 1) E) of one native vector env of M x E rows
(``E = episodes_per_member``). Every block plays the same E episodes (row seeds
``s_g + (i mod E)``, s_g drawn from the trainer's Generator; common random numbers, so
members are compared on identical plans and fields), one episode per row.

Episode ends: the vector env is made with ``autoreset_mode="Disabled"``, so a row that
terminates or truncates is never reset inside a generation; its return stops accumulating at
the step whose ``terminated | truncated`` is set (that step's reward included), its later
actions are zeros and are not counted, and the rollout stops when every row has ended. The
next generation resets every row with new seeds. ``env_steps`` counts the steps of rows
still in their episode (what the agents experienced), and the budget is in those steps.

Everything is deterministic under ``seed``: one numpy Generator gives the initial
parameters, the populations and the episode seeds; the env rows are seeded from it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from asvsim.envs import ENTRY_POINTS
from asvsim.errors import TrainingError
from asvsim.train.cem import CEMConfig, CrossEntropyMethod
from asvsim.train.es import ESConfig, EvolutionStrategy
from asvsim.train.policy import ObsNormalizer, Policy, PolicySpec

ALGORITHMS = ("es", "cem")
#: default rows of the vector env (the population is derived from it)
DEFAULT_NUM_ENVS = 264
#: default episodes (rows) per population member
DEFAULT_EPISODES_PER_MEMBER = 4
#: smallest number of members: the centre and at least one pair of perturbations
MIN_MEMBERS = 3
#: numba threads the env kernel runs on during training: one by default, since on a shared
#: (oversubscribed) machine the parallel kernel's threads wait for each other and a step of a
#: few hundred rows ran 3-28x slower on two threads than on one (measured on the 2-core box)
DEFAULT_THREADS = 1
#: episode seeds are drawn below this bound (so seed + row stays a valid 32-bit seed)
SEED_BOUND = 2**31 - 1


@dataclass(frozen=True)
class TrainConfig:
    """What to train and how.

    Attributes
    ----------
    env_id : an asvsim environment id.
    algo : "es" or "cem".
    budget_steps : env steps (of rows still in their episode) to train for; the loop stops
        after the generation that reaches it.
    seed : seed of the trainer's Generator.
    num_envs : rows of the vector env; the population is num_envs // episodes_per_member
        members, the centre included (ES rounds the others down to pairs).
    episodes_per_member : episodes (rows) each member is scored on, its fitness being their
        mean return.
    hidden : hidden units of the policy (0: linear).
    threads : numba threads of the env kernel while training (restored afterwards); None
        leaves numba's setting.
    max_wall_s : optional wall-clock limit (s): training also stops after the generation
        that passes it (the result then depends on the machine's speed, not only the seed).
    es, cem : the algorithms' hyperparameters (the population fields are set from num_envs).
    env_kwargs : keywords of the environment (``gym.make_vec``).
    """

    env_id: str
    algo: str = "es"
    budget_steps: int = 2_000_000
    seed: int = 0
    num_envs: int = DEFAULT_NUM_ENVS
    episodes_per_member: int = DEFAULT_EPISODES_PER_MEMBER
    hidden: int = 0
    threads: int | None = DEFAULT_THREADS
    max_wall_s: float | None = None
    es: ESConfig = ESConfig()
    cem: CEMConfig = CEMConfig()
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.env_id not in ENTRY_POINTS:
            raise TrainingError(f"ENV_ID {self.env_id!r} unknown; allowed: {', '.join(ENTRY_POINTS)}")
        if self.algo not in ALGORITHMS:
            raise TrainingError(f"--algo {self.algo!r} unknown; allowed: {', '.join(ALGORITHMS)}")
        for name, lo in (("budget_steps", 1), ("num_envs", 1), ("episodes_per_member", 1), ("hidden", 0)):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < lo:
                raise TrainingError(f"{name} = {v!r} must be an integer >= {lo}")
        if self.threads is not None and (not isinstance(self.threads, (int, np.integer)) or self.threads < 1):
            raise TrainingError(f"threads = {self.threads!r} must be an integer >= 1")
        if self.seed < 0:
            raise TrainingError(f"seed = {self.seed} must be >= 0")
        blocks = self.num_envs // self.episodes_per_member
        if blocks < MIN_MEMBERS:
            raise TrainingError(
                f"num_envs = {self.num_envs} gives {blocks} member(s) of {self.episodes_per_member} "
                f"episode(s); need at least {MIN_MEMBERS} (num_envs >= "
                f"{MIN_MEMBERS * self.episodes_per_member})"
            )

    @property
    def searched(self) -> int:
        """Members the optimiser proposes per generation (the centre excluded)."""
        blocks = self.num_envs // self.episodes_per_member
        return 2 * ((blocks - 1) // 2) if self.algo == "es" else blocks - 1

    def optimiser_config(self) -> ESConfig | CEMConfig:
        """The algorithm's hyperparameters with the population set from ``num_envs``."""
        import dataclasses

        if self.algo == "es":
            return dataclasses.replace(self.es, pairs=self.searched // 2)
        return dataclasses.replace(self.cem, population=self.searched)


@dataclass
class TrainResult:
    """A finished training: the policy, the learning curve, the settings.

    ``curve`` rows: generation, env_steps (cumulative), mean_return and best_return (over the
    searched members' fitness), center_return (the centre's fitness), wall_s (cumulative).
    """

    policy: Policy
    curve: list[dict[str, float]]
    config: TrainConfig
    rows: int


CURVE_COLUMNS = ("generation", "env_steps", "mean_return", "best_return", "center_return", "wall_s")


def rollout(
    envs: gym.vector.VectorEnv,
    spec: PolicySpec,
    params: np.ndarray,
    norm: ObsNormalizer,
    seeds: list[int],
) -> tuple[np.ndarray, int]:
    """One episode per row, member m driving rows [m E, (m + 1) E).

    Parameters
    ----------
    envs : native vector env with ``autoreset_mode="Disabled"`` and M x E rows.
    spec, params : the policy and the members' parameters (M, n_params).
    norm : normalisation used (frozen); every observation of a row in its episode is added to
        its running sums.
    seeds : one reset seed per row.

    Returns
    -------
    returns : ndarray (rows,), each row's episode return.
    steps : env steps of rows in their episode.
    """
    n, m = envs.num_envs, len(params)
    obs, _ = envs.reset(seed=seeds)
    ret = np.zeros(n)
    alive = np.ones(n, bool)
    steps = 0
    while alive.any():
        norm.update(obs[alive])
        z = norm.normalize(obs).reshape(m, n // m, -1)
        act = spec.act_batch(params, z).reshape(n, -1)
        act[~alive] = 0.0  # ended rows: the env still steps them, nothing is counted
        obs, rew, term, trunc, _ = envs.step(act.astype(np.float32))
        ret[alive] += rew[alive]
        steps += int(alive.sum())
        alive &= ~(term | trunc)
    return ret, steps


def make_vector_env(config: TrainConfig, rows: int) -> gym.vector.VectorEnv:
    """The native vector env of ``rows`` rows, autoreset disabled (see the module notes)."""
    import asvsim.envs  # noqa: F401  (registers the ids)

    envs = gym.make_vec(
        config.env_id,
        num_envs=rows,
        vectorization_mode="vector_entry_point",
        autoreset_mode="Disabled",
        **config.env_kwargs,
    )
    space = envs.single_observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        envs.close()
        raise TrainingError(f"{config.env_id}: the trainer needs a flat Box observation, env has {space}")
    return envs


def train(
    config: TrainConfig, progress: Callable[[int, dict[str, float]], None] | None = None
) -> TrainResult:
    """Train a policy (see the module notes); ``progress(env_steps, curve_row)`` after each generation."""
    import numba

    threads_before = numba.get_num_threads()
    if config.threads is not None:
        numba.set_num_threads(min(config.threads, numba.config.NUMBA_NUM_THREADS))
    try:
        return _train(config, progress)
    finally:
        numba.set_num_threads(threads_before)


def _train(config: TrainConfig, progress) -> TrainResult:
    rng = np.random.default_rng(config.seed)
    members = config.searched + 1
    e = config.episodes_per_member
    rows = members * e
    envs = make_vector_env(config, rows)
    try:
        spec = PolicySpec(
            int(envs.single_observation_space.shape[0]), int(envs.single_action_space.shape[0]), config.hidden
        )
        theta0 = spec.initial_params(rng)
        opt_cfg = config.optimiser_config()
        algo = EvolutionStrategy if config.algo == "es" else CrossEntropyMethod
        opt = algo(theta0, opt_cfg)
        norm = ObsNormalizer(spec.obs_dim)
        curve: list[dict[str, float]] = []
        env_steps, t0, gen = 0, time.perf_counter(), 0
        while env_steps < config.budget_steps and (
            config.max_wall_s is None or time.perf_counter() - t0 < config.max_wall_s
        ):
            used_mean, used_std = norm.mean.copy(), norm.std.copy()
            pop = opt.ask(rng)
            params = np.vstack([pop, opt.center[None]])
            s = int(rng.integers(SEED_BOUND - e))
            ret, steps = rollout(envs, spec, params, norm, [s + i % e for i in range(rows)])
            fit = ret.reshape(members, e).mean(axis=1)
            opt.tell(fit[:-1])
            norm.freeze()
            env_steps += steps
            row = {
                "generation": gen,
                "env_steps": env_steps,
                "mean_return": float(fit[:-1].mean()),
                "best_return": float(fit[:-1].max()),
                "center_return": float(fit[-1]),
                "wall_s": time.perf_counter() - t0,
            }
            curve.append(row)
            gen += 1
            if progress is not None:
                progress(env_steps, row)
    finally:
        envs.close()
    # the final centre was fitted under the last generation's normalisation: keep that pair
    policy = Policy(spec, opt.center.copy(), used_mean, used_std, config.env_id)
    return TrainResult(policy, curve, config, rows)
