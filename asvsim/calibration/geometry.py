"""Geometric fits shared by the calibration methods: plane (PCA), ellipse, ellipsoid, Kabsch.

Every conic and quadric is fitted on centred, scaled coordinates (mean removed, divided by
the RMS distance from the mean) and the result is mapped back, so the fits are exact on
exact data at any scale and offset and do not lose precision on raw nT values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import CalibrationError

#: Minimum number of points for an ellipse fit (five conic coefficients, one more for noise).
MIN_ELLIPSE_POINTS = 6
#: Minimum number of points for a general ellipsoid fit (nine quadric coefficients, plus one).
MIN_ELLIPSOID_POINTS = 10


def _centre_scale(p: NDArray) -> tuple[NDArray, float]:
    """Mean and RMS distance from the mean of points ``(n, d)``."""
    mu = p.mean(axis=0)
    s = float(np.sqrt(np.mean(np.sum((p - mu) ** 2, axis=1))))
    if not np.isfinite(s) or s <= 0.0:
        raise CalibrationError("the readings do not vary: all samples are the same point")
    return mu, s


@dataclass(frozen=True)
class Plane:
    """Best-fit plane of a point cloud from its principal axes.

    Attributes
    ----------
    centre : ndarray (3,)
        Mean of the points (same unit as the points).
    axes : ndarray (3, 3)
        Principal axes as columns, by decreasing spread; ``axes[:, 2]`` is the unit normal.
        The basis is right-handed (det = +1).
    spread : ndarray (3,)
        RMS spread of the points along each axis (same unit as the points).
    """

    centre: NDArray
    axes: NDArray
    spread: NDArray

    @property
    def normal(self) -> NDArray:
        """Unit normal of the plane (the axis of least spread)."""
        return self.axes[:, 2]


def fit_plane(points: ArrayLike) -> Plane:
    """Principal-component plane of points ``(n, 3)``.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Points in any frame and unit.

    Returns
    -------
    Plane
        Centre, right-handed principal axes (largest spread first) and spreads.
    """
    p = np.asarray(points, float)
    mu = p.mean(axis=0)
    cov = (p - mu).T @ (p - mu) / len(p)
    evals, evecs = np.linalg.eigh(cov)
    order = np.argsort(evals)[::-1]
    axes = evecs[:, order]
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return Plane(mu, axes, np.sqrt(np.clip(evals[order], 0.0, None)))


@dataclass(frozen=True)
class Ellipse:
    """An ellipse in the plane.

    Attributes
    ----------
    centre : ndarray (2,)
        Centre (same unit as the points).
    a, b : float
        Semi-major and semi-minor axes (same unit as the points), ``a >= b``.
    theta : float
        Angle of the major axis from the first coordinate axis toward the second, radians,
        in (-pi/2, pi/2].
    condition_number : float
        Condition number of the scaled scatter matrix of the algebraic fit.
    """

    centre: NDArray
    a: float
    b: float
    theta: float
    condition_number: float = float("nan")

    def to_circle(self) -> NDArray:
        """The symmetric 2x2 map ``Rz(theta) diag(1/a, 1/b) Rz(theta)^T`` that sends the
        ellipse, centred, onto the unit circle without rotating it."""
        c, s = np.cos(self.theta), np.sin(self.theta)
        Q = np.array([[c, -s], [s, c]])
        return Q @ np.diag([1.0 / self.a, 1.0 / self.b]) @ Q.T

    def points(self, t: ArrayLike) -> NDArray:
        """Points on the ellipse at parameter angles ``t`` (radians), shape (len(t), 2)."""
        t = np.asarray(t, float)
        c, s = np.cos(self.theta), np.sin(self.theta)
        Q = np.array([[c, -s], [s, c]])
        return self.centre + np.column_stack([self.a * np.cos(t), self.b * np.sin(t)]) @ Q.T


def fit_ellipse(points: ArrayLike) -> Ellipse:
    """Direct least-squares ellipse fit (Fitzgibbon's constraint 4AC - B^2 = 1, solved in
    the numerically stable block form of Halir and Flusser) on centred, scaled coordinates.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Points near an ellipse, n >= 6.

    Returns
    -------
    Ellipse
        Centre, semi-axes and orientation in the units of the input.

    Raises
    ------
    CalibrationError
        Too few points, or points that no ellipse fits (collinear, degenerate).
    """
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < MIN_ELLIPSE_POINTS:
        raise CalibrationError(
            f"ellipse fit needs at least {MIN_ELLIPSE_POINTS} points (n, 2), got shape {p.shape}"
        )
    mu, s = _centre_scale(p)
    x, y = ((p - mu) / s).T
    D1 = np.column_stack([x * x, x * y, y * y])
    D2 = np.column_stack([x, y, np.ones_like(x)])
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        T = -np.linalg.solve(S3, S2.T)
    except np.linalg.LinAlgError:
        raise CalibrationError("ellipse fit: the points are collinear") from None
    M = S1 + S2 @ T
    M = np.array([M[2] / 2.0, -M[1], M[0] / 2.0])
    evals, evecs = np.linalg.eig(M)
    evecs = np.real(evecs)
    cond = 4.0 * evecs[0] * evecs[2] - evecs[1] ** 2
    ok = np.flatnonzero(cond > 0)
    if ok.size == 0:
        raise CalibrationError("ellipse fit: no ellipse fits the readings (degenerate conic)")
    a1 = evecs[:, ok[np.argmin(np.abs(np.real(evals[ok])))]]
    A, B, C = a1
    Dc, Ec, Fc = T @ a1
    scatter = np.block([[S1, S2], [S2.T, S3]])
    ev = np.linalg.eigvalsh(scatter)
    cond_number = float(ev[-1] / max(ev[1], np.finfo(float).tiny))  # ev[0] ~ 0: the fit itself
    return _conic_to_ellipse(np.array([A, B, C, Dc, Ec, Fc]), mu, s, cond_number)


def _conic_to_ellipse(coef: NDArray, mu: NDArray, s: float, cond: float) -> Ellipse:
    A, B, C, Dc, Ec, Fc = coef
    Q = np.array([[A, B / 2.0], [B / 2.0, C]])
    try:
        c0 = np.linalg.solve(2.0 * Q, -np.array([Dc, Ec]))
    except np.linalg.LinAlgError:
        raise CalibrationError("ellipse fit: the conic has no centre") from None
    f0 = c0 @ Q @ c0 + Dc * c0[0] + Ec * c0[1] + Fc
    lam, vec = np.linalg.eigh(Q / -f0)
    if np.any(lam <= 0):
        raise CalibrationError("ellipse fit: the conic is not an ellipse")
    # eigh sorts ascending: the smallest eigenvalue belongs to the major axis
    a, b = 1.0 / np.sqrt(lam[0]), 1.0 / np.sqrt(lam[1])
    major = vec[:, 0]
    theta = float(np.arctan2(major[1], major[0]))
    if theta <= -np.pi / 2:
        theta += np.pi
    elif theta > np.pi / 2:
        theta -= np.pi
    return Ellipse(mu + s * c0, float(a * s), float(b * s), theta, cond)


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid ``(x - centre)^T metric (x - centre) = 1``.

    Attributes
    ----------
    centre : ndarray (3,)
        Centre, in the unit of the points.
    metric : ndarray (3, 3)
        Symmetric positive-definite shape matrix, in 1/unit^2.
    condition_number : float
        Condition number of the scaled design of the algebraic fit (its null direction
        excluded).
    """

    centre: NDArray
    metric: NDArray
    condition_number: float = float("nan")

    @property
    def radii(self) -> NDArray:
        """Semi-axes, largest first."""
        return np.sort(1.0 / np.sqrt(np.linalg.eigvalsh(self.metric)))[::-1]

    def sphere_map(self) -> NDArray:
        """The symmetric square root of ``metric``: maps the centred ellipsoid onto the unit
        sphere."""
        lam, vec = np.linalg.eigh(self.metric)
        return (vec * np.sqrt(lam)) @ vec.T


