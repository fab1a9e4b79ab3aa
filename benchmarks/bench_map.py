"""Benchmark of the GP gridder against scikit-learn's GaussianProcessRegressor.

Cases (synthetic lawnmower surveys over Gaussian-bump anomalies, 1 nT sample noise):

1. lake-sized: ~6k samples over 500 m x 500 m, 2.5 m grid; asvsim's GP including
   hyperparameter learning (target < 10 s) and predictive std; the baselines for context.
2. sklearn GPR (RBF * constant + white noise, normalize_y, L-BFGS, no restarts) as the
   reference. On all 6k samples its O(n^3) fit with an (n, n, 3) gradient tensor takes many
   minutes and ~1 GB, so it runs on a random subsample of ``SKLEARN_N`` samples; asvsim's GP
   runs on the same subsample too, for a like-for-like ratio. Both run with one BLAS thread.
3. 1e5 samples over 2 km x 2 km, 5 m grid (target < 60 s).

Run: ``.venv/bin/python benchmarks/bench_map.py``. Prints wall and CPU times (wall time
depends on what else the host runs), RMSE against the truth in the mapped area, 95 %
coverage and the ratios.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from asvsim.mapping import GPGridder, LinearGridder, SplineGridder
from asvsim.mapping.gp import blas_threads
from asvsim.mapping.synthetic import lawnmower, random_bumps

NOISE_NT = 1.0
SKLEARN_N = 2000
PRED_CHUNK = 5000
#: CPU seconds of each run, keyed by the id of its model (wall time varies with host load).
CPU: dict = {}


def survey(size_m, spacing_m, step_m, n_bumps, seed):
    rng = np.random.default_rng(seed)
    xy, lid = lawnmower(size_m, size_m, spacing_m, step_m)
    field = random_bumps(
        rng, (0, size_m, 0, size_m), n_bumps=n_bumps, amplitude_nT=40.0, width_m=(30.0, 80.0)
    )
    y = field(xy) + NOISE_NT * rng.standard_normal(len(xy))
    return rng, xy, y, field, spacing_m


def grid(size_m, res_m, xy, spacing_m):
    g = np.arange(0.0, size_m + 1e-9, res_m)
    E, N = np.meshgrid(g, g)
    q = np.column_stack([E.ravel(), N.ravel()])
    inside = cKDTree(xy).query(q)[0] <= 0.5 * spacing_m
    return q[inside]


def score(mean, std, truth):
    e = mean - truth
    ok = np.isfinite(e)
    rmse = float(np.sqrt(np.mean(e[ok] ** 2)))
    cov = (
        float(np.mean(np.abs(e[ok]) <= 1.959964 * std[ok])) if np.all(np.isfinite(std[ok])) else float("nan")
    )
    return rmse, cov


def run_asvsim(xy, y, q, **kw):
    t, c = time.perf_counter(), time.process_time()
    g = GPGridder(**kw).fit(xy, y)
    m, s = g.predict(q, return_std=True)
    CPU[id(g)] = time.process_time() - c
    return time.perf_counter() - t, m, s, g


def run_sklearn(xy, y, q):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    t, c = time.perf_counter(), time.process_time()
    with blas_threads(1):  # the same BLAS setting as asvsim's GP (faster on shared 2-core hosts)
        out = _sklearn_fit_predict(xy, y, q, t, GaussianProcessRegressor, C, RBF, WhiteKernel)
    CPU[id(out[3])] = time.process_time() - c
    return out


def _sklearn_fit_predict(xy, y, q, t, GaussianProcessRegressor, C, RBF, WhiteKernel):
    k = C(1.0, (1e-3, 1e3)) * RBF(50.0, (1.0, 1e4)) + WhiteKernel(0.1, (1e-6, 10.0))
    gpr = GaussianProcessRegressor(k, normalize_y=True, n_restarts_optimizer=0, random_state=0).fit(xy, y)
    ms, ss = [], []
    for a in range(0, len(q), PRED_CHUNK):
        m, s = gpr.predict(q[a : a + PRED_CHUNK], return_std=True)
        ms.append(m)
        ss.append(s)
    # sklearn's std includes the white-noise kernel; remove it to compare the latent field
    noise = gpr.kernel_.k2.noise_level * np.var(y)
    s = np.sqrt(np.maximum(np.concatenate(ss) ** 2 - noise, 0.0))
    return time.perf_counter() - t, np.concatenate(ms), s, gpr


def line(name, dt, rmse, cov, extra="", cpu=None):
    c = f"(cpu {cpu:6.2f} s)" if cpu is not None else " " * 14
    print(f"  {name:<34s} {dt:8.2f} s {c}  RMSE {rmse:7.3f} nT   95% cov {cov:6.3f}  {extra}")


def main() -> None:
    print("case 1: lake-sized survey")
    rng, xy, y, field, sp = survey(500.0, 25.0, 1.75, 20, 1)
    q = grid(500.0, 2.5, xy, sp)
    truth = field(q)
    print(f"  {len(xy)} samples, {len(q)} grid cells in the mapped area")
    dt_gp, m, s, g = run_asvsim(xy, y, q)
    r_gp, c_gp = score(m, s, truth)
    line(
        "asvsim GP (all samples)",
        dt_gp,
        r_gp,
        c_gp,
        f"l={g.length_scale_m_:.1f} m s={g.signal_std_nT_:.1f} "
        f"noise={g.noise_std_nT_:.2f} {g.scheme_}, "
        f"{g.n_train_} thinned",
        CPU[id(g)],
    )
    for name, cls in (("linear (griddata)", LinearGridder), ("thin-plate spline", SplineGridder)):
        t = time.perf_counter()
        mb = cls().fit(xy, y).predict(q)
        rb, _ = score(mb, np.full_like(mb, np.nan), truth)
        line(name, time.perf_counter() - t, rb, float("nan"))

    sub = np.sort(rng.choice(len(xy), SKLEARN_N, replace=False))
    dt_sk, msk, ssk, gpr = run_sklearn(xy[sub], y[sub], q)
    r_sk, c_sk = score(msk, ssk, truth)
    line(f"sklearn GPR ({SKLEARN_N} subsample)", dt_sk, r_sk, c_sk, str(gpr.kernel_), CPU[id(gpr)])
    dt_gs, mgs, sgs, _g = run_asvsim(xy[sub], y[sub], q)
    r_gs, c_gs = score(mgs, sgs, truth)
    line(f"asvsim GP ({SKLEARN_N} subsample)", dt_gs, r_gs, c_gs, "", CPU[id(_g)])
    print(
        f"  ratio sklearn/asvsim time on the same subsample: {dt_sk / dt_gs:6.1f}x; "
        f"RMSE ratio asvsim/sklearn {r_gs / r_sk:5.2f}"
    )
    print(
        f"  asvsim on all {len(xy)} samples vs sklearn on {SKLEARN_N}: "
        f"time {dt_sk / dt_gp:5.1f}x faster, "
        f"RMSE {r_gp / r_sk:5.2f} of sklearn's"
    )
    print(
        f"  target < 10 s for the lake-sized map: "
        f"{'PASS' if dt_gp < 10 else 'FAIL'} ({dt_gp:.2f} s wall, {CPU[id(g)]:.2f} s cpu)"
    )

    print("case 3: 1e5 samples")
    rng, xy, y, field, sp = survey(2000.0, 20.0, 2.02, 120, 2)
    q = grid(2000.0, 5.0, xy, sp)
    truth = field(q)
    print(f"  {len(xy)} samples, {len(q)} grid cells in the mapped area")
    dt, m, s, g = run_asvsim(xy, y, q)
    r, c = score(m, s, truth)
    line(
        "asvsim GP",
        dt,
        r,
        c,
        f"{g.scheme_}: {g.n_tiles_} tiles, {g.n_train_} thinned, {g.n_capped_tiles_} capped",
        CPU[id(g)],
    )
    print(
        f"  target < 60 s for 1e5 samples: {'PASS' if dt < 60 else 'FAIL'} "
        f"({dt:.2f} s wall, {CPU[id(g)]:.2f} s cpu)"
    )


if __name__ == "__main__":
    main()
