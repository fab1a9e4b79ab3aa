"""OpenAI-style evolution strategies (Salimans et al. 2017): antithetic Gaussian perturbations,
centred-rank fitness shaping, an Adam step on the estimated gradient, weight decay.

``ask`` returns the population (the centre's perturbations theta +- sigma eps, in pairs);
``tell`` takes their fitness (higher is better) and moves the centre. The search state is
only the centre and Adam's moments; all randomness comes from the Generator passed to ``ask``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Adam's moment decay rates and its denominator guard (Kingma & Ba 2015 defaults)
ADAM_BETA1 = 0.9
ADAM_BETA2 = 0.999
ADAM_EPS = 1e-8


@dataclass(frozen=True)
class ESConfig:
    """Hyperparameters of :class:`EvolutionStrategy` (parameter units: those of the policy's
    weights, acting on normalised observations).

    Attributes
    ----------
    pairs : antithetic pairs per generation (population 2 x pairs).
    sigma : perturbation std.
    learning_rate : Adam step size.
    weight_decay : L2 pull of the centre towards 0 per step (fraction of the centre).
    """

    pairs: int = 32
    sigma: float = 0.3
    learning_rate: float = 0.1
    weight_decay: float = 0.005


def centered_ranks(fitness: np.ndarray) -> np.ndarray:
    """Fitness replaced by its rank, scaled to [-0.5, 0.5] (ties broken by position)."""
    ranks = np.empty(len(fitness))
    ranks[np.argsort(fitness, kind="stable")] = np.arange(len(fitness))
    return ranks / max(len(fitness) - 1, 1) - 0.5


class EvolutionStrategy:
    """Antithetic ES with rank shaping and Adam, around a centre ``theta``."""

    def __init__(self, theta0: np.ndarray, config: ESConfig = ESConfig()) -> None:
        self.config = config
        self.theta = np.array(theta0, np.float64)
        self.m = np.zeros_like(self.theta)
        self.v = np.zeros_like(self.theta)
        self.t = 0
        self._eps: np.ndarray | None = None

    @property
    def population_size(self) -> int:
        """Members per generation."""
        return 2 * self.config.pairs

    @property
    def center(self) -> np.ndarray:
        """The current solution."""
        return self.theta

    def ask(self, rng: np.random.Generator) -> np.ndarray:
        """Population (2 pairs, n): theta + sigma eps_k and theta - sigma eps_k for each pair."""
        eps = rng.standard_normal((self.config.pairs, len(self.theta)))
        self._eps = eps
        s = self.config.sigma
        return np.concatenate([self.theta + s * eps, self.theta - s * eps])

    def tell(self, fitness: np.ndarray) -> None:
        """Move the centre up the rank-shaped fitness gradient (fitness of the last ``ask``)."""
        c = self.config
        w = centered_ranks(np.asarray(fitness, np.float64))
        w_pos, w_neg = w[: c.pairs], w[c.pairs :]
        grad = (w_pos - w_neg) @ self._eps / (2 * c.pairs * c.sigma)
        grad -= c.weight_decay * self.theta  # ascent direction, decay included
        self.t += 1
        self.m = ADAM_BETA1 * self.m + (1 - ADAM_BETA1) * grad
        self.v = ADAM_BETA2 * self.v + (1 - ADAM_BETA2) * grad * grad
        m_hat = self.m / (1 - ADAM_BETA1**self.t)
        v_hat = self.v / (1 - ADAM_BETA2**self.t)
        self.theta = self.theta + c.learning_rate * m_hat / (np.sqrt(v_hat) + ADAM_EPS)
