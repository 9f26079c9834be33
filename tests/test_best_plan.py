"""The plan returned is the best tmpgen holds (issue 26, point 5): where the exact pre-check's plan
has a lower J than ENHSP's -- one run, the chance-rows rounds or the anytime loop -- or ENHSP ran
out of time without a plan, the pre-check's plan is returned, validated like any other, and
result.json's ``plan_source`` says which planner produced it."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.compiler.compiler import CompileOptions, compile
from tmpgen.planners.exact import compiled_problem, search
from tmpgen.planners.guide import walk_cost
from tmpgen.planners.runner import find_java
from tmpgen.planners.status import Status
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path
from tmpgen.solve import SolveResult, _best_of, _inputs


def _java() -> str | None:
    try:
        return find_java()
    except Exception:
        return None


@pytest.fixture(scope="module")
def corridor():  # type: ignore[no-untyped-def]
    path = resolve_scenario_path("corridor")
    c = compile(load_scenario(path), options=CompileOptions(flavour="pddl+"), scenario_path=str(path))
    found = search(compiled_problem(c), timed=True, epsilon=0.0)
    assert found.solved and found.plan is not None
    return c, found


def _walk(plan) -> list[tuple[str, str]]:  # type: ignore[no-untyped-def]
    return [(str(s.args[0]), str(s.args[1])) for s in plan.steps if s.action == "goto_waypoint"]


def test_a_timeout_with_a_pre_check_plan_returns_that_plan(corridor) -> None:  # type: ignore[no-untyped-def]
    c, found = corridor
    timeout = SolveResult(status=Status.TIMEOUT, message="ENHSP was stopped by the timeout of 60 s", planner="enhsp",
                          stats={"expanded": 11000.0})
    got = _best_of(timeout, found, _inputs(c))
    assert got.status is Status.SOLVED and got.plan == found.plan and got.plan_source == "exact pre-check"
    assert got.message.startswith("ENHSP was stopped by the timeout") and "exact pre-check's plan" in got.message
    assert got.stats == {"expanded": 11000.0, "cost": found.cost} and got.trace_at_goal == found.trace
    j = got.to_json()
    assert j["plan_source"] == "exact pre-check" and j["planner"] == "enhsp" and j["plan"]
    # nothing to return: the timeout stands
    assert _best_of(timeout, None, _inputs(c)) is timeout
    assert _best_of(timeout, replace(found, plan=None), _inputs(c)) is timeout


def test_a_one_run_plan_is_costed_on_the_compiled_task(corridor) -> None:  # type: ignore[no-untyped-def]
    """No anytime record: ENHSP's J is its walk on the compiled numbers (the exact search's own);
    the optimal plan found by the pre-check is kept over itself (not lower by more than rounding)."""
    c, found = corridor
    dist, trace = walk_cost(compiled_problem(c), _walk(found.plan))
    assert dist + compiled_problem(c).trace_weight * trace == pytest.approx(found.cost, rel=1e-12)
    mine = SolveResult(status=Status.SOLVED, message="plan found", planner="enhsp", plan=found.plan)
    assert _best_of(mine, found, _inputs(c)) is mine
    assert mine.to_json()["plan_source"] == "enhsp"
    assert SolveResult(status=Status.UNSOLVABLE, message="no", planner="enhsp").to_json()["plan_source"] is None


@pytest.mark.java
@pytest.mark.slow
@pytest.mark.skipif(_java() is None, reason="no Java")
def test_enhsp_worse_than_the_pre_check_returns_the_pre_checks_plan(tmp_path: Path, corridor) -> None:  # type: ignore[no-untyped-def]
    """The corridor's PDDL+ flavour, one ENHSP run (real ENHSP): its plan costs more than the exact
    pre-check's (J 15.14 against 14.78 when measured), so the pre-check's plan is the one returned,
    validated VALID like any other; result.json says where it came from and both costs."""
    c, found = corridor
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["solve", "corridor", "--flavour", "pddl+", "--once", "--quiet", "-o", str(out)])
    res = json.loads((out / "result.json").read_text())
    assert r.exit_code == 0, r.output
    assert res["planner"] == "enhsp" and res["plan_source"] == "exact pre-check"
    assert res["validation"]["verdict"] == "VALID"
    assert res["stats"]["cost"] == pytest.approx(found.cost, rel=1e-9)
    enhsp_j = float(res["message"].split("ENHSP's ")[1].split()[0])
    assert found.cost < enhsp_j
    assert (out / "plan.pddl").read_text().count("goto_waypoint") == len(_walk(found.plan))
