"""Calibration benchmark matrix (issue 4, item 6): every method over asvsim's own simulated
surveys that vary ONE thing at a time from a baseline, measured against the truth.

Baseline (scenarios/calib_racetrack.toml): a racetrack flown clockwise (all turns to
starboard: the whole heading circle), a quiet site (core field only), 5 nT magnetometer noise,
FOG noise [0.01, 0.01, 0.05] deg with zero bias, a 1 deg magnetometer-to-FOG misalignment, no
thruster-current interference, and waves sized for 3 deg of tilt excitation. Cases:

* tilt excitation 0, 1, 2, 3 (baseline), 5 deg: the wave height is found from short probe runs
  (wave roll/pitch are linear in the wave height, the turn heel adds in quadrature); the
  achieved roll/pitch std is measured on each survey and printed;
* half heading coverage: scenarios/calib_lawnmower.toml, north-south lines with alternating
  turns (the same waves and sensors); also at 2 deg of tilt (two things varied: marked);
* an anomaly: one dipole (induced moment along the core field) 25 m deep, 10 m west of the
  northbound straight, scaled to a 200 nT total-field peak along that straight, so it is
  sampled almost only heading north;
* thruster-current interference: current coefficients of a fixed pattern scaled so that the
  time-varying part of the interference field, RMS of ``|c (i - mean i)|``, is 100 nT;
  ``affine`` with the current columns against ``affine-no-currents``;
* FOG heading noise 0.01, 0.05 (baseline), 0.2 deg;
* misalignment 0, 1 (baseline), 3 deg (rotation about [0.5, -0.5, 1] / norm, mostly yaw).

Methods: 2d, 3d, affine, affine-no-currents, ellipsoid, joint (default GP gridder of
asvsim.mapping; skipped with a printed note when that is unavailable). On the anomaly case
two diagnostic rows are added: ``joint-tight`` (joint run to a 100x tighter tolerance and up
to 60 iterations) and ``oracle-F`` (affine fitted against the reference adjusted by the TRUE
total-field anomaly: what subtracting a perfect scalar map from the reference reaches; it
uses the truth).

Errors: F RMSE (and without its mean: a uniform offset over the site is unobservable), vector
RMSE, D and I RMSE, hard-iron and matrix recovery (asvsim.calibration.evaluate).

Vector floor: the RMS vector error a PERFECT calibration keeps, from attitude noise and sensor
noise. Per sample, with Euler angles e and true field B, the NED error of using noisy angles
is ``d(R(e + de) R(e)^T B) = sum_j J_j de_j``; its mean square is
``sum_j sigma_j^2 |J_j|^2`` (J by central differences), plus the calibrated sensor noise
``sigma_m^2 ||W||_F^2``. ``floor = sqrt(mean over samples)``. At level attitude this is
``sqrt(sigma_yaw^2 H^2 + 3 sigma_m^2)``-ish: 0.05 deg on H = 31 000 nT is 27 nT.

Targets checked (issue 4): affine F RMSE <= 6 nT and vector RMSE <= 1.2 x floor at tilt >= 2 deg,
also on half coverage; affine F error >= 3x lower than 3d at tilt >= 2 deg and on half
coverage; thruster interference reduced to <= 10 nT F RMSE with the current columns; joint
never worse than affine (F RMSE within JOINT_TOLERANCE_NT) and >= 2x better on the anomaly.

Run: ``.venv/bin/python benchmarks/calibration_matrix.py [--duration S] [--cases a,b]
[--methods m,n] [--out DIR]``; writes DIR/calibration_matrix.md and .csv
(default benchmarks/results/). Takes a few minutes on the 2-core machine.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from asvsim.mission.surveylog import SurveyLog  # noqa: E402

from asvsim.calibration import METHODS, CalibrationWarning, evaluate  # noqa: E402
from asvsim.calibration.affine import AffineCalibrator  # noqa: E402
from asvsim.calibration.diagnostics import motion_summary  # noqa: E402
from asvsim.calibration.joint import JointCalibrator  # noqa: E402
from asvsim.errors import AsvsimError  # noqa: E402
from asvsim.frames import euler_to_dcm, ned_to_body  # noqa: E402
from asvsim.io import atomic_open  # noqa: E402
from asvsim.mission.runner import run_mission  # noqa: E402
from asvsim.mission.scenario import Scenario  # noqa: E402
from asvsim.mission.survey import Survey, sensor_models  # noqa: E402

SCENARIO_DIR = ROOT / "scenarios"
RESULTS_DIR = ROOT / "benchmarks" / "results"
FULL_SCENARIO = "calib_racetrack"
HALF_SCENARIO = "calib_lawnmower"

# --- case levels (the values) -----------------------------------------------------
BASELINE_TILT_DEG = 3.0
TILT_LEVELS_DEG = (0.0, 1.0, 2.0, 3.0, 5.0)
HEADING_NOISE_LEVELS_DEG = (0.01, 0.05, 0.2)
BASELINE_HEADING_NOISE_DEG = 0.05
ROLL_PITCH_NOISE_DEG = 0.01
MISALIGNMENT_LEVELS_DEG = (0.0, 1.0, 3.0)
BASELINE_MISALIGNMENT_DEG = 1.0
#: Rotation axis of the misalignment (mostly yaw, as on real mounts), normalised below.
MISALIGNMENT_AXIS = (0.5, -0.5, 1.0)
SENSOR_NOISE_NT = 5.0
ANOMALY_PEAK_NT = 200.0
#: Dipole position (north, east, down) m: 25 m deep, 10 m west of the northbound straight
#: (east = 0) of the racetrack, whose southbound straight is at east = 40 m.
ANOMALY_POSITION_M = (0.0, -10.0, 25.0)
#: Along-track profile on which the anomaly peak is measured: the northbound straight.
ANOMALY_PROFILE_NORTH_M = (-100.0, 100.0)
ANOMALY_PROFILE_POINTS = 801
CURRENT_INTERFERENCE_NT = 100.0
#: Shape of the current coefficients (nT/A; rows x, y, z; columns port, starboard), scaled
#: to give CURRENT_INTERFERENCE_NT of time-varying field.
CURRENT_PATTERN_NT_PER_A = ((2.0, -1.5), (-1.0, -2.0), (1.5, 1.0))

# --- tilt search ---------------------------------------------------------------------------
PROBE_WAVE_HEIGHT_M = 0.1
MAX_WAVE_HEIGHT_M = 2.0
TILT_SEARCH_ITERATIONS = 2
#: Smallest wave part of the tilt variance used in the scaling (deg^2), against division by 0.
MIN_WAVE_TILT_VAR_DEG2 = 1e-12

# --- targets (issue 4) --------------------------------------------------------------------
TARGET_AFFINE_F_RMSE_NT = 6.0
TARGET_VECTOR_OVER_FLOOR = 1.2
TARGET_AFFINE_OVER_3D = 3.0
TARGET_THRUSTER_F_RMSE_NT = 10.0
TARGET_JOINT_OVER_AFFINE_ANOMALY = 2.0
#: "Never worse": joint F RMSE may exceed affine's by at most this (nT), the resolution of
#: a ~1e4-sample F RMSE at 5 nT noise (5 / sqrt(2 * 1e4) ~ 0.04 nT) with margin.
JOINT_TOLERANCE_NT = 0.1
#: Tilt excitation from which the tilt targets apply ("a few degrees of tilt").
TARGET_MIN_TILT_DEG = 2.0

#: Central-difference step for the attitude Jacobian, rad.
JACOBIAN_STEP_RAD = 1e-6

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
TABLE_METRICS = (
    ("F_rmse_nT", "F RMSE (nT)", "{:.2f}"),
    ("F_rmse_offset_removed_nT", "F RMSE, mean removed (nT)", "{:.2f}"),
    ("vector_rmse_nT", "vector RMSE (nT)", "{:.1f}"),
    ("D_rmse_deg", "D RMSE (deg)", "{:.4f}"),
    ("I_rmse_deg", "I RMSE (deg)", "{:.4f}"),
    ("hard_iron_error_norm_nT", "hard-iron error |b_est - b| (nT)", "{:.1f}"),
)


# ----------------------------------------------------------------------------------------
# cases
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One simulated survey of the matrix.

    Attributes
    ----------
    name : str
        Row label.
    varies : str
        What differs from the baseline ("-" for the baseline itself).
    scenario : str
        Scenario file stem under scenarios/.
    tilt_deg : float
        Target tilt excitation (RMS of the roll and pitch std), deg.
    heading_noise_deg : float
        FOG heading white-noise std, deg.
    misalignment_deg : float
        Magnetometer-to-FOG misalignment angle, deg.
    anomaly_peak_nT : float
        Peak total-field anomaly of the dipole along the northbound straight (0: quiet).
    current_interference_nT : float
        RMS of the time-varying thruster-current field (0: none).
    """

    name: str
    varies: str
    scenario: str = FULL_SCENARIO
    tilt_deg: float = BASELINE_TILT_DEG
    heading_noise_deg: float = BASELINE_HEADING_NOISE_DEG
    misalignment_deg: float = BASELINE_MISALIGNMENT_DEG
    anomaly_peak_nT: float = 0.0
    current_interference_nT: float = 0.0


