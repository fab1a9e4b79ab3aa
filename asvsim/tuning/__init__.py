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

Modules: :mod:`~asvsim.tuning.scenario_design` (the model-based start for a scenario and the
navigation error it is designed for), :mod:`~asvsim.tuning.objective` (running candidate
missions and scoring them: :class:`Evaluator`), :mod:`~asvsim.tuning.optimisers`
(:data:`OPTIMISERS`), :mod:`~asvsim.tuning.search` (the search space and :func:`tune`) and
:mod:`~asvsim.tuning.output` / :mod:`~asvsim.tuning.figures` (tuned.toml, tuning.csv,
summary.json and the figures). Their public names are re-exported here.
"""

from asvsim.errors import TuningError
from asvsim.tuning.figures import tuning_figures
from asvsim.tuning.objective import (
    ENERGY_EXCESS_PENALTY,
    ENERGY_LIMIT_FACTOR,
    INVALID_OBJECTIVE,
    MISSED_WAYPOINT_PENALTY,
    NUMERIC_SKIP,
    OBJECTIVES,
    WEIGHTS,
    Evaluation,
    Evaluator,
    check_objective,
    evaluate_missions,
    simulate_candidates,
)
from asvsim.tuning.optimisers import DE_POPSIZE, INITIAL_STEP, OPTIMISERS
from asvsim.tuning.output import write_tuning
from asvsim.tuning.scenario_design import design_for_scenario, identify_navigation_error
from asvsim.tuning.search import (
    CONTROL_PARAMETERS,
    DEFAULT_BUDGET,
    DEFAULT_SEEDS,
    GUIDANCE_PARAMETERS,
    SEARCH_SPAN,
    Parameter,
    TuningResult,
    search_space,
    tune,
)

__all__ = [
    "CONTROL_PARAMETERS",
    "DEFAULT_BUDGET",
    "DEFAULT_SEEDS",
    "DE_POPSIZE",
    "ENERGY_EXCESS_PENALTY",
    "ENERGY_LIMIT_FACTOR",
    "GUIDANCE_PARAMETERS",
    "INITIAL_STEP",
    "INVALID_OBJECTIVE",
    "MISSED_WAYPOINT_PENALTY",
    "NUMERIC_SKIP",
    "OBJECTIVES",
    "OPTIMISERS",
    "SEARCH_SPAN",
    "WEIGHTS",
    "Evaluation",
    "Evaluator",
    "Parameter",
    "TuningError",
    "TuningResult",
    "check_objective",
    "design_for_scenario",
    "evaluate_missions",
    "identify_navigation_error",
    "search_space",
    "simulate_candidates",
    "tune",
    "tuning_figures",
    "write_tuning",
]
