"""The shape of the package, read from its source: no import cycle between modules
(imports inside functions count), only twin/cli parses arguments or prints, and no
module or class too long to read in one sitting. The layers themselves are
import-linter's contracts (pyproject.toml, run by `make lint`)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.kit import PACKAGE

MAX_MODULE_LINES = 500
MAX_CLASS_LINES = 300


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The module of twin that `name` (a module or a name in one) is, or None."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """Every module's imports of twin's modules, wherever in the file they stand: at the
    top, inside functions, under TYPE_CHECKING. `from a import b` counts as an import of
    the module a.b where b is one, else of a."""
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                for a in node.names:
                    sub = f"{module}.{a.name}"
                    targets.add(sub if sub in MODULES else module)
        graph[name] = {m for t in targets if (m := _resolve(t)) and m != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm,
    iterative: the graph is deep enough to matter)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for nxt in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph[nxt]))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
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
    return found


def test_the_cycle_finder_finds_a_cycle_through_a_function_level_import():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_counts_imports_inside_functions():
    graph = import_graph()
    # twin.cli.main imports its command modules by name, but the entry point is real
    assert "twin.errors" in graph["twin.cli.main"]
    lazy = [
        name
        for name, path in MODULES.items()
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.FunctionDef)
        and any(
            isinstance(n, ast.ImportFrom) and (n.module or "").startswith("twin")
            for n in ast.walk(node)
        )
    ]
    assert lazy, "some module imports inside a function (the graph must see those)"
    for name in lazy[:5]:
        assert graph[name], name


def test_no_import_cycle_between_modules():
    assert cycles(import_graph()) == []


def _calls_print(tree: ast.AST) -> list[int]:
    return [
        n.lineno
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "print"
    ]


def _imports_argparse(tree: ast.AST) -> bool:
    for n in ast.walk(tree):
        if isinstance(n, ast.Import) and any(a.name == "argparse" for a in n.names):
            return True
        if isinstance(n, ast.ImportFrom) and n.module == "argparse":
            return True
    return False


def test_only_the_command_line_parses_arguments_or_prints():
    offenders = {}
    for name, path in MODULES.items():
        if name == "twin.cli" or name.startswith("twin.cli."):
            continue
        tree = ast.parse(path.read_text())
        why = [f"print at line {n}" for n in _calls_print(tree)]
        if _imports_argparse(tree):
            why.append("imports argparse")
        if why:
            offenders[name] = why
    assert offenders == {}


def test_the_print_finder_sees_a_print():
    assert _calls_print(ast.parse("def f():\n    print('x')\n")) == [2]
    assert _imports_argparse(ast.parse("def f():\n    import argparse\n"))


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_and_class_sizes(name):
    path = MODULES[name]
    text = path.read_text()
    lines = len(text.splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.relative_to(PACKAGE.parent)}: {lines} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ClassDef):
            size = node.end_lineno - node.lineno + 1
            assert size <= MAX_CLASS_LINES, f"{name}.{node.name}: {size} lines"
