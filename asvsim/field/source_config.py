"""Parsing of the anomaly-source tables of a scenario's [world] (and of truth.json's sources).

Each ``*_args`` function checks one table (keys, types, ranges; a one-line ScenarioError naming
``where.key``) and returns the keyword arguments of the source's constructor; the classes'
``from_config`` in :mod:`asvsim.field.sources` build from them. Consistency the constructors
check themselves (a prism's lower < upper, a random field's wavenumber band) is left to them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from asvsim.config import check_table, get_array, get_float, get_int, get_interval, show
from asvsim.errors import ScenarioError

#: Keys of a dipole table (besides ``type``); all required.
DIPOLE_KEYS = ("position_m", "moment_Am2")
#: Keys of a prism table (besides ``type``); all required.
PRISM_KEYS = ("north_m", "east_m", "down_m", "magnetization_Am")
#: Keys of a random-field table (besides ``type``).
RANDOM_FIELD_KEYS = (
    "amplitude_nT",
    "correlation_length_m",
    "spectral_exponent",
    "depth_m",
    "extent_m",
    "n_modes",
    "inclination_deg",
    "declination_deg",
    "min_wavelength_m",
    "seed",
)
#: The random-field keys without a default.
RANDOM_FIELD_REQUIRED = ("amplitude_nT", "correlation_length_m")


def check_type(cfg: Mapping, kind: str, where: str) -> None:
    """A ``type`` key, when given, must name ``kind``."""
    if "type" in cfg and cfg["type"] != kind:
        raise ScenarioError(f"{where}.type = {show(cfg['type'])}, expected {kind!r}")


def dipole_args(cfg: Mapping, where: str, kind: str = "dipole") -> dict[str, Any]:
    """``position_m`` and ``moment_Am2`` (3 numbers each) of a dipole table."""
    cfg = check_table(cfg, where, ("type", *DIPOLE_KEYS), DIPOLE_KEYS)
    check_type(cfg, kind, where)
    return {key: get_array(cfg, key, where, (3,)) for key in DIPOLE_KEYS}


def prism_args(cfg: Mapping, where: str, kind: str = "prism") -> dict[str, Any]:
    """The three increasing extents and the magnetisation of a prism table."""
    cfg = check_table(cfg, where, ("type", *PRISM_KEYS), PRISM_KEYS)
    check_type(cfg, kind, where)
    args: dict[str, Any] = {key: get_interval(cfg, key, where) for key in PRISM_KEYS[:3]}
    args["magnetization_Am"] = get_array(cfg, "magnetization_Am", where, (3,))
    return args


def random_field_args(
    cfg: Mapping,
    where: str,
    default_direction_deg: tuple[float, float] = (90.0, 0.0),
    kind: str = "random_field",
) -> dict[str, Any]:
    """The constructor keywords of a random-field table; the magnetisation direction defaults
    to ``default_direction_deg`` (inclination, declination), ``seed`` to None."""
    cfg = check_table(cfg, where, ("type", *RANDOM_FIELD_KEYS), RANDOM_FIELD_REQUIRED)
    check_type(cfg, kind, where)
    mw = cfg.get("min_wavelength_m")
    return {
        "amplitude_nT": get_float(cfg, "amplitude_nT", where, lo=0.0, hi=1e6),
        "correlation_length_m": get_float(cfg, "correlation_length_m", where, lo=0.0, hi=1e6, lo_open=True),
        "spectral_exponent": get_float(cfg, "spectral_exponent", where, 3.0, lo=0.0, hi=20.0),
        "depth_m": get_float(cfg, "depth_m", where, 20.0, lo=0.0, hi=1e5, lo_open=True),
        "extent_m": get_float(cfg, "extent_m", where, 2000.0, lo=0.0, hi=1e7, lo_open=True),
        "n_modes": get_int(cfg, "n_modes", where, 400, lo=1, hi=100_000),
        "inclination_deg": get_float(cfg, "inclination_deg", where, default_direction_deg[0], -90.0, 90.0),
        "declination_deg": get_float(cfg, "declination_deg", where, default_direction_deg[1], -360.0, 360.0),
        "min_wavelength_m": None
        if mw is None
        else get_float(cfg, "min_wavelength_m", where, lo=0.0, hi=1e7, lo_open=True),
        "seed": get_int(cfg, "seed", where, None, lo=0),
    }


def typed_items(items: Sequence[Mapping], where: str, kinds: Iterable[str]) -> list[tuple[str, Mapping, str]]:
    """``(type, table, where[i])`` of a list of source tables that each carry a known ``type``."""
    kinds = tuple(kinds)
    if not isinstance(items, (list, tuple)):
        raise ScenarioError(f"{where} must be a list of tables")
    out = []
    for i, item in enumerate(items):
        w = f"{where}[{i}]"
        if not isinstance(item, Mapping) or "type" not in item:
            raise ScenarioError(f"{w} must be a table with a 'type' key")
        if item["type"] not in kinds:
            raise ScenarioError(f"{w}.type = {show(item['type'])} is unknown; allowed: {', '.join(kinds)}")
        out.append((item["type"], item, w))
    return out
