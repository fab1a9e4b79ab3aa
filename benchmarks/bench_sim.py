"""Closed-loop simulation speed: N=1 steps/s, N=1024 vessel-steps/s, jangseong_5 wall time.

The baseline, measured in the same run, is the same 3-DOF model and RK4 step written with
numpy and vectorised over the batch axis (what the simulator would be without the numba
kernel; it does not even include guidance and control). Targets on 2 cores: N=1 >= 40,000
closed-loop steps/s, N=1024 >= 1,000,000 vessel-steps/s, jangseong_5 < 1 s.

Run: .venv/bin/python benchmarks/bench_sim.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from asvsim.mission.runner import run_mission
from asvsim.mission.scenario import Scenario
from asvsim.mission.simulate import advance, build_batch
from asvsim.vessel import layout as L

ROOT = Path(__file__).resolve().parents[1]


def numpy_rk4_steps_per_s(pv: np.ndarray, n: int, steps: int, dt: float = 0.05) -> float:
    """Baseline: the model's surge/sway/yaw RK4 in numpy over (n, 6) arrays, thrust as forces."""
    m, xud, yvd, yrd = pv[L.P_M], pv[L.P_XUD], pv[L.P_YVD], pv[L.P_YRD]
    Minv = pv[L.P_MI00 : L.P_MI22 + 1].reshape(3, 3)
    x = np.zeros((n, 6))
    x[:, 3] = 0.5
    tau = np.tile([20.0, 0.0, 5.0], (n, 1))

    def f(s):
        psi, u, v, r = s[:, 2], s[:, 3], s[:, 4], s[:, 5]
        c, si = np.cos(psi), np.sin(psi)
        C = np.stack(
            [
                -m * r * v + (yvd * v + yrd * r) * r,
                m * r * u - xud * u * r,
                (-yvd * v - yrd * r) * u + xud * u * v,
            ],
            1,
        )
        D = -np.stack(
            [
                pv[L.P_XU] * u + pv[L.P_XUU] * np.abs(u) * u,
                pv[L.P_YV] * v + pv[L.P_YR] * r + pv[L.P_YVV] * np.abs(v) * v,
                pv[L.P_NV] * v + pv[L.P_NR] * r + pv[L.P_NRR] * np.abs(r) * r,
            ],
            1,
        )
        nud = (tau - C - D) @ Minv.T
        return np.concatenate([np.stack([c * u - si * v, si * u + c * v, r], 1), nud], 1)

    t0 = time.perf_counter()
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return n * steps / (time.perf_counter() - t0)


def kernel_steps_per_s(scenario: Scenario, n: int, steps: int) -> float:
    """Closed-loop (guidance + control + dynamics) vessel-steps per second of the kernel."""
    batch = build_batch([scenario] * n, list(range(n)))
    advance(batch, 10, stop_when_done=False)  # compile / warm up
    t0 = time.perf_counter()
    advance(batch, steps, stop_when_done=False)
    return n * steps / (time.perf_counter() - t0)


def vessel_only(scenario: Scenario) -> Scenario:
    """The scenario without its magnetic world and sensors: the vessel loop on true state."""
    raw = {k: v for k, v in scenario.raw.items() if k not in ("world", "sensors", "navigation")}
    return Scenario.from_dict(raw, scenario.base_dir, scenario.where)


def main() -> None:
    calm = Scenario.load(ROOT / "scenarios" / "calm_lawnmower.toml").with_overrides(
        {"scenario.max_duration_s": 1e5}
    )
    pv = build_batch([calm]).pv[0]
    n1 = kernel_steps_per_s(calm, 1, 200_000)
    base1 = numpy_rk4_steps_per_s(pv, 1, 5_000)
    nb = kernel_steps_per_s(calm, 1024, 2_000)
    baseb = numpy_rk4_steps_per_s(pv, 1024, 300)
    j5 = vessel_only(Scenario.load(ROOT / "scenarios" / "jangseong_5.toml"))
    run_mission(j5)  # warm
    t0 = time.perf_counter()
    res = run_mission(j5)
    wall = time.perf_counter() - t0
    print(
        f"N=1     closed-loop steps/s      {n1:12,.0f}  (numpy RK4 baseline {base1:10,.0f}; "
        f"ratio {n1 / base1:6.1f}x; target 40,000)"
    )
    print(
        f"N=1024  vessel-steps/s           {nb:12,.0f}  (numpy RK4 baseline {baseb:10,.0f}; "
        f"ratio {nb / baseb:6.1f}x; target 1,000,000)"
    )
    print(
        f"jangseong_5 vessel loop wall time (run + attitude, no I/O) {wall:.3f} s for "
        f"{res.metrics['duration_s']:.0f} s "
        f"simulated ({res.metrics['duration_s'] / wall:,.0f}x real time; target < 1 s)"
    )


if __name__ == "__main__":
    main()