def default_cases() -> list[Case]:
    """The matrix: the baseline and one-thing-at-a-time variations (issue 4, item 6)."""
    cases = [Case("baseline", "-")]
    cases += [
        Case(f"tilt {t:g} deg", "tilt excitation", tilt_deg=t)
        for t in TILT_LEVELS_DEG
        if t != BASELINE_TILT_DEG
    ]
    cases += [
        Case("half coverage", "heading coverage", scenario=HALF_SCENARIO),
        Case(
            "half coverage, tilt 2 deg",
            "heading coverage AND tilt (two things)",
            scenario=HALF_SCENARIO,
            tilt_deg=2.0,
        ),
        Case(f"anomaly {ANOMALY_PEAK_NT:g} nT", "site anomaly", anomaly_peak_nT=ANOMALY_PEAK_NT),
        Case(
            f"thrusters {CURRENT_INTERFERENCE_NT:g} nT",
            "current interference",
            current_interference_nT=CURRENT_INTERFERENCE_NT,
        ),
    ]
    cases += [
        Case(f"heading noise {h:g} deg", "attitude noise", heading_noise_deg=h)
        for h in HEADING_NOISE_LEVELS_DEG
        if h != BASELINE_HEADING_NOISE_DEG
    ]
    cases += [
        Case(f"misalignment {a:g} deg", "misalignment", misalignment_deg=a)
        for a in MISALIGNMENT_LEVELS_DEG
        if a != BASELINE_MISALIGNMENT_DEG
    ]
    return cases


