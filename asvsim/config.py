"""Declarative configuration keys and their validation (one copy for every table).

A :class:`Key` states a configuration value's type, default, unit, allowed range and meaning.
The modules that own a table declare its keys next to the code that uses them
(:data:`asvsim.guidance.laws.GUIDANCE_KEYS`, :data:`asvsim.control.laws.CONTROL_KEYS`); the
scenario schema (:mod:`asvsim.mission.schema`) assembles them, and the environments and the
control design read the same defaults through :func:`defaults`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from asvsim.errors import ScenarioError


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
