"""The WaypointTracking step kernel, batched over N environments (numba).

The agent's (port, starboard) thruster commands are held over one control period
(:func:`asvsim.envs.dynamics.advance_period`); then the missions' waypoint manager
(:func:`asvsim.guidance.laws.guidance_tick`) switches legs and gives the desired heading and
the cross-track error, from which the reward and the observation are formed. Row i reads
and writes only row i of every array.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from asvsim.envs._base import clip
from asvsim.envs.dynamics import advance_period
from asvsim.guidance.laws import S_CT, S_DONE, S_K, S_PE, S_PN, S_PSI_D, guidance_tick, wrap
from asvsim.jit import kernel
from asvsim.vessel.layout import NX, X_CP, X_CS, X_E, X_EJ, X_N, X_PSI, X_R, X_U, X_V

# tracking parameter row
(TP_DT, TP_NSUB, TP_TLIMIT, TP_CT_SCALE, TP_CT_MAX, TP_LEG_SCALE, TP_W_PROGRESS, TP_W_CT, TP_W_PSI,
 TP_W_ENERGY, TP_ENERGY_SCALE, TP_U_SCALE, TP_V_SCALE, TP_R_SCALE, TP_DIST_SCALE) = range(15)  # fmt: skip
NTP = 15
# per-environment state row
(TS_T, TS_TERM, TS_STEPS, TS_S, TS_R_PROGRESS, TS_R_CT, TS_R_PSI, TS_R_ENERGY, TS_CT, TS_PSI_E,
 TS_DIST) = range(11)  # fmt: skip
NTS = 11
# termination codes
TERM_NONE, TERM_COMPLETED, TERM_LOST = 0, 1, 2
# observation layout
(O_U, O_V, O_R, O_SIN_PSI_E, O_COS_PSI_E, O_SIN_PATH, O_COS_PATH, O_CT, O_DIST, O_SIN_NEXT, O_COS_NEXT,
 O_LEFT, O_CP, O_CS, O_TIME) = range(15)  # fmt: skip
N_OBS = 15


@kernel
def path_coordinate(i, x, gs, wp, n_wp, cum):
    """Distance along the plan (m): completed legs plus the projection on the current leg."""
    k = int(gs[i, S_K])
    if k >= n_wp[i] or gs[i, S_DONE] > 0.0:
        return cum[i, n_wp[i] - 1]
    pn, pe = gs[i, S_PN], gs[i, S_PE]
    dn, de = wp[i, k, 0] - pn, wp[i, k, 1] - pe
    length = math.hypot(dn, de)
    if length == 0.0:
        return cum[i, k]
    proj = ((x[i, X_N] - pn) * dn + (x[i, X_E] - pe) * de) / length
    return cum[i, k - 1] + clip(proj, 0.0, length)


@kernel
def observe_row(i, x, gs, wp, n_wp, ts, tp, obs):
    """Write environment i's observation row (layout O_*)."""
    o = obs[i]
    xi = x[i]
    psi = xi[X_PSI]
    o[O_U] = clip(xi[X_U] / tp[TP_U_SCALE], -1.0, 1.0)
    o[O_V] = clip(xi[X_V] / tp[TP_V_SCALE], -1.0, 1.0)
    o[O_R] = clip(xi[X_R] / tp[TP_R_SCALE], -1.0, 1.0)
    o[O_SIN_PSI_E] = math.sin(ts[i, TS_PSI_E])
    o[O_COS_PSI_E] = math.cos(ts[i, TS_PSI_E])
    k = min(int(gs[i, S_K]), n_wp[i] - 1)
    alpha = math.atan2(wp[i, k, 1] - gs[i, S_PE], wp[i, k, 0] - gs[i, S_PN])
    o[O_SIN_PATH] = math.sin(alpha - psi)
    o[O_COS_PATH] = math.cos(alpha - psi)
    o[O_CT] = clip(ts[i, TS_CT] / tp[TP_CT_SCALE], -1.0, 1.0)
    o[O_DIST] = clip(ts[i, TS_DIST] / tp[TP_DIST_SCALE], 0.0, 1.0)
    if k + 1 < n_wp[i]:
        nxt = math.atan2(wp[i, k + 1, 1] - wp[i, k, 1], wp[i, k + 1, 0] - wp[i, k, 0])
        o[O_SIN_NEXT] = math.sin(nxt - psi)
        o[O_COS_NEXT] = math.cos(nxt - psi)
    else:
        o[O_SIN_NEXT] = 0.0
        o[O_COS_NEXT] = 0.0
    o[O_LEFT] = clip((n_wp[i] - gs[i, S_K]) / max(n_wp[i] - 1, 1), 0.0, 1.0)
    o[O_CP] = clip(xi[X_CP], -1.0, 1.0)
    o[O_CS] = clip(xi[X_CS], -1.0, 1.0)
    o[O_TIME] = clip(1.0 - ts[i, TS_T] / tp[TP_TLIMIT], 0.0, 1.0)