def misalignment_rotvec_deg(angle_deg: float) -> list[float]:
    """Rotation vector (deg) of ``angle_deg`` about :data:`MISALIGNMENT_AXIS`."""
    axis = np.asarray(MISALIGNMENT_AXIS, float)
    return [float(v) for v in angle_deg * axis / np.linalg.norm(axis)]


def sensor_overrides(case: Case) -> dict[str, Any]:
    """Scenario overrides for the case's magnetometer and attitude sensor (no currents)."""
    return {
        "sensors.magnetometer.noise_std_nT": SENSOR_NOISE_NT,
        "sensors.magnetometer.misalignment_rotvec_deg": misalignment_rotvec_deg(case.misalignment_deg),
        "sensors.magnetometer.current_coeffs_nT_per_A": [[0.0, 0.0]] * 3,
        "sensors.attitude.noise_deg": [ROLL_PITCH_NOISE_DEG, ROLL_PITCH_NOISE_DEG, case.heading_noise_deg],
        "sensors.attitude.bias_deg": [0.0, 0.0, 0.0],
    }


def load_base(name: str, duration_s: float | None, seed: int | None = None) -> Scenario:
    """A scenario file of scenarios/ with an optional shorter ``max_duration_s`` and another
    ``seed`` (which redraws the sensor distortion, the waves and every noise stream)."""
    s = Scenario.load(SCENARIO_DIR / f"{name}.toml")
    over: dict[str, Any] = {}
    if duration_s is not None:
        over["scenario.max_duration_s"] = float(duration_s)
    if seed is not None:
        over["scenario.seed"] = int(seed)
    return s.with_overrides(over) if over else s


def simulate(scenario: Scenario) -> Survey:
    """Run the mission and return its survey (log, truth, truth parameters)."""
    return run_mission(scenario).extras["survey"]


def survey_motion(survey: Survey) -> dict[str, float]:
    """Motion summary (heading coverage, roll/pitch std, tilt) of the LOGGED attitude: what
    the calibration sees."""
    e = np.deg2rad(np.column_stack([survey.log[c] for c in ("roll_deg", "pitch_deg", "yaw_deg")]))
    return motion_summary(e)


