"""Calibration methods against an independent forward model (tests/synthetic_survey.py)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from synthetic_survey import (
    B_REF,
    SPEED_MPS,
    Distortion,
    GridSmoother,
    crossing_survey,
    dipole_anomaly,
    gaussian_anomaly,
    make_survey,
    typical_distortion,
)

from asvsim.calibration import (
    CALIBRATED_COLUMNS,
    METHODS,
    AffineCalibrator,
    CalibrationWarning,
    JointCalibrator,
    evaluate,
    fit_ellipse,
    fit_ellipsoid,
    heading_coverage_deg,
    kabsch,
    solve_affine,
)
from asvsim.calibration.diagnostics import robust_scale
from asvsim.data import SurveyLog
from asvsim.errors import CalibrationError, LogFormatError, NotFittedError
from asvsim.geo import UTMProjection
from asvsim.io import to_jsonable

NOISE_NT = 5.0


def make(method: str, **kw):
    """A calibrator; joint gets the test's kernel smoother as its gridder."""
    if method == "joint":
        kw.setdefault("gridder_factory", GridSmoother)
    return METHODS[method](**kw)


def fit_quiet(method: str, log, ref=B_REF, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        return make(method, **kw).fit(log, ref)


def r_true(sv) -> np.ndarray:
    """True body-frame field R_true^T B_true."""
    return np.einsum("nji,nj->ni", sv.R_true, sv.B_true)


# --------------------------------------------------------------------------- geometry


@settings(max_examples=40, deadline=None)
@given(
    a=st.floats(0.5, 1e5),
    ratio=st.floats(0.2, 1.0),
    theta=st.floats(-1.5, 1.5),
    cx=st.floats(-1e5, 1e5),
    cy=st.floats(-1e5, 1e5),
)
def test_ellipse_fit_exact_at_any_scale_and_offset(a, ratio, theta, cx, cy):
    b = a * ratio
    from asvsim.calibration.geometry import Ellipse

    true = Ellipse(np.array([cx, cy]), a, b, theta)
    pts = true.points(np.linspace(0, 2 * np.pi, 40, endpoint=False))
    e = fit_ellipse(pts)
    scale = max(a, abs(cx), abs(cy))
    assert np.allclose(e.centre, [cx, cy], atol=1e-7 * scale)
    assert e.a == pytest.approx(a, rel=1e-7, abs=1e-9 * scale)
    assert e.b == pytest.approx(b, rel=1e-7, abs=1e-9 * scale)
    # the map to the unit circle sends every point to radius 1 (orientation ambiguity of
    # a circle does not matter here)
    q = (pts - e.centre) @ e.to_circle().T
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    if ratio < 0.95:
        d = np.angle(np.exp(2j * (e.theta - theta))) / 2
        assert abs(d) < 1e-6


@settings(max_examples=30, deadline=None)
@given(
    radii=st.tuples(st.floats(0.5, 2.0), st.floats(0.5, 2.0), st.floats(0.5, 2.0)),
    scale=st.floats(1e-3, 1e5),
    offset=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
    rotvec=st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2)),
)
def test_ellipsoid_fit_exact_at_any_scale_and_offset(radii, scale, offset, rotvec):
    rng = np.random.default_rng(0)
    u = rng.normal(size=(200, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    Q = Rotation.from_rotvec(rotvec).as_matrix()
    L = scale * Q @ np.diag(radii)
    c = scale * np.array(offset) * 10
    pts = u @ L.T + c
    e = fit_ellipsoid(pts)
    assert np.allclose(e.centre, c, atol=1e-7 * scale * 30)
    # points map back onto the unit sphere
    q = (pts - e.centre) @ e.sphere_map().T
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    assert np.allclose(np.sort(e.radii), np.sort(scale * np.array(radii)), rtol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    rotvec=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
    t=st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)),
    seed=st.integers(0, 1000),
)
def test_kabsch_recovers_known_rotation(rotvec, t, seed):
    P = np.random.default_rng(seed).normal(0, 100.0, (30, 3))
    R0 = Rotation.from_rotvec(rotvec).as_matrix()
    R, tt = kabsch(P, P @ R0.T + np.array(t))
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-10)
    assert np.allclose(R, R0, atol=1e-8)
    assert np.allclose(tt, t, atol=1e-6 * (1 + np.abs(t).max()))


def test_kabsch_never_returns_a_reflection():
    P = np.random.default_rng(1).normal(size=(50, 3))
    mirrored = P * np.array([1.0, 1.0, -1.0])  # best orthogonal fit is a reflection
    R, _ = kabsch(P, mirrored)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_heading_coverage_counts_the_bins_seen():
    yaw = np.deg2rad(np.linspace(0.0, 89.9, 1000))
    assert heading_coverage_deg(yaw) == 90.0
    assert heading_coverage_deg(np.deg2rad(np.linspace(0, 359.9, 3600))) == 360.0
    # two lone samples at another heading do not count as coverage
    assert heading_coverage_deg(np.r_[yaw, np.deg2rad([200.0])]) == 90.0


