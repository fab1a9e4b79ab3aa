"""Validation helpers shared by the sensor ``from_config`` constructors.

Every helper raises :class:`~asvsim.errors.ScenarioError` with a one-line message that names
the key (prefixed by the scenario section, e.g. ``magnetometer.hard_iron_nT``), the value and
the allowed range.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import ConfigError, ScenarioError


def check_keys(cfg: Mapping[str, Any], allowed: Iterable[str], section: str) -> None:
    """Reject keys of ``cfg`` that are not in ``allowed``.

    Parameters
    ----------
    cfg : mapping
        The scenario table.
    allowed : iterable of str
        Known keys.
    section : str
        Name of the table, used in the error message.

    Raises
    ------
    ScenarioError
        For the first unknown key, listing the allowed ones.
    """
    if not isinstance(cfg, Mapping):
        raise ScenarioError(f"{section}: expected a table of keys, got {type(cfg).__name__}")
    allowed = tuple(allowed)
    for key in cfg:
        if key not in allowed:
            raise ScenarioError(f"{section}.{key}: unknown key; allowed keys: {', '.join(sorted(allowed))}")


def _fmt(value: Any) -> str:
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 80 else text[:77] + "..."


def get_array(
    cfg: Mapping[str, Any],
    key: str,
    section: str,
    shape: tuple[int, ...],
    default: Any = None,
    lo: float = -np.inf,
    hi: float = np.inf,
    lo_open: bool = False,
) -> NDArray[np.float64]:
    """Read ``cfg[key]`` (or ``default``) as a finite float array of ``shape`` in [lo, hi].

    A scalar is accepted for shape ``()``. Booleans and strings are rejected.

    Parameters
    ----------
    cfg : mapping
        The scenario table.
    key : str
        Key to read.
    section : str
        Table name for messages.
    shape : tuple of int
        Required shape.
    default : object, optional
        Used when the key is absent.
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
        Wrong type, shape, non-finite or out-of-range value.
    """
    raw = cfg.get(key, default)
    name = f"{section}.{key}"
    rng_text = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if isinstance(raw, (str, bytes, bool)) or _contains_bool_or_str(raw):
        raise ScenarioError(f"{name}: {_fmt(raw)} is not numeric; expected numbers in {rng_text}")
    try:
        arr = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name}: {_fmt(raw)} is not numeric; expected numbers in {rng_text}") from None
    if arr.shape != tuple(shape):
        want = "a number" if shape == () else f"an array of shape {tuple(shape)}"
        raise ScenarioError(f"{name}: {_fmt(raw)} has shape {arr.shape}; expected {want}")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{name}: {_fmt(raw)} is not finite; allowed range {rng_text}")
    below = arr <= lo if lo_open else arr < lo
    if np.any(below) or np.any(arr > hi):
        raise ScenarioError(f"{name}: {_fmt(raw)} is out of range; allowed range {rng_text}")
    return arr


def get_float(
    cfg: Mapping[str, Any],
    key: str,
    section: str,
    default: float,
    lo: float = -np.inf,
    hi: float = np.inf,
    lo_open: bool = False,
) -> float:
    """Read a scalar with :func:`get_array` and return it as a Python float."""
    return float(get_array(cfg, key, section, (), default, lo, hi, lo_open))


def get_choice(cfg: Mapping[str, Any], key: str, section: str, default: str, choices: Iterable[str]) -> str:
    """Read a string option that must be one of ``choices``."""
    choices = tuple(choices)
    value = cfg.get(key, default)
    if not isinstance(value, str) or value not in choices:
        raise ScenarioError(
            f"{section}.{key}: {_fmt(value)} is not allowed; choose one of {', '.join(choices)}"
        )
    return value


def _contains_bool_or_str(raw: Any) -> bool:
    if isinstance(raw, (list, tuple)):
        return any(isinstance(v, (bool, str, bytes)) or _contains_bool_or_str(v) for v in raw)
    return False


def as_vector(value: Any, size: int, name: str) -> NDArray[np.float64]:
    """Convert a dataclass field to a read-only finite float vector of ``size`` (ValueError)."""
    arr = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.full(size, value)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be {size} finite numbers, got {_fmt(value)}")
    arr.setflags(write=False)
    return arr


def freeze(value: Any, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    """Convert to a read-only finite float array of ``shape`` (ValueError otherwise)."""
    arr = np.array(value, dtype=float)
    if arr.shape != tuple(shape) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite with shape {tuple(shape)}, got {_fmt(value)}")
    arr.setflags(write=False)
    return arr
