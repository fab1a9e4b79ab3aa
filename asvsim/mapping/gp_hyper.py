"""Hyperparameter learning of the GP gridder: the log marginal likelihood with its analytic
gradient, and its maximisation (data-driven starts, L-BFGS-B, the one- versus
two-component choice by BIC, the kernel family choice, the refinement on cell averages).

:class:`HyperparameterSearch` is mixed into :class:`asvsim.mapping.gp.GPGridder`; it reads
the gridder's constructor parameters and the standardisation fit sets up (``_scale``,
``_offset``, ``_effects``, ``_H``). The model is described in :mod:`asvsim.mapping.gp`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve, cholesky, lapack
from scipy.optimize import minimize
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from asvsim.errors import MappingError
from asvsim.mapping.kernels import (
    AUTO_FALLBACK,
    AUTO_KERNELS,
    JITTER,
    _component,
    _dk_dlogell,
    _effects_cov,
    _kernel,
)

#: Median of a chi-square variable with one degree of freedom (robust noise initialisation).
CHI2_1_MEDIAN = 0.454936
#: Consecutive samples taken together in the hyperparameter subsample.
HYPER_CHUNK = 2
#: Length scales tried before the gradient search.
N_LENGTH_CANDIDATES = 8
#: A second gradient search starts only from a candidate this close (nats) to the best.
SECOND_START_NATS = 5.0
#: Bounds on the standardised signal and noise variances (data variance = 1).
SIGNAL_VAR_BOUNDS = (1e-4, 1e3)
NOISE_VAR_BOUNDS = (1e-6, 10.0)
#: Iterations of one gradient search.
MAX_ITER = 60
#: Two components must differ in length scale by at least this factor.
MIN_SCALE_RATIO = 2.0
#: Smallest share of the signal variance a kept second component may have.
MIN_COMPONENT_FRACTION = 1e-3
#: Random-effect variances (standardised units): start of the search and bounds.
EFFECT_VAR_INIT = 0.1
EFFECT_VAR_BOUNDS = (1e-6, 10.0)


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


def _swap_components(p: NDArray) -> NDArray:
    """Parameter vector with the two kernel components exchanged (the tail stays)."""
    return p[[2, 3, 0, 1, *range(4, p.size)]]


class HyperparameterSearch:
    """Maximum-marginal-likelihood learning of :class:`~asvsim.mapping.gp.GPGridder`'s
    hyperparameters (a mixin: see the module doc)."""

    def _minimise(self, p0: NDArray, free: NDArray, bounds: list, D2: NDArray, y: NDArray, w):
        """L-BFGS-B on the negative log marginal likelihood over the ``free`` entries of ``p0``."""
        return minimize(
            _neg_log_ml,
            p0[free],
            args=(free, p0, D2, y, True, w, self.kernel_, self._E_cur),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": MAX_ITER},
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
        """L-BFGS-B from each start; the best parameter vector (noise scales ``w``, by
        default those of the current subsample, ``_w_cur``)."""
        w = self._w_cur if w is None else w
        bnds = [b for b, f in zip(bounds, free, strict=True) if f]
        best, best_val = starts[0].copy(), np.inf
        for p0 in starts:
            res = self._minimise(p0, free, bnds, D2, y, w)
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
        # noise variance scales of the subsample (1 / weight; None: all 1)
        self._w_cur = None if self._w is None else 1.0 / self._w[sub]
        extent = float(np.hypot(*np.ptp(X, axis=0)))
        # data-driven initial values (standardised units, data variance 1)
        d_nn, j_nn = cKDTree(X).query(X, k=2)
        dy2 = (y - y[j_nn[:, 1]]) ** 2
        if self._w is not None:  # a difference has variance n2 (1 / w_i + 1 / w_j)
            dy2 *= 2.0 / (1.0 / self._w + 1.0 / self._w[j_nn[:, 1]])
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
        if self._w_cur is not None:
            K.flat[:: ys.size + 1] += self._n2 * (self._w_cur - 1.0)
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
        """Negative log marginal likelihood at the full parameter vector ``p`` (noise scales
        ``w``, by default ``_w_cur``)."""
        w = self._w_cur if w is None else w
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
        res = self._minimise(p0, free, [bb for bb, f in zip(b, free, strict=True) if f], D2, y, w)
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
