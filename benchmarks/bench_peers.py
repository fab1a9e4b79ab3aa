"""asvsim against its peers (issue #19): one table of accuracy and time ratios per method and case.

Groups of cases (``--only GROUP``, repeatable; default all):

- ``kernels``: the forward kernels against harmonica's parallel numba kernels,
  ``harmonica.dipole_magnetic`` and ``harmonica.prism_magnetic`` (``field="b"``,
  ``parallel=True``): 100 dipoles x 1e5 points, 12 prisms x 1e5 points, and small calls
  where overhead matters (5 dipoles x 1e3 points, 1 prism x 1e3 points). Each case runs on
  two surveys: asvsim's own (the lawnmower lines of :func:`asvsim.guidance.patterns.lawnmower`,
  sampled every metre) and one drawn by the independent generator :func:`scatter_survey` of
  this script (jittered lines at a random heading, wave-like sensor depth).

Frames: asvsim works in NED (x north, y east, z down); harmonica in (easting, northing,
upward). Points, sources, moments and magnetisations are converted ``(n, e, d) -> (e, n, -d)``
and harmonica's ``(b_e, b_n, b_u)`` back to ``(b_n, b_e, -b_u)``; prisms ``(west, east, south,
north, bottom, top) = (e0, e1, n0, n1, -d1, -d0)``. Both use CODATA 2018's mu0 and give nT.

Timing: both libraries run on numba's thread pool, so ``numba.set_num_threads`` sets the
threads of both; each case is timed with every thread count of ``--threads`` (default 2 and 1).
Both are compiled (warm) before timing; the repeats interleave the two libraries (asvsim,
harmonica, asvsim, ...) and the table gives the best time of each and the median of the
per-repeat ratios ``harmonica time / asvsim time`` (> 1: asvsim faster) with its range, so a
slow spell of a shared machine does not favour either, and the ratio of the best times
(``best``; the least disturbed estimate on a loaded machine). Small calls are repeated within
a round (:data:`MIN_ROUND_S`). ``max rel diff`` is
``max |B_asvsim - B_harmonica| / max |B_harmonica|``. The load average is printed. ``--compile``
also measures the cold compile time of asvsim's kernels (a subprocess with an empty
``NUMBA_CACHE_DIR``; later runs load them from numba's cache) beside harmonica's (it does not
cache: every new process compiles).

The peers are the optional ``bench`` extra (harmonica, verde, gstools); a missing peer is
reported and its rows skipped. Add a group: write ``def group_NAME(args) -> list[Row]`` and
register it in :data:`GROUPS`.

Run: ``.venv/bin/python benchmarks/bench_peers.py [--only kernels] [--repeats 5] [--threads 2 1]
[--compile]``
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from asvsim.field.kernels import dipole_field, prism_field
from asvsim.guidance.patterns import lawnmower

#: Survey area half-width (m) of both survey generators; sources lie inside it.
AREA_HALF_M = 1000.0
#: Line spacing (m) of the surveys.
LINE_SPACING_M = 20.0
#: Seed of the benchmark's random draws (surveys and sources).
SEED = 19


@dataclass
class Row:
    """One line of the table."""

    group: str
    case: str
    survey: str
    threads: int
    asvsim_s: float
    peer_s: float
    ratio_median: float
    ratio_min: float
    ratio_max: float
    ratio_best: float
    max_rel_diff: float
    peer: str


# ------------------------------------------------------------------------- surveys
def asvsim_survey(n_points: int) -> np.ndarray:
    """(n, 3) NED points along asvsim's lawnmower over the square area, every metre of line,
    sensor 0.5 m deep; the first ``n_points`` (the lines repeat if more are asked for)."""
    h = AREA_HALF_M
    wps = lawnmower([[-h, -h], [-h, h], [h, h], [h, -h]], LINE_SPACING_M, 0.0)
    legs = []
    for a, b in zip(wps[:-1], wps[1:], strict=True):
        n = max(2, int(np.hypot(*(b - a))))
        legs.append(a + (b - a) * np.linspace(0.0, 1.0, n, endpoint=False)[:, None])
    ne = np.concatenate(legs)
    ne = np.resize(ne, (n_points, 2))
    return np.column_stack([ne, np.full(n_points, 0.5)])


def scatter_survey(n_points: int, rng: np.random.Generator) -> np.ndarray:
    """Independent survey generator: lines at a random heading across the area, samples with
    along- and cross-line jitter (GNSS and steering noise), sensor depth 0.5 m plus waves."""
    heading = rng.uniform(0.0, np.pi)
    along = np.array([np.cos(heading), np.sin(heading)])
    across = np.array([-along[1], along[0]])
    n_lines = int(2 * AREA_HALF_M / LINE_SPACING_M)
    line = rng.integers(0, n_lines, n_points)
    s = rng.uniform(-AREA_HALF_M, AREA_HALF_M, n_points)
    c = (line - n_lines / 2) * LINE_SPACING_M + rng.normal(0.0, 1.5, n_points)
    ne = s[:, None] * along + c[:, None] * across
    depth = 0.5 + 0.2 * np.sin(2 * np.pi * s / 35.0) + rng.normal(0.0, 0.05, n_points)
    return np.column_stack([ne, depth])


def surveys(n_points: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(SEED)
    return {"asvsim": asvsim_survey(n_points), "scatter": scatter_survey(n_points, rng)}


# ------------------------------------------------------------------------- timing
#: Shortest timing round (s) of the slower library: small calls are repeated within a round
#: (the same count for both) so that timer resolution and single hiccups do not decide.
MIN_ROUND_S = 0.05


def _time(fn: Callable[[], object], calls: int) -> float:
    """Seconds per call of ``fn`` over ``calls`` back-to-back calls."""
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def compare(ours: Callable[[], np.ndarray], peer: Callable[[], np.ndarray], repeats: int) -> dict:
    """Warm both, then time ``repeats`` interleaved rounds; ratios are peer / ours per round."""
    a, b = ours(), peer()
    diff = float(np.abs(a - b).max() / np.abs(b).max())
    calls = max(1, math.ceil(MIN_ROUND_S / max(_time(ours, 1), _time(peer, 1))))
    ta, tb = [], []
    for _ in range(repeats):
        ta.append(_time(ours, calls))
        tb.append(_time(peer, calls))
    ratios = [y / x for x, y in zip(ta, tb, strict=True)]
    return {
        "asvsim_s": min(ta),
        "peer_s": min(tb),
        "ratio_median": statistics.median(ratios),
        "ratio_min": min(ratios),
        "ratio_max": max(ratios),
        "ratio_best": min(tb) / min(ta),
        "max_rel_diff": diff,
    }


def with_threads(n: int, fn: Callable[[], dict]) -> dict:
    before = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        return fn()
    finally:
        numba.set_num_threads(before)


# ------------------------------------------------------------------------- kernels
def _to_enu(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, 3) NED -> the (east, north, up) tuple harmonica takes."""
    return a[:, 1].copy(), a[:, 0].copy(), -a[:, 2]