# --------------------------------------------------------------------------- recovery


@pytest.fixture(scope="module")
def rich_clean():
    """Exact data (no noise, exact attitude), rich 3-D motion, full heading circle."""
    rng = np.random.default_rng(11)
    d = typical_distortion(rng, n_currents=2)
    sv = make_survey(
        rng, n=4000, tilt_deg=20.0, distortion=d, noise_nT=0.0, heading_noise_deg=0.0,
        tilt_noise_deg=0.0,
    )  # fmt: skip
    return sv


def test_affine_recovers_distortion_and_currents_exactly(rich_clean):
    sv, d = rich_clean, rich_clean.distortion
    cal = fit_quiet("affine", sv.log)
    A_inv = np.linalg.inv(d.A)
    assert np.allclose(cal.W_, A_inv, atol=1e-8)
    assert np.allclose(cal.k_, -A_inv @ d.hard_iron, atol=1e-4)
    assert np.allclose(cal.current_coeffs_, d.current_coeffs, atol=1e-6)
    ev = evaluate(cal.transform(sv.log), sv.truth, d.truth_params())
    assert ev["vector_rmse_nT"] < 1e-4
    assert ev["matrix_error"] < 1e-8
    assert max(abs(v) for v in ev["hard_iron_error_nT"].values()) < 1e-4


def test_joint_on_a_quiet_site_equals_affine_on_exact_data(rich_clean):
    sv = rich_clean
    a = fit_quiet("affine", sv.log)
    j = fit_quiet("joint", sv.log)
    assert np.allclose(j.W_, a.W_, atol=1e-7)
    assert np.allclose(j.k_, a.k_, atol=1e-3)
    assert j.diagnostics_["joint_converged"]


def test_ellipsoid_recovers_shape_and_hard_iron_exactly():
    rng = np.random.default_rng(12)
    d = typical_distortion(rng)
    d.rotvec = np.zeros(3)  # attitude-free: only the symmetric part is observable
    sv = make_survey(
        rng, n=3000, tilt_deg=25.0, distortion=d, noise_nT=0.0, heading_noise_deg=0.0,
        tilt_noise_deg=0.0,
    )  # fmt: skip
    cal = fit_quiet("ellipsoid", sv.log)
    assert np.allclose(cal.W_, np.linalg.inv(d.A), atol=1e-7)
    ev = evaluate(cal.transform(sv.log), sv.truth, d.truth_params())
    assert ev["F_rmse_nT"] < 1e-4 and ev["vector_rmse_nT"] < 1e-3


def test_ellipsoid_warns_when_low_tilt_trades_scale_against_offset():
    # 2 deg of wave tilt with 5 nT noise: F comes out near the noise, the hard iron along the
    # readings' plane normal (and with it the vector) is off by hundreds of nT. (With the
    # earlier plain algebraic fit this was a noise bias of thousands of nT; the Taubin fit
    # removes the bias, what is left is the fit's random scatter, which the diagnostic
    # now measures as well.)
    rng = np.random.default_rng(14)
    d = typical_distortion(rng)
    d.rotvec = np.zeros(3)  # no misalignment: what is left of the vector error is the trade-off
    sv = make_survey(rng, n=6000, tilt_deg=2.0, distortion=d)
    with pytest.warns(CalibrationWarning, match="ellipsoid fit poorly observed.*nearly planar"):
        cal = make("ellipsoid").fit(sv.log, B_REF)
    diag = cal.diagnostics_
    ev = evaluate(cal.transform(sv.log), sv.truth, d.truth_params())
    assert ev["F_rmse_nT"] < 3.0 * NOISE_NT
    assert ev["hard_iron_error_norm_nT"] > 300.0 and ev["vector_rmse_nT"] > 100.0
    # the estimate is of the right order: a sizeable part of the actual error, far above noise
    err = np.hypot(diag["ellipsoid_noise_bias_vector_nT"], diag["ellipsoid_noise_scatter_vector_nT"])
    assert 10.0 * diag["ellipsoid_radial_noise_nT"] < err < 2.0 * ev["vector_rmse_nT"]
    assert 0.2 * ev["hard_iron_error_norm_nT"] < diag["ellipsoid_hard_iron_scatter_nT"]
    assert diag["ellipsoid_curvature_snr"] < 1.0
    assert abs(diag["ellipsoid_noise_bias_direction"]["mag_z"]) > 0.8  # near the plane normal
    assert diag["ellipsoid_radial_noise_nT"] == pytest.approx(NOISE_NT, rel=0.5)
    assert diag["ellipsoid_determined"] is False
    assert "nearly planar" in diag["ellipsoid_undetermined_reason"]
    assert any("poorly observed" in w for w in diag["warnings"])


