"""Gaussian-process gridding of scattered track samples, exact and tiled.

Model: ``y_i = mu + f(x_i) + e_i`` with a constant prior mean ``mu``, a zero-mean GP ``f``
and white noise ``e_i ~ N(0, sigma_n^2)``. The kernel is a sum of C = 1 or 2
squared-exponential components, ``k(r) = sum_k s_k^2 exp(-r^2 / (2 l_k^2))`` with
``l_1 < l_2``: a magnetic survey site typically has a short scale (shallow sources a few
metres below the sensor) and a long one (deep geology, tens of metres or more), which one
stationary SE cannot represent at once: fitted to the short scale it reverts to the mean
between survey lines. All ``s_k``, ``l_k`` and ``sigma_n`` maximise the log marginal
likelihood (L-BFGS-B on log-parameters with the analytic gradient) on a subsample of at
most ``n_hyper`` samples; ``mu`` is its generalised-least-squares estimate, profiled out of
the likelihood. The one-component fit comes first (data-driven initialisation and a
multi-start over length scales); the two-component search starts from it paired with
candidate second length scales a factor >= 2 away, and the second component is kept only
when it raises the log marginal likelihood by more than the BIC penalty of its two extra
parameters, ``ln(n)`` nats. A second stage then re-learns the ``s_k`` and ``l_k`` on the
cell averages described next (which cover the whole survey), with ``sigma_n`` kept from the
first stage, where close raw pairs identify it.

Dense along-track samples are then thinned by averaging inside square cells of side
``thin_cell_fraction * l_1`` (the shortest scale; the cell mean sits at the samples'
centroid and gets the noise variance ``sigma_n^2 / count``, so the noise model stays honest
for independent noise). Up to ``max_exact`` thinned samples the GP is solved exactly
(Cholesky). Beyond that the area is cut into a regular grid of overlapping tiles, each an
exact GP with the shared hyperparameters on the samples of its support plus a margin of
``margin_length_scales * l_1``; with two components the samples out to
``margin_length_scales * l_2`` are added as count-weighted averages over coarse cells of
side ``coarse_cell_fraction * l_2`` (they inform the tile through the smooth long
component only). A tile is capped at ``tile_max_samples`` (beyond it the fine samples
farthest from the tile's support are dropped, which shrinks its margin; counted in
``n_capped_tiles_``).
The tile's predictive std is computed from its fine samples within
``std_margin_length_scales * l_1`` (1.5) of the support (and its coarse averages) only:
conditioning on fewer samples can only raise the posterior variance, so this is a
conservative bound, and it halves the cost of the variance.
Tile predictions are blended with a smooth (C-infinity) partition of unity over bands of
half width ``blend_length_scales * l_1`` (1.0); the predictive variance is the mixture
variance ``sum_t w_t (sigma_t^2 + (mu_t - mu)^2)``, an upper bound on the variance of the
blended mean when tile errors are correlated. Query points farther than
``far_length_scales * l_C`` from every sample get the prior.

Predictive standard deviations are those of the noise-free field ``mu + f`` (not of a new
noisy sample) and include the uncertainty of the estimated mean ``mu`` (universal kriging
with a constant trend: GLS on all thinned samples for the exact solve, on the
hyperparameter subsample for the tiles, which overstates it slightly there). With random
effects the tiles instead subtract one joint GLS estimate of the mean shift and the effect
coefficients (on at most ``EFFECT_SOLVE_MAX`` thinned samples) and add its joint error
covariance to every tile's variance, the same quantity the exact solve has.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import cho_solve, cholesky, lapack, solve_triangular
from scipy.optimize import minimize
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from asvsim.errors import MappingError
from asvsim.mapping.effects import Effects

#: Fewest samples a GP fit accepts.
MIN_SAMPLES = 10
#: Median of a chi-square variable with one degree of freedom (robust noise initialisation).
CHI2_1_MEDIAN = 0.454936
#: Elements of one kernel block during prediction (bounds memory to about 32 MB).
CHUNK_ELEMENTS = 4_000_000
#: Consecutive samples taken together in the hyperparameter subsample.
HYPER_CHUNK = 2
#: Length scales tried before the gradient search.
N_LENGTH_CANDIDATES = 8
#: A second gradient search starts only from a candidate this close (nats) to the best.
SECOND_START_NATS = 5.0
#: Bounds on the standardised signal and noise variances (data variance = 1).
SIGNAL_VAR_BOUNDS = (1e-4, 1e3)
NOISE_VAR_BOUNDS = (1e-6, 10.0)
#: Diagonal jitter relative to the signal variance.
JITTER = 1e-10
#: Kernel correlations below this are exactly zero (avoids subnormal arithmetic).
KERNEL_FLOOR = 1e-150
#: Iterations of one gradient search.
MAX_ITER = 60
#: Two components must differ in length scale by at least this factor.
MIN_SCALE_RATIO = 2.0
#: Smallest share of the signal variance a kept second component may have.
MIN_COMPONENT_FRACTION = 1e-3
#: Random-effect variances (standardised units): start of the search and bounds.
EFFECT_VAR_INIT = 0.1
EFFECT_VAR_BOUNDS = (1e-6, 10.0)
#: Tiles: most thinned samples of the one global solve for the effect coefficients.
EFFECT_SOLVE_MAX = 3000


def blas_threads(n: int | None) -> contextlib.AbstractContextManager:
    """Limit BLAS to ``n`` threads inside a ``with`` block (no-op when None or when
    threadpoolctl is missing). On shared 2-core machines a 2-thread OpenBLAS Cholesky of
    a ~1000 x 1000 matrix ran 5-20x slower than a 1-thread one, so the GP uses 1."""
    if not n:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        return contextlib.nullcontext()
    return threadpool_limits(limits=int(n), user_api="blas")


def _check_xy(xy: ArrayLike, name: str = "xy") -> NDArray:
    a = np.asarray(xy, float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise MappingError(f"{name} must have shape (n, 2) (easting_m, northing_m), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise MappingError(f"{name} has {int((~np.isfinite(a)).any(1).sum())} non-finite position(s)")
    return a


def check_samples(xy: ArrayLike, values: ArrayLike, min_samples: int) -> tuple[NDArray, NDArray]:
    """Validate training samples: shapes, finiteness, count and spatial spread.

    Raises
    ------
    MappingError
        With a one-line message naming the problem.
    """
    a = _check_xy(xy)
    v = np.asarray(values, float).ravel()
    if v.shape[0] != a.shape[0]:
        raise MappingError(f"{a.shape[0]} positions but {v.shape[0]} values")
    if not np.all(np.isfinite(v)):
        raise MappingError(f"values have {int((~np.isfinite(v)).sum())} non-finite entries; drop them first")
    if v.size < min_samples:
        raise MappingError(f"a map needs at least {min_samples} samples, got {v.size}")
    if np.ptp(a, axis=0).max() <= 0.0:
        raise MappingError("all samples sit at one position; a map needs spatial spread")
    return a, v


def thin_by_cells(
    xy: NDArray, values: NDArray, cell_m: float, extra: NDArray | None = None
) -> tuple[NDArray, ...]:
    """Average samples inside square cells of side ``cell_m``.

    With ``extra`` (n, p) columns (a random-effects design), their cell means are returned
    fourth: for a model linear in them the cell average stays exact.

    Returns
    -------
    xy_c : ndarray (k, 2)
        Centroid of the samples of each occupied cell.
    values_c : ndarray (k,)
        Their mean value.
    count : ndarray (k,)
        Samples per cell.
    """
    if not cell_m or cell_m <= 0:
        out = (xy, values, np.ones(len(values)))
        return out if extra is None else (*out, extra)
    key = np.floor((xy - xy.min(0)) / cell_m).astype(np.int64)
    _u, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    k = cnt.size
    sx = np.bincount(inv, xy[:, 0], k)
    sy = np.bincount(inv, xy[:, 1], k)
    sv = np.bincount(inv, values, k)
    out = (np.column_stack([sx / cnt, sy / cnt]), sv / cnt, cnt.astype(float))
    if extra is None:
        return out
    he = np.column_stack([np.bincount(inv, extra[:, j], k) for j in range(extra.shape[1])])
    return (*out, he.reshape(k, extra.shape[1]) / cnt[:, None])


class KernelFamily(NamedTuple):
    """A correlation family: ``corr(sqdist, ell)`` (unit variance) and ``dlogell(k, sqdist,
    ell)``, the derivative of a component ``k = s2 corr`` with respect to ``log ell`` written
    through ``k`` itself (no second exponential per likelihood evaluation)."""

    corr: Callable[[NDArray, float], NDArray]
    dlogell: Callable[[NDArray, NDArray, float], NDArray]


def _se_corr(d2: NDArray, ell: float) -> NDArray:
    return np.exp(-0.5 / ell**2 * d2)


def _se_dlogell(k: NDArray, d2: NDArray, ell: float) -> NDArray:
    return k * (d2 * (1.0 / ell**2))


def _m32_corr(d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(3.0 * d2) / ell
    return (1.0 + a) * np.exp(-a)


def _m32_dlogell(k: NDArray, d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(3.0 * d2) / ell
    return k * (a * a / (1.0 + a))


def _m52_corr(d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(5.0 * d2) / ell
    return (1.0 + a + a * a / 3.0) * np.exp(-a)


def _m52_dlogell(k: NDArray, d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(5.0 * d2) / ell
    a2 = a * a / 3.0
    return k * (a2 * (1.0 + a) / (1.0 + a + a2))


#: The correlation families by name: SE ``exp(-d^2 / (2 ell^2))`` (derivative ``k d^2 / ell^2``);
#: Matern 3/2 ``(1 + a) e^-a`` (``k a^2 / (1 + a)``); Matern 5/2 ``(1 + a + a^2/3) e^-a``
#: (``k (a^2/3)(1 + a) / (1 + a + a^2/3)``), with ``a = sqrt(3 or 5) d / ell``.
KERNEL_FAMILIES: dict[str, KernelFamily] = {
    "se": KernelFamily(_se_corr, _se_dlogell),
    "matern32": KernelFamily(_m32_corr, _m32_dlogell),
    "matern52": KernelFamily(_m52_corr, _m52_dlogell),
}
KERNELS = tuple(KERNEL_FAMILIES)
#: Families compared by marginal likelihood when the kernel is "auto" (and a length scale or
#: signal std is learned; otherwise "auto" is ``AUTO_FALLBACK``).
AUTO_KERNELS = ("se", "matern32")
AUTO_FALLBACK = "se"


def _corr(sqdist: NDArray, ell: float, kind: str) -> NDArray:
    """Unit-variance correlation of one component at squared distances ``sqdist``."""
    return KERNEL_FAMILIES[kind].corr(sqdist, ell)


def _dk_dlogell(k: NDArray, sqdist: NDArray, ell: float, kind: str) -> NDArray:
    """Derivative with respect to ``log ell`` of a component ``k = s2 corr(d; ell)`` (from
    :func:`_component`), through ``k`` itself (see :data:`KERNEL_FAMILIES`)."""
    return KERNEL_FAMILIES[kind].dlogell(k, sqdist, ell)


def _component(sqdist: NDArray, s2: float, ell: float, kind: str = "se") -> NDArray:
    """One kernel component ``s2 * corr(d)``; values below ``KERNEL_FLOOR`` are set to zero
    so no subnormal numbers reach BLAS (they slow a Cholesky down a hundredfold)."""
    k = _corr(sqdist, ell, kind)
    k[k < KERNEL_FLOOR] = 0.0
    k *= s2
    return k


def _kernel(sqdist: NDArray, s2s: tuple[float, ...], ells: tuple[float, ...], kind: str = "se") -> NDArray:
    """Sum of components ``sum_k s2s[k] corr_kind(d; ells[k])`` (exactly :func:`_component` for one)."""
    k = _component(sqdist, s2s[0], ells[0], kind)
    for s2, ell in zip(s2s[1:], ells[1:], strict=True):
        k += _component(sqdist, s2, ell, kind)
    return k


def _effects_cov(H: NDArray | None, col_var: NDArray | None) -> NDArray | float:
    """Covariance ``H diag(col_var) H^T`` of the random effects (0 without effects); a
    square ``col_var`` is a full coefficient covariance, ``H col_var H^T``."""
    if H is None or H.shape[1] == 0:
        return 0.0
    if np.ndim(col_var) == 2:
        return H @ col_var @ H.T
    return (H * col_var) @ H.T


def _neg_log_ml(
    theta: NDArray,
    free: NDArray,
    fixed: NDArray,
    D2: NDArray,
    y: NDArray,
    grad: bool,
    noise_w: NDArray | None = None,
    kind: str = "se",
    effects: tuple[NDArray, NDArray] | None = None,
) -> tuple[float, NDArray] | float:
    """Negative log marginal likelihood with the constant mean profiled out (GLS).

    The full parameter vector is ``(log s_1^2, log l_1, ..., log s_C^2, log l_C,
    log sigma_n^2)`` for C squared-exponential components (standardised units); theta holds
    its free entries, followed by ``log v_g`` for each variance group g of the random
    effects ``effects = (H, column_group)`` (see :class:`asvsim.mapping.effects.Effects`).
    ``noise_w`` scales the noise variance per sample (1 / count for cell averages); ``kind``
    is the correlation family (:data:`KERNELS`).
    """
    w = np.ones(y.size) if noise_w is None else noise_w
    p = fixed.copy()
    p[free] = theta
    n_groups = 0 if effects is None else int(effects[1].max()) + 1 if effects[1].size else 0
    c = (p.size - 1 - n_groups) // 2
    s2s = tuple(np.exp(p[0 : 2 * c : 2]))
    ells = tuple(np.exp(p[1 : 2 * c : 2]))
    n2 = np.exp(p[2 * c])
    ev = np.exp(p[2 * c + 1 :])
    s2_tot = float(sum(s2s))
    n = y.size
    parts = [_component(D2, s2, ell, kind) for s2, ell in zip(s2s, ells, strict=True)]
    Kf = parts[0] if c == 1 else sum(parts[1:], parts[0].copy())
    eparts = []
    if n_groups:
        H, cg = effects
        eparts = [_effects_cov(H[:, cg == g], np.full(int((cg == g).sum()), ev[g])) for g in range(n_groups)]
    K = Kf.copy()
    for E in eparts:
        K += E
    K.flat[:: n + 1] += n2 * w + JITTER * s2_tot
    try:
        L = cholesky(K, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return (1e25, np.zeros(free.sum())) if grad else 1e25
    one = np.ones(n)
    k1 = cho_solve((L, True), one, check_finite=False)
    ky = cho_solve((L, True), y, check_finite=False)
    mu = ky.sum() / k1.sum()
    alpha = ky - mu * k1
    nll = 0.5 * (y - mu) @ alpha + np.log(np.diag(L)).sum() + 0.5 * n * np.log(2 * np.pi)
    if not grad:
        return float(nll)
    Kinv, info = lapack.dpotri(L, lower=1)
    if info != 0:
        return 1e25, np.zeros(free.sum())
    # only the lower triangle of Kinv is filled: sum symmetric products as 2*lower - diag
    low = np.tril(Kinv)
    diag_inv = np.diag(low).copy()

    # tr(W A) for symmetric A with W = alpha alpha^T - Kinv
    #   = alpha^T A alpha - (2 sum(low * A) - sum(diag(Kinv) * diag(A)))
    def tr_w(A: NDArray) -> float:
        return alpha @ (A @ alpha) - (2.0 * np.einsum("ij,ij->", low, A) - diag_inv @ np.diag(A))

    g = []
    for A1, ell in zip(parts, ells, strict=True):
        g += [tr_w(A1), tr_w(_dk_dlogell(A1, D2, ell, kind))]
    g.append(n2 * ((alpha * alpha) @ w - diag_inv @ w))
    g += [tr_w(E) for E in eparts]
    g = -0.5 * np.array(g)
    return float(nll), g[free]


@dataclass
class _ExactGP:
    """One exact GP solve on (thinned) samples with fixed hyperparameters (internal).

    ``r`` are the values minus the prior mean. With ``estimate_shift`` the constant mean is
    re-estimated by GLS on these samples (a shift ``delta`` with variance ``mu_var``);
    otherwise ``mu_var`` is the given variance of the prior mean. Either way the predictive
    variance includes the mean's uncertainty, ``(1 - k^T K^-1 1)^2 mu_var`` (universal
    kriging with a constant trend). ``H`` (rows of the random-effects design, one per
    sample) with column prior variances ``h_var`` adds ``H diag(h_var) H^T`` to the
    covariance of the samples only: the effects are errors of the samples, not part of the
    field predicted. ``plug_H`` with ``plug_P`` instead marks fixed-design terms already
    subtracted with an estimate whose error has covariance ``plug_P`` (the tiles: the mean
    shift and the effect coefficients, estimated jointly once for the whole survey):
    the prediction is ``plug_h0^T theta + k^T K^-1 (r - plug_H theta)``, so its error
    carries ``g^T (theta_hat - theta)`` with ``g = plug_h0 - plug_H^T K^-1 k``, and the
    predictive variance gains ``g^T plug_P g`` (``plug_h0`` is the design row of the
    predicted quantity: 1 for the mean shift, 0 for the effects, which are errors of the
    samples; zeros when None).
    """

    X: NDArray
    r: NDArray
    noise_var: NDArray
    s2s: tuple[float, ...]
    ells: tuple[float, ...]
    far: float
    kind: str = "se"
    H: NDArray | None = field(default=None, repr=False)
    h_var: NDArray | None = field(default=None, repr=False)
    plug_H: NDArray | None = field(default=None, repr=False)
    plug_P: NDArray | None = field(default=None, repr=False)
    plug_h0: NDArray | None = field(default=None, repr=False)
    mu_var: float = 0.0
    n_coarse: int = 0
    estimate_shift: bool = False
    delta: float = 0.0
    alpha: NDArray = field(default=None, repr=False)
    k1: NDArray = field(default=None, repr=False)
    kh: NDArray | None = field(default=None, repr=False)
    L: NDArray | None = field(default=None, repr=False)
    tree: cKDTree | None = field(default=None, repr=False)

    @property
    def s2(self) -> float:
        """Prior variance of the field (sum of the components' variances)."""
        return float(sum(self.s2s))

    def factor(self) -> NDArray:
        K = _kernel(cdist(self.X, self.X, "sqeuclidean"), self.s2s, self.ells, self.kind)
        K += _effects_cov(self.H, self.h_var)
        K[np.diag_indices_from(K)] += self.noise_var + JITTER * self.s2
        try:
            return cholesky(K, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            raise MappingError("the GP covariance is not positive definite; try a larger noise") from None

    def fit(self, keep_factor: bool) -> _ExactGP:
        if self.X.shape[0]:
            L = self.factor()
            ky = cho_solve((L, True), self.r, check_finite=False)
            self.k1 = cho_solve((L, True), np.ones(self.r.size), check_finite=False)
            if self.estimate_shift:
                info = float(self.k1.sum())
                self.delta = float(ky.sum() / info)
                self.mu_var = 1.0 / info
            self.alpha = ky - self.delta * self.k1
            if self.plug_H is not None:
                self.kh = cho_solve((L, True), self.plug_H, check_finite=False)
            self.L = L if keep_factor else None
            self.tree = cKDTree(self.X)
        return self

    def predict(self, Xq: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        """Posterior mean (relative to the prior mean) and std at query points; the prior
        far away from every sample."""
        m = Xq.shape[0]
        mean = np.full(m, self.delta)
        h0 = None
        if self.plug_H is not None:
            h0 = np.zeros(self.plug_H.shape[1]) if self.plug_h0 is None else self.plug_h0
        prior_var = self.s2 + self.mu_var + (0.0 if h0 is None else float(h0 @ self.plug_P @ h0))
        var = np.full(m, prior_var) if return_std else None
        n = self.X.shape[0]
        if n == 0 or m == 0:
            return mean, (np.sqrt(var) if return_std else None)
        dist, _ = self.tree.query(Xq, k=1, distance_upper_bound=self.far)
        near = np.flatnonzero(np.isfinite(dist))
        L = self.L
        if return_std and L is None and near.size:
            L = self.factor()
        step = max(256, int(CHUNK_ELEMENTS // max(n, 1)))
        for a in range(0, near.size, step):
            idx = near[a : a + step]
            Ks = _kernel(cdist(Xq[idx], self.X, "sqeuclidean"), self.s2s, self.ells, self.kind)
            mean[idx] += Ks @ self.alpha
            if return_std:
                V = solve_triangular(L, Ks.T, lower=True, check_finite=False)
                trend = 1.0 - Ks @ self.k1
                var[idx] = np.maximum(self.s2 - np.einsum("ij,ij->j", V, V), 0.0) + trend**2 * self.mu_var
                if self.kh is not None:
                    a = h0 - Ks @ self.kh
                    var[idx] += np.einsum("ij,jk,ik->i", a, self.plug_P, a)
        return mean, (np.sqrt(var) if return_std else None)


def _swap_components(p: NDArray) -> NDArray:
    """Parameter vector with the two kernel components exchanged (the tail stays)."""
    return p[[2, 3, 0, 1, *range(4, p.size)]]


def _smooth_step(t: NDArray) -> NDArray:
    """C-infinity step from 0 (t <= 0) to 1 (t >= 1) with S(t) + S(1 - t) = 1."""
    t = np.clip(t, 0.0, 1.0)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        a = np.where(t > 0, np.exp(-1.0 / np.where(t > 0, t, 1.0)), 0.0)
        b = np.where(t < 1, np.exp(-1.0 / np.where(t < 1, 1.0 - t, 1.0)), 0.0)
    return a / (a + b)


def _axis_weights(x: NDArray, bounds: NDArray, i: int, h: float) -> NDArray:
    """1-D partition-of-unity weight of tile ``i`` (tiles split at interior ``bounds``)."""
    w = np.ones_like(x)
    if i > 0:
        w *= _smooth_step((x - (bounds[i - 1] - h)) / (2 * h))
    if i < len(bounds):
        w *= 1.0 - _smooth_step((x - (bounds[i] - h)) / (2 * h))
    return w


class GPGridder:
    """Gaussian-process gridder (SE or Matern kernel, optional random effects, plus noise).

    Parameters
    ----------
    length_scale_m, signal_std_nT : float, sequence of floats, or None
        Fix the length scale(s) (metres) or signal std(s) (units of the values: nT for F
        maps, degrees for D/I maps); None learns them. A scalar fixes a one-component model
        (whatever ``components`` says); a sequence of two fixes the two components, given
        as (short-scale, long-scale) (fixed length scales are sorted; fixed signal stds
        keep their order and pair with the learned length scales started short, long).
    noise_std_nT : float or None
        Fix the white-noise std (units of the values); None learns it. When all are given
        no optimisation runs.
    components : {1, 2}
        Components of the kernel (one correlation family, see ``kernel``). 1 is the single-scale model. 2
        (default) adds a second component with a longer length scale; it is kept only when
        it raises the log marginal likelihood of the hyperparameter subsample by more than
        the BIC penalty of its two extra parameters, ``ln(n_hyper_used)`` nats (and when
        ``select_components``), else the fit is the one-component one.
    select_components : bool
        Apply that test; False always keeps two learned components.
    optimize : bool
        Learn the free hyperparameters by maximum marginal likelihood; if False the free
        ones keep their data-driven initial values.
    mean : float or None
        Fixed prior mean; None estimates it by generalised least squares.
    n_hyper : int
        Largest subsample used for hyperparameter learning (chunks of consecutive samples
        drawn at random, so close pairs that identify the noise are kept).
    n_starts : int
        Gradient searches started from the best length-scale candidates.
    thin_cell_fraction : float or None
        Thinning cell side as a fraction of the length scale; None or 0 disables thinning.
    min_thin_cell_m : float
        Smallest thinning cell (metres); ``build_map`` sets half the grid resolution.
    scheme : {"auto", "exact", "tiles"}
        "exact" solves exactly up to ``max_exact`` thinned samples (tiles above: the cap is
        never exceeded); "tiles" always tiles; "auto" (default) tiles when there are more
        than ``tile_max_samples`` samples and the tiles actually split them (largest tile
        at most half of all samples), which is far cheaper to predict when the survey
        spans many length scales, and solves exactly otherwise.
    max_exact : int
        Largest thinned sample count ever solved in one exact system.
    tile_max_samples : int
        Cap on the samples of one tile's exact solve.
    blend_length_scales, margin_length_scales : float
        Blend half width and fine training margin of the tiles, in units of the shortest
        length scale ``l_1``; with two components the coarse margin reaches
        ``margin_length_scales * l_2``.
    std_margin_length_scales : float
        Tiles only: the predictive std uses the tile's fine samples within this many
        ``l_1`` of its support (a conservative bound, see ``_std_gp``); the mean uses all.
    far_length_scales : float
        Query points farther than this many longest length scales from every sample get
        the prior (mean ``mu``, std ``sqrt(sum s_k^2)``) without a solve.
    coarse_cell_fraction : float
        Two components, tiles only: cell side of the coarse margin averages, as a fraction
        of ``l_2``.
    kernel : {"auto", "se", "matern32", "matern52"}
        Correlation family of the kernel components. "auto" (default) fits the
        one-component model with each of :data:`AUTO_KERNELS` and keeps the family of the
        higher log marginal likelihood, **only when the kernel is learned** (``optimize`` and
        a length scale or signal std left free); when both are fixed (one component or two)
        or ``optimize`` is False, "auto" means :data:`AUTO_FALLBACK` ("se"). ``kernel_``
        records the family used.
    effect_std_nT : sequence of float or None
        Fix the prior std of each random-effects group (one per group of the ``effects``
        given to ``fit``, in the units of the values: nT for F maps, **degrees** for D and I
        maps); None learns them.
    blas_threads : int or None
        BLAS threads during fit and predict (see :func:`blas_threads`); None leaves the
        library default.
    rng : numpy.random.Generator, int or None
        Randomness of the subsamples; None is a fixed seed (0), for reproducible maps.

    Attributes
    ----------
    n_components_ : int
        Components of the fitted kernel (1 or 2).
    length_scales_m_, signal_stds_nT_ : list of float
        Each component's length scale (metres) and signal std (units of the values),
        sorted by length scale.
    length_scale_m_ : float
        The dominant component's length scale (the one with the larger signal variance).
    signal_std_nT_ : float
        The combined prior std of the field, ``sqrt(sum s_k^2)``.
    noise_std_nT_, mean_ : float
        White-noise std and the GLS prior mean (units of the values).
    kernel_ : str
        Correlation family used ("se", "matern32" or "matern52").
    effect_stds_nT_ : dict of str to float
        Learned (or fixed) prior std of each random-effects group, in the units of the
        values (nT for F maps, degrees for D and I maps despite the name); empty without
        effects.
    log_marginal_likelihood_, log_marginal_likelihood_refined_ : float
        Of the hyperparameter subsample and of the refinement's cell averages.
    scheme_, n_train_, n_tiles_, n_capped_tiles_, thin_cell_m_, fit_time_s_
        Solve scheme, thinned sample count, tiles, capped tiles, thinning cell (m), time.
    """

    def __init__(
        self,
        length_scale_m: float | tuple[float, float] | None = None,
        signal_std_nT: float | tuple[float, float] | None = None,
        noise_std_nT: float | None = None,
        *,
        components: int = 2,
        select_components: bool = True,
        optimize: bool = True,
        mean: float | None = None,
        n_hyper: int = 1000,
        n_starts: int = 2,
        thin_cell_fraction: float | None = 0.2,
        min_thin_cell_m: float = 0.0,
        scheme: str = "auto",
        max_exact: int = 8000,
        tile_max_samples: int = 1500,
        blend_length_scales: float = 1.0,
        margin_length_scales: float = 2.5,
        std_margin_length_scales: float = 1.5,
        far_length_scales: float = 6.0,
        coarse_cell_fraction: float = 0.2,
        kernel: str = "auto",
        effect_std_nT: tuple[float, ...] | None = None,
        blas_threads: int | None = 1,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        self.length_scale_m = length_scale_m
        self.signal_std_nT = signal_std_nT
        self.noise_std_nT = noise_std_nT
        self.components = components
        self.select_components = select_components
        self.optimize = optimize
        self.mean = mean
        self.n_hyper = n_hyper
        self.n_starts = n_starts
        self.thin_cell_fraction = thin_cell_fraction
        self.min_thin_cell_m = min_thin_cell_m
        self.scheme = scheme
        self.max_exact = max_exact
        self.tile_max_samples = tile_max_samples
        self.blend_length_scales = blend_length_scales
        self.margin_length_scales = margin_length_scales
        self.std_margin_length_scales = std_margin_length_scales
        self.far_length_scales = far_length_scales
        self.coarse_cell_fraction = coarse_cell_fraction
        self.kernel = kernel
        self.effect_std_nT = effect_std_nT
        self.blas_threads = blas_threads
        self.rng = rng

    _PARAMS = (
        "length_scale_m",
        "signal_std_nT",
        "noise_std_nT",
        "components",
        "select_components",
        "optimize",
        "mean",
        "n_hyper",
        "n_starts",
        "thin_cell_fraction",
        "min_thin_cell_m",
        "scheme",
        "max_exact",
        "tile_max_samples",
        "blend_length_scales",
        "margin_length_scales",
        "std_margin_length_scales",
        "far_length_scales",
        "coarse_cell_fraction",
        "kernel",
        "effect_std_nT",
        "blas_threads",
        "rng",
    )

    def get_params(self) -> dict:
        """Constructor parameters (cheap, scikit-learn style)."""
        return {k: getattr(self, k) for k in self._PARAMS}

    def frozen(self) -> GPGridder:
        """An unfitted copy with the learned hyperparameters and mean fixed (for CV)."""
        p = self.get_params()
        one = len(self.length_scales_m_) == 1
        p.update(
            length_scale_m=self.length_scale_m_ if one else tuple(self.length_scales_m_),
            signal_std_nT=self.signal_std_nT_ if one else tuple(self.signal_stds_nT_),
            components=len(self.length_scales_m_),
            noise_std_nT=self.noise_std_nT_,
            mean=self.mean_,
            optimize=False,
            effect_std_nT=tuple(self.effect_stds_nT_.values()) if self.effect_stds_nT_ else None,
            kernel=self.kernel_,
        )
        return GPGridder(**p)

    # ------------------------------------------------------------------ learning
    def _rng(self) -> np.random.Generator:
        return (
            self.rng
            if isinstance(self.rng, np.random.Generator)
            else np.random.default_rng(0 if self.rng is None else self.rng)
        )

    def _hyper_subset(self, n: int, rng: np.random.Generator) -> NDArray:
        if n <= self.n_hyper:
            return np.arange(n)
        n_chunks = int(np.ceil(self.n_hyper / HYPER_CHUNK))
        starts = rng.choice(n // HYPER_CHUNK, size=min(n_chunks, n // HYPER_CHUNK), replace=False)
        idx = (starts[:, None] * HYPER_CHUNK + np.arange(HYPER_CHUNK)).ravel()
        return np.sort(idx[idx < n])[: self.n_hyper]

    def _fixed_components(self) -> tuple[int, NDArray | None, NDArray | None]:
        """Number of components implied by the constructor and the fixed values (or None)."""
        if self.components not in (1, 2):
            raise MappingError(f"GPGridder components must be 1 or 2, got {self.components!r}")
        given = {}
        for name in ("length_scale_m", "signal_std_nT"):
            v = getattr(self, name)
            if v is not None:
                a = np.atleast_1d(np.asarray(v, float))
                if a.ndim != 1 or a.size not in (1, 2) or not np.all(np.isfinite(a) & (a > 0)):
                    raise MappingError(f"GPGridder {name} must be one or two positive numbers, got {v!r}")
                given[name] = a
        sizes = {a.size for a in given.values()}
        if len(sizes) > 1:
            raise MappingError(
                "GPGridder length_scale_m and signal_std_nT must give the same number of components"
            )
        c = sizes.pop() if sizes else int(self.components)
        if c == 2 and "length_scale_m" in given:
            given["length_scale_m"] = np.sort(given["length_scale_m"])
        return c, given.get("length_scale_m"), given.get("signal_std_nT")

    def _search(self, starts: list, free: NDArray, bounds: list, D2: NDArray, y: NDArray, w=None) -> NDArray:
        """L-BFGS-B from each start; the best parameter vector."""
        bnds = [b for b, f in zip(bounds, free, strict=True) if f]
        best, best_val = starts[0].copy(), np.inf
        for p0 in starts:
            res = minimize(
                _neg_log_ml,
                p0[free],
                args=(free, p0, D2, y, True, w, self.kernel_, self._E_cur),
                jac=True,
                method="L-BFGS-B",
                bounds=bnds,
                options={"maxiter": MAX_ITER},
            )
            if res.fun < best_val:
                best_val = res.fun
                best = p0.copy()
                best[free] = res.x
        return best

    def _learn(self, X: NDArray, y: NDArray, rng: np.random.Generator) -> None:
        n = y.size
        n_comp, ell_fix, sig_fix = self._fixed_components()
        sub = self._hyper_subset(n, rng)
        Xs, ys = X[sub], y[sub]
        extent = float(np.hypot(*np.ptp(X, axis=0)))
        # data-driven initial values (standardised units, data variance 1)
        d_nn, j_nn = cKDTree(X).query(X, k=2)
        dy2 = (y - y[j_nn[:, 1]]) ** 2
        n2_0 = float(np.clip(0.5 * np.median(dy2) / CHI2_1_MEDIAN, 2 * NOISE_VAR_BOUNDS[0], 0.5))
        s2_0 = float(max(1.0 - n2_0, 0.1))
        spacing = float(np.median(d_nn[:, 1]))
        ell_lo = max(spacing, extent * 1e-3, 1e-6)
        ell_hi = max(extent, 2 * ell_lo)
        scale = self._scale
        noise_p = (
            np.log(n2_0)
            if self.noise_std_nT is None
            else np.log(max((self.noise_std_nT / scale) ** 2, NOISE_VAR_BOUNDS[0]))
        )
        D2 = cdist(Xs, Xs, "sqeuclidean")
        ys_c = ys.copy()
        self._E_cur = None if self._H is None else (self._H[sub], self._effects.groups)
        tail, tail_free, tail_b = self._effect_tail()
        self._ell_bounds = (ell_lo, 10 * ell_hi)
        b_s, b_l, b_n = np.log(SIGNAL_VAR_BOUNDS), np.log([ell_lo, 10 * ell_hi]), np.log(NOISE_VAR_BOUNDS)
        free_n = self.noise_std_nT is None
        kinds = self._candidate_kernels(ell_fix, sig_fix)
        if n_comp == 1 or ell_fix is None or sig_fix is None or not self.optimize:
            # the one-component model (also the start of the two-component search); with
            # kernel "auto" per family, the family of the highest marginal likelihood is kept
            fits = []
            for kind in kinds:
                self.kernel_ = kind
                fixed = np.array(
                    [
                        np.log(s2_0 if sig_fix is None or n_comp == 2 else (sig_fix[0] / scale) ** 2),
                        np.log(np.sqrt(ell_lo * ell_hi) if ell_fix is None or n_comp == 2 else ell_fix[0]),
                        noise_p,
                        *tail,
                    ]
                )
                free = np.array(
                    [sig_fix is None or n_comp == 2, ell_fix is None or n_comp == 2, free_n, *tail_free]
                )
                best = fixed.copy()
                if self.optimize and free.any():
                    starts = [fixed.copy()]
                    if free[1]:
                        cands = np.geomspace(ell_lo, ell_hi, N_LENGTH_CANDIDATES)
                        vals = []
                        for c in cands:
                            p = fixed.copy()
                            p[1] = np.log(c)
                            vals.append(self._nll(p, D2, ys_c))
                        order = np.argsort(vals)
                        chosen = [order[0]]
                        for k in order[1:]:
                            if len(chosen) >= self.n_starts:
                                break
                            close = vals[k] - vals[order[0]] < SECOND_START_NATS
                            if close and all(abs(int(k) - int(c)) >= 2 for c in chosen):
                                chosen.append(k)
                        starts = []
                        for k in chosen:
                            p = fixed.copy()
                            p[1] = np.log(cands[k])
                            starts.append(p)
                    best = self._search(starts, free, [b_s, b_l, b_n, *tail_b], D2, ys_c)
                fits.append((self._nll(best, D2, ys_c), kind, best))
            _v, self.kernel_, best = min(fits, key=lambda t: t[0])
        else:
            self.kernel_ = kinds[0]  # both components fixed: one candidate (see above)
        if n_comp == 2:
            best1 = best if (ell_fix is None or sig_fix is None or not self.optimize) else None
            best = self._learn_two(best1, ell_fix, sig_fix, noise_p, s2_0, (ell_lo, ell_hi), D2, ys_c)
            if best1 is not None and best.size == 3 + tail.size:
                n_comp = 1
        nll = self._nll(best, D2, ys_c)
        self._set_params(best)
        # GLS mean on the subsample
        K = _kernel(D2, self._s2s, self._ells, self.kernel_) + np.eye(ys.size) * (
            self._n2 + JITTER * sum(self._s2s)
        )
        K += self._effects_cov(sub)
        L = cholesky(K, lower=True, check_finite=False)
        k1 = cho_solve((L, True), np.ones(ys.size), check_finite=False)
        mu = float(k1 @ ys / k1.sum())
        self._mu_var = 0.0 if self.mean is not None else float(1.0 / k1.sum())
        self.noise_std_nT_ = float(np.sqrt(self._n2) * scale)
        self.mean_ = float(mu * scale + self._offset) if self.mean is None else float(self.mean)
        self.log_marginal_likelihood_ = float(-nll - ys.size * np.log(scale))
        self.n_hyper_used_ = int(ys.size)

    def _candidate_kernels(self, ell_fix: NDArray | None, sig_fix: NDArray | None) -> tuple[str, ...]:
        """Correlation families to fit: the given one, or with ``kernel="auto"`` the
        :data:`AUTO_KERNELS` when the kernel itself is learned (``optimize`` and a length
        scale or signal std left free), else :data:`AUTO_FALLBACK`. Comparing families
        with every kernel hyperparameter fixed would let the likelihood reinterpret values
        the user gave in one family's units."""
        if self.kernel != "auto":
            return (self.kernel,)
        learned = self.optimize and (ell_fix is None or sig_fix is None)
        return AUTO_KERNELS if learned else (AUTO_FALLBACK,)

    def _learn_two(self, best1, ell_fix, sig_fix, noise_p, s2_0, ell_range, D2, y) -> NDArray:
        """Two-component hyperparameters: started from the one-component fit ``best1`` paired
        with candidate second length scales (a factor >= ``MIN_SCALE_RATIO`` away), kept
        only when they beat ``best1`` by the BIC penalty. With fixed values (``best1`` None)
        the free ones start from data-driven defaults."""
        scale = self._scale
        ell_lo, ell_hi = ell_range
        tail, tail_free, tail_b = self._effect_tail()
        free = np.array(
            [
                sig_fix is None,
                ell_fix is None,
                sig_fix is None,
                ell_fix is None,
                self.noise_std_nT is None,
                *tail_free,
            ]
        )
        b_s, b_l = np.log(SIGNAL_VAR_BOUNDS), np.log([ell_lo, 10 * ell_hi])
        bounds = [b_s, b_l, b_s, b_l, np.log(NOISE_VAR_BOUNDS), *tail_b]
        if best1 is None or not self.optimize:
            s2 = (sig_fix / scale) ** 2 if sig_fix is not None else np.full(2, 0.5 * s2_0)
            ells = ell_fix if ell_fix is not None else np.array([ell_lo, np.sqrt(ell_lo * ell_hi)])
            p = np.array([np.log(s2[0]), np.log(ells[0]), np.log(s2[1]), np.log(ells[1]), noise_p, *tail])
            if self.optimize and free.any():
                p = self._search([p], free, bounds, D2, y)
            return p
        s2_1, ell_1, n2_1 = np.exp(best1[:3])
        tail = best1[3:]
        cands = np.geomspace(ell_lo, ell_hi, N_LENGTH_CANDIDATES)
        starts, vals = [], []
        for c in cands:
            if max(c, ell_1) < MIN_SCALE_RATIO * min(c, ell_1):
                continue
            la, lb = sorted((c, ell_1))
            p = np.concatenate([np.log([0.5 * s2_1, la, 0.5 * s2_1, lb, n2_1]), tail])
            if sig_fix is not None:  # fixed signal stds, learned length scales
                p[[0, 2]] = 2 * np.log(sig_fix / scale)
            starts.append(p)
            vals.append(self._nll(p, D2, y))
        if not starts:
            return best1
        vals = np.asarray(vals)
        order = [k for k in np.argsort(vals) if vals[k] - vals.min() < SECOND_START_NATS][
            : max(1, self.n_starts)
        ]
        p2 = self._search([starts[k] for k in order], free, bounds, D2, y)
        if p2[1] > p2[3] and sig_fix is None:  # fixed stds keep their given order
            p2 = _swap_components(p2)
        if not self.select_components or sig_fix is not None:
            return p2
        nll1 = self._nll(best1, D2, y)
        nll2 = self._nll(p2, D2, y)
        distinct = p2[3] - p2[1] >= np.log(MIN_SCALE_RATIO) and min(p2[0], p2[2]) > np.log(
            MIN_COMPONENT_FRACTION * (np.exp(p2[0]) + np.exp(p2[2]))
        )
        return p2 if distinct and nll1 - nll2 > np.log(y.size) else best1

    def _nll(self, p: NDArray, D2: NDArray, y: NDArray, w: NDArray | None = None) -> float:
        """Negative log marginal likelihood at the full parameter vector ``p``."""
        return _neg_log_ml(np.zeros(0), np.zeros(p.size, bool), p, D2, y, False, w, self.kernel_, self._E_cur)

    def _effect_tail(self) -> tuple[NDArray, list, list]:
        """Initial log variances, free flags and bounds of the random-effect groups."""
        G = 0 if self._effects is None else self._effects.n_groups
        if self.effect_std_nT is not None:
            fixed = np.atleast_1d(np.asarray(self.effect_std_nT, float))
            if fixed.size != G or not np.all(np.isfinite(fixed) & (fixed > 0)):
                raise MappingError(f"GPGridder effect_std_nT must be {G} positive numbers, got {fixed}")
            v = np.maximum((fixed / self._scale) ** 2, EFFECT_VAR_BOUNDS[0])
            return np.log(v), [False] * G, [np.log(EFFECT_VAR_BOUNDS)] * G
        return np.full(G, np.log(EFFECT_VAR_INIT)), [True] * G, [np.log(EFFECT_VAR_BOUNDS)] * G

    def _effects_cov(self, idx: NDArray | None = None, H: NDArray | None = None) -> NDArray | float:
        """Covariance of the random effects of samples ``idx`` (or of design rows ``H``)."""
        if self._effects is None:
            return 0.0
        H = self._H[idx] if H is None else H
        return _effects_cov(H, self._h_var)

    def _set_params(self, p: NDArray) -> None:
        """Store the standardised parameter vector and the learned attributes in data units."""
        G = 0 if self._effects is None else self._effects.n_groups
        c = (p.size - 1 - G) // 2
        self._p = p.copy()
        self._s2s = tuple(float(v) for v in np.exp(p[0 : 2 * c : 2]))
        self._ells = tuple(float(v) for v in np.exp(p[1 : 2 * c : 2]))
        self._n2 = float(np.exp(p[2 * c]))
        ev = np.exp(p[2 * c + 1 :])
        self._h_var = None if self._effects is None else ev[self._effects.groups]
        self.effect_stds_nT_ = (
            {}
            if self._effects is None
            else {k: float(np.sqrt(v) * self._scale) for k, v in zip(self._effects.names, ev, strict=True)}
        )
        self.length_scales_m_ = list(self._ells)
        self.signal_stds_nT_ = [float(np.sqrt(v) * self._scale) for v in self._s2s]
        dom = int(np.argmax(self._s2s))
        self.length_scale_m_ = self._ells[dom]
        self.signal_std_nT_ = float(np.sqrt(sum(self._s2s)) * self._scale)
        self.n_components_ = c

    def _refine(
        self, Xt: NDArray, yt: NDArray, cnt: NDArray, Ht: NDArray | None, rng: np.random.Generator
    ) -> None:
        """Second stage: re-learn the signal variances and length scales on the cell averages
        (which cover the whole survey) with the noise fixed from the first stage and
        variance sigma_n^2 / count."""
        idx = np.arange(yt.size)
        if idx.size > self.n_hyper:
            idx = np.sort(rng.choice(idx, size=self.n_hyper, replace=False))
        X, y, w = Xt[idx], yt[idx], 1.0 / cnt[idx]
        Ht = None if Ht is None else Ht[idx]
        self._E_cur = None if Ht is None else (Ht, self._effects.groups)
        D2 = cdist(X, X, "sqeuclidean")
        p0 = self._p.copy()
        _tail, tail_free, tail_b = self._effect_tail()
        c = (p0.size - 1 - len(tail_free)) // 2
        _n, ell_fix, sig_fix = self._fixed_components()
        free = np.array([sig_fix is None, ell_fix is None] * c + [False] + tail_free)
        b = [np.log(SIGNAL_VAR_BOUNDS), (np.log(self._ell_bounds[0]), np.log(self._ell_bounds[1]))] * c
        b += [np.log(NOISE_VAR_BOUNDS), *tail_b]
        res = minimize(
            _neg_log_ml,
            p0[free],
            args=(free, p0, D2, y, True, w, self.kernel_, self._E_cur),
            jac=True,
            method="L-BFGS-B",
            bounds=[bb for bb, f in zip(b, free, strict=True) if f],
            options={"maxiter": MAX_ITER},
        )
        p = p0.copy()
        p[free] = res.x
        if c == 2 and p[1] > p[3] and sig_fix is None:
            p = _swap_components(p)
        self._set_params(p)
        K = _kernel(D2, self._s2s, self._ells, self.kernel_)
        K += self._effects_cov(H=Ht) if Ht is not None else 0.0
        K.flat[:: y.size + 1] += self._n2 * w + JITTER * sum(self._s2s)
        k1 = cho_solve((cholesky(K, lower=True, check_finite=False), True), np.ones(y.size))
        if self.mean is None:
            self.mean_ = float(k1 @ y / k1.sum() * self._scale + self._offset)
            self._mu_var = float(1.0 / k1.sum())
        self.log_marginal_likelihood_refined_ = float(-res.fun - y.size * np.log(self._scale))

    # ------------------------------------------------------------------ fitting
    def fit(self, xy: ArrayLike, values: ArrayLike, effects: Effects | None = None) -> GPGridder:
        """Learn hyperparameters and condition the GP on samples.

        Parameters
        ----------
        xy : array_like, shape (n, 2)
            Sample positions (easting_m, northing_m) in metres.
        values : array_like, shape (n,)
            Sample values (nT for F or the anomaly; degrees for D, I).
        effects : Effects or None
            Random effects of correlated sample errors (one design row per sample, e.g.
            :func:`asvsim.mapping.effects.heading_effects`); their variances are learned
            with the kernel and they enter the covariance of the samples only, so the
            predictions are of the field without them and the predictive std includes
            their uncertainty.

        Returns
        -------
        self
        """
        with blas_threads(self.blas_threads):
            return self._fit(xy, values, effects)

    def _fit(self, xy: ArrayLike, values: ArrayLike, effects: Effects | None = None) -> GPGridder:
        t0 = time.perf_counter()
        xy, v = check_samples(xy, values, MIN_SAMPLES)
        if self.kernel not in (*KERNELS, "auto"):
            raise MappingError(
                f"GPGridder kernel must be auto or one of {', '.join(KERNELS)}, got {self.kernel!r}"
            )
        if effects is not None and effects.design.shape[0] != v.size:
            raise MappingError(f"effects have {effects.design.shape[0]} rows for {v.size} samples")
        self._effects = effects if effects is not None and effects.n_groups else None
        self._H = None if self._effects is None else self._effects.design
        rng = self._rng()
        self.origin_ = xy.mean(0)
        X = xy - self.origin_
        self._offset = float(np.median(v))
        sd = float(np.std(v))
        self._scale = sd if sd > 0 else 1.0
        y = (v - self._offset) / self._scale
        self._learn(X, y, rng)
        mu_s = (self.mean_ - self._offset) / self._scale
        cell = max((self.thin_cell_fraction or 0.0) * min(self._ells), self.min_thin_cell_m or 0.0)
        if self._H is None:
            Xt, yt, cnt = thin_by_cells(X, y, cell)
            Ht = None
        else:
            Xt, yt, cnt, Ht = thin_by_cells(X, y, cell, self._H)
        learn_fx = self.signal_std_nT is None or self.length_scale_m is None
        learn_fx |= self._H is not None and self.effect_std_nT is None
        if self.optimize and cnt.max() > 1 and learn_fx:
            # (the thinning cell stays the one of the first stage's shortest scale)
            self._refine(Xt, yt, cnt, Ht, rng)
            mu_s = (self.mean_ - self._offset) / self._scale
        self.thin_cell_m_ = float(cell)
        self.n_samples_ = int(v.size)
        self.n_train_ = int(yt.size)
        noise = self._n2 / cnt
        far = self.far_length_scales * max(self._ells)
        if self.scheme not in ("auto", "exact", "tiles"):
            raise MappingError(f"GPGridder scheme must be auto, exact or tiles, got {self.scheme!r}")
        layout = None
        if (
            self.scheme == "tiles"
            or yt.size > self.max_exact
            or (self.scheme == "auto" and yt.size > self.tile_max_samples)
        ):
            layout = self._tile_layout(Xt)
            if (
                self.scheme == "auto"
                and yt.size <= self.max_exact
                and max(map(len, layout[3])) > 0.5 * yt.size
            ):
                layout = None
        if layout is None:
            self.scheme_ = "exact"
            self.n_tiles_ = 1
            self.n_capped_tiles_ = 0
            gp = _ExactGP(
                Xt,
                yt - mu_s,
                noise,
                self._s2s,
                self._ells,
                far,
                kind=self.kernel_,
                H=Ht,
                h_var=self._h_var,
                mu_var=self._mu_var,
                estimate_shift=self.mean is None,
            ).fit(keep_factor=True)
            # the GLS mean on all (thinned) samples replaces the subsample's estimate
            self.mean_ += gp.delta * self._scale
            gp.r = gp.r - gp.delta
            gp.delta = 0.0
            self._gps = [gp]
            self._layout = None
        else:
            self.scheme_ = "tiles"
            r = yt - mu_s
            plug = None
            if Ht is not None:
                # one global estimate of the mean shift and the effects together, subtracted
                # everywhere (estimated per tile, the unobservable common constant would
                # differ from tile to tile); their joint error covariance enters each tile's
                # predictive variance
                F = Ht if self.mean is not None else np.column_stack([np.ones(r.size), Ht])
                theta, P = self._global_effects(Xt, r, noise, F, rng)
                r = r - F @ theta
                h0 = np.zeros(F.shape[1])
                if self.mean is None:
                    h0[0] = 1.0
                    self.mean_ += float(theta[0]) * self._scale
                plug = (F, P, h0)
            self._fit_tiles(Xt, r, noise, far, rng, layout, plug)
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def _tile_layout(self, X: NDArray) -> tuple:
        lo, hi = X.min(0), X.max(0)
        span = np.maximum(hi - lo, 1e-3 * max(float(np.ptp(X, axis=0).max()), 1e-6))
        margin = self.margin_length_scales * min(self._ells)
        cap = int(self.tile_max_samples)
        n_tiles = max(1.0, X.shape[0] / (0.5 * cap))
        for _ in range(40):
            nx = max(1, int(np.ceil(np.sqrt(n_tiles * span[0] / span[1]))))
            ny = max(1, int(np.ceil(n_tiles / nx)))
            nt = np.array([nx, ny])
            T = span / nt
            h = np.minimum(self.blend_length_scales * min(self._ells), 0.45 * T)
            bounds = [lo[a] + T[a] * np.arange(1, nt[a]) for a in range(2)]
            tiles = self._tile_sets(X, bounds, nt, h, margin)
            counts = [t.size for t in tiles]
            split = nt > 1
            if max(counts) <= cap or (split.any() and T[split].min() < margin):
                break
            n_tiles *= 1.4
        return bounds, nt, h, tiles, T

    def _global_effects(
        self, X: NDArray, r: NDArray, noise: NDArray, F: NDArray, rng: np.random.Generator
    ) -> tuple[NDArray, NDArray]:
        """Joint posterior mean and covariance of the fixed-design coefficients ``theta``:
        the mean shift (flat prior) when ``F`` has one more column than the effects design,
        and the effect coefficients (prior ``N(0, B)``, ``B = diag(h_var)``), from at most
        ``EFFECT_SOLVE_MAX`` thinned samples drawn at random over the whole survey
        (standardised units). With ``K`` the covariance of the field plus noise and ``W^-1``
        the prior precision (0 for the shift, ``B^-1`` for the effects):
        ``P = (F^T K^-1 F + W^-1)^-1`` and ``theta = P F^T K^-1 r``."""
        idx = np.arange(r.size)
        if idx.size > EFFECT_SOLVE_MAX:
            idx = np.sort(rng.choice(idx, size=EFFECT_SOLVE_MAX, replace=False))
        Fs = F[idx]
        K = _kernel(cdist(X[idx], X[idx], "sqeuclidean"), self._s2s, self._ells, self.kernel_)
        K[np.diag_indices_from(K)] += noise[idx] + JITTER * sum(self._s2s)
        L = cholesky(K, lower=True, check_finite=False)
        KF = cho_solve((L, True), np.column_stack([r[idx], Fs]), check_finite=False)
        prior_prec = np.zeros(F.shape[1])
        prior_prec[F.shape[1] - self._h_var.size :] = 1.0 / self._h_var
        A = Fs.T @ KF[:, 1:] + np.diag(prior_prec)
        P = np.linalg.inv(0.5 * (A + A.T))
        theta = P @ (Fs.T @ KF[:, 0])
        return theta, 0.5 * (P + P.T)

    def _fit_tiles(
        self,
        X: NDArray,
        r: NDArray,
        noise: NDArray,
        far: float,
        rng,
        layout,
        plug: tuple[NDArray, NDArray, NDArray] | None = None,
    ) -> None:
        """Fit one exact GP per tile; ``plug = (F, P, h0)`` are the design, joint error
        covariance and query design row of the terms already subtracted from ``r`` (see
        :class:`_ExactGP`); with them the tiles' own mean variance is not added again."""
        bounds, nt, h, tiles, T = layout
        H = None if plug is None else plug[0]
        cap = int(self.tile_max_samples)
        gps, n_capped = [], 0
        n_cols = 0 if H is None else H.shape[1]
        for k, idx in enumerate(tiles):
            j, i = divmod(k, int(nt[0]))
            Xc, rc, nc, Hc = np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros((0, n_cols))
            if len(self._ells) > 1:
                Xc, rc, nc, Hc = self._coarse_ring(X, r, noise, idx, bounds, i, j, h, cap, H)
            if idx.size + rc.size > cap:
                # keep the samples nearest the tile's support (the far margin goes first)
                idx = idx[self._nearest_support(X[idx], bounds, i, j, h, cap - rc.size, rng)]
                n_capped += 1
            gps.append(
                _ExactGP(
                    np.vstack([X[idx], Xc]),
                    np.concatenate([r[idx], rc]),
                    np.concatenate([noise[idx], nc]),
                    self._s2s,
                    self._ells,
                    far,
                    kind=self.kernel_,
                    plug_H=None if H is None else np.vstack([H[idx], Hc]),
                    plug_P=None if plug is None else plug[1],
                    plug_h0=None if plug is None else plug[2],
                    mu_var=self._mu_var if plug is None or self.mean is not None else 0.0,
                    n_coarse=rc.size,
                ).fit(keep_factor=False)
            )
        self._gps = gps
        self._layout = (bounds, nt, h)
        self.n_tiles_ = int(nt.prod())
        self.n_capped_tiles_ = n_capped
        self.tile_size_m_ = (float(T[0]), float(T[1]))

    def _nearest_support(self, P: NDArray, bounds, i: int, j: int, h, n_keep: int, rng) -> NDArray:
        """Sorted indices of the ``n_keep`` points of P nearest the support of tile (i, j)."""
        xlo, xhi = self._support(bounds, 0, i, h, 0.0)
        ylo, yhi = self._support(bounds, 1, j, h, 0.0)
        dx = np.maximum(np.maximum(xlo - P[:, 0], P[:, 0] - xhi), 0.0)
        dy = np.maximum(np.maximum(ylo - P[:, 1], P[:, 1] - yhi), 0.0)
        d = np.hypot(dx, dy) + 1e-9 * rng.random(len(P))
        return np.sort(np.argsort(d)[: max(int(n_keep), 0)])

    def _coarse_ring(self, X, r, noise, idx, bounds, i, j, h, cap, H=None) -> tuple[NDArray, ...]:
        """Samples of the long-scale margin of tile (i, j), averaged into coarse cells.

        The samples within ``margin_length_scales * l2`` of the tile's support but outside
        its fine set ``idx`` inform it only through the long component, which is smooth at
        the scale of a cell of side ``coarse_cell_fraction * l2``: their count-weighted
        averages (noise variance ``1 / sum(1 / noise_i)``) stand in for them. As point
        observations they keep the full short-component variance, which overstates the
        uncertainty of an average, so the approximation errs on the cautious side. The cell
        grows until at most half of ``cap`` averages remain. Rows of the random-effects
        design ``H`` are averaged with the same weights (returned fourth).
        """
        pad = self.margin_length_scales * max(self._ells)
        xlo, xhi = self._support(bounds, 0, i, h, pad)
        ylo, yhi = self._support(bounds, 1, j, h, pad)
        m = (X[:, 0] >= xlo) & (X[:, 0] <= xhi) & (X[:, 1] >= ylo) & (X[:, 1] <= yhi)
        m[idx] = False
        n_cols = 0 if H is None else H.shape[1]
        if not m.any():
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros((0, n_cols))
        P, v, wgt = X[m], r[m], 1.0 / noise[m]
        cell = max((self.coarse_cell_fraction or 0.0) * max(self._ells), self.thin_cell_m_)
        lo = X.min(0)
        for _ in range(40):
            key = np.floor((P - lo) / cell).astype(np.int64)
            _u, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
            if cnt.size <= 0.5 * cap:
                break
            cell *= 1.25
        inv = inv.ravel()
        k = cnt.size
        sw = np.bincount(inv, wgt, k)
        xc = (
            np.column_stack([np.bincount(inv, wgt * P[:, 0], k), np.bincount(inv, wgt * P[:, 1], k)])
            / sw[:, None]
        )
        Hc = np.zeros((k, n_cols))
        for col in range(n_cols):
            Hc[:, col] = np.bincount(inv, wgt * H[m, col], k) / sw
        return xc, np.bincount(inv, wgt * v, k) / sw, 1.0 / sw, Hc

    @staticmethod
    def _support(bounds, a: int, i: int, h: float, pad: float) -> tuple[float, float]:
        b = bounds[a]
        left = -np.inf if i == 0 else b[i - 1] - h[a] - pad
        right = np.inf if i == len(b) else b[i] + h[a] + pad
        return left, right

    def _tile_sets(self, X, bounds, nt, h, margin) -> list[NDArray]:
        out = []
        for j in range(nt[1]):
            ylo, yhi = self._support(bounds, 1, j, h, margin)
            for i in range(nt[0]):
                xlo, xhi = self._support(bounds, 0, i, h, margin)
                m = (X[:, 0] >= xlo) & (X[:, 0] <= xhi) & (X[:, 1] >= ylo) & (X[:, 1] <= yhi)
                out.append(np.flatnonzero(m))
        return out

    # ------------------------------------------------------------------ prediction
    def predict(self, xy: ArrayLike, return_std: bool = False) -> NDArray | tuple[NDArray, NDArray]:
        """Posterior mean (and std) of the noise-free field at query points.

        Parameters
        ----------
        xy : array_like, shape (m, 2)
            Query positions in metres, same frame as in ``fit``.
        return_std : bool
            Also return the posterior standard deviation (units of the values).

        Returns
        -------
        mean : ndarray (m,)
        std : ndarray (m,), only when ``return_std``
        """
        if not hasattr(self, "_gps"):
            raise MappingError("GPGridder.predict called before fit")
        with blas_threads(self.blas_threads):
            return self._predict(xy, return_std)

    def _predict(self, xy: ArrayLike, return_std: bool):
        Xq = _check_xy(xy) - self.origin_
        mu_s = (self.mean_ - self._offset) / self._scale
        if self._layout is None:
            m, s = self._gps[0].predict(Xq, return_std)
            var = s**2 if return_std else None
        else:
            m, var = self._predict_tiles(Xq, return_std)
        mean = (m + mu_s) * self._scale + self._offset
        if return_std:
            return mean, np.sqrt(var) * self._scale
        return mean

    def _std_gp(self, gp: _ExactGP, bounds, i: int, j: int, h) -> _ExactGP:
        """The tile's GP on its samples within ``std_margin_length_scales`` of the support:
        conditioning on fewer samples never lowers the posterior variance, so the std
        from it is conservative, and it is much cheaper than the full tile's."""
        pad = self.std_margin_length_scales * min(self._ells)
        if pad >= self.margin_length_scales * min(self._ells) or gp.X.shape[0] == 0:
            return _ExactGP(
                gp.X, gp.r, gp.noise_var, gp.s2s, gp.ells, gp.far, gp.kind, gp.H, gp.h_var,
                gp.plug_H, gp.plug_P, gp.plug_h0, mu_var=gp.mu_var,
            ).fit(True)  # fmt: skip
        xlo, xhi = self._support(bounds, 0, i, h, pad)
        ylo, yhi = self._support(bounds, 1, j, h, pad)
        X = gp.X
        m = (X[:, 0] >= xlo) & (X[:, 0] <= xhi) & (X[:, 1] >= ylo) & (X[:, 1] <= yhi)
        if gp.n_coarse:
            m[-gp.n_coarse :] = True  # the long-scale averages stay
        H = None if gp.H is None else gp.H[m]
        pH = None if gp.plug_H is None else gp.plug_H[m]
        return _ExactGP(
            X[m], gp.r[m], gp.noise_var[m], gp.s2s, gp.ells, gp.far, gp.kind, H, gp.h_var,
            pH, gp.plug_P, gp.plug_h0, mu_var=gp.mu_var,
        ).fit(True)  # fmt: skip

    def _predict_tiles(self, Xq: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        bounds, nt, h = self._layout
        sw = np.zeros(len(Xq))
        swm = np.zeros(len(Xq))
        swv = np.zeros(len(Xq)) if return_std else None
        k = 0
        for j in range(nt[1]):
            ylo, yhi = self._support(bounds, 1, j, h, 0.0)
            for i in range(nt[0]):
                xlo, xhi = self._support(bounds, 0, i, h, 0.0)
                gp = self._gps[k]
                k += 1
                sel = np.flatnonzero(
                    (Xq[:, 0] > xlo) & (Xq[:, 0] < xhi) & (Xq[:, 1] > ylo) & (Xq[:, 1] < yhi)
                )
                if sel.size == 0:
                    continue
                w = _axis_weights(Xq[sel, 0], bounds[0], i, h[0]) * _axis_weights(
                    Xq[sel, 1], bounds[1], j, h[1]
                )
                m, _s = gp.predict(Xq[sel], False)
                if return_std:
                    s = self._std_gp(gp, bounds, i, j, h).predict(Xq[sel], True)[1]
                sw[sel] += w
                swm[sel] += w * m
                if return_std:
                    swv[sel] += w * (s**2 + m**2)
        sw = np.where(sw > 0, sw, 1.0)
        mean = swm / sw
        var = np.maximum(swv / sw - mean**2, 0.0) if return_std else None
        return mean, var

    def to_dict(self) -> dict:
        """Learned hyperparameters and the solve scheme, JSON-ready."""
        keys = (
            "length_scale_m_",
            "signal_std_nT_",
            "n_components_",
            "kernel_",
            "effect_stds_nT_",
            "length_scales_m_",
            "signal_stds_nT_",
            "noise_std_nT_",
            "mean_",
            "log_marginal_likelihood_",
            "log_marginal_likelihood_refined_",
            "n_hyper_used_",
            "n_samples_",
            "n_train_",
            "thin_cell_m_",
            "scheme_",
            "n_tiles_",
            "n_capped_tiles_",
            "fit_time_s_",
        )
        out = {"method": "gp"}
        out.update({k.rstrip("_"): getattr(self, k) for k in keys if hasattr(self, k)})
        return out
