"""The tuner's start: the model-based design for a scenario, and the navigation error it meets.

:func:`design_for_scenario` chains :mod:`asvsim.control` (Nomoto identification at the
mission speed, path-following pole placement, guidance parameters) with what only a
simulation of the scenario knows: its current (the crab angle) and, with the EKF in the loop,
the error of the position estimate guidance reads (:func:`identify_navigation_error`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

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
from asvsim.mission.navigation_loop import navigation_params, run_navigated
from asvsim.mission.runner import uses_navigation
from asvsim.mission.scenario import Scenario
from asvsim.sweep.missions import check_navigation_mode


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
    check_navigation_mode(navigation, TuningError, "navigation")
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
