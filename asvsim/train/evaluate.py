"""Episodes of a trained policy on the single env, scored like the baselines."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from asvsim.envs.baselines import EpisodeResult, run_episode
from asvsim.errors import TrainingError
from asvsim.train.policy import POLICY_FILE, Policy, load_policy


def is_policy_folder(name: str) -> bool:
    """True when ``name`` is a folder holding a trained policy."""
    return (Path(name) / POLICY_FILE).is_file()


def evaluate_policy(
    env_id: str, policy: Policy, episodes: int, seed: int = 0, **env_kwargs: Any
) -> list[EpisodeResult]:
    """``episodes`` episodes of ``policy``, episode k reset with seed ``seed + k`` (as
    :func:`asvsim.envs.baselines.evaluate`); TrainingError if it was trained on another env
    or its observation length differs."""
    import asvsim.envs  # noqa: F401  (registers the ids)

    if policy.env_id and policy.env_id != env_id:
        raise TrainingError(f"policy was trained on {policy.env_id}, not {env_id}")
    env = gym.make(env_id, **env_kwargs)
    try:
        if env.observation_space.shape != (policy.spec.obs_dim,):
            raise TrainingError(
                f"policy takes {policy.spec.obs_dim} observation components, {env_id} gives "
                f"{env.observation_space.shape}"
            )
        return [run_episode(env, policy, seed=seed + k) for k in range(episodes)]
    finally:
        env.close()


def evaluate_folder(env_id: str, folder: str, episodes: int, seed: int = 0, **env_kwargs: Any):
    """:func:`evaluate_policy` of the policy saved in ``folder``."""
    return evaluate_policy(env_id, load_policy(folder), episodes, seed, **env_kwargs)
