"""Attitude-free ellipsoid fit (METHODS.md, method 4): a baseline.

The raw readings of a distorted sensor lie on an ellipsoid ``(m - b)^T M (m - b) = 1``.
The fit (general quadric, centred and scaled coordinates, see
:func:`~asvsim.calibration.geometry.fit_ellipsoid`) gives the centre ``b`` and the metric
``M``; the calibration is ``W = F_ref M^(1/2)`` (symmetric root), ``k = -W b``. It uses no
attitude, so it cannot see a rotation of the sensor axes (misalignment): only ``W^T W`` is
observable. It needs real three-dimensional motion.
"""

from __future__ import annotations

import numpy as np

from asvsim.calibration.base import Calibrator, FitData
from asvsim.calibration.geometry import fit_ellipsoid


class EllipsoidCalibrator(Calibrator):
    """Attitude-free ellipsoid baseline.

    Notes
    -----
    Minimum: 50 samples, 120 deg of heading coverage and 1 deg of tilt excitation (RMS of
    the roll and pitch standard deviations); below that the quadric is not determined.
    Warnings below 270 deg of coverage and on weak directions.
    """

    name = "ellipsoid"
    min_samples = 50
    min_heading_coverage_deg = 120.0
    warn_heading_coverage_deg = 270.0
    min_tilt_std_deg = 1.0

    def __init__(self) -> None:
        pass

    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> None:
        ell = fit_ellipsoid(data.m)
        F_ref = float(np.linalg.norm(data.reference))
        self.W_ = F_ref * ell.sphere_map()
        self.k_ = -self.W_ @ ell.centre
        self.current_coeffs_ = np.zeros((3, 0))
        self.ellipsoid_ = ell
        diag["condition_number"] = ell.condition_number

    def method_parameters(self) -> dict:
        """Centre and radii of the fitted ellipsoid (nT)."""
        return {
            "centre_nT": self.ellipsoid_.centre.tolist(),
            "radii_nT": self.ellipsoid_.radii.tolist(),
        }
