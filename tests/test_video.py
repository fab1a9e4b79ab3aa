"""An episode seen: frames from the rgb_array renderer, written as a GIF, and env-eval --video."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from PIL import Image

import asvsim.envs  # noqa: F401
from asvsim.cli import main
from asvsim.envs.baselines import make_policy
from asvsim.train.video import episode_frames, write_gif

TRACK = "asvsim/WaypointTracking-v0"


def test_frames_are_the_episode_the_renderer_draws(tmp_path):
    frames = episode_frames(TRACK, make_policy(TRACK, "pd", seed=0), seed=3, max_steps=40, max_frames=10)
    assert len(frames) == 11  # the reset frame, then every 4th step up to the 40th
    env = gym.make(TRACK, render_mode="rgb_array")
    env.reset(seed=3)
    np.testing.assert_array_equal(frames[0], env.render())  # the same episode start
    env.close()
    assert frames[0].dtype == np.uint8 and frames[0].ndim == 3 and frames[0].shape[2] == 3
    assert not np.array_equal(frames[0], frames[-1])  # the vessel moved
    path = write_gif(frames, tmp_path / "ep.gif")
    with Image.open(path) as im:
        assert im.n_frames == len(frames) and im.size == (frames[0].shape[1], frames[0].shape[0])
        im.seek(len(frames) - 1)
        last = np.asarray(im.convert("RGB"))
    # GIF quantises to a palette: the renderer's few flat colours survive nearly exactly
    assert np.mean(np.all(last == frames[-1], axis=2)) > 0.95


def test_env_eval_video_writes_one_gif_per_policy_or_refuses_first(tmp_path, capsys):
    out = tmp_path / "videos"
    args = ["env-eval", TRACK, "--policy", "pd", "--episodes", "1"]
    assert main([*args, "--video", str(out)]) == 0
    assert (out / "pd.gif").is_file() and (out / "manifest.json").is_file()
    with Image.open(out / "pd.gif") as im:
        assert im.n_frames > 2
    afile = tmp_path / "afile"
    afile.write_text("x")
    capsys.readouterr()
    assert main([*args, "--video", str(afile)]) == 2
    err = capsys.readouterr()
    assert "--video" in err.err and "pd" not in err.out  # refused before any episode ran
    assert afile.read_text() == "x"
