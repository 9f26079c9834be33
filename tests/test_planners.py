"""tmpgen.planners: one Status and its UP mapping, one parameter table, the engine's per-call text
and the same status rules on the PDDLWriter path."""

from __future__ import annotations

import ast
import json
import shutil
from pathlib import Path

import pytest
from unified_planning.engines import LogLevel, LogMessage
from unified_planning.engines import PlanGenerationResultStatus as PGS

from tmpgen.planners.enhsp import PddlText, TmpgenEnhspEngine
from tmpgen.compiler.params import DEFAULT_PARAMS, default_params, enhsp_params
from tmpgen.planners.status import EXIT_CODES, Status, from_up_status, to_up_status

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data" / "enhsp_outputs"
PE = "-planner sat-hmrp -delta 1 -pe"


needs_java = pytest.mark.java  # conftest skips these, saying why, when no Java can be found


# --------------------------------------------------------------------------- Status


@pytest.mark.parametrize("status", list(Status))
def test_every_status_has_an_exit_code_and_a_up_status(status):
    assert status.exit_code == EXIT_CODES[status]
    up = to_up_status(status)
    if status in (Status.SOLVED, Status.UNSOLVABLE, Status.TIMEOUT, Status.MEMORY):
        assert from_up_status(up) is status  # round trip for what UP can say
    else:
        assert up is PGS.INTERNAL_ERROR


@pytest.mark.parametrize("up, status", [
    (PGS.SOLVED_OPTIMALLY, Status.SOLVED), (PGS.SOLVED_SATISFICING, Status.SOLVED),
    (PGS.UNSOLVABLE_PROVEN, Status.UNSOLVABLE), (PGS.TIMEOUT, Status.TIMEOUT), (PGS.MEMOUT, Status.MEMORY),
    (PGS.INTERNAL_ERROR, Status.ERROR), (PGS.UNSUPPORTED_PROBLEM, Status.ERROR),
    (PGS.UNSOLVABLE_INCOMPLETELY, Status.ERROR),
])
def test_from_up_status(up, status):
    assert from_up_status(up) is status


def test_optimal_solved_maps_to_solved_optimally():
    assert to_up_status(Status.SOLVED, optimal=True) is PGS.SOLVED_OPTIMALLY


def test_one_status_class_in_the_package():
    """No module of tmpgen defines a second class named Status (or a second parameter table)."""
    defined: dict[str, list[str]] = {}
    for f in sorted((ROOT / "tmpgen").rglob("*.py")):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        for node in tree.body:
            names = [node.name] if isinstance(node, ast.ClassDef) else [
                t.id for n in [node] if isinstance(n, (ast.Assign, ast.AnnAssign))
                for t in (n.targets if isinstance(n, ast.Assign) else [n.target]) if isinstance(t, ast.Name)]
            for name in names:
                if name in ("Status", "DEFAULT_PARAMS"):
                    defined.setdefault(name, []).append(str(f.relative_to(ROOT)))
    assert defined == {"Status": ["tmpgen/planners/status.py"], "DEFAULT_PARAMS": ["tmpgen/compiler/params.py"]}


@pytest.mark.parametrize("module", sorted(p.name for p in (ROOT / "tmpgen" / "planners" / "exact").glob("*.py")
                                           if p.name != "engine.py"))
def test_exact_search_imports_no_unified_planning(module):
    """The exact planner is numpy only; its unified-planning engine (engine.py) is the one exception."""
    tree = ast.parse((ROOT / "tmpgen" / "planners" / "exact" / module).read_text(encoding="utf-8"))
    mods = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    mods += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not [m for m in mods if m.startswith(("unified_planning", "up_enhsp")) or m == "engine"]


# --------------------------------------------------------------------------- parameters


@pytest.mark.parametrize("flavour", sorted(DEFAULT_PARAMS))
def test_names_json_records_what_solve_runs(flavour):
    """names.json's enhsp_params is the table's row with -delta and -pt: the engine's command."""
    from tmpgen.compiler.compiler import CompileOptions, compile
    from tmpgen.scenario.scenario import load_scenario

    c = compile(load_scenario(ROOT / "tests" / "golden" / "tiny.yaml"), options=CompileOptions(flavour=flavour))
    recorded = tuple(c.names["enhsp_params"].split())
    assert recorded == default_params(flavour, c.scenario.planning.delta)
    assert recorded[:len(DEFAULT_PARAMS[flavour])] == DEFAULT_PARAMS[flavour] and recorded[-1] == "-pt"
    eng = TmpgenEnhspEngine()
    assert tuple(eng._params_for(c.problem)) == recorded
    assert enhsp_params(None, flavour=flavour, delta=c.scenario.planning.delta) == recorded[:-1]


# --------------------------------------------------------------------------- the engine


def _logs(name: str) -> tuple[dict, list[LogMessage]]:
    meta = json.loads((DATA / f"{name}.json").read_text())
    return meta, [LogMessage(LogLevel.INFO, (DATA / f"{name}.stdout").read_text()),
                  LogMessage(LogLevel.ERROR, (DATA / f"{name}.stderr").read_text())]


@pytest.mark.parametrize("name, up", [
    ("grammar-bad-predicate", PGS.INTERNAL_ERROR),    # exit 0, no plan: up-enhsp would say UNSOLVABLE_PROVEN
    ("grammar-up-pddlwriter", PGS.INTERNAL_ERROR),
    ("crash-extract-plan", PGS.INTERNAL_ERROR),
    ("unsolvable", PGS.UNSOLVABLE_PROVEN),
    ("oom", PGS.MEMOUT),
])
def test_pddlwriter_path_maps_statuses_by_interpret(name, up):
    meta, logs = _logs(name)
    eng = TmpgenEnhspEngine(params=PE)
    assert eng._result_status(None, None, meta["retval"], logs) is up
    assert eng.last_outcome is not None and eng.last_outcome.run is None


def test_pddlwriter_path_solved_needs_a_plan():
    meta, logs = _logs("solved")
    eng = TmpgenEnhspEngine(params=PE)
    assert eng._result_status(None, None, meta["retval"], logs) is PGS.INTERNAL_ERROR
    assert eng.last_outcome.interpretation.status is Status.BAD_OUTPUT
    assert eng._result_status(None, object(), meta["retval"], logs) is PGS.SOLVED_SATISFICING


def _text(domain: str, problem: str) -> PddlText:
    return PddlText((DATA / "pddl" / f"{domain}.domain.pddl").read_text(),
                    (DATA / "pddl" / f"{problem}.problem.pddl").read_text())


@pytest.mark.java
@pytest.mark.slow
@needs_java
def test_text_is_per_call(tmp_path):
    """Two problems on one engine: each call runs its own text (none is kept from the last)."""
    eng = TmpgenEnhspEngine(params=PE)
    first = eng._solve(_text("robot3", "robot3"), timeout=60)
    second = eng._solve(_text("robot3", "robot3-noedge"), timeout=60)
    assert first.status is PGS.SOLVED_SATISFICING and second.status is PGS.UNSOLVABLE_PROVEN
    # use_pddl is for the next call only
    d, p = _text("robot3", "robot3-noedge").tmpgen_info.values()
    eng.use_pddl(d, p)
    assert eng._solve(_text("robot3", "robot3"), timeout=60).status is PGS.UNSOLVABLE_PROVEN
    assert eng._solve(_text("robot3", "robot3"), timeout=60).status is PGS.SOLVED_SATISFICING


@pytest.mark.java
@pytest.mark.slow
@needs_java
def test_pddlwriter_fallback_runs_with_our_java(tmp_path):
    from unified_planning.io import PDDLReader

    d, p = tmp_path / "d.pddl", tmp_path / "p.pddl"
    shutil.copy(DATA / "pddl" / "robot3.domain.pddl", d)
    shutil.copy(DATA / "pddl" / "robot3.problem.pddl", p)
    problem = PDDLReader().parse_problem(str(d), str(p))
    eng = TmpgenEnhspEngine(params="-planner sat-hmrp -delta 1")
    res = eng._solve(problem, timeout=60)
    assert res.status is PGS.SOLVED_SATISFICING
    assert eng.last_outcome.interpretation.status is Status.SOLVED
