"""Import structure: tmpgen.attachments stands alone, no import cycle inside it, and importing
tmpgen itself is cheap (the public API is resolved on first use)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _modules_after(stmt: str) -> list[str]:
    """The modules loaded by ``stmt`` in a fresh interpreter (``-P``: the installed tmpgen, not the
    checkout folder, which lacks tmpgen.attachments without an install)."""
    code = f"import sys, json; {stmt}; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_attachments_import_nothing_else_of_tmpgen_nor_unified_planning():
    mods = _modules_after("import tmpgen.attachments")
    others = [m for m in mods if m.startswith("tmpgen.") and not m.startswith("tmpgen.attachments")]
    assert others == []
    assert [m for m in mods if m.split(".")[0] in ("unified_planning", "up_enhsp", "jinja2", "shapely")] == []


def test_attachments_have_no_import_cycle():
    """The module graph of attachments/ (top-level and function-level imports alike) is acyclic."""
    graph: dict[str, set[str]] = {}
    for f in sorted((ROOT / "attachments").glob("*.py")):
        deps = set()
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module:
                    deps.add(node.module.split(".")[0])
                else:
                    deps.update(a.name for a in node.names)
        graph[f.stem] = deps - {f.stem}
    graph.pop("__init__")
    for deps in graph.values():
        deps.discard("__init__")
    seen: dict[str, int] = {}

    def visit(v: str, stack: tuple[str, ...]) -> None:
        assert v not in stack, f"import cycle: {' -> '.join((*stack, v))}"
        if seen.get(v):
            return
        for u in sorted(graph.get(v, ())):
            visit(u, (*stack, v))
        seen[v] = 1

    for v in sorted(graph):
        visit(v, ())


def test_import_tmpgen_is_light():
    mods = _modules_after("import tmpgen")
    assert [m for m in mods if m.split(".")[0] in ("unified_planning", "up_enhsp", "matplotlib", "shapely")] == []


API = ["CompileOptions", "Compiled", "Plan", "RunResult", "Scenario", "SolveResult", "Status", "Verdict", "compile",
       "load_scenario", "run", "solve", "validate"]


def test_dir_lists_the_api():
    import tmpgen

    assert [n for n in dir(tmpgen) if not n.startswith("__")] == API
    assert sorted(tmpgen.__all__) == API


@pytest.mark.slow
def test_api_names_are_the_functions_even_after_their_modules_load():
    """tmpgen.solve / tmpgen.validate stay the functions when tmpgen/solve.py, tmpgen/validate.py load."""
    code = ("import tmpgen.solve, tmpgen.validate, tmpgen; from tmpgen.solve import SolveResult; "
            "import inspect; assert inspect.isfunction(tmpgen.solve) and inspect.isfunction(tmpgen.validate); "
            "from tmpgen import solve, run, Status; assert solve.__module__ == 'tmpgen.solve'; "
            "assert Status.SOLVED.exit_code == 0; print('ok')")
    out = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr
