"""Nomoto identification, pole placement with python-control, loop analysis."""

import math

import control
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from asvsim.control import analysis as ana
from asvsim.control import design as d
from asvsim.control import identify as idf
from asvsim.control.figures import analysis_figure
from asvsim.vessel.pack import pack_vessel
from asvsim.vessel.params import PRESETS, derive_coefficients

KRISO = PRESETS["kriso"]
DT = 0.05


def first_order_data(K, T, n_in, dt=DT, r0=0.0):
    """Yaw rate of K / (T s + 1) under the zero-order-held input ``n_in`` (python-control)."""
    sysd = control.sample_system(control.ss(-1.0 / T, K / T, 1.0, 0.0), dt, method="zoh")
    t = np.arange(len(n_in)) * dt
    return np.asarray(control.forced_response(sysd, T=t, U=n_in, X0=r0).outputs).ravel()


@settings(max_examples=25, deadline=None)
@given(
    K=st.floats(1e-4, 0.1),
    T=st.one_of(st.floats(0.3, 20.0), st.floats(-30.0, -5.0)),
    seed=st.integers(0, 2**31 - 1),
)
def test_fit_recovers_k_and_t_of_a_first_order_plant(K, T, seed):
    """Random zero-order-held moments (a pseudo-random binary sequence plus a step) drive a
    known first-order plant; the fit returns its K and T, also for an unstable plant (T < 0)."""
    rng = np.random.default_rng(seed)
    n = int(min(60.0, 3 * abs(T) + 20.0) / DT)
    amp = 0.05 / K  # about 0.05 rad/s of yaw rate
    prbs = amp * np.repeat(rng.choice([-1.0, 1.0], n // 20 + 1), 20)[:n]
    step = np.full(n // 2, amp)
    r1 = first_order_data(K, T, prbs)
    r2 = first_order_data(K, T, step, r0=0.01)
    noise = 1e-4 * 0.05
    k_fit, t_fit, rmse = idf.fit_first_order([(r1 + noise * rng.standard_normal(n), prbs), (r2, step)], DT)
    assert k_fit == pytest.approx(K, rel=1e-2)
    assert t_fit == pytest.approx(T, rel=1e-2)
    assert rmse < 5 * noise + 1e-5 * max(np.max(np.abs(r1)), np.max(np.abs(r2)))


def test_small_signal_identification_matches_the_linearised_model():
    """A 2 N m manoeuvre sees the linear sway-yaw dynamics: K equals its static gain within 3 %,
    and T lies between its fast pole T2 and Nomoto's T1 + T2 - T3. The uncoupled estimate
    (Iz - N_rdot) / (-N_r) is about 25 % below the identified T (sway coupling)."""
    m = idf.identify_nomoto(KRISO, step_moment_Nm=2.0)
    lin = idf.linearised_nomoto(KRISO, m.speed_mps)
    assert m.K == pytest.approx(lin.K, rel=0.03)
    c = derive_coefficients(KRISO)
    fast = min(-1.0 / np.real(control.poles(control.ss(*_sway_yaw(c, m.speed_mps)))))
    assert fast < m.T < lin.T  # lin.T = T1 + T2 - T3
    t_uncoupled = (c.Iz - c.N_rdot) / (-c.N_r)
    assert t_uncoupled == pytest.approx(m.T, rel=0.3)
    assert 1.0 / (-c.N_r) == pytest.approx(m.K, rel=0.2)
    assert m.yaw_rate_rmse_radps < 0.05 * np.max(np.abs(m.data["step"]["r_radps"]))


def _sway_yaw(c, U):
    yrd = 0.5 * (c.Y_rdot + c.N_vdot)
    n_mat = -np.array(
        [[c.Y_v, c.Y_r - (c.m - c.X_udot) * U], [c.N_v - (c.X_udot - c.Y_vdot) * U, c.N_r + yrd * U]]
    )
    A = -np.linalg.solve(c.M[1:, 1:], n_mat)
    return A, np.linalg.solve(c.M[1:, 1:], [[0.0], [1.0]]), [[0.0, 1.0]], [[0.0]]


def test_default_identification_of_every_preset_fits_and_gives_the_surge_constant():
    """Both presets: a first-order fit within 10 % RMS of the yaw-rate swing, and the surge time
    constant near the linearised M11 / slope (the 0.3 s thruster lag adds to it)."""
    for p in PRESETS.values():
        m = idf.identify_nomoto(p)
        swing = np.ptp(m.data["zigzag"]["r_radps"])
        assert np.isfinite(m.K) and np.isfinite(m.T) and m.K / m.T > 0
        assert m.yaw_rate_rmse_radps < 0.1 * swing
        c = derive_coefficients(p)
        u0 = m.speed_mps
        air = 0.5 * 1.225 * p.frontal_windage_m2 * p.wind_cx
        cmd = idf._cruise_command(pack_vessel(p), u0)
        slope = (
            -c.X_u
            + 2 * (-c.X_uu + air) * u0
            + 2 * p.bollard_thrust_N * (cmd + idf.SURGE_STEP_COMMAND / 2) / p.zero_thrust_speed_mps
        )
        tau = (c.m - c.X_udot) / slope
        assert tau < m.surge_time_constant_s < tau + 2 * p.thruster_time_constant_s, (p.name, tau)


@settings(max_examples=30, deadline=None)
@given(K=st.floats(1e-4, 0.1), T=st.floats(0.5, 10.0), wn=st.floats(0.2, 3.0), zeta=st.floats(0.4, 1.5))
def test_designed_gains_place_the_closed_loop_poles(K, T, wn, zeta):
    """The PD law with derivative on r, closed around the Nomoto model, has the requested poles."""
    m = idf.NomotoModel(K=K, T=T)
    if 2 * zeta * wn * T < 1.0:  # the hull alone is more damped than asked: kd would be negative
        with pytest.raises(d.DesignError):
            d.design_heading_pd(m, wn, zeta)
        return
    g = d.design_heading_pd(m, wn, zeta)
    cl = ana.closed_loop(m, g)["reference"]
    want = np.sort_complex(d.desired_poles(wn, zeta))
    got = np.sort_complex(control.poles(cl))
    assert np.allclose(got, want, rtol=1e-6, atol=1e-8 * wn)
    assert control.dcgain(cl) == pytest.approx(1.0)  # no steady heading error
    assert g.kp == pytest.approx(wn**2 * T / K, rel=1e-9)
    assert g.kd == pytest.approx((2 * zeta * wn * T - 1) / K, rel=1e-9)


def test_critically_damped_design_uses_repeated_poles():
    m = idf.NomotoModel(K=0.002, T=2.0)
    g = d.design_heading_pd(m, 0.8, 1.0)
    assert np.allclose(control.poles(ana.closed_loop(m, g)["reference"]), [-0.8, -0.8], atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(K=st.floats(1e-4, 0.1), T=st.floats(0.5, 10.0), w=st.floats(0.6, 3.0), U=st.floats(0.3, 2.5))
def test_path_following_design_places_three_poles(K, T, w, U):
    m = idf.NomotoModel(K=K, T=T)
    if 2 * w * T < 1.0 - 1e-9:  # the hull's own yaw damping exceeds the pattern's: kd < 0
        with pytest.raises(d.DesignError):
            d.design_path_following(m, U, w)
        return
    g = d.design_path_following(m, U, w)
    sys = d.path_following_ss(m, U)
    F = np.array([[g.kp * g.cross_track_gain_per_m, g.kp, g.kd]])
    poles = np.linalg.eigvals(sys.A - sys.B @ F)
    assert np.allclose(np.sort_complex(poles), np.sort_complex(d.butterworth_poles(w)), rtol=1e-6)
    assert g.cross_track_gain_per_m == pytest.approx(w / (2 * U), rel=1e-9)


def test_analysis_margins_and_prediction_match_the_nonlinear_step():
    """On kriso the Nomoto + PD prediction of a 10 deg heading step follows the full nonlinear
    closed loop (thrusters, allocation, surge coupling) within 0.5 deg RMS; the loop with the
    thruster lag and the half-sample hold keeps healthy margins."""
    m = idf.identify_nomoto(KRISO)
    g = d.design_heading_pd(m, 0.8, 0.9)
    an = ana.analyse(m, g, KRISO)
    assert an.step_mismatch_deg() < 0.5
    assert 10.0 < an.gain_margin_dB < 80.0
    assert 40.0 < an.phase_margin_deg < 90.0
    assert 0.3 * 0.8 < an.bandwidth_radps < 3 * 0.8
    assert an.predicted_psi_deg[-1] == pytest.approx(10.0, abs=0.05)
    assert abs(an.simulated_psi_deg[-1] - 10.0) < 0.2


def test_analysis_figure_is_written(tmp_path):
    m = idf.NomotoModel(K=0.002, T=2.0)
    an = ana.analyse(m, d.design_heading_pd(m, 0.8, 0.9), KRISO, duration_s=10.0)
    fig = analysis_figure(an, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 1000
    assert [a.get_ylabel() for a in fig.axes] == ["heading [deg]", "yaw moment command [N m]"]


def test_analysis_figure_draws_on_given_axes_and_saves_only_when_asked(tmp_path):
    from matplotlib.figure import Figure

    m = idf.NomotoModel(K=0.002, T=2.0)
    an = ana.analyse(m, d.design_heading_pd(m, 0.8, 0.9), duration_s=5.0)
    axes = Figure().subplots(2, 1)
    assert analysis_figure(an, ax=axes, title="t") is axes[0].figure
    assert axes[0].get_title() == "t" and len(axes[0].lines) == 2  # prediction, step level
    assert not list(tmp_path.iterdir())


def test_blend_scale_keeps_crabbing_out_of_pure_pursuit():
    crab = d.crab_angle_rad(0.26, 0.77)
    sigma = d.blend_heading_scale_deg(crab, 20.0)
    w = 1 - math.exp(-((math.degrees(crab) / sigma) ** 2))
    assert w == pytest.approx(d.CRAB_LOS_WEIGHT)
    assert d.blend_heading_scale_deg(0.0, 20.0) == 20.0


@settings(deadline=None, max_examples=25)
@given(
    st.floats(1e-3, 5e-2),
    st.floats(0.5, 8.0),
    st.floats(0.3, 2.0),
    st.floats(50.0, 800.0),
    st.floats(0.05, 2.0),
    st.floats(1.0, 5.0),
)
def test_noise_radius_puts_the_position_noise_moment_at_the_limit(K, T, U, n_max, sigma, n_sigma):
    """At the noise radius the designed loop gain on d_e, K_p k, maps n_sigma sigma to N_max."""
    nom = idf.NomotoModel(K=K, T=T)
    w = d.radius_for_position_noise(nom, U, n_max, sigma, n_sigma)
    assume(2 * w * T > 1.0 + 1e-6)  # else the pattern needs a negative kd (tested above)
    g = d.design_path_following(nom, U, w)
    assert g.kp * g.cross_track_gain_per_m * n_sigma * sigma == pytest.approx(n_max, rel=1e-6)
    # more noise -> a slower loop; no noise -> no limit
    assert d.radius_for_position_noise(nom, U, n_max, 2 * sigma, n_sigma) < w
    assert d.radius_for_position_noise(nom, U, n_max, 0.0, n_sigma) == math.inf


@pytest.mark.parametrize(
    "args",
    [
        dict(speed_mps=0.0),
        dict(max_yaw_moment_Nm=-1.0),
        dict(n_sigma=0.0),
        dict(position_std_m=float("nan")),
        dict(position_std_m=-0.1),
    ],
)
def test_noise_radius_rejects_bad_input(args):
    kw = dict(speed_mps=1.0, max_yaw_moment_Nm=400.0, position_std_m=0.5, n_sigma=3.0) | args
    with pytest.raises(d.DesignError, match="radius_for_position_noise"):
        d.radius_for_position_noise(idf.NomotoModel(K=0.002, T=2.0), **kw)
    with pytest.raises(d.DesignError, match="nomoto.b"):
        d.radius_for_position_noise(idf.NomotoModel(K=-0.002, T=2.0), 1.0, 400.0, 0.5)
