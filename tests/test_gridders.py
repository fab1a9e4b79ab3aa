"""Every gridder of asvsim.mapping.GRIDDERS as a scikit-learn / verde estimator: clone,
get/set_params, not-fitted errors, parameter checks at the start of fit, verde's tuple
coordinates, grid(), score() and the shared effects= mechanism."""

from __future__ import annotations

import time

import numpy as np
import pytest
import xarray as xr
from sklearn.base import clone

from asvsim.errors import AsvsimError, MappingError, NotFittedError
from asvsim.mapping import GRIDDERS, BaseGridder
from asvsim.mapping.effects import heading_effects
from asvsim.mapping.grid import course_over_ground_deg, distance_to_track
from asvsim.mapping.synthetic import lawnmower, random_bumps

#: Small, fast settings per gridder (the GP: one SE component, a fixed seed).
FAST = {"gp": {"rng": 0, "components": 1, "kernel": "se"}, "linear": {}, "spline": {"rng": 0}}
#: A bad parameter per gridder that has parameters: (kwargs, name in the message).
BAD = [
    ("gp", {"kernel": "rbf"}, "kernel"),
    ("gp", {"components": 3}, "components"),
    ("gp", {"scheme": "fast"}, "scheme"),
    ("gp", {"n_hyper": 0}, "n_hyper"),
    ("gp", {"noise_std_nT": -1.0}, "noise_std_nT"),
    ("gp", {"far_length_scales": 0.0}, "far_length_scales"),
    ("gp", {"rng": "seed"}, "rng"),
    ("spline", {"smoothing": -1.0}, "smoothing"),
    ("spline", {"neighbors": 0}, "neighbors"),
]


def smooth(e, n):
    return 20.0 * np.sin(e / 40.0) * np.cos(n / 55.0) + 0.05 * e


def scattered(n=300, seed=0, noise=0.0):
    rng = np.random.default_rng(seed)
    e, n_ = rng.uniform(0, 200, n), rng.uniform(0, 150, n)
    return (e, n_), smooth(e, n_) + noise * rng.standard_normal(n)


@pytest.fixture(scope="module")
def fitted():
    coords, data = scattered()
    return {name: cls(**FAST[name]).fit(coords, data) for name, cls in GRIDDERS.items()}


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_clone_gives_an_equal_unfitted_estimator(name, fitted):
    cls = GRIDDERS[name]
    assert issubclass(cls, BaseGridder)
    g = cls()
    c = clone(g)
    assert type(c) is cls and c is not g
    assert c.get_params() == g.get_params()
    # a clone of a fitted gridder has the parameters but nothing learned
    f = fitted[name]
    c = clone(f)
    assert c.get_params(deep=False).keys() == f.get_params(deep=False).keys()
    assert not [k for k in vars(c) if k.endswith("_")]
    with pytest.raises(NotFittedError):
        c.predict((np.zeros(3), np.zeros(3)))
    # __init__ stored the arguments unchanged and nothing else
    assert set(vars(cls(**FAST[name]))) == set(cls()._param_names())


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_get_set_params_round_trip(name):
    g = GRIDDERS[name](**FAST[name])
    p = g.get_params()
    assert g.set_params(**p) is g and g.get_params() == p
    if p:
        key = sorted(p)[0]
        value = 123 if key != "kernel" else "se"
        g.set_params(**{key: value})
        assert g.get_params()[key] == value
    with pytest.raises(AsvsimError, match="unknown parameter 'no_such'"):
        g.set_params(no_such=1)
    assert repr(g).startswith(type(g).__name__ + "(")


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_use_before_fit_raises_not_fitted(name):
    g = GRIDDERS[name]()
    for call in (
        lambda: g.predict(np.zeros((2, 2))),
        lambda: g.grid(spacing=1.0),
        lambda: g.score(np.zeros((2, 2)), [0, 0]),
    ):
        with pytest.raises(NotFittedError) as info:
            call()
        assert isinstance(info.value, ValueError) and isinstance(info.value, AttributeError)


@pytest.mark.parametrize(("name", "kw", "param"), BAD)
def test_bad_params_raise_at_the_start_of_fit(name, kw, param, monkeypatch):
    cls = GRIDDERS[name]
    g = cls(**kw)  # the constructor accepts anything

    def work(*_a, **_k):
        raise AssertionError("fit started working before checking its parameters")

    monkeypatch.setattr(cls, "_fit", work)
    # a big data set: were it gridded, this would take long; the check comes first, even
    # before the data are looked at (they have NaNs)
    xy = np.random.default_rng(0).uniform(0, 1000, (200_000, 2))
    y = np.full(len(xy), np.nan)
    t0 = time.perf_counter()
    with pytest.raises(MappingError, match=param) as info:
        g.fit(xy, y)
    assert time.perf_counter() - t0 < 0.5
    assert "\n" not in str(info.value)


