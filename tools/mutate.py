#!/usr/bin/env python
"""Mutation testing of asvsim's physics modules: small AST mutations, each run against the
test files that should catch it (docs/testing.md).

Why not mutmut: mutmut 3 mutates through trampolines and skips every decorated function
(mutmut/mutation/file_mutation.py), which is every numba ``@kernel`` in
asvsim/guidance/laws.py; and a numba-compiled caller cannot call a trampoline. This script
instead writes each mutant into a scratch copy of the package and runs pytest there in a fresh
process:

    python tools/mutate.py guidance             # every mutant of the target
    python tools/mutate.py calibration --sample 120 --seed 0
    python tools/mutate.py vessel --rerun build/mutate/vessel.json   # only the previous survivors
    python tools/mutate.py --list               # the targets, files and tests

Mutations (one per mutant): ``+ <-> -``, ``* <-> /``, ``** -> *``, ``// -> /``; comparisons
``< <-> <=``, ``> <-> >=``, ``== <-> !=``, ``in <-> not in``, ``is <-> is not``; unary minus
dropped; ``and <-> or``; ``True <-> False``; ``min <-> max``; a number c -> 2 c (0 -> 1).
Docstrings, strings, f-strings, annotations and decorators are not mutated, nor the lines
listed in a target's ``skip`` (input data such as the vessel presets: a test can only copy
them). A mutant is *killed* when the tests fail, *timeout* when they run over the limit
(counted as killed, as mutmut does), *survived* when they pass. Numba kernels run
uncompiled (``NUMBA_DISABLE_JIT=1``) for targets that hold kernels, so the mutated source is
what runs and no stale on-disk cache of a calling kernel hides a mutant. Each mutant runs in
a child forked from a parent that has imported numpy, scipy, numba and pytest but never
asvsim (so the child imports the mutated copy); the tests stop at the first failure (-x).

Results go to ``build/mutate/TARGET.json`` (every mutant, its diff line and status) and a
summary line to stdout.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import os
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT_DIR = ROOT / "build" / "mutate"
#: per-mutant time limit: this many times the clean run, at least MIN_TIMEOUT_S
TIMEOUT_FACTOR = 5.0
MIN_TIMEOUT_S = 60.0


@dataclasses.dataclass(frozen=True)
class Target:
    files: tuple[str, ...]
    tests: tuple[str, ...]
    no_jit: bool = False
    #: (file, first line, last line) ranges left unmutated, with the reason in docs/testing.md
    skip: tuple[tuple[str, int, int], ...] = ()


def _assignment_lines(path: str, names: tuple[str, ...]) -> tuple[tuple[str, int, int], ...]:
    """Line ranges of the module-level assignments to ``names`` in ``path``."""
    tree = ast.parse((ROOT / path).read_text())
    out = []
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if any(isinstance(t, ast.Name) and t.id in names for t in targets):
            out.append((path, node.lineno, node.end_lineno))
    return tuple(out)


CALIBRATION_MODULES = ("affine", "twod", "threed", "ellipsoid", "geometry", "diagnostics", "base")
CALIBRATION_FILES = tuple(f"asvsim/calibration/{n}.py" for n in CALIBRATION_MODULES)
TARGETS: dict[str, Target] = {
    "guidance": Target(
        ("asvsim/guidance/laws.py",),
        ("tests/test_physics_guidance.py", "tests/test_guidance.py"),
        no_jit=True,
    ),
    "vessel": Target(
        ("asvsim/vessel/params.py",),
        ("tests/test_physics_vessel.py", "tests/test_vessel.py"),
        skip=_assignment_lines("asvsim/vessel/params.py", ("KRISO", "COMPACT")),
    ),
    "sources": Target(
        ("asvsim/field/sources.py",),
        ("tests/test_field_sources.py", "tests/test_physics_sources.py"),
    ),
    "calibration": Target(
        CALIBRATION_FILES,
        (
            "tests/test_physics_calibration.py",
            "tests/test_calibration.py",
            "tests/test_ellipsoid.py",
        ),
    ),
}

_BINOP_SWAP = {
    ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
    ast.Pow: ast.Mult, ast.FloorDiv: ast.Div,
}  # fmt: skip
_CMP_SWAP = {
    ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq, ast.In: ast.NotIn, ast.NotIn: ast.In, ast.Is: ast.IsNot, ast.IsNot: ast.Is,
}  # fmt: skip


@dataclasses.dataclass
class Mutant:
    file: str
    line: int
    start: int  # byte offsets into the file
    end: int
    original: str
    replacement: str
    status: str = "pending"
    seconds: float = 0.0

    @property
    def key(self) -> str:
        return f"{self.file}:{self.line}:{self.start}:{self.replacement}"


def _excluded_nodes(tree: ast.AST) -> set[int]:
    """ids of nodes never mutated: docstrings, f-strings, annotations, decorators."""
    skip: set[int] = set()

    def mark(node):
        for sub in ast.walk(node):
            skip.add(id(sub))

    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Module)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                mark(body[0])
            if not isinstance(node, ast.Module):
                for d in node.decorator_list:
                    mark(d)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.returns is not None:
                    mark(node.returns)
                for a in [*node.args.args, *node.args.kwonlyargs, *node.args.posonlyargs]:
                    if a.annotation is not None:
                        mark(a.annotation)
        elif isinstance(node, ast.AnnAssign):
            mark(node.annotation)
        elif isinstance(node, ast.JoinedStr):
            mark(node)
    return skip


def _variants(node: ast.AST) -> list[ast.AST]:
    """Mutated copies of ``node`` (shallow: one change at this node)."""
    out: list[ast.AST] = []
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOP_SWAP:
        out.append(ast.BinOp(node.left, _BINOP_SWAP[type(node.op)](), node.right))
    elif isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in _CMP_SWAP:
        out.append(ast.Compare(node.left, [_CMP_SWAP[type(node.ops[0])]()], node.comparators))
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        out.append(node.operand)
    elif isinstance(node, ast.BoolOp):
        out.append(ast.BoolOp(ast.Or() if isinstance(node.op, ast.And) else ast.And(), node.values))
    elif isinstance(node, ast.Constant) and isinstance(node.value, bool):
        out.append(ast.Constant(not node.value))
    elif isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
        out.append(ast.Constant(2 * node.value if node.value != 0 else 1))
    elif isinstance(node, ast.Name) and node.id in ("min", "max"):
        out.append(ast.Name("max" if node.id == "min" else "min", ast.Load()))
    return out


def find_mutants(path: str, skip_lines: list[tuple[int, int]]) -> list[Mutant]:
    """Every mutant of the file ``path`` (relative to the repository)."""
    src = (ROOT / path).read_text()
    data = src.encode()
    line_starts = [0]
    for line in data.split(b"\n")[:-1]:
        line_starts.append(line_starts[-1] + len(line) + 1)
    tree = ast.parse(src)
    excluded = _excluded_nodes(tree)
    mutants = []
    for node in ast.walk(tree):
        if id(node) in excluded or not hasattr(node, "lineno") or node.end_lineno is None:
            continue
        if any(a <= node.lineno <= b for a, b in skip_lines):
            continue
        for new in _variants(node):
            start = line_starts[node.lineno - 1] + node.col_offset
            end = line_starts[node.end_lineno - 1] + node.end_col_offset
            original = data[start:end].decode()
            text = ast.unparse(new)
            replacement = text if isinstance(new, (ast.Constant, ast.Name)) else f"({text})"
            if replacement == original:
                continue
            candidate = data[:start] + replacement.encode() + data[end:]
            try:
                ast.parse(candidate)
            except SyntaxError:
                continue
            mutants.append(Mutant(path, node.lineno, start, end, original, replacement))
    return sorted(mutants, key=lambda m: (m.file, m.start, m.replacement))


def _scratch_copy() -> Path:
    """A copy of the package, the tests and the docs they read, to mutate in (caches left out)."""
    scratch = Path(tempfile.mkdtemp(prefix="asvsim-mutate-"))
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    shutil.copytree(ROOT / "asvsim", scratch / "asvsim", ignore=ignore)
    shutil.copytree(ROOT / "tests", scratch / "tests", ignore=ignore)
    shutil.copytree(ROOT / "docs", scratch / "docs", ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", scratch / "pyproject.toml")
    return scratch


#: third-party modules the parent imports once, so each forked mutant run starts warm
PRELOAD = ("numpy", "scipy.linalg", "scipy.optimize", "scipy.spatial", "numba", "pytest", "hypothesis",
           "matplotlib", "xarray", "pyproj", "gymnasium")  # fmt: skip


def _preload() -> None:
    import importlib

    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            pass


def _run_tests(scratch: Path, target: Target, timeout_s: float | None) -> tuple[str, float]:
    """Run the target's tests on the scratch copy in a forked child (asvsim is never imported
    in this parent, so the child imports the mutated source). Returns (status, seconds)."""
    tests = [t for t in target.tests if (scratch / t).exists()]
    args = ["-x", "-q", "-p", "no:cacheprovider", "-m", "not slow", *tests]
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:  # child
        try:
            os.chdir(scratch)
            sys.path.insert(0, str(scratch))
            sys.path.insert(0, str(scratch / "tests"))
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            import pytest

            rc = int(pytest.main(args))
        except BaseException:
            rc = 99
        os._exit(rc)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            rc = os.waitstatus_to_exitcode(status)
            return ("survived" if rc == 0 else "killed"), time.monotonic() - t0
        if timeout_s is not None and time.monotonic() - t0 > timeout_s:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            return "timeout", time.monotonic() - t0
        time.sleep(0.05)


def run(name: str, sample: int | None, seed: int, rerun: Path | None) -> dict:
    target = TARGETS[name]
    os.environ.update(MPLBACKEND="Agg")
    sys.dont_write_bytecode = True  # a same-size mutant within one second must not reuse a .pyc
    if target.no_jit:
        os.environ["NUMBA_DISABLE_JIT"] = "1"  # before numba is imported
    _preload()
    mutants: list[Mutant] = []
    for f in target.files:
        mutants += find_mutants(f, [(a, b) for p, a, b in target.skip if p == f])
    total = len(mutants)
    if rerun is not None:
        previous = {m["key"] for m in json.loads(rerun.read_text())["mutants"] if m["status"] == "survived"}
        mutants = [m for m in mutants if m.key in previous]
    elif sample is not None and sample < len(mutants):
        mutants = sorted(random.Random(seed).sample(mutants, sample), key=lambda m: (m.file, m.start))
    scratch = _scratch_copy()
    t_start = time.monotonic()
    try:
        status, clean_s = _run_tests(scratch, target, None)
        if status != "survived":
            raise SystemExit(f"{name}: the tests fail before any mutation; fix them first")
        timeout_s = max(MIN_TIMEOUT_S, TIMEOUT_FACTOR * clean_s)
        originals = {f: (scratch / f).read_bytes() for f in target.files}
        for i, m in enumerate(mutants):
            data = originals[m.file]
            (scratch / m.file).write_bytes(data[: m.start] + m.replacement.encode() + data[m.end :])
            try:
                m.status, m.seconds = _run_tests(scratch, target, timeout_s)
            finally:
                (scratch / m.file).write_bytes(data)
            where = f"{m.file}:{m.line} {m.original!r} -> {m.replacement!r}"
            print(f"[{i + 1}/{len(mutants)}] {m.status:8s} {where}", flush=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    counts = {s: sum(m.status == s for m in mutants) for s in ("killed", "timeout", "survived")}
    tested = len(mutants)
    summary = {
        "target": name,
        "files": list(target.files),
        "tests": list(target.tests),
        "mutants_total": total,
        "mutants_run": tested,
        "sample_seed": seed if sample is not None and rerun is None else None,
        "rerun_of": str(rerun) if rerun else None,
        **counts,
        "kill_rate": (counts["killed"] + counts["timeout"]) / tested if tested else None,
        "clean_run_s": round(clean_s, 1),
        "runtime_s": round(time.monotonic() - t_start, 1),
        "mutants": [{**dataclasses.asdict(m), "key": m.key} for m in mutants],
    }
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("target", nargs="?", choices=sorted(TARGETS))
    ap.add_argument("--sample", type=int, help="run a random sample of this many mutants")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sample")
    ap.add_argument("--rerun", type=Path, help="a previous result JSON: run only its survivors")
    ap.add_argument("--list", action="store_true", help="list the targets and their mutant counts")
    ap.add_argument("--out", type=Path, help="result JSON (default build/mutate/TARGET.json)")
    args = ap.parse_args(argv)
    if args.list or args.target is None:
        for name, t in TARGETS.items():
            n = sum(len(find_mutants(f, [(a, b) for p, a, b in t.skip if p == f])) for f in t.files)
            print(f"{name}: {n} mutants in {', '.join(t.files)}; tests {', '.join(t.tests)}")
        return 0
    summary = run(args.target, args.sample, args.seed, args.rerun)
    out = args.out or OUT_DIR / f"{args.target}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=1))
    rate = summary["kill_rate"]
    print(
        f"{args.target}: {summary['mutants_run']} of {summary['mutants_total']} mutants run, "
        f"{summary['killed']} killed, {summary['timeout']} timeout, {summary['survived']} survived, "
        f"kill rate {'-' if rate is None else f'{100 * rate:.1f} %'}, {summary['runtime_s']:.0f} s -> {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
