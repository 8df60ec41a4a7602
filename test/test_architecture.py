"""The layer rule of docs/architecture.md, checked on the package's own import graph.

Floors, bottom to top: ``contract`` (0); ``models``, ``qp_support``, ``node_support`` (1); the
three components ``constraint_smoother``, ``whole_body_controller``, ``sim_bridge`` and
``recording`` (2); ``system`` (3); ``study`` (4). A module may import its own subpackage and any
lower floor, never a higher floor nor a neighbour on its own floor; the module graph (every
import, function-local ones too) has no circle; a function-local import is only there for an
optional heavy dependency and says so with a ``# lazy:`` comment. Size: no module outside test/
and benchmarks/ over 400 lines, no function over 80.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from conftest import REPO

PKG = "smooth_constraint_control"
FLOORS = {
    PKG: 0,                       # the package root: PACKAGE_NAME only
    f"{PKG}.contract": 0,
    f"{PKG}.models": 1,
    f"{PKG}.qp_support": 1,
    f"{PKG}.node_support": 1,
    "constraint_smoother": 2,
    "whole_body_controller": 2,
    "sim_bridge": 2,
    f"{PKG}.recording": 2,
    f"{PKG}.system": 3,
    f"{PKG}.study": 4,
}
TOP = {"smooth_constraint_control", "constraint_smoother", "whole_body_controller", "sim_bridge"}
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


def _modules() -> dict[str, Path]:
    out = {}
    for top in TOP:
        for path in (REPO / top).rglob("*.py"):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _group(module: str) -> str:
    """The subpackage a module belongs to (the longest FLOORS key that prefixes it)."""
    best = ""
    for g in FLOORS:
        if (module == g or module.startswith(g + ".")) and len(g) > len(best):
            best = g
    assert best, f"{module}: in no floor of FLOORS (add its subpackage to docs/architecture.md)"
    return best


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".")
    base = base if is_pkg else base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> list[tuple[str, int, bool]]:
    """(imported own module, line, function-local) for every import of ``module``."""
    tree = ast.parse(MODULES[module].read_text())
    local_lines = {n.lineno for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                   for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in MODULES:
                t = t.rpartition(".")[0]
            if t and t.split(".")[0] in TOP:
                out.append((t, node.lineno, node.lineno in local_lines))
    return out


GRAPH = {m: _imports(m) for m in MODULES}


def test_every_module_is_on_a_floor():
    for m in MODULES:
        _group(m)


def test_no_import_from_a_lower_floor_to_a_higher_one_or_a_neighbour():
    bad = []
    for m, imports in GRAPH.items():
        gm = _group(m)
        for target, line, _ in imports:
            gt = _group(target)
            if gt != gm and not FLOORS[gt] < FLOORS[gm] and gt != PKG:
                bad.append(f"{MODULES[m].relative_to(REPO)}:{line} ({gm}, floor {FLOORS[gm]}) imports "
                           f"{target} ({gt}, floor {FLOORS[gt]})")
    assert not bad, "\n".join(bad)


def test_the_import_graph_has_no_circle():
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t, _, _ in GRAPH[m]:
            if t == m:
                continue
            if state.get(t) == 1:
                raise AssertionError("import circle: " + " -> ".join(stack[stack.index(t):] + [t]))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(MODULES):
        if m not in state:
            visit(m)


def test_function_local_imports_say_why():
    bad = []
    for m, path in MODULES.items():
        lines = path.read_text().splitlines()
        tree = ast.parse("\n".join(lines))
        for f in ast.walk(tree):
            if not isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for n in ast.walk(f):
                if isinstance(n, (ast.Import, ast.ImportFrom)):
                    text = " ".join(lines[n.lineno - 2:n.end_lineno])
                    if "# lazy:" not in text:
                        bad.append(f"{path.relative_to(REPO)}:{n.lineno}: {lines[n.lineno - 1].strip()}")
    assert not bad, "function-local imports without a '# lazy: <why>' comment:\n" + "\n".join(bad)


def _python_files_outside_tests():
    for path in REPO.rglob("*.py"):
        rel = path.relative_to(REPO)
        if rel.parts[0] in ("test", "benchmarks", "build", "install", "log") or rel.parts[0].startswith("."):
            continue
        yield rel, path


def test_no_module_over_400_lines_and_no_function_over_80():
    long_modules, long_functions = [], []
    for rel, path in _python_files_outside_tests():
        text = path.read_text()
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES:
            long_modules.append(f"{rel}: {n} lines")
        for f in ast.walk(ast.parse(text)):
            if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = f.end_lineno - f.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long_functions.append(f"{rel}:{f.lineno} {f.name}: {length} lines")
    assert not long_modules and not long_functions, "\n".join(long_modules + long_functions)


@pytest.mark.parametrize("floor_of", [FLOORS])
def test_the_architecture_document_names_every_subpackage(floor_of):
    doc = (REPO / "docs" / "architecture.md").read_text()
    missing = [g for g in floor_of if g != PKG and f"`{g.split('.')[-1]}`" not in doc]
    assert not missing, f"docs/architecture.md does not describe {missing}"


def test_the_checks_can_fail(tmp_path):
    """The rule itself: an upward import and a circle are caught (a probe graph, not the package)."""
    global GRAPH
    saved = GRAPH
    try:
        up = next(m for m in MODULES if _group(m) == f"{PKG}.contract")
        top = next(m for m in MODULES if _group(m) == f"{PKG}.study")
        GRAPH = {**saved, up: saved[up] + [(top, 1, False)], top: saved[top] + [(up, 1, False)]}
        with pytest.raises(AssertionError, match="imports"):
            test_no_import_from_a_lower_floor_to_a_higher_one_or_a_neighbour()
        with pytest.raises(AssertionError, match="circle"):
            test_the_import_graph_has_no_circle()
    finally:
        GRAPH = saved
