"""The hull's resistance and turning against estimates written here, outside asvsim's code.

Resistance. asvsim's surge resistance is the ITTC-1957 friction line with a form factor on a
Denny-Mumford wetted surface, plus appendage drag (asvsim/vessel/params.py). Here the wetted
surface comes from a different published regression, Holtrop & Mennen (1982, "An approximate
power prediction method", International Shipbuilding Progress 29, eq. for S):

    S = L (2 T + B) sqrt(C_M) (0.453 + 0.4425 C_B - 0.2862 C_M - 0.003467 B / T + 0.3696 C_WP)

per demihull (no bulb), with an assumed midship coefficient C_M = 0.9 (round-bilge hulls of
C_B ~ 0.6: 0.85-0.98; S moves by 2 % over that range), and the friction line is written out:
C_F = 0.075 / (log10 Re - 2)^2, Re = U L / nu (ITTC 1957). Holtrop-Mennen's fit was made on
ships (B / T 2-4); these demihulls are slimmer (B / T 1.2-1.9), and Taylor's older
S = 2.6 sqrt(nabla L) lands within 2 % of it. Denny-Mumford and Holtrop-Mennen differ by 6-9 %
on the two presets, so the comparison allows 15 %: above the spread of the published
formulas, well below the 30-50 % that halving the wetted-surface factor (1.7 -> 0.85, or one
hull instead of two) moves the frictional resistance.

Turning. The steady turn of the full nonlinear model at a small differential command is
compared with the closed form of the linear manoeuvring model (Fossen 2021, Handbook of
Marine Craft Hydrodynamics and Motion Control, 2nd ed., eq. 7.x: N(u0) [v, r]^T = [0, tau_N]^T
with N(u0) = [[-Y_v, (m - X_udot) u0 - Y_r], [(X_udot - Y_vdot) u0 - N_v, -Y_rdot u0 - N_r]]),
written here; and the steady speeds against the thrust-resistance balance solved here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from asvsim.vessel.layout import NX, X_CP, X_CS, X_R, X_U, X_V
from asvsim.vessel.model import state_derivative
from asvsim.vessel.pack import pack_vessel
from asvsim.vessel.params import PRESETS, derive_coefficients, resistance_N

#: kinematic viscosity of fresh water at 15 degC (ITTC 2011 fresh water tables: 1.1386e-6)
NU_M2PS = 1.1386e-6
RHO_KGPM3 = 1000.0
#: assumed midship section coefficient of the demihulls (see the module doc)
MIDSHIP_COEFFICIENT = 0.9
#: tolerance of the resistance comparison (see the module doc for the justification)
RESISTANCE_TOL = 0.15
#: speeds, as fractions of cruise, at which the resistance is compared
SPEED_FRACTIONS = (0.5, 1.0, 1.3)


def ittc57_cf(speed_mps: float, length_m: float) -> float:
    """ITTC-1957 model-ship correlation line."""
    re = speed_mps * length_m / NU_M2PS
    return 0.075 / (math.log10(re) - 2.0) ** 2


def holtrop_mennen_wetted_m2(p) -> float:
    """Wetted surface of one demihull (Holtrop & Mennen 1982), no bulb."""
    L, T, B = p.length_m, p.draft_m, p.demihull_beam_m
    cb, cw, cm = p.block_coefficient, p.waterplane_coefficient, MIDSHIP_COEFFICIENT
    return (
        L * (2 * T + B) * math.sqrt(cm) * (0.453 + 0.4425 * cb - 0.2862 * cm - 0.003467 * B / T + 0.3696 * cw)
    )


def taylor_wetted_m2(p) -> float:
    """Taylor's wetted surface S = 2.6 sqrt(nabla L) of one demihull (Taylor 1943)."""
    return 2.6 * math.sqrt(0.5 * p.displacement_m3 * p.length_m)


def frictional_resistance_N(p, speed_mps: float) -> float:
    """Both demihulls: 0.5 rho U^2 (1 + k) C_F S (form factor 1 + k from the preset)."""
    s = 2.0 * holtrop_mennen_wetted_m2(p)
    return 0.5 * RHO_KGPM3 * speed_mps**2 * p.form_factor * ittc57_cf(speed_mps, p.length_m) * s


def total_resistance_N(p, speed_mps: float) -> float:
    """Friction plus the preset's appendage drag sum(C_D A) (wave-making neglected, Fn < 0.25)."""
    return frictional_resistance_N(p, speed_mps) + 0.5 * RHO_KGPM3 * speed_mps**2 * p.appendage_drag_area_m2


