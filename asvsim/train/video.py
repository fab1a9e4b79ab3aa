"""An episode seen: frames of one episode from the environment's ``rgb_array`` renderer, as an
animated GIF (Pillow, which matplotlib already installs; no video codec needed).

The episode is the one :func:`asvsim.envs.baselines.run_episode` would score for the same
policy and seed: ``reset(seed=seed)``, then the policy's actions until the episode ends or
``max_steps``. One frame is kept every ``frame_every_steps`` steps (the first and the last
always), at most :data:`MAX_FRAMES` frames, so an hour-long survey episode stays a small file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

#: Most frames kept in one GIF (a longer episode is sampled more sparsely).
MAX_FRAMES = 240
#: Display time of a frame in the GIF (ms): 10 frames per second.
FRAME_MS = 100


def episode_frames(
    env_id: str,
    policy: Any,
    seed: int = 0,
    max_steps: int | None = None,
    max_frames: int = MAX_FRAMES,
    **env_kwargs: Any,
) -> list[np.ndarray]:
    """The frames (H, W, 3 uint8 arrays) of one episode of ``policy`` on ``env_id``.

    The policy is called as the baselines are (``policy.reset(env.unwrapped)``, then
    ``policy(obs)``). Frames are kept every ``ceil(steps / max_frames)`` steps of the episode
    length (``max_steps``, or the env's truncation: ``time_limit_s / control_period_s`` of its
    config), plus the final frame.
    """
    import gymnasium as gym

    import asvsim.envs  # noqa: F401  (registers the ids)

    env = gym.make(env_id, render_mode="rgb_array", **env_kwargs)
    try:
        obs, _info = env.reset(seed=seed)
        policy.reset(env.unwrapped)
        c = env.unwrapped.config
        limit = max_steps or int(np.ceil(c.time_limit_s / c.control_period_s))  # the env's truncation
        every = max(1, -(-int(limit) // max_frames))
        frames = [np.asarray(env.render())]
        steps = 0
        while True:
            obs, _r, term, trunc, _info = env.step(policy(obs))
            steps += 1
            done = term or trunc or (max_steps is not None and steps >= max_steps)
            if done or steps % every == 0:
                frames.append(np.asarray(env.render()))
            if done:  # the reset frame, at most max_frames on the way, and always the last
                return frames if len(frames) <= max_frames + 1 else frames[:max_frames] + frames[-1:]
    finally:
        env.close()


def write_gif(frames: list[np.ndarray], path: str | os.PathLike, frame_ms: int = FRAME_MS) -> Path:
    """Write ``frames`` as an animated GIF (looping) at ``path``."""
    from PIL import Image

    images = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
    path = Path(path)
    images[0].save(path, save_all=True, append_images=images[1:], duration=frame_ms, loop=0)
    return path
