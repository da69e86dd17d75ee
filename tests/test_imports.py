"""The package's import graph: no cycles, every module importable alone, a pymunk-free level format."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "cicrl_bench"


def module_names() -> list[str]:
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def imported_modules(name: str, known: set[str]) -> set[str]:
    """The package modules that module ``name`` imports anywhere in its code (functions included)."""
    path = PACKAGE.parent.joinpath(*name.split("."))
    is_package = path.is_dir()
    source = (path / "__init__.py") if is_package else path.with_suffix(".py")
    here = name if is_package else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(source.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor_parts = here.split(".")[: len(here.split(".")) - node.level + 1]
                base = ".".join([*anchor_parts, base] if base else anchor_parts)
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        # Python initialises a module's ancestor packages before the module itself, so importing
        # an ancestor (e.g. ``from .. import __version__``) adds no edge to the graph
        found.update(t for t in targets if t in known and t != name and not name.startswith(f"{t}."))
    return found


def test_no_module_imports_another_that_imports_it_back():
    names = module_names()
    known = set(names)
    graph = {n: imported_modules(n, known) for n in names}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                cycle = [*stack[stack.index(m) :], m]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in names:
        if n not in state:
            visit(n)
    assert graph["cicrl_bench.kinetix.level"] <= {
        "cicrl_bench.kinetix.constants",
        "cicrl_bench.kinetix.controller_params",
        "cicrl_bench.kinetix.physics",
        "cicrl_bench.kinetix.quantities",
        "cicrl_bench._checks",
    }


def test_the_level_format_loads_without_pymunk():
    code = (
        "import sys; import cicrl_bench.kinetix.level as lv, cicrl_bench.kinetix.controller_params; "
        "lv.load('levels/kinetix/maze.json'); print(sorted(m for m in sys.modules if m.split('.')[0] == 'pymunk'))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
@pytest.mark.parametrize("name", module_names())
def test_every_module_imports_alone_in_a_fresh_process(name):
    out = subprocess.run([sys.executable, "-c", f"import {name}"], cwd=PACKAGE.parent, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_the_kinetix_package_exports_its_public_names_lazily():
    code = (
        "import sys, cicrl_bench.kinetix as k; assert 'pymunk' not in sys.modules; "
        "names = {n: getattr(k, n) for n in k.__all__}; assert 'pymunk' in sys.modules; "
        "from cicrl_bench.kinetix.env import KinetixEnv; assert names['KinetixEnv'] is KinetixEnv; "
        "assert set(k.__all__) == set(k._EXPORTS); print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr
