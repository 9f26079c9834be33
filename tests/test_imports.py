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


def _runtime_imports() -> dict[str, set[str]]:
    """tmpgen's module graph: every import that runs (top-level and inside functions alike; not
    those under ``if TYPE_CHECKING``), attachments/ as tmpgen.attachments."""
    files = {}
    for f in sorted((ROOT / "tmpgen").rglob("*.py")):
        parts = ("tmpgen", *f.relative_to(ROOT / "tmpgen").with_suffix("").parts)
        files[".".join(parts).removesuffix(".__init__")] = f
    for f in sorted((ROOT / "attachments").glob("*.py")):
        files["tmpgen.attachments" + ("" if f.stem == "__init__" else f".{f.stem}")] = f
    graph: dict[str, set[str]] = {}
    for name, f in files.items():
        package = name if f.name == "__init__.py" else name.rsplit(".", 1)[0]
        deps: set[str] = set()

        class Visitor(ast.NodeVisitor):
            def visit_If(self, node: ast.If) -> None:
                if isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
                    for n in node.orelse:
                        self.visit(n)
                    return
                self.generic_visit(node)

            def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
                if not node.level:
                    return
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
                if node.module and module in files:
                    deps.add(module)
                deps.update(f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in files)

        Visitor().visit(ast.parse(f.read_text(encoding="utf-8")))
        graph[name] = deps - {name}
    return graph


def test_no_import_cycle_in_tmpgen():
    """No cycle among tmpgen's modules (geometry <-> scenario and attachments.edges <-> .priors were
    hidden by function-level imports; broken by moving code)."""
    graph = _runtime_imports()
    done: set[str] = set()

    def visit(v: str, stack: tuple[str, ...]) -> None:
        assert v not in stack, f"import cycle: {' -> '.join((*stack[stack.index(v):], v))}"
        if v in done:
            return
        for u in sorted(graph.get(v, ())):
            visit(u, (*stack, v))
        done.add(v)

    for v in sorted(graph):
        visit(v, ())


def test_import_tmpgen_is_light():
    mods = _modules_after("import tmpgen")
    assert [m for m in mods if m.split(".")[0] in ("unified_planning", "up_enhsp", "matplotlib", "shapely")] == []


API = ["ArgumentError", "CompileError", "CompileOptions", "Compiled", "InputFileError", "OptionError", "OutputError",
       "Plan", "PlannerError", "RunResult", "SamplingError", "Scenario", "ScenarioError", "SolveResult", "Status",
       "TmpgenError", "ValidationError", "Verdict", "compile", "load_scenario", "run", "solve", "validate"]


def test_dir_lists_the_api():
    import tmpgen

    assert [n for n in dir(tmpgen) if not n.startswith("__")] == API
    assert tmpgen.__all__ == API  # kept sorted


@pytest.mark.slow
def test_api_names_are_the_functions_even_after_their_modules_load():
    """tmpgen.solve / tmpgen.validate stay the functions when tmpgen/solve.py, tmpgen/check/validate.py load."""
    code = ("import tmpgen.solve, tmpgen.check.validate, tmpgen; from tmpgen.solve import SolveResult; "
            "import inspect; assert inspect.isfunction(tmpgen.solve) and inspect.isfunction(tmpgen.validate); "
            "from tmpgen import solve, run, Status; assert solve.__module__ == 'tmpgen.solve'; "
            "assert Status.SOLVED.exit_code == 0; print('ok')")
    out = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr
