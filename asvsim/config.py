"""Configuration keys and the validation of scenario tables (one copy for every table).

A :class:`Key` states a configuration value's type, default, unit, allowed range and meaning.
The modules that own a table declare its keys next to the code that uses them
(:data:`asvsim.guidance.laws.GUIDANCE_KEYS`, :data:`asvsim.control.laws.CONTROL_KEYS`); the
scenario schema (:mod:`asvsim.mission.schema`) assembles them, and the environments and the
control design read the same defaults through :func:`defaults`.

The readers below (:func:`check_table`, :func:`get_float`, :func:`get_int`, :func:`get_array`,
:func:`get_interval`, :func:`get_choice`, :func:`get_bool`, :func:`get_list`) serve the tables
that are parsed by their owners' ``from_config`` (the [world] sources, the sensors, the
navigation filter). Each raises a one-line :class:`~asvsim.errors.ScenarioError` that names
the key by its dotted path (``world.dipoles[1].moment_Am2``,
``sensors.magnetometer.hard_iron_nT``) and states the allowed range; values are printed as
plain numbers, never as numpy reprs. :func:`as_scalar`, :func:`as_vector` and :func:`freeze`
check the fields of the parameter dataclasses (:class:`~asvsim.errors.ConfigError`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import ConfigError, ScenarioError


@dataclass(frozen=True)
class Key:
    """One scenario key: ``kind`` is float, int, str, bool, "points" (list of pairs) or None."""

    kind: Any
    default: Any
    doc: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    choices: tuple = ()
    lo_open: bool = False


def defaults(keys: Mapping[str, Key]) -> dict[str, Any]:
    """``{name: default}`` of a key table."""
    return {name: key.default for name, key in keys.items()}


def check_value(label: str, key: Key, value: Any) -> Any:
    """Check one value against its :class:`Key`; returns it converted (floats, point lists).

    ``label`` names the key in the one-line :class:`ScenarioError` (file, table and key).
    """
    if key.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{label} = {value!r}: expected a number ({key.unit or 'no unit'})")
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(f"{label} = {value!r}: expected a finite number")
    elif key.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{label} = {value!r}: expected an integer")
    elif key.kind is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{label} = {value!r}: expected a string")
        if key.choices and value not in key.choices:
            raise ScenarioError(f"{label} = {value!r}: allowed {', '.join(map(repr, key.choices))}")
    elif key.kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{label} = {value!r}: expected true or false")
    elif key.kind == "points":
        ok = isinstance(value, list) and all(
            isinstance(p, list)
            and len(p) == 2
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in p)
            for p in value
        )
        if not ok:
            raise ScenarioError(f"{label}: expected a list of [north_m, east_m] pairs")
        value = [[float(a), float(b)] for a, b in value]
    if key.kind in (float, int):
        lo_bad = key.lo is not None and (value <= key.lo if key.lo_open else value < key.lo)
        hi_bad = key.hi is not None and value > key.hi
        if lo_bad or hi_bad:
            lo = "-inf" if key.lo is None else f"{key.lo:g}"
            hi = "inf" if key.hi is None else f"{key.hi:g}"
            br = "(" if key.lo_open else "["
            raise ScenarioError(f"{label} = {value!r}: allowed range {br}{lo}, {hi}] {key.unit}".rstrip())
    return value


# ------------------------------------------------------------------ table readers
def _plain(value: Any) -> Any:
    """``value`` with numpy arrays and scalars (also nested in lists) as Python numbers."""
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(v) for v in value)
    return value


def show(value: Any) -> str:
    """A value as printed in a message: plain numbers (``94.99``, not ``np.float64(94.99)``),
    cut to 80 characters."""
    text = repr(_plain(value))
    return text if len(text) <= 80 else text[:77] + "..."


def _range(lo: float, hi: float, lo_open: bool = False) -> str:
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"


def check_table(cfg: Any, where: str, allowed: Iterable[str], required: Iterable[str] = ()) -> dict:
    """Check that ``cfg`` is a table with only ``allowed`` keys and every ``required`` one.

    Parameters
    ----------
    cfg : mapping
        The scenario table.
    where : str
        Its dotted path, for the messages (``world.random_field``, ``sensors.gnss``).
    allowed : iterable of str
        Known keys (listed in this order by the message on an unknown key).
    required : iterable of str
        Keys that must be present.

    Returns
    -------
    dict
        A copy of ``cfg``.

    Raises
    ------
    ScenarioError
        Not a table, an unknown key (the first, with the allowed ones) or a missing key.
    """
    if not isinstance(cfg, Mapping):
        raise ScenarioError(f"{where} must be a table, got {type(cfg).__name__}")
    allowed = tuple(allowed)
    unknown = [k for k in cfg if k not in allowed]
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}: unknown key; allowed keys: {', '.join(allowed)}")
    missing = [k for k in required if k not in cfg]
    if missing:
        raise ScenarioError(f"missing key {where}.{missing[0]}")
    return dict(cfg)


def _contains_bool_or_str(raw: Any) -> bool:
    if isinstance(raw, (list, tuple)):
        return any(isinstance(v, (bool, str, bytes)) or _contains_bool_or_str(v) for v in raw)
    return False


def get_array(
    cfg: Mapping[str, Any],
    key: str,
    where: str,
    shape: tuple[int, ...],
    default: Any = None,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
) -> NDArray[np.float64]:
    """``cfg[key]`` (or ``default``) as a finite float array of ``shape`` within ``[lo, hi]``.

    A scalar is accepted for shape ``()``. Booleans and strings are rejected.

    Parameters
    ----------
    cfg : mapping
        The scenario table.
    key : str
        Key to read.
    where : str
        Dotted path of the table, for the messages.
    shape : tuple of int
        Required shape.
    default : object, optional
        Used when the key is absent; None makes the key required.
    lo, hi : float
        Inclusive bounds on every element (``lo`` exclusive when ``lo_open``).
    lo_open : bool
        Whether the lower bound is exclusive.

    Returns
    -------
    ndarray
        A new float64 array.

    Raises
    ------
    ScenarioError
        Missing key, wrong type or shape, non-finite or out-of-range value.
    """
    if key not in cfg and default is None:
        raise ScenarioError(f"missing key {where}.{key}")
    raw = cfg.get(key, default)
    name = f"{where}.{key}"
    rng = _range(lo, hi, lo_open)
    if isinstance(raw, (str, bytes, bool)) or _contains_bool_or_str(raw):
        raise ScenarioError(f"{name} = {show(raw)}: not numeric; expected numbers in {rng}")
    try:
        arr = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} = {show(raw)}: not numeric; expected numbers in {rng}") from None
    if arr.shape != tuple(shape):
        want = "a number" if shape == () else f"an array of shape {tuple(shape)}"
        raise ScenarioError(f"{name} = {show(raw)}: shape {arr.shape}; expected {want}")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{name} = {show(raw)}: not finite; allowed range {rng}")
    below = arr <= lo if lo_open else arr < lo
    if np.any(below) or np.any(arr > hi):
        raise ScenarioError(f"{name} = {show(raw)}: out of range; allowed range {rng}")
    return arr


def get_float(
    cfg: Mapping[str, Any],
    key: str,
    where: str,
    default: float | None = None,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
) -> float:
    """A finite number ``cfg[key]`` (or ``default``; None makes it required) in ``[lo, hi]``
    (``(lo, hi]`` when ``lo_open``), as a Python float (see :func:`get_array`)."""
    return float(get_array(cfg, key, where, (), default, lo, hi, lo_open))


def get_int(
    cfg: Mapping[str, Any], key: str, where: str, default: int | None = None, lo: int = 0, hi: int = 2**63 - 1
) -> int | None:
    """An integer ``cfg[key]`` (or ``default``, which may be None) within ``[lo, hi]``."""
    if key not in cfg:
        return default
    v = cfg[key]
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ScenarioError(f"{where}.{key} = {show(v)}: expected an integer in [{lo}, {hi}]")
    if not lo <= int(v) <= hi:
        raise ScenarioError(f"{where}.{key} = {show(v)}: out of range; allowed range [{lo}, {hi}]")
    return int(v)


def get_interval(cfg: Mapping[str, Any], key: str, where: str) -> tuple[float, float]:
    """A required list ``[a, b]`` of finite numbers with ``a < b``."""
    a, b = get_array(cfg, key, where, (2,))
    if not a < b:
        raise ScenarioError(f"{where}.{key} = [{a:g}, {b:g}]: must be increasing")
    return float(a), float(b)


def get_choice(cfg: Mapping[str, Any], key: str, where: str, default: str, choices: Iterable[str]) -> str:
    """A string option ``cfg[key]`` (or ``default``) that must be one of ``choices``."""
    choices = tuple(choices)
    value = cfg.get(key, default)
    if not isinstance(value, str) or value not in choices:
        raise ScenarioError(f"{where}.{key} = {show(value)}: not allowed; choose one of {', '.join(choices)}")
    return value


def get_bool(cfg: Mapping[str, Any], key: str, where: str, default: bool) -> bool:
    """A boolean ``cfg[key]`` (or ``default``)."""
    value = cfg.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"{where}.{key} = {show(value)}: expected true or false")
    return value


def get_list(cfg: Mapping[str, Any], key: str, where: str) -> list:
    """A list ``cfg[key]`` (empty when absent)."""
    v = cfg.get(key, [])
    if not isinstance(v, (list, tuple)):
        raise ScenarioError(f"{where}.{key} must be a list of tables, got {type(v).__name__}")
    return list(v)


# ------------------------------------------------------------ dataclass fields
def freeze(value: Any, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    """``value`` as a read-only finite float array of ``shape`` (ConfigError otherwise)."""
    arr = np.array(value, dtype=float)
    if arr.shape != tuple(shape) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite with shape {tuple(shape)}, got {show(value)}")
    arr.setflags(write=False)
    return arr


def as_scalar(value: Any, name: str, lo: float = 0.0, lo_open: bool = False) -> float:
    """``value`` as a finite float ``>= lo`` (``> lo`` when ``lo_open``); ConfigError otherwise."""
    v = float(value)
    if not (math.isfinite(v) and (v > lo if lo_open else v >= lo)):
        raise ConfigError(f"{name} must be finite and {'>' if lo_open else '>='} {lo:g}, got {show(value)}")
    return v


def as_vector(value: Any, size: int, name: str) -> NDArray[np.float64]:
    """``value`` (a scalar is repeated) as a read-only finite float vector of ``size``
    (ConfigError otherwise)."""
    arr = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.full(size, value)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be {size} finite numbers, got {show(value)}")
    arr.setflags(write=False)
    return arr
