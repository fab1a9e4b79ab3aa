"""Model-based heading-loop design: Nomoto identification, PD pole placement, loop analysis.

1. :func:`identify_nomoto` runs open-loop manoeuvres of a vessel preset through the same
   3-DOF model and RK4 integrator as the missions (calm water, still air): a settle at the
   cruise trim, a differential-thrust step in yaw moment, a zig-zag (the moment's sign flips
   whenever the heading passes +-``zigzag_deg``) and a common-mode surge step. It fits the
   first-order Nomoto model

       T r_dot + r = K N        (r yaw rate in rad/s, N yaw moment in N m)

   by output-error least squares on the simulated yaw rate (ARX initial guess, then
   :func:`scipy.optimize.least_squares` on the exact zero-order-hold response), and the surge
   time constant by a least-squares fit of ``u0 + du (1 - exp(-t / tau_u))`` to the speed step.
   The moment used as input is the one the thrusters actually deliver (their lag and the loss
   of thrust with advance speed included), so the fit sees the hull alone. A directionally
   unstable hull gives T < 0 and K < 0 (K / T > 0): the fit is done in ``a = -1/T``,
   ``b = K/T`` so both signs are allowed.
2. :func:`design_heading_pd` places the closed-loop poles of

       psi_dot = r,  r_dot = a r + b N,   N = K_p (psi_d - psi) - K_d r

   with python-control (``control.place``, ``control.acker`` for repeated poles) on the
   state-space model x = [psi - psi_d, r]: the state feedback u = -[k_1, k_2] x is exactly our
   controller with K_p = k_1 and the derivative K_d = k_2 acting on the measured yaw rate.
   The characteristic polynomial is s^2 + (b K_d - a) s + b K_p.
3. :func:`analyse` reports gain and phase margins (``control.margin``) of the loop broken at
   the plant input, L(s) = (K_p + K_d s) G_thr(s) K / (s (T s + 1)) with the thruster lag
   G_thr = 1 / (tau_T s + 1), the closed-loop bandwidth (``control.bandwidth``) of
   psi / psi_d, the predicted heading step (``control.step_response``) and, given the
   vessel, the simulated heading step of the full nonlinear model under the mission's own
   control laws (PD, speed PI, yaw-first allocation with saturation), for
   :func:`analysis_figure`.
4. :func:`design_path_following` closes the outer loop too: with the cross-track law
   linearised (psi_d = alpha - k d_e) and d_e_dot = U (psi - alpha), the state
   x = [d_e, psi - alpha, r] under N = K_p (psi_d - psi) - K_d r is a state feedback with
   gains [K_p k, K_p, K_d]; ``control.place`` puts the three poles on a Butterworth pattern
   whose radius :func:`radius_for_saturation` ties to the yaw-moment limit.
   :func:`design_guidance` turns k into the law's parameters (cross-track gain, lookahead
   1/k) and widens the blended law's heading scale so that steady crabbing in the scenario's
   current does not hand the command to pure pursuit (:func:`blend_heading_scale_deg`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from asvsim.config import defaults
from asvsim.control.laws import (
    CONTROL_KEYS,
    NK,
    allocate,
    control_params,
    heading_pd,
    speed_pi,
)
from asvsim.errors import DesignError
from asvsim.guidance.laws import GUIDANCE_KEYS, wrap
from asvsim.vessel import layout as L
from asvsim.vessel.integrator import rk4_step
from asvsim.vessel.pack import pack_vessel
from asvsim.vessel.params import VesselParams, derive_coefficients
from asvsim.vessel.thrusters import command_for_thrust, thrust_N

# identification manoeuvres (defaults of identify_nomoto)
STEP_MOMENT_FRACTION = 0.15  # yaw-moment step as a fraction of y_T x bollard thrust
SURGE_STEP_COMMAND = 0.05  # common-mode command step for the surge time constant
SETTLE_S = 60.0  # time at the cruise trim before each manoeuvre
STEP_DURATION_S = 40.0
ZIGZAG_DURATION_S = 120.0
SURGE_DURATION_S = 60.0
ZIGZAG_DEG = 10.0
# design defaults
DEFAULT_DAMPING_RATIO = 0.9
SATURATION_HEADING_ERROR_DEG = 15.0  # heading error at which K_p alone reaches the moment limit
CRAB_LOS_WEIGHT = 0.05  # largest LOS weight of the blended law while steadily crabbing
NOISE_SIGMAS = 3.0  # position-noise excursion (in std) the cross-track feedback may meet unsaturated
ANALYSIS_STEP_DEG = 10.0
PADE_ORDER = 2


@dataclass(frozen=True)
class NomotoModel:
    """First-order Nomoto yaw model r / N = K / (1 + T s) and the surge time constant.

    Attributes
    ----------
    K : float
        Yaw-rate gain, rad/s per N m (negative with T for a directionally unstable hull).
    T : float
        Yaw time constant, s.
    surge_time_constant_s : float
        Time constant of the surge speed after a small common-mode thrust step at cruise.
    surge_gain_mps_per_N : float
        Steady speed change per newton of (initial) surge-force step.
    speed_mps : float
        Forward speed at which the model was identified.
    yaw_rate_rmse_radps : float
        RMS misfit of the fitted model to the simulated yaw rate.
    vessel : str
        Preset name.
    data : dict
        The manoeuvre records (t_s, r_radps, N_Nm, u_mps, psi_rad, segment), for plots.
    """

    K: float
    T: float
    surge_time_constant_s: float = float("nan")
    surge_gain_mps_per_N: float = float("nan")
    speed_mps: float = float("nan")
    yaw_rate_rmse_radps: float = float("nan")
    vessel: str = ""
    data: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def a(self) -> float:
        """Yaw-rate pole a = -1/T (1/s)."""
        return -1.0 / self.T

    @property
    def b(self) -> float:
        """Input gain b = K/T (rad/s^2 per N m)."""
        return self.K / self.T

    def yaw_rate_tf(self) -> control.TransferFunction:
        """r(s) / N(s) = K / (T s + 1)."""
        return control.tf([self.K], [self.T, 1.0])

    def heading_ss(self) -> control.StateSpace:
        """State-space model x = [psi, r], input N (N m), output psi (rad)."""
        A = np.array([[0.0, 1.0], [0.0, self.a]])
        B = np.array([[0.0], [self.b]])
        return control.ss(A, B, np.array([[1.0, 0.0]]), np.zeros((1, 1)))

    def as_dict(self) -> dict:
        """The scalar attributes (JSON-safe)."""
        return {
            "K_radps_per_Nm": self.K,
            "T_s": self.T,
            "surge_time_constant_s": self.surge_time_constant_s,
            "surge_gain_mps_per_N": self.surge_gain_mps_per_N,
            "speed_mps": self.speed_mps,
            "yaw_rate_rmse_radps": self.yaw_rate_rmse_radps,
            "vessel": self.vessel,
        }


def linearised_nomoto(vessel: VesselParams, speed_mps: float | None = None) -> NomotoModel:
    """Nomoto K, T of the model's linear sway-yaw subsystem at forward speed ``speed_mps``.

    The linearisation of the 3-DOF model about straight running at ``U`` gives
    M_vr [v_dot, r_dot] = -N(U) [v, r] + [0, 1] N with M_vr the sway-yaw block of M and
    N(U) = D_L + the Coriolis/Munk terms (m - X_udot) U, (X_udot - Y_vdot) U, -Y_rdot' U.
    Its r / N transfer function K (1 + T_3 s) / ((1 + T_1 s)(1 + T_2 s)) reduces to the
    first-order Nomoto model with T = T_1 + T_2 - T_3 (Nomoto 1957). Without sway coupling
    this would be T = (I_z - N_rdot) / (-N_r), K = 1 / (-N_r).

    Parameters
    ----------
    vessel : VesselParams
    speed_mps : float, optional
        Forward speed (default: the vessel's cruise speed).

    Returns
    -------
    NomotoModel
        K, T and the speed (no surge constant).
    """
    c = derive_coefficients(vessel)
    U = vessel.cruise_speed_mps if speed_mps is None else float(speed_mps)
    yrd = 0.5 * (c.Y_rdot + c.N_vdot)
    n_mat = -np.array(
        [[c.Y_v, c.Y_r - (c.m - c.X_udot) * U], [c.N_v - (c.X_udot - c.Y_vdot) * U, c.N_r + yrd * U]]
    )
    m_vr = c.M[1:, 1:]
    A = -np.linalg.solve(m_vr, n_mat)
    B = np.linalg.solve(m_vr, np.array([[0.0], [1.0]]))
    sys = control.ss(A, B, np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    poles, zeros = control.poles(sys), control.zeros(sys)
    T = float(np.sum(-1.0 / np.real(poles)) - np.sum(-1.0 / np.real(zeros)))
    K = float(np.real(control.dcgain(sys)))
    return NomotoModel(K=K, T=T, speed_mps=U, vessel=vessel.name)


# --- open-loop manoeuvres -------------------------------------------------------------------


def _cruise_command(pv: np.ndarray, u: float) -> float:
    """Common thruster command that balances hull and still-air drag at speed ``u``."""
    drag = -pv[L.P_XU] * u - pv[L.P_XUU] * u * u + pv[L.P_WX] * u * u
    return command_for_thrust(0.5 * drag, u, pv)


def _simulate(
    x: np.ndarray,
    pv: np.ndarray,
    dt: float,
    seconds: float,
    commands: Callable[[np.ndarray], tuple[float, float]],
) -> dict[str, np.ndarray]:
    """Step the open-loop model in place, ``commands(x)`` giving (port, stbd) each step."""
    k, tmp = np.empty((4, L.NX)), np.empty(L.NX)
    n = int(round(seconds / dt))
    rec = np.empty((n, 5))
    for i in range(n):
        u = x[L.X_U]
        moment = pv[L.P_YT] * (thrust_N(x[L.X_CP], u, pv) - thrust_N(x[L.X_CS], u, pv))
        rec[i] = (i * dt, x[L.X_R], moment, u, x[L.X_PSI])
        cp, cs = commands(x)
        rk4_step(x, pv, dt, cp, cs, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, k, tmp)
    return {
        "t_s": rec[:, 0],
        "r_radps": rec[:, 1],
        "N_Nm": rec[:, 2],
        "u_mps": rec[:, 3],
        "psi_rad": rec[:, 4],
    }


def _trimmed_state(pv: np.ndarray, speed_mps: float, dt: float, settle_s: float) -> tuple[np.ndarray, float]:
    c0 = _cruise_command(pv, speed_mps)
    x = np.zeros(L.NX)
    x[L.X_U], x[L.X_CP], x[L.X_CS] = speed_mps, c0, c0
    _simulate(x, pv, dt, settle_s, lambda _x: (c0, c0))
    x[L.X_PSI] = 0.0
    x[L.X_EJ] = 0.0
    return x, c0


def _differential(pv: np.ndarray, c0: float, u0: float, moment_Nm: float) -> tuple[float, float]:
    """Commands giving yaw moment ``moment_Nm`` about the cruise trim at advance speed u0."""
    t0 = thrust_N(c0, u0, pv)
    half = 0.5 * moment_Nm / pv[L.P_YT]
    return command_for_thrust(t0 + half, u0, pv), command_for_thrust(t0 - half, u0, pv)


def _zoh_response(a: float, b: float, r0: float, n_in: np.ndarray, dt: float) -> np.ndarray:
    """Exact sampled response of r_dot = a r + b N with N held over each sample:
    r[k+1] = phi r[k] + gamma N[k], phi = exp(a dt), gamma = b (phi - 1) / a."""
    phi = math.exp(a * dt)
    gam = b * (phi - 1.0) / a if abs(a * dt) > 1e-12 else b * dt
    return lfilter([0.0, gam], [1.0, -phi], np.asarray(n_in, float), zi=[r0])[0]


def fit_first_order(segments: list[tuple[np.ndarray, np.ndarray]], dt: float) -> tuple[float, float, float]:
    """Least-squares fit of r_dot = a r + b N to sampled (r, N) records.

    Parameters
    ----------
    segments : list of (r, N) arrays
        Each a contiguous record sampled every ``dt`` seconds (r in rad/s, N in N m); the
        initial yaw rate of each is estimated with K and T.
    dt : float
        Sample period, s.

    Returns
    -------
    (K, T, rmse)
        Nomoto gain (rad/s per N m), time constant (s) and the RMS output error (rad/s).
    """
    # ARX initial guess: r[k+1] = phi r[k] + gam N[k]
    reg = np.vstack([np.column_stack([r[:-1], n[:-1]]) for r, n in segments])
    nxt = np.concatenate([r[1:] for r, _ in segments])
    (phi, gam), *_ = np.linalg.lstsq(reg, nxt, rcond=None)
    if not (0.0 < phi) or not np.isfinite(gam):
        raise DesignError(f"Nomoto fit: the yaw response is not first-order like (ARX pole {phi:.3g})")
    a0 = math.log(phi) / dt
    b0 = gam * a0 / (phi - 1.0) if abs(phi - 1.0) > 1e-12 else gam / dt
    scale_r = max(float(np.max(np.abs(nxt))), 1e-12)

    def resid(p: np.ndarray) -> np.ndarray:
        # p = [a, b, r0 of each segment] (scaled): the initial yaw rates are estimated too, so
        # noise on a first sample does not bias the fit (it would grow on an unstable hull)
        a, b = p[0] * abs(a0), p[1] * abs(b0)
        return (
            np.concatenate(
                [
                    _zoh_response(a, b, r0 * scale_r, n, dt) - r
                    for (r, n), r0 in zip(segments, p[2:], strict=True)
                ]
            )
            / scale_r
        )

    p0 = [a0 / abs(a0), b0 / abs(b0), *(r[0] / scale_r for r, _ in segments)]
    sol = least_squares(resid, p0, method="lm", xtol=1e-12, ftol=1e-12)
    a, b = sol.x[0] * abs(a0), sol.x[1] * abs(b0)
    if a == 0.0 or b == 0.0:
        raise DesignError("Nomoto fit: degenerate yaw model (a or b is zero)")
    rmse = float(np.sqrt(np.mean(sol.fun**2)) * scale_r)
    T = -1.0 / a
    return float(b * T), float(T), rmse


def _fit_surge(t: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(du, tau) of u(t) = u0 + du (1 - exp(-t / tau)) by least squares."""
    u0 = u[0]
    du0 = u[-1] - u0
    t63 = t[int(np.argmax(np.abs(u - u0) >= 0.632 * abs(du0)))] or t[1]

    def resid(p):
        return (u0 + p[0] * (1.0 - np.exp(-t / p[1])) - u) / max(abs(du0), 1e-12)

    sol = least_squares(resid, [du0, t63], bounds=([-np.inf, 1e-3], [np.inf, np.inf]))
    return float(sol.x[0]), float(sol.x[1])


def identify_nomoto(
    vessel: VesselParams,
    speed_mps: float | None = None,
    step_moment_Nm: float | None = None,
    zigzag_deg: float = ZIGZAG_DEG,
    dt_s: float = 0.05,
    settle_s: float = SETTLE_S,
    step_duration_s: float = STEP_DURATION_S,
    zigzag_duration_s: float = ZIGZAG_DURATION_S,
    surge_duration_s: float = SURGE_DURATION_S,
) -> NomotoModel:
    """Identify the first-order Nomoto model and the surge time constant of a vessel.

    Parameters
    ----------
    vessel : VesselParams
        The craft (a preset, possibly with overrides).
    speed_mps : float, optional
        Forward speed of the trim (default: the vessel's cruise speed).
    step_moment_Nm : float, optional
        Yaw-moment amplitude of the step and the zig-zag (default
        ``STEP_MOMENT_FRACTION * y_T * bollard thrust``: a small-signal manoeuvre).
    zigzag_deg : float
        Heading at which the zig-zag reverses the moment (deg either side of the start).
    dt_s : float
        Integration and sample step, s.
    settle_s, step_duration_s, zigzag_duration_s, surge_duration_s : float
        Durations of the trim settle and the three manoeuvres, s.

    Returns
    -------
    NomotoModel
        K (rad/s per N m), T (s), surge time constant (s) and gain, the fit misfit and the
        manoeuvre records in ``data``.
    """
    pv = pack_vessel(vessel)
    U = vessel.cruise_speed_mps if speed_mps is None else float(speed_mps)
    if not U > 0:
        raise DesignError(f"identify_nomoto: speed_mps = {U!r} must be positive")
    moment = (
        STEP_MOMENT_FRACTION * vessel.y_thruster_m * vessel.bollard_thrust_N
        if step_moment_Nm is None
        else float(step_moment_Nm)
    )
    x0, c0 = _trimmed_state(pv, U, dt_s, settle_s)
    u0 = float(x0[L.X_U])
    cmd_pos = _differential(pv, c0, u0, moment)
    cmd_neg = _differential(pv, c0, u0, -moment)
    step = _simulate(x0.copy(), pv, dt_s, step_duration_s, lambda _x: cmd_pos)
    limit = math.radians(zigzag_deg)
    sign = [1.0]

    def zigzag(x: np.ndarray) -> tuple[float, float]:
        if sign[0] > 0 and x[L.X_PSI] > limit:
            sign[0] = -1.0
        elif sign[0] < 0 and x[L.X_PSI] < -limit:
            sign[0] = 1.0
        return cmd_pos if sign[0] > 0 else cmd_neg

    zz = _simulate(x0.copy(), pv, dt_s, zigzag_duration_s, zigzag)
    K, T, rmse = fit_first_order([(step["r_radps"], step["N_Nm"]), (zz["r_radps"], zz["N_Nm"])], dt_s)
    c1 = c0 + SURGE_STEP_COMMAND
    surge = _simulate(x0.copy(), pv, dt_s, surge_duration_s, lambda _x: (c1, c1))
    du, tau_u = _fit_surge(surge["t_s"], surge["u_mps"])
    dx = 2.0 * (thrust_N(c1, u0, pv) - thrust_N(c0, u0, pv))
    data = {"step": step, "zigzag": zz, "surge": surge, "dt_s": dt_s, "moment_Nm": moment}
    return NomotoModel(
        K=K,
        T=T,
        surge_time_constant_s=tau_u,
        surge_gain_mps_per_N=du / dx,
        speed_mps=u0,
        yaw_rate_rmse_radps=rmse,
        vessel=vessel.name,
        data=data,
    )


# --- design ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class HeadingGains:
    """PD heading gains and the closed-loop poles they were placed at.

    Attributes
    ----------
    kp : float
        Proportional gain, N m/rad.
    kd : float
        Derivative gain on the yaw rate, N m s/rad.
    natural_frequency_radps, damping_ratio : float
        The requested second-order pole pair.
    poles : tuple of complex
        The requested closed-loop poles (1/s).
    """

    kp: float
    kd: float
    natural_frequency_radps: float
    damping_ratio: float
    poles: tuple

    def overrides(self) -> dict[str, float]:
        """Scenario overrides setting these gains."""
        return {"control.heading_kp": float(self.kp), "control.heading_kd": float(self.kd)}


def desired_poles(natural_frequency_radps: float, damping_ratio: float) -> np.ndarray:
    """Roots of s^2 + 2 zeta omega_n s + omega_n^2 (1/s)."""
    wn, z = float(natural_frequency_radps), float(damping_ratio)
    if not (wn > 0 and z > 0):
        raise DesignError(f"natural_frequency_radps = {wn!r} and damping_ratio = {z!r} must be positive")
    return np.roots([1.0, 2.0 * z * wn, wn * wn])


def design_heading_pd(
    nomoto: NomotoModel, natural_frequency_radps: float, damping_ratio: float = DEFAULT_DAMPING_RATIO
) -> HeadingGains:
    """PD heading gains placing the closed-loop poles at omega_n, zeta (python-control).

    Parameters
    ----------
    nomoto : NomotoModel
        The yaw model.
    natural_frequency_radps : float
        omega_n of the closed heading loop, rad/s.
    damping_ratio : float
        zeta of the closed heading loop.

    Returns
    -------
    HeadingGains
        kp (N m/rad), kd (N m s/rad).

    Raises
    ------
    DesignError
        If the poles need a negative gain (the hull alone is already faster or more damped).
    """
    poles = desired_poles(natural_frequency_radps, damping_ratio)
    sys = nomoto.heading_ss()
    if np.isclose(poles[0], poles[1], rtol=1e-9, atol=1e-12):
        k = np.asarray(control.acker(sys.A, sys.B, poles))
    else:
        k = np.asarray(control.place(sys.A, sys.B, poles))
    kp, kd = float(np.real(k.ravel()[0])), float(np.real(k.ravel()[1]))
    if kp < 0 or kd < 0:
        raise DesignError(
            f"poles omega_n = {natural_frequency_radps:g} rad/s, zeta = {damping_ratio:g} need "
            f"kp = {kp:.4g}, kd = {kd:.4g} (negative); ask for a faster or more damped loop"
        )
    return HeadingGains(
        kp, kd, float(natural_frequency_radps), float(damping_ratio), tuple(complex(p) for p in poles)
    )


def natural_frequency_for_saturation(
    nomoto: NomotoModel,
    max_yaw_moment_Nm: float,
    saturation_heading_error_deg: float = SATURATION_HEADING_ERROR_DEG,
) -> float:
    """omega_n whose K_p = b^-1 omega_n^2 reaches ``max_yaw_moment_Nm`` at the given heading error.

    This ties the design bandwidth to the actuator: the P term alone saturates only for heading
    errors beyond ``saturation_heading_error_deg`` (the linear design then holds for the
    tracking errors between waypoint switches).
    """
    kp = max_yaw_moment_Nm / math.radians(saturation_heading_error_deg)
    return math.sqrt(nomoto.b * kp)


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
    x, _c0 = _trimmed_state(pv, U, dt_s, SETTLE_S)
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


def analysis_figure(analysis: Analysis, path: str | Path, title: str = "") -> Path:
    """Predicted (Nomoto + PD) against simulated (nonlinear 3-DOF) heading step, PNG."""
    from asvsim import plots

    plt = plots.plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(
        analysis.predicted_t_s, analysis.predicted_psi_deg, label="predicted (Nomoto + PD, python-control)"
    )
    if analysis.simulated_psi_deg is not None:
        a1.plot(analysis.simulated_t_s, analysis.simulated_psi_deg, "--", label="simulated (3-DOF nonlinear)")
        a2.plot(analysis.simulated_t_s, analysis.simulated_moment_Nm, color="C1")
    a1.axhline(analysis.step_deg, color="0.6", lw=0.8)
    a1.set_ylabel("heading [deg]")
    a1.set_title(
        title
        or f"heading step {analysis.step_deg:g} deg: GM {analysis.gain_margin_dB:.1f} dB, "
        f"PM {analysis.phase_margin_deg:.1f} deg, bandwidth {analysis.bandwidth_radps:.2f} rad/s"
    )
    a1.legend(fontsize=8)
    a2.set_ylabel("yaw moment command [N m]")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    return plots.save(fig, Path(path))


# --- path following (heading loop + kinematic cross-track loop) --------------------------------


@dataclass(frozen=True)
class PathGains:
    """Heading PD gains and the cross-track gain of a path-following pole placement.

    Attributes
    ----------
    kp : float
        N m/rad. kd : float, N m s/rad. cross_track_gain_per_m : float, 1/m.
    radius_radps : float
        Radius of the third-order Butterworth pole pattern, rad/s.
    poles : tuple of complex
        The placed closed-loop poles (1/s).
    """

    kp: float
    kd: float
    cross_track_gain_per_m: float
    radius_radps: float
    poles: tuple

    def heading_gains(self) -> HeadingGains:
        """The heading part as :class:`HeadingGains` (omega_n, zeta of the complex pair)."""
        pair = [p for p in self.poles if abs(p.imag) > 0]
        wn = abs(pair[0]) if pair else self.radius_radps
        zeta = -pair[0].real / wn if pair else 1.0
        return HeadingGains(self.kp, self.kd, float(wn), float(zeta), self.poles)


def path_following_ss(nomoto: NomotoModel, speed_mps: float) -> control.StateSpace:
    """Linear path-following model about the straight line at speed U.

    x = [d_e, psi - alpha, r]: d_e_dot = U (psi - alpha), (psi - alpha)_dot = r,
    r_dot = a r + b N. With psi_d = alpha - k d_e (the cross-track law linearised) the
    controller N = K_p (psi_d - psi) - K_d r is the state feedback u = -[K_p k, K_p, K_d] x.
    """
    A = np.array([[0.0, speed_mps, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, nomoto.a]])
    B = np.array([[0.0], [0.0], [nomoto.b]])
    return control.ss(A, B, np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1)))


