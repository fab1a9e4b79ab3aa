"""Environmental loads: current, gusty wind and irregular waves, by harmonic superposition.

Each disturbance is a mean plus a sum of harmonic components drawn once per vessel from its
own Generator (frequencies, amplitudes from a spectrum, random phases), so a run is fixed by
the seed and a vessel's loads do not depend on how many vessels run beside it.

Waves (deep water, k = omega^2 / g): a JONSWAP spectrum of significant height H_s and peak
period T_p, spread about a mean direction with a cos^2 law. For wavelengths long against the
hull cross-section, each component loads the craft like a Morison inertia force on a slender
body of length L: the fluid acceleration a = g k zeta e^(-k T/2) at mid-draft, integrated
along the hull with the phase lag k cos(beta_r) x,

    X = -(rho nabla + A_11) a cos(beta_r) sinc(kappa h) sin(theta)
    Y = -(rho nabla + A_22) a sin(beta_r) sinc(kappa h) sin(theta)
    N = (rho nabla + A_22)/L a sin(beta_r) cos(theta) 2 [sin(kappa h) - kappa h cos(kappa h)] / kappa^2

with beta_r the wave direction relative to the bow, kappa = k cos(beta_r), h = L/2 and
theta = omega t - k (x cos beta + y sin beta) + phi evaluated at the vessel's position (so
encounter frequency comes out by itself). The mean second-order drift force pushes along the
mean wave direction on both demihulls (beam b, draft T):
F = 2 sum_k 0.5 rho g zeta_k^2 R_k^2 (L |sin beta_r| + b |cos beta_r|), with the reflected-energy
fraction R_k^2 = s^3 / (1 + s^3) (1 - e^(-2 k T)), s = k b / 2: a slender section reflects
little while its beam is small against the wavelength (the drift of a vertical cylinder grows
as (k a)^3 in that limit, MacCamy-Fuchs), a wide one reflects all the energy above its draft.

Wind: a mean speed and direction plus longitudinal gusts from a von Karman spectrum of
turbulence intensity I_u and integral length L_u. Current: a mean velocity plus slow
sinusoidal variation of its speed and direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asvsim.jit import kernel
from asvsim.vessel.params import GRAVITY_MPS2, Coefficients, VesselParams

# wave component columns
W_ACC, W_OMEGA, W_K, W_BETA, W_PHASE, W_ZETA = range(6)
NW = 6
# gust / current-variation component columns: amplitude, angular frequency, phase
H_AMP, H_OMEGA, H_PHASE = range(3)
# per-vessel environment scalars
(E_CUR_SPEED, E_CUR_DIR, E_CUR_DIR_AMP, E_CUR_VAR, E_WIND_SPEED, E_WIND_DIR, E_MASS_X, E_MASS_Y,
 E_HALF_L, E_DRIFT, E_DRIFT_DIR, E_BEAM) = range(12)  # fmt: skip
NE = 12

JONSWAP_GAMMA = 3.3
WAVE_BAND = (0.6, 3.0)  # component frequencies as multiples of the peak frequency
GUST_BAND_HZ = (0.002, 0.5)


@dataclass(frozen=True)
class Environment:
    """Disturbance settings of a scenario (NED; directions in radians, clockwise from north).

    Attributes
    ----------
    current_speed_mps, current_direction_rad : mean current, direction it flows toward.
    current_variation : relative amplitude of the slow speed variation (0..1).
    current_direction_variation_rad : amplitude of the slow direction swing.
    current_period_s : period of the slowest current variation.
    wind_speed_mps, wind_direction_rad : mean wind, direction it comes FROM (meteorological).
    gust_intensity : turbulence intensity sigma_u / U (0 = steady wind).
    gust_length_m : integral length scale of the gusts.
    wave_height_m, wave_period_s : significant height H_s and peak period T_p (0 = calm).
    wave_direction_rad : mean direction the waves come FROM.
    wave_spread_rad : half-width of the cos^2 directional spreading.
    wave_components, gust_components, current_components : harmonic counts.
    """

    current_speed_mps: float = 0.0
    current_direction_rad: float = 0.0
    current_variation: float = 0.0
    current_direction_variation_rad: float = 0.0
    current_period_s: float = 1800.0
    wind_speed_mps: float = 0.0
    wind_direction_rad: float = 0.0
    gust_intensity: float = 0.0
    gust_length_m: float = 50.0
    wave_height_m: float = 0.0
    wave_period_s: float = 2.0
    wave_direction_rad: float = 0.0
    wave_spread_rad: float = math.radians(30.0)
    wave_components: int = 24
    gust_components: int = 16
    current_components: int = 3


def jonswap(omega: np.ndarray, hs: float, tp: float, gamma: float = JONSWAP_GAMMA) -> np.ndarray:
    """JONSWAP spectral density S(omega) (m^2 s / rad), normalised so that 4 sqrt(m0) = H_s."""
    wp = 2 * np.pi / tp
    sigma = np.where(omega <= wp, 0.07, 0.09)
    shape = (
        np.exp(-1.25 * (wp / omega) ** 4)
        / omega**5
        * gamma ** np.exp(-((omega - wp) ** 2) / (2 * sigma**2 * wp**2))
    )
    w = np.linspace(0.2 * wp, 6 * wp, 4000)
    sw = np.where(w <= wp, 0.07, 0.09)
    ref = np.exp(-1.25 * (wp / w) ** 4) / w**5 * gamma ** np.exp(-((w - wp) ** 2) / (2 * sw**2 * wp**2))
    m0 = np.trapezoid(ref, w)
    return shape * (hs**2 / 16.0) / m0


def drift_reflection(k: np.ndarray, beam_m: float, draft_m: float) -> np.ndarray:
    """Fraction of incident wave energy a demihull reflects (see module doc), 0..1."""
    s3 = (0.5 * k * beam_m) ** 3
    return s3 / (1.0 + s3) * (1.0 - np.exp(-2.0 * k * draft_m))


@dataclass(frozen=True)
class DisturbanceTables:
    """Per-vessel arrays for the kernels: scalars (N, NE), waves (N, K, NW), gusts, current."""

    scalars: np.ndarray
    waves: np.ndarray
    gusts: np.ndarray
    current: np.ndarray


def draw_tables(
    env: Environment, vessel: VesselParams, coeffs: Coefficients, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Draw one vessel's disturbance components from ``rng``.

    Returns
    -------
    scalars (NE,), waves (K_w, NW), gusts (K_g, 3), current (K_c, 3)
    """
    rho, g = vessel.water_density_kgpm3, GRAVITY_MPS2
    T = vessel.draft_m
    sc = np.zeros(NE)
    sc[E_CUR_SPEED] = env.current_speed_mps
    sc[E_CUR_DIR] = env.current_direction_rad
    sc[E_CUR_DIR_AMP] = env.current_direction_variation_rad
    sc[E_WIND_SPEED] = env.wind_speed_mps
    sc[E_WIND_DIR] = env.wind_direction_rad
    rn = rho * vessel.displacement_m3
    sc[E_MASS_X] = rn - coeffs.X_udot
    sc[E_MASS_Y] = rn - coeffs.Y_vdot
    sc[E_HALF_L] = 0.5 * vessel.length_m
    sc[E_BEAM] = vessel.demihull_beam_m
    # waves
    if env.wave_height_m > 0 and env.wave_components > 0:
        K = env.wave_components
        wp = 2 * np.pi / env.wave_period_s
        edges = np.linspace(WAVE_BAND[0] * wp, WAVE_BAND[1] * wp, K + 1)
        dw = np.diff(edges)
        omega = edges[:-1] + rng.uniform(0.0, 1.0, K) * dw  # jittered: no repeat period
        zeta = np.sqrt(2.0 * jonswap(omega, env.wave_height_m, env.wave_period_s) * dw)
        k = omega**2 / g
        # cos^2 spreading: draw offsets by rejection from the spreading law
        spread = np.empty(K)
        for i in range(K):
            while True:
                d = rng.uniform(-1.0, 1.0) * env.wave_spread_rad
                if (
                    env.wave_spread_rad == 0
                    or rng.uniform() <= math.cos(0.5 * np.pi * d / env.wave_spread_rad) ** 2
                ):
                    spread[i] = d
                    break
        travel = env.wave_direction_rad + np.pi + spread  # waves travel away from where they come
        waves = np.column_stack(
            [
                g * k * zeta * np.exp(-k * T / 2.0),
                omega,
                k,
                travel,
                rng.uniform(0.0, 2 * np.pi, K),
                zeta,
            ]
        )
        sc[E_DRIFT] = np.sum(0.5 * rho * g * zeta**2 * drift_reflection(k, vessel.demihull_beam_m, T))
        sc[E_DRIFT_DIR] = env.wave_direction_rad + np.pi
    else:
        waves = np.zeros((0, NW))
    # gusts on the wind speed
    if env.wind_speed_mps > 0 and env.gust_intensity > 0 and env.gust_components > 0:
        K = env.gust_components
        edges = np.geomspace(*GUST_BAND_HZ, K + 1)
        f = np.sqrt(edges[:-1] * edges[1:])
        U, Lu = env.wind_speed_mps, env.gust_length_m
        sigma = env.gust_intensity * U
        S = 4 * sigma**2 * (Lu / U) / (1 + 70.8 * (f * Lu / U) ** 2) ** (5 / 6)  # von Karman
        amp = np.sqrt(2 * S * np.diff(edges))
        amp *= sigma / max(np.sqrt(0.5 * np.sum(amp**2)), 1e-12)  # band-limited: keep sigma
        gusts = np.column_stack([amp, 2 * np.pi * f, rng.uniform(0, 2 * np.pi, K)])
    else:
        gusts = np.zeros((0, 3))
    # slow current variation
    if (
        env.current_speed_mps > 0
        and env.current_components > 0
        and (env.current_variation > 0 or env.current_direction_variation_rad > 0)
    ):
        K = env.current_components
        periods = env.current_period_s / np.arange(1, K + 1)
        amp = np.full(K, 1.0 / np.sqrt(K))
        current = np.column_stack([amp, 2 * np.pi / periods, rng.uniform(0, 2 * np.pi, K)])
        sc[E_CUR_VAR] = env.current_variation
    else:
        current = np.zeros((0, 3))
    return sc, waves, gusts, current