def _from_enu(be: np.ndarray, bn: np.ndarray, bu: np.ndarray) -> np.ndarray:
    return np.column_stack([bn, be, -bu])


def dipole_sources(k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """k dipoles inside the area, 2-50 m deep, moments ~ N(0, 1e3 A m^2) per component."""
    pos = np.column_stack([rng.uniform(-AREA_HALF_M, AREA_HALF_M, (k, 2)), rng.uniform(2.0, 50.0, k)])
    return pos, rng.normal(0.0, 1e3, (k, 3))


def prism_sources(k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """k prisms inside the area: 20-200 m wide, tops 10-60 m deep, 20-150 m tall, M ~ N(0, 2 A/m)."""
    lo = np.column_stack([rng.uniform(-0.8 * AREA_HALF_M, 0.7 * AREA_HALF_M, (k, 2)), rng.uniform(10, 60, k)])
    size = np.column_stack([rng.uniform(20, 200, (k, 2)), rng.uniform(20, 150, k)])
    ext = np.stack([lo, lo + size], -1)  # (k, 3, 2)
    return ext[:, 0], ext[:, 1], ext[:, 2], rng.normal(0.0, 2.0, (k, 3))


def group_kernels(args: argparse.Namespace) -> list[Row]:
    """Dipoles and prisms against harmonica (see the module doc)."""
    try:
        import harmonica as hm
    except ImportError:
        print("kernels: harmonica is not installed (the bench extra); skipped")
        return []
    rng = np.random.default_rng(SEED)
    cases = [("dipoles", 100, 100_000), ("prisms", 12, 100_000), ("dipoles", 5, 1_000), ("prisms", 1, 1_000)]
    rows = []
    for kind, k, n in cases:
        for survey, pts in surveys(n).items():
            coords = _to_enu(pts)
            if kind == "dipoles":
                pos, mom = dipole_sources(k, rng)
                pos_enu, mom_enu = _to_enu(pos), np.array(_to_enu(mom))

                def ours(pos=pos, mom=mom, pts=pts):
                    return dipole_field(pos, mom, pts)

                def peer(pos_enu=pos_enu, mom_enu=mom_enu, coords=coords):
                    return _from_enu(*hm.dipole_magnetic(coords, pos_enu, mom_enu, field="b", parallel=True))
            else:
                n_m, e_m, d_m, mag = prism_sources(k, rng)
                prisms = np.column_stack([e_m, n_m, -d_m[:, ::-1]])  # west east south north bottom top
                mag_enu = _to_enu(mag)

                def ours(n_m=n_m, e_m=e_m, d_m=d_m, mag=mag, pts=pts):
                    return prism_field(pts, n_m, e_m, d_m, mag)

                def peer(prisms=prisms, mag_enu=mag_enu, coords=coords):
                    return _from_enu(*hm.prism_magnetic(coords, prisms, mag_enu, field="b", parallel=True))

            for th in args.threads:
                r = with_threads(th, lambda ours=ours, peer=peer: compare(ours, peer, args.repeats))
                rows.append(Row("kernels", f"{k} {kind} x {n:.0e} points", survey, th, peer="harmonica", **r))
    return rows


#: Benchmark groups by name (``--only``); each returns its table rows.
GROUPS: dict[str, Callable[[argparse.Namespace], list[Row]]] = {"kernels": group_kernels}


# ------------------------------------------------------------------------- compile
COMPILE_PROBE = """
import time, numpy as np
t0 = time.perf_counter()
from asvsim.field.kernels import dipole_field, prism_field, prism_tensor
from asvsim.field import kernels_jit as kj
pts = np.zeros((kj.PARALLEL_MIN_DIPOLE_PAIRS, 3)) + 1.0
one = pts[:1]
b = ((0.0, 2.0), (0.0, 2.0), (3.0, 4.0))
out = {}
for name, f in [
    ("dipole serial", lambda: dipole_field([[0, 0, 5.0]], [[1.0, 0, 0]], one)),
    ("dipole parallel", lambda: dipole_field([[0, 0, 5.0]], [[1.0, 0, 0]], pts)),
    ("prism serial", lambda: prism_field(one, *b, [1.0, 0, 0])),
    ("prism parallel", lambda: prism_field(pts[:4096], *b, [1.0, 0, 0])),
    ("tensor serial", lambda: prism_tensor(one, *b)),
    ("tensor parallel", lambda: prism_tensor(pts[:4096], *b)),
]:
    t = time.perf_counter(); f(); out[name] = time.perf_counter() - t
if HARMONICA:
    import harmonica as hm
    c = (np.ones(10), np.ones(10), np.ones(10))
    t = time.perf_counter()
    hm.dipole_magnetic(c, (np.zeros(1), np.zeros(1), np.full(1, -5.0)), np.ones((3, 1)), field="b")
    out["harmonica dipole"] = time.perf_counter() - t
    t = time.perf_counter()
    hm.prism_magnetic(c, np.array([[0, 2.0, 0, 2.0, -4.0, -3.0]]), (np.ones(1),) * 3, field="b")
    out["harmonica prism"] = time.perf_counter() - t
print(repr(out))
"""


def compile_times() -> dict[str, float]:
    """First-call times in a fresh process with an empty numba cache (asvsim) and harmonica's."""
    try:
        import harmonica  # noqa: F401

        have = True
    except ImportError:
        have = False
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        code = f"HARMONICA = {have}\n" + COMPILE_PROBE
        cmd = [sys.executable, "-c", code]
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return eval(res.stdout.strip().splitlines()[-1])  # a dict literal printed by our own probe


# ------------------------------------------------------------------------- output
def print_table(rows: list[Row]) -> None:
    head = (
        f"{'group':8} {'case':28} {'survey':8} {'thr':>3} {'asvsim s':>9} {'peer s':>9} "
        f"{'ratio':>6} {'(min-max)':>14} {'best':>6} {'max rel diff':>12}  peer"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        span = f"({r.ratio_min:.2f}-{r.ratio_max:.2f})"
        print(
            f"{r.group:8} {r.case:28} {r.survey:8} {r.threads:3d} {r.asvsim_s:9.2e} {r.peer_s:9.2e} "
            f"{r.ratio_median:6.2f} {span:>14} {r.ratio_best:6.2f} {r.max_rel_diff:12.1e}  {r.peer}"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", choices=sorted(GROUPS), help="this group only (repeatable)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved timing rounds per case (default 5)")
    ap.add_argument("--threads", type=int, nargs="+", default=None, help="numba thread counts (default: 2 1)")
    ap.add_argument("--compile", action="store_true", help="also measure cold compile times")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    max_threads = numba.config.NUMBA_NUM_THREADS
    args.threads = args.threads or sorted({min(2, max_threads), 1}, reverse=True)
    if any(not 1 <= t <= max_threads for t in args.threads):
        ap.error(f"--threads must be between 1 and {max_threads} (NUMBA_NUM_THREADS)")
    print(
        f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores; "
        f"numba {numba.__version__}, threading layer chosen on first parallel call"
    )
    rows: list[Row] = []
    for name in args.only or sorted(GROUPS):
        rows += GROUPS[name](args)
    print_table(rows)
    print(
        "ratio = peer time / asvsim time, median of interleaved rounds (> 1: asvsim faster); "
        "best = peer best time / asvsim best time"
    )
    if args.compile:
        ct = compile_times()
        print("cold first-call times (s; asvsim: empty numba cache, compiled once then cached):")
        print("  " + ", ".join(f"{k} {v:.2f}" for k, v in ct.items()))
    if rows:
        print(f"threading layer: {numba.threading_layer()}")
    return 0 if all(math.isfinite(r.ratio_median) for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
