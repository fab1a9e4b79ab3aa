"""`ellipsoid` against an independent constrained ellipsoid fit written here from the papers.

The reference follows Fang et al. 2011 ("A novel calibration method of magnetic compass
based on ellipsoid fitting", IEEE TIM 60(6)), who take the ellipsoid-specific least squares
of Li and Griffiths 2004: the quadric

    a x^2 + b y^2 + c z^2 + B xy + C xz + D yz + p x + q y + r z + d = 0

(here written with plain cross and linear terms, not the library's doubled ones) minimises
the algebraic residual subject to ``4 J - I^2 = 1``, ``I = a + b + c``,
``J = ab + bc + ca - (B^2 + C^2 + D^2) / 4``; the 10x10 generalised eigenproblem
``S v = lam Cst v`` (``Cst`` zero outside the quadratic block) is solved directly with
scipy's QZ and the admissible eigenvector (``v^T Cst v > 0``) of the smallest finite
eigenvalue kept. Centre ``b = -Q^-1 l / 2`` (``Q`` the symmetric quadratic form, ``l`` the
linear terms); ``W = F_ref sqrtm(Q / (b^T Q b - d))``. The data are shifted by their median
and scaled by their largest deviation (a different conditioning from the library's mean and
RMS, on purpose).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg
from synthetic_survey import B_REF, dipole_anomaly, make_survey, typical_distortion

from asvsim.calibration import CalibrationWarning, EllipsoidCalibrator

F_REF = float(np.linalg.norm(B_REF))


def reference_fang(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hard iron (nT) and calibration matrix W of Fang et al. 2011 / Li and Griffiths 2004."""
    shift = np.median(m, axis=0)
    scale = float(np.max(np.abs(m - shift)))
    x, y, z = ((m - shift) / scale).T
    D = np.column_stack([x * x, y * y, z * z, x * y, x * z, y * z, x, y, z, np.ones_like(x)])
    S = D.T @ D
    Cst = np.zeros((10, 10))
    Cst[:3, :3] = [[-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]]  # 4 J - I^2, k = 4
    Cst[3, 3] = Cst[4, 4] = Cst[5, 5] = -1.0  # -4 (B/2)^2
    lam, vec = scipy.linalg.eig(S, Cst)
    vec = np.real(vec)
    best = None
    for j in range(10):
        if not np.isfinite(lam[j]):
            continue
        v = vec[:, j]
        if v @ Cst @ v > 0 and (best is None or abs(lam[j].real) < abs(lam[best].real)):
            best = j
    v = vec[:, best]
    a, b, c, B, C, Dxy, p, q, r, d = v
    Q = np.array([[a, B / 2, C / 2], [B / 2, b, Dxy / 2], [C / 2, Dxy / 2, c]])
    centre = -0.5 * np.linalg.solve(Q, [p, q, r])
    metric = Q / (centre @ Q @ centre - d)
    W = F_REF * np.real(scipy.linalg.sqrtm(metric)) / scale
    return shift + scale * centre, W


def errors(m, W, hard_iron, sv) -> tuple[float, float]:
    """F RMSE against the true field intensity and the hard-iron error norm (nT)."""
    F = np.linalg.norm((m - hard_iron) @ W.T, axis=1)
    F_true = np.linalg.norm(sv.B_true, axis=1)
    return float(np.sqrt(np.mean((F - F_true) ** 2))), float(
        np.linalg.norm(hard_iron - sv.distortion.hard_iron)
    )


def case(name: str, seed: int = 21):
    rng = np.random.default_rng(seed)
    d = typical_distortion(rng)
    if name == "full_3deg":
        return make_survey(rng, n=6000, tilt_deg=3.0, distortion=d)
    if name == "full_10deg":
        return make_survey(rng, n=6000, tilt_deg=10.0, distortion=d)
    if name == "half_3deg":
        return make_survey(rng, n=6000, pattern="half", tilt_deg=3.0, distortion=d)
    if name == "anomaly_3deg":
        an = dipole_anomaly((150.0, -8.0, 15.0), 200.0, profile_north_m=(-50.0, 400.0))
        return make_survey(rng, n=6000, tilt_deg=3.0, distortion=d, anomaly=an, leg_s=150.0)
    raise ValueError(name)


CASES = ["full_3deg", "full_10deg", "half_3deg", "anomaly_3deg"]


