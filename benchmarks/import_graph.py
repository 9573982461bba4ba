"""vsctl's import graph: its layers, import circles and the imports that run back up.

Reads every ``.py`` file under the package with the standard library's :mod:`ast` (nothing is
imported, so the script runs on any source tree, an older revision's included) and collects
every ``import`` and ``from ... import`` statement that names vsctl — at a module's top level,
inside functions (imported when first called) and under ``if TYPE_CHECKING:`` (a dependency of
the types). Relative imports are resolved; ``from vsctl.a import b`` is an import of the module
``vsctl.a.b`` when that file exists, else of ``vsctl.a``. Imports by a computed name
(``importlib.import_module(name)``) are not statements and are listed apart.

Two graphs are printed:

* **units** — vsctl's top-level modules and packages (``vsctl.replay``, ``vsctl.analysis``, ...;
  the package's own ``__init__`` is left out: it defines ``__version__`` and imports nothing
  at import). A unit's layer is 0 when it imports no other unit, else one more than the
  highest layer it imports. Where units import each other round a circle the layers are not
  defined; the imports that close the circle are the *upward* ones: the lightest edges of the
  circle (fewest import statements, an import inside a function lighter than one at the top
  level) are cut, one at a time, until none is left, and the cut ones are printed with their
  files and lines.
* **modules** — every module; a circle of modules that import each other when they run (at the
  top level or inside a function, however lazily) is printed with its edges. An import under
  ``if TYPE_CHECKING:`` never runs, so it closes no circle of modules (the usual way for two
  modules' types to name each other); between units it still counts, as a dependency of the
  types.

    python benchmarks/import_graph.py [SRC]     # SRC: the directory holding vsctl/ (default:
                                                # this repository)
    python benchmarks/import_graph.py --check   # exit 1 when a circle or an upward import exists
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

PACKAGE = "vsctl"
ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Import:
    """One import statement of a vsctl module by another."""

    source: str  # importing module, dotted
    target: str  # imported module, dotted
    path: str  # the importing file, relative to SRC
    line: int
    lazy: bool  # inside a function: runs when the function is first called
    typing_only: bool  # under ``if TYPE_CHECKING:``


@dataclass
class Graph:
    """vsctl's modules and the imports between them."""

    modules: dict[str, str]  # dotted name -> file, relative to SRC
    imports: list[Import]
    dynamic: list[tuple[str, int]]  # (file, line) of importlib.import_module / __import__ calls
    units: list[str] = field(default_factory=list)

    def unit(self, module: str) -> str:
        """The top-level unit of a module (``vsctl.analysis.info``: ``vsctl.analysis``)."""
        return ".".join(module.split(".")[:2])


def module_name(src: Path, path: Path) -> str:
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _statements(tree: ast.AST) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool, bool]]:
    """Every import statement with (lazy, typing_only)."""

    def walk(node: ast.AST, lazy: bool, typing_only: bool) -> Iterator[
            tuple[ast.Import | ast.ImportFrom, bool, bool]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                yield child, lazy, typing_only
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                yield from walk(child, True, typing_only)
            elif isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    yield from walk(ast.Module(body=[stmt], type_ignores=[]), lazy, True)
                for stmt in child.orelse:
                    yield from walk(ast.Module(body=[stmt], type_ignores=[]), lazy, typing_only)
            else:
                yield from walk(child, lazy, typing_only)

    yield from walk(tree, False, False)


def _dynamic(tree: ast.AST) -> Iterator[int]:
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(
                f, ast.Name) else ""
            if name in ("import_module", "__import__"):
                yield node.lineno


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def read_graph(src: Path) -> Graph:
    """The import graph of ``src/vsctl``."""
    files = sorted((src / PACKAGE).rglob("*.py"))
    modules = {module_name(src, p): str(p.relative_to(src)) for p in files}
    known = set(modules) | {m.rsplit(".", 1)[0] for m in modules if "." in m}

    def target(name: str) -> str | None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name or None

    imports: list[Import] = []
    seen: set[Import] = set()
    dynamic: list[tuple[str, int]] = []
    for path in files:
        name = module_name(src, path)
        rel = str(path.relative_to(src))
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=rel)
        dynamic.extend((rel, line) for line in _dynamic(tree))
        for node, lazy, typing_only in _statements(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                base = _resolve(name, path.name == "__init__.py", node)
                names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                         for a in node.names]
            for n in names:
                if n != PACKAGE and not n.startswith(PACKAGE + "."):
                    continue
                t = target(n)
                # the package itself (``from vsctl import __version__``) is imported before any
                # of its modules by Python's import system anyway: not an edge
                if t is not None and t not in (name, PACKAGE):
                    imp = Import(name, t, rel, node.lineno, lazy, typing_only)
                    if imp not in seen:
                        seen.add(imp)
                        imports.append(imp)
    units = sorted({".".join(m.split(".")[:2]) for m in modules if m != PACKAGE})
    return Graph(modules, imports, dynamic, units)


