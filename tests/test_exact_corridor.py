"""The exact planner on the real EKF tables, through the compiler and unified-planning.

* a small hand-made corridor roadmap: the search (linear-fractional edge maps) equals brute force
  over every path within the horizon with the step-by-step EKF of ``tmpgen.attachments``;
* battery and eta infeasibility proven on the sampled corridor, with the reasons;
* ``OneshotPlanner(name='tmpgen-exact')`` on ``tmpgen.compile`` problems (PDDL+ and numeric), the
  plans pass ``tmpgen.check.validate``'s PDDL replay and timeline checks; foreign problems are refused.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
import unified_planning.plans as upp
from unified_planning.engines import PlanGenerationResultStatus as PGS
from unified_planning.shortcuts import OneshotPlanner, Problem

from tmpgen.belief.belief import edge_beliefs
from tmpgen.compiler.compiler import CompileOptions, TmpgenProblem, compile
from tmpgen.planners.exact.engine import ENGINE_NAME, NotATmpgenProblem, register_engine, solve_problem
from tmpgen.planners.exact import exact_plan
from tmpgen.planners.status import Status
from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import Edge, Node, Roadmap, heading
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import Battery, scenario_from_dict
from tmpgen.check.validate import validate


#: The paper's corridor as these tests know it (18 x 4 m, two inner walls, four landmarks), inline so
#: the tests do not move when the bundled scenario is retuned.
CORRIDOR = {
    "name": "corridor",
    "map": {"boundary": [[0, 0], [18, 0], [18, 4], [0, 4]],
            "obstacles": [{"name": "wall1", "polygon": [[4, 1.9], [8, 1.9], [8, 2.1], [4, 2.1]]},
                          {"name": "wall2", "polygon": [[10, 1.9], [14, 1.9], [14, 2.1], [10, 2.1]]}]},
    "robot": {"radius": 0.2, "speed": 0.5, "noise": {"trans": 0.004, "drift": 0.0015, "turn": 0.01}},
    "sensor": {"range": 2.5, "fov_deg": 270, "range_std": 0.05, "bearing_std_deg": 2.0},
    "landmarks": [{"name": "lm1", "x": 3.0, "y": 3.6}, {"name": "lm2", "x": 7.0, "y": 0.4},
                  {"name": "lm3", "x": 11.0, "y": 3.6}, {"name": "lm4", "x": 15.0, "y": 0.4}],
    "belief": {"mu0": [0.8, 2.0, 0.0], "sigma0": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]},
    "goal": [17.2, 2.0, 0.0],
    "planning": {"poses": 40, "delta": 1.0, "dfactor": 1, "horizon": 20, "seed": 1},
}


@pytest.fixture(scope="module")
def corridor():
    sc = scenario_from_dict(CORRIDOR, source="corridor-test.yaml")
    world = build_world(sc.map, sc.robot.radius)
    return sc, world, sample_roadmap(sc, world)


# --------------------------------------------------------------------------- real EKF vs brute force

_POINTS = {  # a coarse corridor roadmap: both lanes, nodes near the four landmarks
    "s": (0.8, 2.0), "g": (17.2, 2.0), "wp1": (3.0, 3.0), "wp2": (3.0, 1.0), "wp3": (7.0, 1.0),
    "wp4": (7.0, 3.0), "wp5": (9.0, 2.0), "wp6": (11.5, 3.0), "wp7": (15.0, 1.0),
}


def _small_roadmap(world) -> Roadmap:
    names = list(_POINTS)
    nodes = tuple(Node(n, *_POINTS[n], 0.0) for n in names)
    edges = []
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            pa, pb = _POINTS[a], _POINTS[b]
            if i != j and math.dist(pa, pb) <= 6.0 and world.segment_free(pa, pb):
                edges.append(Edge(i, j, math.dist(pa, pb), heading(pa, pb)))
    return Roadmap("corridor", 0, nodes, tuple(sorted(edges, key=lambda e: (e.source, e.target))), 0, 1)


def _brute_force(sc, rm, tables, trace_weight, horizon, eta):
    """Every node path from s within ``horizon`` (time = sum of n_steps * Delta), covariance by the
    attachments' step-by-step EKF (``EdgeBelief.propagate``), not the edge maps."""
    best = (math.inf, None)
    min_trace = math.inf
    stack = [(rm.start, 0.0, 0.0, sc.belief.Sigma0, (rm.start,))]
    while stack:
        v, d, t, S, path = stack.pop()
        if v == rm.goal:
            tr = float(np.trace(S))
            min_trace = min(min_trace, tr)
            if eta is None or tr < eta:
                best = min(best, (d + trace_weight * tr, path))
        for e in rm.out_edges[v]:
            tb = tables[(e.source, e.target)]
            nt = t + tb.n_steps * sc.planning.delta
            if nt <= horizon + 1e-9:
                stack.append((e.target, d + tb.length, nt, tb.propagate(S)[-1], path + (e.target,)))
    return best, min_trace


