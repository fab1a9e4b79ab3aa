"""Guidance: waypoint manager, LOS / cross-track laws and their blending, survey patterns."""

from asvsim.guidance.laws import GUIDANCE_LAWS

__all__ = ["GUIDANCE_LAWS"]
