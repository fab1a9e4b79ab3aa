"""Model-based heading and path-following design by pole placement (python-control).

1. :func:`design_heading_pd` places the closed-loop poles of

       psi_dot = r,  r_dot = a r + b N,   N = K_p (psi_d - psi) - K_d r

   with python-control (``control.place``, ``control.acker`` for repeated poles) on the
   state-space model x = [psi - psi_d, r]: the state feedback u = -[k_1, k_2] x is exactly our
   controller with K_p = k_1 and the derivative K_d = k_2 acting on the measured yaw rate.
   The characteristic polynomial is s^2 + (b K_d - a) s + b K_p.
2. :func:`design_path_following` closes the outer loop too: with the cross-track law
   linearised (psi_d = alpha - k d_e) and d_e_dot = U (psi - alpha), the state
   x = [d_e, psi - alpha, r] under N = K_p (psi_d - psi) - K_d r is a state feedback with
   gains [K_p k, K_p, K_d]; ``control.place`` puts the three poles on a Butterworth pattern
   whose radius :func:`radius_for_saturation` ties to the yaw-moment limit (and
   :func:`radius_for_position_noise` to the noise of the position guidance reads).
   :func:`design_guidance` turns k into the law's parameters (cross-track gain, lookahead
   1/k) and widens the blended law's heading scale so that steady crabbing in the scenario's
   current does not hand the command to pure pursuit (:func:`blend_heading_scale_deg`).

The plant a = -1/T, b = K/T is the Nomoto model identified in :mod:`asvsim.control.identify`;
:mod:`asvsim.control.analysis` checks a design (margins, predicted and simulated steps) and
:mod:`asvsim.control.figures` draws it. Their public names are re-exported here, so
``from asvsim.control.design import identify_nomoto, analyse, analysis_figure`` keeps working.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np

from asvsim.config import defaults
from asvsim.control.analysis import (  # noqa: F401 - re-exported
    ANALYSIS_STEP_DEG,
    PADE_ORDER,
    Analysis,
    analyse,
    closed_loop,
    simulate_heading_step,
)
from asvsim.control.figures import analysis_figure  # noqa: F401 - re-exported
from asvsim.control.identify import (  # noqa: F401 - re-exported
    SETTLE_S,
    STEP_DURATION_S,
    STEP_MOMENT_FRACTION,
    SURGE_DURATION_S,
    SURGE_STEP_COMMAND,
    ZIGZAG_DEG,
    ZIGZAG_DURATION_S,
    NomotoModel,
    fit_first_order,
    identify_nomoto,
    linearised_nomoto,
)
from asvsim.errors import DesignError
from asvsim.guidance.laws import GUIDANCE_KEYS

DEFAULT_DAMPING_RATIO = 0.9
SATURATION_HEADING_ERROR_DEG = 15.0  # heading error at which K_p alone reaches the moment limit
CRAB_LOS_WEIGHT = 0.05  # largest LOS weight of the blended law while steadily crabbing
NOISE_SIGMAS = 3.0  # position-noise excursion (in std) the cross-track feedback may meet unsaturated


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