def wave_heights_for_tilts(
    scenario: Scenario, targets_deg: Sequence[float], iterations: int = TILT_SEARCH_ITERATIONS
) -> dict[float, tuple[float, list[str]]]:
    """Wave heights (m) giving each of ``targets_deg`` of tilt excitation on ``scenario``.

    Wave roll and pitch are linear in the wave height and independent of the turn heel, so
    ``tilt^2 = tilt_calm^2 + (c H)^2``; ``c`` is measured on one shared probe run at
    :data:`PROBE_WAVE_HEIGHT_M` and refined by ``iterations - 1`` runs per target.

    Returns
    -------
    dict
        ``{target: (wave_height_m, log lines)}``.
    """

    def tilt_at(h: float) -> tuple[float, str]:
        got = survey_motion(simulate(scenario.with_overrides({"environment.wave_height_m": h})))
        return got["tilt_std_deg"], (
            f"wave height {h:.4f} m: tilt {got['tilt_std_deg']:.3f} deg "
            f"(roll std {got['roll_std_deg']:.3f}, pitch std {got['pitch_std_deg']:.3f})"
        )

    t0, calm_note = tilt_at(0.0)
    probe = tilt_at(PROBE_WAVE_HEIGHT_M) if any(t > t0 for t in targets_deg) else None
    out: dict[float, tuple[float, list[str]]] = {}
    for target in targets_deg:
        notes = [f"calm {calm_note} (turn heel only)"]
        if target <= t0:
            out[target] = (0.0, notes)
            continue
        h, (t, note) = PROBE_WAVE_HEIGHT_M, probe
        for k in range(iterations):
            notes.append(f"probe {note}")
            h = min(
                MAX_WAVE_HEIGHT_M,
                h * math.sqrt(target**2 - t0**2) / math.sqrt(max(t**2 - t0**2, MIN_WAVE_TILT_VAR_DEG2)),
            )
            if k + 1 < iterations:
                t, note = tilt_at(h)
        out[target] = (h, notes)
    return out


def wave_height_for_tilt(
    scenario: Scenario, target_deg: float, iterations: int = TILT_SEARCH_ITERATIONS
) -> tuple[float, list[str]]:
    """Wave height (m) giving ``target_deg`` of tilt on ``scenario`` and the search log
    (:func:`wave_heights_for_tilts` for one target)."""
    return wave_heights_for_tilts(scenario, [target_deg], iterations)[target_deg]


def dipole_for_peak(scenario: Scenario, peak_nT: float) -> dict[str, list[float]]:
    """The anomaly dipole: induced moment (along the core field) at
    :data:`ANOMALY_POSITION_M`, scaled so that the total-field anomaly peaks at ``peak_nT``
    along the northbound straight at the sensor depth (lever arm of the magnetometer)."""
    world, mag, _, _ = sensor_models(scenario, scenario.seed)
    core = world.core_ned / np.linalg.norm(world.core_ned)
    n = np.linspace(*ANOMALY_PROFILE_NORTH_M, ANOMALY_PROFILE_POINTS)
    pts = np.column_stack([n, np.zeros_like(n), np.full_like(n, mag.lever_arm_m[2])])

    def peak(moment: NDArray) -> float:
        d = {"position_m": list(ANOMALY_POSITION_M), "moment_Am2": [float(v) for v in moment]}
        w = sensor_models(scenario.with_overrides({"world.dipoles": [d]}), scenario.seed)[0]
        c = w.core_field_ned(pts)
        return float(
            np.max(np.abs(np.linalg.norm(c + w.anomaly_ned(pts), axis=1) - np.linalg.norm(c, axis=1)))
        )

    m1 = 1000.0 * core
    m = m1 * peak_nT / peak(m1)
    m = m * peak_nT / peak(m)  # F is slightly non-linear in the moment
    return {"position_m": list(ANOMALY_POSITION_M), "moment_Am2": [float(v) for v in m]}


def current_coeffs_for(currents_A: NDArray, interference_nT: float) -> NDArray:
    """Current coefficients (3 x K, nT/A) of :data:`CURRENT_PATTERN_NT_PER_A` scaled so that
    the RMS of ``|c (i - mean i)|`` over ``currents_A`` (n, K) is ``interference_nT``."""
    c = np.asarray(CURRENT_PATTERN_NT_PER_A, float)
    varying = interference_rms(c, currents_A)[1]
    return c * interference_nT / varying


def interference_rms(c: NDArray, currents_A: NDArray) -> tuple[float, float]:
    """(RMS of |c i|, RMS of |c (i - mean i)|) in nT."""
    f = currents_A @ c.T
    return (
        float(np.sqrt(np.mean(np.sum(f**2, axis=1)))),
        float(np.sqrt(np.mean(np.sum((f - f.mean(axis=0)) ** 2, axis=1)))),
    )