def strongly_connected(nodes: Iterable[str], edges: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one node, each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return sorted(out)


@dataclass
class Analysis:
    """What the report prints: layers, circles of modules, upward imports between units."""

    layers: dict[str, int]  # unit -> layer
    unit_edges: dict[tuple[str, str], list[Import]]
    module_circles: list[list[str]]
    upward: list[tuple[str, str]]  # unit edges cut to make the unit graph acyclic
    graph: Graph


def _weight(imps: list[Import]) -> float:
    # an import at the top level binds harder than one inside a function or for types only
    return sum(0.5 if (i.lazy or i.typing_only) else 1.0 for i in imps)


def analyse(graph: Graph) -> Analysis:
    unit_edges: dict[tuple[str, str], list[Import]] = defaultdict(list)
    module_edges: dict[str, set[str]] = defaultdict(set)
    for imp in graph.imports:
        if not imp.typing_only:  # never runs: it cannot close a circle at import
            module_edges[imp.source].add(imp.target)
        a, b = graph.unit(imp.source), graph.unit(imp.target)
        if a != b and a != PACKAGE and b != PACKAGE:
            unit_edges[(a, b)].append(imp)
    module_circles = strongly_connected(graph.modules, module_edges)

    kept = dict(unit_edges)
    upward: list[tuple[str, str]] = []
    while True:
        adj: dict[str, set[str]] = defaultdict(set)
        for a, b in kept:
            adj[a].add(b)
        circles = strongly_connected(graph.units, adj)
        if not circles:
            break
        members = set(circles[0])
        inside = [e for e in kept if e[0] in members and e[1] in members]
        cut = min(inside, key=lambda e: (_weight(kept[e]), e))
        upward.append(cut)
        del kept[cut]

    deps: dict[str, set[str]] = defaultdict(set)
    for a, b in kept:
        deps[a].add(b)
    layers: dict[str, int] = {}

    def layer(u: str) -> int:
        if u not in layers:
            layers[u] = 1 + max((layer(d) for d in deps[u]), default=-1)
        return layers[u]

    for u in graph.units:
        layer(u)
    return Analysis(layers, dict(unit_edges), module_circles, sorted(upward), graph)


def _where(imps: list[Import]) -> str:
    return ", ".join(f"{i.path}:{i.line}" + (" (in a function)" if i.lazy else "")
                     + (" (TYPE_CHECKING)" if i.typing_only else "") for i in imps)


def render(an: Analysis) -> str:
    g = an.graph
    lines = [f"{len(g.modules)} modules, {len(g.units)} top-level modules and packages, "
             f"{len(g.imports)} import statements of vsctl by vsctl "
             f"({sum(i.lazy for i in g.imports)} inside functions, "
             f"{sum(i.typing_only for i in g.imports)} for types only), "
             f"{len(an.unit_edges)} edges between units",
             f"{1 + max(an.layers.values(), default=-1)} layers (0: imports no other unit):"]
    by_layer: dict[int, list[str]] = defaultdict(list)
    for u, k in an.layers.items():
        by_layer[k].append(u)
    for k in sorted(by_layer):
        names = ", ".join(u.removeprefix(PACKAGE + ".") for u in sorted(by_layer[k]))
        lines.append(f"  {k}: {names}")
    lines.append(f"import circles of modules: {len(an.module_circles)}")
    for circle in an.module_circles:
        members = set(circle)
        lines.append("  " + " <-> ".join(circle))
        for i in g.imports:
            if i.source in members and i.target in members and not i.typing_only:
                lines.append(f"    {i.source} -> {i.target}  {_where([i])}")
    lines.append(f"imports that run back up (close a circle of units): {len(an.upward)}")
    for a, b in an.upward:
        imps = an.unit_edges[(a, b)]
        targets = sorted({i.target for i in imps})
        lines.append(f"  {a} -> {b} ({', '.join(targets)}): {_where(imps)}")
    lines.append(f"imports by a computed name (not in the graph): {len(g.dynamic)}")
    for path, line in g.dynamic:
        lines.append(f"  {path}:{line}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", nargs="?", type=Path, default=ROOT,
                    help="the directory holding vsctl/ (default: this repository)")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 when a circle of modules or an upward import exists")
    args = ap.parse_args(argv)
    if not (args.src / PACKAGE).is_dir():
        print(f"import_graph: error: no {PACKAGE}/ under {args.src}", file=sys.stderr)
        return 2
    an = analyse(read_graph(args.src))
    print(render(an))
    return 1 if args.check and (an.module_circles or an.upward) else 0


if __name__ == "__main__":
    sys.exit(main())
