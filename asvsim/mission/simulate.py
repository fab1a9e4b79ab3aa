"""Set up and run batches of missions through the closed-loop kernel.

:func:`build_batch` turns N scenarios (or one scenario N times with different seeds) into the
flat arrays of :mod:`asvsim.mission.kernel`; :func:`run_batch` steps them to completion in
chunks (so a progress bar can follow) and returns one :class:`Track` per vessel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from asvsim.control.laws import (
    NC,
    NK,
    control_params,
)
from asvsim.guidance.laws import (
    NG,
    NS,
    S_DONE,
    S_K,
    S_LE,
    S_LN,
    S_PE,
    S_PN,
    guidance_params,
)  # fmt: skip
from asvsim.mission.kernel import (
    NR,
    PARALLEL_MIN_VESSELS,
    RECORD_NAMES,
    run_closed_loop,
    run_closed_loop_parallel,
)
from asvsim.mission.scenario import Scenario
from asvsim.rng import stream
from asvsim.vessel.disturbances import NE, NW, draw_tables
from asvsim.vessel.layout import NX, X_E, X_N, X_PSI, X_U
from asvsim.vessel.pack import pack_vessel
from asvsim.vessel.params import KNOT_MPS, Coefficients, VesselParams, derive_coefficients

CHUNK_STEPS = 4000


@dataclass
class Track:
    """One vessel's recorded run.

    Attributes
    ----------
    columns : dict of str to ndarray
        Recorded kernel columns (names in :data:`asvsim.mission.kernel.RECORD_NAMES`, SI units).
    waypoints : (K, 2) plan in local north/east metres.
    vessel, coeffs : the craft.
    waves : wave components used (for roll/pitch).
    scenario : the scenario it came from.
    seed : the seed used.
    completed : whether the last waypoint was reached.
    waypoints_reached : count including the start waypoint.
    start_m : (2,) start position, local north/east metres (the first leg starts there).
    """

    columns: dict[str, np.ndarray]
    waypoints: np.ndarray
    vessel: VesselParams
    coeffs: Coefficients
    waves: np.ndarray
    scenario: Scenario
    seed: int
    completed: bool
    waypoints_reached: int
    start_m: np.ndarray


@dataclass
class Batch:
    """Kernel arrays for N vessels plus what is needed to turn records into tracks."""

    x: np.ndarray
    pv: np.ndarray
    gs: np.ndarray
    gp: np.ndarray
    cp: np.ndarray
    cs: np.ndarray
    wp: np.ndarray
    n_wp: np.ndarray
    sc: np.ndarray
    waves: np.ndarray
    gusts: np.ndarray
    current: np.ndarray
    nav: np.ndarray
    dt: float
    max_steps: int
    record_every: int
    scenarios: list
    seeds: list
    vessels: list
    coeffs: list
    wp_start: np.ndarray
    step: int = 0

    @property
    def n(self) -> int:
        """Number of vessels."""
        return self.x.shape[0]


def _pad(rows: list[np.ndarray], width: int) -> np.ndarray:
    k = max([len(r) for r in rows] + [0])
    out = np.zeros((len(rows), k, width))
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def build_batch(
    scenarios: list[Scenario], seeds: list[int] | None = None, vessel_indices: list[int] | None = None
) -> Batch:
    """Kernel arrays for a list of scenarios (one vessel each).

    Parameters
    ----------
    scenarios : list of Scenario
        All must share dt_s and record_rate_Hz (they are stepped together).
    seeds : list of int, optional
        Seed per vessel (default: each scenario's own seed).
    vessel_indices : list of int, optional
        Stream index per vessel (default 0 for all, so a vessel's randomness is that of the
        same scenario run alone).
    """
    n = len(scenarios)
    seeds = [s.seed for s in scenarios] if seeds is None else list(seeds)
    idx = [0] * n if vessel_indices is None else list(vessel_indices)
    dts = {s.cfg["scenario"]["dt_s"] for s in scenarios}
    rates = {s.cfg["scenario"]["record_rate_Hz"] for s in scenarios}
    if len(dts) != 1 or len(rates) != 1:
        raise ValueError("scenarios in one batch must share dt_s and record_rate_Hz")
    dt = dts.pop()
    record_every = max(1, round(1.0 / (rates.pop() * dt)))
    x = np.zeros((n, NX))
    gs, gp = np.zeros((n, NS)), np.zeros((n, NG))
    cp, cs = np.zeros((n, NC)), np.zeros((n, NK))
    wps, pvs, scs, waves, gusts, currents, vessels, coeffs = [], [], [], [], [], [], [], []
    starts = np.zeros((n, 2))
    max_steps = 0
    for i, s in enumerate(scenarios):
        vessel = s.vessel_params()
        co = derive_coefficients(vessel)
        pvs.append(pack_vessel(vessel, co))
        vessels.append(vessel)
        coeffs.append(co)
        sc, wv, gu, cu = draw_tables(s.environment(), vessel, co, stream(seeds[i], idx[i], "environment"))
        scs.append(sc), waves.append(wv), gusts.append(gu), currents.append(cu)
        wp = s.waypoints()
        m = s.cfg["mission"]
        if m["start"] == "first_waypoint":
            start, heading, k0 = wp[0], math.atan2(wp[1, 1] - wp[0, 1], wp[1, 0] - wp[0, 0]), 1
        else:
            start, heading, k0 = np.asarray(m["start_m"][0]), math.radians(m["start_heading_deg"]), 0
        x[i, X_N], x[i, X_E] = start
        x[i, X_PSI] = heading
        x[i, X_U] = s.cfg["vessel"]["start_speed_kn"] * KNOT_MPS
        gs[i, S_K] = k0
        gs[i, S_PN], gs[i, S_PE] = start
        starts[i] = start
        gs[i, S_LN], gs[i, S_LE] = start
        wps.append(wp)
        gp[i] = guidance_params(s.cfg["guidance"], s.speed_mps)
        cp[i] = control_params(s.cfg["control"], co.X_u, co.X_uu)
        max_steps = max(max_steps, int(math.ceil(s.cfg["scenario"]["max_duration_s"] / dt)))
    wp_arr = np.zeros((n, max(len(w) for w in wps), 2))
    for i, w in enumerate(wps):
        wp_arr[i, : len(w)] = w
    return Batch(
        x=x, pv=np.asarray(pvs), gs=gs, gp=gp, cp=cp, cs=cs, wp=wp_arr,
        n_wp=np.array([len(w) for w in wps], dtype=np.int64),
        sc=np.asarray(scs).reshape(n, NE), waves=_pad(waves, NW), gusts=_pad(gusts, 3),
        current=_pad(currents, 3), nav=np.zeros((n, 6)), dt=dt, max_steps=max_steps,
        record_every=record_every, scenarios=list(scenarios), seeds=seeds, vessels=vessels, coeffs=coeffs,
        wp_start=starts,
    )  # fmt: skip


def advance(
    batch: Batch,
    n_steps: int,
    rec: np.ndarray | None = None,
    n_rec: np.ndarray | None = None,
    use_nav: bool = False,
    stop_when_done: bool = True,
) -> int:
    """Step the batch ``n_steps`` steps in place; returns how many vessels are still running."""
    if rec is None:
        rec, n_rec, every = np.zeros((batch.n, 0, NR)), np.zeros(batch.n, np.int64), 0
    else:
        every = batch.record_every
    kernel = run_closed_loop_parallel if batch.n >= PARALLEL_MIN_VESSELS else run_closed_loop
    running = kernel(
        batch.x, batch.pv, batch.gs, batch.gp, batch.cp, batch.cs, batch.wp, batch.n_wp, batch.sc,
        batch.waves, batch.gusts, batch.current, batch.nav, use_nav, batch.step, batch.dt, n_steps,
        every, rec, n_rec, stop_when_done,
    )  # fmt: skip
    batch.step += n_steps
    return running


def run_batch(batch: Batch, progress: Callable[[int, int], None] | None = None) -> list[Track]:
    """Run every vessel of ``batch`` until all reach their last waypoint or max duration.

    Parameters
    ----------
    batch : Batch
    progress : callable(steps_done, steps_total), optional
        Called after each chunk (the CLI passes a tqdm update).
    """
    n_rows = batch.max_steps // batch.record_every + 2
    rec = np.zeros((batch.n, n_rows, NR))
    n_rec = np.zeros(batch.n, np.int64)
    while batch.step < batch.max_steps:
        steps = min(CHUNK_STEPS, batch.max_steps - batch.step)
        running = advance(batch, steps, rec, n_rec)
        if progress is not None:
            progress(batch.step, batch.max_steps)
        if running == 0:
            break
    return make_tracks(batch, rec, n_rec)


def make_tracks(batch: Batch, rec: np.ndarray, n_rec: np.ndarray) -> list[Track]:
    """One :class:`Track` per vessel from the kernel's record buffer."""
    tracks = []
    for i in range(batch.n):
        cols = {name: rec[i, : n_rec[i], j].copy() for j, name in enumerate(RECORD_NAMES)}
        done = bool(batch.gs[i, S_DONE] > 0)
        k = int(batch.gs[i, S_K])
        tracks.append(Track(
            columns=cols, waypoints=batch.wp[i, : batch.n_wp[i]].copy(), vessel=batch.vessels[i],
            coeffs=batch.coeffs[i], waves=batch.waves[i][np.any(batch.waves[i] != 0, axis=1)],
            scenario=batch.scenarios[i], seed=batch.seeds[i], completed=done,
            waypoints_reached=min(k, int(batch.n_wp[i])),
            start_m=batch.wp_start[i].copy(),
        ))  # fmt: skip
    return tracks


def simulate_track(scenario: Scenario, seed: int | None = None, progress=None) -> Track:
    """Run one scenario's vessel on the true state (a batch of one: :func:`build_batch` and
    :func:`run_batch`); the whole mission with sensors is :func:`asvsim.simulate`."""
    batch = build_batch([scenario], [scenario.seed if seed is None else seed])
    return run_batch(batch, progress)[0]
