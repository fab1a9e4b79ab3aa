"""GP kernel families (SE / Matern, chosen by marginal likelihood) and random effects for
correlated sample errors (per-track calibration heading error)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from asvsim.errors import MappingError
from asvsim.mapping import GPGridder, build_map, distance_to_track
from asvsim.mapping.effects import Effects, heading_effects
from asvsim.mapping.evaluate import Z
from asvsim.mapping.gp import KERNELS, _corr, _neg_log_ml, blas_threads, thin_by_cells
from asvsim.mapping.grid import course_over_ground_deg
from asvsim.mapping.synthetic import lawnmower, random_bumps


def draw(rng, X, ell, s, kind, jitter=1e-6):
    K = s**2 * _corr(cdist(X, X, "sqeuclidean"), ell, kind) + jitter * s**2 * np.eye(len(X))
    with blas_threads(1):
        return np.linalg.cholesky(K) @ rng.standard_normal(len(X))


@pytest.mark.parametrize("kind", KERNELS)
def test_likelihood_gradient_matches_finite_differences(kind):
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 50, (60, 2))
    y = rng.standard_normal(60)
    eff = heading_effects(rng.uniform(0, 360, 60), np.repeat([0, 1, 2], 20))
    E = (eff.design, eff.groups)
    # two components, noise, three effect groups
    p = np.log([0.6, 4.0, 0.5, 15.0, 0.05, 0.2, 0.1, 0.05])
    free = np.ones(p.size, bool)
    f0, g = _neg_log_ml(p, free, p, cdist(X, X, "sqeuclidean"), y, True, None, kind, E)
    h = 1e-6
    num = []
    for k in range(p.size):
        dp = p.copy()
        dp[k] += h
        num.append((_neg_log_ml(dp, free, dp, cdist(X, X, "sqeuclidean"), y, False, None, kind, E) - f0) / h)
    np.testing.assert_allclose(g, num, rtol=2e-4, atol=2e-4)


def test_matern_correlations_known_values():
    d2 = np.array([0.0, 4.0])
    ell = 2.0
    np.testing.assert_allclose(_corr(d2, ell, "matern32"), [1.0, (1 + np.sqrt(3)) * np.exp(-np.sqrt(3))])
    a = np.sqrt(5)
    np.testing.assert_allclose(_corr(d2, ell, "matern52"), [1.0, (1 + a + a * a / 3) * np.exp(-a)])
    np.testing.assert_allclose(_corr(d2, ell, "se"), [1.0, np.exp(-0.5)])


@pytest.mark.parametrize(("truth_kind", "ell"), [("se", 30.0), ("matern32", 30.0)])
def test_auto_kernel_picks_the_family_of_the_data(truth_kind, ell):
    rng = np.random.default_rng(7)
    X = rng.uniform(0, 300, (700, 2))
    y = draw(rng, X, ell, 10.0, truth_kind) + 0.5 * rng.standard_normal(len(X))
    g = GPGridder(thin_cell_fraction=None, components=1, rng=0).fit(X, y)
    assert g.kernel_ == truth_kind
    assert g.length_scale_m_ == pytest.approx(ell, rel=0.35)
    assert g.frozen().kernel == truth_kind


@pytest.mark.slow
def test_matern_coverage_on_data_from_the_prior_is_nominal():
    covs = []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        xy, _ = lawnmower(240, 240, 20, 2.0)
        gx, gy = np.meshgrid(np.arange(0, 241, 10.0), np.arange(0, 241, 10.0))
        q = np.column_stack([gx.ravel(), gy.ravel()])
        f = draw(rng, np.vstack([xy, q]), 25.0, 10.0, "matern32")
        y = f[: len(xy)] + 0.5 * rng.standard_normal(len(xy))
        m, sd = GPGridder(kernel="matern32", rng=0).fit(xy, y).predict(q, return_std=True)
        covs.append(np.mean(np.abs(m - f[len(xy) :]) <= Z["95"] * sd))
    assert 0.91 <= np.mean(covs) <= 0.98


def test_heading_effects_design():
    h = np.array([0.0, 90.0, 180.0, 0.0])
    e = heading_effects(h, np.array([0, 0, 1, 1]))
    assert e.names == ("constant", "heading_1", "heading_2")
    assert e.design.shape == (4, 10) and list(e.groups) == [0, 1, 1, 2, 2] * 2
    np.testing.assert_allclose(e.design[1, :5], [1, 0, 1, -1, 0], atol=1e-12)  # east: cos 0, sin 1
    np.testing.assert_allclose(e.design[1, 5:], 0.0)  # other track's columns
    np.testing.assert_allclose(e.design[2, 5:], [1, -1, 0, 1, 0], atol=1e-12)
    assert e.take([1, 2]).design.shape == (2, 10)
    with pytest.raises(MappingError):
        heading_effects(np.array([0.0, np.nan]), np.array([0, 0]))
    with pytest.raises(MappingError):
        Effects(np.zeros((3, 2)), np.array([0, 2]), ("a", "b"))


def test_thinning_averages_extra_columns():
    xy = np.array([[0.1, 0.1], [0.2, 0.3], [5.0, 5.0]])
    v = np.array([1.0, 3.0, 5.0])
    H = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]])
    _c, cv, cnt, ch = thin_by_cells(xy, v, 1.0, H)
    order = np.argsort(cv)
    np.testing.assert_allclose(cv[order], [2.0, 5.0])
    np.testing.assert_allclose(cnt[order], [2, 1])
    np.testing.assert_allclose(ch[order], [[0.5, 0.5], [2.0, 2.0]])


def test_course_over_ground_on_a_lawnmower():
    xy, line = lawnmower(100, 200, 25, 0.5)
    c = course_over_ground_deg(xy)
    mid = np.abs(xy[:, 1] - 100) < 50  # away from the turns
    north = mid & (line % 2 == 0)
    south = mid & (line % 2 == 1)
    assert np.allclose(c[north], 0.0, atol=1e-6)
    assert np.allclose(np.abs(c[south]), 180.0, atol=1e-6)


def two_track_survey(seed, sample_m=1.0):
    """North-south lines (track 0) and east-west lines (track 1) over one smooth field, each
    track with its own heading error: a constant and first and second heading harmonics;
    ``sample_m`` is the along-line sample spacing (m)."""
    rng = np.random.default_rng(seed)
    field = random_bumps(rng, (-50, 250, -50, 250), n_bumps=14, amplitude_nT=25.0, width_m=(20.0, 45.0))
    a, _ = lawnmower(200, 200, 25, sample_m)
    b, _ = lawnmower(200, 200, 25, sample_m)
    b = b[:, ::-1]  # east-west lines
    xy = np.vstack([a, b])
    track = np.repeat([0, 1], [len(a), len(b)])
    heading = course_over_ground_deg(xy, track)
    hr = np.deg2rad(heading)
    coef = rng.normal(0.0, 6.0, (2, 5))
    basis = np.column_stack([np.ones(len(xy)), np.cos(hr), np.sin(hr), np.cos(2 * hr), np.sin(2 * hr)])
    err = np.einsum("ij,ij->i", basis, coef[track])
    y = field(xy) + err + 0.3 * rng.standard_normal(len(xy))
    gx, gy = np.meshgrid(np.arange(0, 201, 4.0), np.arange(0, 201, 4.0))
    q = np.column_stack([gx.ravel(), gy.ravel()])
    q = q[distance_to_track(q, xy) <= 12.5]
    return xy, y, track, heading, q, field(q), err


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_heading_effects_recover_injected_errors_and_the_field(seed):
    # 2 m along-line sampling: the GP's cost is that of about 1,800 samples, not 3,600
    xy, y, track, heading, q, truth, err = two_track_survey(seed, sample_m=2.0)
    eff = heading_effects(heading, track)
    g = GPGridder(rng=0).fit(xy, y, effects=eff)
    m, sd = g.predict(q, return_std=True)
    plain = GPGridder(rng=0).fit(xy, y)
    m0 = plain.predict(q)
    # a common constant over all tracks is unobservable: compare up to the mean error
    e, e0 = m - truth, m0 - truth
    rmse = np.sqrt(np.mean((e - e.mean()) ** 2))
    rmse0 = np.sqrt(np.mean((e0 - e0.mean()) ** 2))
    assert rmse < 0.4 * rmse0
    assert rmse < 0.1 * np.std(err)
    # the heading errors were learned as errors (not signal) and their size is of the injected one
    assert 1.0 < g.effect_stds_nT_["heading_1"] < 20.0
    assert np.mean(np.abs(e - e.mean()) <= Z["95"] * sd) > 0.9
    # the common level of the tracks' errors is unobservable: its error is covered by the
    # map's own std (which carries the level's uncertainty), and is smaller than the level
    # error of the map that reads the heading errors as field
    assert abs(e.mean()) <= Z["95"] * np.mean(sd)
    assert abs(e.mean()) < abs(e0.mean())


@pytest.mark.slow  # ~20 s each: keeps make test within its 10-minute budget
def test_effects_with_tiles_and_frozen_copy():
    xy, y, track, heading, q, truth, _err = two_track_survey(2)
    eff = heading_effects(heading, track)
    g = GPGridder(rng=0, scheme="tiles", thin_cell_fraction=None, tile_max_samples=600).fit(
        xy, y, effects=eff
    )
    assert g.scheme_ == "tiles" and g.n_tiles_ > 2
    m = g.predict(q)
    e = m - truth
    assert np.sqrt(np.mean((e - e.mean()) ** 2)) < 1.5
    # the frozen copy (hyperparameters and mean fixed) refitted on the same data gives the
    # same map; its std is smaller, since a fixed mean has no uncertainty
    f = g.frozen().fit(xy, y, effects=eff)
    mf, sf = f.predict(q, return_std=True)
    _m, s = g.predict(q, return_std=True)
    np.testing.assert_allclose(mf, m, atol=1e-6)
    assert np.all(sf < s)
    with pytest.raises(MappingError, match="effect_std_nT"):
        GPGridder(effect_std_nT=(1.0,)).fit(xy, y, effects=eff)
    with pytest.raises(MappingError, match="rows"):
        GPGridder().fit(xy[:-1], y[:-1], effects=eff)


def test_build_map_uses_the_heading_model_for_the_gp_only():
    from asvsim.geo import UTMProjection

    # sparse along-line samples (4 m): this test checks which gridder gets the model, not accuracy
    xy, y, track, heading, _q, _t, _e = two_track_survey(3, sample_m=4.0)
    xy = xy + np.array([500000.0, 4000000.0])
    utm = UTMProjection(31, True)
    z = np.zeros(len(y))
    ds, gr = build_map(
        xy[:, 0], xy[:, 1], 50000 + y, z, z + 60.0, utm=utm, method="gp", group=track,
        heading_deg=heading, resolution_m=5.0, return_gridders=True,
    )  # fmt: skip
    assert set(gr["anomaly"].effect_stds_nT_) == {"constant", "heading_1", "heading_2"}
    lin = [
        build_map(
            xy[:, 0],
            xy[:, 1],
            50000 + y,
            z,
            z + 60.0,
            utm=utm,
            method="linear",
            group=track,
            heading_deg=h,
            resolution_m=5.0,
        )  # fmt: skip
        for h in (heading, None)
    ]
    for name in ("F_nT", "D_deg", "I_deg"):
        np.testing.assert_array_equal(lin[0][name].values, lin[1][name].values)
    assert np.isfinite(lin[0]["F_nT"].values).any()


def test_auto_kernel_with_every_kernel_hyperparameter_fixed_is_se():
    rng = np.random.default_rng(7)
    X = rng.uniform(0, 300, (700, 2))
    y = draw(rng, X, 30.0, 10.0, "matern32") + 0.5 * rng.standard_normal(len(X))
    q = rng.uniform(0, 300, (200, 2))
    # one component (noise fixed too, and noise learned), two components, optimize off
    for kw in (
        dict(length_scale_m=20.0, signal_std_nT=10.0, noise_std_nT=0.5),
        dict(length_scale_m=20.0, signal_std_nT=10.0),
        dict(length_scale_m=(8.0, 40.0), signal_std_nT=(3.0, 10.0)),
        dict(optimize=False),
    ):
        auto = GPGridder(thin_cell_fraction=None, rng=0, **kw).fit(X, y)
        se = GPGridder(thin_cell_fraction=None, rng=0, kernel="se", **kw).fit(X, y)
        assert auto.kernel_ == "se", kw
        ma, sa = auto.predict(q, return_std=True)
        ms, ss = se.predict(q, return_std=True)
        np.testing.assert_allclose(ma, ms, rtol=0, atol=1e-9)
        np.testing.assert_allclose(sa, ss, rtol=0, atol=1e-9)
    # a learned length scale with a fixed std still compares the families
    assert GPGridder(signal_std_nT=10.0, components=1, thin_cell_fraction=None, rng=0).fit(X, y).kernel_ == (
        "matern32"
    )


@pytest.mark.slow  # ~20 s each: keeps make test within its 10-minute budget
def test_tiles_and_exact_agree_on_the_std_with_effects():
    """Same hyperparameters, mean estimated: the tiles carry the joint error of the mean and
    the effect coefficients, so their std is the exact scheme's (means agree up to the
    unobservable common level)."""
    xy, y, track, heading, q, _truth, _err = two_track_survey(2)
    eff = heading_effects(heading, track)
    learned = GPGridder(rng=0, scheme="exact", thin_cell_fraction=None).fit(xy, y, effects=eff)
    out = {}
    for scheme in ("exact", "tiles"):
        g = learned.frozen()
        g.mean, g.scheme, g.tile_max_samples = None, scheme, 600
        g.fit(xy, y, effects=eff)
        assert g.scheme_ == scheme
        out[scheme] = g.predict(q, return_std=True)
    (me, se), (mt, st) = out["exact"], out["tiles"]
    ratio = st / se
    assert 0.9 < np.median(ratio) < 1.1
    assert np.all((ratio > 0.85) & (ratio < 1.15))
    d = mt - me
    assert np.sqrt(np.mean((d - d.mean()) ** 2)) < 0.1 * np.mean(se)
    assert abs(d.mean()) < np.mean(se)


def test_cross_validate_refuses_missing_effects_and_all_failed_folds():
    from asvsim.mapping import segment_lines
    from asvsim.mapping.evaluate import cross_validate

    rng = np.random.default_rng(4)
    a, _ = lawnmower(100, 100, 25, 2.0)
    xy = np.vstack([a, a[:, ::-1]])
    track = np.repeat([0, 1], len(a))
    heading = course_over_ground_deg(xy, track)
    eff = heading_effects(heading, track)
    y = np.sin(xy[:, 0] / 30.0) * 10.0 + eff.design @ rng.normal(0, 3.0, eff.design.shape[1])
    g = GPGridder(30.0, 10.0, 0.3, effect_std_nT=(3.0, 3.0, 3.0), rng=0).fit(xy, y, effects=eff)
    seg = segment_lines(xy, group=track)
    cv = cross_validate(g, xy, y, seg, 25.0, np.random.default_rng(0), effects=eff)
    assert cv["random_kfold"]["n_held_out"] == len(y) and cv["random_kfold"]["n_failed_folds"] == 0
    assert np.isfinite(cv["leave_one_line_out"]["rmse_nT"])
    with pytest.raises(MappingError, match="effects="):
        cross_validate(g, xy, y, seg, 25.0, np.random.default_rng(0))
    # effects of another shape: every fold's fit fails, which is an error, not NaN scores
    with pytest.raises(MappingError, match="every one of"):
        cross_validate(
            g, xy, y, seg, 25.0, np.random.default_rng(0), effects=heading_effects(heading, track, 1)
        )


def test_course_over_ground_does_not_mix_adjacent_files():
    # file 0 runs north along x = 0, file 1 runs east along y = 500 (far away): at the
    # boundary each file's course must stay its own
    t = np.arange(0.0, 100.0, 0.5)
    a = np.column_stack([np.zeros_like(t), t])
    b = np.column_stack([1000.0 + t, np.full_like(t, 500.0)])
    xy = np.vstack([a, b])
    group = np.repeat([0, 1], len(t))
    c = course_over_ground_deg(xy, group)
    np.testing.assert_allclose(c[group == 0], 0.0, atol=1e-6)
    np.testing.assert_allclose(c[group == 1], 90.0, atol=1e-6)
    assert course_over_ground_deg(xy[:1]).tolist() == [0.0]