def butterworth_poles(radius_radps: float) -> np.ndarray:
    """Third-order Butterworth poles on a circle of ``radius_radps``: -w and w e^(+-j 2 pi / 3)."""
    w = float(radius_radps)
    return np.array(
        [-w, complex(-0.5 * w, 0.5 * math.sqrt(3.0) * w), complex(-0.5 * w, -0.5 * math.sqrt(3.0) * w)]
    )


def design_path_following(nomoto: NomotoModel, speed_mps: float, radius_radps: float) -> PathGains:
    """K_p, K_d and the cross-track gain k placing the three path-following poles (python-control).

    The poles of :func:`path_following_ss` under u = -F x are put on a third-order
    Butterworth pattern of radius ``radius_radps`` with ``control.place``; then
    K_p = F_2, K_d = F_3, k = F_1 / F_2. In closed form: K_p = 2 w^2 / b,
    K_d = (2 w + a) / b, k = w / (2 U).

    Raises
    ------
    DesignError
        If a gain comes out negative.
    """
    if not (radius_radps > 0 and speed_mps > 0):
        raise DesignError(f"radius_radps = {radius_radps!r} and speed_mps = {speed_mps!r} must be positive")
    poles = butterworth_poles(radius_radps)
    sys = path_following_ss(nomoto, speed_mps)
    f = np.real(np.asarray(control.place(sys.A, sys.B, poles)).ravel())
    if np.any(f < -1e-9 * np.max(np.abs(f))) or f[0] <= 0 or f[1] <= 0:
        raise DesignError(
            f"path-following poles at radius {radius_radps:g} rad/s need gains {f.tolist()} "
            "(not all positive); ask for a faster loop"
        )
    f = np.maximum(f, 0.0)  # a derivative gain of -1e-15 is zero
    return PathGains(
        float(f[1]), float(f[2]), float(f[0] / f[1]), float(radius_radps), tuple(complex(p) for p in poles)
    )


