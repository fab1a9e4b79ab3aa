"""The thin-plate spline baseline on dense track data (many samples per line)."""

import numpy as np

from asvsim.mapping.baselines import GLOBAL_SPLINE_MAX, LinearGridder, SplineGridder


def test_spline_on_dense_lines_does_not_overshoot_between_lines():
    rng = np.random.default_rng(0)
    along = np.arange(0.0, 200.0, 0.1)
    xy = np.vstack([np.column_stack([np.full_like(along, x), along]) for x in (0.0, 25.0, 50.0, 75.0, 100.0)])
    xy = xy + rng.normal(0.0, 0.1, xy.shape)

    def field(p):
        return 20.0 * np.sin(p[:, 0] / 40.0) * np.cos(p[:, 1] / 50.0)

    v = field(xy) + rng.normal(0.0, 0.5, len(xy))
    assert len(v) > 4 * GLOBAL_SPLINE_MAX
    gx, gy = np.meshgrid(np.arange(5.0, 96.0, 5.0), np.arange(10.0, 191.0, 5.0))
    q = np.column_stack([gx.ravel(), gy.ravel()])
    spline = SplineGridder().fit(xy, v)
    err = spline.predict(q) - field(q)
    assert np.max(np.abs(err)) < 10.0  # bounded by the field's own range (20 nT), no blow-up
    lin_err = LinearGridder().fit(xy, v).predict(q) - field(q)
    assert np.sqrt(np.mean(err**2)) < 2.0 * np.sqrt(np.nanmean(lin_err**2)) + 1.0
