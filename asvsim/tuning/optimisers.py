"""Optimisers of the tuner (:data:`OPTIMISERS`), both from scipy.optimize, in the unit log cube.

Each is called as ``optimiser(f_batch, x0, budget, rng)``: ``f_batch`` maps the columns of a
(d, n) array of unit coordinates to n objectives (and records every evaluation, so the
optimisers return nothing), ``x0`` is the design, ``budget`` the number of evaluations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import differential_evolution, minimize

INITIAL_STEP = 0.1  # Nelder-Mead initial simplex step, fraction of each log range
DE_POPSIZE = 6  # differential evolution: population = DE_POPSIZE x dimensions


def _nelder_mead(f_batch, x0: np.ndarray, budget: int, rng: np.random.Generator) -> None:
    """Bounded Nelder-Mead in the unit log cube from ``x0``, at most ``budget`` evaluations
    (deterministic: ``rng`` is unused); the initial simplex steps INITIAL_STEP inward."""
    d = len(x0)
    simplex = np.vstack(
        [x0]
        + [np.clip(x0 + INITIAL_STEP * np.eye(d)[i] * (1 if x0[i] < 0.5 else -1), 0, 1) for i in range(d)]
    )
    minimize(
        lambda z: f_batch(z)[0],
        x0,
        method="Nelder-Mead",
        bounds=[(0.0, 1.0)] * d,
        options={"maxfev": budget, "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-4},
    )


def _differential_evolution(f_batch, x0: np.ndarray, budget: int, rng: np.random.Generator) -> None:
    """scipy's differential evolution over the unit log cube, population DE_POPSIZE x d seeded
    with ``x0``, each generation one vectorised call, about ``budget`` evaluations in all."""
    d = len(x0)
    pop = DE_POPSIZE * d
    maxiter = max(0, budget // pop - 1)
    differential_evolution(
        f_batch,
        [(0.0, 1.0)] * d,
        popsize=DE_POPSIZE,
        maxiter=maxiter,
        x0=x0,
        vectorized=True,
        updating="deferred",
        polish=False,
        tol=0.0,
        rng=rng,
    )


OPTIMISERS: dict[str, Callable] = {
    "nelder-mead": _nelder_mead,
    "differential-evolution": _differential_evolution,
}
