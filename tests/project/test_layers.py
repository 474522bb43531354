"""The package's shape holds: imports point one way (no cycle, counting the imports inside
functions and under TYPE_CHECKING, which import-linter's layers see too), the layers of
pyproject.toml's [tool.importlinter] are kept, the report schemas ship with the package,
and modules and functions stay a size a reader can hold."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest

from ..conftest import ROOT

PACKAGE = ROOT / "auvid"

# Cycles still there, each to be broken by work under way (remove its line when it is):
# none now.
KNOWN_CYCLES: set[frozenset[str]] = set()


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the auvid modules it imports anywhere in its source: at the top, inside
    functions, under TYPE_CHECKING. ``from auvid.x import name`` counts as importing
    ``auvid.x.name`` when that is a module, else ``auvid.x``."""
    mods = _modules()

    def known(name: str) -> str:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name

    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {known(a.name) for a in node.names if a.name.startswith("auvid.")}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                if base.startswith("auvid"):
                    for a in node.names:
                        full = f"{base}.{a.name}"
                        found.add(full if full in mods else known(base))
        graph[mod] = found - {mod, "auvid", ""}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(frozenset(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(graph)))
    try:
        for v in sorted(graph):
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    return out


def test_the_cycle_finder_finds_a_cycle_through_a_function_level_import():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [frozenset({"a", "b", "c"})]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_counting_imports_in_functions_and_under_type_checking():
    found = set(cycles(import_graph()))
    new = [sorted(c) for c in found - KNOWN_CYCLES]
    assert not new, f"import cycles: {new}"
    gone = [sorted(c) for c in KNOWN_CYCLES - found]
    assert not gone, f"these cycles are broken now: remove them from KNOWN_CYCLES: {gone}"


def test_report_imports_neither_pipeline_nor_batch():
    graph = import_graph()
    up = {
        (m, i)
        for m, imports in graph.items()
        if m.startswith("auvid.report")
        for i in imports
        if i.startswith(("auvid.pipeline", "auvid.batch", "auvid.cli"))
    }
    assert not up


def test_the_import_linter_contracts_are_kept():
    lint = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    if lint is None:
        pytest.skip("import-linter is not installed (pip install -e '.[test]' installs it)")
    r = subprocess.run([lint], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-1000:]


def test_every_file_the_package_reads_is_package_data():
    """The report schemas are read with importlib.resources: a wheel must carry them."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    globs = cfg["tool"]["setuptools"]["package-data"]["auvid"]
    data = [p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.json")]
    assert data, "no JSON schema in the package"
    assert [p for p in data if not any(fnmatch(p, g) for g in globs)] == []


def test_modules_and_functions_stay_a_readable_size():
    """No module in auvid/ over 600 lines, no function (with its decorators) over 100."""
    too_long = []
    for p in sorted(PACKAGE.rglob("*.py")):
        text = p.read_text()
        if text.count("\n") > 600:
            too_long.append(f"{p.relative_to(ROOT)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                n = (node.end_lineno or node.lineno) - first + 1
                if n > 100:
                    too_long.append(f"{p.relative_to(ROOT)}: {node.name} is {n} lines")
    assert not too_long


def test_design_is_an_orchestrator():
    """auvid.design orders named steps; the work is in them."""
    path = PACKAGE / "pipeline" / "designrun.py"
    tree = ast.parse(path.read_text())
    (fn,) = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "design"]
    first = min([fn.lineno, *(d.lineno for d in fn.decorator_list)])
    assert (fn.end_lineno or fn.lineno) - first + 1 <= 60
