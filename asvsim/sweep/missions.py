"""Missions of a sweep run the way `asvsim run` runs them, and their metrics.

:func:`run_missions` batches the missions on perfect navigation through
:func:`asvsim.mission.simulate.run_batch` and flies sensor-equipped ones with the EKF in the
loop; :func:`run_task` is the unit an executor runs (a failing mission is retried alone and
recorded with its error); :func:`batch_limit` caps a batch by the memory of its records.
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np

from asvsim.errors import SweepError
from asvsim.mission.metrics import tracking_metrics
from asvsim.mission.scenario import Scenario

RECORD_BUDGET_BYTES = 512 * 2**20  # cap on the record buffers of one batch (run_batch keeps every row)
THREADS_PER_TASK = 1
NAV_METRICS = ("nav_position_rmse_m", "nav_heading_rmse_deg")
NAVIGATION_MODES = ("scenario", "perfect")  # as `asvsim run` does it / true state, fully batched


def metric_names() -> tuple[str, ...]:
    """Names of the per-run metric columns: those of :func:`tracking_metrics`, then the
    navigation mode and its estimate errors (NaN on perfect navigation)."""
    dummy = {
        "t": np.zeros(2),
        "north": np.zeros(2),
        "east": np.zeros(2),
        "psi_e": np.zeros(2),
        "cross_track": np.zeros(2),
        "energy_J": np.zeros(2),
    }
    return (*tracking_metrics(dummy, 0, 0), "navigation", *NAV_METRICS)


def check_navigation_mode(
    navigation: str, error: type[Exception] = SweepError, flag: str = "--navigation"
) -> None:
    """Raise ``error`` ("FLAG 'x': allowed ...") unless ``navigation`` is in NAVIGATION_MODES."""
    if navigation not in NAVIGATION_MODES:
        raise error(f"{flag} {navigation!r}: allowed {', '.join(NAVIGATION_MODES)}")


def one_line_error(exc: BaseException) -> str:
    """``Type: message`` of an exception on one line (the error column of sweep.csv)."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def mission_metrics(track, nav_record=None) -> dict[str, Any]:
    """The tracking metrics `asvsim run` reports for a track (true pose against the leg).

    Raises FloatingPointError when the run diverged (non-finite state).
    """
    from asvsim.mission.metrics import true_tracking_errors

    cols = track.columns
    bad = [k for k, v in cols.items() if not np.all(np.isfinite(v))]
    if bad:
        t = cols["t"][np.flatnonzero(~np.isfinite(cols[bad[0]]))[0]]
        raise FloatingPointError(f"simulation diverged: non-finite {bad[0]} at t = {t:.2f} s")
    psi_e, cross = true_tracking_errors(
        cols["north"],
        cols["east"],
        cols["psi"],
        cols["psi_d"],
        cols["waypoint_index"],
        track.waypoints,
        track.start_m,
    )
    psi_e = np.radians(np.degrees(psi_e))  # as run_mission, via track.csv's heading_error_deg
    errors = {
        "t": cols["t"],
        "north": cols["north"],
        "east": cols["east"],
        "psi_e": psi_e,
        "cross_track": cross,
        "energy_J": cols["energy_J"],
    }
    m = tracking_metrics(errors, track.waypoints_reached, len(track.waypoints))
    if nav_record is not None:
        from asvsim.mission.navigation_loop import navigation_metrics

        m.update(navigation_metrics(nav_record))
        m["navigation"] = "ekf"
    else:
        m.update({name: float("nan") for name in NAV_METRICS})
        m["navigation"] = "perfect"
    m["completed"] = bool(track.completed)
    return m


def run_missions(scenarios: list[Scenario], seeds: list[int], navigation: str = "scenario") -> list[tuple]:
    """Simulate missions the way `asvsim run` does, batching those on perfect navigation.

    Parameters
    ----------
    scenarios, seeds : one scenario and seed per mission.
    navigation : str
        ``scenario``: sensor-equipped scenarios run guidance on the EKF estimate
        (:func:`asvsim.mission.navigation_loop.run_navigated`, one mission at a time), the
        others on the true state; ``perfect``: every mission on the true state.

    Returns
    -------
    list of (Track, NavigationRecord or None), in input order
    """
    from asvsim.mission.runner import uses_navigation
    from asvsim.mission.simulate import build_batch, run_batch

    check_navigation_mode(navigation)
    out: list[tuple | None] = [None] * len(scenarios)
    plain = []
    for i, (s, seed) in enumerate(zip(scenarios, seeds, strict=True)):
        if navigation == "scenario" and uses_navigation(s):
            from asvsim.mission.navigation_loop import run_navigated

            out[i] = run_navigated(s, seed)
        else:
            plain.append(i)
    if plain:
        tracks = run_batch(build_batch([scenarios[i] for i in plain], [seeds[i] for i in plain]))
        for i, t in zip(plain, tracks, strict=True):
            out[i] = (t, None)
    return out  # type: ignore[return-value]


def run_task(
    scenarios: list[Scenario],
    seeds: list[int],
    threads: int | None = THREADS_PER_TASK,
    navigation: str = "scenario",
) -> list[dict[str, Any]]:
    """Run several missions (batched where possible); a failing one is retried alone to isolate it.

    Parameters
    ----------
    scenarios, seeds : one scenario and seed per mission (scenarios share dt_s and record rate).
    threads : int or None
        numba threads for the kernel (1: the executor's processes are the parallelism;
        None: leave the setting alone).
    navigation : str
        See :func:`run_missions`.

    Returns
    -------
    list of dict
        Per mission: the metrics of :func:`mission_metrics` and ``error`` ("" when it ran).
    """
    if threads is not None:
        import numba

        with contextlib.suppress(ValueError):
            numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))

    def run(sc: list[Scenario], sd: list[int]) -> list[dict[str, Any]]:
        return [{**mission_metrics(t, rec), "error": ""} for t, rec in run_missions(sc, sd, navigation)]

    try:
        return run(scenarios, seeds)
    except Exception:  # noqa: BLE001 - isolate which mission fails, keep the others
        out = []
        for s, seed in zip(scenarios, seeds, strict=True):
            try:
                out.extend(run([s], [seed]))
            except Exception as exc:  # noqa: BLE001 - recorded in the error column
                out.append({"completed": False, "error": one_line_error(exc)})
        return out


def batch_limit(scenario: Scenario, budget_bytes: int = RECORD_BUDGET_BYTES) -> int:
    """Most missions of ``scenario`` one batch may hold within ``budget_bytes`` of records.

    :func:`~asvsim.mission.simulate.run_batch` sizes its record buffer for the scenario's
    max duration at its record rate (NR float64 columns per row), so a 4 h limit at 10 Hz
    is about 25 MB per mission.
    """
    from asvsim.mission.kernel import NR

    c = scenario.cfg["scenario"]
    rows = c["max_duration_s"] * c["record_rate_Hz"] + 2
    return max(1, int(budget_bytes // (rows * NR * 8)))