def radius_for_saturation(
    nomoto: NomotoModel,
    max_yaw_moment_Nm: float,
    saturation_heading_error_deg: float = SATURATION_HEADING_ERROR_DEG,
) -> float:
    """Butterworth radius whose K_p = 2 w^2 / b reaches the moment limit at the given heading error."""
    kp = max_yaw_moment_Nm / math.radians(saturation_heading_error_deg)
    return math.sqrt(nomoto.b * kp / 2.0)


def radius_for_position_noise(
    nomoto: NomotoModel,
    speed_mps: float,
    max_yaw_moment_Nm: float,
    position_std_m: float,
    n_sigma: float = NOISE_SIGMAS,
) -> float:
    """Butterworth radius whose cross-track feedback meets ``n_sigma`` of position noise unsaturated.

    Guidance and control run on the navigation estimate, so a cross-track estimate error
    d_hat enters the yaw moment through the loop gain on d_e, ``K_p k``; with the Butterworth
    gains of :func:`design_path_following` that gain is ``K_p k = w^3 / (b U)``. Asking that an
    error of ``n_sigma`` position standard deviations alone stays within the moment limit,
    ``(w^3 / (b U)) n_sigma sigma_d <= N_max``, gives ``w = (N_max b U / (n_sigma sigma_d))^(1/3)``.
    Faster loops turn the estimate's noise into thruster work (and into true cross-track
    error) instead of path following.

    Parameters
    ----------
    nomoto : NomotoModel
        Identified yaw model (its ``b = K / T``).
    speed_mps : float
        Mission speed U, m/s.
    max_yaw_moment_Nm : float
        The controller's yaw-moment limit, N m.
    position_std_m : float
        Standard deviation of the horizontal position the guidance reads, m (the GNSS fix
        noise is the conservative choice: the filtered estimate is no worse).
    n_sigma : float
        Excursion, in standard deviations, that must not saturate the moment.

    Returns
    -------
    float
        Radius w, rad/s (``inf`` for a noise-free position).

    Raises
    ------
    DesignError
        For a non-positive or non-finite speed, moment limit, ``n_sigma`` or Nomoto ``b`` (a
        directionally unstable fit), or a negative / NaN position std.
    """
    for name, value in (
        ("speed_mps", speed_mps),
        ("max_yaw_moment_Nm", max_yaw_moment_Nm),
        ("n_sigma", n_sigma),
        ("nomoto.b", nomoto.b),
    ):
        if not (math.isfinite(value) and value > 0):
            raise DesignError(f"radius_for_position_noise: {name} = {value!r} must be finite and > 0")
    if not (math.isfinite(position_std_m) and position_std_m >= 0):
        raise DesignError(
            f"radius_for_position_noise: position_std_m = {position_std_m!r} must be finite and >= 0"
        )
    if position_std_m == 0:
        return math.inf
    return (max_yaw_moment_Nm * nomoto.b * speed_mps / (n_sigma * position_std_m)) ** (1.0 / 3.0)