def test_ellipsoid_noise_bias_on_a_subset_measures_the_same(monkeypatch):
    import asvsim.calibration.ellipsoid as ellipsoid_module

    keys = ("ellipsoid_noise_scatter_vector_nT", "ellipsoid_hard_iron_scatter_nT")
    rng = np.random.default_rng(14)
    sv = make_survey(rng, n=6000, tilt_deg=2.0, distortion=typical_distortion(rng))
    full = fit_quiet("ellipsoid", sv.log).diagnostics_
    monkeypatch.setattr(ellipsoid_module, "MAX_NOISE_BIAS_SAMPLES", 2000)
    with pytest.warns(CalibrationWarning, match="poorly observed"):
        part = make("ellipsoid").fit(sv.log, B_REF).diagnostics_
    # the subset's scatter is scaled by sqrt(n_subset / n) to the full number of samples;
    # measured it still comes out larger (2.6x at a third of the samples, at 2-10 deg of
    # tilt): on a subset the estimate is conservative
    for k in keys:
        assert full[k] <= part[k] < 3.0 * full[k]


def test_ellipsoid_does_not_warn_on_rich_3d_motion():
    rng = np.random.default_rng(15)
    d = typical_distortion(rng)
    sv = make_survey(rng, n=6000, tilt_deg=25.0, distortion=d)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)
        cal = make("ellipsoid").fit(sv.log, B_REF)
    diag = cal.diagnostics_
    assert diag["ellipsoid_noise_bias_vector_nT"] < diag["ellipsoid_radial_noise_nT"]
    assert diag["ellipsoid_noise_scatter_vector_nT"] < diag["ellipsoid_radial_noise_nT"]
    assert diag["ellipsoid_determined"] is True and diag["ellipsoid_fit_method"] == "taubin"
    assert diag["ellipsoid_curvature_snr"] > 30.0
    assert evaluate(cal.transform(sv.log), sv.truth, d.truth_params())["hard_iron_error_norm_nT"] < 20.0


def test_ellipsoid_with_misalignment_recovers_shape_not_rotation():
    rng = np.random.default_rng(13)
    d = typical_distortion(rng)
    sv = make_survey(
        rng, n=3000, tilt_deg=25.0, distortion=d, noise_nT=0.0, heading_noise_deg=0.0,
        tilt_noise_deg=0.0,
    )  # fmt: skip
    cal = fit_quiet("ellipsoid", sv.log)
    ev = evaluate(cal.transform(sv.log), sv.truth, d.truth_params())
    assert ev["F_rmse_nT"] < 1e-4
    assert ev["matrix_shape_error"] < 1e-7
    true_angle = np.rad2deg(np.linalg.norm(d.rotvec))
    assert ev["matrix_rotation_error_deg"] == pytest.approx(true_angle, rel=1e-4)


def test_3d_is_exact_on_level_yaw_only_data():
    rng = np.random.default_rng(14)
    d = typical_distortion(rng)
    sv = make_survey(
        rng, n=3000, tilt_deg=0.0, heel_deg=0.0, trim_deg=0.0, yaw_wave_deg=0.0,
        distortion=d, noise_nT=0.0, heading_noise_deg=0.0, tilt_noise_deg=0.0,
    )  # fmt: skip
    with pytest.warns(CalibrationWarning, match="weakly observed"):
        cal = make("3d").fit(sv.log, B_REF)
    out = cal.transform(sv.log)
    assert np.allclose(out.mag_cal_nT, r_true(sv), atol=1e-5)
    assert np.linalg.det(cal.rotation_) == pytest.approx(1.0)
    p = cal.method_parameters()
    assert p["alpha_deg"] == pytest.approx(np.rad2deg(np.arccos(B_REF[2] / np.linalg.norm(B_REF))), abs=1e-9)
    assert p["R_ref_nT"] == pytest.approx(np.hypot(*B_REF[:2]), rel=1e-12)


def test_2d_is_exact_on_level_data_with_horizontal_distortion():
    rng = np.random.default_rng(15)
    S = np.eye(3)
    S[:2, :2] = [[1.02, 0.01], [0.01, 0.985]]
    d = Distortion(S, np.zeros(3), np.array([1800.0, -2200.0, 0.0]))
    sv = make_survey(
        rng, n=3000, tilt_deg=0.0, heel_deg=0.0, trim_deg=0.0, yaw_wave_deg=0.0,
        distortion=d, noise_nT=0.0, heading_noise_deg=0.0, tilt_noise_deg=0.0,
    )  # fmt: skip
    cal = fit_quiet("2d", sv.log)
    out = cal.transform(sv.log)
    assert np.allclose(out.mag_cal_nT, r_true(sv), atol=1e-5)
    p = cal.method_parameters()
    assert np.allclose(p["c_nT"], [1800.0, -2200.0], atol=1e-5)
    assert p["phi_deg"] == pytest.approx(0.0, abs=1e-6)


