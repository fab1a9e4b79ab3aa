"""Electric outboard thrusters: command -> first-order lag -> thrust, and current drawn.

A trolling-motor propeller at normalised command c in [-1, 1] (rpm fraction) and advance
speed V_a (m/s) gives the bilinear thrust of a fixed-pitch propeller (Fossen 2021, 9.1):

    T(c, V_a) = T_b (c |c| - |c| V_a / V_0)     for c >= 0
    T(c, V_a) = -r_rev T_b c^2                  for c < 0

with T_b the bollard thrust, V_0 the advance speed at which full-command thrust vanishes and
r_rev the reverse/forward asymmetry. The torque has the same form with the advance term
weighted by kappa_Q < 1 (torque falls more slowly than thrust), so the electrical current is

    I(c, V_a) = I_b max(|c|^3 - kappa_Q c^2 V_a / V_0, 0) + I_idle [c != 0]

(shaft power Q omega over a constant bus voltage, I_b the bollard current at full command).
The command itself follows c_dot = (c_cmd - c) / tau_T.
"""

from __future__ import annotations

import math

from asvsim.jit import kernel
from asvsim.vessel.layout import P_IB, P_IIDLE, P_KQ, P_REV, P_TB, P_V0

COMMAND_EPS = 1e-9


@kernel(inline="always")
def thrust_N(c: float, va: float, pv) -> float:
    """Thrust of one thruster (N, along body x) at command ``c`` and advance speed ``va``."""
    if c >= 0.0:
        return pv[P_TB] * (c * c - c * va / pv[P_V0])
    return -pv[P_REV] * pv[P_TB] * c * c


@kernel(inline="always")
def current_A(c: float, va: float, pv) -> float:
    """Electrical current (A) drawn by one thruster at command ``c`` and advance ``va``."""
    a = abs(c)
    if a < COMMAND_EPS:
        return 0.0
    adv = va / pv[P_V0] if c > 0.0 else 0.0
    return pv[P_IB] * max(a * a * a - pv[P_KQ] * a * a * adv, 0.0) + pv[P_IIDLE]


@kernel(inline="always")
def thrust_limits_N(va: float, pv) -> tuple:
    """(minimum, maximum) thrust available at advance speed ``va``."""
    return thrust_N(-1.0, va, pv), thrust_N(1.0, va, pv)


@kernel(inline="always")
def command_for_thrust(thrust: float, va: float, pv) -> float:
    """The command c in [-1, 1] that gives ``thrust`` at advance speed ``va`` (inverse of T)."""
    if thrust >= 0.0:
        a = va / pv[P_V0]
        c = 0.5 * (a + math.sqrt(a * a + 4.0 * thrust / pv[P_TB]))
    else:
        c = -math.sqrt(-thrust / (pv[P_REV] * pv[P_TB]))
    return min(max(c, -1.0), 1.0)
