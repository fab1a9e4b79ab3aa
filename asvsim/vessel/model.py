"""Fossen's 3-DOF manoeuvring model of the catamaran (surge, sway, yaw), as a numba kernel.

With nu_r = nu - nu_c the velocity relative to an irrotational current, Property 10.1 of
Fossen (2021) lets the model be written in relative velocity alone:

    M nu_r_dot + C_RB(nu_r) nu_r + C_A(nu_r) nu_r + D(nu_r) nu_r = tau + tau_wind + tau_wave
    eta_dot = R(psi) nu_r + [V_c,n, V_c,e, 0]^T

where M = M_RB + M_A, C_RB(nu_r) nu_r = [-m r v_r, m r u_r, 0] (the linear-velocity-
independent form, x_g = 0),

    C_A(nu_r) = [[0, 0, Y_vdot v_r + Y_rdot r], [0, 0, -X_udot u_r],
                 [-Y_vdot v_r - Y_rdot r, X_udot u_r, 0]]

and D(nu_r) nu_r = -[X_u u + X_|u|u |u| u, Y_v v + Y_r r + Y_|v|v |v| v,
N_v v + N_r r + N_|r|r |r| r]. tau comes from the two thrusters (surge force and the yaw moment
of differential thrust at lever arm y_T); tau_wind from the relative wind on the windage areas.
The state also carries the two lagged thruster commands and the electrical energy drawn.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from asvsim.jit import kernel
from asvsim.vessel.layout import (
    NX,
    P_M,
    P_MI00,
    P_MI01,
    P_MI02,
    P_MI10,
    P_MI11,
    P_MI12,
    P_MI20,
    P_MI21,
    P_MI22,
    P_NR,
    P_NRR,
    P_NV,
    P_TAU,
    P_VBUS,
    P_WN,
    P_WX,
    P_WY,
    P_XU,
    P_XUD,
    P_XUU,
    P_YR,
    P_YRD,
    P_YT,
    P_YV,
    P_YVD,
    P_YVV,
    X_CP,
    X_CS,
    X_PSI,
    X_R,
    X_U,
    X_V,
)
from asvsim.vessel.thrusters import current_A, thrust_N


@kernel(inline="always")
def wind_load(u_g: float, v_g: float, c: float, s: float, wind_n: float, wind_e: float, pv) -> tuple:
    """Wind force and moment (X, Y, N) in body axes; ``c, s`` are cos and sin of the heading.

    The wind velocity (wind_n, wind_e) is the air motion in NED (m/s, direction it blows
    toward); (u_g, v_g) the vessel's velocity over ground in body axes. With the relative air
    speed V_rw and angle gamma = -atan2(v_rw, u_rw) (Fossen 2021, 10.1):
    tau_wind = V_rw^2 [-W_x cos gamma, W_y sin gamma, W_n sin 2 gamma].
    """
    u_w = c * wind_n + s * wind_e
    v_w = -s * wind_n + c * wind_e
    u_rw, v_rw = u_g - u_w, v_g - v_w
    q = u_rw * u_rw + v_rw * v_rw
    if q == 0.0:
        return 0.0, 0.0, 0.0
    # gamma = -atan2(v_rw, u_rw), written without trigonometry: cos g = u_rw/V, sin g = -v_rw/V
    speed = math.sqrt(q)
    cg, sg = u_rw / speed, -v_rw / speed
    return -pv[P_WX] * q * cg, pv[P_WY] * q * sg, pv[P_WN] * q * 2.0 * sg * cg


@kernel(inline="always")
def body_acceleration(u, v, r, fx, fy, fn, pv):
    """nu_r_dot = M^-1 (tau - C(nu_r) nu_r - D(nu_r) nu_r) for a total load tau = (fx, fy, fn).

    Parameters
    ----------
    u, v, r : velocity relative to the water (m/s, m/s, rad/s), body FRD.
    fx, fy, fn : total external force and moment in body axes (N, N, N m).
    pv : packed vessel parameters.

    Returns
    -------
    (u_dot, v_dot, r_dot)
    """
    m, xud, yvd, yrd = pv[P_M], pv[P_XUD], pv[P_YVD], pv[P_YRD]
    # C(nu_r) nu_r = C_RB + C_A
    cx = -m * r * v + (yvd * v + yrd * r) * r
    cy = m * r * u - xud * u * r
    cn = (-yvd * v - yrd * r) * u + xud * u * v
    # D(nu_r) nu_r
    dx = -(pv[P_XU] * u + pv[P_XUU] * abs(u) * u)
    dy = -(pv[P_YV] * v + pv[P_YR] * r + pv[P_YVV] * abs(v) * v)
    dn = -(pv[P_NV] * v + pv[P_NR] * r + pv[P_NRR] * abs(r) * r)
    gx, gy, gn = fx - cx - dx, fy - cy - dy, fn - cn - dn
    return (
        pv[P_MI00] * gx + pv[P_MI01] * gy + pv[P_MI02] * gn,
        pv[P_MI10] * gx + pv[P_MI11] * gy + pv[P_MI12] * gn,
        pv[P_MI20] * gx + pv[P_MI21] * gy + pv[P_MI22] * gn,
    )


@njit(cache=True)
def body_acceleration_jacobian(u, v, r, pv):
    """d(nu_r_dot)/d(nu_r) (3x3) of :func:`body_acceleration`: -M^-1 (dC(nu)nu + dD(nu)nu)."""
    m, xud, yvd, yrd = pv[P_M], pv[P_XUD], pv[P_YVD], pv[P_YRD]
    g = np.empty((3, 3))
    g[0, 0] = pv[P_XU] + 2.0 * pv[P_XUU] * abs(u)
    g[0, 1] = m * r - yvd * r
    g[0, 2] = m * v - yvd * v - 2.0 * yrd * r
    g[1, 0] = -(m * r - xud * r)
    g[1, 1] = pv[P_YV] + 2.0 * pv[P_YVV] * abs(v)
    g[1, 2] = -(m * u - xud * u) + pv[P_YR]
    g[2, 0] = yvd * v + yrd * r - xud * v
    g[2, 1] = yvd * u - xud * u + pv[P_NV]
    g[2, 2] = yrd * u + pv[P_NR] + 2.0 * pv[P_NRR] * abs(r)
    J = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            J[a, b] = (
                pv[P_MI00 + 3 * a] * g[0, b]
                + pv[P_MI00 + 3 * a + 1] * g[1, b]
                + pv[P_MI00 + 3 * a + 2] * g[2, b]
            )
    return J


@kernel(inline="always")
def derivative(x, pv, cmd_p, cmd_s, cur_n, cur_e, wave_x, wave_y, wave_n, wind_n, wind_e, out):
    """Time derivative of the vessel state ``x`` (layout in :mod:`asvsim.vessel.layout`).

    Parameters
    ----------
    x : (NX,) state; pv : (NP,) packed vessel parameters.
    cmd_p, cmd_s : thruster commands in [-1, 1].
    cur_n, cur_e : current velocity (m/s, NED, direction of flow), held over the step.
    wave_x, wave_y, wave_n : wave load in body axes (N, N, N m), held over the step.
    wind_n, wind_e : wind velocity (m/s, NED, direction it blows toward).
    out : (NX,) array receiving x_dot.
    """
    c, s = math.cos(x[X_PSI]), math.sin(x[X_PSI])
    derivative_at_heading(
        x, c, s, pv, cmd_p, cmd_s, cur_n, cur_e, wave_x, wave_y, wave_n, wind_n, wind_e, out
    )


@kernel(inline="always")
def derivative_at_heading(
    x, c, s, pv, cmd_p, cmd_s, cur_n, cur_e, wave_x, wave_y, wave_n, wind_n, wind_e, out
):  # fmt: skip
    """:func:`derivative` with ``c, s`` = cos, sin of the heading ``x[X_PSI]`` from the caller
    (the integrator carries them from stage to stage, see :mod:`asvsim.vessel.integrator`)."""
    u, v, r = x[X_U], x[X_V], x[X_R]
    out[0] = c * u - s * v + cur_n
    out[1] = s * u + c * v + cur_e
    out[2] = r
    # thrusters: advance speed = surge speed through the water
    tp = thrust_N(x[X_CP], u, pv)
    ts = thrust_N(x[X_CS], u, pv)
    tau_x = tp + ts
    tau_n = pv[P_YT] * (tp - ts)
    # wind on the over-ground velocity
    u_g = u + c * cur_n + s * cur_e
    v_g = v - s * cur_n + c * cur_e
    wx, wy, wn = wind_load(u_g, v_g, c, s, wind_n, wind_e, pv)
    a_u, a_v, a_r = body_acceleration(u, v, r, tau_x + wx + wave_x, wy + wave_y, tau_n + wn + wave_n, pv)
    out[3] = a_u
    out[4] = a_v
    out[5] = a_r
    out[6] = (cmd_p - x[X_CP]) / pv[P_TAU]
    out[7] = (cmd_s - x[X_CS]) / pv[P_TAU]
    out[8] = pv[P_VBUS] * (current_A(x[X_CP], u, pv) + current_A(x[X_CS], u, pv))


def state_derivative(
    x: np.ndarray,
    pv: np.ndarray,
    cmd=(0.0, 0.0),
    current_ned=(0.0, 0.0),
    wave_body=(0.0, 0.0, 0.0),
    wind_ned=(0.0, 0.0),
) -> np.ndarray:
    """Python-friendly wrapper of :func:`derivative` for one vessel (tests, EKF, analysis).

    Returns
    -------
    ndarray, shape (NX,)
        d/dt of the state.
    """
    out = np.empty(NX)
    derivative(
        np.asarray(x, float),
        pv,
        float(cmd[0]),
        float(cmd[1]),
        float(current_ned[0]),
        float(current_ned[1]),
        float(wave_body[0]),
        float(wave_body[1]),
        float(wave_body[2]),
        float(wind_ned[0]),
        float(wind_ned[1]),
        out,
    )
    return out