def thrust_N(p, c: float, u: float) -> float:
    """Bilinear fixed-pitch propeller thrust of docs/vessel.md, forward command."""
    return p.bollard_thrust_N * (c * c - c * u / p.zero_thrust_speed_mps)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_wetted_surface_formulas_agree(name):
    """The two published regressions used as the reference agree with each other (sanity)."""
    p = PRESETS[name]
    assert taylor_wetted_m2(p) == pytest.approx(holtrop_mennen_wetted_m2(p), rel=0.05)


@pytest.mark.parametrize("name", sorted(PRESETS))
@pytest.mark.parametrize("fraction", SPEED_FRACTIONS)
def test_frictional_resistance_matches_an_independent_estimate(name, fraction):
    p = PRESETS[name]
    u = fraction * p.cruise_speed_mps
    model = float(resistance_N(p.replace(appendage_drag_area_m2=0.0), u))
    assert model == pytest.approx(frictional_resistance_N(p, u), rel=RESISTANCE_TOL)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_fitted_surge_damping_gives_the_independent_resistance(name):
    """The dynamics' d1 u + d2 u^2 (what the integrator actually uses) at cruise and 1.3 x."""
    p = PRESETS[name]
    c = derive_coefficients(p)
    for fraction in SPEED_FRACTIONS[1:]:
        u = fraction * p.cruise_speed_mps
        assert -c.X_u * u - c.X_uu * u * u == pytest.approx(total_resistance_N(p, u), rel=RESISTANCE_TOL)


def _steady(pv, cmd_p: float, cmd_s: float, guess):
    """Steady (u, v, r) of the model at held thruster commands (lags settled)."""

    def residual(nu):
        x = np.zeros(NX)
        x[X_U], x[X_V], x[X_R] = nu
        x[X_CP], x[X_CS] = cmd_p, cmd_s
        return state_derivative(x, pv, (cmd_p, cmd_s))[X_U : X_R + 1]

    sol, info, ok, msg = fsolve(residual, guess, full_output=True, xtol=1e-12)
    assert ok == 1, msg
    return sol


@pytest.mark.parametrize("name", sorted(PRESETS))
@pytest.mark.parametrize("command", [0.3, 0.6, 1.0])
def test_straight_line_speed_balances_thrust_and_independent_resistance(name, command):
    """Steady speed at equal commands: 2 T(c, u) = R(u), solved here with the independent R.
    Speed goes as R^(-1/2) for a fixed thrust, so the 15 % resistance tolerance is ~8 % here."""
    p = PRESETS[name]
    u_model = _steady(pack_vessel(p), command, command, [p.cruise_speed_mps, 0.0, 0.0])[0]
    u_ref = brentq(lambda u: 2.0 * thrust_N(p, command, u) - total_resistance_N(p, u), 1e-3, 10.0)
    assert u_model == pytest.approx(u_ref, rel=0.08)


#: the compact preset's linear model is straight-line unstable at its steady speed: det N(u0) < 0
#: (the Munk moment (X_udot - Y_vdot) u0 outweighs the yaw damping), so the linear closed form
#: gives the unstable equilibrium and the nonlinear model settles into a tight turn (0.22 rad/s
#: for a +-0.02 differential). Found by this test; reported, not changed here.
COMPACT_UNSTABLE = "compact preset straight-line unstable in its linear model (det N(u0) < 0)"


@pytest.mark.parametrize(
    "name", ["kriso", pytest.param("compact", marks=pytest.mark.xfail(strict=True, reason=COMPACT_UNSTABLE))]
)
def test_steady_turn_matches_the_linear_closed_form(name):
    """A small differential command (+-0.02 around 0.6): the nonlinear model's steady yaw rate
    and sideslip against N(u0) [v, r] = [0, y_T (T_p - T_s)] (Fossen's linear model)."""
    p = PRESETS[name]
    c = derive_coefficients(p)
    pv = pack_vessel(p)
    mean, half = 0.6, 0.02
    u0 = _steady(pv, mean, mean, [p.cruise_speed_mps, 0.0, 0.0])[0]
    u, v, r = _steady(pv, mean + half, mean - half, [u0, 0.0, 0.0])
    y_rdot = 0.5 * (c.Y_rdot + c.N_vdot)  # the symmetrised added-mass coupling of M
    N = np.array(
        [
            [-c.Y_v, (c.m - c.X_udot) * u0 - c.Y_r],
            [(c.X_udot - c.Y_vdot) * u0 - c.N_v, -y_rdot * u0 - c.N_r],
        ]
    )
    tau_n = p.y_thruster_m * (thrust_N(p, mean + half, u0) - thrust_N(p, mean - half, u0))
    assert np.linalg.det(N) > 0  # straight-line stable: the steady turn is the attracting one
    v_lin, r_lin = np.linalg.solve(N, [0.0, tau_n])
    # port thrust > starboard turns the bow to starboard: r > 0 (FRD, yaw clockwise from above)
    assert r > 0 and r_lin > 0
    assert r == pytest.approx(r_lin, rel=0.05)  # quadratic damping: (v, r) small, a few %
    assert v == pytest.approx(v_lin, rel=0.1, abs=1e-3 * abs(u0))
    assert u == pytest.approx(u0, rel=0.01)