def test_2d_shear_flattens_a_tilted_plane():
    """Static heel tilts the plane of the readings; after the shear, z is constant."""
    rng = np.random.default_rng(16)
    sv = make_survey(
        rng, n=3000, tilt_deg=0.0, heel_deg=4.0, trim_deg=2.0, yaw_wave_deg=0.0,
        noise_nT=0.0, heading_noise_deg=0.0, tilt_noise_deg=0.0,
    )  # fmt: skip
    cal = fit_quiet("2d", sv.log)
    z = cal.transform(sv.log).mag_cal_nT[:, 2]
    assert np.ptp(z) < 1e-6 * np.linalg.norm(B_REF)
    assert cal.method_parameters()["phi_deg"] > 2.0
    horiz = np.hypot(*cal.transform(sv.log).mag_cal_nT[:, :2].T)
    assert np.allclose(horiz, np.hypot(*B_REF[:2]), rtol=1e-6)


@pytest.mark.parametrize("method", list(METHODS))
def test_calibration_does_not_depend_on_units(method):
    rng = np.random.default_rng(21)
    sv = make_survey(rng, n=3000, tilt_deg=4.0, distortion=typical_distortion(rng))
    cols_uT = dict(sv.log.columns)
    for c in ("mag_x_nT", "mag_y_nT", "mag_z_nT"):
        cols_uT[c] = cols_uT[c] / 1000.0
    a = fit_quiet(method, sv.log, B_REF)
    b = fit_quiet(method, SurveyLog(cols_uT), B_REF / 1000.0)
    assert np.allclose(a.W_, b.W_, rtol=1e-7, atol=1e-9)
    assert np.allclose(a.k_, 1000.0 * b.k_, rtol=1e-6, atol=1e-6)
    for key in ("heading_coverage_deg", "condition_number", "residual_F_rms_nT"):
        va, vb = a.diagnostics_[key], b.diagnostics_[key]
        scale = 1000.0 if key.endswith("_nT") else 1.0
        assert va == pytest.approx(scale * vb, rel=1e-5)


# --------------------------------------------------------------------------- targets


@pytest.mark.parametrize("pattern", ["full", "half"])
def test_affine_reaches_the_noise_floor_with_wave_tilt(pattern):
    rng = np.random.default_rng(31)
    d = typical_distortion(rng)
    sv = make_survey(rng, n=8000, pattern=pattern, tilt_deg=3.0, distortion=d, noise_nT=NOISE_NT)
    cal = fit_quiet("affine", sv.log)
    out = cal.transform(sv.log)
    ev = evaluate(out, sv.truth, d.truth_params())
    assert ev["F_rmse_nT"] <= 1.2 * NOISE_NT
    # vector floor: the true body field plus sensor noise rotated with the noisy attitude
    noisy_body = r_true(sv) + rng.normal(0, NOISE_NT, (len(sv.log), 3))
    floor = np.einsum("nij,nj->ni", sv.log.R_nb, noisy_body) - sv.B_true
    floor_rms = np.sqrt(np.mean(np.sum(floor**2, axis=1)))
    assert ev["vector_rmse_nT"] <= 1.2 * floor_rms
    if pattern == "half":
        assert 170.0 <= cal.diagnostics_["heading_coverage_deg"] <= 220.0


def test_3d_refuses_half_coverage_where_affine_reaches_the_floor():
    # 3d used to give hundreds of nT of F error here (issue 19); it now refuses with the
    # reason, while affine stays at the noise floor
    rng = np.random.default_rng(32)
    d = typical_distortion(rng)
    sv = make_survey(rng, n=8000, pattern="half", tilt_deg=2.0 / 0.54, distortion=d)
    assert sv.log.columns["roll_deg"].std() >= 2.0 * 0.9
    e_aff = evaluate(fit_quiet("affine", sv.log).transform(sv.log), sv.truth)["F_rmse_nT"]
    assert e_aff < 1.2 * NOISE_NT
    msg = r"heading coverage \d+ deg; method '3d' needs at least 300 deg"
    with pytest.raises(CalibrationError, match=msg):
        make("3d").fit(sv.log, B_REF)


def _arc_yaw(n: int, arc_deg: float, dt: float = 0.1, rate_dps: float = 3.0) -> np.ndarray:
    """The heading swept back and forth over [0, arc_deg] at a constant turn rate."""
    t = np.arange(n) * dt
    ph = (t % (2 * arc_deg / rate_dps)) / (2 * arc_deg / rate_dps)
    return np.where(ph < 0.5, 2 * ph * arc_deg, (2 - 2 * ph) * arc_deg)


@pytest.mark.parametrize(("arc", "ok"), [(300.0, True), (270.0, False), (180.0, False)])
def test_3d_heading_coverage_threshold_both_sides(arc, ok):
    # the measured threshold (docs/calibration.md): at 2 deg of tilt, 300 deg of coverage
    # keeps 3d within 3x the 5 nT noise, 290 deg does not (18-22 nT)
    rng = np.random.default_rng(100)
    d = typical_distortion(rng)
    sv = make_survey(rng, n=6000, tilt_deg=2.0, distortion=d, yaw_deg=_arc_yaw(6000, arc))
    cov = heading_coverage_deg(sv.log.euler_rad[:, 2])
    if ok:
        assert 300.0 <= cov < 340.0
        with pytest.warns(CalibrationWarning, match="heading coverage"):
            cal = make("3d").fit(sv.log, B_REF)
        assert evaluate(cal.transform(sv.log), sv.truth)["F_rmse_nT"] < 3.0 * NOISE_NT
    else:
        assert cov < 300.0
        with pytest.raises(CalibrationError, match=f"heading coverage {cov:.0f} deg; method '3d'"):
            make("3d").fit(sv.log, B_REF)


