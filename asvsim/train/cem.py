"""The cross-entropy method with a diagonal Gaussian (Rubinstein 1999; Szita & Lorincz 2006).

``ask`` samples the population from N(mean, diag(std^2)); ``tell`` refits mean and std to the
elite fraction (the best by fitness), mixed with the previous values by ``smoothing``, and
adds a noise floor that decays each generation so the search does not collapse early.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CEMConfig:
    """Hyperparameters of :class:`CrossEntropyMethod` (policy-weight units).

    Attributes
    ----------
    population : samples per generation.
    elite_fraction : fraction of the population the distribution is refitted to.
    init_std : initial std of every parameter.
    noise_floor : extra std added after each refit, at the first generation.
    noise_decay : factor the noise floor is multiplied by each generation.
    smoothing : weight of the new fit against the previous mean/std (1: new fit only).
    """

    population: int = 64
    elite_fraction: float = 0.2
    init_std: float = 0.3
    noise_floor: float = 0.05
    noise_decay: float = 0.95
    smoothing: float = 0.7


class CrossEntropyMethod:
    """Diagonal-Gaussian CEM around ``mean``."""

    def __init__(self, theta0: np.ndarray, config: CEMConfig = CEMConfig()) -> None:
        self.config = config
        self.mean = np.array(theta0, np.float64)
        self.std = np.full_like(self.mean, config.init_std)
        self.noise = config.noise_floor
        self._samples: np.ndarray | None = None

    @property
    def population_size(self) -> int:
        """Members per generation."""
        return self.config.population

    @property
    def n_elite(self) -> int:
        """Members the distribution is refitted to (at least 2)."""
        return max(2, int(round(self.config.elite_fraction * self.config.population)))

    @property
    def center(self) -> np.ndarray:
        """The current solution (the mean)."""
        return self.mean

    def ask(self, rng: np.random.Generator) -> np.ndarray:
        """Population (population, n) drawn from the current Gaussian."""
        z = rng.standard_normal((self.config.population, len(self.mean)))
        self._samples = self.mean + self.std * z
        return self._samples

    def tell(self, fitness: np.ndarray) -> None:
        """Refit to the elite of the last ``ask``."""
        c = self.config
        elite = self._samples[np.argsort(-np.asarray(fitness), kind="stable")[: self.n_elite]]
        a = c.smoothing
        self.mean = a * elite.mean(axis=0) + (1 - a) * self.mean
        self.std = a * elite.std(axis=0) + (1 - a) * self.std + self.noise
        self.noise *= c.noise_decay
