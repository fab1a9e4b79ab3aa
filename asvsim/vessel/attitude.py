"""Roll and pitch of the catamaran along a simulated track.

Roll and pitch do not feed back into the 3-DOF manoeuvring model, so they are computed from
the recorded track (vectorised, at the record rate):

    phi   = phi_static + phi_turn + phi_wave,     theta = theta_static + theta_wave

- static heel / trim from payload imbalance (scenario keys heel_deg, trim_deg);
- heel in a turn: the centrifugal reaction m u r acts at G, the lateral hydrodynamic force at
  mid-draft, so phi_turn = -u r (KG - T/2) / (g GM_T) (outward heel; small for a catamaran);
- waves: each component of the wave spectrum tilts the water surface; the slope felt between the
  two hulls (roll) and between bow and stern (pitch) is the finite-difference slope
  (zeta(+a) - zeta(-a)) / 2a across the hull spacing / length, and the hull answers as a damped
  second-order system, H(w_e) = 1 / (1 - (w_e/w_n)^2 + 2 i zeta_n w_e/w_n) at the encounter
  frequency w_e = w - k u cos(beta_r). Positive roll is starboard down (a surface rising to
  starboard lifts the starboard hull: roll negative); positive pitch is bow up.
"""

from __future__ import annotations

import numpy as np

from asvsim.vessel.disturbances import W_BETA, W_K, W_OMEGA, W_PHASE, W_ZETA
from asvsim.vessel.params import GRAVITY_MPS2, Coefficients, VesselParams

CHUNK_ROWS = 20000


def _response(omega_e: np.ndarray, period_s: float, damping: float) -> np.ndarray:
    """Complex response H(w_e) of a damped oscillator to a component of signed encounter
    frequency w_e: when the craft overtakes a component (w_e < 0) its phase turns the other way,
    which is the complex conjugate of the response at |w_e|."""
    wn = 2 * np.pi / period_s
    r = np.abs(omega_e) / wn
    h = 1.0 / (1.0 - r**2 + 2j * damping * r)
    return np.where(omega_e < 0, np.conj(h), h)


def roll_pitch(
    time_s: np.ndarray,
    north_m: np.ndarray,
    east_m: np.ndarray,
    psi_rad: np.ndarray,
    u_mps: np.ndarray,
    r_radps: np.ndarray,
    vessel: VesselParams,
    coeffs: Coefficients,
    waves: np.ndarray,
    heel_rad: float = 0.0,
    trim_rad: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (rad) along a track.

    Parameters
    ----------
    time_s, north_m, east_m, psi_rad, u_mps, r_radps : (n,) arrays
        The recorded track (u through the water).
    vessel, coeffs : the craft and its derived coefficients (GM, natural periods).
    waves : (K, NW) wave components of :func:`asvsim.vessel.disturbances.draw_tables`.
    heel_rad, trim_rad : static heel and trim.

    Returns
    -------
    (roll, pitch) : (n,) arrays in radians.
    """
    T = vessel.draft_m
    kg = T + vessel.cg_height_above_waterline_m
    roll = heel_rad - u_mps * r_radps * (kg - 0.5 * T) / (GRAVITY_MPS2 * coeffs.GM_T_m)
    pitch = np.full_like(roll, trim_rad)
    if len(waves) == 0:
        return roll, pitch
    a_roll, a_pitch = vessel.hull_offset_m, 0.5 * vessel.length_m
    out_r, out_p = np.empty_like(roll), np.empty_like(roll)
    for s in range(0, len(time_s), CHUNK_ROWS):
        sl = slice(s, s + CHUNK_ROWS)
        t, n, e, psi, u = (a[sl, None] for a in (time_s, north_m, east_m, psi_rad, u_mps))
        k, beta, zeta = waves[:, W_K], waves[:, W_BETA], waves[:, W_ZETA]
        theta = waves[:, W_OMEGA] * t - k * (n * np.cos(beta) + e * np.sin(beta)) + waves[:, W_PHASE]
        br = beta - psi
        kx, ky = k * np.cos(br), k * np.sin(br)
        omega_e = waves[:, W_OMEGA] - kx * u
        # elevation zeta cos(theta - k.x); finite-difference slope across +-a: zeta sin(theta) sin(k a)/a
        slope_y = zeta * np.sin(ky * a_roll) / a_roll
        slope_x = zeta * np.sin(kx * a_pitch) / a_pitch
        hr = _response(omega_e, coeffs.roll_period_s, vessel.roll_damping_ratio)
        hp = _response(omega_e, coeffs.pitch_period_s, vessel.pitch_damping_ratio)
        phase = np.exp(1j * theta)
        # Re(H * slope * e^{i theta}) with slope ~ sin(theta) -> use -i e^{i theta}
        out_r[sl] = -np.sum(np.real(hr * slope_y * (-1j) * phase), axis=1)
        out_p[sl] = np.sum(np.real(hp * slope_x * (-1j) * phase), axis=1)
    return roll + out_r, pitch + out_p
