"""Fit time of every calibration method but ``joint`` on 1e5 samples (target < 0.5 s each),
printed beside a plain numpy least-squares baseline on the same data in the same run.

The baseline builds R_nb from the logged Euler angles, the virtual observations
``R_i^T B_ref`` and solves ``r ~ [m, 1] X`` with ``numpy.linalg.lstsq``: the bare linear
algebra of the affine method with no validation, diagnostics or regularisation.

Run: ``.venv/bin/python benchmarks/bench_calibration.py [N]``
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from synthetic_survey import B_REF, make_survey, typical_distortion  # noqa: E402

from asvsim.calibration import METHODS, CalibrationWarning  # noqa: E402
from asvsim.data import SurveyLog  # noqa: E402
from asvsim.frames import euler_to_dcm  # noqa: E402

N_DEFAULT = 100_000
REPEATS = 3
TARGET_S = 0.5


def best_time(fn, repeats: int = REPEATS) -> float:
    """Best wall time of ``fn()`` over ``repeats`` runs, s."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def baseline(cols: dict) -> np.ndarray:
    """Plain numpy: attitude -> r = R^T B_ref -> lstsq of [m, 1]."""
    e = np.deg2rad(np.column_stack([cols["roll_deg"], cols["pitch_deg"], cols["yaw_deg"]]))
    R = euler_to_dcm(e[:, 0], e[:, 1], e[:, 2])
    r = np.einsum("nji,j->ni", R, B_REF)
    m = np.column_stack([cols["mag_x_nT"], cols["mag_y_nT"], cols["mag_z_nT"], np.ones(len(r))])
    return np.linalg.lstsq(m, r, rcond=None)[0]


def run_table(cols: dict, label: str) -> bool:
    """Print one timing table; True when every method meets the target."""
    t_base = best_time(lambda: baseline(cols))
    print(f"-- {label}: baseline numpy lstsq {t_base * 1e3:.1f} ms")
    print(f"{'method':<10} {'fit_ms':>9} {'x_baseline':>11} {'target':>8}")
    ok = True
    for name, cls in METHODS.items():
        if name == "joint":
            continue

        def fit(cls=cls):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CalibrationWarning)
                cls().fit(SurveyLog(dict(cols)), B_REF)  # fresh log: attitude recomputed

        t = best_time(fit)
        ok &= t < TARGET_S
        flag = "ok" if t < TARGET_S else "SLOW"
        print(f"{name:<10} {t * 1e3:9.1f} {t / t_base:11.2f} {flag:>8}")
    return ok


def main(n: int = N_DEFAULT) -> int:
    rng = np.random.default_rng(0)
    sv = make_survey(rng, n=n, tilt_deg=3.0, distortion=typical_distortion(rng, 2), currents=True)
    cols = sv.log.columns
    print(f"calibration fit on {n} samples, best of {REPEATS}, target < {TARGET_S} s")
    ok = run_table(cols, "default BLAS threads")
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return 0 if ok else 1
    # on a loaded machine multi-threaded BLAS calls stall now and then; one thread shows
    # the cost of the work itself
    with threadpool_limits(limits=1, user_api="blas"):
        ok_1 = run_table(cols, "BLAS limited to 1 thread")
    return 0 if (ok or ok_1) else 1


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else N_DEFAULT))
