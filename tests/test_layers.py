"""The package's import graph follows the layers of docs/architecture.md and has no cycle.

Imports are read with ``ast`` from the source (module level and inside functions alike; an
``if TYPE_CHECKING:`` block is for type names only and is skipped), so the test needs nothing
imported and fails on the line that breaks the rule.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "asvsim"

#: Bottom to top (docs/architecture.md, "Layers"). A module may import its own layer and the
#: layers below it. ``asvsim`` itself (the lazy facade of the public API) is not in a layer.
LAYERS = (
    ("base", ("errors", "jit", "rng", "io", "frames", "geo", "config", "estimator", "figure")),
    ("data", ("data",)),
    ("models", ("vessel", "field", "sensors", "guidance", "control", "navigation")),
    ("processing", ("processing",)),
    ("mapping", ("mapping",)),
    ("calibration", ("calibration",)),
    ("mission", ("mission",)),
    ("experiments", ("sweep", "tuning", "envs", "train")),
    ("presentation", ("plots", "report")),
    ("interface", ("commands", "cli", "__main__")),
)
LAYER_OF = {name: k for k, (_, names) in enumerate(LAYERS) for name in names}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def imports_of(path: Path) -> list[tuple[str, int]]:
    """(imported asvsim module, line) for every import in the file."""
    tree = ast.parse(path.read_text(), str(path))
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                found.extend((a.name, child.lineno) for a in child.names if a.name.split(".")[0] == "asvsim")
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")[: len(package.split(".")) - child.level + 1]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                if mod.split(".")[0] == "asvsim":
                    found.append((mod, child.lineno))
                    # ``from asvsim.x import y`` may import the submodule asvsim.x.y
                    for a in child.names:
                        if (PKG.parent / (mod.replace(".", "/") + f"/{a.name}.py")).exists() or (
                            PKG.parent / (mod.replace(".", "/") + f"/{a.name}/__init__.py")
                        ).exists():
                            found.append((f"{mod}.{a.name}", child.lineno))
            visit(child)

    visit(tree)
    return found


def layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYER_OF.get(parts[1]) if len(parts) > 1 else None


SOURCES = sorted(PKG.rglob("*.py"))
GRAPH = {module_name(p): imports_of(p) for p in SOURCES}


def test_every_top_level_module_has_a_layer():
    tops = {module_name(p).split(".")[1] for p in SOURCES if module_name(p) != "asvsim"}
    assert tops <= set(LAYER_OF), f"modules with no layer: {sorted(tops - set(LAYER_OF))}"


def test_layer_names_match_docs():
    """docs/architecture.md lists the same layers in the same order."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    rows = re.findall(r"^\|\s*(\d+)\s*\|\s*(\w+)\s*\|([^|]*)\|", text, re.M)
    documented = [
        (name, tuple(sorted(re.findall(r"`(?:asvsim\.)?([\w_]+)`", mods)))) for _n, name, mods in rows
    ]
    assert documented == [(name, tuple(sorted(mods))) for name, mods in LAYERS]


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_go_down_the_layers(module):
    here = layer(module)
    if here is None:  # the facade asvsim/__init__.py
        return
    bad = [
        f"line {line}: {module} ({LAYERS[here][0]}) imports {target} ({LAYERS[layer(target)][0]})"
        for target, line in GRAPH[module]
        if layer(target) is not None and layer(target) > here
    ]
    assert not bad, "; ".join(bad)


def test_no_import_cycle():
    modules = set(GRAPH)

    def resolve(target: str) -> str | None:
        while target and target not in modules:
            target = target.rpartition(".")[0]
        return target or None

    edges = {m: sorted({t for t in (resolve(x) for x, _ in GRAPH[m]) if t and t != m}) for m in GRAPH}
    # a package's __init__ importing its own submodules is re-exporting, not a cycle
    edges = {m: [t for t in ts if not t.startswith(m + ".")] for m, ts in edges.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in edges[m]:
            if state.get(t) == 1:
                return stack[stack.index(t) :] + [t]
            if t not in state:
                cyc = dfs(t)
                if cyc:
                    return cyc
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(edges):
        if m not in state:
            cycle = dfs(m)
            assert cycle is None, " -> ".join(cycle)


def test_layers_that_real_data_relies_on_know_no_simulator():
    """calibration, mapping and the data layer work on real logs: they import nothing of the
    simulator, the experiments or the interface (the issue's contract, stated directly)."""
    forbidden = ("asvsim.mission", "asvsim.envs", "asvsim.sweep", "asvsim.tuning", "asvsim.commands")
    for module, imports in GRAPH.items():
        if module.split(".")[1:2] in (["calibration"], ["mapping"], ["processing"], ["data"]):
            bad = [t for t, _ in imports if t.startswith(forbidden)]
            assert not bad, f"{module} imports {bad}"


def test_no_private_module_of_another_package_is_imported():
    for module, imports in GRAPH.items():
        for target, line in imports:
            parts = target.split(".")
            private = [p for p in parts[1:] if p.startswith("_") and p != "__init__"]
            if private and parts[1] != module.split(".")[1]:
                pytest.fail(f"{module} line {line} imports the private {target}")
