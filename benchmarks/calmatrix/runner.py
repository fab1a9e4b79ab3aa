"""Running the calibration matrix: the methods (and the diagnostic rows), one case, and every
case with the wave heights found once per tilt level."""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.calibration import METHODS, CalibrationWarning, evaluate
from asvsim.calibration.affine import AffineCalibrator
from asvsim.calibration.joint import JointCalibrator
from asvsim.data import SurveyLog
from asvsim.errors import AsvsimError
from asvsim.mission.scenario import Scenario
from asvsim.mission.survey import Survey
from calmatrix.cases import (
    FULL_SCENARIO,
    Case,
    build_scenario,
    interference_rms,
    load_base,
    sensor_overrides,
    simulate,
    survey_motion,
    wave_heights_for_tilts,
)
from calmatrix.floors import noise_floors

DIAGNOSTIC_JOINT_TOL_FACTOR = 0.01
DIAGNOSTIC_JOINT_MAX_ITER = 60

METRIC_KEYS = (
    "F_rmse_nT",
    "F_rmse_offset_removed_nT",
    "F_mean_error_nT",
    "vector_rmse_nT",
    "north_rmse_nT",
    "east_rmse_nT",
    "down_rmse_nT",
    "D_rmse_deg",
    "I_rmse_deg",
    "hard_iron_error_norm_nT",
    "matrix_error",
    "matrix_rotation_error_deg",
)


# ----------------------------------------------------------------------------------------
# methods
# ----------------------------------------------------------------------------------------
def joint_available() -> tuple[bool, str]:
    """Whether joint's default gridder (asvsim.mapping.GRIDDERS['gp']) can be imported."""
    try:
        from asvsim.mapping import GRIDDERS

        GRIDDERS["gp"]
    except (ImportError, KeyError) as exc:
        return False, f"asvsim.mapping GP gridder unavailable ({exc}): joint skipped"
    return True, ""


METHOD_FACTORIES: dict[str, Callable[[], Any]] = {
    "2d": lambda: METHODS["2d"](),
    "3d": lambda: METHODS["3d"](),
    "affine": lambda: METHODS["affine"](),
    "affine-no-currents": lambda: AffineCalibrator(use_currents=False),
    "ellipsoid": lambda: METHODS["ellipsoid"](),
    "joint": lambda: METHODS["joint"](),
}
#: Diagnostic rows run on the anomaly case only (see the module docstring).
DIAGNOSTIC_METHODS = ("joint-tight", "oracle-F")


def tight_joint() -> JointCalibrator:
    """joint with a 100x tighter tolerance and more iterations (convergence diagnostic)."""
    j = JointCalibrator()
    return JointCalibrator(tol=j.tol * DIAGNOSTIC_JOINT_TOL_FACTOR, max_iter=DIAGNOSTIC_JOINT_MAX_ITER)


class OracleFCalibrator(AffineCalibrator):
    """affine fitted with the reference adjusted along itself by the TRUE total-field
    anomaly at each sample, median removed (what joint's step 4 would use with a perfect
    map). Uses the truth: a benchmark reference, not a method."""

    def __init__(self, true_F_nT: NDArray) -> None:
        super().__init__()
        self.true_F_nT = true_F_nT

    def get_params(self) -> dict[str, Any]:
        return {"true_F_nT": "<truth>"}

    def _fit(self, data, diag, warns):
        F_ref = float(np.linalg.norm(data.reference))
        a = np.asarray(self.true_F_nT, float) - F_ref
        a = a - np.median(a)
        self._scale = (1.0 + a / F_ref)[:, None]
        return self._solve(data, data.r * self._scale, diag).observability

    def _reference_body(self, data):
        return data.r * self._scale


def make_calibrator(name: str, survey: Survey) -> Any:
    """A fresh calibrator for a method name of the matrix."""
    if name == "joint-tight":
        return tight_joint()
    if name == "oracle-F":
        return OracleFCalibrator(survey.truth["F_nT"])
    return METHOD_FACTORIES[name]()


def run_method(name: str, survey: Survey, log: SurveyLog) -> dict[str, Any]:
    """Fit, transform and evaluate one method; a refusal (CalibrationError) is recorded."""
    ref = np.asarray(survey.truth_params["reference_ned_nT"], float)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CalibrationWarning)
            cal = make_calibrator(name, survey).fit(log, ref)
        out = cal.transform(log)
    except AsvsimError as exc:
        return {"status": "refused", "note": str(exc).split(": ", 1)[-1]}
    fit_s = time.perf_counter() - t0
    ev = evaluate(out, survey.truth, survey.truth_params["magnetometer"])
    row = {k: ev.get(k, float("nan")) for k in METRIC_KEYS}
    row.update(status="ok", fit_s=fit_s, note="")
    d = cal.diagnostics_
    if "joint_iterations" in d:
        row["note"] = (
            f"{d['joint_iterations']} iterations, converged={d['joint_converged']}, "
            f"last map change {d['joint_map_change_nT'][-1]:.2f} nT, anomalous fraction "
            f"{d['joint_anomalous_fraction']:.2f}, weight sigma {d['joint_weight_sigma_nT']:.1f} nT, "
            f"fell back to affine: {d['joint_fell_back_to_affine']}"
        )
    if "ellipsoid_noise_bias_vector_nT" in d:
        warned = any("poorly observed" in w for w in d["warnings"])
        bias, noise = d["ellipsoid_noise_bias_vector_nT"], d["ellipsoid_radial_noise_nT"]
        est = (
            f"noise-bias estimate {bias:.0f} nT ({bias / noise:.0f}x the {noise:.1f} nT noise)"
            if math.isfinite(bias)
            else f"a refit with the noise doubled is no longer an ellipsoid ({noise:.1f} nT noise)"
        )
        row["note"] = (
            f"{est}, curvature SNR {d['ellipsoid_curvature_snr']:.2f}, "
            f"observability warning: {'yes' if warned else 'no'}"
        )
    return row


