"""Tiled GP solve for large surveys: a regular grid of overlapping tiles, each an exact GP
(:class:`~asvsim.mapping.gp_exact._ExactGP`) with the shared hyperparameters on its
samples plus a margin (and coarse long-scale averages), blended by a smooth partition of
unity; with random effects one global estimate of the mean shift and the effect
coefficients.

:class:`TiledSolve` is mixed into :class:`asvsim.mapping.gp.GPGridder`; the scheme is
described in :mod:`asvsim.mapping.gp`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve, cholesky
from scipy.spatial.distance import cdist

from asvsim.mapping.gp_exact import _ExactGP
from asvsim.mapping.kernels import JITTER, _kernel

#: Tiles: most thinned samples of the one global solve for the effect coefficients.
EFFECT_SOLVE_MAX = 3000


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


class TiledSolve:
    """Tile layout, per-tile fits and blended prediction of
    :class:`~asvsim.mapping.gp.GPGridder` (a mixin: see the module doc)."""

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
