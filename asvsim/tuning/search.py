"""The tuning search: the searched parameters, :func:`tune` and its :class:`TuningResult`.

:func:`tune` designs the start (:func:`~asvsim.tuning.scenario_design.design_for_scenario`),
bounds the search around it (:func:`search_space`), evaluates the default and designed
settings and runs an optimiser of :data:`~asvsim.tuning.optimisers.OPTIMISERS` on an
:class:`~asvsim.tuning.objective.Evaluator` within the budget.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from asvsim.control.identify import NomotoModel
from asvsim.errors import TuningError
from asvsim.mission.runner import uses_navigation
from asvsim.mission.scenario import Scenario
from asvsim.mission.schema import SCHEMA
from asvsim.sweep.executors import EXECUTORS
from asvsim.sweep.missions import check_navigation_mode
from asvsim.tuning.objective import Evaluation, Evaluator, check_objective
from asvsim.tuning.optimisers import OPTIMISERS
from asvsim.tuning.scenario_design import design_for_scenario

CONTROL_PARAMETERS = ("control.heading_kp", "control.heading_kd")
GUIDANCE_PARAMETERS: dict[str, tuple[str, ...]] = {
    "blended": (
        "guidance.cross_track_gain_per_m",
        "guidance.blend_heading_scale_deg",
        "guidance.blend_distance_scale_m",
    ),
    "lookahead": ("guidance.lookahead_m",),
    "ilos": ("guidance.lookahead_m", "guidance.ilos_gain"),
    "los": (),
}
SEARCH_SPAN = 10.0  # each parameter searched within [start / SPAN, start * SPAN] (log scale)
DEFAULT_BUDGET = 60
DEFAULT_SEEDS = 4


@dataclass(frozen=True)
class Parameter:
    """One searched scenario key, on a log scale between ``lo`` and ``hi``."""

    key: str
    lo: float
    hi: float

    def to_unit(self, value: float) -> float:
        """Position of ``value`` in [0, 1] of the log range."""
        return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))

    def from_unit(self, z: float) -> float:
        """Value at position ``z`` (clipped to [0, 1]) of the log range."""
        z = min(max(float(z), 0.0), 1.0)
        if z in (0.0, 1.0):
            return self.hi if z else self.lo
        value = math.exp(math.log(self.lo) + z * (math.log(self.hi) - math.log(self.lo)))
        return float(min(max(value, self.lo), self.hi))  # rounding never leaves the schema range


def search_space(scenario: Scenario, start: dict[str, float], span: float = SEARCH_SPAN) -> list[Parameter]:
    """The searched parameters of ``scenario``'s guidance law, bounded around ``start``.

    Parameters
    ----------
    scenario : Scenario
    start : dict
        Starting value of every key (the design); a key missing there starts from the
        scenario's value.
    span : float
        Search factor either side of the start.

    Returns
    -------
    list of Parameter
    """
    keys = CONTROL_PARAMETERS + GUIDANCE_PARAMETERS[scenario.cfg["guidance"]["law"]]
    out = []
    for key in keys:
        table, name = key.split(".")
        k = SCHEMA[table][name]
        x0 = float(start.get(key, scenario.cfg[table][name]))
        if not x0 > 0:
            x0 = float(k.default) if k.default else 1.0
        lo, hi = x0 / span, x0 * span
        if k.lo is not None:
            lo = max(lo, k.lo if k.lo > 0 else lo)
        if k.hi is not None:
            hi = min(hi, k.hi)
        out.append(Parameter(key, lo, hi))
    return out


@dataclass
class TuningResult:
    """Outcome of :func:`tune` (objectives are means over the seeds)."""

    scenario: Scenario
    objective: str
    seeds: list
    default_params: dict
    designed_params: dict
    tuned_params: dict
    default_objective: float
    designed_objective: float
    tuned_objective: float
    history: list
    space: list
    nomoto: NomotoModel
    gains: Any
    method: str
    evaluator: Evaluator = field(repr=False)

    def tuned_scenario(self) -> Scenario:
        """The scenario with the tuned values (plan path made absolute so it loads anywhere)."""
        return self.scenario.with_overrides({**_absolute_plan(self.scenario), **self.tuned_params})

    def summary(self) -> dict:
        """summary.json content."""
        return {
            "scenario": self.scenario.where,
            "objective": self.objective,
            "navigation": "ekf"
            if self.evaluator.navigation == "scenario" and uses_navigation(self.scenario)
            else "perfect",
            "method": self.method,
            "seeds": self.seeds,
            "evaluations": len(self.history),
            "default_objective": self.default_objective,
            "designed_objective": self.designed_objective,
            "tuned_objective": self.tuned_objective,
            "tuned_over_default": self.tuned_objective / self.default_objective,
            "designed_over_tuned": self.designed_objective / self.tuned_objective,
            "default_params": self.default_params,
            "designed_params": self.designed_params,
            "tuned_params": self.tuned_params,
            "search_space": {p.key: [p.lo, p.hi] for p in self.space},
            "nomoto": self.nomoto.as_dict(),
            "design": {
                "method": "path-following pole placement (python-control), Butterworth pattern",
                "radius_radps": self.gains.radius_radps,
                "poles": [[p.real, p.imag] for p in self.gains.poles],
            },
            "metrics": {lbl: _metrics_of(self.history, lbl) for lbl in ("default", "designed", "tuned")},
        }


def _metrics_of(history: list[Evaluation], label: str) -> dict:
    for ev in history:
        if ev.label == label:
            return ev.metrics
    return {}


def _absolute_plan(scenario: Scenario) -> dict:
    m = scenario.cfg["mission"]
    if m["pattern"] == "file" and m["plan"] and not Path(m["plan"]).is_absolute():
        return {"mission.plan": str((scenario.base_dir / m["plan"]).resolve())}
    return {}


def tune(
    scenario: Scenario,
    objective: str = "cross_track_rmse_m",
    budget: int = DEFAULT_BUDGET,
    n_seeds: int = DEFAULT_SEEDS,
    method: str = "nelder-mead",
    rng: np.random.Generator | None = None,
    progress: Callable[[int], None] | None = None,
    navigation: str = "scenario",
    workers: int | None = None,
) -> TuningResult:
    """Tune the heading gains and guidance parameters of ``scenario`` by simulation.

    Parameters
    ----------
    scenario : Scenario
    objective : str
        A key of :data:`OBJECTIVES`.
    budget : int
        Objective evaluations for the optimiser (each one is ``n_seeds`` missions), besides
        the default and designed settings.
    n_seeds : int
        Seeds of the robust objective: scenario seed + 0 .. n_seeds - 1.
    method : str
        A key of :data:`OPTIMISERS`.
    rng : numpy.random.Generator, optional
        For the stochastic optimiser (differential evolution).
    progress : callable(evaluations_done), optional
        Called after every batch of evaluations (the CLI passes a tqdm update).
    navigation : str
        ``scenario`` (default): every mission runs as `asvsim run` runs it, so a
        sensor-equipped scenario is tuned with the EKF in the loop (what the real controller
        sees; one mission at a time, spread over ``workers`` processes); ``perfect``: guidance
        on the true state, all missions of an evaluation in one batch (much faster, but gains
        tuned this way can be too aggressive for the estimate's noise).
    workers : int, optional
        Processes for missions with the EKF in the loop (default: the CPU count).

    Returns
    -------
    TuningResult
    """
    if method not in OPTIMISERS:
        raise TuningError(f"--method {method!r}: allowed {', '.join(OPTIMISERS)}")
    if budget < 1 or n_seeds < 1:
        raise TuningError(f"--budget {budget} and --seeds {n_seeds} must be at least 1")
    check_objective(objective)
    check_navigation_mode(navigation, TuningError)
    rng = np.random.default_rng(0) if rng is None else rng
    seeds = [scenario.seed + j for j in range(n_seeds)]
    designed, nomoto, gains = design_for_scenario(scenario, navigation=navigation)
    space = search_space(scenario, designed)
    default = {p.key: float(_cfg_value(scenario, p.key)) for p in space}
    designed = {p.key: min(max(float(designed.get(p.key, default[p.key])), p.lo), p.hi) for p in space}
    with contextlib.ExitStack() as stack:
        submit = None
        if navigation == "scenario" and uses_navigation(scenario):
            submit, _ = stack.enter_context(EXECUTORS["local"](max(1, workers or os.cpu_count() or 1), None))
        ev = Evaluator(scenario, seeds, objective, default, navigation, submit)
        return _search(
            ev,
            scenario,
            objective,
            seeds,
            default,
            designed,
            space,
            nomoto,
            gains,
            method,
            budget,
            rng,
            progress,
        )


def _search(
    ev, scenario, objective, seeds, default, designed, space, nomoto, gains, method, budget, rng, progress
) -> TuningResult:
    """The optimiser loop of :func:`tune` on a ready :class:`Evaluator`."""
    f_default = ev.history[0].objective
    (f_design,) = ev.evaluate([designed], "designed")
    if ev.history[-1].label != "designed":  # the design is the default
        ev.history.append(Evaluation(len(ev.history), "designed", designed, f_design, ev.history[0].metrics))

    def f_batch(z: np.ndarray) -> np.ndarray:
        """Objectives of the candidates in the columns of ``z`` (unit log coordinates)."""
        z = np.asarray(z, float).reshape(len(space), -1)
        cands = [{p.key: p.from_unit(zi) for p, zi in zip(space, col, strict=True)} for col in z.T]
        out = np.asarray(ev.evaluate(cands))
        if progress is not None:
            progress(len(ev.history))
        return out

    x0 = np.array([p.to_unit(designed[p.key]) for p in space])
    OPTIMISERS[method](f_batch, x0, budget, rng)
    best = min((e for e in ev.history), key=lambda e: e.objective)
    tuned = dict(best.params)
    ev.history.append(Evaluation(len(ev.history), "tuned", tuned, best.objective, best.metrics))
    return TuningResult(
        scenario,
        objective,
        seeds,
        default,
        designed,
        tuned,
        f_default,
        f_design,
        best.objective,
        ev.history,
        space,
        nomoto,
        gains,
        method,
        ev,
    )


def _cfg_value(scenario: Scenario, key: str) -> Any:
    table, name = key.split(".")
    return scenario.cfg[table][name]
