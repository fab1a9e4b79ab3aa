"""The diurnal correction's target (issue #15): on a simulated survey with a 30 nT diurnal
variation and a base station, the F RMSE after correction is within 1.2x of the same survey
simulated without the variation.

The calm lawnmower (scenarios/calm_lawnmower.toml) is simulated twice with the same seed:
without a ``[world.diurnal]`` table and with one (30 nT, period one hour so it changes during
the 28-minute survey, north, plus 2 nT RMS pulsations). Each log is calibrated (affine, the
site's reference) and compared with the static truth (core + anomaly, the simulated variation
removed): uncorrected, corrected after the fit only, and corrected before and after it, with
the base's mean level and with its quiet level. Writes benchmarks/results/bench_diurnal.txt.

Run: PYTHONPATH=. .venv/bin/python benchmarks/bench_diurnal.py   (about 2 minutes)
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np

import asvsim
from asvsim.calibration.evaluate import evaluate
from asvsim.calibration.workflow import apply_calibration, static_truth

ROOT = Path(__file__).resolve().parents[1]
#: The variation of the test: 30 nT (the issue's figure), a one-hour period, maximum slope at
#: the start, north (the Sq variation is mostly horizontal), plus micro-pulsations.
DIURNAL = {"amplitude_nT": 30.0, "period_s": 3600.0, "phase_deg": -90.0, "pulsation_rms_nT": 2.0, "seed": 11}
TARGET_RATIO = 1.2


def main() -> None:
    t_start = time.perf_counter()
    base_scen = asvsim.Scenario.load(ROOT / "scenarios" / "calm_lawnmower.toml")
    r0 = asvsim.simulate(base_scen)
    r1 = asvsim.simulate(base_scen.with_overrides({"world.diurnal": DIURNAL}))
    ref = r0.truth.reference_ned_nT
    static = static_truth(r1.truth)
    bs = r1.base_station()
    quiet = np.array([np.median(bs[f"mag_{a}_nT"] - bs[f"diurnal_{a}_nT"]) for a in "ned"])
    cases = {
        "no variation": (r0, {}),
        "uncorrected": (r1, {}),
        "after the fit only, quiet level": (
            r1,
            dict(base_station=bs, base_level_nT=quiet, correct_before_fit=False),
        ),
        "before and after the fit, mean level": (r1, dict(base_station=bs)),
        "before and after the fit, quiet level": (r1, dict(base_station=bs, base_level_nT=quiet)),
    }
    rows = []
    for name, (res, kw) in cases.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cal = asvsim.calibrate(res.log, "affine", reference_ned=ref, **kw)
        out, _ = apply_calibration(cal, res.log)
        m = evaluate(out, (r0.truth if res is r0 else static).columns)
        rows.append((name, m["F_rmse_nT"], m["F_rmse_offset_removed_nT"]))
    plain = rows[0][1]
    dF = np.linalg.norm(r1.truth.field_ned_nT, axis=1) - np.linalg.norm(static.field_ned_nT, axis=1)
    lines = [
        "bench_diurnal: calm_lawnmower, affine calibration, F error against the static truth",
        f"variation: {DIURNAL}; in F: {np.ptp(dF):.1f} nT peak to peak, RMS {np.std(dF):.1f} nT",
        f"{'case':40s} {'F RMSE nT':>10s} {'ratio':>6s} {'offset removed nT':>18s}",
    ]
    lines += [f"{n:40s} {f:10.3f} {f / plain:6.2f} {o:18.3f}" for n, f, o in rows]
    best = rows[-1][1] / plain
    lines.append(f"target: corrected within {TARGET_RATIO}x of no variation: {best:.2f}x -> "
                 f"{'met' if best <= TARGET_RATIO else 'MISSED'}")  # fmt: skip
    lines.append(f"wall time {time.perf_counter() - t_start:.0f} s")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    out = ROOT / "benchmarks" / "results" / "bench_diurnal.txt"
    out.write_text(text)


if __name__ == "__main__":
    main()