def crab_angle_rad(current_speed_mps: float, speed_mps: float) -> float:
    """Steady crab angle asin(V_c / U) for a beam current of ``current_speed_mps`` (rad)."""
    return math.asin(min(current_speed_mps / speed_mps, 1.0))


def blend_heading_scale_deg(crab_rad: float, floor_deg: float, max_weight: float = CRAB_LOS_WEIGHT) -> float:
    """sigma_psi of the blended law such that steady crabbing keeps the LOS weight below ``max_weight``.

    While the vessel crabs at angle beta to hold the line, the bow is beta off the path and
    the blending weight w = 1 - exp(-(beta / sigma_psi)^2) would hand part of the command to
    pure pursuit, which does not compensate the current. sigma_psi >= beta / sqrt(-ln(1 - w_max)).
    """
    need = math.degrees(crab_rad) / math.sqrt(-math.log(1.0 - max_weight))
    return max(floor_deg, need)


# --- guidance ---------------------------------------------------------------------------------


def _guidance_blended(gains: PathGains, crab_rad: float, cfg: dict) -> dict[str, float]:
    return {
        "guidance.cross_track_gain_per_m": gains.cross_track_gain_per_m,
        "guidance.blend_heading_scale_deg": blend_heading_scale_deg(crab_rad, cfg["blend_heading_scale_deg"]),
    }