@kernel
def guide_row(i, x, gs, gp, wp, n_wp, ts, period):
    """Run the waypoint manager at vessel i's position; store its errors in ``ts``."""
    xi = x[i]
    guidance_tick(gs[i], gp[i], wp[i], n_wp[i], xi[X_N], xi[X_E], xi[X_PSI], period)
    k = int(gs[i, S_K])
    if gs[i, S_DONE] == 0.0:
        ts[i, TS_CT] = gs[i, S_CT]
        ts[i, TS_PSI_E] = wrap(gs[i, S_PSI_D] - xi[X_PSI])
        ts[i, TS_DIST] = math.hypot(wp[i, k, 0] - xi[X_N], wp[i, k, 1] - xi[X_E])
    else:
        ts[i, TS_CT] = 0.0
        ts[i, TS_PSI_E] = 0.0
        ts[i, TS_DIST] = 0.0


@kernel
def step_row(
    i,
    act,
    x,
    pv,
    cp,
    cs,
    gs,
    gp,
    wp,
    n_wp,
    cum,
    sc,
    waves,
    gusts,
    current,
    ts,
    tp,
    obs,
    rew,
    term,
    trunc,
    k4,
    tmp,
):
    """Advance environment i by one control period under thruster commands ``act[i]``."""
    xi = x[i]
    dt = tp[TP_DT]
    n_sub = int(tp[TP_NSUB])
    period = dt * n_sub
    e0 = xi[X_EJ]
    s0 = ts[i, TS_S]
    ts[i, TS_T] = advance_period(
        xi,
        pv[i],
        cp[i],
        cs[i],
        sc[i],
        waves[i],
        gusts[i],
        current[i],
        ts[i, TS_T],
        dt,
        n_sub,
        False,
        0.0,
        0.0,
        act[i, 0],
        act[i, 1],
        k4,
        tmp,
    )
    guide_row(i, x, gs, gp, wp, n_wp, ts, period)
    s1 = path_coordinate(i, x, gs, wp, n_wp, cum)
    ts[i, TS_S] = s1
    r_prog = tp[TP_W_PROGRESS] * (s1 - s0) / tp[TP_LEG_SCALE]
    r_ct = -tp[TP_W_CT] * min(abs(ts[i, TS_CT]) / tp[TP_CT_SCALE], 1.0)
    r_psi = -tp[TP_W_PSI] * abs(ts[i, TS_PSI_E]) / math.pi
    r_energy = -tp[TP_W_ENERGY] * (xi[X_EJ] - e0) / tp[TP_ENERGY_SCALE]
    ts[i, TS_R_PROGRESS], ts[i, TS_R_CT], ts[i, TS_R_PSI], ts[i, TS_R_ENERGY] = r_prog, r_ct, r_psi, r_energy
    rew[i] = r_prog + r_ct + r_psi + r_energy
    code = TERM_NONE
    if gs[i, S_DONE] > 0.0:
        code = TERM_COMPLETED
    elif abs(ts[i, TS_CT]) > tp[TP_CT_MAX]:
        code = TERM_LOST
    ts[i, TS_TERM] = code
    ts[i, TS_STEPS] += 1.0
    term[i] = code != TERM_NONE
    trunc[i] = code == TERM_NONE and ts[i, TS_T] >= tp[TP_TLIMIT] - 0.5 * dt
    observe_row(i, x, gs, wp, n_wp, ts, tp, obs)


@njit(cache=True)
def step_serial(
    active,
    act,
    x,
    pv,
    cp,
    cs,
    gs,
    gp,
    wp,
    n_wp,
    cum,
    sc,
    waves,
    gusts,
    current,
    ts,
    tp,
    obs,
    rew,
    term,
    trunc,
):
    """Step every active row, one after another."""
    k4 = np.empty((4, NX))
    tmp = np.empty(NX)
    for i in range(x.shape[0]):
        if active[i]:
            step_row(
                i,
                act,
                x,
                pv,
                cp,
                cs,
                gs,
                gp,
                wp,
                n_wp,
                cum,
                sc,
                waves,
                gusts,
                current,
                ts,
                tp,
                obs,
                rew,
                term,
                trunc,
                k4,
                tmp,
            )


@njit(cache=True, parallel=True)
def step_parallel(
    active,
    act,
    x,
    pv,
    cp,
    cs,
    gs,
    gp,
    wp,
    n_wp,
    cum,
    sc,
    waves,
    gusts,
    current,
    ts,
    tp,
    obs,
    rew,
    term,
    trunc,
    n_chunks,
):
    """Step every active row; ``n_chunks`` contiguous blocks of rows are spread over threads."""
    n = x.shape[0]
    for c in prange(n_chunks):
        k4 = np.empty((4, NX))
        tmp = np.empty(NX)
        for i in range(c * n // n_chunks, (c + 1) * n // n_chunks):
            if active[i]:
                step_row(
                    i,
                    act,
                    x,
                    pv,
                    cp,
                    cs,
                    gs,
                    gp,
                    wp,
                    n_wp,
                    cum,
                    sc,
                    waves,
                    gusts,
                    current,
                    ts,
                    tp,
                    obs,
                    rew,
                    term,
                    trunc,
                    k4,
                    tmp,
                )


@njit(cache=True)
def start_rows(rows, x, gs, gp, wp, n_wp, cum, ts, tp, obs):
    """After a reset of ``rows``: first guidance tick, path coordinate and observation."""
    for i in rows:
        guide_row(i, x, gs, gp, wp, n_wp, ts, tp[TP_DT] * tp[TP_NSUB])
        ts[i, TS_S] = path_coordinate(i, x, gs, wp, n_wp, cum)
        observe_row(i, x, gs, wp, n_wp, ts, tp, obs)