@pytest.mark.parametrize("delta, dfactor, weight, slack", [
    (1.0, 1.0, 0.0, 1.3), (1.0, 1.0, 30.0, 1.3), (2.0, 1.0, 100.0, 1.3), (0.5, 2.0, 300.0, 1.5),
])
@pytest.mark.slow
def test_real_ekf_search_equals_brute_force(corridor, delta, dfactor, weight, slack) -> None:
    sc, world, _ = corridor
    rm = _small_roadmap(world)
    s0 = sc.with_planning(delta=delta, dfactor=dfactor)
    tables = edge_beliefs(s0, rm, world, s0.planning.delta_trans, trace_fit="family")
    shortest = exact_plan(s0.with_planning(horizon=1000.0), rm, trace_weight=0.0, tables=tables).time
    s = s0.with_planning(horizon=shortest * slack)
    horizon = math.floor(s.planning.horizon / delta + 1e-9) * delta
    (bcost, bpath), _ = _brute_force(s, rm, tables, weight, horizon, None)
    r = exact_plan(s, rm, trace_weight=weight, tables=tables)
    assert r.status is Status.SOLVED
    assert r.cost == pytest.approx(bcost, rel=1e-9)
    assert r.path == tuple(rm.nodes[i].name for i in bpath)


def test_real_ekf_eta_bound_is_the_brute_force_minimum(corridor) -> None:
    sc, world, _ = corridor
    rm = _small_roadmap(world)
    s = sc.with_planning(horizon=22.0)
    tables = edge_beliefs(s, rm, world, s.planning.delta_trans, trace_fit="family")
    _, min_trace = _brute_force(s, rm, tables, 1.0, 22.0, None)
    no = exact_plan(s.with_planning(eta=min_trace * 0.999), rm, trace_weight=1.0, tables=tables)
    assert no.status is Status.UNSOLVABLE
    assert no.reason.startswith(f"no route reaches trace < eta {min_trace * 0.999:.4g} within the horizon")
    m = re.search(r"the smallest goal trace any route reaches is at least ([0-9.e-]+)", no.reason)
    assert m and 0.9 * min_trace <= float(m.group(1)) <= min_trace  # sound, and tight on the real EKF
    yes = exact_plan(s.with_planning(eta=min_trace * 1.001), rm, trace_weight=1.0, tables=tables)
    assert yes.solved and yes.trace == pytest.approx(min_trace, rel=1e-9)


# --------------------------------------------------------------------------- sampled corridor


def test_battery_infeasible_is_proven(corridor) -> None:
    sc, world, rm = corridor
    low = dataclasses.replace(sc, battery=Battery(charge=40.0, k=0.11, c0=101.0, threshold=20.0))
    r = exact_plan(low, rm, trace_weight=1.0, world=world)
    assert r.status is Status.UNSOLVABLE and r.plan is None
    assert r.reason.startswith("no roadmap path within the battery's 2.578 time units (charge 40 -> threshold 20)")


