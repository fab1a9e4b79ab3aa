"""The 3-DOF model against its own force balances, symmetries and energy."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import fsolve

from asvsim.vessel import layout as L
from asvsim.vessel.integrator import rk4_step
from asvsim.vessel.pack import pack_vessel
from asvsim.vessel.params import KNOT_MPS, PRESETS, derive_coefficients, resistance_N
from asvsim.vessel.thrusters import command_for_thrust, current_A, thrust_N

KRISO = PRESETS["kriso"]
CO = derive_coefficients(KRISO)
PV = pack_vessel(KRISO, CO)


def integrate(x0, cmd, seconds, dt=0.05, pv=PV, current=(0.0, 0.0), wind=(0.0, 0.0)):
    x = np.array(x0, float)
    k, tmp = np.empty((4, L.NX)), np.empty(L.NX)
    out = [x.copy()]
    for _ in range(int(round(seconds / dt))):
        rk4_step(x, pv, dt, cmd[0], cmd[1], current[0], current[1], 0.0, 0.0, 0.0, wind[0], wind[1], k, tmp)
        out.append(x.copy())
    return np.array(out)


def state(u=0.0, v=0.0, r=0.0, cp=0.0, cs=0.0):
    x = np.zeros(L.NX)
    x[L.X_U], x[L.X_V], x[L.X_R], x[L.X_CP], x[L.X_CS] = u, v, r, cp, cs
    return x


@pytest.mark.parametrize("c", [0.3, 0.6, 1.0])
def test_steady_surge_matches_force_balance(c):
    """2 T(c, u) = -X_u u - X_|u|u u^2 + air drag, solved in closed form, equals the simulation."""
    tb, v0 = KRISO.bollard_thrust_N, KRISO.zero_thrust_speed_mps
    # 2 tb (c^2 - c u / v0) = d1 u + d2 u^2  ->  d2 u^2 + (d1 + 2 tb c / v0) u - 2 tb c^2 = 0
    air = 0.5 * 1.225 * KRISO.frontal_windage_m2 * KRISO.wind_cx  # still air: head wind of speed u
    d1, d2 = -CO.X_u, -CO.X_uu + air
    b = d1 + 2 * tb * c / v0
    u_star = (-b + np.sqrt(b * b + 8 * d2 * tb * c * c)) / (2 * d2)
    traj = integrate(state(cp=c, cs=c), (c, c), 200.0)
    assert traj[-1, L.X_U] == pytest.approx(u_star, rel=1e-6)
    assert abs(traj[-1, L.X_V]) < 1e-12 and abs(traj[-1, L.X_R]) < 1e-12


def test_top_speed_and_cruise_are_physical():
    """Full command holds the craft near 2 kn; cruise (1.5 kn) needs a part command."""
    traj = integrate(state(cp=1.0, cs=1.0), (1.0, 1.0), 200.0)
    assert 1.8 < traj[-1, L.X_U] / KNOT_MPS < 2.2
    r_cruise = resistance_N(KRISO, KRISO.cruise_speed_mps)
    c = command_for_thrust(0.5 * r_cruise, KRISO.cruise_speed_mps, PV)
    assert 0.5 < c < 0.9


def test_surge_time_constant_matches_linearisation():
    """A small command step at cruise relaxes with tau = M11 / d(R - 2T)/du, the slope of
    the propeller curve included (it, not hull drag, sets the top speed)."""
    c0 = 0.72
    steady = integrate(state(cp=c0, cs=c0), (c0, c0), 100.0)[-1]
    u0 = steady[L.X_U]
    tb, v0 = KRISO.bollard_thrust_N, KRISO.zero_thrust_speed_mps
    air = 0.5 * 1.225 * KRISO.frontal_windage_m2 * KRISO.wind_cx
    slope = -CO.X_u + 2 * (-CO.X_uu + air) * u0 + 2 * tb * c0 / v0
    tau = (CO.m - CO.X_udot) / slope
    x = steady.copy()
    x[L.X_CP] = x[L.X_CS] = c0 + 0.01  # step the lagged command itself: no thruster lag
    traj = integrate(x, (c0 + 0.01, c0 + 0.01), 20.0, dt=0.005)
    du = traj[:, L.X_U] - u0
    t63 = np.argmax(du > 0.632 * du[-1]) * 0.005
    assert t63 == pytest.approx(tau, rel=0.03)
    assert 0.2 < tau < 5.0


def test_zero_thrust_decays_to_rest_and_energy_dissipates():
    x0 = state(u=1.0, v=0.3, r=0.2)
    traj = integrate(x0, (0.0, 0.0), 600.0)
    nu = traj[:, L.X_U : L.X_R + 1]
    energy = 0.5 * np.einsum("ni,ij,nj->n", nu, CO.M, nu)
    assert np.all(np.diff(energy) <= 1e-12)
    assert energy[-1] < 1e-4 * energy[0]
    assert np.linalg.norm(nu[-1]) < 0.02


def test_equal_thrust_runs_straight():
    traj = integrate(state(cp=0.7, cs=0.7), (0.7, 0.7), 100.0)
    assert np.all(traj[:, L.X_PSI] == 0.0)
    assert np.all(traj[:, L.X_E] == 0.0)
    assert traj[-1, L.X_N] > 50.0


def test_differential_thrust_steady_turn_matches_balance():
    """The steady turn solves M*0 + C(nu) nu + D(nu) nu = tau, written here independently."""
    cp, cs = 0.8, 0.4
    traj = integrate(state(cp=cp, cs=cs), (cp, cs), 400.0)
    u, v, r = traj[-1, L.X_U : L.X_R + 1]
    m, tb, v0, rev, yt = CO.m, KRISO.bollard_thrust_N, KRISO.zero_thrust_speed_mps, 0.6, KRISO.y_thruster_m
    qa = 0.5 * 1.225
    wx = qa * KRISO.frontal_windage_m2 * KRISO.wind_cx
    wy = qa * KRISO.lateral_windage_m2 * KRISO.wind_cy
    wn = qa * KRISO.lateral_windage_m2 * KRISO.length_m * KRISO.wind_cn

    def thrust(c, ua):
        return tb * (c * c - c * ua / v0) if c >= 0 else -rev * tb * c * c

    def residual(z):
        u_, v_, r_ = z
        nu = np.array([u_, v_, r_])
        tau = np.array([thrust(cp, u_) + thrust(cs, u_), 0.0, yt * (thrust(cp, u_) - thrust(cs, u_))])
        q, gam = u_**2 + v_**2, -math.atan2(v_, u_)  # still air seen from the moving craft
        tau += q * np.array([-wx * math.cos(gam), wy * math.sin(gam), wn * math.sin(2 * gam)])
        yr = 0.5 * (CO.Y_rdot + CO.N_vdot)
        C = np.array(
            [
                [0, -m * r_, CO.Y_vdot * v_ + yr * r_],
                [m * r_, 0, -CO.X_udot * u_],
                [-CO.Y_vdot * v_ - yr * r_, CO.X_udot * u_, 0],
            ]
        )
        Dn = CO.D_linear @ nu - np.array(
            [CO.X_uu * abs(u_) * u_, CO.Y_vv * abs(v_) * v_, CO.N_rr * abs(r_) * r_]
        )
        return C @ nu + Dn - tau

    sol = fsolve(residual, [u, v, r], xtol=1e-13)
    assert np.allclose([u, v, r], sol, rtol=1e-6, atol=1e-9)
    assert r > 0.01  # more port thrust turns the bow to starboard (positive yaw)
    # the track is a circle of radius U / r
    late = traj[-2000:, :2]
    A = np.column_stack([late, np.ones(len(late))])  # x^2 + y^2 = a x + b y + c
    a, b, c = np.linalg.lstsq(A, np.sum(late**2, axis=1), rcond=None)[0]
    centre = np.array([a / 2, b / 2])
    radii = np.hypot(*(late - centre).T)
    assert radii.std() < 1e-3 * radii.mean()
    assert radii.mean() == pytest.approx(np.hypot(u, v) / r, rel=1e-3)


def test_mirrored_thrust_gives_mirrored_track():
    a = integrate(state(cp=0.9, cs=0.2), (0.9, 0.2), 60.0)
    b = integrate(state(cp=0.2, cs=0.9), (0.2, 0.9), 60.0)
    assert np.allclose(a[:, L.X_N], b[:, L.X_N], atol=1e-9)
    assert np.allclose(a[:, L.X_E], -b[:, L.X_E], atol=1e-9)
    assert np.allclose(a[:, L.X_PSI], -b[:, L.X_PSI], atol=1e-12)


def test_rk4_converges_at_fourth_order():
    x0 = state(u=0.5, cp=0.9, cs=-0.3)
    ref = integrate(x0, (0.9, -0.3), 20.0, dt=0.00625)[-1]
    e1 = np.abs(integrate(x0, (0.9, -0.3), 20.0, dt=0.1)[-1] - ref)[:6].max()
    e2 = np.abs(integrate(x0, (0.9, -0.3), 20.0, dt=0.05)[-1] - ref)[:6].max()
    assert e1 / e2 > 8.0  # about 16 for a fourth-order scheme


@settings(max_examples=60, deadline=None)
@given(
    psi=st.floats(-10.0, 10.0),
    r=st.floats(-3.0, 3.0),
    u=st.floats(0.0, 2.0),
    dt=st.sampled_from([0.01, 0.05, 0.2]),
    cmd=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
)
def test_rk4_with_rotated_heading_equals_direct_trigonometry(psi, r, u, dt, cmd):
    """rk4_step carries cos/sin of the heading between stages by rotation (series for small
    increments, math.cos/sin beyond SERIES_MAX_RAD); the result is classical RK4 with
    math.cos/sin at every stage, to rounding. Yaw rates up to 3 rad/s with dt up to 0.2 s take
    both branches."""
    from asvsim.vessel.model import state_derivative

    x0 = state(u=u, v=0.1, r=r, cp=cmd[0], cs=cmd[1])
    x0[L.X_PSI] = psi
    wind, current = (2.0, -3.0), (0.1, 0.05)

    def f(x):
        return state_derivative(x, PV, cmd, current, (0.0, 0.0, 0.0), wind)

    k1 = f(x0)
    k2 = f(x0 + 0.5 * dt * k1)
    k3 = f(x0 + 0.5 * dt * k2)
    k4 = f(x0 + dt * k3)
    ref = x0 + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    x = x0.copy()
    rk4_step(x, PV, dt, cmd[0], cmd[1], *current, 0.0, 0.0, 0.0, *wind, np.empty((4, L.NX)), np.empty(L.NX))
    np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-12)


def test_current_carries_the_vessel():
    """With no thrust and no relative wind a vessel at rest in the water drifts with the current."""
    # air moving with the water, so no air drag acts on the drifting craft
    traj = integrate(state(), (0.0, 0.0), 100.0, current=(0.1, -0.2), wind=(0.1, -0.2))
    assert traj[-1, L.X_N] == pytest.approx(10.0, rel=1e-9)
    assert traj[-1, L.X_E] == pytest.approx(-20.0, rel=1e-9)
    assert np.all(traj[:, L.X_U] == 0.0)


def test_head_wind_slows_the_vessel():
    calm = integrate(state(cp=0.7, cs=0.7), (0.7, 0.7), 200.0)
    windy = integrate(state(cp=0.7, cs=0.7), (0.7, 0.7), 200.0, wind=(-8.0, 0.0))
    assert windy[-1, L.X_U] < calm[-1, L.X_U] - 0.01


@settings(max_examples=50, deadline=None)
@given(thrust=st.floats(-200.0, 350.0), va=st.floats(0.0, 1.0))
def test_thrust_command_round_trip(thrust, va):
    lo, hi = thrust_N(-1.0, va, PV), thrust_N(1.0, va, PV)
    if not lo <= thrust <= hi:
        return
    c = command_for_thrust(thrust, va, PV)
    assert thrust_N(c, va, PV) == pytest.approx(thrust, abs=1e-8)


def test_current_draw_grows_with_command_and_drops_with_advance():
    assert current_A(1.0, 0.0, PV) == pytest.approx(KRISO.bollard_current_A + KRISO.idle_current_A)
    assert current_A(0.0, 0.5, PV) == 0.0
    assert current_A(0.5, 0.0, PV) < current_A(0.8, 0.0, PV)
    assert current_A(0.8, 0.8, PV) < current_A(0.8, 0.0, PV)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_physical(name):
    p = PRESETS[name]
    co = derive_coefficients(p)
    assert np.all(np.linalg.eigvalsh(co.M) > 0)
    D = co.D_linear
    assert np.all(np.linalg.eigvalsh(0.5 * (D + D.T)) > 0)  # dissipative
    assert co.GM_T_m > 0 and co.GM_L_m > 0
    assert 0.3 < co.roll_period_s < 5
    yaw_T = (co.Iz - co.N_rdot) / -co.N_r
    assert 0.3 < yaw_T < 10


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_body_acceleration_jacobian_matches_finite_differences(u, v, r):
    from asvsim.vessel.model import body_acceleration, body_acceleration_jacobian

    J = body_acceleration_jacobian(u, v, r, PV)
    h = 1e-6
    for j in range(3):
        dp = np.array([u, v, r])
        dm = dp.copy()
        dp[j] += h
        dm[j] -= h
        col = (
            np.array(body_acceleration(*dp, 10.0, -3.0, 5.0, PV))
            - np.array(body_acceleration(*dm, 10.0, -3.0, 5.0, PV))
        ) / (2 * h)
        assert np.allclose(J[:, j], col, rtol=1e-4, atol=1e-7)
