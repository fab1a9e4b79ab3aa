"""Tests of the gymnasium environments (asvsim.envs): conventions, physics bookkeeping, baselines."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st

import asvsim.envs  # noqa: F401  (registers the ids)
from asvsim.envs import SURVEY_ID, TRACKING_ID
from asvsim.envs.baselines import make_policy, run_episode
from asvsim.envs.mapfilter import bilinear, local_update, point_in_polygon
from asvsim.envs.noise import normal_at
from asvsim.envs.survey_planning import TERMINATION_REASONS as SURVEY_REASONS
from asvsim.envs.waypoint_tracking import TERMINATION_REASONS as TRACKING_REASONS
from asvsim.errors import ScenarioError
from asvsim.sensors.magnetometer import DEFAULT_NOISE_DENSITY_NT_RTHZ, noise_std_nT
from asvsim.vessel.disturbances import Environment
from asvsim.vessel.layout import P_VBUS, X_CP, X_CS, X_E, X_N, X_U
from asvsim.vessel.thrusters import current_A

IDS = (SURVEY_ID, TRACKING_ID)
LEFT_AREA = {v: k for k, v in SURVEY_REASONS.items()}["left_area"]
GROUNDED = {v: k for k, v in SURVEY_REASONS.items()}["grounded"]
BATTERY = {v: k for k, v in SURVEY_REASONS.items()}["battery_empty"]
COMPLETED = {v: k for k, v in TRACKING_REASONS.items()}["completed"]


def _strict_check(env: gym.Env) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)


# ---------------------------------------------------------------------- gymnasium conventions
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes_without_warnings(env_id, render_mode):
    _strict_check(gym.make(env_id, render_mode=render_mode))


@pytest.mark.parametrize(
    "options", [{"action_mode": "thrust"}, {"action_mode": "waypoint"}, {"map_observation": True}]
)
def test_check_env_survey_variants(options):
    _strict_check(gym.make(SURVEY_ID, **options))


def test_registration_has_vector_entry_point():
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.entry_point and spec.vector_entry_point


def _rollout_pair(env_id, mode, n, steps, seed, **kw):
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw)
    ref = SyncVectorEnv([lambda: gym.make(env_id, **kw) for _ in range(n)], autoreset_mode=mode)
    assert vec.metadata["autoreset_mode"] == mode
    o1, _ = vec.reset(seed=seed)
    o2, _ = ref.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(seed)
    ends = 0
    for _ in range(steps):
        a = rng.uniform(-1.3, 1.3, (n, 2)).astype(np.float32)  # some components get clipped
        r1, r2 = vec.step(a), ref.step(a)
        for j in range(4):  # obs, reward, terminated, truncated: bit for bit
            np.testing.assert_array_equal(r1[j], r2[j])
        if mode == AutoresetMode.SAME_STEP and "_final_obs" in r2[4]:
            np.testing.assert_array_equal(r1[4]["_final_obs"], r2[4]["_final_obs"])
            for i in np.flatnonzero(r2[4]["_final_obs"]):
                np.testing.assert_array_equal(r1[4]["final_obs"][i], r2[4]["final_obs"][i])
        ends += int(np.sum(r1[2] | r1[3]))
    return ends


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_make_vec_equals_single_envs_step_for_step(env_id, mode):
    ends = _rollout_pair(env_id, mode, n=3, steps=90, seed=11, time_limit_s=8.0)
    assert ends >= 3  # autoreset was exercised (time limit of 32 steps)


@pytest.mark.parametrize("env_id", IDS)
def test_vector_equals_single_with_disturbances(env_id):
    rough = Environment(
        current_speed_mps=0.2,
        current_direction_rad=1.0,
        current_variation=0.2,
        wind_speed_mps=6.0,
        gust_intensity=0.2,
        wave_height_m=0.3,
        wave_period_s=2.5,
    )
    ends = _rollout_pair(
        env_id, AutoresetMode.NEXT_STEP, n=2, steps=50, seed=3, environment=rough, time_limit_s=6.0
    )
    assert ends >= 2


def test_env_randomness_does_not_depend_on_n():
    def first_rows(n):
        vec = gym.make_vec(SURVEY_ID, num_envs=n, vectorization_mode="vector_entry_point")
        obs, _ = vec.reset(seed=5)
        out = [obs[:2].copy()]
        for k in range(20):
            a = np.tile([[math.sin(k), 0.5]], (n, 1)).astype(np.float32)
            out.append(vec.step(a)[0][:2].copy())
        return np.array(out)

    np.testing.assert_array_equal(first_rows(2), first_rows(5))


def test_next_step_autoreset_ignores_action_and_returns_first_obs():
    vec = gym.make_vec(TRACKING_ID, num_envs=2, vectorization_mode="vector_entry_point", time_limit_s=1.0)
    vec.reset(seed=0)
    a = np.zeros((2, 2), np.float32)
    for _ in range(4):
        _, _, term, trunc, _ = vec.step(a)
    assert trunc.all() and not term.any()
    obs, rew, term, trunc, info = vec.step(np.ones((2, 2), np.float32))
    np.testing.assert_array_equal(rew, 0.0)
    assert not (term | trunc).any()
    np.testing.assert_array_equal(info["time_s"], 0.0)
    assert vec.observation_space.contains(obs)


def test_same_step_autoreset_gives_final_obs_and_new_episode():
    vec = gym.make_vec(
        TRACKING_ID,
        num_envs=2,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        time_limit_s=1.0,
    )
    vec.reset(seed=0)
    a = np.zeros((2, 2), np.float32)
    for _ in range(3):
        _, _, _, trunc, info = vec.step(a)
        assert not trunc.any()
    obs, _, _, trunc, info = vec.step(a)
    assert trunc.all()
    assert info["_final_obs"].all()
    np.testing.assert_allclose(info["final_info"]["time_s"], 1.0)
    np.testing.assert_array_equal(info["time_s"], 0.0)  # already the next episode
    assert not np.array_equal(obs[0], info["final_obs"][0])


def test_reset_mask_resets_only_selected_rows():
    vec = gym.make_vec(
        SURVEY_ID, num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=AutoresetMode.DISABLED
    )
    obs0, _ = vec.reset(seed=1)
    obs1, *_ = vec.step(np.zeros((3, 2), np.float32))
    obs2, info = vec.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(obs2[0], obs1[0])
    assert info["time_s"][1] == 0.0 and info["time_s"][0] > 0.0


@pytest.mark.parametrize("env_id", IDS)
def test_observations_are_fresh_arrays(env_id):
    env = gym.make(env_id)
    obs0, _ = env.reset(seed=0)
    keep = obs0.copy()
    obs1, *_ = env.step(env.action_space.sample())
    np.testing.assert_array_equal(obs0, keep)
    assert not np.shares_memory(obs0, obs1)
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    v0, _ = vec.reset(seed=0)
    out1 = vec.step(np.zeros((2, 2), np.float32))
    v1, r1 = out1[0], out1[1]
    kept = [a.copy() for a in out1[:4]]
    assert not np.shares_memory(v0, v1)
    # what a step returned stays as it was through later steps and resets of some rows
    out2 = vec.step(np.ones((2, 2), np.float32))
    kept2 = [a.copy() for a in out2[:4]]
    vec.reset(options={"reset_mask": np.array([True, False])})
    vec.step(np.zeros((2, 2), np.float32))
    for a, k in zip([*out1[:4], *out2[:4]], [*kept, *kept2], strict=True):
        np.testing.assert_array_equal(a, k)
    assert not np.shares_memory(out2[0], v1) and not np.shares_memory(out2[1], r1)


@pytest.mark.parametrize("env_id", IDS)
def test_nan_action_raises_value_error_naming_env_and_action(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=rf"{env_id}.*nan"):
        env.unwrapped.step(np.array([np.nan, 0.0], np.float32))
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=env_id):
        vec.step(np.array([[0.0, 0.0], [0.0, np.nan]], np.float32))


@pytest.mark.parametrize("env_id", IDS)
def test_out_of_space_action_is_clipped_and_counted(env_id):
    a, b = gym.make(env_id).unwrapped, gym.make(env_id).unwrapped
    a.reset(seed=3)
    b.reset(seed=3)
    oa, ra, *_, ia = a.step(np.array([2.5, -7.0]))
    ob, rb, *_, ib = b.step(np.array([1.0, -1.0], np.float32))
    np.testing.assert_array_equal(oa, ob)
    assert ra == rb
    assert ia["action_clipped"] and ia["actions_clipped"] == 2
    assert not ib["action_clipped"] and ib["actions_clipped"] == 0
    _, _, _, _, ia = a.step(np.array([0.5, 1.5]))
    assert ia["actions_clipped"] == 3
    _, ia = a.reset(seed=4)
    assert ia["actions_clipped"] == 0


def test_bad_options_raise_scenario_error():
    with pytest.raises(ScenarioError, match="action_mode"):
        gym.make(SURVEY_ID, action_mode="teleport")
    with pytest.raises(ScenarioError, match="unknown option"):
        gym.make(TRACKING_ID, speed_of_light=3.0)
    with pytest.raises(ScenarioError, match="cell_m"):
        gym.make(SURVEY_ID, cell_m=-1.0)


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array_and_headless_human(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(80):
        env.step(np.array([0.2, 0.8], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame == (20, 20, 20)).all(axis=-1).any()  # the track is drawn
    assert (frame == (0, 160, 0)).all(axis=-1).any()  # and the vessel
    human = gym.make(env_id, render_mode="human")  # MPLBACKEND=Agg: off-screen, must not fail
    human.reset(seed=0)
    human.step(human.action_space.sample())
    human.close()


# ---------------------------------------------------------------------- physics bookkeeping
def test_energy_is_integral_of_bus_voltage_times_current():
    env = gym.make(SURVEY_ID, action_mode="thrust", area_m=(5000.0, 5000.0), start_margin=0.45).unwrapped
    env.reset(seed=0)
    cmd = 0.6
    core = env.core
    pv = core.pv[0]
    period = env.config.control_period_s
    for _ in range(400):  # 100 s: lag and surge settled
        _, _, _, _, info = env.step(np.array([cmd, cmd], np.float32))
    e0, u0 = info["energy_J"], core.x[0, X_U]
    _, r, _, _, info = env.step(np.array([cmd, cmd], np.float32))
    u1 = core.x[0, X_U]
    assert abs(u1 - u0) < 1e-6  # steady
    power = pv[P_VBUS] * 2 * current_A(cmd, u1, pv)
    assert info["energy_J"] - e0 == pytest.approx(power * period, rel=1e-6)
    assert info["energy_remaining_J"] == pytest.approx(env.config.energy_budget_J - info["energy_J"])
    w = env.config.reward_weights[2] * env.config.reward_scale
    assert info["reward_energy"] == pytest.approx(-w * power * period / env.config.energy_budget_J, rel=1e-6)


def test_energy_matches_trapezoid_integral_of_power_during_manoeuvres():
    env = gym.make(SURVEY_ID, action_mode="thrust", substeps=1, area_m=(5000.0, 5000.0), start_margin=0.45)
    env = env.unwrapped
    env.reset(seed=1)
    core, pv, dt = env.core, env.core.pv[0], env.config.dt_s

    def power():
        x = core.x[0]
        return pv[P_VBUS] * (current_A(x[X_CP], x[X_U], pv) + current_A(x[X_CS], x[X_U], pv))

    p_prev, integral = power(), 0.0
    for k in range(2000):  # 100 s of changing differential commands (lags and speed never settle)
        cmd = np.array([0.8 * math.sin(0.011 * k) ** 2, 0.3 + 0.5 * math.cos(0.007 * k) ** 2], np.float32)
        _, _, _, _, info = env.step(cmd)
        p = power()
        integral += 0.5 * (p_prev + p) * dt
        p_prev = p
    assert info["energy_J"] == pytest.approx(integral, rel=2e-4)
    assert integral > 1e4


def test_reward_components_sum_and_information_gain_is_variance_drop():
    env = gym.make(SURVEY_ID).unwrapped
    _, info = env.reset(seed=2)
    c = env.config
    var0 = info["posterior_std_nT"] ** 2
    se0 = info["map_rmse_nT"] ** 2
    gain = err = 0.0
    for k in range(200):
        _, r, term, trunc, info = env.step(np.array([0.3 * math.sin(0.05 * k), 0.6], np.float32))
        parts = info["reward_info_gain"] + info["reward_map_error"] + info["reward_energy"]
        assert r == pytest.approx(parts, abs=1e-12)
        gain += info["reward_info_gain"]
        err += info["reward_map_error"]
        assert not (term or trunc)
    scale = c.reward_scale / c.prior_std_nT**2
    assert gain == pytest.approx(
        scale * c.reward_weights[0] * (var0 - info["posterior_std_nT"] ** 2), rel=1e-9
    )
    assert err == pytest.approx(scale * c.reward_weights[1] * (se0 - info["map_rmse_nT"] ** 2), rel=1e-9)
    assert gain > 0
    # the bookkept sums equal the map recomputed from scratch
    core = env.core
    w = core.water > 0
    assert info["posterior_std_nT"] ** 2 == pytest.approx(core.var[0][w].mean(), rel=1e-9)
    assert info["map_rmse_nT"] ** 2 == pytest.approx(
        ((core.mean[0] - core.truth[0])[w] ** 2).mean(), rel=1e-9
    )


def test_battery_empty_terminates_and_time_limit_truncates():
    env = gym.make(SURVEY_ID, energy_budget_J=20e3).unwrapped
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(np.array([0.0, 1.0], np.float32))
        n += 1
        if term or trunc:
            break
    assert term and info["termination"] == BATTERY and info["energy_remaining_J"] == 0.0
    assert 20e3 <= info["energy_J"] < 20e3 + 2000.0 * env.config.control_period_s  # < one period at 2 kW
    env = gym.make(TRACKING_ID, time_limit_s=5.0).unwrapped
    env.reset(seed=0)
    flags = [env.step(np.zeros(2, np.float32))[3] for _ in range(20)]
    assert flags.index(True) == round(5.0 / env.config.control_period_s) - 1


def test_leaving_the_area_terminates():
    env = gym.make(SURVEY_ID).unwrapped
    env.reset(seed=0)
    for _ in range(10_000):  # head west (psi = -pi/2) at full speed
        _, _, term, trunc, info = env.step(np.array([-0.5, 1.0], np.float32))
        if term or trunc:
            break
    assert term and info["termination"] == LEFT_AREA
    assert env.core.x[0, X_E] < 0.0
    assert info["time_s"] < env.config.area_m[1] / 0.5  # it drove straight out


def test_grounding_on_shoreline_terminates():
    shore = ((0.0, 0.0), (120.0, 0.0), (120.0, 60.0), (0.0, 120.0))  # diagonal eastern shore
    env = gym.make(SURVEY_ID, shoreline_m=shore).unwrapped
    env.reset(seed=1)
    core = env.core
    assert point_in_polygon(core.x[0, X_N], core.x[0, X_E], core.poly, len(core.poly))
    assert core.n_water < core.water.size
    for _ in range(10_000):  # head east
        _, _, term, trunc, info = env.step(np.array([0.5, 1.0], np.float32))
        if term or trunc:
            break
    assert term and info["termination"] == GROUNDED
    assert 0.0 <= core.x[0, X_E] <= 120.0


def test_field_sample_is_truth_plus_magnetometer_noise():
    env = gym.make(SURVEY_ID).unwrapped
    env.reset(seed=4)
    core = env.core
    res = []
    for k in range(600):
        _, _, term, trunc, info = env.step(np.array([math.sin(0.02 * k), 0.5], np.float32))
        truth = bilinear(core.truth[0], 0.0, 0.0, env.config.cell_m, core.x[0, X_N], core.x[0, X_E])
        res.append(info["field_sample_nT"] - truth)
        assert not (term or trunc)
    std = noise_std_nT(DEFAULT_NOISE_DENSITY_NT_RTHZ, 1.0 / env.config.control_period_s)
    assert np.std(res) == pytest.approx(std, rel=0.12)
    assert abs(np.mean(res)) < 4 * std / math.sqrt(len(res))


def test_counter_noise_is_standard_normal():
    z = np.array([normal_at(np.uint64(99), np.uint64(i)) for i in range(20_000)])
    assert abs(z.mean()) < 0.03 and z.std() == pytest.approx(1.0, abs=0.02)
    assert normal_at(np.uint64(99), np.uint64(7)) == normal_at(np.uint64(99), np.uint64(7))


# ---------------------------------------------------------------------- map estimator
def test_local_update_single_cell_is_scalar_kalman():
    mean, var, truth = np.zeros((3, 3)), np.full((3, 3), 100.0), np.full((3, 3), 4.0)
    water = np.ones((3, 3), np.uint8)
    # sample exactly at the centre of cell (1, 1), footprint 0: rho = 1, r = noise variance
    dv, dse = local_update(
        mean, var, truth, water, 0.0, 0.0, 2.0, 3.0, 3.0, 5.0, 1.0, 100.0, 1.0, 0, 0.0, np.empty(1)
    )
    k = 100.0 / 101.0
    assert mean[1, 1] == pytest.approx(5.0 * k)
    assert var[1, 1] == pytest.approx(100.0 / 101.0)
    assert dv == pytest.approx(var[1, 1] - 100.0)
    assert dse == pytest.approx((5.0 * k - 4.0) ** 2 - 16.0)
    assert (var.ravel()[[0, 1, 2, 3, 5, 6, 7, 8]] == 100.0).all()


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 20.0), st.floats(0.0, 20.0), st.floats(-50.0, 50.0))
def test_local_update_bookkeeping_and_monotone_variance(pn, pe, z):
    rng = np.random.default_rng(0)
    mean, truth = rng.normal(0, 5, (5, 5)), rng.normal(0, 5, (5, 5))
    var = rng.uniform(1, 50, (5, 5))
    water = (rng.uniform(size=(5, 5)) > 0.2).astype(np.uint8)
    v0, m0 = var.copy(), mean.copy()
    se0 = ((mean - truth) ** 2 * water).sum()
    dv, dse = local_update(
        mean, var, truth, water, 0.0, 0.0, 4.0, pn, pe, z, 0.5, 25.0, 6.0, 2, 0.05, np.empty(5)
    )
    assert dv == pytest.approx((var - v0).sum(), abs=1e-9)
    assert dse == pytest.approx(((mean - truth) ** 2 * water).sum() - se0, abs=1e-9)
    assert (var <= v0 + 1e-12).all()
    assert (var[water == 0] == v0[water == 0]).all() and (mean[water == 0] == m0[water == 0]).all()
    # every updated mean moves toward the sample, never past it
    moved = mean != m0
    assert (np.abs(mean - z)[moved] <= np.abs(m0 - z)[moved] + 1e-12).all()


def test_bilinear_reproduces_a_plane():
    ii, jj = np.meshgrid(np.arange(6), np.arange(7), indexing="ij")
    h = 3.0
    grid = 2.0 * (ii + 0.5) * h - 1.5 * (jj + 0.5) * h + 7.0
    for pn, pe in ((2.0, 3.0), (10.1, 4.4), (16.4, 18.9)):
        assert bilinear(grid, 0.0, 0.0, h, pn, pe) == pytest.approx(2.0 * pn - 1.5 * pe + 7.0)


# ---------------------------------------------------------------------- baselines
def test_lawnmower_maps_better_than_random_on_fixed_seeds():
    env = gym.make(SURVEY_ID)
    for seed in (0, 1):
        lawn = run_episode(env, make_policy(SURVEY_ID, "lawnmower"), seed=seed)
        rand = run_episode(env, make_policy(SURVEY_ID, "random", seed=seed), seed=seed)
        assert lawn.map_rmse_nT < 0.75 * rand.map_rmse_nT, (seed, lawn, rand)
        assert lawn.episode_return > rand.episode_return


def test_greedy_reduces_map_error():
    env = gym.make(SURVEY_ID)
    _, info = env.reset(seed=3)
    res = run_episode(env, make_policy(SURVEY_ID, "greedy"), seed=3)
    assert res.map_rmse_nT < 0.9 * info["map_rmse_nT"]


def test_pd_baseline_completes_random_plans():
    env = gym.make(TRACKING_ID)
    for seed in range(3):
        res = run_episode(env, make_policy(TRACKING_ID, "pd"), seed=seed)
        assert res.termination == "completed" and res.cross_track_rmse_m < 2.0, res
        rand = run_episode(env, make_policy(TRACKING_ID, "random", seed=seed), seed=seed)
        assert rand.termination != "completed" and rand.episode_return < res.episode_return


def test_waypoint_macro_step_moves_toward_target():
    env = gym.make(SURVEY_ID, action_mode="waypoint").unwrapped
    obs, _ = env.reset(seed=0)
    target = -0.7 * np.sign(obs[5:7])  # normalised (north, east): across the area from the start
    goal = (target + 1) / 2 * np.array(env.config.area_m)
    d0 = np.hypot(*(env.core.x[0, [X_N, X_E]] - goal))
    _, _, term, trunc, info = env.step(target.astype(np.float32))
    d1 = np.hypot(*(env.core.x[0, [X_N, X_E]] - goal))
    assert (
        info["control_periods"] > 1 and d1 < d0 - 0.5 * info["control_periods"] * env.config.control_period_s
    )


def test_env_eval_command(capsys):
    from asvsim.cli import main

    assert main(["env-eval", TRACKING_ID, "--policy", "pd", "--episodes", "1", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "pd" in out and "cross_track_rmse_m" in out and "completed 1" in out
    assert main(["env-eval", SURVEY_ID, "--policy", "nope", "--episodes", "1"]) == 2
    assert "nope" in capsys.readouterr().err


@pytest.mark.parametrize("env_id", IDS)
def test_ppo_runs_a_few_hundred_steps(env_id):
    sb3 = pytest.importorskip("stable_baselines3")
    model = sb3.PPO("MlpPolicy", gym.make(env_id), n_steps=128, batch_size=64, n_epochs=1, verbose=0, seed=0)
    model.learn(total_timesteps=256)
