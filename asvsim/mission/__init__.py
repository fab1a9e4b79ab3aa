"""Missions: scenario schema and loader, closed-loop runner, survey-log formats."""
