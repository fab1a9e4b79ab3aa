"""3-DOF catamaran: parameters and presets, Fossen model, thrusters, disturbances, attitude."""

from asvsim.vessel.params import PRESETS, VesselParams, derive_coefficients, get_preset

__all__ = ["PRESETS", "VesselParams", "derive_coefficients", "get_preset"]