@kernel(inline="always")
def _harmonic(t, comps, n):
    acc = 0.0
    for i in range(n):
        acc += comps[i, H_AMP] * math.cos(comps[i, H_OMEGA] * t + comps[i, H_PHASE])
    return acc


@kernel(inline="always")
def current_velocity(t, sc, current):
    """Current velocity (north, east) in m/s at time ``t`` (direction of flow)."""
    speed, direction = sc[E_CUR_SPEED], sc[E_CUR_DIR]
    if speed == 0.0:  # still water (no trigonometry)
        return 0.0, 0.0
    if current.shape[0] > 0:
        shape = _harmonic(t, current, current.shape[0])  # slow variation of unit RMS * sqrt 2
        speed *= 1.0 + sc[E_CUR_VAR] * shape
        direction += sc[E_CUR_DIR_AMP] * shape
    return speed * math.cos(direction), speed * math.sin(direction)


@kernel(inline="always")
def wind_velocity(t, sc, gusts):
    """Wind velocity (north, east) in m/s the air moves toward, at time ``t``."""
    if sc[E_WIND_SPEED] == 0.0:  # calm air: gusts are drawn only with a mean wind
        return 0.0, 0.0
    speed = sc[E_WIND_SPEED] + _harmonic(t, gusts, gusts.shape[0])
    toward = sc[E_WIND_DIR] + math.pi
    return speed * math.cos(toward), speed * math.sin(toward)