def test_battery_feasible_at_dfactor_2(corridor) -> None:
    sc, world, rm = corridor
    s = dataclasses.replace(sc, battery=Battery(charge=80.0, k=0.11, c0=101.0, threshold=20.0)).with_planning(dfactor=2)
    r = exact_plan(s, rm, trace_weight=1.0, world=world)
    assert r.solved
    assert r.charge == pytest.approx(101.0 - 21.0 * math.exp(0.11 * r.time)) and r.charge >= 20.0
    assert r.time <= s.battery.time_to_threshold()


def _shortest_steps_time(sc, rm, world) -> float:
    """Dijkstra on n_steps * Delta: the fewest time units any s -> g path needs."""
    import heapq

    tables = edge_beliefs(sc, rm, world)
    best, heap = {rm.start: 0.0}, [(0.0, rm.start)]
    while heap:
        d, v = heapq.heappop(heap)
        for e in rm.out_edges[v]:
            nd = d + tables[(e.source, e.target)].n_steps * sc.planning.delta
            if nd < best.get(e.target, math.inf):
                best[e.target] = nd
                heapq.heappush(heap, (nd, e.target))
    return best[rm.goal]


def test_horizon_infeasible_is_proven(corridor) -> None:
    sc, world, rm = corridor
    s = sc.with_planning(delta=2.0)
    need = _shortest_steps_time(s, rm, world)
    short = s.with_planning(horizon=need - 1.0)  # half a step of 2 short
    r = exact_plan(short, rm, trace_weight=1.0, world=world)
    assert r.status is Status.UNSOLVABLE
    steps = int(need - 1.0) // 2
    assert r.reason == (f"no roadmap path within the horizon T = {need - 1.0:.4g} ({steps} steps of Delta = 2): "
                        f"the shortest path s -> g takes {need:.4g} time units")
    cont = exact_plan(short, rm, trace_weight=1.0, world=world, timing="continuous")
    assert cont.solved and cont.time <= need - 1.0  # length / dFactor fits: the continuous model relaxes steps


def test_plan_times_are_cumulative_step_durations(corridor) -> None:
    sc, world, rm = corridor
    tables = edge_beliefs(sc, rm, world)
    r = exact_plan(sc, rm, trace_weight=1.0, tables=tables)
    t = 0.0
    for step, (a, b) in zip(r.plan.steps, zip(r.path, r.path[1:])):
        assert step.time == t and step.args == (a, b)
        t += tables[(rm.index[a], rm.index[b])].n_steps * sc.planning.delta
    assert r.time == t <= sc.planning.horizon
    assert r.plan.steps[-1].action == "finish" and r.plan.steps[-1].time == t
    c = exact_plan(sc, rm, trace_weight=1.0, tables=tables, timing="continuous")
    assert c.plan.steps[-2].time == pytest.approx(sum(rm.edge(rm.index[a], rm.index[b]).length
                                                      for a, b in zip(c.path[:-2], c.path[1:-1])))


# --------------------------------------------------------------------------- unified-planning


@pytest.fixture(scope="module")
def compiled(corridor):
    sc, world, rm = corridor
    return compile(sc, roadmap=rm, world=world, options=CompileOptions(flavour="pddl+", trace_weight=1.0, chance=False))


@pytest.fixture(scope="module")
def compiled_numeric(corridor):
    sc, world, rm = corridor
    return compile(sc, roadmap=rm, world=world,
                   options=CompileOptions(belief="trace", flavour="numeric", trace_weight=5.0, chance=False))


