"""Fixed-step integration of the vessel state, kept apart from the model equations.

Classical fourth-order Runge-Kutta with the inputs held over the step. At the default
0.05 s step the fastest vessel mode (thruster lag, 0.15-0.3 s) is well inside RK4's
stability region; the tests check convergence against a finer step.
"""

from __future__ import annotations

from asvsim.jit import kernel
from asvsim.vessel.layout import NX
from asvsim.vessel.model import derivative


@kernel
def rk4_step(x, pv, dt, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k, tmp):
    """Advance ``x`` in place by one classical Runge-Kutta step of ``dt`` seconds.

    ``k`` is (4, NX) and ``tmp`` (NX,) scratch space. Commands, current and wave load are
    held constant over the step (zero-order hold at the control rate); wind enters every stage
    because it depends on the vessel velocity.
    """
    derivative(x, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[0])
    for j in range(NX):
        tmp[j] = x[j] + 0.5 * dt * k[0, j]
    derivative(tmp, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[1])
    for j in range(NX):
        tmp[j] = x[j] + 0.5 * dt * k[1, j]
    derivative(tmp, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[2])
    for j in range(NX):
        tmp[j] = x[j] + dt * k[2, j]
    derivative(tmp, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[3])
    for j in range(NX):
        x[j] += dt / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
