"""Guided ENHSP (tmpgen.planners.guide, tmpgen.planners.anytime): the guide keeps every plan
(oracle: the exact planner's distance / trace front replayed through the guided schemas), its
lower bound is below the exact optimum, and ENHSP, run for real, solves near the optimum, proves
"no cheaper plan" below it, and improves monotonically."""

from __future__ import annotations

import math

import pytest
from test_compiler import Interpreter

from tmpgen.compiler.compiler import CompileOptions, compile
from tmpgen.compiler.grounding import APPLY
from tmpgen.planners.anytime import _start_lower
from tmpgen.planners.exact import exact_front, exact_plan, tables_from_model
from tmpgen.planners.guide import BLIND_SUFFIX, CHECK, compute_guide, guided_schemas, guided_task, path_cost
from tmpgen.planners.status import Status
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path
from tmpgen.solve import solve

SCENARIOS = ["detour_hall", "detour_hall_battery", "corridor_paper"]


def _compiled(name: str, poses: int = 40):
    path = resolve_scenario_path(name)
    scenario = load_scenario(path).with_planning(poses=poses)
    # without the chance constraint: at k = 3 the detour halls have no safe plan (the exact planner
    # proves it at m = 40), and these tests pin the anytime loop on eta-binding tasks
    return compile(scenario, options=CompileOptions(flavour="numeric", chance=False), scenario_path=str(path))


@pytest.fixture(scope="module", params=SCENARIOS)
def task(request):
    c = _compiled(request.param)
    return c, _front(c)


def _exact_optimum(c) -> float:
    r = exact_plan(c.scenario, c.roadmap, trace_weight=c.model.options.trace_weight,
                   tables=tables_from_model(c.model, c.roadmap), compiled=True, timed=False, timeout=60)
    assert r.solved
    return float(r.cost)


def _front(c, points: int = 5):
    """The first points of the exact front (the least-distance plans below eta and below each
    point's trace): the cost optimum is among them on these tasks, and they are plans to replay."""
    return exact_front(c.scenario, c.roadmap, tables=tables_from_model(c.model, c.roadmap), compiled=True,
                       timed=False, timeout=30, max_points=points)


def _replay(c, gds, gps, back, path) -> bool:
    """Drive the ground schemas along ``path`` (waypoint names): an enabled copy of each edge's
    goto (after the node's check action when it is enabled), then belief_apply; True when every
    step was enabled and the goal holds at the end."""
    by = {t.name.lower(): t for t in gds.transitions}
    it = Interpreter(gps)
    for a, b in zip(path, path[1:]):
        check = by.get(CHECK)
        if check is not None and it.enabled(check, {}):  # the current node's staged condition
            it.apply(check, {})
        copies = [by[k] for k, v in back.items() if v == ("goto_waypoint", (a, b)) and k in by]
        enabled = [t for t in copies if it.enabled(t, {})]
        if not enabled:
            return False
        it.apply(enabled[0], {})
        it.apply(by[APPLY], {})
    return all(it.holds(g, {}) for g in gps.goal)


def test_the_guide_keeps_every_front_plan(task):
    c, front = task
    assert front.points
    guide = compute_guide(c)
    w = guide.trace_weight
    assert _start_lower(guide) <= min(q.cost(w) for q in front.points) * (1 + 1e-9)
    unbounded = guided_schemas(c.model, guide)
    for q in front.points:
        dist, tr = path_cost(guide, list(zip(q.path, q.path[1:])))
        assert dist == pytest.approx(q.distance, rel=1e-9) and tr == pytest.approx(q.trace, rel=1e-7)
        assert _replay(c, *unbounded[:3], q.path), q.path
        # under a cost bound just above the plan's own cost the plan still passes every condition,
        # with the observation-free copies and without them, caps on a grid or exact
        for blind, grid in ((True, 0.0), (False, 0.0), (True, 0.25)):
            bounded = guided_schemas(c.model, guide, j_bound=q.cost(w) * (1 + 1e-7), blind=blind, grid=grid)
            assert _replay(c, *bounded[:3], q.path), (q.path, blind, grid)


def test_the_guide_prunes_on_the_detour_hall():
    c = _compiled("detour_hall")
    guide = compute_guide(c)
    gds, _, back, kept = guided_schemas(c.model, guide, j_bound=18.4)
    # the bound leaves out edges and adds the observation-free copies on the short lane
    assert kept < len(c.model.edges)
    assert any(t.name.endswith(BLIND_SUFFIX) for t in gds.transitions)
    assert [t.name for t in gds.transitions if t.name == CHECK] == [CHECK]
    assert all((back[t.name.lower()] is None) == (t.name in (APPLY, CHECK))
               for t in gds.transitions)


@pytest.mark.java
@pytest.mark.slow
def test_enhsp_finds_below_and_proves_above_the_optimum(tmp_path):
    c = _compiled("detour_hall")
    guide = compute_guide(c)
    opt = _exact_optimum(c)
    for factor, expect in ((1.005, Status.SOLVED), (0.995, Status.UNSOLVABLE)):
        task, _ = guided_task(c.model, guide, j_bound=opt * factor)
        d = tmp_path / f"f{factor}"
        d.mkdir()
        (d / "domain.pddl").write_text(task.domain)
        (d / "problem.pddl").write_text(task.problem)
        res = solve((d / "domain.pddl", d / "problem.pddl"), params="-s gbfs -h hadd -dap", timeout=120)
        assert res.status is expect, res.message
        if expect is Status.SOLVED:
            path = [task.lift(s.action, s.args)[1] for s in res.plan.steps if task.lift(s.action, s.args)]
            dist, tr = path_cost(guide, path)
            assert opt * (1 - 1e-9) <= dist + guide.trace_weight * tr < opt * factor


