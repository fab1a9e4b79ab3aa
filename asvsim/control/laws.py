"""Heading PD, surge-speed PI with model feed-forward, and yaw-first thrust allocation.

- Heading: N = K_p,psi wrap(psi_d - psi) - K_d,psi r (derivative on the measured yaw rate, so a
  waypoint switch does not kick the derivative), saturated at N_max.
- Speed: X = X_ff(u_d) + K_p,u (u_d - u) + K_i,u int (u_d - u) dt with the feed-forward
  X_ff(u) = -X_u u - X_|u|u |u| u from the model's own resistance and a clamped integral.
- Allocation to two thrusters at +-y_T: T_p - T_s = N / y_T, T_p + T_s = X. The difference is
  placed first (clipped to the span the thrusters have at the current advance speed), then the
  common mode is shifted into the range that is left, so saturation never costs yaw authority.
  Each thrust is turned into a command through the inverse thrust model.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from asvsim.config import Key
from asvsim.guidance.laws import wrap
from asvsim.jit import kernel
from asvsim.vessel.layout import P_YT
from asvsim.vessel.thrusters import command_for_thrust, thrust_limits_N

#: The [control] keys of a scenario (type, default, unit, range, meaning).
CONTROL_KEYS = {
    "heading_kp": Key(float, 300.0, "heading proportional gain", "N m/rad", 0, 1e6),
    "heading_kd": Key(float, 400.0, "heading derivative gain (on yaw rate)", "N m s/rad", 0, 1e6),
    "speed_kp": Key(float, 100.0, "speed proportional gain", "N/(m/s)", 0, 1e6),
    "speed_ki": Key(float, 10.0, "speed integral gain", "N/m", 0, 1e6),
    "max_yaw_moment_Nm": Key(float, 400.0, "yaw moment saturation", "N m", 0, 1e6, lo_open=True),
    "speed_integral_limit_N": Key(float, 40.0, "clamp of the speed integral", "N", 0, 1e6),
}

# control parameter row
(C_KP_PSI, C_KD_PSI, C_KP_U, C_KI_U, C_N_MAX, C_I_MAX, C_FF_U, C_FF_UU) = range(8)
NC = 8
# control state row
(K_INT,) = range(1)
NK = 1


def control_params(cfg: Mapping, X_u: float, X_uu: float) -> np.ndarray:
    """The (NC,) control parameter row from a scenario's ``[control]`` table.

    Parameters
    ----------
    cfg : mapping
        heading_kp, heading_kd, speed_kp, speed_ki, max_yaw_moment_Nm, speed_integral_limit_N.
    X_u, X_uu : float
        The vessel's surge damping (negative), for the speed feed-forward.
    """
    cp = np.zeros(NC)
    cp[C_KP_PSI], cp[C_KD_PSI] = cfg["heading_kp"], cfg["heading_kd"]
    cp[C_KP_U], cp[C_KI_U] = cfg["speed_kp"], cfg["speed_ki"]
    cp[C_N_MAX], cp[C_I_MAX] = cfg["max_yaw_moment_Nm"], cfg["speed_integral_limit_N"]
    cp[C_FF_U], cp[C_FF_UU] = -X_u, -X_uu
    return cp


@kernel(inline="always")
def heading_pd(psi_d, psi, r, cp):
    """Yaw moment (N m) from the PD heading law."""
    n = cp[C_KP_PSI] * wrap(psi_d - psi) - cp[C_KD_PSI] * r
    return min(max(n, -cp[C_N_MAX]), cp[C_N_MAX])


@kernel(inline="always")
def speed_pi(u_d, u, cp, cs, dt):
    """Surge force (N) from the speed loop; updates the integral in ``cs`` (anti-windup clamp)."""
    e = u_d - u
    cs[K_INT] = min(max(cs[K_INT] + cp[C_KI_U] * e * dt, -cp[C_I_MAX]), cp[C_I_MAX])
    ff = cp[C_FF_U] * u_d + cp[C_FF_UU] * abs(u_d) * u_d
    return ff + cp[C_KP_U] * e + cs[K_INT]


@kernel(inline="always")
def allocate(x_force, n_moment, va, pv):
    """Thruster commands (port, starboard) in [-1, 1] for surge force and yaw moment."""
    t_min, t_max = thrust_limits_N(va, pv)
    span = t_max - t_min
    diff = min(max(n_moment / pv[P_YT], -span), span)
    half = 0.5 * abs(diff)
    mean = min(max(0.5 * x_force, t_min + half), t_max - half)
    tp = mean + 0.5 * diff
    ts = mean - 0.5 * diff
    return command_for_thrust(tp, va, pv), command_for_thrust(ts, va, pv)