def test_fewest_samples():
    coords, data = scattered(9)
    with pytest.raises(MappingError, match="at least 10 samples"):
        GRIDDERS["gp"]().fit(coords, data)
    with pytest.raises(MappingError, match="at least 3 samples"):
        GRIDDERS["linear"]().fit(np.array([[0.0, 0.0], [1.0, 1.0]]), [1.0, 2.0])


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_uniform_weights_change_nothing(name):
    coords, data = scattered(200, seed=3, noise=0.5)
    q = (np.linspace(20, 180, 9), np.linspace(20, 130, 9))
    m0, s0 = GRIDDERS[name](**FAST[name]).fit(coords, data).predict(q, return_std=True)
    m1, s1 = GRIDDERS[name](**FAST[name]).fit(coords, data, np.full(200, 3.0)).predict(q, return_std=True)
    np.testing.assert_allclose(m1, m0, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(s1, s0, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("name", "kw"), [("gp", FAST["gp"]), ("spline", {"smoothing": 1e-3, "rng": 0})])
def test_weights_discount_bad_samples(name, kw):
    rng = np.random.default_rng(4)
    (e, n), data = scattered(400, seed=4, noise=0.3)
    bad = rng.choice(400, 30, replace=False)
    data[bad] += rng.choice([-1.0, 1.0], 30) * 40.0
    w = np.ones(400)
    w[bad] = 1e-4
    (qe, qn), truth = scattered(300, seed=6)
    inside = (qe > 20) & (qe < 180) & (qn > 15) & (qn < 135)
    q, truth = (qe[inside], qn[inside]), truth[inside]

    def rmse(g):
        return float(np.sqrt(np.mean((g.predict(q) - truth) ** 2)))

    plain = rmse(GRIDDERS[name](**kw).fit((e, n), data))
    weighted = rmse(GRIDDERS[name](**kw).fit((e, n), data, weights=w))
    assert weighted < 0.3 * plain, (weighted, plain)


def test_linear_weights_weight_coincident_samples():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0], [5.0, 5.0], [5.0, 5.0]])
    v = np.array([0.0, 0.0, 0.0, 0.0, 4.0, 8.0])
    g = GRIDDERS["linear"]().fit(xy, v, weights=[1, 1, 1, 1, 3, 1])
    assert g.predict(np.array([[5.0, 5.0]]))[0] == pytest.approx(5.0)


