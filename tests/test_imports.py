"""nhmf's import graph: acyclic, and the law does not import its accelerator.

The graph is read from the source with :mod:`ast` (every ``import`` statement, at module
level and inside functions alike, since either closes a circle at run time).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "nhmf"

#: the law: what a reader holds against eqs. (14)–(19); it never imports the accelerator
LAW = ("nhmf.controller", "nhmf.baselines", "nhmf.backstepping", "nhmf.uncertainty")
ACCELERATOR = ("nhmf.accel", "nhmf.fused", "nhmf.native")


def import_graph(root: Path) -> dict[str, set[str]]:
    """module → the package's modules it imports (anywhere in its source)."""
    mods: dict[str, list[str]] = {}
    files: dict[str, Path] = {}
    for f in sorted(root.rglob("*.py")):
        parts = list(f.relative_to(root.parent).with_suffix("").parts)
        package = parts[:-1]
        if parts[-1] == "__init__":
            parts = package = parts[:-1]
        name = ".".join(parts)
        mods[name], files[name] = package, f
    graph: dict[str, set[str]] = {name: set() for name in mods}
    for name, package in mods.items():
        for node in ast.walk(ast.parse(files[name].read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                # `from pkg import sub` imports the module pkg.sub (pkg itself is the
                # parent, always imported first); `from pkg import name` imports pkg
                targets = [
                    f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod for a in node.names
                ]
            else:
                continue
            graph[name].update(t for t in targets if t in mods and t != name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[frozenset[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.add(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    found.append(frozenset(comp))
    return found


def test_graph_finds_a_planted_circle(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import x\n")
    (pkg / "b.py").write_text("def f():\n    from .sub import c\n")  # a function-level import
    (pkg / "sub" / "__init__.py").write_text("from . import c\n")  # a package and its module
    (pkg / "sub" / "c.py").write_text("from .. import a\n")
    (pkg / "d.py").write_text("import pkg.a\n")
    graph = import_graph(pkg)
    assert graph["pkg.b"] == {"pkg.sub.c"} and graph["pkg.sub"] == {"pkg.sub.c"}
    assert graph["pkg.d"] == {"pkg.a"}
    assert cycles(graph) == [frozenset({"pkg.a", "pkg.b", "pkg.sub.c"})]
    (pkg / "b.py").write_text("x = 1\n")
    assert cycles(import_graph(pkg)) == []


def test_the_law_does_not_import_its_accelerator() -> None:
    graph = import_graph(SRC)
    for law in LAW:
        assert law in graph
        assert not graph[law] & set(ACCELERATOR), (law, sorted(graph[law] & set(ACCELERATOR)))


def test_no_import_cycles() -> None:
    found = cycles(import_graph(SRC))
    assert not found, f"import cycles: {[sorted(c) for c in found]}"


@pytest.mark.parametrize("module", ["nhmf.simulate"])
def test_the_simulator_asks_the_accelerator(module: str) -> None:
    assert "nhmf.accel" in import_graph(SRC)[module]
