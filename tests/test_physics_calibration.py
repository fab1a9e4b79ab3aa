"""The hard iron that ``asvsim calibrate`` writes to calibration.json, against the injected truth.

The log comes from the test suite's own forward model (tests/synthetic_survey.py, scipy
rotations, not asvsim's): m = A R^T B + b + noise, with a hard iron b of a few uT in the
sensor's own axes. calibration.json reports ``hard_iron_nT`` = -W^-1 k for the fitted
correction W m + k, i.e. the raw reading at which the corrected field vanishes, which is b
itself (same frame, same sign). Each component is compared with its sign; a calibration that
flipped or rotated it, or reported it in another frame, is off by ~2 b.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic_survey import B_REF, Distortion, make_survey
from test_calibration_cli import write_csv

from asvsim.calibration import METHODS, fit_ellipse, fit_ellipsoid
from asvsim.calibration.diagnostics import observability
from asvsim.calibration.geometry import MIN_ELLIPSOID_POINTS, fit_plane
from asvsim.calibration.threed import Seed3DCalibrator
from asvsim.cli import main
from asvsim.errors import CalibrationError

REF_ARG = ",".join(f"{v:g}" for v in B_REF)
#: the injected hard iron (nT): every component a different size and sign, several uT
#: (docs/sensors.md: hard iron of a small ASV is a few uT)
HARD_IRON_NT = np.array([2300.0, -1700.0, 850.0])
#: allowed error per component (nT): 5 nT sensor noise over 3000 samples leaves a few nT of
#: statistical error; 25 nT is 1 % of |b| and far below the 2|b_i| error of a sign flip
HARD_IRON_TOL_NT = 25.0
#: the vertical component for the scalar methods (3d, ellipsoid), which see it only through
#: the few degrees of wave tilt: the ellipsoid's own observability report on this log puts the
#: hard-iron uncertainty at ~250 nT, mostly along body z; 300 nT is still well below the
#: 2 x 850 nT of a sign flip
SCALAR_Z_TOL_NT = 300.0
#: per-method tolerance vectors (x, y, z)
TOLERANCES_NT = {
    "affine": np.full(3, HARD_IRON_TOL_NT),
    "3d": np.array([HARD_IRON_TOL_NT, HARD_IRON_TOL_NT, SCALAR_Z_TOL_NT]),
    "ellipsoid": np.array([HARD_IRON_TOL_NT, HARD_IRON_TOL_NT, SCALAR_Z_TOL_NT]),
}


@pytest.fixture(scope="module")
def log_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("hard_iron")
    rng = np.random.default_rng(18)
    soft = np.eye(3) + np.diag([0.01, -0.008, 0.004])
    dist = Distortion(soft_iron=soft, rotvec=np.array([0.01, -0.02, 0.03]), hard_iron=HARD_IRON_NT.copy())
    sv = make_survey(rng, n=3000, tilt_deg=4.0, distortion=dist)
    write_csv(d / "log.csv", dict(sv.log.columns))
    write_csv(d / "truth.csv", sv.truth, fmt="{:.9g}")
    (d / "truth.json").write_text(json.dumps({"magnetometer": dist.truth_params()}))
    return d


@pytest.mark.parametrize("method", sorted(TOLERANCES_NT))
@pytest.mark.filterwarnings("ignore::asvsim.errors.CalibrationWarning")
def test_calibration_json_hard_iron_matches_the_injected_truth(log_dir, method, capsys):
    out = log_dir / f"out_{method}"
    rc = main(["calibrate", str(log_dir / "log.csv"), "--method", method, "--out", str(out),
               "--reference-ned", REF_ARG])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    report = json.loads((out / "calibration.json").read_text())
    truth = json.loads((log_dir / "truth.json").read_text())["magnetometer"]["hard_iron_nT"]
    reported = np.asarray(report["hard_iron_nT"], float)
    assert np.sign(reported).tolist() == np.sign(truth).tolist()
    assert np.all(np.abs(reported - truth) <= TOLERANCES_NT[method]), (reported, truth)
    # the reported offset is the zero of the reported correction: W b + k = 0
    W, k = np.asarray(report["W"], float), np.asarray(report["k_nT"], float)
    np.testing.assert_allclose(W @ reported + k, 0.0, atol=1e-6 * np.abs(k).max())


#: the residual budget of the synthetic log (tests/synthetic_survey.py defaults): 5 nT white
#: sensor noise per axis, and 0.05 deg heading + 0.02 deg tilt noise, which turns the ~31 uT
#: horizontal field by ~27 nT
SENSOR_NOISE_NT = 5.0
ATTITUDE_NOISE_LIMIT_NT = 60.0


@pytest.mark.filterwarnings("ignore::asvsim.errors.CalibrationWarning")
def test_calibration_json_residuals_are_the_noise(log_dir, capsys):
    """The affine fit's residuals in calibration.json: F against the reference at the sensor
    noise (F is insensitive to attitude noise), each component within the attitude-noise
    budget, and the vector RMS the root sum of the component RMS values."""
    out = log_dir / "out_residuals"
    rc = main(["calibrate", str(log_dir / "log.csv"), "--method", "affine", "--out", str(out),
               "--reference-ned", REF_ARG])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    diag = json.loads((out / "calibration.json").read_text())["diagnostics"]
    assert 0.8 * SENSOR_NOISE_NT < diag["residual_F_rms_nT"] < 1.3 * SENSOR_NOISE_NT
    comps = [diag[f"residual_{a}_rms_nT"] for a in "xyz"]
    assert all(SENSOR_NOISE_NT < c < ATTITUDE_NOISE_LIMIT_NT for c in comps), comps
    assert diag["residual_vector_rms_nT"] == pytest.approx(np.sqrt(np.sum(np.square(comps))), rel=1e-9)


@pytest.mark.parametrize("theta_deg", [-80.0, -30.0, 0.0, 45.0, 89.0, 120.0, 170.0, -150.0])
def test_ellipse_orientation_is_reported_in_its_documented_range(theta_deg):
    """An ellipse drawn with its major axis at theta (mod 180 deg) is fitted with theta in
    (-90, 90] deg (geometry.Ellipse), and the same centre and semi-axes."""
    t = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    th = np.radians(theta_deg)
    a, b, c = 3.0, 1.2, np.array([0.5, -2.0])
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    pts = c + (rot @ np.vstack([a * np.cos(t), b * np.sin(t)])).T
    e = fit_ellipse(pts)
    expected = (theta_deg + 90.0) % 180.0 - 90.0
    assert -90.0 < np.degrees(e.theta) <= 90.0
    assert np.degrees(e.theta) == pytest.approx(expected, abs=1e-6)
    assert (e.a, e.b) == pytest.approx((a, b), rel=1e-9)
    np.testing.assert_allclose(e.centre, c, atol=1e-9)


def test_scalar_method_refuses_an_arc_from_its_minimum_sample_count():
    """3d needs 300 deg of heading (threed.py): refused on a half circle, with its own reason
    (an arc does not determine the in-plane ellipse), already at exactly min_samples samples
    (>=); one sample fewer is refused for the count."""
    n = Seed3DCalibrator.min_samples
    own_reason = "in-plane ellipse fit is not determined by an arc"
    for count, message in ((n, own_reason), (n - 1, f"needs at least {n}")):
        rng = np.random.default_rng(1)
        sv = make_survey(rng, n=count, yaw_deg=np.linspace(0.0, 180.0, count), tilt_deg=3.0)
        with pytest.raises(CalibrationError, match=message):
            METHODS["3d"]().fit(sv.log, B_REF)


def test_plane_fit_far_from_the_origin_recovers_axes_and_spreads():
    """Points spread 3 : 1 : 0 in a tilted plane centred far from the origin (a hard iron of
    several uT moves the readings there): the centre, the spreads and the normal come back."""
    rng = np.random.default_rng(2)
    u, v = rng.standard_normal(4000), rng.standard_normal(4000)
    rot = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    centre = np.array([20000.0, -15000.0, 40000.0])
    local = np.column_stack([3.0 * u, 1.0 * v, np.zeros_like(u)])
    pts = centre + local @ rot.T
    plane = fit_plane(pts)
    np.testing.assert_allclose(plane.centre, pts.mean(axis=0), rtol=1e-12)
    want = np.sqrt(np.clip(np.linalg.eigvalsh(np.cov(local.T, bias=True))[::-1], 0.0, None))
    np.testing.assert_allclose(plane.spread, want, rtol=1e-6, atol=1e-6)
    assert abs(abs(plane.axes[:, 2] @ rot[:, 2]) - 1.0) < 1e-9
    assert np.linalg.det(plane.axes) == pytest.approx(1.0)


def test_fits_refuse_readings_that_do_not_vary_and_take_their_minimum_point_count():
    same = np.tile([[1000.0, -2000.0, 500.0]], (20, 1))
    with pytest.raises(CalibrationError, match="do not vary"):
        fit_ellipsoid(same)
    with pytest.raises(CalibrationError, match="do not vary"):
        fit_ellipse(same[:, :2])
    # ten points (nine quadric coefficients plus one) of a known ellipsoid give an exact fit
    assert MIN_ELLIPSOID_POINTS == 10
    rng = np.random.default_rng(3)
    d = rng.standard_normal((10, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    radii, c = np.array([3.0, 2.0, 1.5]), np.array([1.0, -2.0, 0.5])
    e = fit_ellipsoid(c + d * radii)
    np.testing.assert_allclose(e.centre, c, atol=1e-6)
    np.testing.assert_allclose(e.radii, radii, rtol=1e-6)  # largest first (geometry.Ellipsoid)


def test_observability_noise_estimate_and_condition_number():
    """sigma^2 = RSS / ((n - p - 1) q) (the regression on centred data loses one more degree
    of freedom to the mean), and the condition number is the ratio of the extreme eigenvalues
    of the scaled normal matrix; checked on a residual made exactly orthogonal to X."""
    rng = np.random.default_rng(4)
    n, p, q = 24, 4, 3
    X = rng.standard_normal((n, p)) * np.array([300.0, 200.0, 100.0, 50.0])
    X -= X.mean(axis=0)
    R = rng.standard_normal((n, q))
    R -= R.mean(axis=0)
    E = R - X @ np.linalg.lstsq(X, R, rcond=None)[0]  # orthogonal to X's columns, zero mean
    Y = X @ rng.standard_normal((p, q)) + E
    obs, _ = observability(X, Y)
    assert obs.sigma == pytest.approx(np.sqrt(np.sum(E**2) / ((n - p - 1) * q)), rel=1e-9)
    evals = np.linalg.eigvalsh((X / obs.scale).T @ (X / obs.scale))
    assert obs.condition_number == pytest.approx(evals[-1] / evals[0], rel=1e-9)
