"""Tests of the navigation EKF against trajectories simulated here with a known model."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

from asvsim.errors import ScenarioError
from asvsim.frames import wrap_angle
from asvsim.navigation import NavigationEKF, NavigationParams, build_ekf, finite_difference_jacobian
from asvsim.sensors import AttitudeSensorParams, GNSSParams, measure_attitude, measure_gnss

MASS = np.array([400.0, 600.0, 500.0])  # kg, kg, kg m^2 (rigid body plus added mass)
DAMP = np.array([80.0, 300.0, 250.0])  # N s/m, N s/m, N m s
ACCEL_PSD = np.array([4e-3, 4e-3, 1e-4])  # m^2/s^3, m^2/s^3, rad^2/s^3
DT_FINE = 0.01
DT_NAV = 0.1
ANTENNA = (0.8, 0.3, -1.0)
GNSS_STD = (0.5, 0.5)
HEADING_STD_DEG = 0.2


def accel(nu, tau):
    return (tau - DAMP * nu) / MASS


def accel_jac(nu, tau):
    return np.diag(-DAMP / MASS)


def deriv(x, tau):
    """Continuous dynamics for states (..., 6) and forces (..., 3)."""
    psi, u, v, r = x[..., 2], x[..., 3], x[..., 4], x[..., 5]
    c, s = np.cos(psi), np.sin(psi)
    nu_dot = (tau - DAMP * x[..., 3:]) / MASS
    return np.concatenate([np.stack([u * c - v * s, u * s + v * c, r], -1), nu_dot], -1)


def tau_schedule(t):
    """Straight legs and constant turns of both signs, 60 s each (surge 80 N -> 1 m/s)."""
    phase = int(t // 60.0) % 4
    yaw_moment = {0: 0.0, 1: 12.5, 2: 0.0, 3: -15.0}[phase]
    return np.array([80.0, 0.0, yaw_moment])


def simulate_truth(x0, duration_s, rng, noise=True):
    """Fine RK4 plus Euler-Maruyama acceleration noise; returns states at the nav epochs."""
    sub = round(DT_NAV / DT_FINE)
    n_nav = round(duration_s / DT_NAV)
    x = np.array(x0, float)
    out = np.empty((n_nav + 1, *x.shape))
    taus = np.empty((n_nav, 3))
    out[0] = x
    for k in range(n_nav):
        tau = tau_schedule(k * DT_NAV)
        taus[k] = tau
        for _ in range(sub):
            k1 = deriv(x, tau)
            k2 = deriv(x + 0.5 * DT_FINE * k1, tau)
            k3 = deriv(x + 0.5 * DT_FINE * k2, tau)
            k4 = deriv(x + DT_FINE * k3, tau)
            x = x + DT_FINE / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            if noise:
                x[..., 3:] += rng.standard_normal(x[..., 3:].shape) * np.sqrt(ACCEL_PSD * DT_FINE)
        out[k + 1] = x
    out[..., 2] = wrap_angle(out[..., 2])
    return out, taus


def make_ekf(x0, P0, **kw):
    return NavigationEKF(
        accel,
        DT_NAV,
        x0,
        P0,
        accel_noise_psd=ACCEL_PSD,
        gnss_std_m=GNSS_STD,
        heading_std_rad=math.radians(HEADING_STD_DEG),
        antenna_offset_m=ANTENNA,
        **kw,
    )


def run_filter(truth, taus, rng, jac=True, sample_every=None):
    """Run one EKF over a truth trajectory with sensor-model measurements."""
    n_nav = taus.shape[0]
    t = np.arange(n_nav + 1) * DT_NAV
    gnss = GNSSParams(noise_m=GNSS_STD, antenna_offset_m=ANTENNA)
    att = AttitudeSensorParams(rate_Hz=1.0 / DT_NAV, noise_deg=(0.0, 0.0, HEADING_STD_DEG))
    gn, ge, valid = measure_gnss(gnss, truth[:, 0], truth[:, 1], truth[:, 2], t, rng)
    euler = np.stack([np.zeros_like(t), np.zeros_like(t), truth[:, 2]], -1)
    psi_meas = measure_attitude(att, euler, rng, t)[:, 2]
    P0 = np.array([1.0, 1.0, math.radians(2.0), 0.2, 0.2, 0.02]) ** 2
    x0 = truth[0] + rng.standard_normal(6) * np.sqrt(P0)
    ekf = make_ekf(x0, P0, jac_fn=accel_jac if jac else None)
    est = np.empty_like(truth)
    nees = []
    est[0] = ekf.x
    for k in range(n_nav):
        ekf.predict(taus[k])
        ekf.update_gnss(gn[k + 1], ge[k + 1])
        ekf.update_attitude(psi_meas[k + 1])
        est[k + 1] = ekf.x
        if sample_every and (k + 1) % sample_every == 0:
            nees.append(ekf.nees(truth[k + 1]))
    return est, np.array(nees), (gn, ge, valid)


@pytest.fixture(scope="module")
def monte_carlo():
    """Eight independent 300 s runs starting near heading +pi, so turns cross the wrap."""
    rng = np.random.default_rng(2024)
    runs = 8
    x0 = np.zeros((runs, 6))
    x0[:, 2] = np.pi - 0.2
    x0[:, 3] = 1.0
    truth, taus = simulate_truth(x0, 300.0, rng)
    results = [run_filter(truth[:, j], taus, rng, sample_every=200) for j in range(runs)]
    return truth, taus, results


def test_nees_within_chi_square_bounds(monte_carlo):
    _, _, results = monte_carlo
    nees = np.concatenate([r[1] for r in results])
    m = nees.size  # samples 20 s apart: longer than the error correlation time
    lo, hi = chi2.ppf([0.025, 0.975], df=6 * m) / m
    assert lo < nees.mean() < hi, (nees.mean(), lo, hi)


def test_position_rmse_below_raw_gnss_noise(monte_carlo):
    truth, _, results = monte_carlo
    est_err, raw_err = [], []
    for j, (est, _, (gn, ge, _)) in enumerate(results):
        tr = truth[:, j]
        c, s = np.cos(tr[:, 2]), np.sin(tr[:, 2])
        ant_n = tr[:, 0] + c * ANTENNA[0] - s * ANTENNA[1]
        ant_e = tr[:, 1] + s * ANTENNA[0] + c * ANTENNA[1]
        raw_err.append(np.hypot(gn - ant_n, ge - ant_e)[1:])
        est_err.append(np.hypot(est[:, 0] - tr[:, 0], est[:, 1] - tr[:, 1])[100:])
    rmse = np.sqrt(np.mean(np.concatenate(est_err) ** 2))
    raw = np.sqrt(np.mean(np.concatenate(raw_err) ** 2))
    assert raw == pytest.approx(np.hypot(*GNSS_STD), rel=0.05)
    assert rmse < 0.6 * raw, (rmse, raw)


def test_heading_tracks_across_the_wrap(monte_carlo):
    truth, _, results = monte_carlo
    psi = truth[:, :, 2]
    crossings = np.abs(np.diff(psi, axis=0)) > np.pi
    assert crossings.any(), "the trajectory must cross +-pi"
    # after a 10 s transient from the drawn initial error (2 deg std)
    errs = np.concatenate([wrap_angle(r[0][100:, 2] - truth[100:, j, 2]) for j, r in enumerate(results)])
    assert np.all(np.abs(errs) < math.radians(5 * HEADING_STD_DEG))
    assert np.sqrt(np.mean(errs**2)) < math.radians(HEADING_STD_DEG)
    est_psi = np.concatenate([r[0][:, 2] for r in results])
    assert np.all((est_psi >= -np.pi) & (est_psi < np.pi))


def test_heading_innovation_is_wrapped():
    x0 = [0.0, 0.0, np.pi - 0.01, 1.0, 0.0, 0.0]
    ekf = make_ekf(x0, np.array([1.0, 1.0, 0.1, 0.1, 0.1, 0.01]) ** 2)
    ekf.update_attitude(-np.pi + 0.01)
    # the innovation is +0.02 rad, not -2 pi + 0.02: the estimate moves across +pi
    assert ekf.filter.y[0] == pytest.approx(0.02, abs=1e-12)
    assert abs(wrap_angle(ekf.x[2] - np.pi)) < 0.011
    assert -np.pi <= ekf.x[2] < np.pi
    assert ekf.last_nis == pytest.approx(0.02**2 / (0.1**2 + math.radians(HEADING_STD_DEG) ** 2))


def test_nan_gnss_is_skipped_and_yaw_rate_update():
    ekf = make_ekf([5.0, 3.0, 0.3, 1.0, 0.0, 0.0], np.full(6, 0.25))
    x, P = ekf.x, ekf.P
    assert ekf.update_gnss(float("nan"), 1.0) is False
    np.testing.assert_array_equal(ekf.x, x)
    np.testing.assert_array_equal(ekf.P, P)
    assert ekf.update_attitude(float("nan")) is False
    assert ekf.update_attitude(0.3, 0.05) is True
    assert ekf.P[5, 5] < P[5, 5] / 10
    assert ekf.x[5] == pytest.approx(0.05, abs=1e-3)
    assert ekf.update_gnss(5.5, 3.0) is True
    assert ekf.P[0, 0] < P[0, 0]


def test_mean_propagation_matches_fine_truth():
    """Noise-free: predict-only follows the finely integrated truth (kinematic signs)."""
    x0 = np.array([0.0, 0.0, 0.5, 0.8, 0.1, 0.02])
    truth, taus = simulate_truth(x0, 120.0, None, noise=False)
    for name, tol in (("rk4", 1e-4), ("heun", 0.05)):
        ekf = make_ekf(x0, np.full(6, 1e-4), integrator=name)
        for tau in taus:
            ekf.predict(tau)
        err = ekf.x - truth[-1]
        err[2] = wrap_angle(err[2])
        assert np.max(np.abs(err)) < tol, (name, err)
    # without measurements the velocity variances reach the stationary value of the damped
    # white-acceleration process, q m / (2 d), and the position variance keeps growing
    np.testing.assert_allclose(np.diag(ekf.P)[3:], ACCEL_PSD * MASS / (2 * DAMP), rtol=0.02)
    assert ekf.P[0, 0] + ekf.P[1, 1] > 50.0


def test_finite_difference_jacobian_matches_analytic():
    quad = np.array([40.0, 200.0, 100.0])

    def nonlinear(nu, tau):
        return (tau - DAMP * nu - quad * np.abs(nu) * nu) / MASS

    nu = np.array([1.2, -0.3, 0.05])
    J = finite_difference_jacobian(nonlinear, nu, np.array([80.0, 0.0, 5.0]))
    np.testing.assert_allclose(J, np.diag(-(DAMP + 2 * quad * np.abs(nu)) / MASS), atol=1e-6)


def test_finite_difference_filter_equals_analytic_jacobian():
    rng = np.random.default_rng(5)
    x0 = np.array([[0.0, 0.0, 1.0, 1.0, 0.0, 0.0]])
    truth, taus = simulate_truth(x0, 30.0, rng)
    a, _, _ = run_filter(truth[:, 0], taus, np.random.default_rng(1), jac=True)
    b, _, _ = run_filter(truth[:, 0], taus, np.random.default_rng(1), jac=False)
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_constructor_rejects_bad_arguments():
    with pytest.raises(ValueError, match="integrator"):
        make_ekf(np.zeros(6), np.ones(6), integrator="magic")
    with pytest.raises(ValueError, match="dt_s"):
        NavigationEKF(accel, 0.0, np.zeros(6), np.ones(6))
    with pytest.raises(ValueError, match="PSD"):
        NavigationEKF(accel, 0.1, np.zeros(6), np.ones(6), accel_noise_psd=(-1, 0, 0))


# ---------------------------------------------------------------- scenario table
def test_navigation_params_from_config_and_build():
    gnss = GNSSParams(noise_m=(0.3, 0.4), antenna_offset_m=(0.5, 0.1, -1.2))
    att = AttitudeSensorParams(noise_deg=(0.01, 0.01, 0.08))
    p = NavigationParams.from_config({"yaw_accel_noise_psd_deg2_s3": 1.0}, gnss, att)
    assert p.gnss_std_m.tolist() == [0.3, 0.4]
    assert p.heading_std_deg == pytest.approx(0.08)
    assert p.antenna_offset_m.tolist() == [0.5, 0.1, -1.2]
    json.dumps(p.to_dict())
    ekf = build_ekf(p, accel, 0.1, np.zeros(6), jac_fn=accel_jac)
    np.testing.assert_allclose(ekf.P, p.P0)
    # the yaw PSD is converted from deg^2/s^3: the r variance grows by q dt over one step
    ekf2 = build_ekf(p, accel, 0.1, np.zeros(6), jac_fn=accel_jac)
    ekf2.predict(np.zeros(3))
    phi = 1.0 - DAMP[2] / MASS[2] * 0.1 + 0.5 * (DAMP[2] / MASS[2] * 0.1) ** 2
    expected = phi**2 * p.P0[5, 5] + math.radians(1.0) ** 2 * 0.1
    assert ekf2.P[5, 5] == pytest.approx(expected, rel=0.02)
    ekf.update_gnss(0.0, 0.0)
    np.testing.assert_allclose(ekf.filter.S - ekf.filter.S.T, 0.0, atol=1e-12)
    assert ekf.filter.S[0, 0] > 0.3**2


@pytest.mark.parametrize(
    ("cfg", "key"),
    [
        ({"gnss_std": 1.0}, "navigation.gnss_std"),
        ({"gnss_std_m": [0.0, 1.0]}, "navigation.gnss_std_m"),
        ({"integrator": "leapfrog"}, "navigation.integrator"),
        ({"enabled": "yes"}, "navigation.enabled"),
        ({"accel_noise_psd_m2_s3": [-1.0, 0.0]}, "navigation.accel_noise_psd_m2_s3"),
        ({"initial_heading_std_deg": 0.0}, "navigation.initial_heading_std_deg"),
    ],
)
def test_navigation_config_errors(cfg, key):
    with pytest.raises(ScenarioError, match=key):
        NavigationParams.from_config(cfg)


def test_unmodelled_current_is_absorbed_by_position_noise():
    """A 0.15 m/s current the model does not know: the estimate still beats raw GNSS."""
    rng = np.random.default_rng(3)
    x0 = np.array([0.0, 0.0, 0.3, 1.0, 0.0, 0.0])
    truth, taus = simulate_truth(x0, 300.0, rng)
    t = np.arange(truth.shape[0]) * DT_NAV
    truth[:, 0] += 0.05 * t
    truth[:, 1] += 0.14 * t
    gnss = GNSSParams(noise_m=GNSS_STD, antenna_offset_m=ANTENNA)
    att = AttitudeSensorParams(rate_Hz=10.0, noise_deg=(0.0, 0.0, 0.05))
    ekf = build_ekf(NavigationParams.from_config({}, gnss, att), accel, DT_NAV, truth[0])
    gn, ge, _ = measure_gnss(gnss, truth[:, 0], truth[:, 1], truth[:, 2], t, rng)
    psi = measure_attitude(att, np.stack([0 * t, 0 * t, truth[:, 2]], -1), rng, t)[:, 2]
    est = np.empty((taus.shape[0], 6))
    for k, tau in enumerate(taus):
        ekf.predict(tau)
        ekf.update_gnss(gn[k + 1], ge[k + 1])
        ekf.update_attitude(psi[k + 1])
        est[k] = ekf.x
    err = np.hypot(est[100:, 0] - truth[101:, 0], est[100:, 1] - truth[101:, 1])
    assert np.sqrt(np.mean(err**2)) < 0.6 * np.hypot(*GNSS_STD)
    assert np.max(err) < 1.5


@pytest.mark.parametrize("with_r", [False, True])
def test_joint_update_equals_sequential_updates(with_r):
    x0 = [3.0, -2.0, np.pi - 0.02, 1.0, 0.1, 0.01]
    P0 = np.array([2.0, 2.0, 0.1, 0.3, 0.3, 0.02]) ** 2
    r = 0.012 if with_r else None
    a, b = make_ekf(x0, P0), make_ekf(x0, P0)
    for k in range(5):
        a.predict(np.array([80.0, 0.0, 3.0]))
        b.predict(np.array([80.0, 0.0, 3.0]))
        z = (3.5 + 0.1 * k, -1.0, -np.pi + 0.01)
        a.update_gnss(z[0], z[1])
        a.update_attitude(z[2], r)
        assert b.update_gnss_attitude(*z, r) is True
        np.testing.assert_allclose(b.x, a.x, atol=1e-10)
        np.testing.assert_allclose(b.P, a.P, atol=1e-12)
    # a NaN fix falls back to the heading alone
    c, d = make_ekf(x0, P0), make_ekf(x0, P0)
    c.update_attitude(0.5)
    assert d.update_gnss_attitude(float("nan"), 0.0, 0.5) is True
    np.testing.assert_allclose(d.x, c.x, atol=1e-12)
    assert d.update_gnss_attitude(float("nan"), 0.0, float("nan")) is False


def test_lean_update_matches_filterpy_base_update():
    """The overridden update gives filterpy's ExtendedKalmanFilter.update result exactly."""
    from filterpy.kalman import ExtendedKalmanFilter

    rng = np.random.default_rng(12)
    for _ in range(10):
        a = make_ekf(rng.normal(size=6), np.ones(6))
        L = rng.normal(size=(6, 6))
        a.filter.P = L @ L.T + np.eye(6)
        b = make_ekf(a.x, a.P)
        z = rng.normal(size=3)
        H = rng.normal(size=(3, 6))
        R = np.diag(rng.uniform(0.1, 1.0, 3))
        a.filter.update(z, lambda x, H=H: H, lambda x, H=H: H @ x, R=R)
        ExtendedKalmanFilter.update(b.filter, z, lambda x, H=H: H, lambda x, H=H: H @ x, R=R)
        np.testing.assert_allclose(a.filter.x, b.filter.x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(a.filter.P, b.filter.P, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(a.filter.K, b.filter.K, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(a.filter.y, b.filter.y, atol=1e-15)


def test_transition_and_noise_match_van_loan_discretisation():
    """F and Q agree with the exact discretisation (matrix exponential, Van Loan) to O(dt^3)."""
    from scipy.linalg import expm

    from asvsim.navigation.ekf import transition_and_noise

    rng = np.random.default_rng(3)
    x = np.array([1.0, -2.0, 0.7, 0.8, 0.1, 0.05])
    J = rng.normal(scale=0.3, size=(3, 3))
    qc = np.array([1e-3, 2e-3, 1e-5, 1e-3, 1e-3, 1e-4])
    c, s = np.cos(x[2]), np.sin(x[2])
    A = np.zeros((6, 6))
    A[0, 2], A[0, 3], A[0, 4] = -x[3] * s - x[4] * c, c, -s
    A[1, 2], A[1, 3], A[1, 4] = x[3] * c - x[4] * s, s, c
    A[2, 5] = 1.0
    A[3:, 3:] = J
    errs, scaled = [], []
    for dt in (0.1, 0.05):
        F, Q = transition_and_noise(x, J, qc, dt)
        # Van Loan: expm([[-A, Qc], [0, A^T]] dt) = [[., F^-1 Q], [0, F^T]]
        M = np.zeros((12, 12))
        M[:6, :6], M[:6, 6:], M[6:, 6:] = -A, np.diag(qc), A.T
        E = expm(M * dt)
        F_exact = E[6:, 6:].T
        Q_exact = F_exact @ E[:6, 6:]
        errs.append((np.abs(F - F_exact).max(), np.abs(Q - Q_exact).max()))
        scaled.append(((F_exact - F) / dt**3, (Q_exact - Q) / dt**3))
        np.testing.assert_allclose(Q, Q.T, atol=1e-18)
    # third-order local error: halving dt divides the error by about 8
    assert errs[0][0] / errs[1][0] == pytest.approx(8.0, rel=0.2)
    assert errs[0][1] / errs[1][1] == pytest.approx(8.0, rel=0.2)
    # and the leading error terms are the series' next ones (Richardson-extrapolated to dt -> 0):
    # F misses A^3 dt^3/6; of Q's dt^3 term (A^2 Qc + 2 A Qc A^T + Qc A^T^2) dt^3/6 it keeps
    # A Qc A^T dt^3/3, so it misses (A^2 Qc + Qc A^T^2) dt^3/6
    Qc = np.diag(qc)
    lead_F = 2.0 * scaled[1][0] - scaled[0][0]
    lead_Q = 2.0 * scaled[1][1] - scaled[0][1]
    np.testing.assert_allclose(lead_F, A @ A @ A / 6.0, atol=1e-3 * np.abs(A @ A @ A).max())
    want = (A @ A @ Qc + Qc @ A.T @ A.T) / 6.0
    np.testing.assert_allclose(lead_Q, want, atol=1e-2 * np.abs(want).max())


@settings(deadline=None)
@given(st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_spd_inverse_is_the_inverse(m, seed):
    from asvsim.navigation.algebra import spd_inverse

    rng = np.random.default_rng(seed)
    L = rng.normal(size=(m, m))
    S = L @ L.T + 0.1 * np.eye(m)
    np.testing.assert_allclose(spd_inverse(S) @ S, np.eye(m), atol=1e-8)


def test_joseph_update_rejects_indefinite_innovation_covariance():
    from asvsim.navigation.ekf import joseph_update

    H = np.eye(2, 6)
    with pytest.raises(np.linalg.LinAlgError, match="positive definite"):
        joseph_update(np.zeros(6), np.zeros((6, 6)), np.zeros(2), H, -np.eye(2))
