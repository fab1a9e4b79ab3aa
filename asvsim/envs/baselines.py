"""Baseline policies for the environments, and an episode runner to evaluate them.

A policy is built for one (unwrapped) single environment and called on each observation:
``policy.reset(env)`` at the start of an episode, ``policy(obs) -> action``. Policies may read
what the agent's own side of the env knows (vessel state, its map estimate, the plan), never
the hidden truth.

SurveyPlanning (heading_speed action mode):

- ``lawnmower``: parallel survey lines (:func:`asvsim.guidance.patterns.lawnmower`) inset
  from the area edges, flown with the missions' waypoint manager and guidance law
  (:func:`asvsim.guidance.laws.guidance_tick`); the plan starts at the line end nearest the
  vessel and is flown back and forth until the episode ends.
- ``random``: uniformly random actions (its own Generator).
- ``greedy``: repeatedly heads for the cell of largest posterior std minus a distance
  penalty (greedy maximum uncertainty), by line of sight.

WaypointTracking:

- ``pd``: the missions' heading PD on the guidance heading, the speed PI and the yaw-first
  allocation (:mod:`asvsim.control.laws`), evaluated once per control period.
- ``random``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from asvsim.control.laws import allocate, heading_pd, speed_pi
from asvsim.envs.survey_planning import ENV_ID as SURVEY_ID
from asvsim.envs.survey_planning import TERMINATION_REASONS as SURVEY_REASONS
from asvsim.envs.waypoint_tracking import ENV_ID as TRACKING_ID
from asvsim.envs.waypoint_tracking import TERMINATION_REASONS as TRACKING_REASONS
from asvsim.errors import ScenarioError
from asvsim.guidance.laws import (
    G_SPEED,
    NS,
    S_DONE,
    S_LE,
    S_LN,
    S_PE,
    S_PN,
    S_PSI_D,
    guidance_tick,
    path_errors,
)
from asvsim.guidance.patterns import lawnmower
from asvsim.vessel.disturbances import current_velocity
from asvsim.vessel.layout import X_E, X_N, X_PSI, X_R, X_U

DEFAULT_LINE_SPACING_M = 15.0
DEFAULT_EDGE_MARGIN_M = 10.0
GREEDY_DISTANCE_SCALE_M = 60.0  # one prior std of score per this distance
GREEDY_REACHED_M = 4.0
GREEDY_MAX_LEG_S = 120.0


def _speed_action(speed_mps: float, max_speed_mps: float) -> float:
    return float(np.clip(2.0 * speed_mps / max_speed_mps - 1.0, -1.0, 1.0))


def _need_heading_mode(env, policy: str) -> None:
    if env.config.action_mode != "heading_speed":
        raise ScenarioError(
            f"policy {policy!r} needs action_mode 'heading_speed', env has {env.config.action_mode!r}"
        )


class RandomPolicy:
    """Uniformly random actions from the env's action space, seeded by ``seed``."""

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env: gym.Env) -> None:
        """Remember the action space."""
        self.space = env.action_space

    def __call__(self, obs: Any) -> np.ndarray:
        """A uniform sample of the action box."""
        return self.rng.uniform(self.space.low, self.space.high).astype(np.float32)


