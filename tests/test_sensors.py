"""Tests of the sensor models: magnetometer distortion, attitude sensor, GNSS."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvsim.errors import ScenarioError
from asvsim.frames import euler_to_dcm, ned_to_body, wrap_angle
from asvsim.sensors import (
    AttitudeSensorParams,
    GNSSParams,
    MagnetometerParams,
    calibration_truth,
    dropout_mask,
    measure_attitude,
    measure_gnss,
    measure_magnetometer,
    noise_std_nT,
)

B_SITE_NT = np.array([30500.0, -4100.0, 39800.0])  # a mid-latitude core field, NED


def random_attitudes(rng, n, tilt_rad=0.6):
    roll = rng.uniform(-tilt_rad, tilt_rad, n)
    pitch = rng.uniform(-tilt_rad, tilt_rad, n)
    yaw = rng.uniform(-np.pi, np.pi, n)
    return np.stack([roll, pitch, yaw], -1), euler_to_dcm(roll, pitch, yaw)


def random_fields(rng, n, spread_nT=2000.0):
    return B_SITE_NT + rng.normal(0.0, spread_nT, (n, 3))


# ---------------------------------------------------------------- magnetometer: exactness
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 50))
def test_zero_distortion_is_exact_rotation(seed, n):
    rng = np.random.default_rng(seed)
    _, R = random_attitudes(rng, n, tilt_rad=1.5)
    B = random_fields(rng, n, 20000.0)
    currents = rng.uniform(0.0, 40.0, (n, 2))
    t = np.arange(n) / 10.0
    expected = ned_to_body(R, B)
    ideal = MagnetometerParams()
    assert np.array_equal(measure_magnetometer(ideal, R, B, currents, t, rng), expected)
    assert np.array_equal(measure_magnetometer(ideal, R, B, None, t, rng), expected)
    cfg_ideal = MagnetometerParams.from_config({"distortion": "none", "noise_density_nT_rtHz": 0.0}, rng)
    assert np.array_equal(measure_magnetometer(cfg_ideal, R, B, currents, t, rng), expected)


def test_distortion_model_matches_formula():
    rng = np.random.default_rng(3)
    p = MagnetometerParams.from_config({"noise_density_nT_rtHz": 0.0}, rng)
    _, R = random_attitudes(rng, 200)
    B = random_fields(rng, 200)
    i = rng.uniform(0, 30, (200, 2))
    m = measure_magnetometer(p, R, B, i, np.arange(200) * 0.1, rng)
    S, C = p.S, p.C
    want = np.array(
        [S @ C @ R[j].T @ B[j] + p.hard_iron_nT + p.current_coeffs_nT_per_A @ i[j] for j in range(200)]
    )
    np.testing.assert_allclose(m, want, rtol=0, atol=1e-8)
    np.testing.assert_allclose(p.A, S @ C, atol=1e-15)
    np.testing.assert_allclose(C.T @ C, np.eye(3), atol=1e-14)
    assert np.linalg.det(C) == pytest.approx(1.0)
    # current terms are linear in the current
    m0 = measure_magnetometer(p, R, B, np.zeros_like(i), np.arange(200) * 0.1, rng)
    np.testing.assert_allclose(m - m0, i @ p.current_coeffs_nT_per_A.T, atol=1e-8)


def test_currents_required_when_coefficients_nonzero():
    rng = np.random.default_rng(0)
    p = MagnetometerParams(current_coeffs_nT_per_A=np.ones((3, 2)))
    R = np.broadcast_to(np.eye(3), (4, 3, 3))
    with pytest.raises(ValueError, match="currents_A"):
        measure_magnetometer(p, R, np.ones((4, 3)), None, np.arange(4.0), rng)
    with pytest.raises(ValueError, match="shape"):
        measure_magnetometer(p, R, np.ones((4, 3)), np.ones((4, 3)), np.arange(4.0), rng)


# ---------------------------------------------------------------- magnetometer: inverse
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_calibration_truth_inverts_distortion_within_noise(seed):
    rng = np.random.default_rng(seed)
    p = MagnetometerParams.from_config({"noise_density_nT_rtHz": 2.0, "rate_Hz": 10.0}, rng)
    n = 20000
    _, R = random_attitudes(rng, n)
    B = random_fields(rng, n)
    i = rng.uniform(0.0, 40.0, (n, 2))
    m = measure_magnetometer(p, R, B, i, np.arange(n) / p.rate_Hz, rng)
    inv = calibration_truth(p)
    r = m @ inv["W"].T + inv["k_nT"] + i @ inv["current_terms_nT_per_A"].T
    resid = r - ned_to_body(R, B)
    rms = np.sqrt(np.mean(resid**2, axis=0))
    sigma = p.noise_std_nT
    assert sigma == pytest.approx(2.0 * np.sqrt(5.0))
    np.testing.assert_allclose(rms, sigma, rtol=0.10)
    assert np.all(np.abs(resid.mean(axis=0)) < 5 * sigma / np.sqrt(n))
    # the uncalibrated reading is off by the microtesla hard iron
    assert np.sqrt(np.mean((m - ned_to_body(R, B)) ** 2)) > 1000.0


def test_calibration_truth_with_attitude_bias_exact_at_level():
    rng = np.random.default_rng(11)
    p = MagnetometerParams.from_config({"noise_density_nT_rtHz": 0.0}, rng)
    att = AttitudeSensorParams(noise_deg=(0, 0, 0), bias_deg=(0.3, -0.2, 1.5))
    n = 500
    euler = np.stack([np.zeros(n), np.zeros(n), rng.uniform(-np.pi, np.pi, n)], -1)
    R = euler_to_dcm(*euler.T)
    B = random_fields(rng, n)
    m = measure_magnetometer(p, R, B, np.zeros((n, 2)), np.arange(n) * 0.1, rng)
    meas = measure_attitude(att, euler, rng)
    r_meas = ned_to_body(euler_to_dcm(*meas.T), B)
    inv = calibration_truth(p, attitude_bias_rad=att.bias_rad)
    np.testing.assert_allclose(m @ inv["W"].T + inv["k_nT"], r_meas, atol=1e-7)
    plain = calibration_truth(p)
    assert np.max(np.abs(m @ plain["W"].T + plain["k_nT"] - r_meas)) > 100.0


# ---------------------------------------------------------------- magnetometer: noise terms
def test_white_noise_std_follows_density_convention():
    rng = np.random.default_rng(5)
    n = 40000
    for rate in (10.0, 100.0):
        p = MagnetometerParams(noise_density_nT_rtHz=0.5, rate_Hz=rate)
        R = np.broadcast_to(np.eye(3), (n, 3, 3))
        B = np.tile(B_SITE_NT, (n, 1))
        m = measure_magnetometer(p, R, B, None, np.arange(n) / rate, rng)
        std = (m - B).std(axis=0)
        np.testing.assert_allclose(std, 0.5 * np.sqrt(rate / 2.0), rtol=0.03)
    cfg = MagnetometerParams.from_config({"noise_std_nT": 1.3, "rate_Hz": 50.0}, rng)
    assert cfg.noise_std_nT == pytest.approx(1.3)
    assert noise_std_nT(1.0, 2.0) == pytest.approx(1.0)


def test_bias_drift_variance_grows_linearly_in_time():
    rng = np.random.default_rng(8)
    coeff, rate, n, runs = 0.4, 10.0, 1000, 600
    p = MagnetometerParams(bias_drift_nT_rtHz=coeff, rate_Hz=rate)
    t = np.arange(1, n + 1) / rate
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    B = np.zeros((n, 3))
    walks = np.stack([measure_magnetometer(p, R, B, None, t, rng) for _ in range(runs)])
    var = walks.var(axis=0).mean(axis=1)  # over runs, averaged over the 3 axes
    for k in (99, 499, 999):
        # 3 * runs samples: relative std of the variance estimate about sqrt(2 / 1800) = 3.3 %
        assert var[k] == pytest.approx(coeff**2 * t[k], rel=0.15)
    slope = np.polyfit(t, var, 1)[0]
    assert slope == pytest.approx(coeff**2, rel=0.15)
    # increments are independent: the lag-1 correlation of the steps is near zero
    steps = np.diff(walks, axis=1).reshape(-1, 3)
    assert abs(np.corrcoef(steps[:-1, 0], steps[1:, 0])[0, 1]) < 0.02


def test_quantisation_step():
    rng = np.random.default_rng(9)
    q = 0.75
    p = MagnetometerParams(quantisation_nT=q)
    n = 20000
    _, R = random_attitudes(rng, n)
    B = random_fields(rng, n)
    m = measure_magnetometer(p, R, B, None, np.arange(n) * 0.1, rng)
    exact = ned_to_body(R, B)
    np.testing.assert_allclose(m / q, np.round(m / q), atol=1e-6)
    err = m - exact
    assert np.max(np.abs(err)) <= q / 2 + 1e-9
    np.testing.assert_allclose(err.std(axis=0), q / np.sqrt(12.0), rtol=0.05)


# ---------------------------------------------------------------- magnetometer: config
def test_draws_are_reproducible_and_independent_of_explicit_keys():
    a = MagnetometerParams.from_config({}, np.random.default_rng(42))
    b = MagnetometerParams.from_config({}, np.random.default_rng(42))
    c = MagnetometerParams.from_config({}, np.random.default_rng(43))
    assert a.to_dict() == b.to_dict()
    assert a.to_dict() != c.to_dict()
    d = MagnetometerParams.from_config({"hard_iron_nT": [1.0, 2.0, 3.0]}, np.random.default_rng(42))
    assert d.hard_iron_nT.tolist() == [1.0, 2.0, 3.0]
    np.testing.assert_array_equal(d.soft_iron, a.soft_iron)
    np.testing.assert_array_equal(d.misalignment_rotvec_rad, a.misalignment_rotvec_rad)
    np.testing.assert_array_equal(d.current_coeffs_nT_per_A, a.current_coeffs_nT_per_A)
    # and the measurement stream is reproducible too
    rng_attitude = np.random.default_rng(1)
    _, R = random_attitudes(rng_attitude, 100)
    B = random_fields(rng_attitude, 100)
    i = np.ones((100, 2))
    t = np.arange(100) * 0.1
    m1 = measure_magnetometer(a, R, B, i, t, np.random.default_rng(7))
    m2 = measure_magnetometer(b, R, B, i, t, np.random.default_rng(7))
    np.testing.assert_array_equal(m1, m2)


def test_drawn_parameters_follow_stated_distributions():
    draws = [MagnetometerParams.from_config({}, np.random.default_rng(s)) for s in range(300)]
    hard = np.abs(np.array([p.hard_iron_nT for p in draws]))
    assert hard.min() >= 1600.0 and hard.max() <= 2600.0
    assert np.mean(np.array([p.hard_iron_nT for p in draws]) > 0) == pytest.approx(0.5, abs=0.06)
    eig = np.array([np.linalg.eigvalsh(p.soft_iron) for p in draws])
    assert np.all(eig.max(axis=1) - eig.min(axis=1) <= 0.005 + 1e-12)
    assert np.all(np.abs(eig - 1.0) <= 0.0025 + 1e-12)
    assert all(np.allclose(p.soft_iron, p.soft_iron.T) for p in draws)
    mis = np.array([p.misalignment_rotvec_rad for p in draws])
    np.testing.assert_allclose(mis.std(axis=0), np.deg2rad([1.72, 1.72, 2.86]), rtol=0.15)
    assert np.all(np.abs(mis[:, 2]) < 0.2)
    coeffs = np.array([p.current_coeffs_nT_per_A for p in draws])
    assert coeffs.shape == (300, 3, 2)
    assert coeffs.std() == pytest.approx(3.0, rel=0.1)
    narrow = MagnetometerParams.from_config(
        {
            "hard_iron_range_nT": [100.0, 100.0],
            "misalignment_std_deg": [0, 0, 0],
            "soft_iron_axis_spread": 0.0,
            "current_coeff_std_nT_per_A": 0.0,
            "n_thrusters": 3,
        },
        np.random.default_rng(0),
    )
    np.testing.assert_allclose(np.abs(narrow.hard_iron_nT), 100.0)
    np.testing.assert_allclose(narrow.A, np.eye(3), atol=1e-12)
    assert narrow.current_coeffs_nT_per_A.shape == (3, 3)


def test_explicit_parameters_and_degree_misalignment():
    cfg = {
        "soft_iron": [[1.002, 0.001, 0.0], [0.001, 0.998, 0.0], [0.0, 0.0, 1.0]],
        "misalignment_rotvec_deg": [1.0, -2.0, 3.0],
        "hard_iron_nT": [2000.0, -1800.0, 2400.0],
        "current_coeffs_nT_per_A": [[1.0, -1.0], [2.0, 0.5], [0.0, 3.0]],
        "lever_arm_m": [0.2, 0.0, 0.8],
        "quantisation_nT": 0.1,
        "bias_drift_nT_rtHz": 0.01,
    }
    p = MagnetometerParams.from_config(cfg, np.random.default_rng(0))
    np.testing.assert_allclose(p.misalignment_rotvec_rad, np.deg2rad([1.0, -2.0, 3.0]))
    d = p.to_dict()
    assert set(d) == {
        "soft_iron",
        "misalignment_rotvec_rad",
        "hard_iron_nT",
        "current_coeffs_nT_per_A",
        "noise_density_nT_rtHz",
        "bias_drift_nT_rtHz",
        "quantisation_nT",
        "rate_Hz",
        "lever_arm_m",
    }
    back = MagnetometerParams.from_dict(json.loads(json.dumps(d)))
    assert back.to_dict() == d
    assert d["lever_arm_m"] == [0.2, 0.0, 0.8]
    assert d["current_coeffs_nT_per_A"] == cfg["current_coeffs_nT_per_A"]


@pytest.mark.parametrize(
    ("cfg", "key"),
    [
        ({"hard_iron": [1, 2, 3]}, "magnetometer.hard_iron"),
        ({"hard_iron_nT": [1e6, 0, 0]}, "magnetometer.hard_iron_nT"),
        ({"hard_iron_nT": [1, 2]}, "magnetometer.hard_iron_nT"),
        ({"hard_iron_nT": ["a", 2, 3]}, "magnetometer.hard_iron_nT"),
        ({"hard_iron_nT": [float("nan"), 2, 3]}, "magnetometer.hard_iron_nT"),
        ({"soft_iron": [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]}, "magnetometer.soft_iron"),
        ({"soft_iron": [[3, 0, 0], [0, 1, 0], [0, 0, 1]]}, "magnetometer.soft_iron"),
        ({"misalignment_rotvec_rad": [0, 0, 1.0]}, "magnetometer.misalignment_rotvec_rad"),
        (
            {"misalignment_rotvec_rad": [0, 0, 0], "misalignment_rotvec_deg": [0, 0, 0]},
            "magnetometer.misalignment_rotvec_deg",
        ),
        ({"rate_Hz": 0.0}, "magnetometer.rate_Hz"),
        ({"rate_Hz": True}, "magnetometer.rate_Hz"),
        ({"noise_density_nT_rtHz": -1.0}, "magnetometer.noise_density_nT_rtHz"),
        ({"noise_density_nT_rtHz": 1.0, "noise_std_nT": 1.0}, "magnetometer.noise_std_nT"),
        ({"distortion": "ideal"}, "magnetometer.distortion"),
        ({"distortion": "none", "hard_iron_nT": [0, 0, 0]}, "magnetometer.hard_iron_nT"),
        ({"hard_iron_range_nT": [2000, 1000]}, "magnetometer.hard_iron_range_nT"),
        ({"n_thrusters": 2.5}, "magnetometer.n_thrusters"),
        (
            {"n_thrusters": 3, "current_coeffs_nT_per_A": [[1, 2], [1, 2], [1, 2]]},
            "magnetometer.n_thrusters",
        ),
        ({"current_coeffs_nT_per_A": [[1, 2, 3], [1, 2, 3]]}, "magnetometer.current_coeffs"),
        ({"lever_arm_m": [0, 0, 100]}, "magnetometer.lever_arm_m"),
        ({"soft_iron_axis_spread": 0.9}, "magnetometer.soft_iron_axis_spread"),
    ],
)
def test_magnetometer_config_errors_name_the_key(cfg, key):
    with pytest.raises(ScenarioError) as info:
        MagnetometerParams.from_config(cfg, np.random.default_rng(0))
    msg = str(info.value)
    assert key in msg
    assert "\n" not in msg


def test_config_error_states_allowed_range():
    with pytest.raises(ScenarioError, match=r"allowed range \[-100000, 100000\]"):
        MagnetometerParams.from_config({"hard_iron_nT": [2e5, 0, 0]}, np.random.default_rng(0))
    with pytest.raises(ScenarioError, match="allowed keys"):
        MagnetometerParams.from_config({"bogus": 1}, np.random.default_rng(0))
    with pytest.raises(ScenarioError, match="scen.toml: sensors.magnetometer.bogus"):
        MagnetometerParams.from_config(
            {"bogus": 1}, np.random.default_rng(0), section="scen.toml: sensors.magnetometer"
        )


# ---------------------------------------------------------------- attitude sensor
def test_attitude_noise_bias_and_wrap():
    rng = np.random.default_rng(21)
    p = AttitudeSensorParams(noise_deg=(0.02, 0.03, 0.1), bias_deg=(0.5, -0.4, 2.0))
    n = 50000
    euler = np.stack([rng.normal(0, 0.05, n), rng.normal(0, 0.05, n), np.full(n, np.pi - 0.01)], -1)
    meas = measure_attitude(p, euler, rng)
    assert np.all((meas[:, 2] >= -np.pi) & (meas[:, 2] < np.pi))
    assert np.mean(meas[:, 2] < 0) > 0.99  # 2 deg bias pushes yaw across +pi
    err = wrap_angle(meas - euler)
    np.testing.assert_allclose(err.mean(axis=0), p.bias_rad, atol=1e-4)
    np.testing.assert_allclose(err.std(axis=0), p.noise_rad, rtol=0.03)
    ideal = AttitudeSensorParams()
    np.testing.assert_allclose(measure_attitude(ideal, euler, rng), wrap_angle(euler), atol=1e-15)


def test_attitude_config_and_reproducibility():
    a = AttitudeSensorParams.from_config({}, np.random.default_rng(3))
    b = AttitudeSensorParams.from_config({}, np.random.default_rng(3))
    assert a.to_dict() == b.to_dict()
    assert a.rate_Hz == 100.0 and a.noise_deg.tolist() == [0.01, 0.01, 0.05]
    assert np.any(a.bias_deg != 0.0)
    json.dumps(a.to_dict())
    fixed = AttitudeSensorParams.from_config({"bias_deg": [0, 0, 0.1]}, np.random.default_rng(3))
    assert fixed.bias_deg.tolist() == [0.0, 0.0, 0.1]
    for cfg, key in [
        ({"noise": 1}, "attitude.noise"),
        ({"noise_deg": [0.1, 0.1]}, "attitude.noise_deg"),
        ({"noise_deg": [0.1, 0.1, -1]}, "attitude.noise_deg"),
        ({"bias_deg": [0, 0, 0], "bias_std_deg": [0, 0, 0]}, "attitude.bias_std_deg"),
        ({"rate_Hz": -5}, "attitude.rate_Hz"),
    ]:
        with pytest.raises(ScenarioError, match=key):
            AttitudeSensorParams.from_config(cfg, np.random.default_rng(0))


def test_attitude_bias_drift_grows_like_random_walk():
    rng = np.random.default_rng(4)
    p = AttitudeSensorParams(rate_Hz=10.0, bias_drift_deg_rtHz=(0.0, 0.0, 0.01))
    n, runs = 600, 400
    euler = np.zeros((n, 3))
    yaw = np.stack([measure_attitude(p, euler, rng)[:, 2] for _ in range(runs)])
    t = np.arange(n) / 10.0
    assert yaw[:, -1].var() == pytest.approx(np.deg2rad(0.01) ** 2 * t[-1], rel=0.2)


# ---------------------------------------------------------------- GNSS
@settings(max_examples=30, deadline=None)
@given(
    psi=st.floats(-10.0, 10.0),
    xa=st.floats(-3.0, 3.0),
    ya=st.floats(-3.0, 3.0),
    za=st.floats(-3.0, 3.0),
)
def test_gnss_lever_arm_geometry(psi, xa, ya, za):
    p = GNSSParams(antenna_offset_m=(xa, ya, za))
    n, e, valid = measure_gnss(
        p,
        np.array([10.0]),
        np.array([-5.0]),
        np.array([psi]),
        np.array([0.0]),
        np.random.default_rng(0),
    )
    assert valid.all()
    dn, de = n[0] - 10.0, e[0] + 5.0
    assert np.hypot(dn, de) == pytest.approx(np.hypot(xa, ya), abs=1e-9)
    # the forward offset points along the heading, the starboard offset 90 deg clockwise
    np.testing.assert_allclose(
        [dn, de],
        [xa * np.cos(psi) - ya * np.sin(psi), xa * np.sin(psi) + ya * np.cos(psi)],
        atol=1e-9,
    )


def test_gnss_lever_arm_cardinal_headings():
    p = GNSSParams(antenna_offset_m=(1.0, 0.5, -1.0))
    psi = np.array([0.0, np.pi / 2, np.pi, -np.pi / 2])
    n, e, _ = measure_gnss(p, np.zeros(4), np.zeros(4), psi, np.arange(4.0), np.random.default_rng(0))
    np.testing.assert_allclose(
        np.stack([n, e], -1), [[1.0, 0.5], [-0.5, 1.0], [-1.0, -0.5], [0.5, -1.0]], atol=1e-12
    )


def test_gnss_noise_and_dropouts():
    rng = np.random.default_rng(30)
    rate, dur = 0.01, 5.0
    p = GNSSParams(noise_m=(0.4, 0.7), dropout_rate_per_s=rate, dropout_duration_s=dur)
    t = np.arange(0.0, 20000.0, 0.1)
    zeros = np.zeros_like(t)
    n, e, valid = measure_gnss(p, zeros, zeros, zeros, t, rng)
    assert np.array_equal(np.isnan(n), ~valid) and np.array_equal(np.isnan(e), ~valid)
    assert not valid.all() and valid.any()
    # stationary coverage of a Poisson outage process: 1 - exp(-rate * duration)
    assert np.mean(~valid) == pytest.approx(1.0 - np.exp(-rate * dur), rel=0.15)
    # every outage lasts at least one duration (overlaps merge)
    edges = np.flatnonzero(np.diff(valid.astype(int)))
    runs = np.diff(edges)[(~valid)[edges[:-1] + 1]] * 0.1
    assert runs.min() >= dur - 0.1 - 1e-9
    np.testing.assert_allclose([np.nanstd(n), np.nanstd(e)], [0.4, 0.7], rtol=0.03)
    mask = dropout_mask(GNSSParams(), t, rng)
    assert not mask.any()


def test_gnss_correlated_noise_is_gauss_markov():
    rng = np.random.default_rng(31)
    tau = 5.0
    p = GNSSParams(noise_m=(1.0, 1.0), correlation_time_s=tau)
    t = np.arange(0.0, 5000.0, 0.1)
    z = np.zeros_like(t)
    n, _, _ = measure_gnss(p, z, z, z, t, rng)
    assert n.std() == pytest.approx(1.0, rel=0.1)
    lag = 10  # 1 s
    corr = np.corrcoef(n[:-lag], n[lag:])[0, 1]
    assert corr == pytest.approx(np.exp(-1.0 / tau), abs=0.05)


def test_gnss_config():
    p = GNSSParams.from_config(
        {"noise_m": [0.3, 0.3], "dropout_rate_per_s": 0.001, "dropout_duration_s": 10.0}
    )
    assert p.to_dict()["noise_m"] == [0.3, 0.3]
    assert p.to_dict()["antenna_offset_m"] == [0.0, 0.0, -1.0]
    json.dumps(p.to_dict())
    for cfg, key in [
        ({"noise": [1, 1]}, "gnss.noise"),
        ({"noise_m": [1, 1, 1]}, "gnss.noise_m"),
        ({"dropout_rate_per_s": 5.0}, "gnss.dropout_rate_per_s"),
        ({"antenna_offset_m": [0, 0, "x"]}, "gnss.antenna_offset_m"),
        ({"rate_Hz": 0}, "gnss.rate_Hz"),
    ]:
        with pytest.raises(ScenarioError, match=key):
            GNSSParams.from_config(cfg)


@settings(max_examples=40, deadline=None)
@given(value=st.floats(-2e5, 2e5, allow_nan=False), axis=st.integers(0, 2))
def test_hard_iron_range_property(value, axis):
    hard = [0.0, 0.0, 0.0]
    hard[axis] = value
    cfg = {"hard_iron_nT": hard}
    if abs(value) <= 1e5:
        p = MagnetometerParams.from_config(cfg, np.random.default_rng(0))
        assert p.hard_iron_nT[axis] == value
    else:
        with pytest.raises(ScenarioError, match="hard_iron_nT"):
            MagnetometerParams.from_config(cfg, np.random.default_rng(0))
