"""The SurveyPlanning step kernel, batched over N environments (numba).

One call advances every active environment by one action: for each control period of the
action (one for the heading/speed and thrust modes, up to ``SP_WP_PERIODS`` for a waypoint
macro-step) it integrates the vessel (:func:`asvsim.envs.dynamics.advance_period`), takes one
calibrated field sample at the sensor (truth grid interpolated bilinearly plus white noise),
updates the map estimate locally (:func:`asvsim.envs.mapfilter.local_update`) and checks
termination; then it writes reward components and the observation. Environment i reads and
writes only row i of every array, so the batched call equals N single calls; the serial and
parallel drivers run the same row function.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from asvsim.envs._base import clip
from asvsim.envs.dynamics import advance_period
from asvsim.envs.mapfilter import bilinear, local_update, point_in_polygon, write_patch
from asvsim.envs.noise import normal_at
from asvsim.guidance.laws import G_SPEED, S_DIST, S_DONE, S_K, S_LE, S_LN, S_PE, S_PN, S_YINT, guidance_tick
from asvsim.jit import kernel
from asvsim.vessel.layout import NX, X_E, X_EJ, X_N, X_PSI, X_R, X_U, X_V

# survey parameter row (shared by all rows of a batch)
(SP_DT, SP_NSUB, SP_MODE, SP_UMAX, SP_N0, SP_E0, SP_N1, SP_E1, SP_CELL, SP_PRIOR_VAR, SP_NOISE_STD,
 SP_CORR, SP_FOOT, SP_RHO_MIN, SP_EBUDGET, SP_TLIMIT, SP_W_INFO, SP_W_ERR, SP_W_ENERGY, SP_SCALE,
 SP_HALF, SP_NWATER, SP_WP_PERIODS, SP_MEAN_CLIP, SP_U_SCALE, SP_V_SCALE, SP_R_SCALE,
 SP_Z_CLIP) = range(28)  # fmt: skip
NSP = 28
# per-environment state row
(SS_T, SS_Z, SS_PN, SS_PE, SS_GRAD, SS_VAR, SS_SE, SS_COUNT, SS_TERM, SS_STEPS, SS_R_INFO,
 SS_R_ERR, SS_R_ENERGY, SS_PERIODS, SS_TN, SS_TE) = range(16)  # fmt: skip
NSS = 16
# action modes
MODE_HEADING_SPEED, MODE_THRUST, MODE_WAYPOINT = 0, 1, 2
# termination codes
TERM_NONE, TERM_LEFT_AREA, TERM_GROUNDED, TERM_BATTERY = 0, 1, 2, 3
# observation layout (then the mean patch, then the std patch)
(O_U, O_V, O_R, O_SIN, O_COS, O_N, O_E, O_Z, O_GRAD, O_ENERGY, O_TIME) = range(11)
N_STATE_OBS = 11
GRAD_EPS_M = 1e-6


@kernel(inline="always")
def sample_row(i, x, mean, var, truth, water, keys, ss, sp, rho_e):
    """Take one calibrated sample at vessel i's position and update its map (in place)."""
    pn, pe = x[i, X_N], x[i, X_E]
    n0, e0, cell = sp[SP_N0], sp[SP_E0], sp[SP_CELL]
    noise = sp[SP_NOISE_STD] * normal_at(keys[i], np.uint64(ss[i, SS_COUNT]))
    ss[i, SS_COUNT] += 1.0
    z = bilinear(truth[i], n0, e0, cell, pn, pe) + noise
    d = math.hypot(pn - ss[i, SS_PN], pe - ss[i, SS_PE])
    ss[i, SS_GRAD] = (z - ss[i, SS_Z]) / d if d > GRAD_EPS_M else 0.0
    ss[i, SS_Z] = z
    ss[i, SS_PN], ss[i, SS_PE] = pn, pe
    d_var, d_se = local_update(
        mean[i],
        var[i],
        truth[i],
        water,
        n0,
        e0,
        cell,
        pn,
        pe,
        z,
        sp[SP_NOISE_STD] ** 2,
        sp[SP_PRIOR_VAR],
        sp[SP_CORR],
        int(sp[SP_FOOT]),
        sp[SP_RHO_MIN],
        rho_e,
    )
    ss[i, SS_VAR] += d_var
    ss[i, SS_SE] += d_se
    return d_var, d_se


@kernel
def termination_row(i, x, poly, n_poly, sp):
    """Termination code of vessel i's current state (see TERM_*)."""
    pn, pe = x[i, X_N], x[i, X_E]
    if pn < sp[SP_N0] or pn > sp[SP_N1] or pe < sp[SP_E0] or pe > sp[SP_E1]:
        return TERM_LEFT_AREA
    if n_poly > 0 and not point_in_polygon(pn, pe, poly, n_poly):
        return TERM_GROUNDED
    if x[i, X_EJ] >= sp[SP_EBUDGET]:
        return TERM_BATTERY
    return TERM_NONE


