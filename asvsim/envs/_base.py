"""Machinery shared by the environments: action checks, the single env and the vector env.

Each environment type is a *core*: N rows of flat arrays plus a numba step kernel (the
SurveyPlanning and WaypointTracking modules define one each). :class:`CoreEnv` is the
``gymnasium.Env`` over a core of one row; :class:`CoreVectorEnv` the native
``gymnasium.vector.VectorEnv`` over a core of N rows, stepped in one kernel call. Row i of a
vector env draws its episodes from its own Generator, seeded like gymnasium's SyncVectorEnv
seeds sub-environment i (``seed + i``), so it reproduces the single env seeded alike.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from asvsim.errors import EnvError
from asvsim.jit import kernel

#: blocks of rows a parallel kernel call spreads over its threads
ROW_CHUNKS = 16
#: blocks a thread takes at a time: one, so a thread that finishes early (rows near the area's
#: edge are cheaper; a shared core is slower) takes the next block instead of idling
PARALLEL_CHUNKSIZE = 1


#: numpy dtype kinds an action may have: signed and unsigned integers and real floats (not
#: bool, complex, strings or objects: those are refused, never converted)
ACTION_KINDS = "iuf"
#: reset options each kind of env understands (anything else is refused)
SINGLE_RESET_OPTIONS: frozenset[str] = frozenset()
VECTOR_RESET_OPTIONS: frozenset[str] = frozenset({"reset_mask"})


def check_action(
    env_name: str, action: Any, space: gym.spaces.Box, batch: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Validate an action (or a batch of them) and clip it to a Box space.

    Finite real components outside the box are clipped to it and counted (gymnasium's
    convention for continuous control, e.g. ``ClipAction``); everything else is refused.

    Parameters
    ----------
    env_name : str
        Environment id, named in error messages.
    action : array_like
        Real numbers, shape ``space.shape`` (``batch`` None) or ``(batch, *space.shape)``.
    space : gymnasium.spaces.Box
    batch : int or None

    Returns
    -------
    clipped : ndarray, float64, shape (batch or 1, *space.shape)
    n_clipped : ndarray of int, per row: how many components were outside the space.

    Raises
    ------
    asvsim.errors.EnvError (a ValueError)
        For a non-numeric, complex or boolean action, a wrong shape, or a NaN or infinite
        component; the message names the env and the first bad component.
    """
    try:
        a = np.asarray(action)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        raise EnvError(f"{env_name}: action {action!r} is not an array of numbers ({exc})") from None
    if a.dtype.kind not in ACTION_KINDS:
        kind = _KIND_NAMES.get(a.dtype.kind, "not numeric")
        raise EnvError(
            f"{env_name}: action {action!r} has dtype {a.dtype} ({kind}); actions must be real numbers"
        )
    want = space.shape if batch is None else (batch, *space.shape)
    if a.shape != want:
        raise EnvError(f"{env_name}: action {action!r} has shape {a.shape}, expected {want}")
    rows = a.astype(np.float64, copy=False).reshape(-1, int(np.prod(space.shape)))
    out = np.empty_like(rows)
    n_clipped = np.empty(rows.shape[0], np.int64)
    low = space.low.astype(np.float64).ravel()
    high = space.high.astype(np.float64).ravel()
    bad = _clip_rows(rows, low, high, out, n_clipped)
    if bad >= 0:
        where = tuple(int(i) for i in np.unravel_index(bad, want))
        raise EnvError(
            f"{env_name}: action component {where} is {rows.flat[bad]}; actions must be finite "
            f"(components outside [{space.low.min():g}, {space.high.max():g}] are clipped)"
        )
    return out.reshape(-1, *space.shape), n_clipped


#: what a refused dtype kind is, for the message
_KIND_NAMES = {
    "b": "boolean", "c": "complex", "U": "text", "S": "bytes", "O": "objects", "M": "dates", "m": "durations",
}  # fmt: skip