def test_affine_current_terms_remove_thruster_interference():
    rng = np.random.default_rng(33)
    d = typical_distortion(rng)
    d.current_coeffs = np.array([[10.0, -6.0], [-4.0, 9.0], [7.0, 5.0]])  # nT/A
    sv = make_survey(rng, n=8000, tilt_deg=3.0, distortion=d, currents=True)
    cur = np.column_stack([sv.log.columns["current_port_A"], sv.log.columns["current_stbd_A"]])
    interference = cur @ d.current_coeffs.T
    varying = interference - interference.mean(axis=0)  # the mean acts as hard iron
    assert np.sqrt(np.mean(np.sum(varying**2, axis=1))) > 90.0  # ~100 nT injected
    with_c = fit_quiet("affine", sv.log)
    without = fit_quiet("affine", sv.log, use_currents=False)
    ev_c = evaluate(with_c.transform(sv.log), sv.truth, d.truth_params())
    ev_0 = evaluate(without.transform(sv.log), sv.truth)
    assert ev_c["F_rmse_nT"] <= 10.0
    assert ev_0["F_rmse_nT"] > 2.0 * ev_c["F_rmse_nT"]
    assert ev_c["current_coeffs_rmse_nT_per_A"] < 0.5
    assert with_c.current_columns_ == ["current_port_A", "current_stbd_A"]


def _anomaly_case(amplitude_nT: float, seed: int = 41):
    rng = np.random.default_rng(seed)
    d = typical_distortion(rng)
    L = SPEED_MPS * 80.0
    direction = B_REF + np.array([5000.0, 8000.0, 0.0])  # not exactly along the core field
    an = gaussian_anomaly(0.25 * L, 0.5 * L, amplitude_nT, 15.0, direction)
    return crossing_survey(rng, n_lines=8, distortion=d, anomaly=an, tilt_deg=3.0), d


def test_joint_beats_affine_under_a_strong_anomaly():
    sv, d = _anomaly_case(200.0)
    aff = evaluate(fit_quiet("affine", sv.log).transform(sv.log), sv.truth, d.truth_params())
    joint = fit_quiet("joint", sv.log)
    jt = evaluate(joint.transform(sv.log), sv.truth, d.truth_params())
    assert jt["F_rmse_nT"] <= 0.5 * aff["F_rmse_nT"]
    assert jt["hard_iron_error_norm_nT"] <= 0.5 * aff["hard_iron_error_norm_nT"]
    assert joint.diagnostics_["joint_converged"]
    assert joint.diagnostics_["joint_anomaly_rms_nT"] > 10.0


def test_joint_no_worse_than_affine_on_a_quiet_site():
    sv, d = _anomaly_case(0.0)
    aff = evaluate(fit_quiet("affine", sv.log).transform(sv.log), sv.truth, d.truth_params())
    jt = evaluate(fit_quiet("joint", sv.log).transform(sv.log), sv.truth, d.truth_params())
    assert jt["F_rmse_nT"] <= 1.02 * aff["F_rmse_nT"]
    assert jt["vector_rmse_nT"] <= 1.02 * aff["vector_rmse_nT"]


def _box_over_dipole(leg_s: float, depth_m: float, west_m: float, seed: int = 1):
    """A box survey (four legs of ``leg_s``, all turns to starboard, flown round and round)
    with a 200 nT dipole ``depth_m`` below and ``west_m`` west of the northbound leg: the
    anomaly is sampled almost only heading north."""
    rng = np.random.default_rng(seed)
    d = typical_distortion(rng)
    L = SPEED_MPS * leg_s
    an = dipole_anomaly((0.5 * L, -west_m, depth_m), 200.0, profile_north_m=(-0.2 * L, 1.2 * L))
    n = int(round(4 * (leg_s + 15.0) * 10 * 5))  # five laps at 10 Hz (15 s per 90 deg turn)
    return make_survey(rng, n=n, distortion=d, anomaly=an, tilt_deg=3.0, leg_s=leg_s), d


def test_joint_beats_affine_when_a_dipole_is_sampled_on_one_heading():
    # a physical (curl-free) anomaly beside the northbound leg: its perpendicular part is as
    # large as its total-field part
    sv, _ = _box_over_dipole(150.0, 20.0, 8.0)
    aff = evaluate(fit_quiet("affine", sv.log).transform(sv.log), sv.truth)
    joint = fit_quiet("joint", sv.log)
    jt = evaluate(joint.transform(sv.log), sv.truth)
    assert jt["F_rmse_nT"] <= 0.6 * aff["F_rmse_nT"]
    assert not joint.diagnostics_["joint_fell_back_to_affine"]
    assert 0.0 < joint.diagnostics_["joint_anomalous_fraction"] < joint.max_anomalous_fraction
    assert joint.diagnostics_["joint_min_weight"] < 0.1 < np.median(joint.weights_)
    assert joint.to_dict()["method_parameters"]["reference_adjustment"] == "none"


