#!/usr/bin/env python3
"""The import graph of gaitlab's own modules, read from the source (nothing is imported).

    python tools/import_graph.py            print the import cycles and the cross-module private
                                            imports; exit 1 if there is any (tests/test_import_graph.py
                                            runs the same checks in the suite)
    python tools/import_graph.py --edges    also print every edge "importer -> imported"

What counts as an edge from module M to module N (M, N under app/ = gaitlab.app, pipeline/ =
gaitlab.pipeline):
    import N / import N as x            M -> N
    from P import x                     M -> P.x when P.x is a module, else M -> P (P's __init__)
Every import in the file counts, at module level or inside a function (a function-level import
that breaks a cycle hides it; it does not remove it), except those under `if TYPE_CHECKING:`.

A private import is `from N import _name` or `N._name` (N imported as a module) where `_name` is
not a dunder and the importer is another module than N; a private *submodule* (`_opensim_chain`)
may be imported by the modules of its own package only.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROOTS = {"app": "gaitlab.app", "pipeline": "gaitlab.pipeline"}  # pyproject package-dir


@dataclass
class Graph:
    modules: dict[str, Path]  # name -> file
    edges: dict[str, set[str]] = field(default_factory=dict)  # importer -> imported
    private: list[str] = field(default_factory=list)  # "file:line: M imports N._x"


def module_files(repo: Path = REPO) -> dict[str, Path]:
    """gaitlab module name -> source file, for every .py under the package folders."""
    found = {}
    for folder, package in ROOTS.items():
        for path in sorted((repo / folder).rglob("*.py")):
            parts = path.relative_to(repo / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join((package, *parts))] = path
    return found


def _is_package(name: str, modules: dict[str, Path]) -> bool:
    return name in modules and modules[name].name == "__init__.py"


def _package_of(name: str, modules: dict[str, Path]) -> str:
    return name if _is_package(name, modules) else name.rpartition(".")[0]


def _type_checking_nodes(tree: ast.Module) -> set[int]:
    """ids of the import nodes inside `if TYPE_CHECKING:` blocks."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(inner) for stmt in node.body for inner in ast.walk(stmt))
    return skipped


def _resolve_from(importer: str, node: ast.ImportFrom, modules: dict[str, Path]) -> str | None:
    if node.level:  # relative: from the importer's package
        base = _package_of(importer, modules).split(".")
        base = base[: len(base) - (node.level - 1)]
        return ".".join(base + ([node.module] if node.module else []))
    return node.module


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _scan(graph: Graph, importer: str, path: Path, repo: Path) -> None:
    modules = graph.modules
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    skipped = _type_checking_nodes(tree)
    edges = graph.edges.setdefault(importer, set())
    aliases: dict[str, str] = {}  # local name -> gaitlab module
    where = path.relative_to(repo)
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in modules:
                    edges.add(alias.name)
                    if alias.asname:
                        aliases[alias.asname] = alias.name
        elif isinstance(node, ast.ImportFrom):
            source = _resolve_from(importer, node, modules)
            if source is None or source not in modules:
                continue
            for alias in node.names:
                target = f"{source}.{alias.name}"
                if target in modules:  # a submodule
                    edges.add(target)
                    aliases[alias.asname or alias.name] = target
                    if _private(alias.name) and _package_of(importer, modules) != source:
                        graph.private.append(
                            f"{where}:{node.lineno}: {importer} imports the private module {target}"
                        )
                else:
                    edges.add(source)
                    if _private(alias.name) and source != importer:
                        graph.private.append(
                            f"{where}:{node.lineno}: {importer} imports {source}.{alias.name}"
                        )
    for node in ast.walk(tree):  # N._name through a module alias
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and _private(node.attr)
            and f"{aliases[node.value.id]}.{node.attr}" not in modules
            and aliases[node.value.id] != importer
        ):
            graph.private.append(
                f"{where}:{node.lineno}: {importer} uses {aliases[node.value.id]}.{node.attr}"
            )
    edges.discard(importer)


def build(repo: Path = REPO) -> Graph:
    graph = Graph(module_files(repo))
    for name, path in graph.modules.items():
        _scan(graph, name, path, repo)
    return graph


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(start: str) -> None:  # iterative: no recursion limit
        work = [(start, iter(sorted(edges.get(start, ()))))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))

    for name in sorted(edges):
        if name not in index:
            visit(name)
    return sorted(found)


def main(argv: list[str]) -> int:
    graph = build()
    if "--edges" in argv:
        for importer in sorted(graph.edges):
            for imported in sorted(graph.edges[importer]):
                print(f"{importer} -> {imported}")
    found = cycles(graph.edges)
    for component in found:
        print("import cycle: " + " <-> ".join(component))
    for line in graph.private:
        print("private import: " + line)
    n_edges = sum(len(v) for v in graph.edges.values())
    print(
        f"{len(graph.modules)} modules, {n_edges} imports: {len(found)} cycles, "
        f"{len(graph.private)} cross-module private imports"
    )
    return 1 if found or graph.private else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