class LawnmowerPolicy:
    """Lawnmower lines over the area flown by the missions' guidance (SurveyPlanning).

    Parameters
    ----------
    spacing_m : line spacing; edge_margin_m : clearance kept from the area edges at line ends;
    direction_rad : line heading; speed_mps : survey speed (default: vessel cruise speed).
    """

    def __init__(
        self,
        spacing_m: float = DEFAULT_LINE_SPACING_M,
        edge_margin_m: float = DEFAULT_EDGE_MARGIN_M,
        direction_rad: float = 0.0,
        speed_mps: float | None = None,
        seed: int | None = None,
    ) -> None:
        self.spacing_m, self.edge_margin_m = spacing_m, edge_margin_m
        self.direction_rad, self.speed_mps = direction_rad, speed_mps

    def plan(self, env) -> np.ndarray:
        """Waypoints (K, 2) of the lines, shortened at both ends by the edge margin."""
        c = env.config
        n1, e1 = c.area_m
        m = self.edge_margin_m
        poly = (
            np.asarray(c.shoreline_m, float)
            if c.shoreline_m is not None
            else np.array([[m, m], [n1 - m, m], [n1 - m, e1 - m], [m, e1 - m]])
        )
        pts = lawnmower(poly.tolist(), self.spacing_m, self.direction_rad)
        lines = []
        for a, b in zip(pts[0::2], pts[1::2], strict=False):
            d = b - a
            length = float(np.hypot(*d))
            if c.shoreline_m is not None:  # keep clear of the shore at the line ends
                if length <= 2 * m:
                    continue
                a, b = a + d / length * m, b - d / length * m
            lines.extend([a, b])
        return np.asarray(lines)

    def reset(self, env) -> None:
        """Build the plan and start it at the line end nearest the vessel."""
        _need_heading_mode(env, "lawnmower")
        self.env = env
        core = env.core
        wp = self.plan(env)
        pos = core.x[0, [X_N, X_E]]
        if np.hypot(*(wp[-1] - pos)) < np.hypot(*(wp[0] - pos)):
            wp = wp[::-1].copy()
        self.wp = np.ascontiguousarray(wp)
        self.gp = core.gp[0].copy()
        self.speed = core.vessel.cruise_speed_mps if self.speed_mps is None else self.speed_mps
        self._start(pos)

    def _start(self, pos: np.ndarray) -> None:
        self.gs = np.zeros(NS)
        self.gs[S_PN], self.gs[S_PE] = pos
        self.gs[S_LN], self.gs[S_LE] = pos

    def __call__(self, obs: Any) -> np.ndarray:
        """Heading from the guidance law along the current line, survey speed."""
        x = self.env.core.x[0]
        period = self.env.config.control_period_s
        psi_d = guidance_tick(self.gs, self.gp, self.wp, len(self.wp), x[X_N], x[X_E], x[X_PSI], period)
        if self.gs[S_DONE] > 0:  # fly the plan back
            self.wp = np.ascontiguousarray(self.wp[::-1])
            self._start(x[[X_N, X_E]])
            psi_d = guidance_tick(self.gs, self.gp, self.wp, len(self.wp), x[X_N], x[X_E], x[X_PSI], period)
        return np.array(
            [psi_d / math.pi, _speed_action(self.speed, self.env.config.max_speed_mps)], np.float32
        )


class GreedyUncertaintyPolicy:
    """Head for the cell of largest posterior std minus a distance penalty (SurveyPlanning)."""

    def __init__(
        self,
        distance_scale_m: float = GREEDY_DISTANCE_SCALE_M,
        edge_margin_m: float = DEFAULT_EDGE_MARGIN_M,
        speed_mps: float | None = None,
        seed: int | None = None,
    ) -> None:
        self.distance_scale_m, self.edge_margin_m, self.speed_mps = distance_scale_m, edge_margin_m, speed_mps

    def reset(self, env) -> None:
        """Precompute the candidate cells (water, clear of the edges)."""
        _need_heading_mode(env, "greedy")
        self.env = env
        c = env.config
        ny, nx = c.grid_shape
        nn = (np.arange(ny) + 0.5) * c.cell_m
        ee = (np.arange(nx) + 0.5) * c.cell_m
        gn, ge = np.meshgrid(nn, ee, indexing="ij")
        m = self.edge_margin_m
        ok = (env.core.water > 0) & (gn > m) & (gn < c.area_m[0] - m) & (ge > m) & (ge < c.area_m[1] - m)
        self.cells = np.flatnonzero(ok.ravel())
        self.cn, self.ce = gn.ravel()[self.cells], ge.ravel()[self.cells]
        self.speed = env.core.vessel.cruise_speed_mps if self.speed_mps is None else self.speed_mps
        self.target = None
        self.leg_t = 0.0

    def _choose(self, pn: float, pe: float) -> None:
        core = self.env.core
        std = np.sqrt(core.var[0].ravel()[self.cells]) / self.env.config.prior_std_nT
        score = std - np.hypot(self.cn - pn, self.ce - pe) / self.distance_scale_m
        k = int(np.argmax(score))
        self.target = (self.cn[k], self.ce[k])
        self.leg_t = 0.0

    def __call__(self, obs: Any) -> np.ndarray:
        """LOS heading to the current target (re-chosen when reached or after a time-out)."""
        x = self.env.core.x[0]
        pn, pe = x[X_N], x[X_E]
        if (
            self.target is None
            or np.hypot(self.target[0] - pn, self.target[1] - pe) < GREEDY_REACHED_M
            or self.leg_t > GREEDY_MAX_LEG_S
        ):
            self._choose(pn, pe)
        self.leg_t += self.env.config.control_period_s
        psi_los, _, _ = path_errors(pn, pe, self.target[0], self.target[1], pn, pe)
        return np.array(
            [psi_los / math.pi, _speed_action(self.speed, self.env.config.max_speed_mps)], np.float32
        )


