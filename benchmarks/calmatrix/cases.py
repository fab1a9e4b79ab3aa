"""Cases of the calibration matrix and the surveys that realise them: the case levels, the
scenario overrides of a case, the wave height for a tilt level, the anomaly dipole for a peak,
the current coefficients for an interference level."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.calibration.diagnostics import motion_summary
from asvsim.mission.runner import run_mission
from asvsim.mission.scenario import Scenario
from asvsim.mission.survey import Survey, sensor_models
from calmatrix import ROOT

SCENARIO_DIR = ROOT / "scenarios"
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
    r = run_mission(scenario)
    return Survey(r.log, r.truth, r.world, r.sensor_down_m)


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
