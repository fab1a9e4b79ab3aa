"""``asvsim/WaypointTracking-v0``: fly random waypoint sets with direct thruster commands.

Each episode draws a random plan (``n_waypoints`` points, legs of random length and turn)
and starts the craft at the first waypoint roughly facing the second. The action
(Box [-1, 1]^2, float32) is the (port, starboard) thruster command held for one control
period (default 0.25 s = 5 RK4 steps of 0.05 s); the missions' waypoint manager and
guidance law (default: blended LOS / cross-track) give the desired heading, the cross-track
error and the leg switching.

Reward per step (each term in ``info``): progress along the plan / ``leg_scale_m`` minus
the normalised cross-track error, minus the heading error / pi, minus the energy drawn /
``energy_scale_J``, each with its weight. Terminated when the last waypoint is reached or
the cross-track error exceeds ``max_cross_track_m``; truncated at ``time_limit_s``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from asvsim.envs import tracking_kernel as K
from asvsim.envs._base import PARALLEL_CHUNKSIZE, Core, CoreEnv, CoreVectorEnv
from asvsim.envs.dynamics import DEFAULT_DT_S, DEFAULT_SUBSTEPS, DisturbanceBatch, vessel_rows
from asvsim.envs.render import HumanViewer, tracking_frame
from asvsim.errors import ScenarioError
from asvsim.guidance.laws import NS, S_K, S_LE, S_LN, S_PE, S_PN
from asvsim.vessel.disturbances import Environment
from asvsim.vessel.layout import NX, X_E, X_EJ, X_N, X_PSI, X_U

ENV_ID = "asvsim/WaypointTracking-v0"
TERMINATION_REASONS: dict[int, str] = {
    K.TERM_NONE: "none",
    K.TERM_COMPLETED: "completed",
    K.TERM_LOST: "lost",
}
U_SCALE_MPS = 2.0
V_SCALE_MPS = 1.0
R_SCALE_RADPS = 1.0
#: most waypoints in a plan: the plan arrays are (rows, n_waypoints, 2) float64 and a plan of
#: 1000 legs of the default 20-60 m is far longer than the 600 s time limit can fly
MAX_WAYPOINTS = 1000
#: state-row columns the info dict reads as floats, and the names they are read under
INFO_TS_KEYS = (
    "reward_progress", "reward_cross_track", "reward_heading", "reward_energy", "cross_track_m",
    "heading_error_rad", "distance_to_target_m", "path_progress_m", "time_s",
)  # fmt: skip
INFO_TS_COLUMNS = np.array(
    [K.TS_R_PROGRESS, K.TS_R_CT, K.TS_R_PSI, K.TS_R_ENERGY, K.TS_CT, K.TS_PSI_E, K.TS_DIST, K.TS_S,
     K.TS_T]
)  # fmt: skip


@dataclass(frozen=True)
class TrackingConfig:
    """Settings of a WaypointTracking environment (every field is a keyword of the env).

    Attributes
    ----------
    n_waypoints : waypoints per plan, the start included (>= 2).
    leg_m : (min, max) leg length (m), uniform.
    max_turn_deg : largest course change at a waypoint (uniform in +-).
    start_heading_error_deg : largest initial heading offset from the first leg.
    dt_s, substeps : integration step and steps per control period.
    time_limit_s : truncation time.
    cross_track_scale_m : cross-track error that costs the full w_cross_track per step.
    max_cross_track_m : terminate ("lost") beyond this cross-track error.
    leg_scale_m : progress normalisation (m) and distance scale of the observation.
    energy_scale_J : energy normalisation.
    reward_weights : (progress, cross-track, heading, energy).
    vessel, control, guidance : preset and mission-schema overrides (the guidance law,
        acceptance radius, speed are those of missions).
    environment : optional disturbances (calm water when None).
    """

    n_waypoints: int = 6
    leg_m: tuple[float, float] = (20.0, 60.0)
    max_turn_deg: float = 120.0
    start_heading_error_deg: float = 30.0
    dt_s: float = DEFAULT_DT_S
    substeps: int = DEFAULT_SUBSTEPS
    time_limit_s: float = 600.0
    cross_track_scale_m: float = 10.0
    max_cross_track_m: float = 50.0
    leg_scale_m: float = 1.0
    energy_scale_J: float = 1000.0
    reward_weights: tuple[float, float, float, float] = (1.0, 0.5, 0.2, 0.2)
    vessel: str = "kriso"
    control: dict | None = None
    guidance: dict | None = None
    environment: Environment | None = None

    def __post_init__(self) -> None:
        for name in (
            "dt_s",
            "time_limit_s",
            "cross_track_scale_m",
            "max_cross_track_m",
            "leg_scale_m",
            "energy_scale_J",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ScenarioError(f"{ENV_ID}: {name} = {v!r} must be a finite number > 0")
        if int(self.n_waypoints) != self.n_waypoints or not 2 <= self.n_waypoints <= MAX_WAYPOINTS:
            raise ScenarioError(
                f"{ENV_ID}: n_waypoints = {self.n_waypoints!r} must be an integer in [2, {MAX_WAYPOINTS}]"
            )
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ScenarioError(f"{ENV_ID}: substeps = {self.substeps!r} must be an integer >= 1")
        lo, hi = self.leg_m
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise ScenarioError(f"{ENV_ID}: leg_m = {self.leg_m!r} must be a range 0 < lo <= hi")
        if not 0 <= self.max_turn_deg <= 180 or not 0 <= self.start_heading_error_deg <= 180:
            raise ScenarioError(f"{ENV_ID}: max_turn_deg and start_heading_error_deg must be in [0, 180]")
        if len(self.reward_weights) != 4 or not all(math.isfinite(w) for w in self.reward_weights):
            raise ScenarioError(
                f"{ENV_ID}: reward_weights = {self.reward_weights!r} must be 4 finite numbers"
            )

    @property
    def control_period_s(self) -> float:
        """Duration of one control period (s)."""
        return self.dt_s * self.substeps


def make_config(config: TrackingConfig | None = None, **overrides: Any) -> TrackingConfig:
    """A TrackingConfig from an optional base and keyword overrides (ScenarioError on unknown keys)."""
    base = config or TrackingConfig()
    names = {f.name for f in dataclasses.fields(TrackingConfig)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise ScenarioError(
            f"{ENV_ID}: unknown option(s) {', '.join(bad)}; allowed: {', '.join(sorted(names))}"
        )
    return dataclasses.replace(base, **overrides) if overrides else base


def random_plan(cfg: TrackingConfig, rng: np.random.Generator) -> np.ndarray:
    """A random waypoint plan (n_waypoints, 2) in local north/east metres, starting at 0."""
    pts = np.zeros((cfg.n_waypoints, 2))
    course = rng.uniform(-math.pi, math.pi)
    max_turn = math.radians(cfg.max_turn_deg)
    for k in range(1, cfg.n_waypoints):
        if k > 1:
            course += rng.uniform(-max_turn, max_turn)
        length = rng.uniform(*cfg.leg_m)
        pts[k] = pts[k - 1] + length * np.array([math.cos(course), math.sin(course)])
    return pts


class TrackingCore(Core):
    """N rows of WaypointTracking state (arrays named as in :mod:`asvsim.envs.tracking_kernel`)."""

    name = ENV_ID

    def __init__(self, cfg: TrackingConfig, n: int, parallel: bool) -> None:
        super().__init__(n, parallel)
        self.cfg = cfg
        pv, cp, gp, vessel, co = vessel_rows(cfg.vessel, cfg.control, cfg.guidance)
        self.vessel = vessel
        self.pv = np.tile(pv, (n, 1))
        self.cp = np.tile(cp, (n, 1))
        self.cs = np.zeros((n, 1))
        self.gp = np.tile(gp, (n, 1))
        self.gs = np.zeros((n, NS))
        self.wp = np.zeros((n, cfg.n_waypoints, 2))
        self.n_wp = np.full(n, cfg.n_waypoints, np.int64)
        self.cum = np.zeros((n, cfg.n_waypoints))
        self.dist = DisturbanceBatch(n, cfg.environment, vessel, co)
        self.x = np.zeros((n, NX))
        self.ts = np.zeros((n, K.NTS))
        self.tp = self._param_row()
        self.obs = np.zeros((n, K.N_OBS), np.float32)  # the kernel writes the observation
        low = -np.ones(K.N_OBS, np.float32)
        low[[K.O_DIST, K.O_LEFT, K.O_TIME]] = 0.0
        self.single_observation_space = gym.spaces.Box(low, np.ones(K.N_OBS, np.float32), dtype=np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def _param_row(self) -> np.ndarray:
        c = self.cfg
        tp = np.zeros(K.NTP)
        tp[K.TP_DT], tp[K.TP_NSUB], tp[K.TP_TLIMIT] = c.dt_s, c.substeps, c.time_limit_s
        tp[K.TP_CT_SCALE], tp[K.TP_CT_MAX], tp[K.TP_LEG_SCALE] = (
            c.cross_track_scale_m,
            c.max_cross_track_m,
            c.leg_scale_m,
        )
        tp[K.TP_W_PROGRESS], tp[K.TP_W_CT], tp[K.TP_W_PSI], tp[K.TP_W_ENERGY] = c.reward_weights
        tp[K.TP_ENERGY_SCALE] = c.energy_scale_J
        tp[K.TP_U_SCALE], tp[K.TP_V_SCALE], tp[K.TP_R_SCALE] = U_SCALE_MPS, V_SCALE_MPS, R_SCALE_RADPS
        tp[K.TP_DIST_SCALE] = c.leg_m[1]  # the distance to the target reads 1 at the longest leg
        return tp

    def reset_rows(self, rows: np.ndarray, rngs: list[np.random.Generator]) -> None:
        c = self.cfg
        for i, rng in zip(rows, rngs, strict=True):
            wp = random_plan(c, rng)
            self.wp[i] = wp
            self.cum[i] = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(wp, axis=0).T))])
            self.dist.draw(i, rng)
            course = math.atan2(wp[1, 1] - wp[0, 1], wp[1, 0] - wp[0, 0])
            off = math.radians(c.start_heading_error_deg)
            self.x[i] = 0.0
            self.x[i, X_N], self.x[i, X_E] = wp[0]
            self.x[i, X_PSI] = course + rng.uniform(-off, off)
            self.x[i, X_U] = rng.uniform(0.0, self.vessel.cruise_speed_mps)
            self.cs[i] = 0.0
            self.gs[i] = 0.0
            self.gs[i, S_K] = 1.0
            self.gs[i, S_PN], self.gs[i, S_PE] = wp[0]
            self.gs[i, S_LN], self.gs[i, S_LE] = wp[0]
            self.ts[i] = 0.0
        K.start_rows(
            np.asarray(rows, np.int64),
            self.x,
            self.gs,
            self.gp,
            self.wp,
            self.n_wp,
            self.cum,
            self.ts,
            self.tp,
            self.writable_observations(),
        )

    def _kernel_step(self, actions: np.ndarray, active: np.ndarray) -> None:
        args = (
            active,
            actions,
            self.x,
            self.pv,
            self.cp,
            self.cs,
            self.gs,
            self.gp,
            self.wp,
            self.n_wp,
            self.cum,
            self.dist.sc,
            self.dist.waves,
            self.dist.gusts,
            self.dist.current,
            self.ts,
            self.tp,
            self.obs,
            self.rew,
            self.term,
            self.trunc,
        )
        if self.parallel:
            with numba.parallel_chunksize(PARALLEL_CHUNKSIZE):
                K.step_parallel(*args, self.n_chunks)
        else:
            K.step_serial(*args)

    def observations(self, rows: np.ndarray | None = None) -> np.ndarray:
        return self.state_observations(rows)

    def infos(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        sel = slice(None) if rows is None else rows
        # one gather of the per-row bookkeeping, then a fresh row of it per key
        return {
            **dict(zip(INFO_TS_KEYS, self.ts.T[INFO_TS_COLUMNS][:, sel], strict=True)),
            "waypoint_index": self.gs[sel, S_K].astype(np.int64),
            "energy_J": self.x[sel, X_EJ].copy(),
            "termination": self.ts[sel, K.TS_TERM].astype(np.int64),
            "actions_clipped": self.clipped[sel].copy(),
            "action_clipped": self.clipped_now[sel].copy(),
        }


class WaypointTrackingEnv(CoreEnv):
    """Single WaypointTracking environment (gymnasium.Env); keywords are :class:`TrackingConfig` fields."""

    def __init__(
        self, render_mode: str | None = None, config: TrackingConfig | None = None, **overrides: Any
    ) -> None:
        self.config = make_config(config, **overrides)
        super().__init__(TrackingCore(self.config, 1, parallel=False), render_mode)
        self._track: list[tuple[float, float]] = []

    @property
    def tracking(self) -> TrackingCore:
        """The underlying one-row core (plan, guidance state, vessel state)."""
        return self.core

    def _on_reset(self) -> None:
        self._track = [(self.core.x[0, X_N], self.core.x[0, X_E])]

    def _on_step(self) -> None:
        self._track.append((self.core.x[0, X_N], self.core.x[0, X_E]))

    def render(self):
        """rgb_array: an (H, W, 3) uint8 raster of the plan and the track; human: a window."""
        if self.render_mode is None:
            gym.logger.warn("WaypointTrackingEnv.render() called without a render_mode")
            return None
        frame = tracking_frame(self.core.wp[0], np.asarray(self._track), self.core.x[0, X_PSI])
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer(ENV_ID)
        self._viewer.show(frame)
        return None


class WaypointTrackingVectorEnv(CoreVectorEnv):
    """Native vector WaypointTracking environment: N rows stepped in one numba call."""

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: Any = "NextStep",
        render_mode: str | None = None,
        config: TrackingConfig | None = None,
        **overrides: Any,
    ) -> None:
        self.config = make_config(config, **overrides)
        super().__init__(TrackingCore(self.config, num_envs, parallel=True), autoreset_mode, render_mode)
