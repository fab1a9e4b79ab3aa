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
from pathlib import Path

import numpy as np
import pytest

from asvsim.guidance.laws import (
    GUIDANCE_KEYS,
    GUIDANCE_LAWS,
    NS,
    S_CT,
    S_DIST,
    S_DONE,
    S_K,
    S_LE,
    S_LN,
    S_PE,
    S_PN,
    S_PSI_E,
    S_YINT,
    guidance_params,
    guidance_tick,
)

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


# --------------------------------------------------------------------------------------------
# every law against its formula in docs/guidance.md, the switching rule, the documented keys

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _documented_heading(law, p, t, c, psi_c, s, y_int, cfg):
    """docs/guidance.md's table and blending weight, written out."""
    psi_los = math.atan2(t[1] - c[1], t[0] - c[0])
    alpha = math.atan2(t[1] - p[1], t[0] - p[0])
    d_e = math.sin(alpha - psi_los) * math.hypot(t[0] - c[0], t[1] - c[1])
    if law == "los":
        return psi_los
    if law == "lookahead":
        return alpha - math.atan(d_e / cfg["lookahead_m"])
    if law == "ilos":
        return alpha - math.atan((d_e + cfg["ilos_gain"] * y_int) / cfg["lookahead_m"])
    psi_ct = alpha - math.atan(cfg["cross_track_gain_per_m"] * d_e)
    e_alpha = _wrap(alpha - psi_c)
    w = max(
        1 - math.exp(-((e_alpha / math.radians(cfg["blend_heading_scale_deg"])) ** 2)),
        math.exp(-s / cfg["blend_distance_scale_m"]),
    )
    return psi_ct + w * _wrap(psi_los - psi_ct)


#: geometries (previous waypoint, target, vessel, heading, distance since switch, ILOS integral),
#: with east components so that every coordinate enters
CASES = [
    ((0.0, 0.0), (40.0, 30.0), (10.0, 14.0), 0.3, 12.0, 0.0),
    ((5.0, -20.0), (-30.0, 10.0), (-8.0, -2.0), 2.5, 2.0, 1.5),
    ((-10.0, 40.0), (25.0, -35.0), (12.0, 2.0), -1.2, 30.0, -4.0),
]


@pytest.mark.parametrize("law", ["blended", "los", "lookahead", "ilos"])
@pytest.mark.parametrize("case", range(len(CASES)))
def test_each_law_commands_its_documented_heading(law, case):
    p, t, c, psi_c, s, y_int = CASES[case]
    cfg = _config(law, lookahead_m=6.0, ilos_gain=0.7, cross_track_gain_per_m=0.2)
    gp = guidance_params(cfg, SPEED_MPS)
    wp = np.array([p, t])
    gs = np.zeros(NS)
    gs[S_K], gs[S_PN], gs[S_PE], gs[S_YINT] = 1.0, p[0], p[1], y_int
    gs[S_LN], gs[S_LE], gs[S_DIST] = c[0], c[1], s  # no distance run in this tick
    psi_d = guidance_tick(gs, gp, wp, 2, c[0], c[1], psi_c, 0.1)
    expected = _documented_heading(law, p, t, c, psi_c, s, y_int, cfg)
    assert _wrap(psi_d - expected) == pytest.approx(0.0, abs=1e-12)
    assert gs[S_PSI_E] == pytest.approx(_wrap(psi_d - psi_c), abs=1e-12)
    if law != "ilos":  # only ILOS integrates
        assert gs[S_YINT] == y_int


@pytest.mark.parametrize("case", range(len(CASES)))
def test_ilos_integrator_follows_its_documented_derivative(case):
    p, t, c, psi_c, s, y_int = CASES[case]
    cfg = _config("ilos", lookahead_m=6.0, ilos_gain=0.7)
    gp = guidance_params(cfg, SPEED_MPS)
    gs = np.zeros(NS)
    gs[S_K], gs[S_PN], gs[S_PE], gs[S_YINT], gs[S_LN], gs[S_LE] = 1.0, p[0], p[1], y_int, c[0], c[1]
    dt = 0.1
    guidance_tick(gs, gp, np.array([p, t]), 2, c[0], c[1], psi_c, dt)
    d_e = gs[S_CT]
    e = d_e + 0.7 * y_int
    assert gs[S_YINT] == pytest.approx(y_int + dt * 6.0 * d_e / (36.0 + e * e), rel=1e-12)


def _passed(p, t, c, accept):
    """One tick of the manager from p towards t; True when it switched (docs/guidance.md)."""
    gp = guidance_params(_config("los", acceptance_radius_m=accept), SPEED_MPS)
    gs = np.zeros(NS)
    gs[S_K], gs[S_PN], gs[S_PE], gs[S_LN], gs[S_LE] = 1.0, p[0], p[1], c[0], c[1]
    guidance_tick(gs, gp, np.array([p, t, (t[0] + 50.0, t[1] - 50.0)]), 3, c[0], c[1], 0.0, 0.1)
    return gs[S_K] == 2.0


def test_switching_inside_the_acceptance_radius_only_strictly():
    """|t - c| < R_acc switches; exactly R_acc (a 3-4-5 triangle, before the perpendicular)
    does not; the east offset counts as much as the north one."""
    p, t = (0.0, 0.0), (100.0, 50.0)
    assert _passed(p, t, (97.0, 46.0), accept=5.0 + 1e-9)  # |t - c| = 5, on the near side
    assert not _passed(p, t, (97.0, 46.0), accept=5.0)
    assert not _passed(p, t, (100.0, 44.0), accept=5.0)  # 6 m east-west off, short of the target
    assert _passed(p, t, (100.0, 46.0), accept=5.0)