@kernel(inline="always")
def observe_row(i, x, mean, var, water, ss, sp, obs):
    """Write environment i's observation row (layout O_* then the two patches)."""
    o = obs[i]
    xi = x[i]
    o[O_U] = clip(xi[X_U] / sp[SP_U_SCALE], -1.0, 1.0)
    o[O_V] = clip(xi[X_V] / sp[SP_V_SCALE], -1.0, 1.0)
    o[O_R] = clip(xi[X_R] / sp[SP_R_SCALE], -1.0, 1.0)
    o[O_SIN] = math.sin(xi[X_PSI])
    o[O_COS] = math.cos(xi[X_PSI])
    o[O_N] = clip(2.0 * (xi[X_N] - sp[SP_N0]) / (sp[SP_N1] - sp[SP_N0]) - 1.0, -1.0, 1.0)
    o[O_E] = clip(2.0 * (xi[X_E] - sp[SP_E0]) / (sp[SP_E1] - sp[SP_E0]) - 1.0, -1.0, 1.0)
    sigma = math.sqrt(sp[SP_PRIOR_VAR])
    zc = sp[SP_Z_CLIP]
    o[O_Z] = clip(ss[i, SS_Z] / sigma, -zc, zc)
    o[O_GRAD] = clip(ss[i, SS_GRAD] * sp[SP_CORR] / sigma, -zc, zc)
    o[O_ENERGY] = clip(1.0 - xi[X_EJ] / sp[SP_EBUDGET], 0.0, 1.0)
    o[O_TIME] = clip(1.0 - ss[i, SS_T] / sp[SP_TLIMIT], 0.0, 1.0)
    write_patch(
        mean[i],
        var[i],
        water,
        sp[SP_N0],
        sp[SP_E0],
        sp[SP_CELL],
        xi[X_N],
        xi[X_E],
        int(sp[SP_HALF]),
        sigma,
        sp[SP_MEAN_CLIP],
        o,
        N_STATE_OBS,
    )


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
    sc,
    waves,
    gusts,
    current,
    mean,
    var,
    truth,
    water,
    poly,
    n_poly,
    keys,
    ss,
    sp,
    obs,
    rew,
    term,
    trunc,
    k4,
    tmp,
    rho_e,
):
    """Advance environment i by one action (see module doc); k4, tmp, rho_e are scratch."""
    xi = x[i]
    mode = int(sp[SP_MODE])
    dt = sp[SP_DT]
    n_sub = int(sp[SP_NSUB])
    period = n_sub * dt
    e_start = xi[X_EJ]
    use_ctrl = mode != MODE_THRUST
    psi_d = 0.0
    u_d = 0.0
    cmd_p = 0.0
    cmd_s = 0.0
    n_periods = 1
    if mode == MODE_HEADING_SPEED:
        psi_d = math.pi * act[i, 0]
        u_d = sp[SP_UMAX] * 0.5 * (act[i, 1] + 1.0)
    elif mode == MODE_THRUST:
        cmd_p, cmd_s = act[i, 0], act[i, 1]
    else:
        n_periods = int(sp[SP_WP_PERIODS])
        wp[i, 0, 0] = sp[SP_N0] + 0.5 * (act[i, 0] + 1.0) * (sp[SP_N1] - sp[SP_N0])
        wp[i, 0, 1] = sp[SP_E0] + 0.5 * (act[i, 1] + 1.0) * (sp[SP_E1] - sp[SP_E0])
        ss[i, SS_TN], ss[i, SS_TE] = wp[i, 0, 0], wp[i, 0, 1]
        g = gs[i]
        g[S_K] = 0.0
        g[S_DONE] = 0.0
        g[S_YINT] = 0.0
        g[S_DIST] = 0.0
        g[S_PN], g[S_PE] = xi[X_N], xi[X_E]
        g[S_LN], g[S_LE] = xi[X_N], xi[X_E]
        u_d = gp[i, G_SPEED]
    d_var = 0.0
    d_se = 0.0
    code = TERM_NONE
    done_periods = 0
    for _ in range(n_periods):
        if mode == MODE_WAYPOINT:
            psi_d = guidance_tick(gs[i], gp[i], wp[i], 1, xi[X_N], xi[X_E], xi[X_PSI], period)
            if gs[i, S_DONE] > 0.0:
                if done_periods > 0:
                    break
                psi_d, u_d = xi[X_PSI], 0.0  # target already reached: spend one period slowing
        ss[i, SS_T] = advance_period(
            xi,
            pv[i],
            cp[i],
            cs[i],
            sc[i],
            waves[i],
            gusts[i],
            current[i],
            ss[i, SS_T],
            dt,
            n_sub,
            use_ctrl,
            psi_d,
            u_d,
            cmd_p,
            cmd_s,
            k4,
            tmp,
        )
        done_periods += 1
        dv, dse = sample_row(i, x, mean, var, truth, water, keys, ss, sp, rho_e)
        d_var += dv
        d_se += dse
        code = termination_row(i, x, poly, n_poly, sp)
        if code != TERM_NONE or ss[i, SS_T] >= sp[SP_TLIMIT] - 0.5 * dt:
            break
    norm = sp[SP_PRIOR_VAR] * sp[SP_NWATER]
    scale = sp[SP_SCALE]
    r_info = scale * sp[SP_W_INFO] * (-d_var / norm)
    r_err = scale * sp[SP_W_ERR] * (-d_se / norm)
    r_energy = -scale * sp[SP_W_ENERGY] * (xi[X_EJ] - e_start) / sp[SP_EBUDGET]
    ss[i, SS_R_INFO], ss[i, SS_R_ERR], ss[i, SS_R_ENERGY] = r_info, r_err, r_energy
    ss[i, SS_PERIODS] = done_periods
    ss[i, SS_STEPS] += 1.0
    ss[i, SS_TERM] = code
    rew[i] = r_info + r_err + r_energy
    term[i] = code != TERM_NONE
    trunc[i] = code == TERM_NONE and ss[i, SS_T] >= sp[SP_TLIMIT] - 0.5 * dt
    observe_row(i, x, mean, var, water, ss, sp, obs)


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
    sc,
    waves,
    gusts,
    current,
    mean,
    var,
    truth,
    water,
    poly,
    n_poly,
    keys,
    ss,
    sp,
    obs,
    rew,
    term,
    trunc,
):
    """Step every active row, one after another (the single-environment driver)."""
    k4 = np.empty((4, NX))
    tmp = np.empty(NX)
    rho_e = np.empty(2 * int(sp[SP_FOOT]) + 1)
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
                sc,
                waves,
                gusts,
                current,
                mean,
                var,
                truth,
                water,
                poly,
                n_poly,
                keys,
                ss,
                sp,
                obs,
                rew,
                term,
                trunc,
                k4,
                tmp,
                rho_e,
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
    sc,
    waves,
    gusts,
    current,
    mean,
    var,
    truth,
    water,
    poly,
    n_poly,
    keys,
    ss,
    sp,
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
        rho_e = np.empty(2 * int(sp[SP_FOOT]) + 1)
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
                    sc,
                    waves,
                    gusts,
                    current,
                    mean,
                    var,
                    truth,
                    water,
                    poly,
                    n_poly,
                    keys,
                    ss,
                    sp,
                    obs,
                    rew,
                    term,
                    trunc,
                    k4,
                    tmp,
                    rho_e,
                )


