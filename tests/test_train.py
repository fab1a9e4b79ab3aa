"""The trainer (asvsim.train) and its commands: it learns, it is deterministic, its files load.

The learning tests use a reduced WaypointTracking task (3 waypoints, 40 s episodes) so a
training of ~100k env steps takes seconds; the learned policy is scored on episodes it did
not train on, against the random and the PD baselines measured in the same test.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import asvsim.envs  # noqa: F401  (registers the ids)
from asvsim.cli import main
from asvsim.envs import TRACKING_ID
from asvsim.envs.baselines import PDPolicy, RandomPolicy, run_episode
from asvsim.errors import TrainingError
from asvsim.train.es import ESConfig, centered_ranks
from asvsim.train.evaluate import evaluate_policy
from asvsim.train.policy import ObsNormalizer, Policy, PolicySpec, load_policy
from asvsim.train.trainer import TrainConfig, make_vector_env, rollout, train

#: the reduced task: short plans and episodes (160 control periods)
SMALL = {"n_waypoints": 3, "time_limit_s": 40.0}
#: held-out evaluation episodes (training draws its seeds from [0, 2**31))
EVAL_SEEDS = range(100, 108)
#: the trained policy must close this fraction of the random -> PD gap in mean return
LEARN_FRACTION = 0.3
LEARN_BUDGET = 100_000


def small_config(algo: str, seed: int = 0, budget: int = LEARN_BUDGET, **kw) -> TrainConfig:
    return TrainConfig(
        TRACKING_ID, algo=algo, budget_steps=budget, seed=seed, num_envs=34, episodes_per_member=2,
        env_kwargs=SMALL, **kw,
    )  # fmt: skip


def mean_return(policy) -> float:
    env = gym.make(TRACKING_ID, **SMALL)
    try:
        return float(np.mean([run_episode(env, policy, seed=s).episode_return for s in EVAL_SEEDS]))
    finally:
        env.close()


@pytest.fixture(scope="module")
def baselines() -> tuple[float, float]:
    return mean_return(RandomPolicy(0)), mean_return(PDPolicy())


@pytest.mark.parametrize("algo", ["es", "cem"])
def test_trainer_learns_the_reduced_tracking_task(algo, baselines):
    random_ret, pd_ret = baselines
    result = train(small_config(algo))
    trained = mean_return(result.policy)
    gap = pd_ret - random_ret
    assert gap > 0
    assert trained - random_ret > LEARN_FRACTION * gap, (
        f"{algo}: trained {trained:.2f}, random {random_ret:.2f}, pd {pd_ret:.2f}"
    )
    assert result.curve[-1]["env_steps"] >= LEARN_BUDGET


@pytest.mark.parametrize("algo", ["es", "cem"])
def test_training_is_deterministic_under_a_seed(algo):
    def curve(seed):
        r = train(small_config(algo, seed=seed, budget=15_000))
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in r.curve], r.policy.params

    a, pa = curve(3)
    b, pb = curve(3)
    c, pc = curve(4)
    assert a == b and np.array_equal(pa, pb)
    assert a != c and not np.array_equal(pa, pc)


def test_rollout_returns_equal_single_env_episodes():
    """Each row's return stops at its own episode end: equal to the single env's episode."""
    cfg = small_config("cem", budget=1)
    rng = np.random.default_rng(1)
    envs = make_vector_env(cfg, 3)
    spec = PolicySpec(envs.single_observation_space.shape[0], 2)
    params = rng.normal(0, 0.5, (1, spec.n_params))
    norm = ObsNormalizer(spec.obs_dim)
    seeds = [5, 6, 7]
    ret, steps = rollout(envs, spec, params, norm, seeds)
    envs.close()
    pol = Policy(spec, params[0], norm.mean, norm.std)
    env = gym.make(TRACKING_ID, **SMALL)
    single = [run_episode(env, pol, seed=s) for s in seeds]
    np.testing.assert_allclose(ret, [r.episode_return for r in single], rtol=1e-9, atol=1e-9)
    assert steps == sum(r.steps for r in single)
    assert norm.count == steps  # every observation seen in an episode, none after it


def test_policy_save_load_round_trip(tmp_path):
    spec = PolicySpec(15, 2, hidden=8)
    rng = np.random.default_rng(0)
    pol = Policy(
        spec, rng.normal(size=spec.n_params), rng.normal(size=15), rng.uniform(0.5, 2, 15), TRACKING_ID
    )
    pol.save(tmp_path)
    back = load_policy(tmp_path)
    obs = rng.normal(size=(50, 15)).astype(np.float32)
    assert back.spec == spec and back.env_id == TRACKING_ID
    assert np.array_equal(pol.act(obs), back.act(obs))
    with pytest.raises(TrainingError):
        load_policy(tmp_path / "nothing")


def test_es_ranks_and_normalizer():
    np.testing.assert_allclose(centered_ranks(np.array([3.0, -1.0, 10.0])), [0.0, -0.5, 0.5])
    norm = ObsNormalizer(2)
    norm.update(np.array([[1.0, 5.0], [3.0, 5.0]]))
    np.testing.assert_array_equal(norm.mean, [0, 0])  # frozen until freeze()
    norm.freeze()
    np.testing.assert_allclose(norm.mean, [2.0, 5.0])
    assert norm.std[0] == pytest.approx(1.0) and norm.std[1] > 0  # constant component: floor
    assert ESConfig().pairs > 0


@pytest.mark.parametrize(
    "args",
    [
        ["asvsim/Nope-v0"],
        [TRACKING_ID, "--algo", "ppo"],
        [TRACKING_ID, "--budget-steps", "0"],
        [TRACKING_ID, "--num-envs", "0"],
    ],
)
def test_train_command_rejects_bad_input(args, tmp_path, capsys):
    assert main(["train", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("asvsim train: error: ")
    assert not (tmp_path / "o").exists()


def test_train_command_and_env_eval_with_the_folder(tmp_path, capsys):
    out = tmp_path / "mypolicy"
    argv = ["train", TRACKING_ID, "--algo", "cem", "--budget-steps", "3000", "--num-envs", "6",
            "--episodes-per-member", "2", "--seed", "1", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    for name in ("policy.npz", "config.json", "curve.csv", "curve.png"):
        assert (out / name).stat().st_size > 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["env_id"] == TRACKING_ID and cfg["algo"] == "cem" and cfg["seed"] == 1
    assert cfg["budget_steps"] == 3000 and "asvsim_version" in cfg and "population" in cfg["hyperparameters"]
    lines = (out / "curve.csv").read_text().splitlines()
    assert lines[0] == "generation,env_steps,mean_return,best_return,center_return,wall_s" and len(lines) >= 2
    capsys.readouterr()
    js = tmp_path / "scores.json"
    assert main(["env-eval", TRACKING_ID, "--policy", "pd", "--policy", str(out), "--episodes", "1",
                 "--json", str(js)]) == 0  # fmt: skip
    table = capsys.readouterr().out
    assert "mypolicy" in table and "pd" in table
    scores = json.loads(js.read_text())
    assert set(scores) == {"pd", "mypolicy"}
    for v in scores.values():
        assert set(v) == {"mean_return", "std_return", "cross_track_rmse_m", "energy_kJ"}
    # the folder's policy scores as evaluate_policy does
    res = evaluate_policy(TRACKING_ID, load_policy(out), 1, 0)
    assert scores["mypolicy"]["mean_return"] == pytest.approx(res[0].episode_return)


def test_env_eval_rejects_a_policy_of_another_env(tmp_path, capsys):
    spec = PolicySpec(15, 2)
    Policy(spec, np.zeros(spec.n_params), np.zeros(15), np.ones(15), TRACKING_ID).save(tmp_path / "p")
    assert (
        main(["env-eval", "asvsim/SurveyPlanning-v0", "--policy", str(tmp_path / "p"), "--episodes", "1"])
        == 2
    )
    assert "trained on" in capsys.readouterr().err


def test_cli_defaults_match_the_trainer():
    """The command repeats the trainer's defaults (so its parser imports nothing heavy)."""
    from asvsim.commands import train as cmd
    from asvsim.train import trainer

    assert cmd.ALGOS == trainer.ALGORITHMS
    assert cmd.DEFAULT_NUM_ENVS == trainer.DEFAULT_NUM_ENVS
    assert cmd.DEFAULT_EPISODES_PER_MEMBER == trainer.DEFAULT_EPISODES_PER_MEMBER
    assert cmd.DEFAULT_ALGO == TrainConfig.algo
    assert cmd.DEFAULT_BUDGET_STEPS == TrainConfig.budget_steps
    assert cmd.DEFAULT_THREADS == trainer.DEFAULT_THREADS
