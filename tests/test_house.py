"""The shape of the package, read from its source: no import cycle between modules
(imports inside functions count), only twin/cli parses arguments or prints, and no
module or class too long to read in one sitting. The layers themselves are
import-linter's contracts (pyproject.toml, run by `make lint`)."""

from __future__ import annotations

import ast
from pathlib import Path

import grimp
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


def import_cycles(package: str) -> list[tuple[str, ...]]:
    """Every import a -> b of package's modules that b imports back, directly or through
    others: (a, b, ..., a). grimp, which import-linter uses, reads every import statement
    of a module, inside functions and under TYPE_CHECKING too."""
    graph = grimp.build_graph(package, cache_dir=None)
    found = []
    for importer in sorted(graph.modules):
        for imported in sorted(graph.find_modules_directly_imported_by(importer)):
            back = graph.find_shortest_chain(importer=imported, imported=importer)
            if back:
                found.append((importer, *back))
    return found


def test_the_cycle_finder_finds_a_cycle_through_a_function_level_import(tmp_path, monkeypatch):
    pkg = tmp_path / "looped"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from looped import b\n")
    (pkg / "b.py").write_text("def f():\n    from looped import c\n")
    (pkg / "c.py").write_text("import looped.a\n")
    (pkg / "d.py").write_text("import looped.a\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    found = import_cycles("looped")
    assert ("looped.a", "looped.b", "looped.c", "looped.a") in found
    assert not any("looped.d" in cycle for cycle in found)


def test_no_import_cycle_between_modules():
    assert import_cycles("twin") == []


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
