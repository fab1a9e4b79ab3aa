"""The tuner's objective: candidate settings run as missions on fixed seeds, then scored.

:func:`evaluate_missions` runs every candidate (a dict of dotted overrides) on every seed the
way `asvsim run` does; :class:`Evaluator` turns their metrics into the objective of
:data:`OBJECTIVES` with the missed-waypoint and energy penalties against the scenario's own
settings, and keeps the history of every evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from asvsim.errors import TuningError
from asvsim.mission.runner import uses_navigation
from asvsim.mission.scenario import Scenario
from asvsim.mission.simulate import Track
from asvsim.sweep.missions import (
    THREADS_PER_TASK,
    batch_limit,
    check_navigation_mode,
    run_missions,
    run_task,
)

MISSED_WAYPOINT_PENALTY = 10.0  # objective multiplied by 1 + this x (missed fraction of the plan)
ENERGY_LIMIT_FACTOR = 1.2  # energy per waypoint allowed relative to the scenario's own settings
ENERGY_EXCESS_PENALTY = 10.0  # objective multiplied by 1 + this x (energy ratio above the limit)
INVALID_OBJECTIVE = 1e6
WEIGHTS: dict[str, float] = {"cross_track_rmse_m": 1.0, "heading_rmse_deg": 1.0, "energy_Wh": 1.0}


def _mean_metric(name: str) -> Callable[[list[dict], list[dict]], float]:
    def f(metrics: list[dict], _reference: list[dict]) -> float:
        return float(np.mean([m[name] for m in metrics]))

    f.__doc__ = f"Mean {name} over the seeds."
    return f


def _weighted(metrics: list[dict], reference: list[dict]) -> float:
    """Sum over WEIGHTS of weight x mean metric / the default setting's mean metric."""
    total = 0.0
    for name, w in WEIGHTS.items():
        ref = float(np.mean([m[name] for m in reference]))
        total += w * float(np.mean([m[name] for m in metrics])) / max(ref, 1e-12)
    return total


OBJECTIVES: dict[str, Callable[[list[dict], list[dict]], float]] = {
    "cross_track_rmse_m": _mean_metric("cross_track_rmse_m"),
    "heading_rmse_deg": _mean_metric("heading_rmse_deg"),
    "energy_Wh": _mean_metric("energy_Wh"),
    "weighted": _weighted,
}


def check_objective(objective: str) -> None:
    """Raise TuningError unless ``objective`` is a key of :data:`OBJECTIVES`."""
    if objective not in OBJECTIVES:
        raise TuningError(f"--objective {objective!r}: allowed {', '.join(OBJECTIVES)}")


@dataclass
class Evaluation:
    """One objective evaluation: parameter values, the objective and the mean metrics."""

    index: int
    label: str
    params: dict
    objective: float
    metrics: dict


def simulate_candidates(
    scenario: Scenario, seeds: list[int], candidates: list[dict], navigation: str = "scenario"
) -> list[list[Track]]:
    """Tracks of every candidate (dict of dotted overrides) on every seed, simulated as
    `asvsim run` does (see :func:`asvsim.sweep.run_missions`), for the figures."""
    scen = [scenario.with_overrides(c) for c in candidates]
    runs = run_missions([s for s in scen for _ in seeds], [sd for _ in scen for sd in seeds], navigation)
    n = len(seeds)
    return [[t for t, _ in runs[i * n : (i + 1) * n]] for i in range(len(candidates))]


def evaluate_missions(
    scenario: Scenario,
    seeds: list[int],
    candidates: list[dict],
    navigation: str = "scenario",
    submit: Callable | None = None,
) -> list[list[dict]]:
    """Metrics (those of `asvsim run`, :func:`asvsim.sweep.mission_metrics`) of every candidate
    on every seed; ``valid`` is false for a run that failed or diverged.

    Missions on perfect navigation run in-process in as few batches as
    :func:`asvsim.sweep.batch_limit` allows; missions with the EKF in the loop (one at a time
    by nature) are spread over a process pool when ``submit`` is given.
    """
    scen = [scenario.with_overrides(c) for c in candidates]
    flat = [(s, sd) for s in scen for sd in seeds]
    if submit is not None and navigation == "scenario" and uses_navigation(scenario):
        futures = [submit(run_task, [s], [sd], THREADS_PER_TASK, navigation) for s, sd in flat]
        results = [f.result()[0] for f in futures]
    else:
        size = batch_limit(scenario)  # a population x seeds can exceed memory in one batch
        results = []
        for i in range(0, len(flat), size):
            part = flat[i : i + size]
            results += run_task([s for s, _ in part], [sd for _, sd in part], None, navigation)
    for m in results:
        m["valid"] = not m.get("error")
    n = len(seeds)
    return [results[i * n : (i + 1) * n] for i in range(len(candidates))]