#: IMO MSC.137(76) (2002), Standards for ship manoeuvrability: tactical diameter below 5 ship
#: lengths at full rudder. A loose anchor (a bound, not a value): ships, not thruster-steered
#: catamarans, and the steady diameter is somewhat below the tactical one.
IMO_TACTICAL_DIAMETER_LENGTHS = 5.0


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_full_differential_turn_meets_the_imo_turning_criterion(name):
    """Full ahead port, full astern starboard: a steady turn to starboard whose diameter
    2 U / r is below the IMO limit of 5 L (the craft turns on its thrusters)."""
    p = PRESETS[name]
    u, v, r = _steady(pack_vessel(p), 1.0, -1.0, [0.3 * p.cruise_speed_mps, 0.0, 0.3])
    assert r > 0
    diameter_m = 2.0 * math.hypot(u, v) / r
    assert diameter_m < IMO_TACTICAL_DIAMETER_LENGTHS * p.length_m


# --------------------------------------------------------------------------------------------
# every derived coefficient from the published formulas (docs/vessel.md's table), written here

GRAVITY = 9.81


def clarke_nondimensional(T, L, b, cb) -> dict[str, float]:
    """Clarke, Gedling & Hine (1983, Trans. RINA 125, "The application of manoeuvring
    criteria in hull design using linear theory") regressions for one demihull."""
    k = math.pi * (T / L) ** 2
    return {
        "Y_vdot": -k * (1 + 0.16 * cb * b / T - 5.1 * (b / L) ** 2),
        "Y_rdot": -k * (0.67 * b / L - 0.0033 * (b / T) ** 2),
        "N_vdot": -k * (1.1 * b / L - 0.041 * b / T),
        "N_rdot": -k * (1 / 12 + 0.017 * cb * b / T - 0.33 * b / L),
        "Y_v": -k * (1 + 0.4 * cb * b / T),
        "Y_r": -k * (-1 / 2 + 2.2 * b / L - 0.08 * b / T),
        "N_v": -k * (1 / 2 + 2.4 * T / L),
        "N_r": -k * (1 / 4 + 0.039 * b / T - 0.56 * b / L),
    }


def published_coefficients(p, d1: float, d2: float) -> dict[str, float]:
    """docs/vessel.md's derivation, term by term (d1, d2: the surge damping fit)."""
    rho, L, b, yh, U = (
        p.water_density_kgpm3,
        p.length_m,
        p.demihull_beam_m,
        p.hull_offset_m,
        p.cruise_speed_mps,
    )
    m = p.platform_mass_kg + p.payload_mass_kg
    nabla = m / rho
    T = 0.5 * nabla / (p.block_coefficient * L * b)
    nd = clarke_nondimensional(T, L, b, p.block_coefficient)
    dim = {
        "Y_vdot": L**3, "Y_rdot": L**4, "N_vdot": L**4, "N_rdot": L**5,
        "Y_v": L**2 * U, "Y_r": L**3 * U, "N_v": L**3 * U, "N_r": L**4 * U,
    }  # fmt: skip
    hull = {name: 2 * 0.5 * rho * dim[name] * v for name, v in nd.items()}
    x_udot_hull = -2.7 * rho * (nabla / 2) ** (5 / 3) / L**2  # Soding (1982)
    cw, cb = p.waterplane_coefficient, p.block_coefficient
    i_t = 2 * cw * (L * b**3 / 12 + L * b * yh**2)
    i_l = 2 * cw * b * L**3 / 12
    kb = T * (5 / 6 - cb / (3 * cw))  # Morrish
    kg = T + p.cg_height_above_waterline_m
    gm_t, gm_l = kb + i_t / nabla - kg, kb + i_l / nabla - kg
    cd = p.crossflow_drag_coefficient
    return {
        "m": m,
        "Iz": m * (p.gyration_zz_per_length * L) ** 2,
        "X_udot": 2 * x_udot_hull,
        **{k: v for k, v in hull.items() if k not in ("N_rdot", "N_r")},
        "N_rdot": hull["N_rdot"] + 2 * yh**2 * x_udot_hull,
        "N_r": hull["N_r"] - yh**2 * d1,
        "Y_vv": -0.5 * rho * cd * 2 * L * T,
        "N_rr": -0.5 * rho * cd * 2 * T * (2 * (L / 2) ** 4 / 4) - yh**3 * d2,
        "GM_T_m": gm_t,
        "GM_L_m": gm_l,
        "roll_period_s": 2 * math.pi * p.gyration_xx_per_beam * p.beam_m / math.sqrt(GRAVITY * gm_t),
        "pitch_period_s": 2 * math.pi * p.gyration_yy_per_length * L / math.sqrt(GRAVITY * gm_l),
        "draft_m": T,
    }


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_coefficient_follows_the_published_formulas(name):
    p = PRESETS[name]
    got = derive_coefficients(p).as_dict()
    want = published_coefficients(p, -got["X_u"], -got["X_uu"])
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-9), key
    assert p.draft_m == pytest.approx(want["draft_m"], rel=1e-12)
    assert got["X_u"] < 0 and got["X_uu"] < 0  # the fit is dissipative