def _guidance_lookahead(gains: PathGains, crab_rad: float, cfg: dict) -> dict[str, float]:
    return {"guidance.lookahead_m": 1.0 / gains.cross_track_gain_per_m}


GUIDANCE_DESIGN: dict[str, Callable[[PathGains, float, dict], dict[str, float]]] = {
    "blended": _guidance_blended,
    "lookahead": _guidance_lookahead,  # psi_d = alpha - atan(d_e / Delta): k = 1 / Delta
    "ilos": _guidance_lookahead,
    "los": lambda _g, _c, _cfg: {},
}


def design_guidance(
    law: str, gains: PathGains, crab_rad: float = 0.0, guidance_cfg: dict | None = None
) -> dict[str, float]:
    """Guidance parameters of law ``law`` from a path-following design.

    Parameters
    ----------
    law : str
        Guidance law (a key of :data:`GUIDANCE_DESIGN`).
    gains : PathGains
        The path-following pole placement (its cross-track gain k).
    crab_rad : float
        Largest steady crab angle expected (rad), for the blended law's sigma_psi.
    guidance_cfg : dict, optional
        The scenario's [guidance] values (floors for the blending scales).

    Returns
    -------
    dict
        Scenario overrides (``guidance.cross_track_gain_per_m`` and
        ``guidance.blend_heading_scale_deg``, or ``guidance.lookahead_m``).
    """
    if law not in GUIDANCE_DESIGN:
        raise DesignError(f"guidance law {law!r}: allowed {', '.join(GUIDANCE_DESIGN)}")
    cfg = defaults(GUIDANCE_KEYS)
    cfg.update(guidance_cfg or {})
    return GUIDANCE_DESIGN[law](gains, crab_rad, cfg)