NUMERIC_SKIP = ("valid", "error", "navigation", "completed")


def _energy_per_waypoint(m: dict) -> float:
    return m["energy_Wh"] / max(m["waypoints_reached"], 1)


class Evaluator:
    """Mean objective over fixed seeds of candidate settings.

    Parameters
    ----------
    scenario : Scenario
        The scenario to tune (its disturbances are what the gains must cope with).
    seeds : list of int
    objective : str
        A key of :data:`OBJECTIVES`.
    reference : dict
        The reference setting (the scenario's own values of the searched keys), evaluated
        first and recorded as "default"; its runs set the waypoint counts candidates must
        match and the normalisation of the weighted objective.
    navigation : str
        ``scenario`` (as `asvsim run`) or ``perfect``; see :func:`asvsim.sweep.run_missions`.
    submit : callable, optional
        ``submit(fn, *args) -> future`` of a process pool for missions with the EKF in the loop.
    """

    def __init__(
        self,
        scenario: Scenario,
        seeds: list[int],
        objective: str,
        reference: dict,
        navigation: str = "scenario",
        submit: Callable | None = None,
    ):
        check_objective(objective)
        check_navigation_mode(navigation, TuningError)
        self.scenario, self.seeds, self.objective = scenario, list(seeds), objective
        self.navigation, self.submit = navigation, submit
        self.history: list[Evaluation] = []
        self._cache: dict[tuple, Evaluation] = {}
        self.reference_metrics = self._metrics([reference])[0]
        if not all(m["valid"] for m in self.reference_metrics):
            err = next(m.get("error", "") for m in self.reference_metrics if not m["valid"])
            raise TuningError(
                f"{scenario.where}: the scenario's own settings fail ({err}); nothing to tune from"
            )
        self._record(reference, self.reference_metrics, "default")

    def _metrics(self, candidates: list[dict]) -> list[list[dict]]:
        return evaluate_missions(self.scenario, self.seeds, candidates, self.navigation, self.submit)

    def _score(self, metrics: list[dict]) -> float:
        if not all(m["valid"] for m in metrics):
            return INVALID_OBJECTIVE
        base = OBJECTIVES[self.objective](metrics, self.reference_metrics)
        missed = np.mean(
            [
                max(0, r["waypoints_reached"] - m["waypoints_reached"]) / max(m["waypoints_total"], 1)
                for m, r in zip(metrics, self.reference_metrics, strict=True)
            ]
        )
        # energy per unit of plan covered, against the reference on the same seed
        excess = np.mean(
            [
                max(0.0, _energy_per_waypoint(m) / max(_energy_per_waypoint(r), 1e-12) - ENERGY_LIMIT_FACTOR)
                for m, r in zip(metrics, self.reference_metrics, strict=True)
            ]
        )
        return float(base * (1.0 + MISSED_WAYPOINT_PENALTY * missed) * (1.0 + ENERGY_EXCESS_PENALTY * excess))

    @staticmethod
    def _key(c: dict) -> tuple:
        return tuple(sorted((k, float(v)) for k, v in c.items()))

    def _record(self, c: dict, metrics: list[dict], label: str) -> Evaluation:
        valid = all(m["valid"] for m in metrics)
        names = [n for n in metrics[0] if n not in NUMERIC_SKIP] if valid else []
        mean = {n: float(np.mean([m[n] for m in metrics])) for n in names}
        ev = Evaluation(len(self.history), label, dict(c), self._score(metrics), mean)
        self.history.append(ev)
        self._cache[self._key(c)] = ev
        return ev

    def evaluate(self, candidates: list[dict], label: str = "search") -> list[float]:
        """Objective of each candidate (dict of dotted key -> value); new ones run together."""
        keys = [self._key(c) for c in candidates]
        todo = list(dict.fromkeys(k for k in keys if k not in self._cache))
        if todo:
            uniq = [dict(k) for k in todo]
            for c, metrics in zip(uniq, self._metrics(uniq), strict=True):
                self._record(c, metrics, label)
        return [self._cache[k].objective for k in keys]