# ----------------------------------------------------------------------------------------
# floors
# ----------------------------------------------------------------------------------------
def attitude_error_ms(euler_rad: NDArray, B_ned: NDArray, noise_rad: Sequence[float]) -> NDArray:
    """Per-sample mean-square NED error (nT^2) that white Euler-angle noise of std
    ``noise_rad`` (roll, pitch, yaw) causes in ``B_ned`` when a perfect body-frame reading is
    rotated with the noisy attitude: ``sum_j sigma_j^2 |d(R(e) R(e0)^T B)/de_j|^2``.

    Parameters
    ----------
    euler_rad : (n, 3) true roll, pitch, yaw (ZYX), rad.
    B_ned : (n, 3) true field, NED, nT.
    noise_rad : three white-noise stds, rad.
    """
    e = np.asarray(euler_rad, float)
    B = np.asarray(B_ned, float)
    body = ned_to_body(euler_to_dcm(e[:, 0], e[:, 1], e[:, 2]), B)
    out = np.zeros(len(e))
    for j, s in enumerate(noise_rad):
        if s == 0:
            continue
        step = np.zeros(3)
        step[j] = JACOBIAN_STEP_RAD
        hi, lo = e + step, e - step
        Rh = euler_to_dcm(hi[:, 0], hi[:, 1], hi[:, 2])
        Rl = euler_to_dcm(lo[:, 0], lo[:, 1], lo[:, 2])
        J = (np.einsum("nij,nj->ni", Rh, body) - np.einsum("nij,nj->ni", Rl, body)) / (2 * JACOBIAN_STEP_RAD)
        out += s**2 * np.sum(J**2, axis=1)
    return out


def noise_floors(survey: Survey) -> dict[str, float]:
    """Floors of a perfect calibration on ``survey``: vector RMSE from attitude noise and
    sensor noise, F RMSE from sensor noise (projected on the field direction), nT."""
    tp = survey.truth_params
    mag = tp["magnetometer"]
    sigma_m = float(mag["noise_density_nT_rtHz"]) * math.sqrt(float(mag["rate_Hz"]) / 2.0)
    W = np.asarray(tp["calibration_truth"]["W"], float)
    att = np.deg2rad(np.asarray(tp["attitude"]["noise_deg"], float))
    e = np.deg2rad(np.column_stack([survey.truth[c] for c in ("roll_deg", "pitch_deg", "yaw_deg")]))
    B = np.column_stack([survey.truth[c] for c in ("mag_n_nT", "mag_e_nT", "mag_d_nT")])
    att_ms = float(np.mean(attitude_error_ms(e, B, att)))
    sensor_ms = sigma_m**2 * float(np.sum(W**2))
    body_dir = ned_to_body(
        euler_to_dcm(e[:, 0], e[:, 1], e[:, 2]), B / np.linalg.norm(B, axis=1, keepdims=True)
    )
    F_ms = sigma_m**2 * float(np.mean(np.sum((body_dir @ W) ** 2, axis=1)))
    return {
        "sensor_noise_nT": sigma_m,
        "attitude_floor_nT": math.sqrt(att_ms),
        "vector_floor_nT": math.sqrt(att_ms + sensor_ms),
        "F_floor_nT": math.sqrt(F_ms),
    }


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


def build_scenario(
    case: Case, bases: dict[str, Scenario], wave_height_m: float, baseline_currents: NDArray | None
) -> tuple[Scenario, dict[str, Any]]:
    """The case's scenario (validated) and what was set to make it."""
    s = bases[case.scenario].with_overrides(
        {"environment.wave_height_m": wave_height_m, **sensor_overrides(case)}
    )
    info: dict[str, Any] = {"wave_height_m": wave_height_m}
    if case.anomaly_peak_nT > 0:
        dip = dipole_for_peak(s, case.anomaly_peak_nT)
        s = s.with_overrides({"world.dipoles": [dip]})
        info["dipole_moment_Am2"] = float(np.linalg.norm(dip["moment_Am2"]))
    if case.current_interference_nT > 0:
        if baseline_currents is None:
            raise RuntimeError("the current case needs the baseline survey's currents")
        c = current_coeffs_for(baseline_currents, case.current_interference_nT)
        s = s.with_overrides({"sensors.magnetometer.current_coeffs_nT_per_A": c.tolist()})
        info["current_coeffs_nT_per_A"] = c.round(3).tolist()
    return s, info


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


# ----------------------------------------------------------------------------------------
# targets
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TargetCheck:
    """One target evaluated on one case."""

    target: str
    case: str
    measured: str
    passed: bool


def _get(r: CaseResult, method: str, key: str) -> float:
    row = r.rows.get(method, {})
    return float(row.get(key, float("nan"))) if row.get("status") == "ok" else float("nan")


