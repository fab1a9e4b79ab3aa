"""Analysis of a heading design: loop transfer functions, margins, predicted and simulated steps.

:func:`analyse` reports gain and phase margins (``control.margin``) of the loop broken at the
plant input, L(s) = (K_p + K_d s) G_thr(s) K / (s (T s + 1)) with the thruster lag
G_thr = 1 / (tau_T s + 1) (:func:`closed_loop`), the closed-loop bandwidth
(``control.bandwidth``) of psi / psi_d, the predicted heading step (``control.step_response``)
and, given the vessel, the simulated heading step of the full nonlinear model under the
mission's own control laws (PD, speed PI, yaw-first allocation with saturation,
:func:`simulate_heading_step`). :func:`asvsim.control.figures.analysis_figure` draws the two
steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import control
import numpy as np

from asvsim.config import defaults
from asvsim.control.identify import SETTLE_S, NomotoModel, trimmed_state
from asvsim.control.laws import (
    CONTROL_KEYS,
    NK,
    allocate,
    control_params,
    heading_pd,
    speed_pi,
)
from asvsim.guidance.laws import wrap
from asvsim.vessel import layout as L
from asvsim.vessel.integrator import rk4_step
from asvsim.vessel.pack import pack_vessel
from asvsim.vessel.params import VesselParams, derive_coefficients

if TYPE_CHECKING:  # annotations only: the gains are read as .kp and .kd
    from asvsim.control.design import HeadingGains

ANALYSIS_STEP_DEG = 10.0
PADE_ORDER = 2


def closed_loop(
    nomoto: NomotoModel, gains: HeadingGains, thruster_time_constant_s: float = 0.0, delay_s: float = 0.0
) -> dict:
    """Loop and closed-loop transfer functions of the heading loop.

    Parameters
    ----------
    nomoto, gains : the plant and the PD gains.
    thruster_time_constant_s : float
        First-order thruster lag in the loop, s (0: none).
    delay_s : float
        Pure delay in the loop (a second-order Pade approximant), s; the zero-order hold of a
        controller sampled every dt adds about dt / 2.

    Returns
    -------
    dict
        ``loop``: L(s) at the plant input; ``reference``: psi / psi_d; ``plant``: psi / N.
    """
    plant = control.tf([nomoto.K], [nomoto.T, 1.0, 0.0])
    if thruster_time_constant_s > 0:
        plant = plant * control.tf([1.0], [thruster_time_constant_s, 1.0])
    if delay_s > 0:
        num, den = control.pade(delay_s, PADE_ORDER)
        plant = plant * control.tf(num, den)
    pd = control.tf([gains.kd, gains.kp], [1.0])
    loop = pd * plant
    # psi = P N, N = K_p (psi_d - psi) - K_d s psi  ->  psi / psi_d = K_p P / (1 + (K_p + K_d s) P)
    reference = control.feedback(gains.kp * plant, control.tf([gains.kd, gains.kp], [gains.kp]))
    return {"loop": loop, "reference": reference, "plant": plant}


@dataclass
class Analysis:
    """Margins, bandwidth and step responses of a heading design (units in the names)."""

    gain_margin_dB: float
    phase_margin_deg: float
    gain_crossover_radps: float
    bandwidth_radps: float
    closed_loop_poles: np.ndarray
    step_deg: float
    predicted_t_s: np.ndarray
    predicted_psi_deg: np.ndarray
    simulated_t_s: np.ndarray | None = None
    simulated_psi_deg: np.ndarray | None = None
    simulated_moment_Nm: np.ndarray | None = None

    def as_dict(self) -> dict:
        """The scalar results (JSON-safe)."""
        d = {
            "gain_margin_dB": self.gain_margin_dB,
            "phase_margin_deg": self.phase_margin_deg,
            "gain_crossover_radps": self.gain_crossover_radps,
            "bandwidth_radps": self.bandwidth_radps,
            "closed_loop_poles": [[p.real, p.imag] for p in np.asarray(self.closed_loop_poles, complex)],
            "step_deg": self.step_deg,
        }
        if self.simulated_psi_deg is not None:
            d["predicted_vs_simulated_rmse_deg"] = self.step_mismatch_deg()
        return d

    def step_mismatch_deg(self) -> float:
        """RMS difference between the predicted and simulated heading steps, deg."""
        sim = np.interp(self.predicted_t_s, self.simulated_t_s, self.simulated_psi_deg)
        return float(np.sqrt(np.mean((sim - self.predicted_psi_deg) ** 2)))


def simulate_heading_step(
    vessel: VesselParams,
    gains: HeadingGains,
    step_deg: float = ANALYSIS_STEP_DEG,
    duration_s: float = 30.0,
    dt_s: float = 0.05,
    speed_mps: float | None = None,
    control_cfg: dict | None = None,
) -> dict[str, np.ndarray]:
    """Heading step of the full nonlinear model in calm water under the mission control laws.

    The vessel starts trimmed at ``speed_mps`` (default cruise) on heading 0 and is asked for
    ``step_deg``; the speed loop holds the speed. ``control_cfg`` supplies the [control] keys
    other than the heading gains (schema defaults otherwise).

    Returns
    -------
    dict
        t_s, psi_deg, N_Nm (commanded yaw moment), u_mps.
    """
    cfg = defaults(CONTROL_KEYS)
    cfg.update(control_cfg or {})
    co = derive_coefficients(vessel)
    pv = pack_vessel(vessel, co)
    U = vessel.cruise_speed_mps if speed_mps is None else float(speed_mps)
    x, _c0 = trimmed_state(pv, U, dt_s, SETTLE_S)
    cp = control_params({**cfg, "heading_kp": gains.kp, "heading_kd": gains.kd}, co.X_u, co.X_uu)
    cs = np.zeros(NK)
    psi_d = math.radians(step_deg)
    k, tmp = np.empty((4, L.NX)), np.empty(L.NX)
    n = int(round(duration_s / dt_s))
    out = np.empty((n, 4))
    for i in range(n):
        u = x[L.X_U]
        n_cmd = heading_pd(psi_d, x[L.X_PSI], x[L.X_R], cp)
        x_cmd = speed_pi(U, u, cp, cs, dt_s)
        c_p, c_s = allocate(x_cmd, n_cmd, u, pv)
        out[i] = (i * dt_s, math.degrees(wrap(x[L.X_PSI])), n_cmd, u)
        rk4_step(x, pv, dt_s, c_p, c_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, k, tmp)
    return {"t_s": out[:, 0], "psi_deg": out[:, 1], "N_Nm": out[:, 2], "u_mps": out[:, 3]}


def analyse(
    nomoto: NomotoModel,
    gains: HeadingGains,
    vessel: VesselParams | None = None,
    thruster_time_constant_s: float | None = None,
    step_deg: float = ANALYSIS_STEP_DEG,
    duration_s: float = 30.0,
    control_cfg: dict | None = None,
    control_period_s: float = 0.05,
) -> Analysis:
    """Margins, bandwidth and predicted (and, given ``vessel``, simulated) heading step.

    Parameters
    ----------
    nomoto : NomotoModel
    gains : HeadingGains
    vessel : VesselParams, optional
        When given, the nonlinear closed-loop step is simulated for comparison, and its
        thruster time constant enters the loop (unless ``thruster_time_constant_s`` is given).
    thruster_time_constant_s : float, optional
        First-order actuator lag in the loop, s (0: none).
    step_deg : float
        Heading step amplitude, deg.
    duration_s : float
        Length of the step responses, s.
    control_cfg : dict, optional
        [control] values for the simulated step (speed loop, moment limit).
    control_period_s : float
        Controller sample period, s; its zero-order hold enters the loop as a delay of half of
        it (what gives the margins a finite gain margin), and the simulated step uses it as dt.

    Returns
    -------
    Analysis
    """
    tau = (
        (vessel.thruster_time_constant_s if vessel is not None else 0.0)
        if thruster_time_constant_s is None
        else float(thruster_time_constant_s)
    )
    sys = closed_loop(nomoto, gains, tau, 0.5 * control_period_s)
    gm, pm, _wcg, wcp = control.margin(sys["loop"])
    gm_db = float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf")
    bw = float(control.bandwidth(sys["reference"]))
    t = np.linspace(0.0, duration_s, int(round(duration_s / 0.05)) + 1)
    resp = control.step_response(sys["reference"], T=t)
    pred = np.asarray(resp.outputs).ravel() * step_deg
    an = Analysis(
        gain_margin_dB=gm_db,
        phase_margin_deg=float(pm),
        gain_crossover_radps=float(wcp),
        bandwidth_radps=bw,
        closed_loop_poles=np.asarray(control.poles(sys["reference"])),
        step_deg=float(step_deg),
        predicted_t_s=t,
        predicted_psi_deg=pred,
    )
    if vessel is not None:
        sim = simulate_heading_step(
            vessel,
            gains,
            step_deg,
            duration_s,
            dt_s=control_period_s,
            control_cfg=control_cfg,
            speed_mps=nomoto.speed_mps if np.isfinite(nomoto.speed_mps) else None,
        )
        an.simulated_t_s, an.simulated_psi_deg, an.simulated_moment_Nm = (
            sim["t_s"],
            sim["psi_deg"],
            sim["N_Nm"],
        )
    return an