@pytest.mark.slow
def test_oneshot_planner_solves_compiled_pddl_plus(compiled) -> None:
    register_engine()
    register_engine()  # idempotent
    with OneshotPlanner(name=ENGINE_NAME) as planner:
        res = planner.solve(compiled.problem)
    assert res.status is PGS.SOLVED_OPTIMALLY
    assert isinstance(res.plan, upp.TimeTriggeredPlan)
    direct = solve_problem(compiled.problem)
    steps = [(float(t), ai.action.name, tuple(str(p) for p in ai.actual_parameters))
             for t, ai, _ in res.plan.timed_actions]
    assert steps == [(s.time, s.action, s.args) for s in direct.plan.steps]
    # the paper's cost with the compiler's trace_weight; trace_weight=0 is the files' metric (distance)
    sc, rm = compiled.scenario, compiled.roadmap
    assert direct.cost == pytest.approx(exact_plan(sc, rm, trace_weight=1.0).cost, rel=1e-12)
    assert direct.cost == pytest.approx(direct.distance + direct.trace)
    dist_only = solve_problem(compiled.problem, trace_weight=0.0)
    assert dist_only.cost == dist_only.distance <= direct.distance
    assert "optimal cost" in res.log_messages[0].message


@pytest.mark.slow
def test_exact_plans_pass_validation(compiled) -> None:
    r = solve_problem(compiled.problem)
    v = validate(compiled, r.plan)
    assert v.pddl_valid, v.reasons
    # everything but the 3-sigma ellipse check (geometry, not the planner's model) must hold
    assert [x for x in v.reasons if "ellipse" not in x] == []
    assert v.numbers["pddl_trace"] == pytest.approx(r.trace, rel=1e-9)
    assert v.numbers["arrival_time"] <= compiled.scenario.planning.horizon


@pytest.mark.slow
def test_oneshot_planner_numeric_gives_sequential_plan(compiled_numeric) -> None:
    register_engine()
    with OneshotPlanner(name=ENGINE_NAME) as planner:
        res = planner.solve(compiled_numeric.problem)
    assert res.status is PGS.SOLVED_OPTIMALLY
    assert isinstance(res.plan, upp.SequentialPlan)
    assert all(a.action.name == "goto_waypoint" for a in res.plan.actions)
    r = solve_problem(compiled_numeric.problem)
    assert not r.plan.timed and r.cost == pytest.approx(r.distance + 5.0 * r.trace)
    v = validate(compiled_numeric, r.plan)
    assert v.pddl_valid, v.reasons


def test_unsolvable_through_the_engine(compiled) -> None:
    info = dict(compiled.tmpgen_info)
    info["scenario"] = compiled.scenario.with_planning(horizon=12.0)
    need = _shortest_steps_time(compiled.scenario, compiled.roadmap, build_world(
        compiled.scenario.map, compiled.scenario.robot.radius))
    register_engine()
    with OneshotPlanner(name=ENGINE_NAME) as planner:
        res = planner.solve(TmpgenProblem("short", info))
    assert res.status is PGS.UNSOLVABLE_PROVEN and res.plan is None
    assert res.log_messages[0].message == (
        f"tmpgen-exact: no roadmap path within the horizon T = 12 (12 steps of Delta = 1): the shortest path s -> g "
        f"takes {need:.4g} time units")


def test_foreign_problems_are_refused() -> None:
    register_engine()
    with OneshotPlanner(name=ENGINE_NAME) as planner:
        with pytest.raises(NotATmpgenProblem, match="only problems built by tmpgen.compile.*'foreign'"):
            planner.solve(Problem("foreign"))


def test_engine_options_are_checked() -> None:
    register_engine()
    with pytest.raises(Exception, match="timing must be one of steps, continuous, got 'fast'"):
        OneshotPlanner(name=ENGINE_NAME, params={"timing": "fast"})


def test_engine_timeout_and_label_limit(compiled) -> None:
    register_engine()
    with OneshotPlanner(name=ENGINE_NAME) as planner:
        res = planner.solve(compiled.problem, timeout=1e-9)
    assert res.status is PGS.TIMEOUT and res.plan is None
    assert "timeout after 0 labels expanded" in res.log_messages[0].message
    with OneshotPlanner(name=ENGINE_NAME, params={"max_labels": 0, "trace_weight": 100.0}) as planner:
        res = planner.solve(compiled.problem)
    assert res.status is PGS.MEMOUT and "more than 0 labels generated" in res.log_messages[0].message