def check_targets(results: Sequence[CaseResult]) -> list[TargetCheck]:
    """The issue-4 targets on the cases they apply to (a missing result counts as a miss)."""
    out: list[TargetCheck] = []
    tilted = [
        r
        for r in results
        if r.case.tilt_deg >= TARGET_MIN_TILT_DEG
        and r.case.anomaly_peak_nT == 0
        and r.case.current_interference_nT == 0
        and r.case.heading_noise_deg == BASELINE_HEADING_NOISE_DEG
    ]
    for r in tilted:
        F = _get(r, "affine", "F_rmse_nT")
        out.append(
            TargetCheck(
                f"affine F RMSE <= {TARGET_AFFINE_F_RMSE_NT:g} nT",
                r.case.name,
                f"{F:.2f} nT",
                bool(F <= TARGET_AFFINE_F_RMSE_NT),
            )
        )
        v, fl = _get(r, "affine", "vector_rmse_nT"), r.info["vector_floor_nT"]
        out.append(
            TargetCheck(
                f"affine vector RMSE <= {TARGET_VECTOR_OVER_FLOOR:g} x floor",
                r.case.name,
                f"{v:.1f} nT = {v / fl:.3f} x floor {fl:.1f} nT",
                bool(v <= TARGET_VECTOR_OVER_FLOOR * fl),
            )
        )
        F3 = _get(r, "3d", "F_rmse_nT")
        out.append(
            TargetCheck(
                f"3d F / affine F >= {TARGET_AFFINE_OVER_3D:g}",
                r.case.name,
                f"{F3:.1f} / {F:.2f} = {F3 / F:.1f}",
                bool(F3 / F >= TARGET_AFFINE_OVER_3D),
            )
        )
    for r in results:
        if r.case.current_interference_nT > 0:
            F, F0 = _get(r, "affine", "F_rmse_nT"), _get(r, "affine-no-currents", "F_rmse_nT")
            out.append(
                TargetCheck(
                    f"thruster interference -> affine F RMSE <= {TARGET_THRUSTER_F_RMSE_NT:g} nT",
                    r.case.name,
                    f"{F:.2f} nT with current columns ({F0:.1f} nT without; interference "
                    f"{r.info['interference_varying_rms_nT']:.0f} nT varying, "
                    f"{r.info['interference_rms_nT']:.0f} nT total RMS)",
                    bool(F <= TARGET_THRUSTER_F_RMSE_NT),
                )
            )
    for r in results:
        Fa, Fj = _get(r, "affine", "F_rmse_nT"), _get(r, "joint", "F_rmse_nT")
        if math.isnan(Fj):
            continue
        out.append(
            TargetCheck(
                f"joint F RMSE <= affine + {JOINT_TOLERANCE_NT:g} nT",
                r.case.name,
                f"{Fj:.2f} vs {Fa:.2f} nT",
                bool(Fj <= Fa + JOINT_TOLERANCE_NT),
            )
        )
        if r.case.anomaly_peak_nT > 0:
            out.append(
                TargetCheck(
                    f"affine F / joint F >= {TARGET_JOINT_OVER_AFFINE_ANOMALY:g} (anomaly)",
                    r.case.name,
                    f"{Fa:.2f} / {Fj:.2f} = {Fa / Fj:.2f}",
                    bool(Fa / Fj >= TARGET_JOINT_OVER_AFFINE_ANOMALY),
                )
            )
    return out


# ----------------------------------------------------------------------------------------
# output
# ----------------------------------------------------------------------------------------
CASE_COLUMNS = (
    ("varies", "varies", None),
    ("scenario", "scenario", None),
    ("wave_height_m", "wave H (m)", "{:.3f}"),
    ("roll_std_deg", "roll std (deg)", "{:.2f}"),
    ("pitch_std_deg", "pitch std (deg)", "{:.2f}"),
    ("tilt_std_deg", "tilt (deg)", "{:.2f}"),
    ("heading_coverage_deg", "heading cov. (deg)", "{:.0f}"),
    ("n_samples", "samples", "{:d}"),
    ("vector_floor_nT", "vector floor (nT)", "{:.1f}"),
    ("affine_vector_over_floor", "affine vector / floor", "{:.3f}"),
    ("anomaly_F_max_nT", "max abs(F - F_ref) (nT)", "{:.0f}"),
    ("interference_varying_rms_nT", "varying current field (nT)", "{:.0f}"),
)


def _fmt(fmt: str | None, v: Any) -> str:
    if fmt is None:
        return str(v)
    try:
        if isinstance(v, float) and math.isnan(v):
            return "-"
        return fmt.format(v)
    except (ValueError, TypeError):
        return str(v)