@njit(cache=True)
def start_rows(rows, x, mean, var, truth, water, keys, ss, sp, obs):
    """After a reset of ``rows``: first sample and map update, exact sums, observation."""
    rho_e = np.empty(2 * int(sp[SP_FOOT]) + 1)
    for i in rows:
        ss[i, SS_PN], ss[i, SS_PE] = x[i, X_N], x[i, X_E]
        sample_row(i, x, mean, var, truth, water, keys, ss, sp, rho_e)
        ss[i, SS_GRAD] = 0.0
        v = 0.0
        se = 0.0
        ny, nx = mean.shape[1], mean.shape[2]
        for a in range(ny):
            for b in range(nx):
                if water[a, b] != 0:
                    v += var[i, a, b]
                    e = mean[i, a, b] - truth[i, a, b]
                    se += e * e
        ss[i, SS_VAR] = v
        ss[i, SS_SE] = se
        observe_row(i, x, mean, var, water, ss, sp, obs)


#: the info dict's float entries (rows of the block :func:`write_info` fills), in order
INFO_FLOAT_KEYS = (
    "reward_info_gain", "reward_map_error", "reward_energy", "energy_J", "energy_remaining_J",
    "time_s", "time_remaining_s", "map_rmse_nT", "posterior_std_nT", "field_sample_nT",
)  # fmt: skip
#: ... and its integer entries
INFO_INT_KEYS = ("control_periods", "termination")


@kernel
def write_info(rows, x, ss, sp, out_f, out_i):
    """Info values of ``rows`` into ``out_f`` (len(INFO_FLOAT_KEYS), m) and ``out_i``
    (len(INFO_INT_KEYS), m), in one pass (column k is rows[k])."""
    n_water = sp[SP_NWATER]
    for k in range(rows.shape[0]):
        i = rows[k]
        e = x[i, X_EJ]
        t = ss[i, SS_T]
        out_f[0, k] = ss[i, SS_R_INFO]
        out_f[1, k] = ss[i, SS_R_ERR]
        out_f[2, k] = ss[i, SS_R_ENERGY]
        out_f[3, k] = e
        out_f[4, k] = max(sp[SP_EBUDGET] - e, 0.0)
        out_f[5, k] = t
        out_f[6, k] = max(sp[SP_TLIMIT] - t, 0.0)
        out_f[7, k] = math.sqrt(max(ss[i, SS_SE], 0.0) / n_water)
        out_f[8, k] = math.sqrt(max(ss[i, SS_VAR], 0.0) / n_water)
        out_f[9, k] = ss[i, SS_Z]
        out_i[0, k] = int(ss[i, SS_PERIODS])
        out_i[1, k] = int(ss[i, SS_TERM])
