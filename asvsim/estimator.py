"""The estimator protocol shared by calibrators and gridders (scikit-learn's, exactly).

asvsim's estimators follow scikit-learn's conventions without depending on it:

* every constructor argument is stored unchanged under its own name, and nothing else happens
  in ``__init__`` (no validation, no derived attributes), so ``get_params`` returns what was
  given and :func:`sklearn.base.clone` rebuilds an equal, unfitted estimator;
* parameters are validated at the start of ``fit`` (:meth:`Estimator._validate_params`);
* what ``fit`` learns is stored in attributes ending in ``_``;
* using an unfitted estimator raises :class:`~asvsim.errors.NotFittedError` (a
  :class:`ValueError` and an :class:`AttributeError`, like scikit-learn's);
* ``get_params(deep=True)`` also returns nested estimators' parameters as ``outer__inner``, and
  ``set_params`` accepts the same names.

The implementation follows the documented semantics of ``sklearn.base.BaseEstimator``
(``get_params``, ``set_params``, ``__repr__``); ``tests/test_estimators.py`` checks them
against scikit-learn's own ``clone`` when scikit-learn is installed.
"""

from __future__ import annotations

import inspect
from typing import Any

from asvsim.errors import AsvsimError, NotFittedError


class Estimator:
    """Base class: the scikit-learn estimator protocol (see the module doc)."""

    @classmethod
    def _param_names(cls) -> list[str]:
        """Names of the constructor's parameters (no ``*args``; ``**kwargs`` not allowed)."""
        init = cls.__init__
        if init is object.__init__:
            return []
        params = []
        for p in inspect.signature(init).parameters.values():
            if p.name == "self":
                continue
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise TypeError(f"{cls.__name__}.__init__ must name its parameters (no *args/**kwargs)")
            params.append(p.name)
        return sorted(params)

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Constructor parameters and their current values.

        Parameters
        ----------
        deep : bool
            Also return the parameters of nested estimators, as ``name__param``.
        """
        out: dict[str, Any] = {}
        for name in self._param_names():
            value = getattr(self, name)
            if deep and hasattr(value, "get_params") and not isinstance(value, type):
                out.update((f"{name}__{k}", v) for k, v in value.get_params().items())
            out[name] = value
        return out

    def set_params(self, **params: Any) -> Estimator:
        """Set parameters (``name`` or nested ``name__param``); returns ``self``.

        Raises
        ------
        AsvsimError
            An unknown parameter name (the valid ones are listed).
        """
        if not params:
            return self
        valid = self.get_params(deep=True)
        nested: dict[str, dict[str, Any]] = {}
        for key, value in params.items():
            name, sep, sub = key.partition("__")
            if name not in valid:
                names = ", ".join(self._param_names())
                raise AsvsimError(f"{type(self).__name__}: unknown parameter {name!r}; valid: {names}")
            if sep:
                nested.setdefault(name, {})[sub] = value
            else:
                setattr(self, name, value)
                valid[name] = value
        for name, sub_params in nested.items():
            valid[name].set_params(**sub_params)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items())
        return f"{type(self).__name__}({args})"

    def _validate_params(self) -> None:
        """Check the constructor parameters (called at the start of ``fit``); subclasses
        raise an :class:`~asvsim.errors.AsvsimError` naming the parameter and its range."""

    def _fitted_attribute(self) -> str:
        """Name of an attribute that exists only once the estimator is fitted."""
        return "fitted_"

    def _check_fitted(self) -> None:
        """Raise :class:`~asvsim.errors.NotFittedError` unless ``fit`` has been called."""
        if not hasattr(self, self._fitted_attribute()):
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted yet: call fit(...) before using it"
            )


def check_choice(owner: str, name: str, value: Any, choices: tuple) -> None:
    """Raise a one-line :class:`~asvsim.errors.AsvsimError` unless ``value`` is in ``choices``."""
    if value not in choices:
        raise AsvsimError(f"{owner}: {name}={value!r} is not one of {', '.join(map(repr, choices))}")


def check_range(
    owner: str, name: str, value: Any, lo: float | None = None, hi: float | None = None, lo_open: bool = False
) -> None:
    """Raise a one-line :class:`~asvsim.errors.AsvsimError` unless ``value`` is a finite number
    in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    import math

    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value <= hi
    if not ok:
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise AsvsimError(
            f"{owner}: {name}={value!r} must be a finite number in {'(' if lo_open else '['}{lo_s}, {hi_s}]"
        )
