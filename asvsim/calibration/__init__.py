"""Magnetometer calibration: one module per method behind one fit/transform interface.

``METHODS`` maps the CLI names to the calibrator classes (scikit-learn style estimators)::

    cal = METHODS["affine"]().fit(log, reference_ned)   # or calibrate(log, "affine", ...)
    out = cal.transform(log)           # CalibratedLog: every log column plus the calibrated ones
    metrics = evaluate(out, truth, truth_params)

See docs/calibration.md for the methods, their equations, their minimum motion and the
diagnostics.
"""

from asvsim.calibration.affine import AffineCalibrator, solve_affine
from asvsim.calibration.base import Calibrator
from asvsim.calibration.diagnostics import heading_coverage_deg
from asvsim.calibration.ellipsoid import EllipsoidCalibrator
from asvsim.calibration.evaluate import evaluate
from asvsim.calibration.geometry import fit_ellipse, fit_ellipsoid, fit_plane, kabsch
from asvsim.calibration.joint import JointCalibrator
from asvsim.calibration.threed import Seed3DCalibrator
from asvsim.calibration.twod import Horizontal2DCalibrator
from asvsim.calibration.workflow import calibrate, model_reference
from asvsim.data import CALIBRATED_COLUMNS, CalibratedLog
from asvsim.errors import CalibrationWarning

METHODS: dict[str, type[Calibrator]] = {
    "2d": Horizontal2DCalibrator,
    "3d": Seed3DCalibrator,
    "affine": AffineCalibrator,
    "ellipsoid": EllipsoidCalibrator,
    "joint": JointCalibrator,
}

__all__ = [
    "CALIBRATED_COLUMNS",
    "METHODS",
    "AffineCalibrator",
    "CalibratedLog",
    "CalibrationWarning",
    "Calibrator",
    "EllipsoidCalibrator",
    "Horizontal2DCalibrator",
    "JointCalibrator",
    "Seed3DCalibrator",
    "evaluate",
    "fit_ellipse",
    "fit_ellipsoid",
    "fit_plane",
    "heading_coverage_deg",
    "calibrate",
    "kabsch",
    "model_reference",
    "solve_affine",
]