def fit_ellipsoid(points: ArrayLike) -> Ellipsoid:
    """General algebraic ellipsoid (quadric) fit on centred, scaled coordinates.

    The ten coefficients of ``x^T M x + 2 v^T x + d = 0`` are the right singular vector of
    the smallest singular value of the design (total least squares with unit norm), which is
    exact on exact data; the quadric is accepted only when it is an ellipsoid.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Points near an ellipsoid, n >= 10, spread in three dimensions.

    Returns
    -------
    Ellipsoid

    Raises
    ------
    CalibrationError
        Too few points, or a best-fit quadric that is not an ellipsoid (motion too flat).
    """
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < MIN_ELLIPSOID_POINTS:
        raise CalibrationError(
            f"ellipsoid fit needs at least {MIN_ELLIPSOID_POINTS} points (n, 3), got shape {p.shape}"
        )
    mu, s = _centre_scale(p)
    x, y, z = ((p - mu) / s).T
    D = np.column_stack(
        [x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y, 2 * z, np.ones_like(x)]
    )
    # right singular vectors of D = eigenvectors of its 10x10 scatter matrix (well
    # conditioned on the centred, scaled coordinates; far cheaper than an SVD of D)
    ev, evec = np.linalg.eigh(D.T @ D)
    q = evec[:, 0]
    cond = float(np.sqrt(ev[-1] / max(ev[1], np.finfo(float).tiny)))
    M = np.array([[q[0], q[3], q[4]], [q[3], q[1], q[5]], [q[4], q[5], q[2]]])
    v = q[6:9]
    try:
        c = -np.linalg.solve(M, v)
    except np.linalg.LinAlgError:
        raise CalibrationError("ellipsoid fit: the quadric has no centre (motion too flat)") from None
    g = c @ M @ c - q[9]
    metric = M / g
    if not np.all(np.linalg.eigvalsh(metric) > 0):
        raise CalibrationError(
            "ellipsoid fit: the best-fit quadric is not an ellipsoid; the motion does not span "
            "three dimensions (add roll/pitch excitation or use the affine method)"
        )
    return Ellipsoid(mu + s * c, metric / s**2, cond)


def kabsch(source: ArrayLike, target: ArrayLike) -> tuple[NDArray, NDArray]:
    """Proper rigid transform (R, t) minimising ``sum |R source_i + t - target_i|^2``.

    Parameters
    ----------
    source, target : array_like, shape (n, 3)
        Corresponding points, n >= 3 not all collinear.

    Returns
    -------
    R : ndarray (3, 3)
        Rotation with det(R) = +1 (a reflection is never returned).
    t : ndarray (3,)
        Translation, in the unit of the points.
    """
    P = np.asarray(source, float)
    Q = np.asarray(target, float)
    if P.shape != Q.shape or P.ndim != 2 or P.shape[1] != 3 or len(P) < 3:
        raise CalibrationError(f"Kabsch needs two (n, 3) point sets, n >= 3; got {P.shape}, {Q.shape}")
    pm, qm = P.mean(axis=0), Q.mean(axis=0)
    H = (P - pm).T @ (Q - qm)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, qm - R @ pm