def _documented_kriso() -> dict[str, str]:
    """{coefficient: printed value} of docs/vessel.md's "Derived coefficients" table."""
    text = (Path(__file__).resolve().parent.parent / "docs" / "vessel.md").read_text()
    block = text.split("Derived coefficients", 1)[1].split("\n\n", 2)[1]
    names = {
        "draft T": "draft_m", "resistance at cruise": "resistance_at_cruise_N", "GM_T": "GM_T_m",
        "GM_L": "GM_L_m", "roll period": "roll_period_s", "pitch period": "pitch_period_s", "I_z": "Iz",
    }  # fmt: skip
    out = {}
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        key = names.get(cells[0], cells[0])
        if key in derive_coefficients(PRESETS["kriso"]).as_dict():
            out[key] = cells[1].lstrip("+")
    return out


def test_kriso_coefficients_are_the_documented_ones():
    """docs/vessel.md prints them to 3-5 digits: each within half a unit of its last digit."""
    documented = _documented_kriso()
    assert len(documented) >= 20
    got = derive_coefficients(PRESETS["kriso"]).as_dict()
    for key, printed in documented.items():
        decimals = len(printed.split(".")[1]) if "." in printed else 0
        assert abs(got[key] - float(printed)) <= 0.5 * 10**-decimals + 1e-12, (key, got[key], printed)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_inertia_matrix_is_fossens_m_rb_plus_m_a(name):
    """M = M_RB + M_A (Fossen 2021, eq. 6.x, x_g = 0), the added-mass coupling symmetrised."""
    c = derive_coefficients(PRESETS[name])
    off = -0.5 * (c.Y_rdot + c.N_vdot)
    want = np.array([[c.m - c.X_udot, 0, 0], [0, c.m - c.Y_vdot, off], [0, off, c.Iz - c.N_rdot]])
    np.testing.assert_allclose(c.M, want, rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(c.M) > 0)


#: a towing-tank-size model catamaran (0.8 m, 3.5 kg), whose quadratic surge damping is below
#: 1 kg/m: the fit's clamps at zero must not bite on small craft
MODEL_HULL = PRESETS["compact"].replace(
    name="model", length_m=0.8, beam_m=0.36, platform_mass_kg=3.0, payload_mass_kg=0.5,
    demihull_beam_m=0.09, hull_offset_m=0.135, cg_height_above_waterline_m=0.04,
    appendage_drag_area_m2=0.0005, cruise_speed_mps=0.5,
)  # fmt: skip


@pytest.mark.parametrize("name", [*sorted(PRESETS), "model"])
def test_surge_damping_fit_represents_the_resistance_curve(name):
    """d1 u + d2 u^2 is fitted to R(u) over 0.1-1.3 x cruise (docs/vessel.md): it reproduces
    the curve within 1 % from half the cruise speed up (0.3 % measured; the docs: 19.58 vs
    19.62 N at cruise). Below that the friction line's Reynolds dependence bends away."""
    p = MODEL_HULL if name == "model" else PRESETS[name]
    c = derive_coefficients(p)
    for fraction in (0.5, 0.75, 1.0, 1.3):
        u = fraction * p.cruise_speed_mps
        assert -c.X_u * u - c.X_uu * u * u == pytest.approx(float(resistance_N(p, u)), rel=0.01)