def _case_value(r: CaseResult, key: str) -> Any:
    if key == "varies":
        return r.case.varies
    if key == "scenario":
        return r.case.scenario
    if key == "affine_vector_over_floor":
        return _get(r, "affine", "vector_rmse_nT") / r.info["vector_floor_nT"]
    return r.info.get(key, float("nan"))


def all_methods(results: Sequence[CaseResult]) -> list[str]:
    """Method names in first-seen order."""
    seen: list[str] = []
    for r in results:
        seen += [m for m in r.rows if m not in seen]
    return seen


def markdown_tables(results: Sequence[CaseResult]) -> str:
    """The case table and one case x method table per metric, as Markdown."""
    buf = io.StringIO()
    buf.write("| case | " + " | ".join(h for _, h, _ in CASE_COLUMNS) + " |\n")
    buf.write("|---" * (len(CASE_COLUMNS) + 1) + "|\n")
    for r in results:
        buf.write(
            f"| {r.case.name} | "
            + " | ".join(_fmt(f, _case_value(r, k)) for k, _, f in CASE_COLUMNS)
            + " |\n"
        )
    methods = all_methods(results)
    for key, title, fmt in TABLE_METRICS:
        buf.write(f"\n### {title}\n\n| case | " + " | ".join(methods) + " |\n")
        buf.write("|---" * (len(methods) + 1) + "|\n")
        for r in results:
            cells = []
            for m in methods:
                row = r.rows.get(m)
                if row is None:
                    cells.append("")
                elif row["status"] != "ok":
                    cells.append(row["status"])
                else:
                    cells.append(_fmt(fmt, row[key]))
            buf.write(f"| {r.case.name} | " + " | ".join(cells) + " |\n")
    return buf.getvalue()


def targets_markdown(checks: Sequence[TargetCheck]) -> str:
    """The target checks as a Markdown table."""
    buf = io.StringIO()
    buf.write("| target | case | measured | result |\n|---|---|---|---|\n")
    for c in checks:
        buf.write(f"| {c.target} | {c.case} | {c.measured} | {'PASS' if c.passed else '**MISS**'} |\n")
    return buf.getvalue()


def anomaly_diagnosis(results: Sequence[CaseResult]) -> str:
    """What the diagnostic rows say about the anomaly case (computed, not canned)."""
    lines = []
    for r in results:
        if r.case.anomaly_peak_nT <= 0:
            continue
        Fa = _get(r, "affine", "F_rmse_nT")
        parts = [
            f"{m} {_get(r, m, 'F_rmse_nT'):.2f} nT (affine / {m} = {Fa / _get(r, m, 'F_rmse_nT'):.2f})"
            for m in ("joint", *DIAGNOSTIC_METHODS)
            if not math.isnan(_get(r, m, "F_rmse_nT"))
        ]
        lines.append(
            f"* {r.case.name}: affine {Fa:.2f} nT; " + "; ".join(parts) + ". `oracle-F` "
            "is affine against the reference adjusted by the TRUE total-field anomaly: what "
            "subtracting a perfect scalar map from the reference would reach (the "
            "perpendicular part of the anomaly vector stays in the fit at full weight, which "
            "joint's weights avoid); `joint-tight` shows how far the default stopping rule is "
            "from joint's own fixed point."
        )
    return "\n".join(lines) + ("\n" if lines else "")


def notes_markdown(results: Sequence[CaseResult]) -> str:
    """Refusals and joint iteration records."""
    lines = []
    for r in results:
        for m, row in r.rows.items():
            if row.get("note"):
                lines.append(f"* {r.case.name}, {m} ({row['status']}): {row['note']}")
    return "\n".join(lines) + "\n"


CSV_CASE_KEYS = (
    "wave_height_m",
    "roll_std_deg",
    "pitch_std_deg",
    "tilt_std_deg",
    "roll_mean_deg",
    "pitch_mean_deg",
    "heading_coverage_deg",
    "n_samples",
    "sensor_noise_nT",
    "attitude_floor_nT",
    "vector_floor_nT",
    "F_floor_nT",
    "anomaly_F_rms_nT",
    "anomaly_F_max_nT",
    "interference_rms_nT",
    "interference_varying_rms_nT",
)


