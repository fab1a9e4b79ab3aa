"""The seed's 3D calibration (docs/calibration.md, method 2), faithful to it including its limits.

1. PCA of the raw readings: best-fit plane P (two largest principal axes, right-handed
   basis) and its normal; readings in PCA coordinates ``p = V^T (m - mu)``.
2. Fit the ellipse in the plane (centre c', semi-axes a' >= b', orientation theta') and map
   it onto the unit circle keeping orientation.
3. Scale the in-plane coordinates by ``R_ref = F_ref sin(alpha)``, alpha the MEAN angle
   between the virtual observations ``r_i = R_i^T B_ref`` and the normal of their own
   best-fit plane (oriented toward the mean of ``r_i``, so alpha < 90 deg); the
   out-of-plane coordinate is left unscaled.
4. Kabsch: the proper rotation R and translation t that best map the scaled points onto
   ``r_i`` sample by sample; ``m_3D = R m_hat + t``.

The composite is one affine map of the raw reading. Its limits, kept on purpose: one radius
for all samples (tilt changes the true radius), the plane-normal scale is never estimated,
and the ellipse fit degrades on partial heading coverage, so the method refuses less than
300 deg of the heading circle (``min_heading_coverage_deg``, measured; see the class).
"""

from __future__ import annotations

import numpy as np

from asvsim.calibration.base import Calibrator, FitData
from asvsim.calibration.geometry import fit_ellipse, fit_plane, kabsch
from asvsim.errors import CalibrationError


class Seed3DCalibrator(Calibrator):
    """The seed's 3D method: PCA plane, ellipse to circle, R_ref rescale, Kabsch.

    Notes
    -----
    Minimum: 50 samples and 300 deg of heading coverage; a warning below 340 deg. The
    in-plane ellipse fit needs most of the heading circle: measured on
    tests/synthetic_survey.py surveys (typical distortion, 5 nT noise, 2 deg of wave tilt,
    the heading swept back and forth over an arc; docs/calibration.md) its F RMSE is
    9-12 nT on the full circle, 12-16 nT at 300-310 deg, 18-22 nT at 290, 37-40 at 260,
    91-94 at 230 and 271 nT at 200 deg (affine 5.0-5.1 nT on all). Below 300 deg it is
    refused (more than three times the noise and growing steeply).
    """

    name = "3d"
    min_samples = 50
    #: Measured threshold (class docstring): below it the F error exceeds 3x a 5 nT noise
    #: at 2 deg of tilt and grows steeply as the arc shrinks.
    min_heading_coverage_deg = 300.0
    warn_heading_coverage_deg = 340.0

    def __init__(self) -> None:
        pass

    def _check_motion(self, log, motion: dict) -> None:
        cov = motion["heading_coverage_deg"]
        if motion["n_samples"] >= self.min_samples and cov < self.min_heading_coverage_deg:
            raise CalibrationError(
                f"{log.source}: heading coverage {cov:.0f} deg; method {self.name!r} needs at "
                f"least {self.min_heading_coverage_deg:.0f} deg of the heading circle: its "
                "in-plane ellipse fit is not determined by an arc (measured F error above 3x "
                "the noise below that, hundreds of nT on a half circle); use the affine method"
            )
        super()._check_motion(log, motion)

    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> None:
        plane = fit_plane(data.m)
        V, mu = plane.axes, plane.centre
        p = (data.m - mu) @ V
        ell = fit_ellipse(p[:, :2])
        n_r = fit_plane(data.r).normal
        r_mean = data.r.mean(axis=0)
        n_r = -n_r if n_r @ r_mean < 0 else n_r
        cosang = (data.r @ n_r) / np.linalg.norm(data.r, axis=1)
        alpha = float(np.mean(np.arccos(np.clip(cosang, -1.0, 1.0))))
        R_ref = float(np.linalg.norm(data.reference)) * np.sin(alpha)
        E = np.eye(3)
        E[:2, :2] = ell.to_circle()
        S = np.diag([R_ref, R_ref, 1.0])
        G = S @ E @ V.T
        g = -G @ mu - S @ E @ np.array([ell.centre[0], ell.centre[1], 0.0])
        m_hat = data.m @ G.T + g
        Rk, t = kabsch(m_hat, data.r)
        self.W_ = Rk @ G
        self.k_ = Rk @ g + t
        self.current_coeffs_ = np.zeros((3, 0))
        self.plane_ = plane
        self.ellipse_ = ell
        self.alpha_ = alpha
        self.R_ref_ = R_ref
        self.rotation_ = Rk
        self.translation_ = t
        diag["condition_number"] = ell.condition_number
        diag["plane_normal_spread_nT"] = float(plane.spread[2])

    def method_parameters(self) -> dict:
        """The seed's 3D parameters: a', b', theta', c', alpha, R_ref, the Kabsch R and t."""
        e = self.ellipse_
        return {
            "a_prime_nT": e.a,
            "b_prime_nT": e.b,
            "theta_prime_deg": float(np.rad2deg(e.theta)),
            "c_prime_nT": e.centre.tolist(),
            "plane_normal": self.plane_.normal.tolist(),
            "plane_centre_nT": self.plane_.centre.tolist(),
            "alpha_deg": float(np.rad2deg(self.alpha_)),
            "R_ref_nT": self.R_ref_,
            "R": self.rotation_.tolist(),
            "t_nT": self.translation_.tolist(),
        }