def test_engine_continuous_timing_and_weight_params(compiled) -> None:
    register_engine()
    with OneshotPlanner(name=ENGINE_NAME, params={"timing": "continuous", "trace_weight": 0.0}) as planner:
        res = planner.solve(compiled.problem)
    assert res.status is PGS.SOLVED_OPTIMALLY
    direct = solve_problem(compiled.problem, trace_weight=0.0, timing="continuous")
    assert float(res.metrics["cost"]) == direct.cost == direct.distance
    assert [float(t) for t, _, _ in res.plan.timed_actions] == [s.time for s in direct.plan.steps]


def test_real_edge_maps_are_monotone_in_the_psd_order(corridor) -> None:
    """The dominance rule's premise, Monte Carlo on the real tables: S1 <= S2 => map(S1) <= map(S2)."""
    sc, world, _ = corridor
    rm = _small_roadmap(world)
    tables = edge_beliefs(sc, rm, world, trace_fit="family")
    rng = np.random.default_rng(3)
    checked = 0
    for key in sorted(tables)[::3]:
        eb = tables[key]
        for _ in range(5):
            G = rng.normal(size=(3, 3)) * 0.1
            S1 = G @ G.T + 1e-4 * np.eye(3)
            H = rng.normal(size=(3, 3)) * 0.05
            S2 = S1 + H @ H.T
            d = np.linalg.eigvalsh(eb.apply(S2) - eb.apply(S1))
            assert d[0] >= -1e-10 * max(1.0, abs(d).max()), (key, d)
            checked += 1
    assert checked >= 20


def test_problem_with_only_names_json(compiled, tmp_path) -> None:
    import json

    import yaml

    (tmp_path / "corridor.yaml").write_text(yaml.safe_dump(CORRIDOR), encoding="utf-8")
    names = json.loads(json.dumps(compiled.names))
    names["scenario"]["path"] = str(tmp_path / "corridor.yaml")
    r = solve_problem(TmpgenProblem("from-names", {"names": names}))
    direct = solve_problem(compiled.problem)
    assert r.solved and r.plan == direct.plan and r.cost == pytest.approx(direct.cost, rel=1e-9)
    names["scenario"]["path"] = None
    with pytest.raises(NotATmpgenProblem, match="scenario.path is missing"):
        solve_problem(TmpgenProblem("no-path", {"names": names}))


def test_real_chance_rows_are_honoured_on_the_corridor(corridor) -> None:
    """The collision chance constraint of ``tmpgen.belief.chance`` (the rows the encodings carry): every
    edge of the exact plan meets its rows at its entry covariance, blocked edges are no transitions."""
    from tmpgen.belief.chance import roadmap_chance
    from tmpgen.planners.exact import problem_from_tables

    sc, world, rm = corridor
    tables = edge_beliefs(sc, rm, world, sc.planning.delta_trans)
    ct = roadmap_chance(sc, rm, world, tables)
    p = problem_from_tables(sc, rm, tables, trace_weight=1.0, chance=ct)
    live = {(t.source, t.target) for t in p.transitions}
    gone = set(ct.blocked) | set(ct.dead)  # dead: no reachable belief meets the rows (live_edges)
    assert all(k not in live for k in gone) and len(live) == len(rm.edges) - len(gone)
    r = exact_plan(sc, rm, trace_weight=1.0, tables=tables, chance=ct)
    if r.solved:
        S = sc.belief.Sigma0
        for a, b in zip(r.path, r.path[1:]):
            key = (rm.index[a], rm.index[b])
            assert ct[key].allows(S)
            S = tables[key].apply(S)
    else:
        assert "chance constraint" in r.reason
