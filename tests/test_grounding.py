"""The ground, staged ENHSP form of the numeric flavour (tmpgen.compiler.grounding): equivalence with the
lifted goto_waypoint on every edge, the map back, determinism, UP round trip, and ENHSP for real."""

from __future__ import annotations

import numpy as np
import pytest
from test_compiler import Interpreter, build

from tmpgen.compiler.compiler import domain_schema, problem_schema
from tmpgen.compiler.encoding import COV_FLUENTS, CompileOptions
from tmpgen.errors import CompileError
from tmpgen.compiler.grounding import APPLY, GroundTask, enhsp_task, ground_schemas
from tmpgen.planners.runner import find_java
from tmpgen.solve import solve

NUMERIC = [CompileOptions(flavour="numeric"), CompileOptions(flavour="numeric", belief="trace")]
IDS = ["covariance", "trace"]


def _java_or_skip() -> None:
    try:
        find_java()
    except Exception as exc:  # noqa: BLE001 - the reason is printed in the skip
        pytest.skip(f"no Java runtime for ENHSP here: {exc}")


def _random_spd(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=(3, 3)) * 0.05
    return a @ a.T + np.diag([0.002, 0.002, 0.0003])


def _set_cov(it: Interpreter, S: np.ndarray) -> None:
    for n, i, j in COV_FLUENTS:
        it.values[(n, ())] = float(S[i, j])


@pytest.mark.parametrize("options", NUMERIC, ids=IDS)
def test_ground_goto_then_apply_equals_the_lifted_goto_on_every_edge(options):
    c = build(options, eta=0.5)
    ds, ps = domain_schema(c.model), problem_schema(c.model)
    gds, gps, back = ground_schemas(c.model)
    (goto,) = [t for t in ds.transitions if t.name == "goto_waypoint"]
    ground = {t.name.lower(): t for t in gds.transitions}
    rng = np.random.default_rng(3)
    staged = options.belief == "covariance"
    checked = 0
    for e in c.model.edges:
        name = next(k for k, v in back.items() if v == ("goto_waypoint", (e.source, e.target)))
        lifted, flat = Interpreter(ps), Interpreter(gps)
        for it in (lifted, flat):  # put the robot at the edge's source with a random belief
            it.facts = {f for f in it.facts if f[0] != "robot_at"} | {("robot_at", (e.source,))}
            if staged:
                _set_cov(it, _random_spd(rng) if it is lifted else lifted.cov())
            else:
                it.values[("tr", ())] = lifted.values[("tr", ())] if it is flat else float(rng.uniform(0.001, 0.1))
        b = {"?from": e.source, "?to": e.target}
        assert flat.enabled(ground[name], {}) == lifted.enabled(goto, b)
        if not lifted.enabled(goto, b):
            continue
        lifted.apply(goto, b)
        flat.apply(ground[name], {})
        if staged:
            assert not flat.enabled(ground[name], {})  # (pending) blocks the next goto
            flat.apply(ground[APPLY], {})
        for key, v in lifted.values.items():
            if key in flat.values:
                assert flat.values[key] == pytest.approx(v, rel=1e-12, abs=1e-15), (name, key)
        assert {f for f in flat.facts if f[0] == "robot_at"} == {("robot_at", (e.target,))}
        checked += 1
    assert checked >= len(c.model.edges) // 2, f"only {checked} of {len(c.model.edges)} edges applicable"


@pytest.mark.parametrize("options", NUMERIC, ids=IDS)
def test_the_map_back_names_every_edge_once(options):
    c = build(options)
    task = enhsp_task(c.model)
    gotos = {k: v for k, v in task.back.items() if v is not None}
    assert sorted(v[1] for v in gotos.values()) == sorted((e.source, e.target) for e in c.model.edges)
    assert (APPLY in task.back) == (options.belief == "covariance")
    k, (_, (a, b)) = next(iter(gotos.items()))
    assert task.lift(k.upper(), ()) == ("goto_waypoint", (a, b))
    expected = None if options.belief == "covariance" else ("belief_apply", ())
    assert task.lift("belief_apply", ()) == expected
    assert task.lift("something_else", ("x",)) == ("something_else", ("x",))