def fit(sv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        return EllipsoidCalibrator().fit(sv.log, B_REF)


def test_reference_is_exact_on_exact_data():
    rng = np.random.default_rng(3)
    d = typical_distortion(rng)
    d.rotvec = np.zeros(3)
    sv = make_survey(
        rng, n=2000, tilt_deg=20.0, distortion=d, noise_nT=0.0, heading_noise_deg=0.0, tilt_noise_deg=0.0
    )
    b, W = reference_fang(sv.log.mag_body_nT)
    assert np.allclose(b, d.hard_iron, atol=1e-5)
    assert np.allclose(W, np.linalg.inv(d.A), atol=1e-8)


@pytest.mark.parametrize("name", CASES)
def test_ellipsoid_at_least_as_accurate_as_the_reference(name):
    sv = case(name)
    m = sv.log.mag_body_nT
    cal = fit(sv)
    f_lib, h_lib = errors(m, cal.W_, cal.ellipsoid_.centre, sv)
    b_ref, W_ref = reference_fang(m)
    f_ref, h_ref = errors(m, W_ref, b_ref, sv)
    assert f_lib <= 1.01 * f_ref + 1e-3, (f_lib, f_ref)
    assert h_lib <= 1.01 * h_ref + 1e-2, (h_lib, h_ref)


@pytest.mark.parametrize("name", CASES)
def test_library_constrained_fit_equals_the_independent_reference(name):
    # the library's Li-Griffiths / Fang fit (its fallback) solves the same problem as the
    # reference, by a different route (eliminated linear part, other conditioning)
    from asvsim.calibration import fit_ellipsoid

    sv = case(name)
    m = sv.log.mag_body_nT
    e = fit_ellipsoid(m, method="constrained")
    assert e.method == "constrained"
    b_ref, W_ref = reference_fang(m)
    assert np.allclose(e.centre, b_ref, atol=1e-3)
    assert np.allclose(F_REF * e.sphere_map(), W_ref, atol=1e-9)


def test_taubin_falls_back_to_the_constrained_fit_when_it_is_no_ellipsoid(monkeypatch):
    import asvsim.calibration.geometry as geometry

    rng = np.random.default_rng(4)
    sv = make_survey(rng, n=3000, tilt_deg=10.0, distortion=typical_distortion(rng))
    monkeypatch.setattr(geometry, "_taubin_quadric", lambda ps, S: None)
    e = geometry.fit_ellipsoid(sv.log.mag_body_nT)
    assert e.method == "constrained"


def test_planar_readings_are_reported_with_the_reason():
    rng = np.random.default_rng(5)
    sv = make_survey(rng, n=6000, tilt_deg=1.5, distortion=typical_distortion(rng))
    with pytest.warns(CalibrationWarning, match="does not determine the ellipsoid.*nearly planar"):
        cal = EllipsoidCalibrator().fit(sv.log, B_REF)
    diag = cal.diagnostics_
    assert diag["ellipsoid_determined"] is False
    assert "tilt" in diag["ellipsoid_undetermined_reason"]
    assert diag["ellipsoid_hard_iron_scatter_nT"] > 100.0


def test_rich_motion_is_determined():
    rng = np.random.default_rng(6)
    sv = make_survey(rng, n=6000, tilt_deg=20.0, distortion=typical_distortion(rng))
    cal = fit(sv)
    assert cal.diagnostics_["ellipsoid_determined"] is True
    assert "ellipsoid_undetermined_reason" not in cal.diagnostics_


@pytest.mark.parametrize("radii", [(1.0, 1.1, 0.9), (1.0, 1.0, 0.5), (2.0, 2.0, 0.5), (3.0, 1.0, 0.4)])
def test_constrained_fit_exact_on_exact_data_beyond_the_k4_range(radii):
    # k = 4 admits axis ratios up to 2; beyond it the fit tries larger k
    from asvsim.calibration import fit_ellipsoid

    rng = np.random.default_rng(0)
    u = rng.normal(size=(300, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    Q = scipy.linalg.expm(np.array([[0.0, 0.3, -0.2], [-0.3, 0.0, 0.5], [0.2, -0.5, 0.0]]))
    c = np.array([1e3, -2e3, 5e2])
    pts = 1e4 * u @ (Q @ np.diag(radii)).T + c
    e = fit_ellipsoid(pts, method="constrained")
    assert np.allclose(e.centre, c, atol=1e-4)
    assert np.allclose(np.sort(e.radii), np.sort(1e4 * np.array(radii)), rtol=1e-7)
