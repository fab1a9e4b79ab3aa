"""A small deterministic policy in numpy: observation normalisation and a linear or one-hidden-layer MLP.

The policy maps an observation vector x (the env's Box observation, dimensionless) to an
action in [-1, 1]^a::

    z = clip((x - mean) / std, -OBS_CLIP, OBS_CLIP)
    action = tanh(W z + b)                                     (hidden = 0, linear)
    action = tanh(W2 tanh(W1 z + b1) + b2)                     (hidden = H)

Every weight lives in one flat parameter vector (what the optimisers search), and
:meth:`PolicySpec.act_batch` evaluates a whole population of parameter vectors at once, one
block of env rows per member. The normalisation statistics are accumulated by
:class:`ObsNormalizer` over the observations of one generation and frozen for the next, so
every member of a generation sees the same normalisation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asvsim.errors import TrainingError

#: normalised observations are clipped to +-this many standard deviations
OBS_CLIP = 5.0
#: smallest standard deviation used to normalise a component (components of the
#: observation that never vary, e.g. the heading patch off the area, are left unscaled)
MIN_STD = 1e-2
#: file a trained policy is stored in, inside its folder
POLICY_FILE = "policy.npz"


@dataclass(frozen=True)
class PolicySpec:
    """Shapes of a policy and the layout of its flat parameter vector.

    Attributes
    ----------
    obs_dim : length of the (flattened) observation.
    act_dim : length of the action.
    hidden : units of the hidden layer; 0 for a linear policy.
    """

    obs_dim: int
    act_dim: int
    hidden: int = 0

    @property
    def shapes(self) -> list[tuple[int, ...]]:
        """Weight and bias shapes, in parameter-vector order."""
        if self.hidden == 0:
            return [(self.act_dim, self.obs_dim), (self.act_dim,)]
        h = self.hidden
        return [(h, self.obs_dim), (h,), (self.act_dim, h), (self.act_dim,)]

    @property
    def n_params(self) -> int:
        """Length of the flat parameter vector."""
        return int(sum(np.prod(s) for s in self.shapes))

    def initial_params(self, rng: np.random.Generator) -> np.ndarray:
        """Start point of a search: a linear policy at zero (action 0 everywhere); an MLP with
        first-layer weights ~ N(0, 1 / obs_dim) (so the hidden units are not saturated) and a
        zero output layer."""
        theta = np.zeros(self.n_params)
        if self.hidden:
            n1 = self.hidden * self.obs_dim
            theta[:n1] = rng.standard_normal(n1) / np.sqrt(self.obs_dim)
        return theta

    def unflatten(self, params: np.ndarray) -> list[np.ndarray]:
        """Split parameter vectors (..., n_params) into weight arrays (..., *shape)."""
        out, k = [], 0
        lead = params.shape[:-1]
        for s in self.shapes:
            n = int(np.prod(s))
            out.append(params[..., k : k + n].reshape(*lead, *s))
            k += n
        return out

    def act_batch(self, params: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Actions of M members on their blocks of rows.

        Parameters
        ----------
        params : ndarray (M, n_params)
        z : ndarray (M, R, obs_dim), normalised observations (R rows per member)

        Returns
        -------
        ndarray (M, R, act_dim), in [-1, 1]
        """
        w = self.unflatten(params)
        if self.hidden == 0:
            return np.tanh(np.einsum("mrd,mad->mra", z, w[0]) + w[1][:, None, :])
        h = np.tanh(np.einsum("mrd,mhd->mrh", z, w[0]) + w[1][:, None, :])
        return np.tanh(np.einsum("mrh,mah->mra", h, w[2]) + w[3][:, None, :])


class ObsNormalizer:
    """Running mean and std of observations (sums over every observation seen).

    ``mean`` and ``std`` are the frozen values the policy uses; :meth:`update` adds a batch of
    observations to the sums and :meth:`freeze` copies the running values into them (the
    trainer freezes once per generation).
    """

    def __init__(self, dim: int) -> None:
        self.count = 0.0
        self.sum = np.zeros(dim)
        self.sumsq = np.zeros(dim)
        self.mean = np.zeros(dim)
        self.std = np.ones(dim)

    def update(self, obs: np.ndarray) -> None:
        """Add observations (K, dim) to the running sums."""
        if len(obs):
            x = np.asarray(obs, np.float64)
            self.count += len(x)
            self.sum += x.sum(axis=0)
            self.sumsq += np.square(x).sum(axis=0)

    def freeze(self) -> None:
        """Set ``mean``/``std`` from the running sums (unchanged if nothing was seen)."""
        if self.count > 0:
            self.mean = self.sum / self.count
            var = np.maximum(self.sumsq / self.count - np.square(self.mean), 0.0)
            self.std = np.maximum(np.sqrt(var), MIN_STD)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """(obs - mean) / std, clipped to +-OBS_CLIP, float64."""
        return np.clip((np.asarray(obs, np.float64) - self.mean) / self.std, -OBS_CLIP, OBS_CLIP)


@dataclass
class Policy:
    """A trained policy: spec, parameters and frozen normalisation; callable on one observation.

    Also an agent for :func:`asvsim.envs.baselines.run_episode` (``reset(env)``, ``policy(obs)``).
    """

    spec: PolicySpec
    params: np.ndarray
    obs_mean: np.ndarray
    obs_std: np.ndarray
    env_id: str = ""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (K, act_dim) float32 for observations (K, obs_dim)."""
        z = np.clip((np.asarray(obs, np.float64) - self.obs_mean) / self.obs_std, -OBS_CLIP, OBS_CLIP)
        return self.spec.act_batch(self.params[None], z[None])[0].astype(np.float32)

    def reset(self, env) -> None:
        """Nothing to reset: the policy is memoryless."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action (act_dim,) float32 for one observation."""
        return self.act(np.asarray(obs).reshape(1, -1))[0]

    def save(self, folder: str | Path) -> Path:
        """Write ``folder/policy.npz`` (weights, normalisation, shapes, env id)."""
        path = Path(folder) / POLICY_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(
            path,
            params=self.params,
            obs_mean=self.obs_mean,
            obs_std=self.obs_std,
            spec=json.dumps({"obs_dim": self.spec.obs_dim, "act_dim": self.spec.act_dim,
                             "hidden": self.spec.hidden}),
            env_id=self.env_id,
        )  # fmt: skip
        return path


def load_policy(folder: str | Path) -> Policy:
    """Read a policy saved by :meth:`Policy.save` (TrainingError if the folder holds none)."""
    path = Path(folder) / POLICY_FILE
    if not path.is_file():
        raise TrainingError(f"{folder}: no {POLICY_FILE} (not a folder written by asvsim train)")
    try:
        with np.load(path, allow_pickle=False) as f:
            spec = PolicySpec(**json.loads(str(f["spec"])))
            arrays = (f["params"].copy(), f["obs_mean"].copy(), f["obs_std"].copy())
            pol = Policy(spec, *arrays, str(f["env_id"]))
    except (KeyError, ValueError, TypeError) as exc:
        raise TrainingError(f"{path}: not a valid policy file ({exc})") from None
    if pol.params.shape != (spec.n_params,):
        raise TrainingError(f"{path}: {pol.params.shape[0]} parameters, its shapes need {spec.n_params}")
    return pol
