"""jangseong_5 with every sensor and the EKF in the loop, beside the vessel-only loop.

Prints the wall time of the full chain (dynamics with guidance on the EKF estimate, the
filter, the magnetometer/FOG/GNSS survey) and its split, next to the vessel-only loop of
bench_sim.py measured in the same run. Target: full chain under 3 s.

Run: .venv/bin/python benchmarks/bench_survey.py
"""

from __future__ import annotations

import time
from pathlib import Path

from bench_sim import vessel_only

from asvsim.mission.navigation_loop import run_navigated
from asvsim.mission.runner import run_mission, track_table
from asvsim.mission.scenario import Scenario
from asvsim.mission.survey import build_survey

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    j5 = Scenario.load(ROOT / "scenarios" / "jangseong_5.toml")
    bare = vessel_only(j5)
    run_mission(bare)
    run_mission(j5)  # compile and warm both paths
    t0 = time.perf_counter()
    run_mission(bare)
    t_bare = time.perf_counter() - t0
    t0 = time.perf_counter()
    track, nav = run_navigated(j5, j5.seed)
    t1 = time.perf_counter()
    table = track_table(j5, track)
    t2 = time.perf_counter()
    survey = build_survey(j5, table, j5.seed)
    t3 = time.perf_counter()
    total = t3 - t0
    print(
        f"jangseong_5 full chain (EKF in the loop + sensors) {total:.3f} s  (target < 3 s); "
        f"vessel-only loop {t_bare:.3f} s; ratio {total / t_bare:.1f}x"
    )
    print(
        f"  dynamics+guidance+control {nav.timing_s['dynamics_s']:.3f} s, "
        f"filter {nav.timing_s['filter_s']:.3f} s, "
        f"loop overhead {t1 - t0 - sum(nav.timing_s.values()):.3f} s, attitude/track table {t2 - t1:.3f} s, "
        f"sensors and world field {t3 - t2:.3f} s ({len(survey.log['time_s'])} magnetometer samples)"
    )


if __name__ == "__main__":
    main()
