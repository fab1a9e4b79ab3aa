"""Planning a sweep: parameters from the command line, the validated grid, runs grouped into tasks.

A sweep is planned and validated in full before anything runs (:func:`plan_sweep`): every
grid point is built with :meth:`Scenario.with_overrides`, so an unknown key or a value the
schema rejects stops it with the scenario's one-line :class:`~asvsim.errors.ScenarioError`.
"""

from __future__ import annotations

import hashlib
import itertools
import tomllib
from dataclasses import dataclass
from typing import Any

import numpy as np

from asvsim.errors import ScenarioError, SweepError
from asvsim.mission.scenario import Scenario
from asvsim.mission.schema import EXTERNAL_TABLES, SCHEMA
from asvsim.sweep.missions import batch_limit, metric_names

SEED_COLUMN = "seed"
STATUS_COLUMNS = ("completed", "error")


# --- parameters -----------------------------------------------------------------------------


def parse_value(token: str) -> Any:
    """A command-line value as a TOML scalar (number, string, boolean); a bare word is a string."""
    token = token.strip()
    try:
        return tomllib.loads(f"v = {token}")["v"]
    except tomllib.TOMLDecodeError:
        return token


def _split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` on commas outside double or single quotes."""
    out, cur, quote = [], [], ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == ",":
            out.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur))
    return out


def parse_param(text: str) -> tuple[str, list[Any]]:
    """``table.key=V1,V2,...`` -> (key, [values]) (SweepError on bad syntax)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SweepError(f"--param {text!r}: expected table.key=V1,V2,...")
    tokens = _split_values(values)
    if any(not t.strip() for t in tokens):
        raise SweepError(f"--param {text!r}: empty value in the list")
    return key, [parse_value(t) for t in tokens]


def format_value(v: Any) -> str:
    """Canonical CSV text of a parameter value (floats by repr, so rows round-trip exactly)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


NAVIGATION_TABLES = ("sensors.attitude", "sensors.gnss", "navigation")  # they shape the EKF loop


def _check_key(key: str) -> None:
    """Refuse keys that cannot change a sweep's tracking runs (the survey is not built)."""
    table = key.split(".", 1)[0]
    if table in EXTERNAL_TABLES and not any(key.startswith(t + ".") for t in NAVIGATION_TABLES):
        raise ScenarioError(
            f"parameter {key!r}: does not change the tracking runs of a sweep (no survey is built); "
            f"sweepable: the tables {', '.join(SCHEMA)} and {', '.join(NAVIGATION_TABLES)}"
        )


def _check_navigation(s: Scenario, keys: list[str]) -> None:
    """Validate the sensor and EKF tables the way the navigation loop will read them."""
    if any(k.startswith(t + ".") for k in keys for t in NAVIGATION_TABLES):
        from asvsim.mission.navigation_loop import navigation_params

        navigation_params(s, s.seed)


# --- plan -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    """One mission of a sweep: grid point ``point`` with seed ``seed``."""

    index: int
    point: int
    seed: int


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep.

    Attributes
    ----------
    base : Scenario
        The scenario every grid point overrides.
    keys : tuple of str
        The swept dotted keys, in command-line order.
    points : list of Scenario
        One validated scenario per grid point (cartesian product, last key fastest).
    labels : list of tuple of str
        Canonical text of each point's values (the parameter columns of sweep.csv).
    n_seeds : int
        K: grid point p runs with seeds ``points[p].seed + 0 .. K-1`` (the scenario's seed,
        unless ``scenario.seed`` itself is swept).
    """

    base: Scenario
    keys: tuple
    points: list
    labels: list
    n_seeds: int

    @property
    def runs(self) -> list[Run]:
        """Every run, grid point major, seed minor."""
        k = self.n_seeds
        return [Run(p * k + j, p, pt.seed + j) for p, pt in enumerate(self.points) for j in range(k)]

    def row_key(self, run: Run) -> tuple[str, ...]:
        """The identity of a run's row: parameter texts and seed."""
        return (*self.labels[run.point], str(run.seed))

    @property
    def columns(self) -> list[str]:
        """Header of sweep.csv."""
        return [*self.keys, SEED_COLUMN, *metric_names(), *STATUS_COLUMNS]

    def fingerprint(self) -> str:
        """SHA-256 of the base scenario (raw document and waypoints): what rows depend on."""
        h = hashlib.sha256(self.base.to_toml().encode())
        h.update(np.ascontiguousarray(self.base.waypoints()).tobytes())
        return h.hexdigest()


def plan_sweep(scenario: Scenario, params: list[tuple[str, list[Any]]], n_seeds: int = 1) -> SweepPlan:
    """Validate every grid point of a sweep before anything runs.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    params : list of (key, values)
        Dotted scenario keys and their values (see :func:`parse_param`).
    n_seeds : int
        Seeds per grid point (>= 1).

    Returns
    -------
    SweepPlan

    Raises
    ------
    ScenarioError
        Unknown key, a value the schema rejects (the scenario's one-line message).
    SweepError
        Repeated key or a bad seed count.
    """
    if n_seeds < 1:
        raise SweepError(f"--seeds {n_seeds}: need at least 1")
    keys = [k for k, _ in params]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise SweepError(f"--param {dup[0]} given more than once")
    for k in keys:
        _check_key(k)
    points, labels = [], []
    for combo in itertools.product(*[vals for _, vals in params]):
        s = scenario.with_overrides(dict(zip(keys, combo, strict=True)))
        _check_navigation(s, keys)
        s.waypoints()  # cached: workers never need the plan file
        points.append(s)
        labels.append(tuple(format_value(_validated(s, k)) for k in keys))
    return SweepPlan(scenario, tuple(keys), points, labels, int(n_seeds))


def _validated(s: Scenario, key: str) -> Any:
    node: Any = s.cfg
    for part in key.split("."):
        node = node[part]
    if isinstance(node, (list, tuple)):  # e.g. sensors.gnss.noise_m = [0.5, 1.0]: not a scalar
        raise ScenarioError(f"parameter {key!r}: sweeps take scalar values, got {node!r}")
    return node


# --- tasks ----------------------------------------------------------------------------------


def group_runs(plan: SweepPlan, runs: list[Run], runs_per_task: int) -> list[list[Run]]:
    """Chunks of at most ``runs_per_task`` runs (and :func:`batch_limit`) that can share one batch."""

    def batch_key(r: Run) -> tuple:
        c = plan.points[r.point].cfg["scenario"]
        return c["dt_s"], c["record_rate_Hz"], c["max_duration_s"]

    groups: dict[tuple, list[Run]] = {}
    for r in runs:
        groups.setdefault(batch_key(r), []).append(r)
    out = []
    for g in groups.values():
        size = min(runs_per_task, batch_limit(plan.points[g[0].point]))
        out += [g[i : i + size] for i in range(0, len(g), size)]
    return out
