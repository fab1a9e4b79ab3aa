"""Environments refuse bad input with one message naming the env (#18 item 3).

Actions that are not finite real numbers of the action space's shape raise
``asvsim.errors.EnvError`` (a ValueError, as gymnasium users expect); finite components
outside the box are clipped and counted (docs/envs.md). Unknown reset options, num_envs < 1
and maps too large to allocate are refused before anything is allocated.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import asvsim.envs  # noqa: F401  (registers the ids)
from asvsim.envs import SURVEY_ID, TRACKING_ID
from asvsim.envs._base import check_action
from asvsim.envs.survey_planning import MAX_MAP_BYTES, MAX_MAP_CELLS, SurveyConfig, SurveyPlanningVectorEnv
from asvsim.envs.waypoint_tracking import MAX_WAYPOINTS, TrackingConfig
from asvsim.errors import EnvError, ScenarioError

IDS = (SURVEY_ID, TRACKING_ID)
SMALL = {SURVEY_ID: {"area_m": (40.0, 40.0)}, TRACKING_ID: {}}
BOX = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

BAD_ACTIONS = {
    "nan": [np.nan, 0.0],
    "inf": [np.inf, 0.0],
    "-inf": [0.0, -np.inf],
    "complex": np.array([0.5 + 0.1j, 0.0]),
    "complex zero imaginary": np.array([0.5 + 0j, 0.0]),
    "text": ["0.5", "0.1"],
    "object": np.array([0.5, None], dtype=object),
    "bool": np.array([True, False]),
    "ragged": [[0.5], [0.1, 0.2]],
    "none": None,
    "wrong shape": [0.1, 0.2, 0.3],
    "scalar": 0.5,
}


@pytest.fixture(scope="module", params=IDS)
def single(request):
    env = gym.make(request.param, **SMALL[request.param])
    env.reset(seed=0)
    yield request.param, env
    env.close()


@pytest.fixture(scope="module", params=IDS)
def vector(request):
    mode = "vector_entry_point"
    envs = gym.make_vec(request.param, num_envs=3, vectorization_mode=mode, **SMALL[request.param])
    envs.reset(seed=0)
    yield request.param, envs
    envs.close()


@pytest.mark.parametrize("kind", sorted(BAD_ACTIONS))
def test_single_env_refuses_bad_actions_naming_the_env(single, kind):
    env_id, env = single
    with pytest.raises(EnvError, match=f"^{env_id}: ") as info:
        env.step(BAD_ACTIONS[kind])
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("kind", ["nan", "inf", "complex", "text", "object", "bool"])
def test_vector_env_refuses_a_bad_row(vector, kind):
    env_id, envs = vector
    actions = np.zeros((3, 2), dtype=np.asarray(BAD_ACTIONS[kind]).dtype)
    actions[1] = BAD_ACTIONS[kind]
    with pytest.raises(EnvError, match=f"^{env_id}: "):
        envs.step(actions)


def test_the_message_names_the_first_bad_component_and_says_what_happens():
    with pytest.raises(EnvError) as info:
        check_action("E", [[0.0, 0.0], [0.0, np.inf], [np.nan, 0.0]], BOX, 3)
    msg = str(info.value)
    assert "(1, 1)" in msg and "inf" in msg
    assert "must be finite" in msg and "clipped" in msg


def test_finite_out_of_range_components_are_clipped_and_counted():
    """The documented convention: finite values of any size are clipped to the box, counted."""
    out, n = check_action("E", [[1e30, -0.5], [-3.0, -1e300], [0.2, 0.3]], BOX, 3)
    np.testing.assert_array_equal(out, [[1.0, -0.5], [-1.0, -1.0], [0.2, 0.3]])
    np.testing.assert_array_equal(n, [1, 2, 0])
    # integers and float32 are real numbers too
    out, n = check_action("E", np.array([2, -1], np.int64), BOX, None)
    np.testing.assert_array_equal(out, [[1.0, -1.0]])
    assert n.tolist() == [1]


def test_clipping_is_reported_in_info(single):
    env_id, env = single
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.array([1e30, 0.0]))
    assert info["action_clipped"] is True and info["actions_clipped"] == 1


@pytest.mark.parametrize("env_id", IDS)
def test_single_env_refuses_unknown_reset_options(env_id):
    env = gym.make(env_id, **SMALL[env_id])
    env.reset(seed=0, options={})  # empty is fine
    env.reset(seed=0, options=None)
    with pytest.raises(EnvError, match=f"^{env_id}: unknown reset option.*bogus"):
        env.reset(seed=0, options={"bogus": 1})
    with pytest.raises(EnvError, match="reset_mask"):  # a vector option, not a single one
        env.reset(seed=0, options={"reset_mask": np.ones(1, bool)})
    with pytest.raises(EnvError, match="must be a dict"):
        env.reset(seed=0, options=["reset_mask"])


def test_vector_env_refuses_unknown_reset_options_but_takes_reset_mask(vector):
    env_id, envs = vector
    envs.reset(seed=0, options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(EnvError, match=f"^{env_id}: unknown reset option.*seed_offset.*allowed: reset_mask"):
        envs.reset(seed=0, options={"reset_mask": np.ones(3, bool), "seed_offset": 3})
    with pytest.raises(EnvError, match="reset_mask must be a bool array"):
        envs.reset(seed=0, options={"reset_mask": np.ones(2, bool)})


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("num_envs", [0, -1, 2.5, True, "4"])
def test_num_envs_below_one_or_not_an_integer_is_refused(env_id, num_envs):
    with pytest.raises(EnvError, match=f"^{env_id}: num_envs = .* must be an integer >= 1"):
        gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **SMALL[env_id])


@pytest.mark.parametrize(
    "options",
    [
        {"cell_m": 1e-6},  # the 12.8 PiB allocation
        {"area_m": (5000.0, 5000.0), "cell_m": 1.0},  # 25 M cells
        {"area_m": (1e12, 100.0)},  # finite but 2.5e11 x 25 cells
        {"area_m": (float("inf"), 100.0)},
        {"area_m": (float("nan"), 100.0)},
        {"patch_half_cells": 1001},  # a 2003 x 2003 patch
    ],
)
def test_oversized_or_non_finite_maps_are_refused_before_allocation(options):
    with pytest.raises(ScenarioError, match=f"^{SURVEY_ID}: (area_m|patch_half_cells)"):
        SurveyConfig(**options)


def test_the_largest_allowed_map_is_accepted_by_the_config():
    side = int(MAX_MAP_CELLS**0.5)
    cfg = SurveyConfig(area_m=(float(side), float(side)), cell_m=1.0)
    assert cfg.grid_shape[0] * cfg.grid_shape[1] == MAX_MAP_CELLS
    with pytest.raises(ScenarioError, match=f"at most {MAX_MAP_CELLS:,} cells"):
        SurveyConfig(area_m=(float(side + 1), float(side)), cell_m=1.0)


def test_vector_env_map_memory_is_bounded():
    """n rows x cells x 3 float64 arrays above MAX_MAP_BYTES is refused, naming the size."""
    side = 400  # 160 000 cells = 3.84 MB per row
    rows = MAX_MAP_BYTES // (side * side * 3 * 8) + 1
    with pytest.raises(ScenarioError, match=rf"^{SURVEY_ID}: {rows} envs of {side} x {side} cells need"):
        SurveyPlanningVectorEnv(num_envs=rows, area_m=(float(side), float(side)), cell_m=1.0)


def test_waypoint_count_is_bounded():
    TrackingConfig(n_waypoints=MAX_WAYPOINTS)
    with pytest.raises(ScenarioError, match=f"^{TRACKING_ID}: n_waypoints"):
        TrackingConfig(n_waypoints=MAX_WAYPOINTS + 1)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_env_checker_still_passes(env_id):
    env = gym.make(env_id, **SMALL[env_id]).unwrapped
    check_env(env, skip_render_check=True)
