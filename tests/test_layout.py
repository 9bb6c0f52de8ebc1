"""The repository's layout rules, read from the source with ast (nothing is imported).

- No import cycle between the modules of planner, groundstation, mavproto, sitl_mock and
  benchmarks. The usual graph is the *module-level* imports: those that run when a module
  is first imported (at the top, or under a module-level ``if``/``try``), not those inside
  a function (which run later, when called) nor under ``if TYPE_CHECKING:`` (which never
  run): its cycles break imports. A second test holds the graph with the deferred
  imports too, since a cycle hidden in a function still ties two modules together.
- No import cycle between the packages themselves (module-level graph).
- No function or method longer than 60 lines outside tests/: from the ``def`` line to the
  last line of its body, docstring and comments included, decorators not (a click
  command's options are declarations, not its logic).
- benchmarks/ never import tests/ nor tests benchmarks/ (they share through the package:
  planner.synthetic, mavproto.synthetic, sitl_mock.relay, sitl_mock.peers); the layers
  import only downwards: mavproto imports none of the others, sitl_mock not
  groundstation, planner neither groundstation nor sitl_mock nor pymavlink. These hold
  for function-level imports too.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planner", "groundstation", "mavproto", "sitl_mock", "sitl_firmware", "benchmarks")
MAX_FUNCTION_LINES = 60
# What each package must never import (at any level), and why in one word each.
FORBIDDEN = {
    "mavproto": ("groundstation", "sitl_mock", "planner", "benchmarks", "tests"),  # shared base
    "sitl_mock": ("groundstation", "benchmarks", "tests"),  # the simulator is no client
    "sitl_firmware": ("groundstation", "benchmarks", "tests"),  # vehicles, like sitl_mock
    "planner": ("groundstation", "sitl_mock", "pymavlink", "benchmarks", "tests"),  # pure
    "groundstation": ("benchmarks", "tests"),
    "benchmarks": ("tests",),  # share through the package
    "tests": ("benchmarks",),  # likewise
}


def python_files(top: str) -> list[Path]:
    return sorted(p for p in (ROOT / top).rglob("*.py") if ".venv" not in p.parts)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def module_level(body: list[ast.stmt]) -> Iterator[ast.stmt]:
    """The statements that run at import: through ``if``/``try``/``with``, not into
    functions or classes' methods, skipping ``if TYPE_CHECKING:`` bodies."""
    for node in body:
        yield node
        if isinstance(node, ast.If):
            if not is_type_checking(node.test):
                yield from module_level(node.body)
            yield from module_level(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody):
                yield from module_level(block)
            for handler in node.handlers:
                yield from module_level(handler.body)
        elif isinstance(node, ast.With | ast.ClassDef):
            yield from module_level(node.body)


def imported(node: ast.stmt, here: str, is_package: bool) -> Iterator[str]:
    """The modules an import statement loads, by dotted name: ``import a.b`` gives
    ``a.b``; ``from a.b import c`` gives ``a.b.c`` when that is a module (a submodule),
    else ``a.b``. Relative imports are resolved against ``here``."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            yield alias.name
    elif isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            anchor = here.split(".")
            anchor = anchor[: len(anchor) - node.level + (1 if is_package else 0)]
            base = ".".join([*anchor, base] if base else anchor)
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            yield sub if is_module(sub) else base


def is_module(name: str) -> bool:
    """Whether ``name`` is a module or package of this repository."""
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def parse(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def our_modules() -> dict[str, Path]:
    return {module_name(p): p for top in PACKAGES for p in python_files(top)}


def module_graph(*, deferred: bool = False) -> dict[str, set[str]]:
    """Module -> the modules of ours it imports at module level (with ``deferred``, also
    inside functions and under ``if TYPE_CHECKING:``)."""
    modules = our_modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        tree = parse(path)
        nodes = ast.walk(tree) if deferred else module_level(tree.body)
        targets: set[str] = set()
        for node in nodes:
            if isinstance(node, ast.Import | ast.ImportFrom):
                targets |= {t for t in imported(node, name, is_package) if t in modules}
        graph[name] = targets - {name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path that ends where it starts, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return None


def function_length(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from the ``def`` to the last line of the body (decorators not counted)."""
    return node.end_lineno - node.lineno + 1


def long_functions(limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """``file:line name (N lines)`` for every function longer than ``limit`` lines."""
    out = []
    for top in PACKAGES:
        for path in python_files(top):
            for node in ast.walk(parse(path)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = function_length(node)
                    if n > limit:
                        rel = path.relative_to(ROOT)
                        out.append(f"{rel}:{node.lineno} {node.name} ({n} lines)")
    return out


def test_the_cycle_finder_finds_a_cycle_and_passes_a_tree():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_relative_imports_resolve_against_the_module():
    node = ast.parse("from .engine import Upload").body[0]
    assert "groundstation.protocol.engine" in set(
        imported(node, "groundstation.protocol.timing", is_package=False)
    )
    node = ast.parse("from . import engine").body[0]
    assert "groundstation.protocol.engine" in set(
        imported(node, "groundstation.protocol", is_package=True)
    )


def test_the_graph_sees_the_imports_it_must():
    graph = module_graph()
    assert "mavproto.items" in graph["sitl_mock.vehicle"] | graph["sitl_mock.mission_server"]
    assert all(name.split(".")[0] in PACKAGES for name in graph)


def test_no_import_cycle_between_modules():
    cycle = find_cycle(module_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_no_import_cycle_even_through_imports_deferred_into_functions():
    # A deferred import hides a cycle from Python, not from a reader: the two modules
    # still need each other, and the layer order is lost.
    cycle = find_cycle(module_graph(deferred=True))
    assert cycle is None, "import cycle through a deferred import: " + " -> ".join(cycle or [])


def test_no_import_cycle_between_packages():
    graph: dict[str, set[str]] = {}
    for module, targets in module_graph().items():
        top = module.split(".")[0]
        graph.setdefault(top, set()).update(t.split(".")[0] for t in targets)
        graph[top].discard(top)
    cycle = find_cycle(graph)
    assert cycle is None, "package cycle: " + " -> ".join(cycle or [])


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_layers_import_only_downwards(package):
    bad = []
    for path in python_files(package):
        name, is_package = module_name(path), path.name == "__init__.py"
        for node in ast.walk(parse(path)):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for target in imported(node, name, is_package):
                if target.split(".")[0] in FORBIDDEN[package]:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {target}")
    assert bad == [], "\n".join(sorted(set(bad)))


def test_the_length_measure_counts_def_to_last_line():
    src = "@dec\ndef f():\n" + "    x = 1\n" * 60 + "\n\ndef g():\n    pass\n"
    f, g = ast.parse(src).body
    assert (function_length(f), function_length(g)) == (61, 2)
    assert long_functions.__defaults__ == (60,)


def test_no_function_longer_than_60_lines_outside_tests():
    found = long_functions()
    assert found == [], f"{len(found)} functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(
        found
    )