class PDPolicy:
    """The missions' heading PD + speed PI + allocation on the current leg (WaypointTracking)."""

    def __init__(self, seed: int | None = None) -> None:
        self.cs = np.zeros(1)

    def reset(self, env) -> None:
        """Zero the speed integral."""
        self.env = env
        self.cs = np.zeros(1)

    def __call__(self, obs: Any) -> np.ndarray:
        """Thruster commands for the guidance heading and the cruise speed."""
        core = self.env.core
        x, cp, pv = core.x[0], core.cp[0], core.pv[0]
        t = core.ts[0, 0]
        cur_n, cur_e = current_velocity(t, core.dist.sc[0], core.dist.current[0])
        u_g = x[X_U] + math.cos(x[X_PSI]) * cur_n + math.sin(x[X_PSI]) * cur_e
        n_cmd = heading_pd(core.gs[0, S_PSI_D], x[X_PSI], x[X_R], cp)
        x_cmd = speed_pi(core.gp[0, G_SPEED], u_g, cp, self.cs, self.env.config.control_period_s)
        cmd_p, cmd_s = allocate(x_cmd, n_cmd, u_g, pv)
        return np.array([cmd_p, cmd_s], np.float32)


#: env id -> policy name -> factory(seed) -> policy
POLICIES: dict[str, dict[str, Callable[..., Any]]] = {
    SURVEY_ID: {"lawnmower": LawnmowerPolicy, "random": RandomPolicy, "greedy": GreedyUncertaintyPolicy},
    TRACKING_ID: {"pd": PDPolicy, "random": RandomPolicy},
}


def make_policy(env_id: str, name: str, seed: int | None = None, **kwargs: Any):
    """A registered baseline policy (ScenarioError naming the choices otherwise)."""
    if env_id not in POLICIES:
        raise ScenarioError(f"env id {env_id!r} has no baselines; allowed: {', '.join(POLICIES)}")
    if name not in POLICIES[env_id]:
        raise ScenarioError(f"policy {name!r} unknown for {env_id}; allowed: {', '.join(POLICIES[env_id])}")
    return POLICIES[env_id][name](seed=seed, **kwargs)


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode.

    Attributes
    ----------
    episode_return : summed reward; steps : env steps; energy_J : energy drawn;
    termination : reason name ("none" when truncated); time_s : episode duration;
    map_rmse_nT : final map RMSE against the truth (SurveyPlanning, else NaN);
    cross_track_rmse_m : RMS cross-track error over the steps (WaypointTracking, else NaN).
    """

    episode_return: float
    steps: int
    energy_J: float
    termination: str
    time_s: float
    map_rmse_nT: float
    cross_track_rmse_m: float


def run_episode(env: gym.Env, policy, seed: int | None = None, max_steps: int | None = None) -> EpisodeResult:
    """Run one episode of ``policy`` on the (single) ``env`` from ``reset(seed=seed)``."""
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    policy.reset(base)
    total, steps, ct2 = 0.0, 0, 0.0
    reasons = SURVEY_REASONS if "map_rmse_nT" in info else TRACKING_REASONS
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        total += r
        steps += 1
        ct2 += info.get("cross_track_m", 0.0) ** 2
        if term or trunc or (max_steps is not None and steps >= max_steps):
            break
    return EpisodeResult(
        episode_return=total,
        steps=steps,
        energy_J=info["energy_J"],
        termination=reasons[info["termination"]],
        time_s=info["time_s"],
        map_rmse_nT=info.get("map_rmse_nT", math.nan),
        cross_track_rmse_m=math.sqrt(ct2 / steps) if "cross_track_m" in info else math.nan,
    )


def evaluate(
    env_id: str, policy_name: str, episodes: int, seed: int = 0, **env_kwargs: Any
) -> list[EpisodeResult]:
    """``episodes`` episodes of a baseline, episode k reset with seed ``seed + k``."""
    import asvsim.envs  # noqa: F401  (registers the ids)

    if env_id not in gym.registry:
        raise ScenarioError(f"env id {env_id!r} unknown; allowed: {', '.join(POLICIES)}")
    env = gym.make(env_id, **env_kwargs)
    policy = make_policy(env_id, policy_name, seed=seed)
    try:
        return [run_episode(env, policy, seed=seed + k) for k in range(episodes)]
    finally:
        env.close()