def test_subtracting_the_map_from_the_reference_absorbs_the_calibration_error():
    # the reference-adjusting alternation ends far worse than affine on the flank of a dipole
    # (the map reproduces the heading-tied calibration error along the track); the default,
    # which only down-weights the anomalous samples, does not
    sv, _ = _box_over_dipole(150.0, 20.0, 20.0)
    aff = evaluate(fit_quiet("affine", sv.log).transform(sv.log), sv.truth)["F_rmse_nT"]
    default = evaluate(fit_quiet("joint", sv.log).transform(sv.log), sv.truth)["F_rmse_nT"]
    adjusted = fit_quiet("joint", sv.log, adjust_reference=True, max_anomalous_fraction=1.0)
    adj = evaluate(adjusted.transform(sv.log), sv.truth)["F_rmse_nT"]
    assert default <= 0.6 * aff < 0.6 * adj
    assert adjusted.to_dict()["method_parameters"]["reference_adjustment"].startswith("along B_ref")


def test_joint_falls_back_to_affine_when_the_anomaly_is_everywhere():
    # a small box on the flank of a broad anomaly: most samples sit on the mapped anomaly
    sv, _ = _box_over_dipole(60.0, 20.0, 20.0)
    aff = fit_quiet("affine", sv.log)
    with pytest.warns(CalibrationWarning, match="returning the affine solution"):
        joint = make("joint").fit(sv.log, B_REF)
    assert joint.diagnostics_["joint_fell_back_to_affine"]
    assert joint.diagnostics_["joint_anomalous_fraction"] > joint.max_anomalous_fraction
    assert np.allclose(joint.W_, aff.W_) and np.allclose(joint.k_, aff.k_)
    assert np.all(joint.anomaly_nT_ == 0.0)
    # the alternation itself would have been worse than affine here
    kept = fit_quiet("joint", sv.log, max_anomalous_fraction=1.0)
    assert (
        evaluate(kept.transform(sv.log), sv.truth)["F_rmse_nT"]
        > evaluate(aff.transform(sv.log), sv.truth)["F_rmse_nT"]
    )


def test_weighted_affine_equals_repeated_samples():
    # integer weights are the same problem as the samples repeated that many times (rich
    # motion: no weak direction, so the ridge, which counts samples, does not act)
    rng = np.random.default_rng(3)
    sv = make_survey(rng, n=600, distortion=typical_distortion(rng), tilt_deg=20.0)
    m, r = sv.log.mag_body_nT, np.einsum("nji,j->ni", sv.log.R_nb, B_REF)
    w = rng.integers(1, 4, len(m)).astype(float)
    got = solve_affine(m, r, weights=w)
    assert got.n_penalised == 0
    rep = solve_affine(np.repeat(m, w.astype(int), axis=0), np.repeat(r, w.astype(int), axis=0))
    assert np.allclose(got.W, rep.W, atol=1e-10) and np.allclose(got.k, rep.k, atol=1e-6)
    assert np.allclose(solve_affine(m, r, weights=np.full(len(m), 7.0)).W, solve_affine(m, r).W, atol=1e-12)
    with pytest.raises(CalibrationError, match="weights"):
        solve_affine(m, r, weights=np.r_[0.0, w[1:]])


def test_robust_scale_ignores_a_minority_of_outliers():
    rng = np.random.default_rng(4)
    x = rng.normal(0.0, 5.0, (20000, 3))
    x[:2000] += 300.0  # a tenth of the samples on a strong anomaly
    assert robust_scale(x) == pytest.approx(5.0 * 1.1, rel=0.1)  # a 10 % contamination widens it a little
    assert robust_scale(rng.normal(2.0, 5.0, 20000)) == pytest.approx(5.0, rel=0.03)


# --------------------------------------------------------------------------- diagnostics


@pytest.mark.parametrize("n", [4000, 40000])
def test_pure_yaw_reports_weak_direction_and_ridge_holds_identity(n):
    rng = np.random.default_rng(51)
    d = typical_distortion(rng)
    sv = make_survey(
        rng, n=n, tilt_deg=0.0, heel_deg=1.5, trim_deg=0.0, yaw_wave_deg=0.0,
        distortion=d, tilt_noise_deg=0.0,
    )  # fmt: skip
    with pytest.warns(CalibrationWarning, match="weakly observed"):
        cal = make("affine").fit(sv.log, B_REF)
    diag = cal.diagnostics_
    assert len(diag["weak_directions"]) == 1
    assert diag["ridge_directions_penalised"] == 1
    assert diag["ridge_nT2"] > 0 and diag["ridge_over_signal"] < 1e-4  # far below 1e-3
    # the weak direction is (close to) the plane normal of the readings, ~ body z
    v = np.array(list(diag["weak_directions"][0]["direction"].values()))
    assert abs(v[2]) > 0.95
    # along it W stays at the identity (the truth, A^-1, differs from I by a few per cent)
    assert np.linalg.norm(cal.W_ @ v - v) < 0.01
    assert np.linalg.norm(np.linalg.inv(d.A) @ v - v) > 0.02
    assert any("weakly observed" in w for w in diag["warnings"])
    assert diag["condition_number"] > 1e5
    ev = evaluate(cal.transform(sv.log), sv.truth, d.truth_params())
    assert ev["unobserved_directions"] == 1
    assert ev["F_rmse_nT"] < 3 * NOISE_NT  # still usable in F


