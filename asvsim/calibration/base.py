"""The shared calibration interface: :class:`Calibrator` (a scikit-learn style estimator).

Every method ends in one affine map of the raw reading (docs/calibration.md),

    m_cal = W (m_raw - c i) + k,

with ``W`` (3x3, dimensionless), ``k`` (3,, nT) and ``c`` the field per ampere of each
logged thruster current (3xK, nT/A; K = 0 for methods without current terms). The calibrated
body vector is rotated to NED with the logged attitude, ``B_ned = R_nb m_cal``, and
``transform`` returns a :class:`~asvsim.data.CalibratedLog` (the log with the calibrated columns
added). Calibrators follow the estimator protocol of :mod:`asvsim.estimator`: constructor
arguments stored as given, validated at the start of ``fit``, learned attributes ending in
``_``, :class:`~asvsim.errors.NotFittedError` before ``fit``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.calibration.diagnostics import (
    CONDITION_WARN,
    DEFAULT_RIDGE_FACTOR,
    DEFAULT_WEAK_SPREAD_FACTOR,
    Observability,
    motion_summary,
    observability,
    residual_summary,
    warn,
)
from asvsim.data import CalibratedLog, SurveyLog
from asvsim.data.surveylog import CURRENT_COLUMNS
from asvsim.errors import CalibrationError, LogFormatError
from asvsim.estimator import Estimator
from asvsim.frames import body_to_ned, field_elements, ned_to_body

#: Noise floor relative to the reference intensity, so exact synthetic data keep a
#: positive (negligible) ridge.
SIGMA_FLOOR_REL = 1e-9


def as_reference(reference_ned: ArrayLike) -> NDArray:
    """Validate a reference field: three finite NED components in nT, not all zero."""
    ref = np.asarray(reference_ned, float).reshape(-1)
    if ref.shape != (3,) or not np.all(np.isfinite(ref)) or not np.any(ref):
        raise CalibrationError(
            f"reference_ned must be three finite NED components in nT, not all zero; got {reference_ned!r}"
        )
    return ref


def log_currents(log: SurveyLog) -> NDArray | None:
    """Thruster currents (n, 2) in A when both current columns are logged, else None.

    Raises
    ------
    LogFormatError
        A current column is present but holds a NaN (named with its row).
    """
    if not all(c in log.columns for c in CURRENT_COLUMNS):
        return None
    for c in CURRENT_COLUMNS:
        bad = ~np.isfinite(log.columns[c])
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise LogFormatError(f"{log.source}: column {c}, row {j + 2}: NaN value")
    return np.column_stack([log.columns[c] for c in CURRENT_COLUMNS])


@dataclass(frozen=True)
class FitData:
    """What a method sees: raw readings, attitude, reference, virtual observations.

    Attributes
    ----------
    m : ndarray (n, 3)
        Raw magnetometer readings, body axes, nT.
    R : ndarray (n, 3, 3)
        Body-to-NED rotations from the logged attitude.
    reference : ndarray (3,)
        Reference field, NED, nT.
    r : ndarray (n, 3)
        Virtual observations ``R_i^T B_ref`` (body frame, nT).
    currents : ndarray (n, K) or None
        Thruster currents in A, when the method uses them.
    log : SurveyLog
        The log itself (positions, time, extra columns).
    """

    m: NDArray
    R: NDArray
    reference: NDArray
    r: NDArray
    currents: NDArray | None
    log: SurveyLog


class Calibrator(Estimator, ABC):
    """Base class of every calibration method (scikit-learn style).

    Subclasses set the class attributes below and implement ``_fit(data, diag, warns)``,
    which sets
    ``W_``, ``k_``, ``current_coeffs_`` (and method-specific learned attributes) and may add
    entries to the diagnostics dict ``diag``.

    Class attributes
    ----------------
    name : str
        CLI name of the method.
    min_samples : int
        Fewer samples raise :class:`CalibrationError`.
    min_heading_coverage_deg : float
        Less heading coverage (histogram, :func:`heading_coverage_deg`) raises.
    warn_heading_coverage_deg : float
        Less coverage than this emits a :class:`CalibrationWarning`.
    min_tilt_std_deg : float
        Less tilt excitation (RMS of roll and pitch std) raises.
    uses_currents : bool
        Whether the method can model thruster currents.
    """

    name: ClassVar[str] = ""
    min_samples: ClassVar[int] = 50
    min_heading_coverage_deg: ClassVar[float] = 120.0
    warn_heading_coverage_deg: ClassVar[float] = 270.0
    min_tilt_std_deg: ClassVar[float] = 0.0
    uses_currents: ClassVar[bool] = False

    # -- fitting ---------------------------------------------------------------------------
    def _wants_currents(self) -> bool:
        return self.uses_currents and getattr(self, "use_currents", None) is not False

    def _prepare(self, log: SurveyLog, reference_ned: ArrayLike) -> FitData:
        if not isinstance(log, SurveyLog):
            raise LogFormatError(f"expected a SurveyLog, got {type(log).__name__}")
        ref = as_reference(reference_ned)
        currents = log_currents(log) if self._wants_currents() else None
        if getattr(self, "use_currents", None) is True and currents is None:
            raise LogFormatError(
                f"{log.source}: use_currents=True but the log lacks {' and '.join(CURRENT_COLUMNS)}"
            )
        R = log.R_nb
        r = ned_to_body(R, ref)
        return FitData(log.mag_body_nT, R, ref, r, currents, log)

    def _check_motion(self, log: SurveyLog, motion: dict) -> None:
        n = motion["n_samples"]
        if n < self.min_samples:
            raise CalibrationError(
                f"{log.source}: {n} samples; method {self.name!r} needs at least {self.min_samples}"
            )
        cov = motion["heading_coverage_deg"]
        if cov < self.min_heading_coverage_deg:
            raise CalibrationError(
                f"{log.source}: heading coverage {cov:.0f} deg; method {self.name!r} needs at "
                f"least {self.min_heading_coverage_deg:.0f} deg of the heading circle "
                "(a single heading or a straight line cannot be calibrated)"
            )
        tilt = motion["tilt_std_deg"]
        if tilt < self.min_tilt_std_deg:
            raise CalibrationError(
                f"{log.source}: tilt excitation {tilt:.2f} deg (RMS of roll and pitch std); "
                f"method {self.name!r} needs at least {self.min_tilt_std_deg:.2f} deg"
            )

    def fit(self, log: SurveyLog, reference_ned: ArrayLike) -> Calibrator:
        """Fit the calibration to a survey log.

        Parameters
        ----------
        log : SurveyLog
            Raw readings, attitude and positions (simulated or real).
        reference_ned : array_like (3,)
            Reference field at the site (NED, nT), e.g. from WMM/IGRF.

        Returns
        -------
        self

        Raises
        ------
        CalibrationError
            Too few samples, heading coverage or tilt excitation below the method's
            documented minimum, or a fit the data cannot support.
        LogFormatError
            Bad input log (NaNs, missing columns).
        """
        self._validate_params()
        data = self._prepare(log, reference_ned)
        motion = motion_summary(log.euler_rad)
        self._check_motion(log, motion)
        warns: list[str] = []
        diag: dict[str, Any] = dict(motion)
        if motion["heading_coverage_deg"] < self.warn_heading_coverage_deg:
            warn(
                f"heading coverage {motion['heading_coverage_deg']:.0f} deg is below "
                f"{self.warn_heading_coverage_deg:.0f} deg: method {self.name!r} degrades",
                warns,
            )
        obs = self._fit(data, diag, warns)
        self._finish(data, diag, warns, obs)
        return self

    @abstractmethod
    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> Observability | None:
        """Set ``W_``, ``k_``, ``current_coeffs_``; return the observability analysis when
        the method computed one (else the common one is computed)."""

    def _reference_body(self, data: FitData) -> NDArray:
        """The virtual observations the residuals are measured against (per method)."""
        return data.r

    def _finish(self, data: FitData, diag: dict, warns: list[str], obs: Observability | None) -> None:
        """Common diagnostics: observability of the data, residuals, warnings."""
        names = ["mag_x", "mag_y", "mag_z"]
        if data.currents is not None:
            names += list(CURRENT_COLUMNS)
        r_ref = self._reference_body(data)
        if obs is None:
            X = data.m - data.m.mean(axis=0)
            if data.currents is not None:
                X = np.hstack([X, data.currents - data.currents.mean(axis=0)])
            obs, _ = observability(
                X,
                r_ref - r_ref.mean(axis=0),
                DEFAULT_WEAK_SPREAD_FACTOR,
                DEFAULT_RIDGE_FACTOR,
                SIGMA_FLOOR_REL * float(np.linalg.norm(data.reference)),
            )
        weak = obs.weak_directions(names)
        diag["observability_condition_number"] = obs.condition_number
        diag.setdefault("condition_number", obs.condition_number)
        diag["noise_sigma_nT"] = obs.sigma
        diag["weak_directions"] = weak
        if weak:
            warn(
                f"{len(weak)} weakly observed direction(s) in the readings: scale and offset "
                "along them cannot be told apart (add roll/pitch or heading excitation)",
                warns,
            )
        if diag["condition_number"] > CONDITION_WARN:
            warn(
                f"condition number {diag['condition_number']:.3g} exceeds {CONDITION_WARN:.0g}",
                warns,
            )
        m_cal = self._apply(data.m, data.currents if self.current_coeffs_.shape[1] else None)
        diag.update(residual_summary(m_cal, r_ref))
        diag["warnings"] = warns
        self.reference_ned_ = data.reference
        self.current_columns_ = list(CURRENT_COLUMNS) if self.current_coeffs_.shape[1] else []
        w = [
            v for v in (obs.eigenvectors[:3, j] for j in np.flatnonzero(obs.weak)) if np.linalg.norm(v) > 0.5
        ]
        self.weak_directions_body_ = np.array([v / np.linalg.norm(v) for v in w]) if w else np.zeros((0, 3))
        self.diagnostics_ = diag

    # -- applying ---------------------------------------------------------------------------
    def _fitted_attribute(self) -> str:
        return "W_"

    def _apply(self, m: NDArray, currents: NDArray | None) -> NDArray:
        x = m if currents is None else m - currents @ self.current_coeffs_.T
        return x @ self.W_.T + self.k_

    def transform(self, log: SurveyLog) -> CalibratedLog:
        """Apply the fitted map to a log.

        Returns
        -------
        CalibratedLog
            Calibrated body and NED field and the elements F, D, I.

        Raises
        ------
        LogFormatError
            The fit used current columns the log lacks.
        """
        self._check_fitted()
        currents = None
        if self.current_coeffs_.shape[1]:
            currents = log_currents(log)
            if currents is None:
                raise LogFormatError(
                    f"{log.source}: the calibration uses {', '.join(self.current_columns_)}, "
                    "which the log lacks"
                )
        m_cal = self._apply(log.mag_body_nT, currents)
        ned = body_to_ned(log.R_nb, m_cal)
        el = field_elements(ned)
        return CalibratedLog.from_arrays(
            log, m_cal, ned, el, self.reference_ned_.copy(), self.W_.copy(), self.k_.copy(),
            self.current_coeffs_.copy(), self.weak_directions_body_.copy(),
        )  # fmt: skip

    def fit_transform(self, log: SurveyLog, reference_ned: ArrayLike) -> CalibratedLog:
        """``fit(log, reference_ned).transform(log)``."""
        return self.fit(log, reference_ned).transform(log)

    # -- reporting --------------------------------------------------------------------------
    def method_parameters(self) -> dict[str, Any]:
        """Method-specific learned parameters (JSON-ready); subclasses extend."""
        return {}

    def to_dict(self) -> dict[str, Any]:
        """Everything needed to report and re-apply the calibration, JSON-ready.

        Keys: ``method``, ``params`` (constructor), ``W``, ``k_nT``, ``hard_iron_nT``
        (``-W^-1 k``, raw sensor frame), ``current_columns``, ``current_coeffs_nT_per_A``,
        ``method_parameters``, ``reference_ned_nT``, ``weak_directions_body`` (unit reading-space
        directions the motion did not excite), ``diagnostics``.
        """
        self._check_fitted()
        params = {
            k: (v if isinstance(v, (int, float, str, bool, type(None))) else _qualname(v))
            for k, v in self.get_params().items()
        }
        return {
            "method": self.name,
            "params": params,
            "W": self.W_.tolist(),
            "k_nT": self.k_.tolist(),
            "hard_iron_nT": (-np.linalg.solve(self.W_, self.k_)).tolist(),
            "current_columns": list(self.current_columns_),
            "current_coeffs_nT_per_A": self.current_coeffs_.tolist(),
            "method_parameters": self.method_parameters(),
            "reference_ned_nT": self.reference_ned_.tolist(),
            "weak_directions_body": self.weak_directions_body_.tolist(),
            "diagnostics": self.diagnostics_,
        }


def _qualname(obj: Any) -> str:
    mod = getattr(obj, "__module__", None)
    name = getattr(obj, "__qualname__", None) or type(obj).__qualname__
    return f"{mod}.{name}" if mod else str(name)