def test_bad_weights_are_refused():
    coords, data = scattered(50)
    g = GRIDDERS["linear"]()
    for w in (np.ones(49), -np.ones(50), np.full(50, np.nan)):
        with pytest.raises(MappingError, match="weights"):
            g.fit(coords, data, w)
    eff = heading_effects(np.zeros(50), np.zeros(50))
    with pytest.raises(MappingError, match="effects= by keyword"):
        g.fit(coords, data, eff)


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_tuple_and_array_coordinates_agree(name):
    (e, n), data = scattered(250, seed=1)
    a = GRIDDERS[name](**FAST[name]).fit((e, n), data)
    b = GRIDDERS[name](**FAST[name]).fit(np.column_stack([e, n]), data)
    E, N = np.meshgrid(np.linspace(20, 180, 7), np.linspace(10, 140, 5))
    ma, sa = a.predict((E, N), return_std=True)
    assert ma.shape == E.shape and sa.shape == E.shape
    mb, sb = b.predict(np.column_stack([E.ravel(), N.ravel()]), return_std=True)
    assert mb.shape == (E.size,)
    np.testing.assert_array_equal(ma.ravel(), mb)
    np.testing.assert_array_equal(sa.ravel(), sb)
    np.testing.assert_array_equal(a.predict((E, N)), ma)
    if name != "gp":
        assert np.all(np.isnan(sa))
    else:
        assert np.all(sa > 0)
    with pytest.raises(MappingError, match="tuple"):
        a.predict(np.stack([E.ravel(), N.ravel()]))  # (2, m): not (m, 2)


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_grid_is_a_dataset_on_the_region(name, fitted):
    g = fitted[name]
    ds = g.grid(region=(10.0, 190.0, 20.0, 140.0), spacing=10.0)
    assert isinstance(ds, xr.Dataset)
    assert ds["value"].dims == ("northing_m", "easting_m")
    np.testing.assert_allclose(ds.easting_m, np.arange(10.0, 190.1, 10.0))
    np.testing.assert_allclose(ds.northing_m, np.arange(20.0, 140.1, 10.0))
    assert ds.easting_m.attrs["units"] == "m"
    E, N = np.meshgrid(ds.easting_m.values, ds.northing_m.values)
    m, s = g.predict((E, N), return_std=True)
    np.testing.assert_array_equal(ds["value"].values, m)
    np.testing.assert_array_equal(ds["value_std"].values, s)
    # default region: the fitted samples' bounding box; shape instead of spacing
    d2 = g.grid(shape=(4, 6), data_name="anomaly_nT")
    w, e, s_, n = g.region_
    np.testing.assert_allclose(d2.easting_m[[0, -1]], [w, e])
    np.testing.assert_allclose(d2.northing_m[[0, -1]], [s_, n])
    assert d2["anomaly_nT"].shape == (4, 6) and "anomaly_nT_std" in d2
    with pytest.raises(MappingError, match="exactly one"):
        g.grid(spacing=5.0, shape=(3, 3))


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_score_is_r2(name, fitted):
    g = fitted[name]
    (e, n), _ = scattered(200, seed=5)
    inside = (e > 20) & (e < 180) & (n > 15) & (n < 135)
    e, n = e[inside], n[inside]
    assert g.score((e, n), smooth(e, n)) > 0.99
    assert g.score(np.column_stack([e, n]), smooth(e, n), weights=np.ones(e.size)) == pytest.approx(
        g.score((e, n), smooth(e, n))
    )
    # fitted to noise, scored on independent noise: no skill
    rng = np.random.default_rng(9)
    coords, _ = scattered(300, seed=2)
    noisy = GRIDDERS[name](**FAST[name]).fit(coords, rng.standard_normal(300))
    assert noisy.score((e, n), rng.standard_normal(e.size)) < 0.5


def two_track_survey(seed=0):
    """North-south lines (track 0) and east-west lines (track 1) over a smooth field, each
    track with its own constant and first and second heading harmonics (as in
    test_mapping_effects, sampled every 4 m)."""
    rng = np.random.default_rng(seed)
    field = random_bumps(rng, (-50, 250, -50, 250), n_bumps=14, amplitude_nT=25.0, width_m=(20.0, 45.0))
    a, _ = lawnmower(200, 200, 25, 4.0)
    xy = np.vstack([a, a[:, ::-1]])
    track = np.repeat([0, 1], len(a))
    heading = course_over_ground_deg(xy, track)
    eff = heading_effects(heading, track)
    err = eff.design @ rng.normal(0.0, 6.0, eff.design.shape[1])
    y = field(xy) + err + 0.3 * rng.standard_normal(len(xy))
    gx, gy = np.meshgrid(np.arange(0, 201, 5.0), np.arange(0, 201, 5.0))
    q = np.column_stack([gx.ravel(), gy.ravel()])
    q = q[distance_to_track(q, xy) <= 12.5]
    return xy, y, eff, q, field(q), err


@pytest.mark.parametrize(
    ("name", "as_matrix"),
    [(name, False) for name in sorted(GRIDDERS)]
    + [pytest.param("gp", True, marks=pytest.mark.slow), ("linear", True), ("spline", True)],
)
def test_effects_improve_every_gridder(name, as_matrix):
    """An Effects (the GP: three variance groups) or the bare design matrix (one group)."""
    xy, y, eff, q, truth, err = two_track_survey()
    effects = eff.design if as_matrix else eff

    def rmse(g):
        e = g.predict(q) - truth
        e = e[np.isfinite(e)]
        return float(np.sqrt(np.mean((e - e.mean()) ** 2)))  # up to the unobservable level

    plain = rmse(GRIDDERS[name](**FAST[name]).fit(xy, y))
    g = GRIDDERS[name](**FAST[name]).fit(xy, y, effects=effects)
    with_effects = rmse(g)
    assert with_effects < 0.4 * plain, (with_effects, plain)
    assert with_effects < 0.3 * np.std(err)
    if name != "gp":
        assert g.effects_coef_.shape == (eff.design.shape[1],)
    # the same call without effects rows for every sample is refused
    with pytest.raises(MappingError, match="rows"):
        GRIDDERS[name](**FAST[name]).fit(xy[:-1], y[:-1], effects=effects)
