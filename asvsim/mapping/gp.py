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

Module layout: the kernels are in :mod:`asvsim.mapping.kernels`, one exact solve in
:mod:`asvsim.mapping.gp_exact`, the marginal-likelihood search in
:mod:`asvsim.mapping.gp_hyper`, the tiles in :mod:`asvsim.mapping.gp_tiles`; this module
holds the estimator :class:`GPGridder` and re-exports the names other modules import from it.
"""

from __future__ import annotations

import contextlib
import numbers
import time

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import MappingError
from asvsim.mapping.base import (
    BaseGridder,
    _check_xy,
    check_samples,
    param_choice,
    param_number,
    thin_by_cells,
)
from asvsim.mapping.effects import Effects
from asvsim.mapping.gp_exact import _ExactGP
from asvsim.mapping.gp_hyper import HyperparameterSearch, _neg_log_ml
from asvsim.mapping.gp_tiles import TiledSolve
from asvsim.mapping.kernels import AUTO_FALLBACK, AUTO_KERNELS, KERNEL_FAMILIES, KERNELS, _corr, _kernel

#: Names other modules import from here (the pieces now live in the modules named above).
__all__ = [
    "AUTO_FALLBACK",
    "AUTO_KERNELS",
    "KERNELS",
    "KERNEL_FAMILIES",
    "MIN_SAMPLES",
    "GPGridder",
    "_check_xy",
    "_corr",
    "_kernel",
    "_neg_log_ml",
    "blas_threads",
    "check_samples",
    "thin_by_cells",
]

#: Fewest samples a GP fit accepts.
MIN_SAMPLES = 10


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


class GPGridder(HyperparameterSearch, TiledSolve, BaseGridder):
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
        Randomness of the subsamples; None is a fixed seed (0), for reproducible maps
        (the Generator is made in ``fit``).

    Notes
    -----
    The interface is :class:`~asvsim.mapping.base.BaseGridder`'s: ``fit(coordinates, data,
    weights=None, effects=None)``, ``predict(coordinates, return_std=False)``, ``grid``,
    ``score``. The parameters are checked at the start of ``fit``. ``effects`` (an
    :class:`~asvsim.mapping.effects.Effects`, e.g. from
    :func:`~asvsim.mapping.effects.heading_effects`, or an (n, p) design matrix, one
    variance group) are random effects of correlated sample errors: their variances are
    learned with the kernel and they enter the covariance of the samples only, so the
    predictions are of the field without them and the predictive std includes their
    uncertainty. ``weights`` scale the noise variance of each sample by ``1 / w`` (weights
    of mean 1: ``noise_std_nT_`` is the noise of a sample of average weight).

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
    region_ : tuple of float
        (west, east, south, north) of the fitted samples, metres: ``grid``'s default region.
    """

    _min_samples = MIN_SAMPLES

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

    def frozen(self) -> GPGridder:
        """An unfitted copy with the learned hyperparameters and mean fixed (for CV)."""
        p = self.get_params(deep=False)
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

    def _rng(self) -> np.random.Generator:
        return (
            self.rng
            if isinstance(self.rng, np.random.Generator)
            else np.random.default_rng(0 if self.rng is None else self.rng)
        )

    # ------------------------------------------------------------------ fitting
    def _validate_params(self) -> None:
        """One-line :class:`MappingError` naming a bad constructor parameter (before any work)."""
        o = "GPGridder"
        param_choice(o, "components", self.components, (1, 2))
        self._fixed_components()  # the fixed length scales / signal stds
        param_choice(o, "kernel", self.kernel, ("auto", *KERNELS))
        param_choice(o, "scheme", self.scheme, ("auto", "exact", "tiles"))
        for name in ("select_components", "optimize"):
            param_choice(o, name, getattr(self, name), (True, False))
        if self.noise_std_nT is not None:
            param_number(o, "noise_std_nT", self.noise_std_nT, 0.0, lo_open=True)
        if self.mean is not None:
            param_number(o, "mean", self.mean)
        for name, lo in (("n_hyper", 10), ("n_starts", 1), ("max_exact", 1), ("tile_max_samples", 10)):
            param_number(o, name, getattr(self, name), lo, integer=True)
        for name in ("thin_cell_fraction", "min_thin_cell_m", "coarse_cell_fraction"):
            if getattr(self, name) is not None:
                param_number(o, name, getattr(self, name), 0.0)
        for name in ("blend_length_scales", "far_length_scales"):
            param_number(o, name, getattr(self, name), 0.0, lo_open=True)
        for name in ("margin_length_scales", "std_margin_length_scales"):
            param_number(o, name, getattr(self, name), 0.0)
        if self.effect_std_nT is not None:
            a = np.atleast_1d(np.asarray(self.effect_std_nT, float))
            if a.ndim != 1 or not np.all(np.isfinite(a) & (a > 0)):
                raise MappingError(f"{o}: effect_std_nT={self.effect_std_nT!r} must be positive numbers")
        if self.blas_threads is not None:
            param_number(o, "blas_threads", self.blas_threads, 1, integer=True)
        r = self.rng
        if r is not None and (
            isinstance(r, bool) or not isinstance(r, (np.random.Generator, numbers.Integral))
        ):
            raise MappingError(f"{o}: rng={r!r} must be None, an integer seed or a numpy Generator")

    def _fitted_attribute(self) -> str:
        return "fit_time_s_"

    def _fit(self, xy: NDArray, v: NDArray, effects: Effects | None, weights: NDArray | None) -> None:
        """Learn hyperparameters and condition the GP on the samples (see :meth:`fit`)."""
        with blas_threads(self.blas_threads):
            self._fit_gp(xy, v, effects, weights)

    def _fit_gp(self, xy: NDArray, v: NDArray, effects: Effects | None, weights: NDArray | None) -> None:
        t0 = time.perf_counter()
        self._w = weights
        self._effects = effects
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
        # with weights, cnt is the cells' sum of weights: the noise variance is n2 / cnt
        if self._H is None:
            Xt, yt, cnt = thin_by_cells(X, y, cell, weights=weights)
            Ht = None
        else:
            Xt, yt, cnt, Ht = thin_by_cells(X, y, cell, self._H, weights=weights)
        learn_fx = self.signal_std_nT is None or self.length_scale_m is None
        learn_fx |= self._H is not None and self.effect_std_nT is None
        if self.optimize and yt.size < v.size and learn_fx:
            # (the thinning cell stays the one of the first stage's shortest scale)
            self._refine(Xt, yt, cnt, Ht, rng)
            mu_s = (self.mean_ - self._offset) / self._scale
        self.thin_cell_m_ = float(cell)
        self.n_samples_ = int(v.size)
        self.n_train_ = int(yt.size)
        noise = self._n2 / cnt
        far = self.far_length_scales * max(self._ells)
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

    # ------------------------------------------------------------------ prediction
    def _predict(self, xy: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        """Posterior mean and std (None unless ``return_std``) of the noise-free field."""
        with blas_threads(self.blas_threads):
            return self._predict_gp(xy, return_std)

    def _predict_gp(self, xy: NDArray, return_std: bool) -> tuple[NDArray, NDArray | None]:
        Xq = xy - self.origin_
        mu_s = (self.mean_ - self._offset) / self._scale
        if self._layout is None:
            m, s = self._gps[0].predict(Xq, return_std)
            var = s**2 if return_std else None
        else:
            m, var = self._predict_tiles(Xq, return_std)
        mean = (m + mu_s) * self._scale + self._offset
        return mean, (np.sqrt(var) * self._scale if return_std else None)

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
