"""Every calibrator and gridder follows the scikit-learn estimator protocol (asvsim/estimator.py)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from synthetic_survey import B_REF, make_survey, typical_distortion

from asvsim.calibration import METHODS
from asvsim.errors import AsvsimError, NotFittedError
from asvsim.estimator import Estimator
from asvsim.mapping import GRIDDERS

sklearn_base = pytest.importorskip("sklearn.base")

ESTIMATORS = [*METHODS.values(), *GRIDDERS.values()]


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda c: c.__name__)
def test_clone_gives_an_equal_unfitted_estimator(cls):
    est = cls()
    twin = sklearn_base.clone(est)
    assert type(twin) is cls and twin is not est
    assert twin.get_params() == est.get_params()
    assert repr(twin) == repr(est)


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda c: c.__name__)
def test_get_and_set_params_round_trip(cls):
    est = cls()
    params = est.get_params(deep=False)
    assert set(params) == set(est._param_names())
    for name, value in params.items():
        assert est.set_params(**{name: value}) is est
        assert est.get_params()[name] is value
    with pytest.raises(AsvsimError, match="unknown parameter 'no_such_param'"):
        est.set_params(no_such_param=1)


def test_calibrator_clone_after_fit_is_unfitted_and_refits_identically():
    rng = np.random.default_rng(5)
    sv = make_survey(rng, n=3000, tilt_deg=3.0, distortion=typical_distortion(rng))
    cal = METHODS["affine"](ridge_factor=50.0).fit(sv.log, B_REF)
    twin = sklearn_base.clone(cal)
    assert twin.get_params() == cal.get_params()
    with pytest.raises(NotFittedError, match="not fitted"):
        twin.transform(sv.log)
    assert np.array_equal(twin.fit(sv.log, B_REF).W_, cal.W_)


def test_not_fitted_error_is_a_value_error_and_an_attribute_error():
    assert issubclass(NotFittedError, ValueError) and issubclass(NotFittedError, AttributeError)
    assert issubclass(AsvsimError, ValueError)


@pytest.mark.parametrize(
    ("method", "params", "needle"),
    [
        ("affine", {"ridge_factor": -1.0}, "ridge_factor"),
        ("affine", {"weak_spread_factor": float("nan")}, "weak_spread_factor"),
        ("affine", {"use_currents": "yes"}, "use_currents"),
        ("joint", {"tol": 0.0}, "tol > 0"),
        ("joint", {"adjust_reference": "no"}, "adjust_reference"),
    ],
)
def test_bad_parameters_are_refused_at_the_start_of_fit(method, params, needle):
    """The constructor accepts anything (scikit-learn's rule); fit refuses it before any work."""
    rng = np.random.default_rng(6)
    sv = make_survey(rng, n=3000, tilt_deg=3.0)
    est = METHODS[method](**params)  # no error here
    assert est.get_params()[next(iter(params))] is next(iter(params.values()))
    t0 = time.perf_counter()
    with pytest.raises(AsvsimError, match=needle):
        est.fit(sv.log, B_REF)
    assert time.perf_counter() - t0 < 0.5
    assert not hasattr(est, "W_")


def test_nested_params_reach_an_inner_estimator():
    class Outer(Estimator):
        def __init__(self, inner=None, scale=1.0):
            self.inner = inner
            self.scale = scale

    outer = Outer(inner=METHODS["affine"](), scale=2.0)
    deep = outer.get_params(deep=True)
    assert deep["inner__ridge_factor"] == METHODS["affine"]().ridge_factor
    outer.set_params(inner__ridge_factor=7.0, scale=3.0)
    assert outer.inner.ridge_factor == 7.0 and outer.scale == 3.0
    assert "inner__ridge_factor" not in outer.get_params(deep=False)
    twin = sklearn_base.clone(outer)
    assert twin.inner is not outer.inner and twin.inner.ridge_factor == 7.0


def test_cli_lists_exactly_the_registered_methods():
    from asvsim.commands.calibrate import CALIBRATION_METHODS
    from asvsim.commands.map import METHODS as MAP_METHODS

    assert CALIBRATION_METHODS == tuple(METHODS)
    assert MAP_METHODS == tuple(GRIDDERS)
