"""Simulation-based tuning of the heading gains and the guidance parameters.

The search starts from the model-based design of :mod:`asvsim.control.design` (Nomoto
identification of the scenario's vessel, path-following pole placement with the bandwidth
tied to the yaw-moment limit, the blended law's heading scale widened for the current's crab
angle) and minimises a robust objective, the mean over S seeds of a tracking metric, by
simulating the scenario itself (its wind, current and waves). Missions run as `asvsim run`
runs them (:func:`asvsim.sweep.run_missions`): with the EKF in the loop for a sensor-equipped
scenario (spread over a process pool), on the true state otherwise, where every candidate's S
missions, and for a population method every candidate of a generation, run as one batch
through :func:`asvsim.mission.simulate.run_batch`.

Search space: the heading gains and the parameters of the scenario's guidance law
(:data:`GUIDANCE_PARAMETERS`), each on a log scale within ``[start / SEARCH_SPAN,
start * SEARCH_SPAN]`` clipped to the schema's allowed range. Optimisers
(:data:`OPTIMISERS`): bounded Nelder-Mead from the design (default; local, cheap), or
differential evolution (global, vectorised over the population), both from scipy.optimize,
within a budget of objective evaluations.

Robustness and fairness: the default, designed and tuned settings are all evaluated on the
same seeds. Two penalties keep the optimiser from buying tracking accuracy with a mission it
should not fly: a candidate that reaches fewer waypoints within the scenario's max duration
than the scenario's own settings did on the same seed is multiplied by
1 + MISSED_WAYPOINT_PENALTY x (missed fraction of the plan), and one that spends more than
ENERGY_LIMIT_FACTOR times their energy per waypoint by 1 + ENERGY_EXCESS_PENALTY x (the
excess ratio). Without the energy limit, minimising cross-track RMSE on field_disturbed finds
gains that chatter the thrusters on the waves: 0.37 m cross-track RMSE for 4.8 times the energy
and a 50 % longer mission. A diverging run costs INVALID_OBJECTIVE.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution, minimize

from asvsim.control.design import (
    SATURATION_HEADING_ERROR_DEG,
    crab_angle_rad,
    design_guidance,
    design_path_following,
    radius_for_position_noise,
    radius_for_saturation,
)
from asvsim.control.identify import NomotoModel, identify_nomoto
from asvsim.errors import TuningError
from asvsim.io import atomic_open, write_json
from asvsim.mission.navigation_loop import navigation_params, run_navigated
from asvsim.mission.runner import uses_navigation
from asvsim.mission.scenario import Scenario
from asvsim.mission.schema import SCHEMA
from asvsim.mission.simulate import Track
from asvsim.sweep import (
    EXECUTORS,
    NAVIGATION_MODES,
    THREADS_PER_TASK,
    batch_limit,
    mission_metrics,
    run_missions,
    run_task,
)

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
INITIAL_STEP = 0.1  # Nelder-Mead initial simplex step, fraction of each log range
MISSED_WAYPOINT_PENALTY = 10.0  # objective multiplied by 1 + this x (missed fraction of the plan)
ENERGY_LIMIT_FACTOR = 1.2  # energy per waypoint allowed relative to the scenario's own settings
ENERGY_EXCESS_PENALTY = 10.0  # objective multiplied by 1 + this x (energy ratio above the limit)
INVALID_OBJECTIVE = 1e6
WEIGHTS: dict[str, float] = {"cross_track_rmse_m": 1.0, "heading_rmse_deg": 1.0, "energy_Wh": 1.0}
DEFAULT_BUDGET = 60
DEFAULT_SEEDS = 4
DE_POPSIZE = 6  # differential evolution: population = DE_POPSIZE x dimensions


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
        if objective not in OBJECTIVES:
            raise TuningError(f"--objective {objective!r}: allowed {', '.join(OBJECTIVES)}")
        if navigation not in NAVIGATION_MODES:
            raise TuningError(f"--navigation {navigation!r}: allowed {', '.join(NAVIGATION_MODES)}")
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


def design_for_scenario(
    scenario: Scenario,
    saturation_heading_error_deg: float = SATURATION_HEADING_ERROR_DEG,
    navigation: str = "scenario",
) -> tuple[dict[str, float], NomotoModel, Any]:
    """Model-based starting point: identified Nomoto model -> path-following poles -> guidance.

    The vessel's Nomoto model is identified at the mission speed; the heading PD gains and the
    cross-track gain come from the path-following pole placement
    (:func:`~asvsim.control.design.design_path_following`) with the Butterworth radius whose
    K_p saturates the scenario's yaw-moment limit at ``saturation_heading_error_deg``, lowered
    when guidance runs on the navigation estimate to the radius whose cross-track feedback
    meets three standard deviations of the estimate's position error without saturating
    (:func:`~asvsim.control.design.radius_for_position_noise`). That error is identified by
    simulation (:func:`identify_navigation_error`): one mission of the scenario, seed
    ``scenario.seed``, flown with the design for the GNSS fix noise; it holds the noise the
    filter leaves and its lag behind an unmodelled current. The blended law's heading scale
    is widened for the crab angle of the scenario's strongest current (mean speed times
    1 + its variation).

    Parameters
    ----------
    scenario : Scenario
    saturation_heading_error_deg : float
        Heading error at which K_p alone reaches the yaw-moment limit, deg.
    navigation : {"scenario", "perfect"}
        The loop the design is for (as in :func:`tune`): ``perfect`` ignores the position noise.

    Returns
    -------
    (overrides, nomoto, gains)
        Scenario overrides, the identified model and the :class:`PathGains`.
    """
    if navigation not in NAVIGATION_MODES:
        raise TuningError(f"navigation {navigation!r}: allowed {', '.join(NAVIGATION_MODES)}")
    vessel = scenario.vessel_params()
    U = scenario.speed_mps
    nomoto = identify_nomoto(vessel, speed_mps=U)
    max_moment = scenario.cfg["control"]["max_yaw_moment_Nm"]
    saturation_radius = radius_for_saturation(nomoto, max_moment, saturation_heading_error_deg)
    radius = saturation_radius
    env = scenario.cfg["environment"]
    crab = crab_angle_rad(env["current_speed_mps"] * (1.0 + env["current_variation"]), U)

    def design(radius_radps: float) -> tuple[dict[str, float], Any]:
        gains = design_path_following(nomoto, U, radius_radps)
        overrides = {
            "control.heading_kp": gains.kp,
            "control.heading_kd": gains.kd,
            **design_guidance(scenario.cfg["guidance"]["law"], gains, crab, scenario.cfg["guidance"]),
        }
        return overrides, gains

    if navigation == "scenario" and uses_navigation(scenario):
        # first pass: the GNSS fix noise (the estimate is no worse than the fixes it filters)
        _, _, gnss = navigation_params(scenario, scenario.seed)
        sigma = float(np.sqrt(np.mean(np.square(gnss.noise_m))))
        radius = min(saturation_radius, radius_for_position_noise(nomoto, U, max_moment, sigma))
        # second pass: the estimate's error identified on the mission flown with that design
        sigma = identify_navigation_error(scenario.with_overrides(design(radius)[0]))
        radius = min(saturation_radius, radius_for_position_noise(nomoto, U, max_moment, sigma))
    overrides, gains = design(radius)
    return overrides, nomoto, gains


def identify_navigation_error(scenario: Scenario, seed: int | None = None) -> float:
    """Per-axis RMS error (m) of the EKF's horizontal position estimate on one simulated mission.

    The mission is flown as ``asvsim run`` flies it (guidance and control on the estimate, in
    the scenario's current, wind and waves), so the figure holds everything the cross-track
    feedback will read that is not the vessel's own motion: the fixes' noise the filter leaves,
    and its lag behind what its model does not know (an unmodelled current biases the estimate
    down-current). It is to navigation what the zig-zag is to the Nomoto model: the design
    identifies it by simulation because no closed form knows the scenario's disturbances.

    Parameters
    ----------
    scenario : Scenario
        A sensor-equipped scenario (with the gains to fly).
    seed : int, optional
        Mission seed (default: the scenario's).

    Returns
    -------
    float
        ``sqrt(mean(|p_hat - p|^2) / 2)`` over the GNSS epochs, m.

    Raises
    ------
    TuningError
        If the run yields no finite estimate.
    """
    _, record = run_navigated(scenario, scenario.seed if seed is None else seed)
    d = record.estimate[:, :2] - record.truth[:, :2]
    if d.size == 0 or not np.all(np.isfinite(d)):
        raise TuningError(f"{scenario.where}: the navigation run gave no finite position estimate")
    return float(np.sqrt(np.mean(np.square(d))))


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
    if objective not in OBJECTIVES:
        raise TuningError(f"--objective {objective!r}: allowed {', '.join(OBJECTIVES)}")
    if navigation not in NAVIGATION_MODES:
        raise TuningError(f"--navigation {navigation!r}: allowed {', '.join(NAVIGATION_MODES)}")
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


def write_tuning(result: TuningResult, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write tuned.toml, tuning.csv, summary.json and the figures into ``out_dir``.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    with atomic_open(out / "tuned.toml", "w") as f:
        f.write(
            f"# tuned by asvsim tune: objective {result.objective} = {result.tuned_objective:.6g} "
            f"(default {result.default_objective:.6g}), mean over seeds {result.seeds}\n"
        )
        f.write(result.tuned_scenario().to_toml())
    keys = [p.key for p in result.space]
    metric_cols = sorted({k for e in result.history for k in e.metrics})
    with atomic_open(out / "tuning.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["evaluation", "label", *keys, "objective", *metric_cols])
        for e in result.history:
            w.writerow(
                [
                    e.index,
                    e.label,
                    *(repr(float(e.params[k])) for k in keys),
                    repr(float(e.objective)),
                    *(repr(float(e.metrics.get(c, float("nan")))) for c in metric_cols),
                ]
            )
    write_json(out / "summary.json", result.summary())
    paths = [out / "tuned.toml", out / "tuning.csv", out / "summary.json"]
    if figures:
        paths += tuning_figures(result, out / "figures")
    return paths


def tuning_figures(result: TuningResult, fig_dir: Path) -> list[Path]:
    """objective_vs_parameters.png, tracks_before_after.png and heading_design.png."""
    from asvsim import plots
    from asvsim.control.analysis import analyse
    from asvsim.control.figures import analysis_figure

    plt = plots.plt
    space, hist = result.space, result.history
    n = len(space)
    fig, axes = plt.subplots(1, n, figsize=(3.3 * n, 3.2), squeeze=False)
    obj = np.array([e.objective for e in hist])
    finite = obj < INVALID_OBJECTIVE
    for ax, p in zip(axes[0], space, strict=True):
        x = np.array([e.params[p.key] for e in hist])
        ax.scatter(x[finite], obj[finite], c=np.arange(len(hist))[finite], cmap="viridis", s=12)
        marks = (
            ("default", result.default_params, "s"),
            ("designed", result.designed_params, "^"),
            ("tuned", result.tuned_params, "*"),
        )
        for lbl, params, marker in marks:
            val = {
                "default": result.default_objective,
                "designed": result.designed_objective,
                "tuned": result.tuned_objective,
            }[lbl]
            ax.scatter([params[p.key]], [val], marker=marker, s=70, edgecolor="k", label=lbl, zorder=3)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(plots.matplotlib.ticker.NullFormatter())
        ax.set_xlabel(p.key, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel(f"{result.objective} (mean of {len(result.seeds)} seeds)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("every evaluation (colour: order)", fontsize=9)
    paths = [plots.save(fig, fig_dir / "objective_vs_parameters.png")]
    sc = result.scenario
    settings = [result.default_params, result.designed_params, result.tuned_params]
    runs = [
        (tr, [mission_metrics(t) for t in tr])
        for tr in simulate_candidates(sc, result.seeds[:1], settings, result.evaluator.navigation)
    ]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1, 1.3]})
    wp = runs[0][0][0].waypoints
    a1.plot(wp[:, 1], wp[:, 0], "o--", color="0.55", ms=3, lw=1, label="plan")
    for (tracks, metrics), lbl in zip(runs, ("default", "designed", "tuned"), strict=True):
        c = tracks[0].columns
        m = metrics[0].get("cross_track_rmse_m", float("nan"))
        a1.plot(c["east"], c["north"], lw=1, label=f"{lbl} (cross-track RMSE {m:.2f} m)")
        a2.plot(c["t"], c["cross_track"], lw=0.8, label=lbl)
    a1.set_aspect("equal", adjustable="datalim")
    a1.set_xlabel("east [m]")
    a1.set_ylabel("north [m]")
    a1.legend(fontsize=7)
    a2.set_xlabel("time [s]")
    a2.set_ylabel("cross-track error [m]")
    a2.legend(fontsize=7)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.suptitle(f"{sc.name}, seed {result.seeds[0]}: before and after tuning", fontsize=9)
    paths.append(plots.save(fig, fig_dir / "tracks_before_after.png"))
    an = analyse(
        result.nomoto,
        result.gains.heading_gains(),
        sc.vessel_params(),
        control_cfg=sc.cfg["control"],
        control_period_s=sc.cfg["scenario"]["dt_s"],
    )
    analysis_figure(an, fig_dir / "heading_design.png")
    paths.append(fig_dir / "heading_design.png")
    return paths
