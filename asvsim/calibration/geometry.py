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
    method : str
        Which fit produced it: ``"taubin"`` (gradient-weighted) or ``"constrained"``
        (Li-Griffiths / Fang ellipsoid-specific), see :func:`fit_ellipsoid`.
    """

    centre: NDArray
    metric: NDArray
    condition_number: float = float("nan")
    method: str = "taubin"

    @property
    def radii(self) -> NDArray:
        """Semi-axes, largest first."""
        return np.sort(1.0 / np.sqrt(np.linalg.eigvalsh(self.metric)))[::-1]

    def sphere_map(self) -> NDArray:
        """The symmetric square root of ``metric``: maps the centred ellipsoid onto the unit
        sphere."""
        lam, vec = np.linalg.eigh(self.metric)
        return (vec * np.sqrt(lam)) @ vec.T


#: Li & Griffiths' constraint parameter: ``k J - I^2 = 1`` with k = 4 (Fang et al. 2011)
#: guarantees an ellipsoid and admits every ellipsoid whose shortest semi-axis is at least
#: half its longest (any magnetometer distortion of practical size).
ELLIPSOID_K = 4.0
#: A fit whose shape ratio ``I^2 / J`` comes within this fraction of ``k`` presses against
#: the constraint (a more elongated ellipsoid may fit better): larger k are then tried.
ELLIPSOID_K_ACTIVE = 0.9
#: Largest k tried (semi-axis ratios up to about 30).
ELLIPSOID_K_MAX = 4.0**6


def _quadric_design(p: NDArray) -> NDArray:
    x, y, z = p.T
    return np.column_stack(
        [x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y, 2 * x, 2 * y, 2 * z, np.ones_like(x)]
    )


def _constrained_quadric(S: NDArray, k: float) -> NDArray | None:
    """Quadric coefficients ``(a, b, c, f, g, h, p, q, r, d)`` minimising ``q^T S q`` subject
    to ``k J - I^2 = 1`` (Li and Griffiths 2004), or None when the problem is singular.

    ``I = a + b + c``, ``J = ab + bc + ca - f^2 - g^2 - h^2``. The linear part is eliminated,
    ``q2 = -S22^-1 S21 q1``, and the quadratic part solves
    ``(S11 - S12 S22^-1 S21) q1 = lam C1 q1``; the constraint matrix has one positive
    eigenvalue, so exactly one eigenvector belongs to an admissible ``q1``
    (``q1^T C1 q1 > 0``); it is taken from the eigenvectors of ``C1^-1 (S11 - S12 S22^-1
    S21)`` (that matrix may be singular: exact data).
    """
    S11, S12, S22 = S[:6, :6], S[:6, 6:], S[6:, 6:]
    try:
        T = -np.linalg.solve(S22, S12.T)
    except np.linalg.LinAlgError:
        return None
    Mr = S11 + S12 @ T
    Mr = 0.5 * (Mr + Mr.T)
    C1 = np.zeros((6, 6))
    C1[:3, :3] = k / 2.0 - 1.0
    np.fill_diagonal(C1[:3, :3], -1.0)
    C1[3:, 3:] = -k * np.eye(3)
    lam, vec = np.linalg.eig(np.linalg.solve(C1, Mr))
    vec = np.real(vec)
    admissible = np.einsum("ij,ik,kj->j", vec, C1, vec) > 0
    if not admissible.any():
        return None
    ok = np.flatnonzero(admissible)
    q1 = vec[:, ok[np.argmin(np.abs(np.real(lam[ok])))]]
    return np.concatenate([q1, T @ q1])


def _quadric_to_ellipsoid(q: NDArray) -> tuple[NDArray, NDArray] | None:
    """Centre and metric of the quadric ``q`` when it is an ellipsoid, else None."""
    a, b, c, f, g, h = q[:6]
    M = np.array([[a, h, g], [h, b, f], [g, f, c]])
    try:
        centre = -np.linalg.solve(M, q[6:9])
    except np.linalg.LinAlgError:
        return None
    gamma = centre @ M @ centre - q[9]
    if gamma == 0 or not np.isfinite(gamma):
        return None
    metric = M / gamma
    if not np.all(np.linalg.eigvalsh(metric) > 0):
        return None
    return centre, metric


def _shape_ratio(q: NDArray) -> float:
    """``I^2 / J`` of the quadratic part (3 for a sphere, growing with elongation)."""
    a, b, c, f, g, h = q[:6]
    J = a * b + b * c + c * a - f * f - g * g - h * h
    return float((a + b + c) ** 2 / J) if J > 0 else np.inf


def _radial_rms(p: NDArray, centre: NDArray, metric: NDArray) -> float:
    lam, vec = np.linalg.eigh(metric)
    u = (p - centre) @ ((vec * np.sqrt(lam)) @ vec.T)
    return float(np.sqrt(np.mean((np.linalg.norm(u, axis=1) - 1.0) ** 2)))


def _taubin_quadric(ps: NDArray, S: NDArray) -> NDArray | None:
    """Taubin's gradient-weighted quadric: ``q`` minimising ``q^T S q / q^T N q`` with
    ``N = sum_i J_i^T J_i``, ``J_i`` the gradient of the design row at point i (10 x 3).

    Dividing by the squared gradient norm makes the algebraic residual a first-order
    distance to the surface, which removes the leading noise bias of the plain algebraic fit
    (Taubin 1991; Kanatani 2008). The constant coefficient (zero gradient) is eliminated
    first, leaving the symmetric-definite 9 x 9 problem ``S' q' = lam N' q'``.
    """
    x, y, z = ps.T
    o, two = np.zeros_like(x), np.full_like(x, 2.0)
    # N = sum_i J_i^T J_i, J_i the gradient of (x^2, y^2, z^2, 2yz, 2xz, 2xy, 2x, 2y, 2z)
    # (the constant has none): one (n, 9) block per coordinate, three BLAS products
    N = np.zeros((9, 9))
    for G in (
        np.column_stack([2 * x, o, o, o, 2 * z, 2 * y, two, o, o]),
        np.column_stack([o, 2 * y, o, 2 * z, o, 2 * x, o, two, o]),
        np.column_stack([o, o, 2 * z, 2 * y, 2 * x, o, o, o, two]),
    ):
        N += G.T @ G
    s_d = S[9, 9]
    S_red = S[:9, :9] - np.outer(S[:9, 9], S[:9, 9]) / s_d
    try:
        import scipy.linalg

        lam, vec = scipy.linalg.eigh(0.5 * (S_red + S_red.T), N)
    except (np.linalg.LinAlgError, ValueError):
        return None
    q = vec[:, 0]
    return np.concatenate([q, [-(S[9, :9] @ q) / s_d]])


def fit_ellipsoid(points: ArrayLike, method: str = "taubin") -> Ellipsoid:
    """Ellipsoid fit on centred, scaled coordinates: Taubin's gradient-weighted fit, with
    the ellipsoid-specific constrained fit (Li and Griffiths 2004; Fang et al. 2011) where
    it does not give an ellipsoid.

    Both minimise the algebraic residual of the quadric ``a x^2 + b y^2 + c z^2 + 2 f yz +
    2 g xz + 2 h xy + 2 p x + 2 q y + 2 r z + d = 0``, under different normalisations:

    * ``"constrained"``: ``k J - I^2 = 1`` (``I = a + b + c``, ``J = ab + bc + ca - f^2 -
      g^2 - h^2``), a generalised eigenproblem. With ``k = 4`` the result is an ellipsoid by
      construction (no hyperboloid or degenerate quadric can come out of flat or noisy
      data). When the data may come from an ellipsoid with axis ratio above 2 (the k = 4 fit
      presses against its constraint, its ``I^2 / J`` within ``ELLIPSOID_K_ACTIVE`` of k, or
      the unconstrained total-least-squares quadric is an ellipsoid beyond it), larger k are
      tried and a result is kept only if it is an ellipsoid with a smaller radial residual
      (magnetometer distortions never get there: their ``I^2 / J`` is about 3).
    * ``"taubin"`` (default): ``q^T N q = 1`` with ``N`` the summed squared gradients of the
      design (:func:`_taubin_quadric`), free of the first-order noise bias. The constraint
      normalises the quadratic part only and so biases the fit, toward a rounder and
      smaller surface: on 3 deg wave-tilted surveys with 5 nT noise (tests/test_ellipsoid.py)
      it misplaces the hard iron by 4 300-7 100 nT where Taubin's fit is off by 20-550 nT,
      and its F error is twice Taubin's. Taubin's quadric is not always an ellipsoid (very
      flat motion); then the constrained fit is returned (``method`` says which).

    Both are exact on exact data at any scale and offset (the centring and scaling are for
    the conditioning).

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Points near an ellipsoid, n >= 10, spread in three dimensions.
    method : "taubin" or "constrained"
        ``"constrained"`` skips the Taubin fit.

    Returns
    -------
    Ellipsoid

    Raises
    ------
    CalibrationError
        Too few points, or points that determine no ellipsoid (all in a plane or on a line).
    """
    if method not in ("taubin", "constrained"):
        raise ValueError(f"method must be 'taubin' or 'constrained', got {method!r}")
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < MIN_ELLIPSOID_POINTS:
        raise CalibrationError(
            f"ellipsoid fit needs at least {MIN_ELLIPSOID_POINTS} points (n, 3), got shape {p.shape}"
        )
    mu, s = _centre_scale(p)
    ps = (p - mu) / s
    D = _quadric_design(ps)
    S = D.T @ D
    ev = np.linalg.eigvalsh(S)
    cond = float(np.sqrt(ev[-1] / max(ev[1], np.finfo(float).tiny)))
    if method == "taubin":
        q = _taubin_quadric(ps, S)
        res = None if q is None else _quadric_to_ellipsoid(q)
        if res is not None:
            return Ellipsoid(mu + s * res[0], res[1] / s**2, cond, "taubin")
    centre, metric = _constrained_ellipsoid(ps, S)
    return Ellipsoid(mu + s * centre, metric / s**2, cond, "constrained")


def _constrained_ellipsoid(ps: NDArray, S: NDArray) -> tuple[NDArray, NDArray]:
    """Centre and metric (scaled coordinates) of the Li-Griffiths constrained fit."""
    # k = 4 first; larger k only when the data point to an elongated ellipsoid: the k = 4
    # fit presses against its constraint, or the unconstrained (total least squares)
    # quadric is an ellipsoid with I^2 / J beyond it
    ks = [ELLIPSOID_K]
    q_tls = np.linalg.eigh(S)[1][:, 0]
    if _quadric_to_ellipsoid(q_tls) is not None and _shape_ratio(q_tls) > ELLIPSOID_K_ACTIVE * ELLIPSOID_K:
        ks.append(min(2.0 * _shape_ratio(q_tls), ELLIPSOID_K_MAX))
    best, best_rms, i = None, np.inf, 0
    while i < len(ks):
        k = ks[i]
        q = _constrained_quadric(S, k)
        cand = None if q is None else _quadric_to_ellipsoid(q)
        if cand is not None:
            rms = _radial_rms(ps, *cand)
            if rms < best_rms:
                best, best_rms = cand, rms
        if (cand is None or _shape_ratio(q) > ELLIPSOID_K_ACTIVE * k) and 4.0 * k <= ELLIPSOID_K_MAX:
            ks.append(4.0 * k)
        i += 1
    if best is None:
        raise CalibrationError(
            "ellipsoid fit: the readings determine no ellipsoid; the motion does not span "
            "three dimensions (add roll/pitch excitation or use the affine method)"
        )
    return best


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
