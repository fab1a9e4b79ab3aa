"""The closed-loop step kernel, batched over N vessels (numba).

One control tick per integration step: navigation estimate -> guidance -> the step shared with
the environments, :func:`asvsim.control.step.control_and_integrate` (control, allocation,
disturbances, RK4). Vessel i only reads row i of every array, so N batched vessels give
exactly the N single runs. With ``use_nav`` false the controller sees the true state (perfect
navigation); otherwise it reads ``nav`` (north, east, psi, u, v, r over ground),
which the caller updates between calls (the EKF of :mod:`asvsim.navigation`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from asvsim.control.step import control_and_integrate
from asvsim.guidance.laws import G_SPEED, S_CT, S_DONE, S_K, S_PSI_D, S_PSI_E, guidance_tick
from asvsim.jit import kernel
from asvsim.vessel.layout import NX, X_CP, X_CS, X_E, X_EJ, X_N, X_PSI, X_R, X_U, X_V
from asvsim.vessel.thrusters import current_A, thrust_N

# recorded columns
(R_T, R_N, R_E, R_PSI, R_UG, R_VG, R_R, R_UR, R_VR, R_TP, R_TS, R_IP, R_IS, R_PSI_E, R_CT, R_K,
 R_CMD_P, R_CMD_S, R_EJ, R_PSI_D, R_CUR_N, R_CUR_E) = range(22)  # fmt: skip
NR = 22
RECORD_NAMES = (
    "t", "north", "east", "psi", "u_g", "v_g", "r", "u_r", "v_r", "thrust_p", "thrust_s",
    "current_p", "current_s", "psi_e", "cross_track", "waypoint_index", "cmd_p", "cmd_s",
    "energy_J", "psi_d", "current_n", "current_e",
)  # fmt: skip


PARALLEL_MIN_VESSELS = 64  # below this, waking the thread pool costs more than it saves


@kernel
def vessel_steps(i, x, pv, gs, gp, cp, cs, wp, n_wp, sc, waves, gusts, current, nav, use_nav,
                 step0, dt, n_steps, record_every, rec, n_rec, stop_when_done, k4, tmp):  # fmt: skip
    """Advance vessel ``i`` by ``n_steps`` steps (arguments as :func:`run_closed_loop`; ``k4``
    (4, NX) and ``tmp`` (NX,) are RK4 scratch).

    Returns 1 while the vessel still has waypoints to reach, else 0.
    """
    xi = x[i]
    for j in range(n_steps):
        step = step0 + j
        done = gs[i, S_DONE] > 0.0
        if done and stop_when_done:
            break
        t = step * dt
        if use_nav:
            en, ee, epsi, eu, er = nav[i, 0], nav[i, 1], nav[i, 2], nav[i, 3], nav[i, 5]
        else:  # the step reads the true state itself
            en, ee, epsi, eu, er = xi[X_N], xi[X_E], xi[X_PSI], 0.0, 0.0
        controlled = False
        psi_d = 0.0
        if not done:
            psi_d = guidance_tick(gs[i], gp[i], wp[i], n_wp[i], en, ee, epsi, dt)
            controlled = gs[i, S_DONE] == 0.0
        recording = record_every > 0 and step % record_every == 0 and n_rec[i] < rec.shape[1]
        if recording:  # the state at the start of the step
            r = rec[i, n_rec[i]]
            u_r = xi[X_U]
            r[R_T] = t
            r[R_N] = xi[X_N]
            r[R_E] = xi[X_E]
            r[R_PSI] = xi[X_PSI]
            r[R_R] = xi[X_R]
            r[R_UR] = u_r
            r[R_VR] = xi[X_V]
            r[R_TP] = thrust_N(xi[X_CP], u_r, pv[i])
            r[R_TS] = thrust_N(xi[X_CS], u_r, pv[i])
            r[R_IP] = current_A(xi[X_CP], u_r, pv[i])
            r[R_IS] = current_A(xi[X_CS], u_r, pv[i])
            r[R_PSI_E] = gs[i, S_PSI_E]
            r[R_CT] = gs[i, S_CT]
            r[R_K] = gs[i, S_K]
            r[R_EJ] = xi[X_EJ]
            r[R_PSI_D] = gs[i, S_PSI_D]
        cmd_p, cmd_s, cur_n, cur_e, u_g, v_g = control_and_integrate(
            xi, pv[i], cp[i], cs[i], sc[i], waves[i], gusts[i], current[i], t, dt, controlled, use_nav,
            psi_d, gp[i, G_SPEED], epsi, er, eu, 0.0, 0.0, k4, tmp,
        )  # fmt: skip
        if recording:  # what the step saw and commanded
            r = rec[i, n_rec[i]]
            r[R_UG] = u_g
            r[R_VG] = v_g
            r[R_CMD_P] = cmd_p
            r[R_CMD_S] = cmd_s
            r[R_CUR_N] = cur_n
            r[R_CUR_E] = cur_e
            n_rec[i] += 1
    return 1 if gs[i, S_DONE] == 0.0 else 0


@njit(cache=True)
def run_closed_loop(x, pv, gs, gp, cp, cs, wp, n_wp, sc, waves, gusts, current, nav, use_nav,
                    step0, dt, n_steps, record_every, rec, n_rec, stop_when_done):  # fmt: skip
    """Advance every vessel by ``n_steps`` steps of ``dt`` seconds, in place (one thread).

    Parameters
    ----------
    x : (N, NX) states; pv : (N, NP) vessel parameters.
    gs, gp : (N, NS) guidance states and (N, NG) parameters; cp, cs: control params / states.
    wp : (N, W, 2) waypoints, n_wp : (N,) counts.
    sc, waves, gusts, current : disturbance tables of :mod:`asvsim.vessel.disturbances`.
    nav : (N, 6) navigation estimates, read when ``use_nav``.
    step0 : index of the first step (time = step0 * dt); records fall on multiples of
        ``record_every`` (0: record nothing).
    rec : (N, R, NR) record buffer; n_rec : (N,) rows written so far (updated).
    stop_when_done : freeze a vessel once it has reached its last waypoint.

    Returns
    -------
    int
        Number of vessels still running.
    """
    running = 0
    k4 = np.empty((4, NX))
    tmp = np.empty(NX)
    for i in range(x.shape[0]):
        running += vessel_steps(i, x, pv, gs, gp, cp, cs, wp, n_wp, sc, waves, gusts, current, nav, use_nav,
                                step0, dt, n_steps, record_every, rec, n_rec, stop_when_done,
                                k4, tmp)  # fmt: skip
    return running


@njit(cache=True, parallel=True)
def run_closed_loop_parallel(x, pv, gs, gp, cp, cs, wp, n_wp, sc, waves, gusts, current, nav, use_nav,
                             step0, dt, n_steps, record_every, rec, n_rec, stop_when_done):  # fmt: skip
    """:func:`run_closed_loop` with the vessels spread over threads (for large batches).

    Vessels are independent, so any thread order gives the same result bit for bit.
    """
    running = 0
    for i in prange(x.shape[0]):
        k4 = np.empty((4, NX))
        tmp = np.empty(NX)
        running += vessel_steps(i, x, pv, gs, gp, cp, cs, wp, n_wp, sc, waves, gusts, current, nav, use_nav,
                                step0, dt, n_steps, record_every, rec, n_rec, stop_when_done,
                                k4, tmp)  # fmt: skip
    return running