def test_wave_tilt_removes_the_weak_direction():
    rng = np.random.default_rng(52)
    sv = make_survey(rng, n=4000, tilt_deg=3.0, distortion=typical_distortion(rng))
    cal = make("affine").fit(sv.log, B_REF)  # full circle, tilt: no warning at all
    diag = cal.diagnostics_
    assert diag["weak_directions"] == [] and diag["warnings"] == []
    assert diag["ridge_directions_penalised"] == 0
    assert diag["heading_coverage_deg"] == 360.0
    assert diag["roll_std_deg"] == pytest.approx(np.std(sv.log.columns["roll_deg"]))
    for key in ("residual_vector_rms_nT", "residual_F_rms_nT", "condition_number", "tilt_std_deg"):
        assert np.isfinite(diag[key])


def test_half_coverage_warns_for_ellipse_methods():
    # (3d refuses a half circle outright now: test_3d_refuses_half_coverage...)
    rng = np.random.default_rng(53)
    sv = make_survey(rng, n=4000, pattern="half", tilt_deg=3.0)
    with pytest.warns(CalibrationWarning, match="heading coverage"):
        make("2d").fit(sv.log, B_REF)


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize("method", list(METHODS))
def test_too_few_samples(method):
    sv = make_survey(np.random.default_rng(61), n=40, tilt_deg=3.0, leg_s=0.1)
    with pytest.raises(CalibrationError, match="needs at least"):
        make(method).fit(sv.log, B_REF)


@pytest.mark.parametrize("method", list(METHODS))
def test_single_heading(method):
    sv = make_survey(np.random.default_rng(62), n=2000, pattern="single", tilt_deg=3.0)
    with pytest.raises(CalibrationError, match="heading coverage"):
        make(method).fit(sv.log, B_REF)


def test_nan_and_missing_columns_raise_log_format_error():
    sv = make_survey(np.random.default_rng(63), n=500, currents=True)
    cols = dict(sv.log.columns)
    cols["mag_y_nT"] = cols["mag_y_nT"].copy()
    cols["mag_y_nT"][17] = np.nan
    with pytest.raises(LogFormatError, match="mag_y_nT, row 19"):
        SurveyLog(cols)
    cols = {k: v for k, v in sv.log.columns.items() if k != "yaw_deg"}
    with pytest.raises(LogFormatError, match="yaw_deg"):
        SurveyLog(cols)
    cols = dict(sv.log.columns)
    cols["current_stbd_A"] = cols["current_stbd_A"].copy()
    cols["current_stbd_A"][3] = np.nan
    with pytest.raises(LogFormatError, match="current_stbd_A, row 5"):
        make("affine").fit(SurveyLog(cols), B_REF)


def test_bad_reference_and_unusable_motion():
    sv = make_survey(np.random.default_rng(64), n=2000, tilt_deg=0.0, heel_deg=0.0, trim_deg=0.0)
    for bad in ([0, 0, 0], [1.0, np.nan, 2.0], [1.0, 2.0]):
        with pytest.raises(CalibrationError, match="reference_ned"):
            make("affine").fit(sv.log, bad)
    with pytest.raises(CalibrationError, match="tilt excitation"):
        make("ellipsoid").fit(sv.log, B_REF)
    with pytest.raises(LogFormatError, match="use_currents=True"):
        make("affine", use_currents=True).fit(sv.log, B_REF)
    with pytest.raises(NotFittedError, match="not fitted"):
        make("affine").transform(sv.log)


# --------------------------------------------------------------------------- outputs


def test_to_columns_names_order_and_values():
    rng = np.random.default_rng(71)
    sv = make_survey(rng, n=2000, tilt_deg=3.0, distortion=typical_distortion(rng))
    cols = dict(sv.log.columns)
    cols["sonar_depth_m"] = np.arange(len(sv.log), dtype=float)  # an extra column
    log = SurveyLog(cols)
    out = fit_quiet("affine", log).transform(log)
    table = out.to_columns(log)
    assert list(table) == list(cols) + list(CALIBRATED_COLUMNS)
    assert np.array_equal(table["sonar_depth_m"], cols["sonar_depth_m"])
    assert np.allclose(table["F_ref_nT"], np.linalg.norm(B_REF))
    ned = np.column_stack([table[c] for c in ("mag_n_nT", "mag_e_nT", "mag_d_nT")])
    assert np.allclose(np.linalg.norm(ned, axis=1), table["F_nT"])
    assert np.allclose(np.rad2deg(np.arctan2(ned[:, 1], ned[:, 0])), table["D_deg"])
    e, n = UTMProjection.for_points(cols["lat_deg"], cols["lon_deg"]).forward(
        cols["lat_deg"], cols["lon_deg"]
    )
    assert np.allclose(table["easting_m"], e) and np.allclose(table["northing_m"], n)
    # calibrating a calibrated log replaces the calibrated columns instead of doubling them
    again = out.to_columns(SurveyLog(table))
    assert list(again) == list(table)


