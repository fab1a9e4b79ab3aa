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

This file is the command line; the matrix lives in the package benchmarks/calmatrix/ (cases
and surveys, floors, runner, targets, tables), whose names are importable from here too.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from calmatrix import ROOT  # noqa: E402
from calmatrix.cases import (  # noqa: E402, F401 - the matrix's names, importable from here
    ANOMALY_PEAK_NT,
    BASELINE_HEADING_NOISE_DEG,
    BASELINE_MISALIGNMENT_DEG,
    BASELINE_TILT_DEG,
    CURRENT_INTERFERENCE_NT,
    CURRENT_PATTERN_NT_PER_A,
    FULL_SCENARIO,
    HALF_SCENARIO,
    HEADING_NOISE_LEVELS_DEG,
    MISALIGNMENT_LEVELS_DEG,
    SCENARIO_DIR,
    SENSOR_NOISE_NT,
    TILT_LEVELS_DEG,
    TILT_SEARCH_ITERATIONS,
    Case,
    build_scenario,
    current_coeffs_for,
    default_cases,
    dipole_for_peak,
    interference_rms,
    load_base,
    misalignment_rotvec_deg,
    sensor_overrides,
    simulate,
    survey_motion,
    wave_height_for_tilt,
    wave_heights_for_tilts,
)
from calmatrix.floors import attitude_error_ms, noise_floors  # noqa: E402, F401
from calmatrix.runner import (  # noqa: E402, F401
    DIAGNOSTIC_METHODS,
    METHOD_FACTORIES,
    METRIC_KEYS,
    CaseResult,
    OracleFCalibrator,
    make_calibrator,
    run_case,
    run_matrix,
    run_method,
)
from calmatrix.tables import markdown_tables, print_tables, write_csv, write_markdown  # noqa: E402, F401
from calmatrix.targets import TargetCheck, check_targets  # noqa: E402, F401

RESULTS_DIR = ROOT / "benchmarks" / "results"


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
