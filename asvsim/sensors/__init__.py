"""Sensor models: magnetometer distortion model, attitude sensor (FOG/AHRS), GNSS.

Each sensor has a frozen parameter dataclass (``from_config(cfg, rng)`` for scenario tables,
``to_dict()`` for truth.json) and an array-level ``measure_*`` function that takes a
:class:`numpy.random.Generator`. See docs/sensors.md.
"""

from asvsim.sensors.attitude import AttitudeSensorParams, measure_attitude
from asvsim.sensors.gnss import GNSSParams, antenna_position, dropout_mask, measure_gnss
from asvsim.sensors.magnetometer import (
    MagnetometerParams,
    calibration_truth,
    measure_magnetometer,
    noise_std_nT,
)

__all__ = [
    "AttitudeSensorParams",
    "GNSSParams",
    "MagnetometerParams",
    "antenna_position",
    "calibration_truth",
    "dropout_mask",
    "measure_attitude",
    "measure_gnss",
    "measure_magnetometer",
    "noise_std_nT",
]
