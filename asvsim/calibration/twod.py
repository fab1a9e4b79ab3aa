"""The seed's conventional horizontal (2D) calibration (docs/calibration.md, method 1).

1. Fit a plane to the raw readings (PCA); ``n`` its unit normal with ``n_z > 0``, ``phi``
   its angle from the body z axis, ``n_h`` the unit horizontal direction of ``n``.
2. Vertical shear: ``m_perp = -tan(phi) (n_h . m) e_z``, ``m_par = m - m_perp``; the readings'
   z no longer depends on where they sit along ``n_h``.
3. Fit an ellipse (centre c, semi-axes a >= b, orientation theta of the major axis from body
   x toward body y) to the x, y of ``m_par``, map it onto the unit circle keeping its
   orientation, ``Rz(theta) diag(1/a, 1/b) Rz(theta)^T (m_par - c)``, scale x and y by the
   reference horizontal intensity ``H_ref``, keep z.

The composite is one affine map of the raw reading. It uses neither the attitude nor the
reference direction, so a misalignment stays in D and I; the vertical component is the
sheared raw z (its hard iron is not removed). Good for horizontal motion and F at best.
"""

from __future__ import annotations

import numpy as np

from asvsim.calibration.base import Calibrator, FitData
from asvsim.calibration.geometry import fit_ellipse, fit_plane
from asvsim.errors import CalibrationError


class Horizontal2DCalibrator(Calibrator):
    """The seed's 2D method: plane, vertical shear, ellipse to circle, scale by H_ref.

    Notes
    -----
    Minimum: 50 samples and 120 deg of heading coverage (below that the ellipse's centre and
    axes are not determined); a warning below 270 deg. No tilt is needed (the method assumes
    horizontal motion).
    """

    name = "2d"
    min_samples = 50
    min_heading_coverage_deg = 120.0
    warn_heading_coverage_deg = 270.0

    def __init__(self) -> None:
        pass

    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> None:
        H_ref = float(np.hypot(data.reference[0], data.reference[1]))
        if H_ref <= 1e-9 * float(np.linalg.norm(data.reference)):
            raise CalibrationError("method '2d' needs a reference field with a horizontal part")
        n = fit_plane(data.m).normal
        n = -n if n[2] < 0 else n
        phi = float(np.arccos(np.clip(n[2], -1.0, 1.0)))
        nh = np.array([n[0], n[1], 0.0])
        nh = nh / np.linalg.norm(nh) if np.linalg.norm(nh) > 0 else nh
        shear = np.eye(3)
        shear[2] += np.tan(phi) * nh  # z_par = z + tan(phi) (n_h . m)
        m_par = data.m @ shear.T
        ell = fit_ellipse(m_par[:, :2])
        D2 = np.eye(3)
        D2[:2, :2] = H_ref * ell.to_circle()
        self.W_ = D2 @ shear
        self.k_ = -D2 @ np.array([ell.centre[0], ell.centre[1], 0.0])
        self.current_coeffs_ = np.zeros((3, 0))
        self.plane_normal_ = n
        self.phi_ = phi
        self.ellipse_ = ell
        self.H_ref_ = H_ref
        diag["condition_number"] = ell.condition_number

    def method_parameters(self) -> dict:
        """The seed's 2D parameters: a, b, theta, c, the plane tilt phi and H_ref."""
        e = self.ellipse_
        return {
            "a_nT": e.a,
            "b_nT": e.b,
            "theta_deg": float(np.rad2deg(e.theta)),
            "c_nT": e.centre.tolist(),
            "plane_normal": self.plane_normal_.tolist(),
            "phi_deg": float(np.rad2deg(self.phi_)),
            "H_ref_nT": self.H_ref_,
        }