def check_reset_options(env_name: str, options: Any, allowed: frozenset[str]) -> dict:
    """``options`` of ``reset`` as a dict (None: empty), refusing unknown keys.

    Raises
    ------
    asvsim.errors.EnvError
        When ``options`` is not a dict or has a key outside ``allowed``.
    """
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise EnvError(f"{env_name}: reset options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(map(str, set(options) - allowed))
    if unknown:
        raise EnvError(
            f"{env_name}: unknown reset option(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(allowed)) or 'none'}"
        )
    return options


def check_num_envs(env_name: str, num_envs: Any) -> int:
    """``num_envs`` as an int >= 1 (EnvError otherwise: 0 or negative, bool, float, text)."""
    if isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise EnvError(f"{env_name}: num_envs = {num_envs!r} must be an integer >= 1")
    return int(num_envs)


@kernel(inline="always")
def clip(v, lo, hi):
    """``v`` limited to [lo, hi] (the kernels' observation scaling)."""
    return min(max(v, lo), hi)


@kernel
def _clip_rows(a, low, high, out, n_clipped):
    """One pass over an (rows, d) action batch: clip to [low, high] into ``out``, count the
    clipped components of each row into ``n_clipped``; returns the flat index of the first
    NaN or infinite component, -1 when every component is finite."""
    bad = -1
    for i in range(a.shape[0]):
        c = 0
        for j in range(a.shape[1]):
            v = a[i, j]
            if v - v != 0.0:  # NaN or +-inf (inf - inf is NaN; NaN != 0 is True)
                if bad < 0:
                    bad = i * a.shape[1] + j
            elif v < low[j]:
                v = low[j]
                c += 1
            elif v > high[j]:
                v = high[j]
                c += 1
            out[i, j] = v
        n_clipped[i] = c
    return bad


class Core(ABC):
    """N environment rows of one type: arrays, reset drawing and the batched step.

    Subclasses set ``name``, ``single_observation_space``, ``single_action_space`` and
    implement the abstract methods; ``clipped`` counts clipped action components per row
    over the current episode.

    Output arrays are fresh each step, without copying: :meth:`step` hands the kernel new
    reward, termination and observation arrays to write, and :meth:`state_observations` returns
    the observation array itself. It is never written again: a reset that must change rows of
    an observation already returned first takes a copy (:meth:`writable_observations`).
    """

    name: str
    single_observation_space: gym.Space
    single_action_space: gym.spaces.Box

    def __init__(self, n: int, parallel: bool) -> None:
        self.n = check_num_envs(self.name, n)
        self.parallel = bool(parallel)
        self.n_chunks = max(1, min(self.n, ROW_CHUNKS))
        self.clipped = np.zeros(self.n, np.int64)
        self.clipped_now = np.zeros(self.n, bool)
        self.rew = np.zeros(self.n)
        self.term = np.zeros(self.n, bool)
        self.trunc = np.zeros(self.n, bool)
        self.obs: np.ndarray = np.zeros((self.n, 0), np.float32)  # subclasses size it
        self.all_rows = np.arange(self.n)
        self._obs_returned = False

    @abstractmethod
    def reset_rows(self, rows: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Draw new episodes for ``rows`` (rngs[k] serves rows[k]) and write their observations."""

    @abstractmethod
    def _kernel_step(self, actions: np.ndarray, active: np.ndarray) -> None:
        """Advance active rows by ``actions`` (n, action_dim), filling rew/term/trunc/obs."""

    @abstractmethod
    def observations(self, rows: np.ndarray | None = None) -> Any:
        """Fresh observation arrays of ``rows`` (all rows when None), batched."""

    @abstractmethod
    def infos(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Info arrays of ``rows`` (all when None), one entry per key."""

    def begin_episode(self, rows: np.ndarray) -> None:
        """Reset the per-episode bookkeeping of ``rows``."""
        self.clipped[rows] = 0
        self.clipped_now[rows] = False

    def step(self, actions: np.ndarray, n_clipped: np.ndarray, active: np.ndarray) -> None:
        """Step the active rows; inactive rows get reward 0, no termination and keep their
        observation. rew, term, trunc and obs are new arrays afterwards."""
        self.rew = np.zeros(self.n)
        self.term = np.zeros(self.n, bool)
        self.trunc = np.zeros(self.n, bool)
        obs = np.empty_like(self.obs)
        if not active.all():
            obs[~active] = self.obs[~active]
        self.obs, self._obs_returned = obs, False
        self.clipped_now = (n_clipped > 0) & active
        self.clipped[active] += n_clipped[active]
        self._kernel_step(actions, active)

    def state_observations(self, rows: np.ndarray | None = None) -> np.ndarray:
        """The observation rows (all rows: the current array itself, which is not written again)."""
        if rows is None:
            self._obs_returned = True
            return self.obs
        return self.obs[rows]

    def writable_observations(self) -> np.ndarray:
        """The observation array, copied first if it was returned (call before writing rows)."""
        if self._obs_returned:
            self.obs, self._obs_returned = self.obs.copy(), False
        return self.obs


def _row(obs: Any, i: int) -> Any:
    if isinstance(obs, dict):
        return {k: v[i] for k, v in obs.items()}
    return obs[i]


class CoreEnv(gym.Env):
    """A gymnasium.Env over a one-row core (subclasses set ``core_class``, ``make_config``)."""

    metadata: dict[str, Any] = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": 4,
    }  # one frame per default control period

    def __init__(self, core: Core, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"{core.name}: render_mode {render_mode!r} unknown; allowed: "
                f"{', '.join(self.metadata['render_modes'])} or None"
            )
        self.core = core
        self.render_mode = render_mode
        self.observation_space = core.single_observation_space
        self.action_space = core.single_action_space
        self._rows = np.zeros(1, np.int64)
        self._active = np.ones(1, bool)
        self._viewer = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` reseeds ``self.np_random`` (gymnasium convention).
        The single env takes no ``options`` (an empty dict or None; other keys are refused)."""
        check_reset_options(self.core.name, options, SINGLE_RESET_OPTIONS)
        super().reset(seed=seed)
        self.core.begin_episode(self._rows)
        self.core.reset_rows(self._rows, [self.np_random])
        self._on_reset()
        if self.render_mode == "human":
            self.render()
        return _row(self.core.observations(self._rows), 0), self._info()

    def step(self, action):
        """Advance one control period (or macro-step); see the environment's docs."""
        a, n_clip = check_action(self.core.name, action, self.action_space, None)
        self.core.step(a, n_clip, self._active)
        self._on_step()
        if self.render_mode == "human":
            self.render()
        obs = _row(self.core.observations(self._rows), 0)
        return obs, float(self.core.rew[0]), bool(self.core.term[0]), bool(self.core.trunc[0]), self._info()

    def _info(self) -> dict[str, Any]:
        return {k: v[0].item() for k, v in self.core.infos(self._rows).items()}

    def _on_reset(self) -> None:
        """Hook for rendering bookkeeping."""

    def _on_step(self) -> None:
        """Hook for rendering bookkeeping."""

    def close(self) -> None:
        """Close the human viewer, if one was opened."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def _mask(value: np.ndarray, n: int) -> np.ndarray:
    return np.ones(n, bool) if value is None else value


class CoreVectorEnv(VectorEnv):
    """A native gymnasium VectorEnv over an N-row core: one kernel call per step.

    Parameters
    ----------
    core : Core
        The N rows.
    autoreset_mode : AutoresetMode or str
        NEXT_STEP (default): a finished row is reset on the following ``step`` call, which
        returns its first observation with reward 0 and ignores its action. SAME_STEP: it is
        reset within the step that finished it; the returned observation is the new episode's
        first and ``info["final_obs"]`` / ``info["final_info"]`` hold the last ones.
        DISABLED: the caller resets rows with ``reset(options={"reset_mask": mask})``.
    """

    def __init__(
        self,
        core: Core,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"{core.name}: the vector env does not render; use the single env "
                f"(render_mode {render_mode!r})"
            )
        self.core = core
        self.num_envs = core.n
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {"autoreset_mode": self.autoreset_mode, "render_modes": []}
        self.render_mode = None
        self.single_observation_space = core.single_observation_space
        self.single_action_space = core.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._needs_reset = np.zeros(self.num_envs, bool)
        self._all = np.arange(self.num_envs)
        self._active = np.ones(self.num_envs, bool)

    def _reset_rows(self, rows: np.ndarray, seeds: list[int | None]) -> None:
        for i, s in zip(rows, seeds, strict=True):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
        self.core.begin_episode(rows)
        self.core.reset_rows(rows, [self._rngs[i] for i in rows])
        self._needs_reset[rows] = False

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset all rows (or ``options["reset_mask"]`` rows); int seed s gives row i seed s + i."""
        options = check_reset_options(self.core.name, options, VECTOR_RESET_OPTIONS)
        super().reset(seed=seed if isinstance(seed, int) else None)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise EnvError(f"{self.core.name}: {len(seeds)} seeds given for {self.num_envs} envs")
        mask = options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise EnvError(
                    f"{self.core.name}: reset_mask must be a bool array of shape ({self.num_envs},)"
                )
        rows = self._all if mask is None else np.flatnonzero(mask)
        self._reset_rows(rows, [seeds[i] for i in rows])
        return self.core.observations(), self._batched(self.core.infos(), _mask(mask, self.num_envs))

    def step(self, actions):
        """Step every row in one kernel call (autoreset per ``metadata["autoreset_mode"]``)."""
        a, n_clip = check_action(self.core.name, actions, self.single_action_space, self.num_envs)
        mode = self.autoreset_mode
        if mode == AutoresetMode.NEXT_STEP and self._needs_reset.any():
            rows = np.flatnonzero(self._needs_reset)
            self._reset_rows(rows, [None] * len(rows))
            active = ~np.isin(self._all, rows)
        else:
            active = self._active
        self.core.step(a, n_clip, active)
        rew, term, trunc = self.core.rew, self.core.term, self.core.trunc  # fresh each step
        done = term | trunc
        extra: dict[str, Any] = {}
        if mode == AutoresetMode.SAME_STEP and done.any():
            rows = np.flatnonzero(done)
            final_obs = np.empty(self.num_envs, dtype=object)
            last = self.core.observations(rows)
            for k, i in enumerate(rows):
                final_obs[i] = _row(last, k)
            final_info = self._batched(self.core.infos(), done)
            self._reset_rows(rows, [None] * len(rows))
            extra = {
                "final_obs": final_obs,
                "_final_obs": done.copy(),
                "final_info": final_info,
                "_final_info": done.copy(),
            }
        elif mode != AutoresetMode.SAME_STEP:
            self._needs_reset = done if mode == AutoresetMode.NEXT_STEP else self._needs_reset
        info = self._batched(self.core.infos(), np.ones(self.num_envs, bool))
        info.update(extra)
        return self.core.observations(), rew, term, trunc, info

    @staticmethod
    def _batched(info: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
        """gymnasium's vector info layout: each key beside its ``_key`` mask (one fresh mask
        array, shared by the keys of this call)."""
        mask = mask.copy()
        out: dict[str, Any] = {}
        for k, v in info.items():
            out[k] = v
            out["_" + k] = mask
        return out
