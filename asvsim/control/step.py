"""The closed-loop integration step shared by missions and environments (numba).

:func:`control_and_integrate` is one step of ``dt`` seconds of one vessel: the current at the
vessel, the heading PD, speed PI and yaw-first allocation of :mod:`asvsim.control.laws` (when
the vessel is controlled; otherwise the given thruster commands), the wave load and the wind
of :mod:`asvsim.vessel.disturbances`, and one :func:`asvsim.vessel.integrator.rk4_step`.

Its callers: :func:`asvsim.mission.kernel.vessel_steps` (missions and sweeps: guidance gives
the set-points, the controller sees the true state or the navigation estimate, the step is
recorded) and :func:`asvsim.envs.dynamics.advance_period` (the environments: set-points or
thruster commands from the agent, held over a control period, true state). One step serves
both, so a mission and an environment flying the same vessel with the same set-points and
disturbance tables follow the same trajectory bit for bit (``tests/test_kernel_shared.py``).
"""

from __future__ import annotations

import math

from asvsim.control.laws import allocate, heading_pd, speed_pi
from asvsim.jit import kernel
from asvsim.vessel.disturbances import current_velocity, wave_load, wind_velocity
from asvsim.vessel.integrator import rk4_step
from asvsim.vessel.layout import X_E, X_N, X_PSI, X_R, X_U, X_V


@kernel(inline="always")
def control_and_integrate(xi, pvi, cpi, csi, sci, wavesi, gustsi, currenti, t, dt, use_ctrl, use_est,
                          psi_d, u_d, est_psi, est_r, est_u, cmd_p, cmd_s, k4, tmp):  # fmt: skip
    """Advance one vessel by one step of ``dt`` seconds from time ``t``, in place.

    Parameters
    ----------
    xi : (NX,) state; pvi : (NP,) vessel row; cpi, csi : control parameter / state rows
        (``csi``, the speed PI's integrator, is updated when controlled).
    sci, wavesi, gustsi, currenti : that vessel's disturbance tables
        (:mod:`asvsim.vessel.disturbances`).
    t : time at the start of the step (s); dt : step (s).
    use_ctrl : True: the heading PD, speed PI and allocation turn the desired heading
        ``psi_d`` (rad) and over-ground surge speed ``u_d`` (m/s) into thruster commands;
        False: the commands ``cmd_p``, ``cmd_s`` in [-1, 1] are applied as given.
    use_est : the controller reads the estimate ``est_psi`` (rad), ``est_r`` (rad/s) and
        ``est_u`` (over-ground surge, m/s) instead of the true state (perfect navigation).
    k4, tmp : RK4 scratch, (4, NX) and (NX,).

    Returns
    -------
    cmd_p, cmd_s : the thruster commands applied.
    cur_n, cur_e : the current at the start of the step (m/s, NED).
    u_g, v_g : the true over-ground surge and sway speeds at the start of the step (m/s).
    """
    psi = xi[X_PSI]
    cur_n, cur_e = current_velocity(t, sci, currenti)
    c, s = math.cos(psi), math.sin(psi)
    u_g = xi[X_U] + c * cur_n + s * cur_e
    v_g = xi[X_V] - s * cur_n + c * cur_e
    if use_ctrl:
        if not use_est:
            est_psi, est_r, est_u = psi, xi[X_R], u_g
        n_cmd = heading_pd(psi_d, est_psi, est_r, cpi)
        x_cmd = speed_pi(u_d, est_u, cpi, csi, dt)
        cmd_p, cmd_s = allocate(x_cmd, n_cmd, est_u, pvi)
    wx, wy, wn = wave_load(t, xi[X_N], xi[X_E], psi, sci, wavesi)
    wind_n, wind_e = wind_velocity(t, sci, gustsi)
    rk4_step(xi, pvi, dt, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k4, tmp)
    return cmd_p, cmd_s, cur_n, cur_e, u_g, v_g
