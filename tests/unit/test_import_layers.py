"""The layer rule of docs/architecture.md, checked on the source: every import (module
level, inside functions, under ``TYPE_CHECKING``) of the shipped packages goes to the same
package or a lower layer, and the module import graph has no cycles."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Lowest first. A package may import its own modules and those of lower layers only; the
# packages of one layer do not import each other.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("rovpilot", "rovpilot.typedefs", "rovpilot.exceptions"),
    ("rovpilot.physics",),
    ("rovpilot.vehicle",),
    ("rovpilot.world", "rovpilot.samples"),
    ("rovpilot.sensors", "rovpilot.estimation", "rovpilot.control", "rovpilot.mission"),
    ("rovpilot.link", "rovpilot.ftp", "rovpilot.pilot"),
    ("rovpilot.record",),
    ("rovpilot.analysis",),
    ("rovpilot.sim", "rovpilot.daemon", "firmware_sim"),
    ("rovpilot.bench", "rovpilot.ident", "rovpilot.web"),
    ("rovpilot.app",),
    ("rovpilot.cli",),
    ("rovpilot.__main__",),
)


def _modules() -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the shipped packages."""
    found: dict[str, Path] = {}
    for top in ("rovpilot", "firmware_sim"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _imported(name: str, path: Path, modules: dict[str, Path]) -> Iterator[str]:
    """The shipped modules ``name`` imports: ``from p import m`` names module ``p.m`` when
    that is a module, else ``p``; an import of a missing name goes to its nearest package."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            for alias in node.names:
                full = f"{base}.{alias.name}"
                targets.append(full if full in modules else base)
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                yield target


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: set(_imported(name, path, modules)) for name, path in modules.items()}


def _layer_of(module: str) -> tuple[int, str]:
    """(layer index, package) of ``module``: its longest listed prefix."""
    best: tuple[int, str] | None = None
    for index, layer in enumerate(LAYERS):
        for package in layer:
            if (module == package or module.startswith(package + ".")) and (
                    best is None or len(package) > len(best[1])):
                best = (index, package)
    if best is None:
        raise AssertionError(f"{module} is in no layer of LAYERS")
    return best


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_every_module_is_in_a_layer():
    for module in _modules():
        _layer_of(module)


def test_no_import_goes_up_or_sideways():
    wrong = []
    for module, imported in sorted(_graph().items()):
        level, package = _layer_of(module)
        for target in sorted(imported):
            target_level, target_package = _layer_of(target)
            if target_package != package and target_level >= level:
                wrong.append(f"{module} -> {target}")
    assert wrong == []


def test_the_module_import_graph_has_no_cycles():
    assert _cycles(_graph()) == []


@pytest.mark.parametrize("tooling", ["fuzz", "synthetic"])
def test_no_test_tooling_ships(tooling):
    assert [m for m in _modules() if m.rpartition(".")[2] == tooling] == []