def write_csv(path: Path, results: Sequence[CaseResult]) -> None:
    """One row per (case, method): case summary, metrics, status, fit time, note."""
    header = ["case", "varies", "scenario", "method", "status", *METRIC_KEYS, "fit_s", *CSV_CASE_KEYS, "note"]
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in results:
            for m, row in r.rows.items():
                w.writerow(
                    [
                        r.case.name,
                        r.case.varies,
                        r.case.scenario,
                        m,
                        row["status"],
                        *(row.get(k, "") for k in METRIC_KEYS),
                        row.get("fit_s", ""),
                        *(r.info.get(k, "") for k in CSV_CASE_KEYS),
                        row.get("note", ""),
                    ]
                )


def write_markdown(
    path: Path,
    results: Sequence[CaseResult],
    checks: Sequence[TargetCheck],
    meta: dict[str, Any],
    command: str,
) -> None:
    """The report: setup, case table, metric tables, targets, notes."""
    text = [
        "# Calibration benchmark matrix\n",
        f"Generated by `{command}` (benchmarks/calibration_matrix.py; see its docstring for the",
        "cases, the vector floor and the targets). Every case is an asvsim survey "
        f"(run_mission, seed {meta.get('seed', '-')}, at most {meta['duration_s']:g} s), varying one "
        "thing from the baseline: "
        "racetrack (full heading circle), quiet site, 5 nT sensor noise, FOG noise "
        "[0.01, 0.01, 0.05] deg without bias, 1 deg misalignment, no current interference, "
        "waves for 3 deg of tilt. The reference is the core field at the origin "
        "(truth.json `reference_ned_nT`).\n",
    ]
    if meta.get("joint_note"):
        text.append(f"**Note:** {meta['joint_note']}\n")
    search = [f"* tilt {t:g} deg: " + "; ".join(notes) for t, notes in meta.get("tilt_search", {}).items()]
    text += [
        "## Wave heights for the tilt levels\n",
        "\n".join(search) + "\n",
        "## Cases\n",
        markdown_tables(results),
        "\n## Targets (issue 4)\n",
        targets_markdown(checks),
        "\n## Anomaly case diagnosis\n",
        anomaly_diagnosis(results),
        "\n## Notes\n",
        notes_markdown(results),
    ]
    with atomic_open(path, "w") as fh:
        fh.write("\n".join(text))


def print_tables(results: Sequence[CaseResult], echo: Callable[[str], None] = print) -> None:
    """Plain-text case x method tables for F, vector, D, I."""
    methods = all_methods(results)
    for key, title, fmt in TABLE_METRICS:
        echo(f"\n{title}")
        echo(f"{'case':<28}" + "".join(f"{m:>20}" for m in methods))
        for r in results:
            cells = []
            for m in methods:
                row = r.rows.get(m, {"status": ""})
                cells.append(_fmt(fmt, row[key]) if row["status"] == "ok" else row["status"])
            echo(f"{r.case.name:<28}" + "".join(f"{c:>20}" for c in cells))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="max_duration_s of every survey (default: the scenario files' 1500 s)",
    )
    p.add_argument("--cases", default="", help="comma-separated case names (default: all)")
    p.add_argument("--methods", default=",".join(METHOD_FACTORIES), help="comma-separated methods")
    p.add_argument("--out", default=str(RESULTS_DIR), help="output folder")
    p.add_argument("--seed", type=int, default=None, help="scenario seed (default: the files' seed, 11)")
    args = p.parse_args(argv)
    cases = default_cases()
    if args.cases:
        want = [c.strip() for c in args.cases.split(",")]
        unknown = [w for w in want if w not in {c.name for c in cases}]
        if unknown:
            p.error(f"unknown case(s) {unknown}; known: {[c.name for c in cases]}")
        cases = [c for c in cases if c.name in want]
        if any(c.current_interference_nT > 0 for c in cases) and "baseline" not in want:
            cases.insert(0, default_cases()[0])  # its currents size the interference
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHOD_FACTORIES]
    if bad:
        p.error(f"unknown method(s) {bad}; known: {list(METHOD_FACTORIES)}")
    t0 = time.perf_counter()
    results, meta = run_matrix(cases, methods, args.duration, seed=args.seed)
    print_tables(results)
    checks = check_targets(results)
    print("\nTargets (issue 4)")
    for c in checks:
        print(f"  {'PASS' if c.passed else 'MISS'}  {c.target:<52} {c.case:<28} {c.measured}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    given = list(sys.argv[1:] if argv is None else argv)
    command = " ".join(["python benchmarks/calibration_matrix.py", *given])
    write_csv(out / "calibration_matrix.csv", results)
    write_markdown(out / "calibration_matrix.md", results, checks, meta, command)
    print(f"\nwrote {out / 'calibration_matrix.md'} and .csv in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