# ----------------------------------------------------------------------------------------
# the matrix
# ----------------------------------------------------------------------------------------
@dataclass
class CaseResult:
    """A simulated case: its survey summary and one row per method."""

    case: Case
    info: dict[str, Any]
    rows: dict[str, dict[str, Any]] = field(default_factory=dict)

    def metric(self, method: str, key: str) -> float:
        """``rows[method][key]`` when that method ran (status ok), else NaN."""
        row = self.rows.get(method, {})
        return float(row.get(key, float("nan"))) if row.get("status") == "ok" else float("nan")


def run_case(
    case: Case, scenario: Scenario, info: dict[str, Any], methods: Sequence[str], joint_note: str = ""
) -> CaseResult:
    """Simulate one case and run every method on it."""
    t0 = time.perf_counter()
    survey = simulate(scenario)
    info = dict(info, sim_s=time.perf_counter() - t0, n_samples=len(survey.log["time_s"]))
    info.update(survey_motion(survey))
    info.update(noise_floors(survey))
    cur = np.column_stack([survey.log["current_port_A"], survey.log["current_stbd_A"]])
    c = np.asarray(survey.truth_params["magnetometer"]["current_coeffs_nT_per_A"], float)
    info["interference_rms_nT"], info["interference_varying_rms_nT"] = interference_rms(c, cur)
    F = survey.truth["F_nT"]
    F_ref = float(np.linalg.norm(survey.truth_params["reference_ned_nT"]))
    info["anomaly_F_rms_nT"] = float(np.sqrt(np.mean((F - F_ref) ** 2)))
    info["anomaly_F_max_nT"] = float(np.max(np.abs(F - F_ref)))
    info["currents_A"] = cur
    res = CaseResult(case, info)
    log = SurveyLog(dict(survey.log))
    todo = list(methods) + (list(DIAGNOSTIC_METHODS) if case.anomaly_peak_nT > 0 else [])
    for m in todo:
        if m.startswith("joint") and joint_note:
            res.rows[m] = {"status": "skipped", "note": joint_note}
            continue
        res.rows[m] = run_method(m, survey, log)
    return res


def run_matrix(
    cases: Sequence[Case],
    methods: Sequence[str],
    duration_s: float | None,
    echo: Callable[[str], None] = print,
    seed: int | None = None,
) -> tuple[list[CaseResult], dict[str, Any]]:
    """Run every case (wave heights found once per tilt level on the full-coverage base);
    ``seed`` replaces the scenario files' seed."""
    ok, joint_note = joint_available()
    if not ok:
        echo(f"NOTE: {joint_note}")
    bases = {
        name: load_base(name, duration_s, seed) for name in {c.scenario for c in cases} | {FULL_SCENARIO}
    }
    probe = bases[FULL_SCENARIO].with_overrides(sensor_overrides(Case("probe", "-")))
    heights: dict[float, float] = {}
    meta: dict[str, Any] = {
        "tilt_search": {},
        "joint_note": joint_note,
        "duration_s": probe.cfg["scenario"]["max_duration_s"],
        "seed": probe.seed,
    }
    for t, (h, notes) in wave_heights_for_tilts(probe, sorted({c.tilt_deg for c in cases})).items():
        heights[t] = h
        meta["tilt_search"][t] = notes
        echo(f"tilt {t:g} deg -> wave height {heights[t]:.4f} m  ({'; '.join(notes[1:]) or notes[0]})")
    results: list[CaseResult] = []
    baseline_currents = None
    order = sorted(cases, key=lambda c: c.current_interference_nT > 0)  # the current case last
    for case in order:
        s, info = build_scenario(case, bases, heights[case.tilt_deg], baseline_currents)
        r = run_case(case, s, info, methods, joint_note)
        if baseline_currents is None and case.scenario == FULL_SCENARIO:
            baseline_currents = r.info["currents_A"]
        results.append(r)
        echo(case_line(r))
    results.sort(key=lambda r: [c.name for c in cases].index(r.case.name))
    return results, meta


def case_line(r: CaseResult) -> str:
    """One printed line per simulated case."""
    i = r.info
    parts = [
        f"{r.case.name:<28} H={i['wave_height_m']:.3f} m roll std {i['roll_std_deg']:.2f} "
        f"pitch std {i['pitch_std_deg']:.2f} tilt {i['tilt_std_deg']:.2f} deg, "
        f"coverage {i['heading_coverage_deg']:.0f} deg, n={i['n_samples']}"
    ]
    for m, row in r.rows.items():
        if row["status"] == "ok":
            parts.append(f"{m} F {row['F_rmse_nT']:.1f}")
        else:
            parts.append(f"{m} {row['status']}")
    return " | ".join(parts)
