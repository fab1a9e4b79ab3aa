"""Fixed-step integration of the vessel state, kept apart from the model equations.

Classical fourth-order Runge-Kutta with the inputs held over the step. At the default
0.05 s step the fastest vessel mode (thruster lag, 0.15-0.3 s) is well inside RK4's
stability region; the tests check convergence against a finer step.

The model needs cos and sin of the heading at each of the four stages. The first stage
evaluates them; each later stage, whose heading differs from the first by a small ``d``
(``h`` times a yaw rate: a few hundredths of a radian), rotates them:
cos(psi + d) = cos psi cos d - sin psi sin d and sin(psi + d) = sin psi cos d + cos psi sin d,
with cos d and sin d from their Taylor polynomials to d^10 and d^9. For |d| <= SERIES_MAX_RAD
the truncation error is below |d|^11 / 11! < 3e-19, under rounding; a larger increment falls
back to math.cos / math.sin. Three of the four sine-cosine evaluations of a step are saved.
"""

from __future__ import annotations

import math

from asvsim.jit import kernel
from asvsim.vessel.layout import NX, X_PSI
from asvsim.vessel.model import derivative_at_heading

#: largest heading increment (rad) between RK4 stages that is turned by the series
SERIES_MAX_RAD = 0.1
# Taylor coefficients of sin d / d and cos d in powers of d^2
_S1, _S2, _S3, _S4 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
_C1, _C2, _C3, _C4, _C5 = -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0


@kernel(inline="always")
def rotate_heading(c, s, psi, d):
    """(cos, sin) of ``psi`` from (c, s) = (cos, sin) of ``psi - d`` (see the module doc)."""
    if abs(d) > SERIES_MAX_RAD:
        return math.cos(psi), math.sin(psi)
    d2 = d * d
    sd = d * (1.0 + d2 * (_S1 + d2 * (_S2 + d2 * (_S3 + d2 * _S4))))
    cd = 1.0 + d2 * (_C1 + d2 * (_C2 + d2 * (_C3 + d2 * (_C4 + d2 * _C5))))
    return c * cd - s * sd, s * cd + c * sd


@kernel(inline="always")
def rk4_step(x, pv, dt, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k, tmp):
    """Advance ``x`` in place by one classical Runge-Kutta step of ``dt`` seconds.

    ``k`` is (4, NX) and ``tmp`` (NX,) scratch space. Commands, current and wave load are
    held constant over the step (zero-order hold at the control rate); wind enters every stage
    because it depends on the vessel velocity.
    """
    psi0 = x[X_PSI]
    c0, s0 = math.cos(psi0), math.sin(psi0)
    derivative_at_heading(x, c0, s0, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[0])
    for j in range(NX):
        tmp[j] = x[j] + 0.5 * dt * k[0, j]
    c, s = rotate_heading(c0, s0, tmp[X_PSI], tmp[X_PSI] - psi0)
    derivative_at_heading(tmp, c, s, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[1])
    for j in range(NX):
        tmp[j] = x[j] + 0.5 * dt * k[1, j]
    c, s = rotate_heading(c0, s0, tmp[X_PSI], tmp[X_PSI] - psi0)
    derivative_at_heading(tmp, c, s, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[2])
    for j in range(NX):
        tmp[j] = x[j] + dt * k[2, j]
    c, s = rotate_heading(c0, s0, tmp[X_PSI], tmp[X_PSI] - psi0)
    derivative_at_heading(tmp, c, s, pv, cmd_p, cmd_s, cur_n, cur_e, wx, wy, wn, wind_n, wind_e, k[3])
    for j in range(NX):
        x[j] += dt / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
