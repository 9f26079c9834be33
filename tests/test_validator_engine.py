"""``tmpgen-validator``: tmpgen's validate() as a unified-planning PlanValidator, round trip with
``tmpgen-exact`` on both flavours (no Java), broken plans INVALID with their reasons, foreign
problems refused."""

from __future__ import annotations

import copy
from importlib.resources import files

import pytest
import unified_planning.plans as upp
from unified_planning.engines import ValidationResultStatus as VRS
from unified_planning.model import Problem
from unified_planning.shortcuts import OneshotPlanner, PlanValidator

import tmpgen
from tmpgen.check.engine import ENGINE_NAME, NotATmpgenTask, ValidatorEngine
from tmpgen.compiler.encoding import CompileOptions
from tmpgen.errors import ValidationError
from tmpgen.planners.enhsp import VALIDATOR, register_engines
from tmpgen.planners.up_plan import from_up_plan


@pytest.fixture(scope="module", params=["numeric", "pddl+"])
def solved(request):
    """(compiled corridor at 14 poses, its tmpgen-exact UP plan) per flavour."""
    path = str(files("tmpgen.scenarios").joinpath("corridor.yaml"))  # names.json records it
    sc = tmpgen.load_scenario(path).with_planning(poses=14)
    compiled = tmpgen.compile(sc, options=CompileOptions(flavour=request.param), scenario_path=path)
    register_engines()
    with OneshotPlanner(name="tmpgen-exact") as planner:
        res = planner.solve(compiled.up_problem)
    assert res.plan is not None, res
    return compiled, res.plan


def _validate(problem, plan, **params):
    register_engines()
    with PlanValidator(name=ENGINE_NAME, params=params) as validator:
        return validator.validate(problem, plan)


def test_registered_by_register_engines() -> None:
    assert VALIDATOR == (ENGINE_NAME, ValidatorEngine.__module__, ValidatorEngine.__name__)
    register_engines()
    register_engines()  # idempotent
    with PlanValidator(name=ENGINE_NAME) as v:
        assert isinstance(v, ValidatorEngine) and v.name == ENGINE_NAME
        assert v.get_credits() is None  # no banner


def test_round_trip_with_the_exact_planner_agrees_with_validate(solved) -> None:
    compiled, plan = solved
    timed = compiled.options.flavour == "pddl+"
    assert isinstance(plan, upp.TimeTriggeredPlan if timed else upp.SequentialPlan)
    res = _validate(compiled.up_problem, plan)
    verdict = tmpgen.validate(compiled, from_up_plan(plan, timed=timed))
    assert verdict.label == "VALID"
    assert res.status is VRS.VALID and res.engine_name == ENGINE_NAME
    assert res.metrics["verdict"] == verdict.label and res.log_messages == []
    assert float(res.metrics["ekf_trace"]) == verdict.numbers["ekf_trace"]


def test_a_plan_short_of_the_goal_is_invalid_with_its_reasons(solved) -> None:
    compiled, plan = solved
    if isinstance(plan, upp.SequentialPlan):
        broken = upp.SequentialPlan(plan.actions[:-1])  # the last goto_waypoint dropped
    else:
        last_goto = max(i for i, (_, ai, _) in enumerate(plan.timed_actions) if ai.action.name == "goto_waypoint")
        broken = upp.TimeTriggeredPlan([x for i, x in enumerate(plan.timed_actions) if i != last_goto])
    res = _validate(compiled.up_problem, broken)
    assert res.status is VRS.INVALID and res.metrics["verdict"] == "INVALID"
    messages = [m.message for m in res.log_messages]
    assert any("not at the goal 'g'" in m for m in messages), messages
    assert any(m.startswith("PDDL: ") for m in messages), messages
    verdict = tmpgen.validate(compiled, from_up_plan(broken, timed=compiled.options.flavour == "pddl+"))
    assert messages == list(verdict.reasons)


def test_a_flawed_plan_is_invalid_with_the_ellipse_reason(solved) -> None:
    compiled, plan = solved
    res = _validate(compiled.up_problem, plan, k_sigma=50.0)  # tests/test_validate.py's K_BIG
    assert res.status is VRS.INVALID and res.metrics["verdict"] == "FLAWED"
    assert res.metrics["pddl_valid"] == "True"
    assert any("50-sigma position ellipse leaves the safe space" in m.message for m in res.log_messages)


def test_the_problem_may_be_a_copy_without_the_texts(solved) -> None:
    """tmpgen.solve's per-call copies drop the PDDL texts: they are rendered from the model."""
    compiled, plan = solved
    problem = copy.copy(compiled.up_problem)
    problem.tmpgen_info = {k: v for k, v in compiled.tmpgen_info.items() if k not in ("domain_text", "problem_text")}
    assert _validate(problem, plan).status is VRS.VALID


def test_foreign_problems_are_refused() -> None:
    with pytest.raises(NotATmpgenTask, match="validates only problems built by tmpgen.compile.*'foreign'"):
        _validate(Problem("foreign"), upp.SequentialPlan([]))
    assert issubclass(NotATmpgenTask, ValidationError)


def test_a_problem_with_only_names_json_is_recompiled(solved) -> None:
    from tmpgen.compiler.up_problem import TmpgenProblem

    compiled, plan = solved
    names = {k: v for k, v in compiled.names.items()}
    assert _validate(TmpgenProblem("from-names", {"names": names}), plan).status is VRS.VALID
    names["scenario"] = {**names["scenario"], "path": None, "source": None}
    with pytest.raises(NotATmpgenTask, match="tmpgen-validator: .*scenario"):
        _validate(TmpgenProblem("no-path", {"names": names}), plan)



def test_a_plan_that_is_no_path_of_the_task_is_invalid_with_validates_message(solved) -> None:
    """validate() raises ValidationError for a plan that is no path of the task (a waypoint not in
    its roadmap: here an object of another task): the engine answers INVALID with that message."""
    from unified_planning.model import Object

    compiled, plan = solved
    problem = compiled.up_problem
    s = problem.object("s")
    stranger = upp.ActionInstance(problem.action("goto_waypoint"), (s, Object("wp99", s.type)))
    broken = (upp.SequentialPlan([stranger]) if isinstance(plan, upp.SequentialPlan)
              else upp.TimeTriggeredPlan([(0, stranger, None)]))
    with pytest.raises(ValidationError, match="'wp99' is not a waypoint of the roadmap") as exc:
        tmpgen.validate(compiled, from_up_plan(broken, timed=compiled.options.flavour == "pddl+"))
    res = _validate(problem, broken)
    assert res.status is VRS.INVALID and res.metrics == {"verdict": "INVALID"}
    assert [m.message for m in res.log_messages] == [str(exc.value)]
