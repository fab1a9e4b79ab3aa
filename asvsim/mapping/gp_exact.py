"""One exact GP solve with fixed hyperparameters (Cholesky), the building block of both
the exact scheme and every tile of :mod:`asvsim.mapping.gp_tiles`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from asvsim.errors import MappingError
from asvsim.mapping.kernels import JITTER, _effects_cov, _kernel

#: Elements of one kernel block during prediction (bounds memory to about 32 MB).
CHUNK_ELEMENTS = 4_000_000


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
