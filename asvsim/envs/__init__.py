"""Gymnasium environments for survey path planning and waypoint control, natively batched.

Importing this package registers, with gymnasium, each with an ``entry_point`` (the single
env) and a ``vector_entry_point`` (the native vector env, one numba call per step):

- ``asvsim/SurveyPlanning-v0`` (:class:`SurveyPlanningEnv`, :class:`SurveyPlanningVectorEnv`)
- ``asvsim/WaypointTracking-v0`` (:class:`WaypointTrackingEnv`, :class:`WaypointTrackingVectorEnv`)

>>> import gymnasium as gym, asvsim.envs
>>> env = gym.make("asvsim/SurveyPlanning-v0")
>>> envs = gym.make_vec("asvsim/SurveyPlanning-v0", num_envs=64, vectorization_mode="vector_entry_point")

See docs/envs.md.
"""

from __future__ import annotations

import gymnasium as gym

from asvsim.envs.survey_planning import (
    ACTION_MODES,
    SurveyConfig,
    SurveyPlanningEnv,
    SurveyPlanningVectorEnv,
)
from asvsim.envs.waypoint_tracking import TrackingConfig, WaypointTrackingEnv, WaypointTrackingVectorEnv

SURVEY_ID = "asvsim/SurveyPlanning-v0"
TRACKING_ID = "asvsim/WaypointTracking-v0"

#: env id -> (entry point, vector entry point)
ENTRY_POINTS: dict[str, tuple[str, str]] = {
    SURVEY_ID: (
        "asvsim.envs.survey_planning:SurveyPlanningEnv",
        "asvsim.envs.survey_planning:SurveyPlanningVectorEnv",
    ),
    TRACKING_ID: (
        "asvsim.envs.waypoint_tracking:WaypointTrackingEnv",
        "asvsim.envs.waypoint_tracking:WaypointTrackingVectorEnv",
    ),
}


def register_envs() -> None:
    """Register both environments with gymnasium (idempotent)."""
    for env_id, (entry, vector_entry) in ENTRY_POINTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry, vector_entry_point=vector_entry)


register_envs()

__all__ = [
    "ACTION_MODES",
    "ENTRY_POINTS",
    "SURVEY_ID",
    "TRACKING_ID",
    "SurveyConfig",
    "SurveyPlanningEnv",
    "SurveyPlanningVectorEnv",
    "TrackingConfig",
    "WaypointTrackingEnv",
    "WaypointTrackingVectorEnv",
    "register_envs",
]