def test_switching_past_the_perpendicular_only_strictly():
    """(t - p).(c - t) > 0 switches, = 0 (on the perpendicular) does not, even a millimetre
    past it does; legs off the origin and with east parts, so every coordinate enters."""
    p = (10.0, -20.0)
    t = (p[0] + 30.0, p[1] + 40.0)  # leg direction (0.6, 0.8), 50 m
    on_perp = (t[0] + 80.0, t[1] - 60.0)  # (c - t) = (80, -60): perpendicular to the leg
    assert not _passed(p, t, on_perp, accept=1.0)
    eps = 1e-3  # (t - p).(c - t) = 50 m x 1 mm = 0.05 m^2
    assert _passed(p, t, (on_perp[0] + 0.6 * eps, on_perp[1] + 0.8 * eps), accept=1.0)
    assert not _passed(p, t, (on_perp[0] - 0.6 * eps, on_perp[1] - 0.8 * eps), accept=1.0)
    p, t = (5.0, 7.0), (-15.0, 67.0)  # mostly east: the east terms decide
    assert _passed(p, t, (-15.0, 68.0), accept=0.5)
    assert not _passed(p, t, (-15.0, 66.0), accept=0.5)


def test_waypoint_manager_bookkeeping():
    """docs/guidance.md: distance run since the switch, the reached waypoint becomes p, the
    integral and the distance restart at a switch, and the run is done after the last one."""
    gp = guidance_params(_config("ilos"), SPEED_MPS)
    wp = np.array([[0.0, 0.0], [40.0, 30.0], [40.0, 90.0]])
    gs = np.zeros(NS)
    gs[S_K] = 1.0
    guidance_tick(gs, gp, wp, 3, 0.0, 0.0, 0.6, 0.1)
    guidance_tick(gs, gp, wp, 3, 3.0, 4.0, 0.6, 0.1)  # moved 5 m (north 3, east 4)
    guidance_tick(gs, gp, wp, 3, 9.0, 12.0, 0.6, 0.1)  # and 10 m more
    assert gs[S_DIST] == pytest.approx(15.0, rel=1e-12)
    assert gs[S_YINT] != 0.0
    guidance_tick(gs, gp, wp, 3, 40.0, 29.0, 0.6, 0.1)  # within R_acc of waypoint 1: switch
    assert gs[S_K] == 2.0 and (gs[S_PN], gs[S_PE]) == (40.0, 30.0)
    assert gs[S_DIST] == 0.0  # restarts (the metre run in this tick was before the switch)
    assert gs[S_YINT] == 0.0  # restarts; the vessel is on the new leg's line, so nothing adds
    assert gs[S_DONE] == 0.0
    psi = guidance_tick(gs, gp, wp, 3, 40.0, 89.0, 1.2, 0.1)  # the last waypoint: done
    assert gs[S_DONE] == 1.0 and psi == 1.2  # the current heading is held
    gs2 = gs.copy()
    assert guidance_tick(gs2, gp, wp, 3, 40.0, 95.0, -0.4, 0.1) == -0.4  # k = n_wp: stays done
    assert gs2[S_DONE] == 1.0 and gs2[S_K] == 3.0


def _documented_guidance_keys() -> dict[str, tuple[str, str]]:
    """{key: (default, allowed)} of the [guidance] table of docs/scenarios.md."""
    text = (DOCS / "scenarios.md").read_text()
    block = text.split("## [guidance]", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[0].startswith("`") and cells[0] != "key":
            rows[cells[0].strip("`")] = (cells[2], cells[4])
    return rows


def test_guidance_keys_are_the_documented_ones():
    """Defaults and ranges of GUIDANCE_KEYS equal the table users read (docs/scenarios.md)."""
    documented = _documented_guidance_keys()
    assert set(documented) == set(GUIDANCE_KEYS)
    for name, key in GUIDANCE_KEYS.items():
        default, allowed = documented[name]
        if key.kind is float:
            assert float(default) == key.default, name
            lo, hi = (float(v) for v in allowed.strip("[]()").split(","))
            assert (lo, hi) == (key.lo, key.hi), name
        else:
            assert default.strip("`'") == key.default
            assert [c.strip(" `") for c in allowed.split(",")] == list(GUIDANCE_LAWS)


def test_law_codes_select_the_documented_laws():
    """Each law name reaches its own branch: LOS ignores the path, lookahead and ILOS (with no
    integral) agree, blended differs from all of them away from the line."""
    p, t, c, psi_c, s, _ = CASES[0]
    got = {}
    for law in GUIDANCE_LAWS:
        gp = guidance_params(_config(law), SPEED_MPS)
        gs = np.zeros(NS)
        gs[S_K], gs[S_PN], gs[S_PE], gs[S_LN], gs[S_LE], gs[S_DIST] = 1.0, p[0], p[1], c[0], c[1], s
        got[law] = guidance_tick(gs, gp, np.array([p, t]), 2, c[0], c[1], psi_c, 0.0)
    assert got["los"] == pytest.approx(math.atan2(t[1] - c[1], t[0] - c[0]), abs=1e-12)
    assert got["lookahead"] == pytest.approx(got["ilos"], abs=1e-12)
    assert len({round(v, 9) for v in (got["blended"], got["los"], got["lookahead"])}) == 3
    assert sorted(GUIDANCE_LAWS.values()) == list(range(len(GUIDANCE_LAWS)))


# --------------------------------------------------------------------------------------------
# closed-form trajectories (slower: they come last, so a mutation run stops early on the above)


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
