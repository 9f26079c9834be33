"""Import structure: tmpgen.attachments stands alone, tmpgen's stage packages import only downward
(:data:`LAYERS`), no import cycle inside it, and importing tmpgen itself is cheap (the public API is
resolved on first use)."""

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


#: tmpgen's layers, lowest first, each with the modules and packages it holds (a package: every
#: module under it): the source tree is the import tree.  A module's runtime imports (top-level and
#: inside functions; not ``if TYPE_CHECKING``) go to its own layer or a lower one.  ``core`` is
#: the top-level modules every stage uses; ``tmpgen`` (its __init__) resolves the API lazily.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("attachments", ("tmpgen.attachments",)),  # the numpy-only EKF library (attachments/)
    ("core", ("tmpgen.errors", "tmpgen.limits", "tmpgen.text", "tmpgen.names", "tmpgen.inputs", "tmpgen.arguments",
              "tmpgen.fileio", "tmpgen.graph", "tmpgen.stats", "tmpgen.plan", "tmpgen.timing")),
    ("scenario", ("tmpgen.scenario",)),
    ("roadmap", ("tmpgen.roadmap",)),
    ("belief", ("tmpgen.belief",)),
    ("compiler", ("tmpgen.compiler",)),
    ("planners", ("tmpgen.planners",)),
    ("check", ("tmpgen.check",)),
    ("solve", ("tmpgen.solve", "tmpgen.densify", "tmpgen.relax")),
    ("pipeline", ("tmpgen.pipeline",)),
    ("report", ("tmpgen.report",)),
    ("execute", ("tmpgen.execute",)),
    ("scale", ("tmpgen.scale",)),
    ("cli", ("tmpgen.cli",)),
    ("api", ("tmpgen",)),
)


def _layer(module: str) -> int:
    """The index in :data:`LAYERS` of the layer holding ``module`` (its longest listed prefix)."""
    best: tuple[int, int] | None = None
    for i, (_, members) in enumerate(LAYERS):
        for m in members:
            if module == m or (m != "tmpgen" and module.startswith(m + ".")):
                if best is None or len(m) > best[0]:
                    best = (len(m), i)
    assert best is not None, f"{module}: in no layer of tests/test_imports.py's LAYERS (add it where it belongs)"
    return best[1]


def test_every_module_has_a_layer():
    graph = _runtime_imports()
    for name in graph:
        _layer(name)
    listed = {m for _, members in LAYERS for m in members}
    assert {m for m in listed if m != "tmpgen" and not any(n == m or n.startswith(m + ".") for n in graph)} == set()


def test_imports_go_only_downward():
    """Every runtime import of a module goes to its own layer or a lower one (:data:`LAYERS`):
    scenario < roadmap < belief < compiler < planners < check < solve < pipeline < report <
    execute < scale < cli.  Lazy imports inside functions count as imports too."""
    up = []
    for name, deps in sorted(_runtime_imports().items()):
        for dep in sorted(deps):
            if _layer(dep) > _layer(name):
                up.append(f"{name} ({LAYERS[_layer(name)][0]}) imports {dep} ({LAYERS[_layer(dep)][0]})")
    assert up == [], "imports up the layers:\n" + "\n".join(up)


def test_every_relative_import_names_a_module():
    """Every relative import in tmpgen/ (TYPE_CHECKING ones too) names a module or package that
    exists: the graph above skips what it cannot resolve, so a stale path (``from .belief import``
    inside tmpgen/compiler/, say, from a branch made before the stage packages) fails here and not
    only when that function first runs."""
    modules = set(_runtime_imports())
    stale = []
    for f in sorted((ROOT / "tmpgen").rglob("*.py")):
        parts = ("tmpgen", *f.relative_to(ROOT / "tmpgen").with_suffix("").parts)
        name = ".".join(parts).removesuffix(".__init__")
        package = name if f.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
                if module not in modules:
                    stale.append(f"{f.relative_to(ROOT)}:{node.lineno}: {module}")
    assert stale == []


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
