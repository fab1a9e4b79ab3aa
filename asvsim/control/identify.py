"""Nomoto model identification from simulated open-loop manoeuvres.

:func:`identify_nomoto` runs open-loop manoeuvres of a vessel preset through the same 3-DOF
model and RK4 integrator as the missions (calm water, still air): a settle at the cruise trim,
a differential-thrust step in yaw moment, a zig-zag (the moment's sign flips whenever the
heading passes +-``zigzag_deg``) and a common-mode surge step. It fits the first-order Nomoto
model

    T r_dot + r = K N        (r yaw rate in rad/s, N yaw moment in N m)

by output-error least squares on the simulated yaw rate (ARX initial guess, then
:func:`scipy.optimize.least_squares` on the exact zero-order-hold response,
:func:`fit_first_order`), and the surge time constant by a least-squares fit of
``u0 + du (1 - exp(-t / tau_u))`` to the speed step. The moment used as input is the one the
thrusters actually deliver (their lag and the loss of thrust with advance speed included), so
the fit sees the hull alone. A directionally unstable hull gives T < 0 and K < 0 (K / T > 0):
the fit is done in ``a = -1/T``, ``b = K/T`` so both signs are allowed.
:func:`linearised_nomoto` gives the small-signal reference from the coefficients themselves.

The gains are designed in :mod:`asvsim.control.design`, the loop analysed in
:mod:`asvsim.control.analysis`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import control
import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from asvsim.errors import DesignError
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


def trimmed_state(
    pv: np.ndarray, speed_mps: float, dt: float, settle_s: float = SETTLE_S
) -> tuple[np.ndarray, float]:
    """State after ``settle_s`` at the cruise command of ``speed_mps`` (calm water, still air),
    heading and heading-error integral reset to 0; and that command."""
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
    x0, c0 = trimmed_state(pv, U, dt_s, settle_s)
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