def test_ground_texts_are_deterministic_and_fold_every_static_function():
    c = build(CompileOptions(flavour="numeric"))
    t1, t2 = enhsp_task(c.model), enhsp_task(build(CompileOptions(flavour="numeric")).model)
    assert (t1.domain, t1.problem) == (t2.domain, t2.problem)
    for static in ("(edge ", "(len ", "(need ", "(nsteps ", "(ca11 ", "?from"):
        assert static not in t1.domain and static not in t1.problem
    assert "(:action goto__s__wp1\n    :parameters ()\n    :precondition (and (not (pending)) (robot_at s)" in t1.domain
    assert "; form: ground (ENHSP)" in t1.domain
    assert "(:goal (and (not (pending)) (robot_at g)" in t1.problem
    # the lifted files stay as they were: no form line
    assert "; form:" not in c.domain and "; form:" not in c.problem_text


@pytest.mark.slow
def test_ground_texts_round_trip_through_up_pddl_reader(tmp_path):
    from unified_planning.io import PDDLReader

    c = build(CompileOptions(flavour="numeric"))
    task = enhsp_task(c.model)
    (tmp_path / "d.pddl").write_text(task.domain)
    (tmp_path / "p.pddl").write_text(task.problem)
    problem = PDDLReader().parse_problem(str(tmp_path / "d.pddl"), str(tmp_path / "p.pddl"))
    assert len(problem.actions) == len(c.model.edges) + 1
    assert all(not a.parameters for a in problem.actions)


def test_pddl_plus_is_not_grounded():
    with pytest.raises(CompileError, match=r"grounds the numeric flavour only, got flavour 'pddl\+'"):
        enhsp_task(build(CompileOptions(flavour="pddl+")).model)


def test_a_name_clash_is_refused():
    c = build(CompileOptions(flavour="numeric"))
    from dataclasses import replace

    e = c.model.edges[0]
    clash = replace(c.model, edges=c.model.edges + (replace(e),))
    with pytest.raises(CompileError, match=r"ground action name 'goto__.*' is not unique"):
        enhsp_task(clash)


@pytest.mark.java
@pytest.mark.slow
@pytest.mark.parametrize("options", NUMERIC, ids=IDS)
def test_enhsp_on_the_ground_task_returns_the_lifted_plan(options):
    _java_or_skip()
    c = build(options, eta=0.5)
    ground = solve(c, timeout=60, ground=True)
    flat = solve(c, timeout=60, ground=False)
    assert ground.status.value == flat.status.value == "solved", (ground.message, flat.message)
    assert [s.action for s in ground.plan.steps] == ["goto_waypoint"] * len(ground.plan.steps)
    assert [(s.action, s.args) for s in ground.plan.steps] == [(s.action, s.args) for s in flat.plan.steps]
    assert ground.trace_at_goal == pytest.approx(flat.trace_at_goal, rel=1e-9)
    assert ground.up_plan is not None and len(ground.up_plan.actions) == len(ground.plan.steps)


def test_ground_task_type():
    task = enhsp_task(build(CompileOptions(flavour="numeric")).model)
    assert isinstance(task, GroundTask) and "back" not in repr(task)


@pytest.mark.slow
def test_cli_build_ground_writes_the_ground_form_and_its_map(tmp_path):
    import json

    from click.testing import CliRunner

    from tmpgen.cli import cli

    r = CliRunner().invoke(cli, ["build", "corridor", "--flavour", "numeric", "--ground", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    g = tmp_path / "ground"
    assert sorted(p.name for p in g.iterdir()) == ["actions.json", "domain.pddl", "problem.pddl"]
    actions = json.loads((g / "actions.json").read_text())["actions"]
    assert actions["belief_apply"] is None and actions["goto__s__wp1"] == {"action": "goto_waypoint", "args": ["s", "wp1"]}
    domain = (g / "domain.pddl").read_text()
    assert domain.count("(:action goto__") == len(actions) - 1 and "; form: ground (ENHSP)" in domain
    assert (tmp_path / "domain.pddl").read_text().count("(:action ") == 1  # the lifted files as ever


def test_cli_build_ground_refuses_pddl_plus_and_writes_nothing(tmp_path):
    from click.testing import CliRunner

    from tmpgen.cli import cli

    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["build", "corridor", "--flavour", "pddl+", "--ground", "-o", str(out)])
    assert r.exit_code == 1 and "grounds the numeric flavour only, got flavour 'pddl+'" in r.output
    assert not out.exists()
