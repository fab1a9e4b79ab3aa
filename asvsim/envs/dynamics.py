"""Vessel side of an environment step: the missions' closed-loop step over a control period.

One control period of an environment step integrates ``n_sub`` steps of ``dt`` seconds
(default 5 x 0.05 s = 0.25 s, a 4 Hz agent), each one call of the step the missions fly,
:func:`asvsim.control.step.control_and_integrate`: the current lookup, the heading PD, speed
PI and yaw-first allocation of :mod:`asvsim.control.laws` at every integration step (or direct
thruster commands held over the period), the wave load, the wind and one RK4 step. The
controller reads the true state (perfect navigation), as missions do with ``use_nav`` off.

:func:`vessel_rows` builds the parameter rows (vessel, control, guidance) from a vessel preset
and the mission schema's defaults, so an environment's craft and controller are the ones a
default scenario flies.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from asvsim.config import defaults
from asvsim.control.laws import CONTROL_KEYS, control_params
from asvsim.control.step import control_and_integrate
from asvsim.errors import ScenarioError
from asvsim.guidance.laws import (
    GUIDANCE_KEYS,
    GUIDANCE_LAWS,
    guidance_params,
)
from asvsim.jit import kernel
from asvsim.vessel.disturbances import Environment, draw_tables
from asvsim.vessel.pack import pack_vessel
from asvsim.vessel.params import Coefficients, VesselParams, derive_coefficients, get_preset

#: Default integration step (s): the missions' dt_s.
DEFAULT_DT_S = 0.05
#: Default integration steps per control period (0.25 s control period, 4 Hz).
DEFAULT_SUBSTEPS = 5


@kernel
def advance_period(xi, pvi, cpi, csi, sci, wavesi, gustsi, currenti, t0, dt, n_sub, use_ctrl, psi_d, u_d,
                   cmd_p, cmd_s, k4, tmp):  # fmt: skip
    """Integrate one vessel over one control period of ``n_sub`` steps of ``dt`` s, in place.

    Parameters
    ----------
    xi : (NX,) state; pvi : (NP,) vessel row; cpi, csi : control parameter / state rows.
    sci, wavesi, gustsi, currenti : that vessel's disturbance tables.
    t0 : episode time at the start of the period (s).
    use_ctrl : True: heading ``psi_d`` (rad) and over-ground surge speed ``u_d`` (m/s) through
        the heading PD, speed PI and allocation at every step; False: thruster commands
        ``cmd_p``, ``cmd_s`` in [-1, 1] held over the period.
    k4, tmp : RK4 scratch arrays.

    Returns
    -------
    float
        Episode time at the end of the period (s).
    """
    for j in range(n_sub):
        control_and_integrate(xi, pvi, cpi, csi, sci, wavesi, gustsi, currenti, t0 + j * dt, dt,
                              use_ctrl, False, psi_d, u_d, 0.0, 0.0, 0.0, cmd_p, cmd_s, k4, tmp)  # fmt: skip
    return t0 + n_sub * dt


def vessel_rows(
    preset: str | VesselParams = "kriso",
    control: Mapping | None = None,
    guidance: Mapping | None = None,
    speed_mps: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, VesselParams, Coefficients]:
    """Vessel, control and guidance parameter rows of one craft.

    Parameters
    ----------
    preset : str or VesselParams
        A vessel preset name (:func:`asvsim.vessel.params.get_preset`) or the particulars.
    control, guidance : mapping, optional
        Overrides of the mission schema's ``[control]`` / ``[guidance]`` keys (same names and
        units as in a scenario file, e.g. ``heading_kp``, ``acceptance_radius_m``).
    speed_mps : float, optional
        Guidance speed set-point (default: the vessel's cruise speed).

    Returns
    -------
    pv (NP,), cp (NC,), gp (NG,), vessel, coefficients
    """
    vessel = get_preset(preset) if isinstance(preset, str) else preset
    co = derive_coefficients(vessel)
    c = defaults(CONTROL_KEYS)
    g = defaults(GUIDANCE_KEYS)
    for name, given, table in (("control", control, c), ("guidance", guidance, g)):
        bad = sorted(set(given or {}) - set(table))
        if bad:
            raise ScenarioError(
                f"env {name} key(s) {', '.join(bad)} unknown; allowed: {', '.join(sorted(table))}"
            )
        table.update(given or {})
    if g["law"] not in GUIDANCE_LAWS:
        raise ScenarioError(f"env guidance law {g['law']!r} unknown; allowed: {', '.join(GUIDANCE_LAWS)}")
    cp = control_params(c, co.X_u, co.X_uu)
    gp = guidance_params(g, vessel.cruise_speed_mps if speed_mps is None else float(speed_mps))
    return pack_vessel(vessel, co), cp, gp, vessel, co


class DisturbanceBatch:
    """Per-row disturbance tables of N environments, redrawn at each reset of a row.

    Parameters
    ----------
    n : int
        Number of rows.
    environment : Environment or None
        Disturbance settings (None: calm water, no tables drawn).
    vessel, coeffs : the craft (wave loads depend on its hull).
    """

    def __init__(self, n: int, environment: Environment | None, vessel: VesselParams, coeffs: Coefficients):
        self.environment = environment
        self.vessel, self.coeffs = vessel, coeffs
        probe = draw_tables(environment or Environment(), vessel, coeffs, np.random.default_rng(0))
        self.sc = np.zeros((n, probe[0].shape[0]))
        self.sc[:] = probe[0] if environment is None else 0.0
        self.waves = np.zeros((n, *probe[1].shape))
        self.gusts = np.zeros((n, *probe[2].shape))
        self.current = np.zeros((n, *probe[3].shape))

    def draw(self, i: int, rng: np.random.Generator) -> None:
        """Redraw row ``i`` from ``rng`` (nothing is drawn in calm water)."""
        if self.environment is None:
            return
        sc, wv, gu, cu = draw_tables(self.environment, self.vessel, self.coeffs, rng)
        self.sc[i], self.waves[i], self.gusts[i], self.current[i] = sc, wv, gu, cu
