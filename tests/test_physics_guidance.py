"""The lookahead-LOS law's path convergence against its closed form.

For a straight path and a kinematic vessel that holds the commanded heading exactly
(psi = psi_d, no sideslip, speed U), the lookahead law psi_d = alpha - atan(e / Delta) gives

    e_dot = U sin(psi - alpha) = -U e / sqrt(Delta^2 + e^2)

(Fossen 2021, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., sec. 12.4:
the origin e = 0 is globally asymptotically stable, exponentially near it). Separating the
variables, G(e) = sqrt(Delta^2 + e^2) - Delta ln((Delta + sqrt(Delta^2 + e^2)) / |e|)
satisfies G(e(t)) = G(e0) - U t exactly, and for small e the decay is exponential with rate
U / Delta. The tests fly the real guidance tick (waypoint manager + law) on a kinematic
vessel integrated in the test, so a wrong lookahead distance, sign or gain shows as a wrong
decay.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from asvsim.guidance.laws import GUIDANCE_KEYS, NS, S_CT, guidance_params, guidance_tick

SPEED_MPS = 1.0
LOOKAHEAD_M = 5.0  # Delta, set explicitly: the test does not depend on the default
DT_S = 0.01  # kinematic step: Euler error of the decay rate ~ U dt / (2 Delta) = 0.1 %
PATH_LENGTH_M = 10_000.0  # long straight leg north from the origin, never reached


def _config(law: str = "lookahead", **changes) -> dict:
    cfg = {k: key.default for k, key in GUIDANCE_KEYS.items()}
    cfg.update({"law": law, "lookahead_m": LOOKAHEAD_M, **changes})
    return cfg


def fly(e0_m: float, duration_s: float, cfg: dict | None = None, psi0: float | None = None):
    """Kinematic vessel on the north-going leg (0, 0) -> (L, 0), starting e0 east of it,
    heading = commanded heading at every step. Returns times and the law's cross-track errors."""
    gp = guidance_params(cfg or _config(), SPEED_MPS)
    wp = np.array([[0.0, 0.0], [PATH_LENGTH_M, 0.0]])
    gs = np.zeros(NS)
    gs[0] = 1.0  # heading for waypoint 1, the leg from waypoint 0
    n, e = 1.0, e0_m
    psi = 0.0 if psi0 is None else psi0
    steps = int(round(duration_s / DT_S))
    t = np.arange(steps) * DT_S
    err = np.empty(steps)
    for i in range(steps):
        psi = guidance_tick(gs, gp, wp, 2, n, e, psi, DT_S)
        err[i] = gs[S_CT]
        n += SPEED_MPS * math.cos(psi) * DT_S
        e += SPEED_MPS * math.sin(psi) * DT_S
    return t, err


def g_closed_form(e: np.ndarray, delta: float) -> np.ndarray:
    """G(e) of the module doc: G(e(t)) = G(e0) - U t along the lookahead law's solution."""
    h = np.sqrt(delta**2 + e**2)
    return h - delta * np.log((delta + h) / np.abs(e))


def test_cross_track_error_is_positive_to_starboard():
    """docs/guidance.md: d_e > 0 when the vessel is to starboard (east of a northbound leg)."""
    _, err = fly(2.0, 0.02)
    assert err[0] == pytest.approx(2.0, rel=1e-9)
    _, err = fly(-2.0, 0.02)
    assert err[0] == pytest.approx(-2.0, rel=1e-9)


@pytest.mark.parametrize("e0_m", [0.2, -0.2])
def test_small_error_decays_at_rate_u_over_delta(e0_m):
    t, err = fly(e0_m, 4.0 * LOOKAHEAD_M / SPEED_MPS)
    assert np.all(np.sign(err) == np.sign(e0_m))  # no overshoot: the law is monotone
    rate = -np.polyfit(t, np.log(np.abs(err)), 1)[0]
    # the fit mixes in the nonlinearity e^2 / (2 Delta^2) <= 0.1 % at e0 = 0.2 m, Delta = 5 m
    assert rate == pytest.approx(SPEED_MPS / LOOKAHEAD_M, rel=0.01)


def test_large_error_follows_the_exact_nonlinear_solution():
    e0 = 20.0  # 4 Delta: far in the nonlinear range, where the approach is nearly linear in time
    t, err = fly(e0, 30.0)
    predicted = g_closed_form(np.array([e0]), LOOKAHEAD_M) - SPEED_MPS * t
    np.testing.assert_allclose(g_closed_form(err, LOOKAHEAD_M), predicted, atol=0.02)
    # far off the path the law heads almost straight at it: e_dot -> -U
    assert (err[0] - err[100]) / (t[100] - t[0]) == pytest.approx(
        SPEED_MPS * e0 / math.hypot(LOOKAHEAD_M, e0), rel=0.01
    )


def test_doubling_the_lookahead_halves_the_rate():
    """The rate scales as 1 / Delta (the closed form), not just 'decays'."""
    rates = []
    for delta in (LOOKAHEAD_M, 2 * LOOKAHEAD_M):
        t, err = fly(0.1, 3.0 * delta / SPEED_MPS, _config(lookahead_m=delta))
        rates.append(-np.polyfit(t, np.log(np.abs(err)), 1)[0])
    assert rates[0] / rates[1] == pytest.approx(2.0, rel=0.01)


def test_ilos_without_integral_gain_is_the_lookahead_law():
    """ILOS with kappa = 0 is lookahead LOS (the integral never enters the heading)."""
    _, a = fly(3.0, 10.0, _config("lookahead"))
    _, b = fly(3.0, 10.0, _config("ilos", ilos_gain=0.0))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_ilos_removes_a_steady_crab_that_lookahead_leaves():
    """With a steady cross current V_c (east), lookahead LOS settles where the heading
    correction balances the drift, U e / sqrt(Delta^2 + e^2) = V_c, i.e. at
    e_ss = Delta V_c / sqrt(U^2 - V_c^2) on the drift side; ILOS drives e to 0 (Borhaug,
    Pavlov & Pettersen 2008, CDC, Integral LOS control for path following of underactuated
    marine surface vessels in the presence of constant ocean currents)."""
    v_c = 0.2
    out = {}
    for law in ("lookahead", "ilos"):
        gp = guidance_params(_config(law), SPEED_MPS)
        wp = np.array([[0.0, 0.0], [PATH_LENGTH_M, 0.0]])
        gs = np.zeros(NS)
        gs[0] = 1.0
        n, e, psi = 1.0, 0.0, 0.0
        for _ in range(int(300.0 / DT_S)):
            psi = guidance_tick(gs, gp, wp, 2, n, e, psi, DT_S)
            n += SPEED_MPS * math.cos(psi) * DT_S
            e += (SPEED_MPS * math.sin(psi) + v_c) * DT_S
        out[law] = gs[S_CT]
    expected = LOOKAHEAD_M * v_c / math.sqrt(SPEED_MPS**2 - v_c**2)
    assert out["lookahead"] == pytest.approx(expected, rel=0.01)
    assert abs(out["ilos"]) < 0.02 * expected
