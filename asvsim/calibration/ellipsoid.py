"""Attitude-free ellipsoid fit (docs/calibration.md, method 4): a baseline.

The raw readings of a distorted sensor lie on an ellipsoid ``(m - b)^T M (m - b) = 1``.
The fit (:func:`~asvsim.calibration.geometry.fit_ellipsoid`, centred and scaled coordinates:
Taubin's gradient-weighted quadric fit, with Fang et al. 2011's ellipsoid-specific
constrained least squares where Taubin's quadric is no ellipsoid) gives the centre ``b``
(the hard iron) and the metric ``M``; the calibration is ``W = F_ref M^(1/2)`` (symmetric
root), ``k = -W b``. It uses no attitude, so it cannot see a rotation of the sensor axes
(misalignment): only ``W^T W`` is observable. It needs real three-dimensional motion.

Observability. With little tilt the readings fill a thin band around one plane; what fixes
the scale and the offset along the plane normal separately is the band's curvature, the
sagitta ``s_n^2 / (2 R)`` (``s_n`` the RMS spread of the readings along the normal, ``R``
the radius). When that is not well above the noise, the fit trades the offset along the
normal against the scales, all consistent with ``|m_cal| = F_ref`` on the band: F looks
right while the vector and the hard iron are off by hundreds of nT. This is measured by
simulation-extrapolation: the fit is repeated on the readings (at most
``MAX_NOISE_BIAS_SAMPLES`` of them) plus and minus ``NOISE_DRAWS`` draws of noise of the
fit's own residual level; the even part of the change, ``(u+ + u-) / 2 - u``, estimates the
noise bias of the calibrated vector, the odd part, ``(u+ - u-) / 2``, its random error. The
fit reports ``ellipsoid_determined = False`` with the reason and warns when their
combination exceeds ``ELLIPSOID_BIAS_WARN_FACTOR`` times the radial noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from asvsim.calibration.base import SIGMA_FLOOR_REL, Calibrator, FitData
from asvsim.calibration.diagnostics import warn
from asvsim.calibration.geometry import Ellipsoid, fit_ellipsoid, fit_plane
from asvsim.errors import CalibrationError

#: The fit is flagged when its estimated noise bias of the calibrated vector (RMS over the
#: samples) exceeds this many times the radial noise of the fit.
ELLIPSOID_BIAS_WARN_FACTOR = 3.0
#: Seed of the noise draws of the bias estimate (the diagnostic is reproducible).
NOISE_BIAS_SEED = 0
#: Pairs of (+, -) noise draws of the estimate: the odd part of one pair is one sample of
#: the fit's random error, so its RMS is averaged over several.
NOISE_DRAWS = 4
#: The bias estimate refits at most this many samples (a regular stride; a noise bias does
#: not shrink with the number of samples, so a subset measures it as well and costs less).
MAX_NOISE_BIAS_SAMPLES = 20000
#: Below this curvature signal-to-noise ratio an undetermined fit is blamed on planar
#: readings (too little tilt) in the warning.
ELLIPSOID_CURVATURE_SNR_OK = 10.0


@dataclass(frozen=True)
class EllipsoidObservability:
    """How well the survey determines an ellipsoid fit (all in the calibrated unit, nT).

    Attributes
    ----------
    radial_noise_nT : float
        RMS of ``|m_cal| - F_ref`` over the samples.
    noise_bias_vector_nT : float
        Simulation-extrapolation estimate of the noise bias of the calibrated vector, RMS
        over the samples (inf when a refit with the extra noise is no longer an ellipsoid).
    noise_bias_direction : ndarray (3,)
        Unit body-frame direction along which that bias mostly lies.
    curvature_snr : float
        Sagitta of the readings' band along their plane normal over the noise,
        ``s_n^2 / (2 R sigma)`` (raw units; dimensionless).
    noise_scatter_vector_nT : float
        The odd part of the same refits, ``(u+ - u-) / 2``: how far one draw of noise at the
        fit's own level moves the calibrated vector (RMS over the samples, scaled to the
        full number of samples), i.e. the random error of the fit.
    hard_iron_scatter_nT : float
        The same odd part for the centre (the hard iron), nT.
    """

    radial_noise_nT: float
    noise_bias_vector_nT: float
    noise_bias_direction: NDArray
    curvature_snr: float
    noise_scatter_vector_nT: float = 0.0
    hard_iron_scatter_nT: float = 0.0

    @property
    def vector_error_nT(self) -> float:
        """Expected noise-induced error of the calibrated vector, RMS over the samples:
        bias and scatter combined."""
        return float(np.hypot(self.noise_bias_vector_nT, self.noise_scatter_vector_nT))


def _unit_sphere(points: NDArray, ell: Ellipsoid) -> NDArray:
    """The readings mapped onto the unit sphere by the fitted ellipsoid, (n, 3)."""
    return (points - ell.centre) @ ell.sphere_map().T


def ellipsoid_observability(
    points: NDArray, ell: Ellipsoid, F_ref_nT: float, seed: int = NOISE_BIAS_SEED
) -> EllipsoidObservability:
    """Noise bias and curvature signal of an ellipsoid fit (see the module docstring).

    Parameters
    ----------
    points : ndarray (n, 3)
        The raw readings the ellipsoid was fitted to (raw unit).
    ell : Ellipsoid
        The fit.
    F_ref_nT : float
        Radius the unit sphere is scaled to (the reference intensity), nT.
    seed : int
        Seed of the noise draw.

    Returns
    -------
    EllipsoidObservability
    """
    u = _unit_sphere(points, ell)
    rel_noise = float(np.sqrt(np.mean((np.linalg.norm(u, axis=1) - 1.0) ** 2)))
    radius_raw = float(np.exp(np.mean(np.log(ell.radii))))
    sigma_raw = rel_noise * radius_raw
    sub = points[:: max(1, -(-len(points) // MAX_NOISE_BIAS_SAMPLES))]
    rng = np.random.default_rng(seed)
    # the scatter of a fit shrinks as 1/sqrt(n): scale the subset's to all samples
    shrink = float(np.sqrt(len(sub) / len(points)))
    try:
        u_sub = u if len(sub) == len(points) else _unit_sphere(sub, fit_ellipsoid(sub))
        d = np.zeros_like(sub)
        o2 = np.zeros((3, 3))
        hi2 = 0.0
        for _ in range(NOISE_DRAWS):
            e = sigma_raw * rng.standard_normal(sub.shape)
            fits = [fit_ellipsoid(sub + s * e) for s in (1.0, -1.0)]
            u_plus, u_minus = (_unit_sphere(sub, f) for f in fits)
            d += F_ref_nT * (0.5 * (u_plus + u_minus) - u_sub) / NOISE_DRAWS
            o = F_ref_nT * 0.5 * (u_plus - u_minus) * shrink
            o2 += o.T @ o / (len(sub) * NOISE_DRAWS)
            hi2 += float(np.sum((0.5 * (fits[0].centre - fits[1].centre)) ** 2)) * shrink**2 / NOISE_DRAWS
    except CalibrationError:
        bias, scatter, hi_scatter, direction = np.inf, np.inf, np.inf, np.full(3, np.nan)
    else:
        bias = float(np.sqrt(np.mean(np.sum(d**2, axis=1))))
        scatter = float(np.sqrt(np.trace(o2)))
        hi_scatter = float(np.sqrt(hi2))
        direction = np.linalg.eigh(d.T @ d / len(sub) + o2)[1][:, -1]
        direction = direction * np.sign(direction[np.argmax(np.abs(direction))])
    spread_normal = float(fit_plane(points).spread[2])
    snr = spread_normal**2 / (2.0 * radius_raw * max(sigma_raw, np.finfo(float).tiny))
    return EllipsoidObservability(F_ref_nT * rel_noise, bias, direction, snr, scatter, hi_scatter)


class EllipsoidCalibrator(Calibrator):
    """Attitude-free ellipsoid baseline.

    Notes
    -----
    Minimum: 50 samples, 120 deg of heading coverage and 1 deg of tilt excitation (RMS of
    the roll and pitch standard deviations); below that the quadric is not determined.
    Warnings below 270 deg of coverage, on weak directions, and when the fit's estimated
    noise-induced error of the calibrated vector (bias and scatter) exceeds
    ``ELLIPSOID_BIAS_WARN_FACTOR`` times its radial noise (too little tilt for the noise:
    scale and offset along the plane normal trade off; the motion does not determine the
    ellipsoid). On the tests' 5 nT sensor that happens below about 10 deg of tilt.
    """

    name = "ellipsoid"
    min_samples = 50
    min_heading_coverage_deg = 120.0
    warn_heading_coverage_deg = 270.0
    min_tilt_std_deg = 1.0

    def __init__(self) -> None:
        pass

    def _fit(self, data: FitData, diag: dict, warns: list[str]) -> None:
        ell = fit_ellipsoid(data.m)
        F_ref = float(np.linalg.norm(data.reference))
        self.W_ = F_ref * ell.sphere_map()
        self.k_ = -self.W_ @ ell.centre
        self.current_coeffs_ = np.zeros((3, 0))
        self.ellipsoid_ = ell
        diag["condition_number"] = ell.condition_number
        obs = ellipsoid_observability(data.m, ell, F_ref)
        self.observability_ = obs
        diag["ellipsoid_radial_noise_nT"] = obs.radial_noise_nT
        diag["ellipsoid_noise_bias_vector_nT"] = obs.noise_bias_vector_nT
        diag["ellipsoid_noise_bias_direction"] = {
            n: float(c) for n, c in zip(("mag_x", "mag_y", "mag_z"), obs.noise_bias_direction, strict=True)
        }
        diag["ellipsoid_curvature_snr"] = obs.curvature_snr
        diag["ellipsoid_noise_scatter_vector_nT"] = obs.noise_scatter_vector_nT
        diag["ellipsoid_hard_iron_scatter_nT"] = obs.hard_iron_scatter_nT
        diag["ellipsoid_fit_method"] = ell.method
        noise = max(obs.radial_noise_nT, SIGMA_FLOOR_REL * F_ref)
        determined = bool(obs.vector_error_nT <= ELLIPSOID_BIAS_WARN_FACTOR * noise)
        diag["ellipsoid_determined"] = determined
        if not determined:
            axis = ", ".join(f"{c:+.2f}" for c in obs.noise_bias_direction)
            reason = (
                f"the readings are nearly planar (their curvature out of their plane is "
                f"{obs.curvature_snr:.2g}x the noise, tilt {diag['tilt_std_deg']:.2g} deg), so scale "
                "and offset along the plane normal trade off"
                if obs.curvature_snr < ELLIPSOID_CURVATURE_SNR_OK
                else f"the readings' curvature out of their plane is {obs.curvature_snr:.2g}x the noise"
            )
            diag["ellipsoid_undetermined_reason"] = reason
            warn(
                "ellipsoid fit poorly observed: the motion does not determine the ellipsoid; "
                f"noise at the fit's own level moves the calibrated vector by "
                f"~{obs.vector_error_nT:.3g} nT RMS (bias {obs.noise_bias_vector_nT:.3g}, scatter "
                f"{obs.noise_scatter_vector_nT:.3g}; more than {ELLIPSOID_BIAS_WARN_FACTOR:g}x the "
                f"{obs.radial_noise_nT:.3g} nT noise) and the hard iron by "
                f"~{obs.hard_iron_scatter_nT:.3g} nT, mostly along body [{axis}]: {reason}. "
                "F can look right while the vector and the hard iron are off by more than that. "
                "Add tilt excitation or use the affine method",
                warns,
            )

    def method_parameters(self) -> dict:
        """Centre and radii of the fitted ellipsoid (nT), the fit used, its noise estimates."""
        return {
            "fit": self.ellipsoid_.method,
            "noise_scatter_vector_nT": self.observability_.noise_scatter_vector_nT,
            "hard_iron_scatter_nT": self.observability_.hard_iron_scatter_nT,
            "centre_nT": self.ellipsoid_.centre.tolist(),
            "radii_nT": self.ellipsoid_.radii.tolist(),
            "noise_bias_vector_nT": self.observability_.noise_bias_vector_nT,
            "curvature_snr": self.observability_.curvature_snr,
        }