@kernel(inline="always")
def wave_load(t, north, east, psi, sc, waves):
    """First-order wave load plus mean drift (X, Y, N) in body axes (see module doc)."""
    fx = 0.0
    fy = 0.0
    fn = 0.0
    h = sc[E_HALF_L]
    for i in range(waves.shape[0]):
        k, beta = waves[i, W_K], waves[i, W_BETA]
        theta = (
            waves[i, W_OMEGA] * t - k * (north * math.cos(beta) + east * math.sin(beta)) + waves[i, W_PHASE]
        )
        br = beta - psi
        cb, sb = math.cos(br), math.sin(br)
        kh = k * cb * h
        if abs(kh) < 1e-3:
            sinc = 1.0 - kh * kh / 6.0
            mom = 2.0 * kh * h * h / 3.0  # 2 [sin(kh) - kh cos(kh)] / kappa^2, small kh
        else:
            sinc = math.sin(kh) / kh
            kappa = k * cb
            mom = 2.0 * (math.sin(kh) - kh * math.cos(kh)) / (kappa * kappa)
        a = waves[i, W_ACC]
        st, ct = math.sin(theta), math.cos(theta)
        fx -= sc[E_MASS_X] * a * cb * sinc * st
        fy -= sc[E_MASS_Y] * a * sb * sinc * st
        fn += sc[E_MASS_Y] / (2.0 * h) * a * sb * ct * mom
    if sc[E_DRIFT] > 0.0:
        br = sc[E_DRIFT_DIR] - psi
        f = 2.0 * sc[E_DRIFT] * (2.0 * h * abs(math.sin(br)) + sc[E_BEAM] * abs(math.cos(br)))
        fx += f * math.cos(br)
        fy += f * math.sin(br)
    return fx, fy, fn
