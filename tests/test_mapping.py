"""Tests of asvsim.mapping: georeferencing, GP and baseline gridding, products, evaluation, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import CRS
from scipy.spatial.distance import cdist

from asvsim.cli import main
from asvsim.data import write_table
from asvsim.errors import MappingError
from asvsim.geo import UTMProjection
from asvsim.mapping import (
    GRIDDERS,
    GPGridder,
    LinearGridder,
    SplineGridder,
    build_map,
    cross_validate,
    distance_to_track,
    evaluate_map,
    fdi_from_ned,
    georeference,
    grid_convergence_deg,
    median_line_spacing_m,
    read_grid,
    segment_lines,
    write_map,
)
from asvsim.mapping.evaluate import Z
from asvsim.mapping.gp import blas_threads, thin_by_cells
from asvsim.mapping.synthetic import lawnmower, random_bumps

SITE = (35.358389, 126.821583)  # jangseong lake, UTM zone 52 (central meridian 129 E)


def gp_draw(rng, X, ell, s, jitter=1e-6):
    K = s**2 * np.exp(-0.5 * cdist(X, X, "sqeuclidean") / ell**2) + jitter * s**2 * np.eye(len(X))
    with blas_threads(1):
        return np.linalg.cholesky(K) @ rng.standard_normal(len(X))


# ----------------------------------------------------------------------------- georeferencing
def test_fdi_from_known_vectors():
    b = np.array([[1.0, 0, 0], [0, 2.0, 0], [3.0, 0, 3.0], [0, -1.0, 0], [-1.0, 0, 0], [3.0, 4.0, -12.0]])
    F, D, I = fdi_from_ned(b)
    np.testing.assert_allclose(F, [1, 2, np.sqrt(18), 1, 1, 13])
    np.testing.assert_allclose(D, [0, 90, 0, -90, 180, np.degrees(np.arctan2(4, 3))])
    np.testing.assert_allclose(I, [0, 0, 45, 0, 0, -np.degrees(np.arctan2(12, 5))])


@settings(max_examples=40, deadline=None)
@given(
    lat=st.floats(-79.5, 83.5),
    lon=st.floats(-179.9, 179.9),
    de=st.floats(-2000, 2000),
    dn=st.floats(-2000, 2000),
)
def test_utm_round_trip(lat, lon, de, dn):
    e, n, utm = georeference([lat], [lon])
    lat2, lon2 = utm.inverse(e, n)
    assert abs(lat2[0] - lat) < 1e-8
    assert abs(((lon2[0] - lon + 180) % 360) - 180) < 1e-8
    # and the other way: a point a few km away maps back onto the same UTM offset
    lat3, lon3 = utm.inverse(e + de, n + dn)
    e3, n3, _ = georeference(lat3, lon3, utm)
    assert abs(e3[0] - e[0] - de) < 1e-5 and abs(n3[0] - n[0] - dn) < 1e-5


def test_zone_from_centre_and_override():
    e, n, utm = georeference([SITE[0]], [SITE[1]])
    assert (utm.zone, utm.north) == (52, True)
    e51, _n, utm51 = georeference([SITE[0]], [SITE[1]], 51)
    assert utm51.zone == 51 and abs(e51[0] - e[0]) > 1e5


def test_convergence_sign_and_known_value():
    utm = UTMProjection(52, True)
    lat, lon = SITE
    gamma = float(np.ravel(grid_convergence_deg(utm, lat, lon))[0])
    # first-order formula (lon - lon0) sin(lat); west of the central meridian it is negative
    assert gamma == pytest.approx((lon - 129.0) * np.sin(np.radians(lat)), abs=2e-3)
    assert gamma < 0
    # true north, seen in grid coordinates, points at azimuth -gamma (clockwise from grid north)
    e0, n0 = utm.forward(lat, lon)
    e1, n1 = utm.forward(lat + 1e-4, lon)
    assert np.degrees(np.arctan2(e1 - e0, n1 - n0)) == pytest.approx(-gamma, abs=1e-4)


def test_two_zone_span_maps_in_centre_zone_and_far_points_raise():
    lat = np.full(3, 35.0)
    e, n, utm = georeference(lat, [131.8, 132.0, 132.3])  # straddles the 52/53 boundary at 132 E
    assert utm.zone == 53  # the zone of the centre (132.05 E), also for the point in zone 52
    assert np.all(np.diff(e) > 0)  # one continuous grid
    # 131.8 E lies 3.2 deg west of zone 53's central meridian (135 E)
    assert 500000.0 - e[0] == pytest.approx(3.2 * 111320 * np.cos(np.radians(35.0)), rel=0.02)
    assert e[1] - e[0] == pytest.approx(0.2 * 111320 * np.cos(np.radians(35.0)), rel=0.01)
    with pytest.raises(MappingError, match="outside UTM zone 52"):
        georeference([35.0, 35.0], [126.8, 138.5], 52)
    with pytest.raises(MappingError, match="not finite"):
        georeference([35.0, np.nan], [126.8, 126.9])


# ----------------------------------------------------------------------------- GP
def test_gp_recovers_function_and_hyperparameters():
    rng = np.random.default_rng(11)
    X = rng.uniform(0, 400, (600, 2))
    ell, s, sn = 45.0, 12.0, 1.5
    f = gp_draw(rng, X, ell, s)
    y = 300.0 + f + sn * rng.standard_normal(len(X))
    g = GPGridder(kernel="se", thin_cell_fraction=None).fit(X, y)
    assert g.length_scale_m_ == pytest.approx(ell, rel=0.2)
    assert g.signal_std_nT_ == pytest.approx(s, rel=0.35)
    assert g.noise_std_nT_ == pytest.approx(sn, rel=0.12)
    assert np.isfinite(g.log_marginal_likelihood_)
    m = g.predict(X)
    assert np.sqrt(np.mean((m - 300.0 - f) ** 2)) < 0.5 * sn
    # with learning switched off the fixed values are kept
    h = GPGridder(ell, s, sn, thin_cell_fraction=None, kernel="se").fit(X, y)
    assert (h.length_scale_m_, h.signal_std_nT_, h.noise_std_nT_) == pytest.approx((ell, s, sn))


def test_gp_std_shrinks_at_samples_and_grows_away():
    X = (
        np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]] * 3)
        + np.repeat(np.arange(3), 4)[:, None] * 0.1
    )
    y = np.arange(12.0)
    g = GPGridder(20.0, 5.0, 0.5, mean=0.0, thin_cell_fraction=None, kernel="se").fit(X, y)
    q = np.array([[0.0, 0.0], [5.0, 5.0], [40.0, 40.0], [500.0, 500.0]])
    _m, sd = g.predict(q, return_std=True)
    assert sd[0] < sd[1] < sd[2] < sd[3]
    assert sd[0] < 0.5 / np.sqrt(3)  # at least as good as the mean of the 3 samples there
    assert sd[3] == pytest.approx(5.0, rel=1e-6)  # the prior far away


def test_tiles_agree_with_exact():
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 600, (1500, 2))
    f = gp_draw(rng, X, 25.0, 10.0)
    y = f + rng.standard_normal(len(X))
    kw = dict(
        length_scale_m=25.0,
        signal_std_nT=10.0,
        noise_std_nT=1.0,
        mean=0.0,
        thin_cell_fraction=None,
        kernel="se",
    )
    ge = GPGridder(scheme="exact", **kw).fit(X, y)
    gt = GPGridder(scheme="tiles", tile_max_samples=700, **kw).fit(X, y)
    assert ge.scheme_ == "exact" and gt.scheme_ == "tiles" and gt.n_tiles_ > 4 and gt.n_capped_tiles_ == 0
    q = rng.uniform(0, 600, (2000, 2))
    m1, s1 = ge.predict(q, True)
    m2, s2 = gt.predict(q, True)
    assert np.sqrt(np.mean((m1 - m2) ** 2)) < 0.03 * np.mean(s1)
    assert np.abs(m1 - m2).max() < 0.3 * np.mean(s1)
    # tiles condition on subsets of the samples, so their std can only be larger (conservative)
    assert np.all(s2 >= s1 * (1 - 1e-9))
    assert np.abs(s1 - s2).max() < 0.05 * np.mean(s1)


def test_tiles_cap_the_exact_size():
    rng = np.random.default_rng(2)
    X = rng.uniform(0, 200, (900, 2))
    g = GPGridder(
        10.0, 1.0, 0.1, kernel="se", thin_cell_fraction=None, max_exact=300, tile_max_samples=200
    ).fit(X, np.sin(X[:, 0] / 20))
    assert g.scheme_ == "tiles"
    assert max(gp.X.shape[0] for gp in g._gps) <= 200


def test_coverage_on_data_from_the_prior():
    covs = {"68": [], "95": []}
    for seed in range(3):
        rng = np.random.default_rng(seed)
        xy, _ = lawnmower(240, 240, 20, 4.0)
        gx, gy = np.meshgrid(np.arange(0, 241, 10.0), np.arange(0, 241, 10.0))
        q = np.column_stack([gx.ravel(), gy.ravel()])
        f = gp_draw(rng, np.vstack([xy, q]), 30.0, 10.0)
        y = f[: len(xy)] + rng.standard_normal(len(xy))
        m, sd = GPGridder(kernel="se", rng=rng).fit(xy, y).predict(q, return_std=True)
        for k in covs:
            covs[k].append(np.mean(np.abs(m - f[len(xy) :]) <= Z[k] * sd))
    assert 0.92 <= np.mean(covs["95"]) <= 0.98
    assert 0.60 <= np.mean(covs["68"]) <= 0.76


def gp2_draw(rng, X, comps, jitter=1e-6):
    """A draw from the GP prior with the sum of SE components [(length_m, std), ...]."""
    D2 = cdist(X, X, "sqeuclidean")
    K = sum(s**2 * np.exp(-0.5 * D2 / ell**2) for ell, s in comps)
    K += jitter * K[0, 0] * np.eye(len(X))
    with blas_threads(1):
        return np.linalg.cholesky(K) @ rng.standard_normal(len(X))


def test_two_components_recover_two_known_length_scales():
    rng = np.random.default_rng(21)
    X = rng.uniform(0, 200, (900, 2))
    f = gp2_draw(rng, X, [(6.0, 5.0), (50.0, 12.0)])
    y = 100.0 + f + 0.5 * rng.standard_normal(len(X))
    g = GPGridder(kernel="se", thin_cell_fraction=None, rng=0).fit(X, y)
    assert g.n_components_ == 2
    assert g.length_scales_m_[0] == pytest.approx(6.0, rel=0.15)
    assert g.length_scales_m_[1] == pytest.approx(50.0, rel=0.35)
    assert g.signal_stds_nT_[0] == pytest.approx(5.0, rel=0.2)
    assert g.noise_std_nT_ == pytest.approx(0.5, rel=0.15)
    # the documented summaries: dominant length scale, combined prior std
    assert g.length_scale_m_ == g.length_scales_m_[int(np.argmax(g.signal_stds_nT_))]
    assert g.signal_std_nT_ == pytest.approx(np.hypot(*g.signal_stds_nT_))
    one = GPGridder(kernel="se", thin_cell_fraction=None, rng=0, components=1).fit(X, y)
    assert one.n_components_ == 1 and one.log_marginal_likelihood_ < g.log_marginal_likelihood_ - 20
    d = g.to_dict()
    assert d["n_components"] == 2 and len(d["length_scales_m"]) == 2
    # frozen() keeps both components and refits without optimising
    h = g.frozen().fit(X, y)
    assert h.length_scales_m_ == pytest.approx(g.length_scales_m_)
    assert h.signal_stds_nT_ == pytest.approx(g.signal_stds_nT_)
    assert np.allclose(h.predict(X[:50]), g.predict(X[:50]), atol=1e-6 * np.std(y))


def test_one_scale_data_keep_one_component():
    # the BIC test: a second component must pay for its two extra parameters
    rng = np.random.default_rng(11)
    X = rng.uniform(0, 400, (600, 2))
    y = gp_draw(rng, X, 45.0, 12.0) + 1.5 * rng.standard_normal(len(X))
    g = GPGridder(kernel="se", thin_cell_fraction=None).fit(X, y)
    h = GPGridder(kernel="se", thin_cell_fraction=None, components=1).fit(X, y)
    assert g.n_components_ == 1
    assert g.length_scales_m_ == pytest.approx(h.length_scales_m_, rel=1e-9)
    assert np.allclose(g.predict(X[:20]), h.predict(X[:20]))


def test_component_arguments_are_checked():
    X = np.random.default_rng(0).uniform(0, 50, (30, 2))
    for kw in (
        dict(components=3),
        dict(length_scale_m=(1.0, 2.0, 3.0)),
        dict(length_scale_m=(5.0, 20.0), signal_std_nT=1.0),
        dict(length_scale_m=-1.0),
    ):
        with pytest.raises(MappingError):
            GPGridder(**kw).fit(X, X[:, 0])
    # fixed two-component values are used as given (sorted by length scale)
    g = GPGridder((20.0, 2.0), (1.0, 3.0), 0.1).fit(X, X[:, 0])
    assert g.length_scales_m_ == pytest.approx([2.0, 20.0]) and g.n_components_ == 2
    # fixed signal stds with learned length scales keep the given stds
    h = GPGridder(signal_std_nT=(0.5, 2.0)).fit(X, X[:, 0])
    assert h.signal_stds_nT_ == pytest.approx([0.5, 2.0]) and h.n_components_ == 2


def two_scale_survey(seed, spacing_m=30.0):
    """A smooth long-wavelength field (widths 50-90 m) plus a few sharp bumps (4-8 m) on
    lawnmower lines wider apart than the bumps, 1 nT noise."""
    rng = np.random.default_rng(seed)
    broad = random_bumps(rng, (-100, 400, -100, 400), n_bumps=10, amplitude_nT=30.0, width_m=(50.0, 90.0))
    sharp = random_bumps(rng, (0, 300, 0, 300), n_bumps=6, amplitude_nT=40.0, width_m=(4.0, 8.0))
    xy, _ = lawnmower(300, 300, spacing_m, 2.0)
    y = broad(xy) + sharp(xy) + rng.standard_normal(len(xy))
    gx, gy = np.meshgrid(np.arange(0, 301, 2.5), np.arange(0, 301, 2.5))
    q = np.column_stack([gx.ravel(), gy.ravel()])
    q = q[distance_to_track(q, xy) <= 0.5 * spacing_m]
    return xy, y, q, broad(q) + sharp(q)


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_two_components_beat_one_and_linear_on_a_two_scale_field(seed):
    xy, y, q, truth = two_scale_survey(seed)
    rmse, cov = {}, {}
    for name, g in (
        ("gp2", GPGridder(rng=0)),
        ("gp1", GPGridder(components=1, rng=0)),
        ("linear", LinearGridder()),
    ):
        m, sd = g.fit(xy, y).predict(q, return_std=True)
        rmse[name] = np.sqrt(np.nanmean((m - truth) ** 2))
        cov[name] = np.mean(np.abs(m - truth) <= Z["95"] * sd)
        if name == "gp2":
            assert g.n_components_ == 2 and g.length_scales_m_[1] > 3 * g.length_scales_m_[0]
    assert rmse["gp2"] < rmse["gp1"] and rmse["gp2"] < rmse["linear"], rmse
    assert cov["gp2"] > 0.9


def test_two_component_coverage_on_data_from_the_prior():
    covs = {"68": [], "95": []}
    for seed in range(2):
        rng = np.random.default_rng(seed)
        xy, _ = lawnmower(240, 240, 20, 2.0)
        gx, gy = np.meshgrid(np.arange(0, 241, 10.0), np.arange(0, 241, 10.0))
        q = np.column_stack([gx.ravel(), gy.ravel()])
        f = gp2_draw(rng, np.vstack([xy, q]), [(8.0, 4.0), (50.0, 10.0)])
        y = f[: len(xy)] + 0.5 * rng.standard_normal(len(xy))
        g = GPGridder(kernel="se", rng=rng).fit(xy, y)
        assert g.n_components_ == 2
        m, sd = g.predict(q, return_std=True)
        for k in covs:
            covs[k].append(np.mean(np.abs(m - f[len(xy) :]) <= Z[k] * sd))
    assert 0.91 <= np.mean(covs["95"]) <= 0.98
    assert 0.58 <= np.mean(covs["68"]) <= 0.78


def test_two_component_tiles_agree_with_exact():
    # tiles: fine samples within 2.5 l1 of the support plus coarse averages out to 2.5 l2
    rng = np.random.default_rng(4)
    xy, _ = lawnmower(400, 400, 20, 2.0)
    y = gp2_draw(rng, xy[::2], [(6.0, 3.0), (60.0, 10.0)])
    y = np.interp(np.arange(len(xy)), np.arange(0, len(xy), 2), y) + 0.3 * rng.standard_normal(len(xy))
    kw = dict(length_scale_m=(6.0, 60.0), signal_std_nT=(3.0, 10.0), noise_std_nT=0.3, mean=0.0, kernel="se")
    ge = GPGridder(scheme="exact", **kw).fit(xy, y)
    gt = GPGridder(scheme="tiles", tile_max_samples=800, **kw).fit(xy, y)
    assert gt.scheme_ == "tiles" and gt.n_tiles_ > 4
    assert max(gp.X.shape[0] for gp in gt._gps) <= 800
    q = rng.uniform(0, 400, (1500, 2))
    m1, s1 = ge.predict(q, True)
    m2, s2 = gt.predict(q, True)
    assert np.sqrt(np.mean((m1 - m2) ** 2)) < 0.06 * np.mean(s1)
    # (measured: 3.8 % RMS; the tiles' std never below the exact one, median ratio 1.0003)
    assert np.mean(s2 >= s1 * (1 - 1e-6)) > 0.97 and np.median(s2 / s1) < 1.05


def test_thinning_keeps_counts_and_means():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 10, (500, 2))
    v = rng.standard_normal(500)
    c_xy, c_v, cnt = thin_by_cells(xy, v, 2.5)
    assert cnt.sum() == 500 and len(cnt) <= 16
    assert np.sum(c_v * cnt) == pytest.approx(v.sum())
    assert np.allclose((c_xy * cnt[:, None]).sum(0), xy.sum(0))


@pytest.mark.parametrize("name", sorted(GRIDDERS))
def test_gridders_reject_bad_input(name):
    g = GRIDDERS[name]()
    with pytest.raises(MappingError):
        g.fit(np.zeros((1, 2)), [1.0])
    with pytest.raises(MappingError, match="non-finite"):
        g.fit(np.random.default_rng(0).uniform(0, 10, (20, 2)), np.full(20, np.nan))
    with pytest.raises(MappingError, match="one position"):
        g.fit(np.zeros((20, 2)), np.arange(20.0))


def test_baselines_reproduce_a_plane_and_return_nan_std():
    rng = np.random.default_rng(4)
    X = rng.uniform(0, 100, (200, 2))
    y = 3.0 + 0.2 * X[:, 0] - 0.1 * X[:, 1]
    q = np.array([[50.0, 50.0], [20.0, 70.0], [1000.0, 1000.0]])
    for g in (LinearGridder(), SplineGridder(smoothing=0.0)):
        m, s = g.fit(X, y).predict(q, return_std=True)
        np.testing.assert_allclose(m[:2], 3.0 + 0.2 * q[:2, 0] - 0.1 * q[:2, 1], atol=1e-6)
        assert np.all(np.isnan(s))
    assert np.isnan(LinearGridder().fit(X, y).predict(q)[2])  # outside the hull


# ----------------------------------------------------------------------------- lines, products
def test_segments_and_line_spacing_on_a_lawnmower():
    xy, lid = lawnmower(300, 200, 25, 2.0)
    seg = segment_lines(xy)
    assert np.unique(seg).size == lid.max() + 1
    assert median_line_spacing_m(xy, seg) == pytest.approx(25.0, rel=1e-6)
    # a group change (another file or a given line id) starts a segment too
    group = lid.copy()
    group[: np.sum(lid == 0) // 2] = -1
    assert np.unique(segment_lines(xy, group=group)).size == lid.max() + 2
    # a connected track: the turns between lines become short segments, not survey lines
    turn = [np.column_stack([np.full(5, 0.0) + k * 5.0, np.full(5, 200.0 + 1.0)]) for k in range(1, 5)]
    track = np.vstack([xy[lid == 0], np.vstack(turn), xy[lid == 1]])
    seg2 = segment_lines(track)
    assert np.unique(seg2[: np.sum(lid == 0)]).size == 1 and seg2[-1] != seg2[0]


def _survey(rng, spacing=25.0, step=2.0, size=300.0, noise=1.0):
    utm = UTMProjection(52, True)
    e0, n0 = (float(v) for v in utm.forward(*SITE))
    xy, lid = lawnmower(size, size, spacing, step, origin_m=(e0, n0))
    field = random_bumps(
        rng, (e0, e0 + size, n0, n0 + size), n_bumps=10, amplitude_nT=40.0, width_m=(35.0, 70.0)
    )
    F = 49800.0 + field(xy) + noise * rng.standard_normal(len(xy))
    return utm, xy, lid, field, F


def _truth(ds, field, F0=49800.0):
    q = np.column_stack([a.ravel() for a in np.meshgrid(ds.easting_m.values, ds.northing_m.values)])
    a = field(q).reshape(ds["F_nT"].shape)
    dims = ("northing_m", "easting_m")
    return xr.Dataset(
        {"F_nT": (dims, F0 + a), "anomaly_nT": (dims, a)},
        coords={"easting_m": ds.easting_m.values, "northing_m": ds.northing_m.values},
    )


def test_build_map_netcdf_carries_crs_units_and_mask(tmp_path):
    rng = np.random.default_rng(5)
    utm, xy, lid, field, F = _survey(rng, size=150.0)
    D = np.full(len(F), -8.6) + 0.01 * rng.standard_normal(len(F))
    I = np.full(len(F), 53.7) + 0.01 * rng.standard_normal(len(F))
    ds = build_map(xy[:, 0], xy[:, 1], F, D, I, utm=utm, F_ref_nT=np.full(len(F), 49800.0), resolution_m=5.0)
    path = tmp_path / "map.nc"
    write_map(ds, path)
    back = xr.open_dataset(path)
    for v in ("F_nT", "F_std_nT", "anomaly_nT", "D_deg", "I_deg", "mask"):
        assert back[v].dims == ("northing_m", "easting_m")
        assert back[v].attrs["grid_mapping"] == "crs"
        assert "units" in back[v].attrs
    assert back["F_nT"].attrs["units"] == "nT" and back["D_deg"].attrs["units"] == "degree"
    assert back["mask"].dtype == np.int8 and set(np.unique(back["mask"].values)) <= {0, 1}
    assert back["easting_m"].attrs["units"] == "m"
    assert CRS.from_cf(back["crs"].attrs).equals(utm.crs)
    assert back.attrs["convergence_deg"] == pytest.approx(-1.26, abs=0.01)
    np.testing.assert_allclose(back["F_nT"] - back["anomaly_nT"], back["F_ref_nT"])
    assert np.all(back["easting_m"].values % 5.0 == 0)
    back.close()
    assert read_grid(path)["F_nT"].shape == ds["F_nT"].shape
    assert not list(tmp_path.glob(".*tmp"))


def test_gp_beats_linear_and_spline_on_a_lawnmower_survey():
    rng = np.random.default_rng(6)
    utm, xy, lid, field, F = _survey(rng, noise=1.5)
    gx, gy = np.meshgrid(np.arange(0.0, 301.0, 5.0), np.arange(0.0, 301.0, 5.0))
    q = np.column_stack([gx.ravel(), gy.ravel()]) + xy.min(0)
    q = q[distance_to_track(q, xy) <= 12.5]  # the default mask: half the line spacing
    truth = field(q)
    rmse = {}
    for method, cls in GRIDDERS.items():
        m, sd = cls().fit(xy, F - 49800.0).predict(q, return_std=True)
        rmse[method] = np.sqrt(np.nanmean((m - truth) ** 2))
        if method == "gp":
            assert np.mean(np.abs(m - truth) <= Z["95"] * sd) > 0.85
    assert rmse["gp"] < rmse["linear"] and rmse["gp"] < rmse["spline"], rmse


def test_evaluate_map_known_errors_and_interpolated_truth():
    e = np.arange(0.0, 100.0, 5.0)
    n = np.arange(0.0, 60.0, 5.0)
    E, N = np.meshgrid(e, n)
    dims = ("northing_m", "easting_m")
    sd = np.full(E.shape, 1.0)
    ds = xr.Dataset(
        {
            "F_nT": (dims, E + 2.0),
            "F_std_nT": (dims, sd),
            "mask": (dims, np.ones(E.shape, np.int8)),
            "D_deg": (dims, np.full(E.shape, 179.5)),
        },
        coords={"easting_m": e, "northing_m": n},
        attrs={"mask_distance_m": 30.0},
    )
    fine_e, fine_n = np.arange(-5.0, 105.0, 1.0), np.arange(-5.0, 65.0, 1.0)
    FE, _FN = np.meshgrid(fine_e, fine_n)
    truth = xr.Dataset(
        {"F_nT": (dims, FE), "D_deg": (dims, np.full(FE.shape, -179.5))},
        coords={"easting_m": fine_e, "northing_m": fine_n},
    )
    r = evaluate_map(ds, truth, np.column_stack([E.ravel(), N.ravel()]))
    assert r["F_nT"]["rmse_nT"] == pytest.approx(2.0) and r["F_nT"]["max_abs_nT"] == pytest.approx(2.0)
    assert r["F_nT"]["coverage_68"] == 0.0 and r["F_nT"]["coverage_95"] == 0.0  # error 2 > 1.96 std
    assert r["D_deg"]["rmse_deg"] == pytest.approx(1.0)  # wrapped through +-180
    assert sum(b["n_cells"] for b in r["F_nT"]["by_distance"]) == r["F_nT"]["n_cells"]
    assert Z["95"] == pytest.approx(1.959964, abs=1e-6) and Z["68"] == pytest.approx(0.994458, abs=1e-6)


def test_cross_validation_random_is_optimistic():
    rng = np.random.default_rng(7)
    utm, xy, lid, field, F = _survey(rng, spacing=30.0, step=3.0, noise=1.0)
    y = F - 49800.0
    g = GPGridder(rng=0).fit(xy, y)
    cv = cross_validate(g, xy, y, lid, 30.0, np.random.default_rng(0))
    r, b, lo = (cv[k]["rmse_nT"] for k in ("random_kfold", "spatial_blocks", "leave_one_line_out"))
    assert r < lo and r < b  # neighbours on the same line make random folds easy
    assert cv["leave_one_line_out"]["n_lines"] == lid.max() + 1
    assert cv["random_kfold"]["rmse_nT"] == pytest.approx(1.0, rel=0.15)  # about the sample noise


# ----------------------------------------------------------------------------- CLI
def _write_survey(tmp_path, rng, n_files=2, spacing=25.0, nan_F=False, yaw_nan_every=None):
    utm, xy, lid, field, F = _survey(rng, spacing=spacing, step=3.0, size=150.0)
    lat, lon = utm.inverse(xy[:, 0], xy[:, 1])
    if nan_F:
        F = np.full_like(F, np.nan)
    paths = []
    for k, idx in enumerate(np.array_split(np.arange(len(F)), n_files)):
        p = tmp_path / f"cal{k}.csv"
        write_table(
            p,
            {
                "time_s": idx * 1.0,
                "lat_deg": lat[idx],
                "lon_deg": lon[idx],
                "F_nT": F[idx],
                "D_deg": np.full(idx.size, -8.6),
                "I_deg": np.full(idx.size, 53.7),
                "mag_n_nT": F[idx] * 0.59,
                "mag_e_nT": F[idx] * -0.09,
                "mag_d_nT": F[idx] * 0.8,
                "F_ref_nT": np.full(idx.size, 49800.0),
                "easting_m": xy[idx, 0],
                "northing_m": xy[idx, 1],
                **({} if yaw_nan_every is None else {"yaw_deg": _yaw_with_nans(idx.size, yaw_nan_every)}),
            },
        )
        paths.append(str(p))
    return paths, utm, field


def _yaw_with_nans(n, every):
    yaw = np.zeros(n)
    yaw[::every] = np.nan
    return yaw


def test_load_samples_filters_the_heading_only_when_it_is_used(tmp_path):
    from asvsim.mapping.workflow import load_samples

    paths, _utm, _f = _write_survey(tmp_path, np.random.default_rng(11), n_files=1, yaw_nan_every=4)
    n = len(np.loadtxt(paths[0], delimiter=",", skiprows=1, usecols=1))
    gp = load_samples(paths, use_heading=True)
    assert gp["n_dropped"] == len(range(0, n, 4)) and np.all(np.isfinite(gp["yaw_deg"]))
    other = load_samples(paths, use_heading=False)
    assert other["n_dropped"] == 0 and other["yaw_deg"] is None and other["F_nT"].size == n
    nan_dir = tmp_path / "nan"
    nan_dir.mkdir()
    allnan, _u, _f = _write_survey(nan_dir, np.random.default_rng(11), n_files=1, yaw_nan_every=1)
    with pytest.raises(MappingError, match="every yaw_deg is NaN.*--no-heading-model"):
        load_samples(allnan, use_heading=True)
    assert load_samples(allnan, use_heading=False)["n_dropped"] == 0


def test_cli_map_kernel_and_no_heading_model_options(tmp_path):
    from asvsim.commands.map import KERNEL_CHOICES
    from asvsim.mapping.gp import KERNELS

    assert set(KERNEL_CHOICES) == {"auto", *KERNELS}
    paths, _utm, _f = _write_survey(tmp_path, np.random.default_rng(12), n_files=2, yaw_nan_every=5)
    out = tmp_path / "se"
    opts = ["--resolution-m", "5", "--no-cv"]
    assert main(["map", *paths, "--out", str(out), *opts, "--kernel", "se", "--no-heading-model"]) == 0
    m = json.loads((out / "map_metrics.json").read_text())
    assert m["kernel"] == "se" and m["heading_error_model"] is None
    assert m["gridders"]["anomaly"]["kernel"] == "se" and m["gridders"]["anomaly"]["effect_stds_nT"] == {}
    assert m["n_dropped_nonfinite"] == 0  # NaN yaw matters only to the heading model
    out2 = tmp_path / "default"
    assert main(["map", *paths, "--out", str(out2), *opts]) == 0
    m2 = json.loads((out2 / "map_metrics.json").read_text())
    assert m2["kernel"] == "auto" and m2["heading_error_model"]["heading_source"] == "yaw_deg"
    assert set(m2["gridders"]["anomaly"]["effect_stds_nT"]) == {"constant", "heading_1", "heading_2"}
    assert m2["n_dropped_nonfinite"] > 0


def test_cli_map_writes_everything(tmp_path, capsys):
    paths, utm, field = _write_survey(tmp_path, np.random.default_rng(8))
    # a truth grid on its own (coarser) grid, with the CRS recorded
    e = np.arange(utm.forward(*SITE)[0] - 20, utm.forward(*SITE)[0] + 170, 4.0)
    n = np.arange(utm.forward(*SITE)[1] - 20, utm.forward(*SITE)[1] + 170, 4.0)
    E, N = np.meshgrid(e, n)
    a = field(np.column_stack([E.ravel(), N.ravel()])).reshape(E.shape)
    dims = ("northing_m", "easting_m")
    truth = xr.Dataset(
        {"F_nT": (dims, 49800.0 + a), "anomaly_nT": (dims, a)},
        coords={"easting_m": e, "northing_m": n},
    )
    truth["crs"] = (
        (),
        np.int32(0),
        {k: v for k, v in utm.crs.to_cf().items() if isinstance(v, (str, float))},
    )
    write_map(truth, tmp_path / "truth_grid.nc")
    out = tmp_path / "out"
    rc = main(
        [
            "map",
            *paths,
            "--out",
            str(out),
            "--resolution-m",
            "4",
            "--truth-grid",
            str(tmp_path / "truth_grid.nc"),
        ]
    )
    assert rc == 0
    for rel in ("map.nc", "map_metrics.json", "figures/track_map.png", "figures/map.png"):
        assert (out / rel).stat().st_size > 0
    m = json.loads((out / "map_metrics.json").read_text())
    assert m["utm"]["zone"] == 52 and m["n_samples"] > 100
    assert {"random_kfold", "spatial_blocks", "leave_one_line_out"} <= set(m["cross_validation_F"])
    assert m["truth"]["F_nT"]["rmse_nT"] < 2.0 and "coverage_95" in m["truth"]["F_nT"]
    assert m["gridders"]["anomaly"]["length_scale_m"] > 0
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert "RMSE" in capsys.readouterr().out
    assert (out / "figures" / "error.png").stat().st_size > 0  # drawn because a truth grid was given


def test_error_map_is_the_map_minus_the_truth_over_the_mask():
    from asvsim.mapping.figures import error_map

    dims = ("northing_m", "easting_m")
    f = np.full((4, 5), 50000.0)
    f[1, 2] += 3.0
    truth = np.full((4, 5), 49999.0)
    mask = np.ones((4, 5), np.int8)
    mask[0, 0], f[0, 0] = 0, 1e6  # outside the mask: neither shown nor counted
    ds = xr.Dataset(
        {"F_nT": (dims, f), "mask": (dims, mask)},
        coords={"easting_m": np.arange(5.0), "northing_m": np.arange(4.0)},
    )
    ax = error_map(ds, truth)
    inside = np.delete((f - truth).ravel(), 0)  # 18 cells at +1 nT, one at +4 nT
    rmse, bias = np.sqrt(np.mean(inside**2)), np.mean(inside)
    assert f"RMSE {rmse:.2f} nT, bias {bias:.2f} nT" in ax.get_title()
    shown = ax.get_images()[0].get_array()
    assert np.ma.is_masked(shown[0, 0]) or not np.isfinite(shown[0, 0])
    assert shown[1, 2] == 4.0


def test_cli_map_one_sample_all_nan_and_far_zone_fail_cleanly(tmp_path, capsys):
    rng = np.random.default_rng(9)
    paths, _utm, _f = _write_survey(tmp_path, rng, n_files=1)
    one = tmp_path / "one.csv"
    lines = (tmp_path / "cal0.csv").read_text().splitlines()
    one.write_text("\n".join(lines[:2]) + "\n")
    out = tmp_path / "out"
    assert main(["map", str(one), "--out", str(out)]) == 2
    assert "at least" in capsys.readouterr().err
    nan_dir = tmp_path / "nan"
    nan_dir.mkdir()
    nan_paths, _u, _f = _write_survey(nan_dir, rng, n_files=1, nan_F=True)
    assert main(["map", *nan_paths, "--out", str(out)]) == 2
    assert "no row has finite F_nT" in capsys.readouterr().err
    assert main(["map", paths[0], "--out", str(out), "--utm-zone", "49"]) == 2
    assert "outside UTM zone 49" in capsys.readouterr().err
    assert not out.exists()  # nothing written on failure


def test_cli_methods_are_the_gridders():
    from asvsim.commands.map import METHODS

    assert set(METHODS) == set(GRIDDERS)


def test_cli_map_linear_method_and_line_id(tmp_path):
    paths, _utm, _field = _write_survey(tmp_path, np.random.default_rng(10), n_files=1)
    out = tmp_path / "lin"
    assert main(["map", *paths, "--out", str(out), "--method", "linear", "--no-cv"]) == 0
    ds = xr.open_dataset(out / "map.nc")
    assert ds.attrs["method"] == "linear" and np.all(np.isnan(ds["F_std_nT"].values))
    # finite inside the samples' hull (here their bounding box), NaN outside it
    lat, lon = (np.loadtxt(paths[0], delimiter=",", skiprows=1, usecols=c) for c in (1, 2))
    e, n = _utm.forward(lat, lon)
    E, N = np.meshgrid(ds["easting_m"].values, ds["northing_m"].values)
    hull = (E > e.min() + 1) & (E < e.max() - 1) & (N > n.min() + 1) & (N < n.max() - 1)
    assert np.all(np.isfinite(ds["F_nT"].values[hull]))
    assert np.all(np.isnan(ds["F_nT"].values[(E < e.min() - 1) | (N > n.max() + 1)]))
    ds.close()
    assert (out / "figures" / "map.png").stat().st_size > 0


def test_default_gp_is_fast_on_a_few_thousand_samples():
    # the calibration's joint method calls GRIDDERS["gp"]() and predicts at the samples
    rng = np.random.default_rng(12)
    xy, _ = lawnmower(400, 300, 20, 1.5)
    field = random_bumps(rng, (0, 400, 0, 300), n_bumps=8, amplitude_nT=30.0, width_m=(30.0, 60.0))
    y = field(xy) + rng.standard_normal(len(xy))
    g = GRIDDERS["gp"]().fit(xy, y)
    m = g.predict(xy)
    assert len(xy) > 3000
    assert np.sqrt(np.mean((m - field(xy)) ** 2)) < 0.5


def test_line_spacing_survives_fix_noise_and_crossing_tie_lines():
    """Logged positions at 10 Hz carry ~0.5 m independent fix noise while the craft moves
    ~8 cm between fixes; tie lines of another file cross the lines. Neither may fake a spacing."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 250.0, 0.08)  # 0.8 m/s at 10 Hz
    lines = []
    for k in range(4):  # four 200 m north-south lines 25 m apart, alternating direction
        north = t if k % 2 == 0 else 200.0 - t
        lines.append(np.column_stack([np.full_like(t, 25.0 * k), north])[t <= 200.0])
    xy = np.vstack(lines)
    noisy = xy + rng.normal(0.0, 0.5, xy.shape)
    tie = np.column_stack([np.arange(-10.0, 90.0, 0.08), np.full(1250, 100.0)])
    allxy = np.vstack([noisy, tie + rng.normal(0.0, 0.5, tie.shape)])
    group = np.r_[np.zeros(len(noisy)), np.ones(len(tie))]
    seg = segment_lines(allxy, group=group)
    assert np.unique(seg[group == 0]).size <= 8  # four lines, not thousands of fragments
    assert median_line_spacing_m(allxy, seg, group) == pytest.approx(25.0, rel=0.05)