@pytest.mark.parametrize("method", list(METHODS))
def test_to_dict_is_json_and_reports_diagnostics(method):
    rng = np.random.default_rng(72)
    sv = make_survey(rng, n=3000, tilt_deg=4.0, distortion=typical_distortion(rng, 2))
    cal = fit_quiet(method, sv.log)
    d = json.loads(json.dumps(to_jsonable(cal.to_dict())))
    assert d["method"] == method
    for key in (
        "heading_coverage_deg", "roll_std_deg", "pitch_std_deg", "condition_number",
        "weak_directions", "residual_vector_rms_nT", "residual_F_rms_nT", "warnings",
    ):  # fmt: skip
        assert key in d["diagnostics"], key
    assert np.allclose(d["W"], cal.W_)
    assert cal.get_params() == {k: getattr(cal, k) for k in cal.get_params()}


def test_evaluate_perfect_calibration_and_column_input():
    rng = np.random.default_rng(73)
    d = typical_distortion(rng)
    sv = make_survey(rng, n=1500, tilt_deg=3.0, distortion=d, noise_nT=0.0, heading_noise_deg=0.0,
                     tilt_noise_deg=0.0)  # fmt: skip
    cal = fit_quiet("affine", sv.log)
    out = cal.transform(sv.log)
    ev = evaluate(out, sv.truth, d.truth_params())
    assert ev["F_rmse_nT"] < 1e-6 and ev["D_rmse_deg"] < 1e-8 and ev["I_rmse_deg"] < 1e-8
    ev_cols = evaluate(out.to_columns(sv.log), sv.truth, d.truth_params(), params=cal.to_dict())
    for k in ("F_rmse_nT", "vector_rmse_nT", "matrix_error", "hard_iron_error_norm_nT"):
        assert ev_cols[k] == pytest.approx(ev[k], rel=1e-9, abs=1e-9)
    # a known error: every calibrated north component off by 10 nT
    cols = out.to_columns(sv.log)
    cols["mag_n_nT"] = cols["mag_n_nT"] + 10.0
    assert evaluate(cols, sv.truth)["north_rmse_nT"] == pytest.approx(10.0, rel=1e-6)
    short = {k: v[:-1] for k, v in sv.truth.items()}
    with pytest.raises(LogFormatError, match="rows"):
        evaluate(out, short)


def test_joint_uses_the_injected_gridder_and_reports_iterations():
    calls = []

    class Spy(GridSmoother):
        def fit(self, xy, values):
            calls.append(len(xy))
            assert xy.shape[1] == 2 and np.abs(xy.mean(axis=0)).max() < 200.0
            return super().fit(xy, values)

    sv, _ = _anomaly_case(200.0, seed=42)
    cal = JointCalibrator(gridder_factory=Spy, max_map_samples=1000).fit(sv.log, B_REF)
    assert len(calls) == cal.n_iter_ == cal.diagnostics_["joint_iterations"] >= 2
    assert max(calls) <= 1000
    hist = cal.diagnostics_["joint_map_change_nT"]
    assert hist[-1] < cal.tol * np.linalg.norm(B_REF) < hist[0]
    assert isinstance(cal, AffineCalibrator)


@pytest.mark.slow
def test_joint_with_the_default_gp_gridder():
    pytest.importorskip("asvsim.mapping")
    sv, d = _anomaly_case(200.0)
    aff = evaluate(fit_quiet("affine", sv.log).transform(sv.log), sv.truth)
    joint = JointCalibrator().fit(sv.log, B_REF)  # asvsim.mapping.GRIDDERS["gp"]
    jt = evaluate(joint.transform(sv.log), sv.truth)
    assert jt["F_rmse_nT"] <= 0.5 * aff["F_rmse_nT"]


def test_3d_does_not_warn_on_full_heading_coverage():
    """Above its warning threshold (340 deg) 3d says nothing of the heading coverage (the
    300-340 deg band warns: test_3d_heading_coverage_threshold_both_sides)."""
    import warnings

    rng = np.random.default_rng(101)
    sv = make_survey(rng, n=3000, tilt_deg=2.0, distortion=typical_distortion(rng))
    assert heading_coverage_deg(sv.log.euler_rad[:, 2]) >= 340.0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        make("3d").fit(sv.log, B_REF)
    assert not [w for w in caught if "heading coverage" in str(w.message)]
