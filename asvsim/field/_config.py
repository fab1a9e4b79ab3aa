"""Validation helpers for the [world] table of a scenario (one-line ScenarioErrors).

Every helper names the offending key by its dotted path (``world.dipoles[1].moment_Am2``)
and the allowed range, so a user can find the mistake in the file.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import ScenarioError


def check_table(cfg: Any, where: str, allowed: Iterable[str], required: Iterable[str] = ()) -> dict:
    """Check that ``cfg`` is a table with only ``allowed`` keys and every ``required`` one."""
    if not isinstance(cfg, Mapping):
        raise ScenarioError(f"{where} must be a table, got {type(cfg).__name__}")
    allowed = tuple(allowed)
    unknown = [k for k in cfg if k not in allowed]
    if unknown:
        raise ScenarioError(f"unknown key {where}.{unknown[0]}; allowed keys: {', '.join(allowed)}")
    missing = [k for k in required if k not in cfg]
    if missing:
        raise ScenarioError(f"missing key {where}.{missing[0]}")
    return dict(cfg)


def get_float(
    cfg: Mapping,
    key: str,
    where: str,
    default: float | None = None,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
) -> float:
    """A finite float ``cfg[key]`` (or ``default``) within ``[lo, hi]`` (``(lo, hi]`` if open)."""
    if key not in cfg:
        if default is None:
            raise ScenarioError(f"missing key {where}.{key}")
        return float(default)
    v = cfg[key]
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"{where}.{key} must be a number, got {v!r}")
    v = float(v)
    bad_lo = v <= lo if lo_open else v < lo
    if not math.isfinite(v) or bad_lo or v > hi:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise ScenarioError(f"{where}.{key} = {v!r} is outside {rng}")
    return v


def get_int(
    cfg: Mapping, key: str, where: str, default: int | None = None, lo: int = 0, hi: int = 2**63 - 1
) -> int | None:
    """An integer ``cfg[key]`` (or ``default``, which may be None) within ``[lo, hi]``."""
    if key not in cfg:
        return default
    v = cfg[key]
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ScenarioError(f"{where}.{key} must be an integer, got {v!r}")
    if not lo <= int(v) <= hi:
        raise ScenarioError(f"{where}.{key} = {v!r} is outside [{lo}, {hi}]")
    return int(v)


def get_vector(
    cfg: Mapping, key: str, where: str, n: int, default: Iterable[float] | None = None
) -> NDArray[np.float64]:
    """A list of ``n`` finite numbers ``cfg[key]`` (or ``default``) as an array."""
    if key not in cfg:
        if default is None:
            raise ScenarioError(f"missing key {where}.{key}")
        return np.asarray(tuple(default), float)
    v = cfg[key]
    ok = isinstance(v, (list, tuple, np.ndarray)) and len(v) == n
    if ok:
        ok = all(not isinstance(x, bool) and isinstance(x, (int, float, np.integer, np.floating)) for x in v)
    if not ok:
        raise ScenarioError(f"{where}.{key} must be a list of {n} numbers, got {v!r}")
    a = np.asarray(v, float)
    if not np.all(np.isfinite(a)):
        raise ScenarioError(f"{where}.{key} must be finite, got {v!r}")
    return a


def get_interval(cfg: Mapping, key: str, where: str) -> tuple[float, float]:
    """A list ``[a, b]`` of finite numbers with ``a < b``."""
    a, b = get_vector(cfg, key, where, 2)
    if not a < b:
        raise ScenarioError(f"{where}.{key} = [{a:g}, {b:g}] must be increasing")
    return float(a), float(b)


def get_list(cfg: Mapping, key: str, where: str) -> list:
    """A list ``cfg[key]`` (empty when absent)."""
    v = cfg.get(key, [])
    if not isinstance(v, (list, tuple)):
        raise ScenarioError(f"{where}.{key} must be a list of tables, got {type(v).__name__}")
    return list(v)
