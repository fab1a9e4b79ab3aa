"""``asvsim/SurveyPlanning-v0``: steer the ASV to map a hidden anomaly within a budget.

The agent drives the simulated catamaran (the missions' vessel model, controller and
disturbances, :mod:`asvsim.envs.dynamics`) over a rectangular area, optionally bounded by a
shoreline polygon, that hides a synthetic total-field anomaly (:mod:`asvsim.envs.world`).
Every control period (default 0.25 s = 5 RK4 steps of 0.05 s) the env takes one calibrated
sample at the sensor and updates a per-cell Bayesian map (:mod:`asvsim.envs.mapfilter`).

Actions (Box [-1, 1]^2, float32; out-of-range components are clipped and counted):

- ``heading_speed`` (default): (psi_d / pi, 2 u_d / u_max - 1) through the built-in
  heading PD, speed PI and allocation, held for one control period;
- ``thrust``: (port, starboard) thruster commands held for one control period;
- ``waypoint``: a target point in normalised area coordinates (north, east); the guidance
  law of the missions steers there for up to ``waypoint_max_s`` (one macro-step).

Reward per step = information gain + map-error reduction - energy, each term scaled by its
weight and ``reward_scale`` and reported in ``info``:
info gain = drop of the summed posterior variance / (sigma_p^2 x water cells),
map-error reduction = drop of the summed squared error against the truth / (same),
energy = electrical energy drawn / energy budget.

Terminated on leaving the area, grounding (leaving the shoreline polygon) or an empty
battery; truncated at ``time_limit_s``. See docs/envs.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from asvsim.envs import survey_kernel as K
from asvsim.envs._base import PARALLEL_CHUNKSIZE, Core, CoreEnv, CoreVectorEnv
from asvsim.envs.dynamics import DEFAULT_DT_S, DEFAULT_SUBSTEPS, DisturbanceBatch, vessel_rows
from asvsim.envs.mapfilter import point_in_polygon, water_mask
from asvsim.envs.noise import draw_key
from asvsim.envs.render import HumanViewer, survey_frame
from asvsim.envs.world import AnomalyConfig, anomaly_grid, draw_sources
from asvsim.errors import ScenarioError
from asvsim.guidance.laws import NS
from asvsim.sensors.magnetometer import DEFAULT_NOISE_DENSITY_NT_RTHZ, noise_std_nT
from asvsim.vessel.disturbances import Environment
from asvsim.vessel.layout import NX, X_E, X_N, X_PSI, X_U
from asvsim.vessel.params import KNOT_MPS

ENV_ID = "asvsim/SurveyPlanning-v0"
#: action modes: name -> kernel code
ACTION_MODES: dict[str, int] = {
    "heading_speed": K.MODE_HEADING_SPEED,
    "thrust": K.MODE_THRUST,
    "waypoint": K.MODE_WAYPOINT,
}
#: termination codes reported in ``info["termination"]``
TERMINATION_REASONS: dict[int, str] = {
    K.TERM_NONE: "none",
    K.TERM_LEFT_AREA: "left_area",
    K.TERM_GROUNDED: "grounded",
    K.TERM_BATTERY: "battery_empty",
}
U_SCALE_MPS = 2.0  # surge speed that reads 1 in the observation
V_SCALE_MPS = 1.0
R_SCALE_RADPS = 1.0
Z_CLIP = 5.0  # normalised field sample / gradient / map mean are clipped to +-Z_CLIP
MAX_START_DRAWS = 1000  # rejection draws of a start position on water
#: most map cells of one env: 2000 x 2000, i.e. 96 MB of float64 map state (mean, variance,
#: truth) per row and a reset that evaluates the hidden field at 4 million points (a few
#: seconds); the default map is 30 x 30, tests/test_envs.py flies a 1250 x 1250 one (5 km at
#: 4 m). Bounds ``area_m / cell_m`` and the egocentric patch.
MAX_MAP_CELLS = 4_000_000
#: float64 map arrays per row (mean, variance, truth), for the memory bound below
MAP_ARRAYS_PER_ROW = 3
#: most map memory a vector env may allocate (bytes): 4 GiB, a workstation's spare memory;
#: e.g. 1024 rows of 360 x 360 cells
MAX_MAP_BYTES = 4 * 2**30


@dataclass(frozen=True)
class SurveyConfig:
    """Settings of a SurveyPlanning environment (every field is a keyword of the env).

    Attributes
    ----------
    area_m : (north, east) extent of the rectangular area (m); its south-west corner is the
        local origin.
    cell_m : map cell size (m).
    shoreline_m : optional water polygon [[north, east], ...] (m); leaving it is grounding and
        land cells are left out of the map.
    action_mode : one of :data:`ACTION_MODES`.
    map_observation : also observe the whole map as a (2, ny, nx) image (Dict observation).
    patch_half_cells : the egocentric patch is (2 h + 1)^2 cells.
    dt_s, substeps : integration step and steps per control period.
    max_speed_mps : speed that the action 1 commands (heading_speed mode).
    time_limit_s : truncation time.
    energy_budget_J : battery energy available for propulsion.
    prior_std_nT : prior standard deviation sigma_p of the map cells.
    map_correlation_m : correlation length l of the map update.
    footprint_cells : half-width of the update footprint (cells).
    rho_min : smallest correlation that still updates a cell.
    noise_density_nT_rtHz : magnetometer white noise (one-sided ASD); one sample per control
        period, so its std is ``noise_std_nT(density, 1 / period)``.
    reward_weights : (info gain, map error, energy) weights.
    reward_scale : common scale of the reward terms.
    waypoint_max_s : longest waypoint macro-step.
    start_margin : fraction of the area kept clear at the edges when drawing the start.
    vessel : vessel preset name; control, guidance : mission-schema overrides.
    environment : optional disturbances (calm water when None).
    anomaly : how the hidden field is drawn.
    """

    area_m: tuple[float, float] = (120.0, 120.0)
    cell_m: float = 4.0
    shoreline_m: tuple | None = None
    action_mode: str = "heading_speed"
    map_observation: bool = False
    patch_half_cells: int = 5
    dt_s: float = DEFAULT_DT_S
    substeps: int = DEFAULT_SUBSTEPS
    max_speed_mps: float = 2.0 * KNOT_MPS
    time_limit_s: float = 1200.0
    energy_budget_J: float = 1.0e6
    prior_std_nT: float = 15.0
    map_correlation_m: float = 6.0
    footprint_cells: int = 2
    rho_min: float = 0.05
    noise_density_nT_rtHz: float = DEFAULT_NOISE_DENSITY_NT_RTHZ
    reward_weights: tuple[float, float, float] = (1.0, 1.0, 0.5)
    reward_scale: float = 100.0
    waypoint_max_s: float = 60.0
    start_margin: float = 0.2
    vessel: str = "kriso"
    control: dict | None = None
    guidance: dict | None = None
    environment: Environment | None = None
    anomaly: AnomalyConfig = field(default_factory=AnomalyConfig)

    def __post_init__(self) -> None:
        positive = (
            "cell_m",
            "dt_s",
            "max_speed_mps",
            "time_limit_s",
            "energy_budget_J",
            "prior_std_nT",
            "map_correlation_m",
            "reward_scale",
            "waypoint_max_s",
        )
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ScenarioError(f"{ENV_ID}: {name} = {v!r} must be a finite number > 0")
        area_ok = (
            len(self.area_m) == 2
            and all(isinstance(v, (int, float)) and math.isfinite(v) for v in self.area_m)
            and min(self.area_m) >= 2 * self.cell_m
        )
        if not area_ok:
            raise ScenarioError(
                f"{ENV_ID}: area_m = {self.area_m!r} must be (north, east) finite, of at least 2 cells each"
            )
        ny, nx = self.grid_shape
        if ny * nx > MAX_MAP_CELLS:
            raise ScenarioError(
                f"{ENV_ID}: area_m = {self.area_m!r} at cell_m = {self.cell_m!r} is a {ny} x {nx} map; "
                f"at most {MAX_MAP_CELLS:,} cells (raise cell_m or shrink the area)"
            )
        if self.action_mode not in ACTION_MODES:
            raise ScenarioError(
                f"{ENV_ID}: action_mode {self.action_mode!r} unknown; allowed: {', '.join(ACTION_MODES)}"
            )
        for name, lo in (("substeps", 1), ("patch_half_cells", 0), ("footprint_cells", 0)):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < lo:
                raise ScenarioError(f"{ENV_ID}: {name} = {getattr(self, name)!r} must be an integer >= {lo}")
        if (2 * self.patch_half_cells + 1) ** 2 > MAX_MAP_CELLS:
            raise ScenarioError(
                f"{ENV_ID}: patch_half_cells = {self.patch_half_cells!r} gives a patch of more than "
                f"{MAX_MAP_CELLS:,} cells"
            )
        if not 0.0 <= self.start_margin < 0.5:
            raise ScenarioError(f"{ENV_ID}: start_margin = {self.start_margin!r} must be in [0, 0.5)")
        if len(self.reward_weights) != 3 or not all(math.isfinite(w) for w in self.reward_weights):
            raise ScenarioError(
                f"{ENV_ID}: reward_weights = {self.reward_weights!r} must be 3 finite numbers"
            )
        if self.shoreline_m is not None:
            poly = np.asarray(self.shoreline_m, float)
            if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.isfinite(poly).all():
                raise ScenarioError(f"{ENV_ID}: shoreline_m must be >= 3 finite [north, east] vertices")

    @property
    def grid_shape(self) -> tuple[int, int]:
        """(ny, nx) cells of the map (the area is rounded up to whole cells)."""
        return (
            int(math.ceil(self.area_m[0] / self.cell_m - 1e-9)),
            int(math.ceil(self.area_m[1] / self.cell_m - 1e-9)),
        )

    @property
    def control_period_s(self) -> float:
        """Duration of one control period (s)."""
        return self.dt_s * self.substeps


def make_config(config: SurveyConfig | None = None, **overrides: Any) -> SurveyConfig:
    """A SurveyConfig from an optional base and keyword overrides (ScenarioError on unknown keys)."""
    base = config or SurveyConfig()
    names = {f.name for f in dataclasses.fields(SurveyConfig)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise ScenarioError(
            f"{ENV_ID}: unknown option(s) {', '.join(bad)}; allowed: {', '.join(sorted(names))}"
        )
    return dataclasses.replace(base, **overrides) if overrides else base


class SurveyCore(Core):
    """N rows of SurveyPlanning state (arrays named as in :mod:`asvsim.envs.survey_kernel`)."""

    name = ENV_ID

    def __init__(self, cfg: SurveyConfig, n: int, parallel: bool) -> None:
        super().__init__(n, parallel)
        ny, nx = cfg.grid_shape
        need = self.n * ny * nx * MAP_ARRAYS_PER_ROW * np.dtype(np.float64).itemsize
        if need > MAX_MAP_BYTES:
            raise ScenarioError(
                f"{ENV_ID}: {self.n} envs of {ny} x {nx} cells need {need / 2**30:.1f} GiB of map state; "
                f"at most {MAX_MAP_BYTES / 2**30:g} GiB (fewer envs or a coarser cell_m)"
            )
        self.cfg = cfg
        pv, cp, gp, vessel, co = vessel_rows(cfg.vessel, cfg.control, cfg.guidance)
        self.vessel = vessel
        self.pv = np.tile(pv, (n, 1))
        self.cp = np.tile(cp, (n, 1))
        self.cs = np.zeros((n, 1))
        self.gp = np.tile(gp, (n, 1))
        self.gs = np.zeros((n, NS))
        self.wp = np.zeros((n, 1, 2))
        self.dist = DisturbanceBatch(n, cfg.environment, vessel, co)
        self.x = np.zeros((n, NX))
        self.bounds = (0.0, 0.0, float(cfg.area_m[0]), float(cfg.area_m[1]))
        self.poly = np.zeros((0, 2)) if cfg.shoreline_m is None else np.asarray(cfg.shoreline_m, float)
        self.water = water_mask(
            (ny, nx), 0.0, 0.0, cfg.cell_m, None if cfg.shoreline_m is None else self.poly
        )
        self.n_water = int(self.water.sum())
        if self.n_water == 0:
            raise ScenarioError(f"{ENV_ID}: shoreline_m leaves no water cell inside area_m")
        self.mean = np.zeros((n, ny, nx))
        self.var = np.zeros((n, ny, nx))
        self.truth = np.zeros((n, ny, nx))
        self.keys = np.zeros(n, np.uint64)
        self.ss = np.zeros((n, K.NSS))
        self.sp = self._param_row()
        half = cfg.patch_half_cells
        self.n_obs = K.N_STATE_OBS + 2 * (2 * half + 1) ** 2
        self.obs = np.zeros((n, self.n_obs), np.float32)  # the kernel writes the observation
        self.single_observation_space = self._observation_space()
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.sources: list = [None] * n

    def _param_row(self) -> np.ndarray:
        c = self.cfg
        sp = np.zeros(K.NSP)
        sp[K.SP_DT], sp[K.SP_NSUB], sp[K.SP_MODE] = c.dt_s, c.substeps, ACTION_MODES[c.action_mode]
        sp[K.SP_UMAX] = c.max_speed_mps
        sp[K.SP_N0], sp[K.SP_E0], sp[K.SP_N1], sp[K.SP_E1] = self.bounds
        sp[K.SP_CELL] = c.cell_m
        sp[K.SP_PRIOR_VAR] = c.prior_std_nT**2
        sp[K.SP_NOISE_STD] = noise_std_nT(c.noise_density_nT_rtHz, 1.0 / c.control_period_s)
        sp[K.SP_CORR], sp[K.SP_FOOT], sp[K.SP_RHO_MIN] = c.map_correlation_m, c.footprint_cells, c.rho_min
        sp[K.SP_EBUDGET], sp[K.SP_TLIMIT] = c.energy_budget_J, c.time_limit_s
        sp[K.SP_W_INFO], sp[K.SP_W_ERR], sp[K.SP_W_ENERGY] = c.reward_weights
        sp[K.SP_SCALE] = c.reward_scale
        sp[K.SP_HALF] = c.patch_half_cells
        sp[K.SP_NWATER] = self.n_water
        sp[K.SP_WP_PERIODS] = max(1, int(round(c.waypoint_max_s / c.control_period_s)))
        sp[K.SP_MEAN_CLIP] = Z_CLIP
        sp[K.SP_U_SCALE], sp[K.SP_V_SCALE], sp[K.SP_R_SCALE] = U_SCALE_MPS, V_SCALE_MPS, R_SCALE_RADPS
        sp[K.SP_Z_CLIP] = Z_CLIP
        return sp

    def _observation_space(self) -> gym.Space:
        w2 = (2 * self.cfg.patch_half_cells + 1) ** 2
        low = np.full(self.n_obs, -1.0)
        high = np.full(self.n_obs, 1.0)
        for j in (K.O_Z, K.O_GRAD):
            low[j], high[j] = -Z_CLIP, Z_CLIP
        low[K.O_ENERGY] = low[K.O_TIME] = 0.0
        s0 = K.N_STATE_OBS
        low[s0 : s0 + w2], high[s0 : s0 + w2] = -Z_CLIP, Z_CLIP
        state = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        if not self.cfg.map_observation:
            return state
        ny, nx = self.cfg.grid_shape
        lo = np.stack([np.full((ny, nx), -Z_CLIP), np.full((ny, nx), -1.0)]).astype(np.float32)
        hi = np.stack([np.full((ny, nx), Z_CLIP), np.full((ny, nx), 1.0)]).astype(np.float32)
        return gym.spaces.Dict({"state": state, "map": gym.spaces.Box(lo, hi, dtype=np.float32)})

    # ------------------------------------------------------------------ reset
    def reset_rows(self, rows: np.ndarray, rngs: list[np.random.Generator]) -> None:
        c = self.cfg
        n1, e1 = self.bounds[2], self.bounds[3]
        ny, nx = c.grid_shape
        for i, rng in zip(rows, rngs, strict=True):
            src = draw_sources(c.anomaly, self.bounds, rng)
            self.sources[i] = src
            self.truth[i] = anomaly_grid(src, c.anomaly, 0.0, 0.0, c.cell_m, (ny, nx))
            self.keys[i] = draw_key(rng)
            self.dist.draw(i, rng)
            m = c.start_margin
            for _ in range(MAX_START_DRAWS):  # a start on water
                pn, pe = rng.uniform(m * n1, (1 - m) * n1), rng.uniform(m * e1, (1 - m) * e1)
                if len(self.poly) == 0 or point_in_polygon(pn, pe, self.poly, len(self.poly)):
                    break
            else:
                raise ScenarioError(f"{ENV_ID}: could not draw a start position on water inside shoreline_m")
            self.x[i] = 0.0
            self.x[i, X_N], self.x[i, X_E] = pn, pe
            self.x[i, X_PSI] = rng.uniform(-math.pi, math.pi)
            self.x[i, X_U] = self.vessel.cruise_speed_mps
            self.cs[i] = 0.0
            self.gs[i] = 0.0
            self.mean[i] = 0.0
            self.var[i] = np.where(self.water, c.prior_std_nT**2, 0.0)
            self.ss[i] = 0.0
        K.start_rows(
            np.asarray(rows, np.int64),
            self.x,
            self.mean,
            self.var,
            self.truth,
            self.water,
            self.keys,
            self.ss,
            self.sp,
            self.writable_observations(),
        )

    # ------------------------------------------------------------------ step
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
            self.dist.sc,
            self.dist.waves,
            self.dist.gusts,
            self.dist.current,
            self.mean,
            self.var,
            self.truth,
            self.water,
            self.poly,
            len(self.poly),
            self.keys,
            self.ss,
            self.sp,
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

    def observations(self, rows: np.ndarray | None = None) -> Any:
        sel = slice(None) if rows is None else rows
        state = self.state_observations(rows)
        if not self.cfg.map_observation:
            return state
        sigma = self.cfg.prior_std_nT
        w = self.water.astype(bool)
        mean = np.where(w, np.clip(self.mean[sel] / sigma, -Z_CLIP, Z_CLIP), 0.0)
        std = np.where(w, np.sqrt(self.var[sel]) / sigma, -1.0)
        return {"state": state, "map": np.stack([mean, std], axis=1).astype(np.float32)}

    def infos(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        sel = slice(None) if rows is None else rows
        idx = self.all_rows if rows is None else np.asarray(rows, np.int64)
        out_f = np.empty((len(K.INFO_FLOAT_KEYS), len(idx)))
        out_i = np.empty((len(K.INFO_INT_KEYS), len(idx)), np.int64)
        K.write_info(idx, self.x, self.ss, self.sp, out_f, out_i)
        return {
            **dict(zip(K.INFO_FLOAT_KEYS, out_f, strict=True)),
            **dict(zip(K.INFO_INT_KEYS, out_i, strict=True)),
            "actions_clipped": self.clipped[sel].copy(),
            "action_clipped": self.clipped_now[sel].copy(),
        }


class SurveyPlanningEnv(CoreEnv):
    """Single SurveyPlanning environment (gymnasium.Env); keywords are :class:`SurveyConfig` fields."""

    def __init__(
        self, render_mode: str | None = None, config: SurveyConfig | None = None, **overrides: Any
    ) -> None:
        self.config = make_config(config, **overrides)
        super().__init__(SurveyCore(self.config, 1, parallel=False), render_mode)
        self._track: list[tuple[float, float]] = []

    @property
    def survey(self) -> SurveyCore:
        """The underlying one-row core (map estimate, truth, vessel state)."""
        return self.core

    def _on_reset(self) -> None:
        self._track = [(self.core.x[0, X_N], self.core.x[0, X_E])]

    def _on_step(self) -> None:
        self._track.append((self.core.x[0, X_N], self.core.x[0, X_E]))

    def render(self):
        """rgb_array: an (H, W, 3) uint8 raster (truth | estimate | std, track); human: a window."""
        if self.render_mode is None:
            gym.logger.warn("SurveyPlanningEnv.render() called without a render_mode")
            return None
        c = self.core
        frame = survey_frame(
            c.truth[0],
            c.mean[0],
            np.sqrt(c.var[0]),
            c.water,
            self.config.cell_m,
            np.asarray(self._track),
            c.x[0, X_PSI],
            self.config.prior_std_nT,
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer(ENV_ID)
        self._viewer.show(frame)
        return None


class SurveyPlanningVectorEnv(CoreVectorEnv):
    """Native vector SurveyPlanning environment: N rows stepped in one numba call."""

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: Any = "NextStep",
        render_mode: str | None = None,
        config: SurveyConfig | None = None,
        **overrides: Any,
    ) -> None:
        self.config = make_config(config, **overrides)
        super().__init__(SurveyCore(self.config, num_envs, parallel=True), autoreset_mode, render_mode)