@pytest.mark.java
@pytest.mark.slow
@pytest.mark.parametrize("name", ["detour_hall", "detour_hall_battery"])
def test_default_solve_is_the_anytime_loop(name):
    c = _compiled(name)
    opt = _exact_optimum(c)
    res = solve(c, timeout=120)
    assert res.status is Status.SOLVED, res.message
    a = res.anytime
    assert a is not None and res.to_json()["anytime"]["rounds"] == a["rounds"]
    assert a["lower_bound"] <= opt * (1 + 1e-9) <= a["cost"] * (1 + 1e-9)
    assert a["cost"] <= opt * 1.02  # the floor, here as a check of this one task
    solved = [r for r in a["rounds"] if r["cost"] is not None]
    assert solved and all(r["bound"] is None or r["cost"] < r["bound"] for r in solved)
    costs = [r["cost"] for r in solved]
    assert costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)  # strictly improving
    assert a["cost"] == costs[-1] and not math.isnan(a["cost"])


@pytest.mark.java
@pytest.mark.slow
def test_pareto_points_are_plans_beside_the_exact_front(tmp_path):
    from tmpgen.report.report import PARETO_FILES, pareto_files, pareto_table
    from tmpgen.solve import pareto

    c = _compiled("detour_hall")
    res = pareto(c, timeout=60, weights=(0.0, 1.0), max_points=6)
    w = res.trace_weight
    assert res.enhsp.points and res.exact.points
    pts = res.enhsp.points
    assert all(a.distance < b.distance and a.trace > b.trace for a, b in zip(pts, pts[1:]))  # none dominated
    guide = compute_guide(c)
    for q in pts:  # every point is a plan of the task, its numbers re-evaluated
        dist, tr = path_cost(guide, list(q.path))
        assert (dist, tr) == pytest.approx((q.distance, q.trace)) and tr < c.model.eta
    opt = _exact_optimum(c)
    assert res.exact.best(w).cost(w) == pytest.approx(opt, rel=1e-9)
    assert 0.0 <= res.gap <= 0.02
    files = pareto_files(res)
    assert sorted(files) == sorted(PARETO_FILES)
    assert f"{100 * res.gap:.2f} %" in pareto_table(res) and files["pareto.png"][:4] == b"\x89PNG"


@pytest.mark.java
@pytest.mark.slow
def test_the_exact_prechecks_plan_bounds_round_one_on_a_safe_binding_task():
    """detour_lanes (chance constraint on, eta binds): the exact pre-check's plan cost ``known``
    (at least the optimum) sets round 1's bound ``known (1 + gap)``, so ENHSP's first run has a plan
    to find; the loop ends within the gap of it, above the proven lower bound."""
    path = resolve_scenario_path("detour_lanes")
    c = compile(load_scenario(path), options=CompileOptions(flavour="numeric"), scenario_path=str(path))
    opt = _exact_optimum(c)
    res = solve(c, timeout=120)
    assert res.status is Status.SOLVED, res.message
    a = res.anytime
    first = a["rounds"][0]
    assert first["bound"] >= opt * 1.01 * (1 - 1e-9) and first["cost"] is not None and first["cost"] < first["bound"]
    assert a["lower_bound"] <= opt * (1 + 1e-9) <= a["cost"] * (1 + 1e-9) <= opt * 1.02
    assert "gap closed" in a["reason"] or "of the exact pre-check's plan" in a["reason"]


def test_no_round_starts_without_time_left():
    """A first round that overruns its share (as a JVM can) leaves no time: the loop stops with
    "time budget spent" instead of starting round 2 with a negative timeout."""
    import time

    from tmpgen.planners.anytime import anytime_solve
    from tmpgen.solve import SolveResult

    c = _compiled("detour_hall")
    shares = []

    def run(task, plist, share):  # an ENHSP run that overruns its share and finds nothing
        shares.append(share)
        time.sleep(share + 0.3)
        return SolveResult(status=Status.TIMEOUT, message="stopped by the timeout", planner="enhsp")

    out = anytime_solve(c, run, timeout=1.5)
    assert len(shares) == 1 and shares[0] > 0
    assert out.cost is None and out.reason == "time budget spent" and not out.closed


def test_the_best_plan_tmpgen_holds_is_returned():
    """issue 26: where the exact pre-check's plan has a lower J than the anytime loop's, it is the
    plan returned (its path, trace and cost), and the record says so; else ENHSP's stays."""
    from dataclasses import replace

    from tmpgen.planners.exact import compiled_problem, search
    from tmpgen.solve import SolveResult, _best_of, _inputs

    path = resolve_scenario_path("detour_lanes")
    c = compile(load_scenario(path), options=CompileOptions(flavour="numeric"), scenario_path=str(path))
    found = search(compiled_problem(c), timed=False, epsilon=0.1)
    assert found.solved and found.plan is not None
    other = SolveResult(status=Status.SOLVED, message="enhsp", planner="enhsp", plan=found.plan,
                        anytime={"cost": found.cost * 1.01}, stats={"cost": found.cost * 1.01})
    got = _best_of(other, found, _inputs(c))  # the loop's own plan does not matter here, only its cost
    assert got.plan == found.plan and got.stats["cost"] == found.cost and got.trace_at_goal == found.trace
    assert got.anytime["returned"] == "exact pre-check" and "returned the exact pre-check's plan" in got.message
    assert got.path and got.path[0]["name"] == "s"
    better = replace(other, anytime={"cost": found.cost * 0.99})
    assert _best_of(better, found, _inputs(c)) is better
    assert _best_of(other, None, _inputs(c)) is other
    assert _best_of(replace(other, anytime={"cost": found.cost}), found, _inputs(c)).anytime == {"cost": found.cost}
