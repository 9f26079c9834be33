"""Tours (issue 27): ``visits:`` and ``end:`` read and checked, compiled into the numeric flavour,
solved by the exact tour search (against an explicit enumeration of walks) and by ENHSP, validated
and executed visit by visit.

The scenarios are built here, from one open room without obstacles whose only landmark is out of
sensor range of every visit, so the covariance grows with the distance driven: the order of the
visits decides how certain the robot is at each.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from tmpgen.compiler.compiler import Compiled, compile
from tmpgen.compiler.encoding import CompileOptions
from tmpgen.errors import CompileError, ScenarioError
from tmpgen.plan import GOTO, Plan, PlanStep, visit_action
from tmpgen.planners.exact.tour import TourProblem, compiled_tour, tour_search
from tmpgen.scenario.scenario import Scenario, scenario_from_dict

ROOM = """
name: tour_room
map:
  boundary: [[0, 0], [12, 0], [12, 6], [0, 6]]
  obstacles:
    - {name: crate, polygon: [[5.5, 4.8], [6.5, 4.8], [6.5, 5.6], [5.5, 5.6]]}
robot:
  radius: 0.2
  speed: 0.5
  noise: {trans: 0.002, drift: 0.0001, turn: 0.001}
sensor: {range: 2.0, fov_deg: 270, range_std: 0.05, bearing_std_deg: 1.5}
landmarks:
  - {name: lm1, x: 11.5, y: 5.5}
belief:
  mu0: [6.0, 3.0, 0.0]
  sigma0: [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]
goal: [6.0, 1.0, 0.0]
visits:
  - {name: west, x: 3.0, y: 3.0}
  - {name: east, x: 10.0, y: 3.0}
end: anywhere
planning:
  poses: 12
  delta: 1.0
  dfactor: 1
  horizon: 40
  seed: 0
  sampler: {clearance: 0.3, connect_radius: 5.0}
"""

#: Relative tolerance of cost comparisons: both sides are sums of the same compiled numbers.
REL = 1e-9
NUMERIC = CompileOptions(flavour="numeric")


def room(**changes: Any) -> dict[str, Any]:
    d = yaml.safe_load(ROOM)
    d.update(copy.deepcopy(changes))
    return d


def scenario(d: dict[str, Any] | None = None) -> Scenario:
    return scenario_from_dict(room() if d is None else d, source="room.yaml")


def compiled(d: dict[str, Any] | None = None) -> Compiled:
    return compile(scenario(d), options=NUMERIC)


# ------------------------------------------------------------------------------ the schema


def _with_visit(i: int, **fields: Any) -> dict[str, Any]:
    d = room()
    d["visits"][i] = {**d["visits"][i], **fields}
    return d


@pytest.mark.parametrize("data, match", [
    (room(visits=[]), r"room\.yaml: visits: must be a non-empty list"),
    (room(visits={"name": "west"}), r"visits: must be a non-empty list"),
    (room(visits=[{"name": f"v{i}", "x": 1.0 + 0.5 * i, "y": 1.0} for i in range(13)]), r"visits: at most 12 visits"),
    (room(visits=[{"name": "west", "x": 3, "y": 3}, {"name": "WEST", "x": 4, "y": 3}]),
     r"visits\[1\]\.name: duplicate visit name 'WEST' \(visits\[0\] has it"),
    (_with_visit(0, name="wp3"), r"visits\[0\]\.name: 'wp3' is reserved"),
    (_with_visit(0, name="anywhere"), r"visits\[0\]\.name: 'anywhere' is reserved"),
    (_with_visit(1, name="lm1"), r"visits\[1\]\.name: 'lm1' is already a landmark's name"),
    (_with_visit(0, name="two words"), r"visits\[0\]\.name"),
    (_with_visit(0, colour="red"), r"visits\[0\].*colour"),
    (room(visits=[{"name": "west", "y": 3}]), r"visits\[0\]"),
    (_with_visit(0, eta=0), r"visits\[0\]\.eta"),
    (_with_visit(0, eta=-1.0), r"visits\[0\]\.eta"),
    (_with_visit(0, x="three"), r"visits\[0\]\.x"),
    (_with_visit(0, x=6.0, y=5.2), r"visits\[0\]: visit west at \(6, 5\.2\) is not collision-free"),
    (_with_visit(0, x=30.0), r"visits\[0\]: visit west at \(30, 3\) is not collision-free"),
    (_with_visit(0, x=6.0, y=3.0), r"visits\[0\]: visit west at \(6, 3\) is the start pose"),
    (_with_visit(1, x=6.0, y=1.0), r"visits\[1\]: visit east at \(6, 1\) is the goal pose"),
    (_with_visit(1, x=3.0, y=3.0), r"visits\[1\]: visit east at \(3, 3\) is visit west's pose"),
    (room(end="eats"), r"room\.yaml: end: must be one of goal, start, anywhere, west, east, got 'eats' "
                       r"\(did you mean 'east'\?\)"),
    (room(end=3), r"end: must be one of"),
])
def test_schema_errors_name_file_field_and_value(data: dict[str, Any], match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        scenario(data)


def test_end_without_visits_is_refused() -> None:
    d = room(end="start")
    del d["visits"]
    with pytest.raises(ScenarioError, match=r"room\.yaml: end: needs visits:"):
        scenario(d)


def test_defaults_and_the_single_goal_unchanged() -> None:
    d = room()
    del d["end"]
    sc = scenario(d)
    assert sc.is_tour and sc.end == "goal"
    assert [v.name for v in sc.visits] == ["west", "east"]
    assert sc.visit_eta(sc.visits[0]) is None  # planning.eta is None here
    eta = scenario(room(planning={**room()["planning"], "eta": 2.0}))
    assert eta.visit_eta(eta.visits[0]) == 2.0
    single = room()
    del single["visits"], single["end"]
    plain = scenario(single)
    assert not plain.is_tour and plain.visits == () and plain.end == "goal"
    assert not compile(plain, options=NUMERIC).model.is_tour


def test_schema_lists_visits_and_end() -> None:
    from tmpgen.scenario.schema import json_schema

    props = json_schema()["properties"]
    assert props["visits"]["maxItems"] == 12 and props["visits"]["items"]["required"] == ["name", "x", "y"]
    assert "anywhere" in props["end"]["description"]


# ------------------------------------------------------------------------------ the encoding


def test_visits_are_roadmap_nodes_named_by_the_visit() -> None:
    c = compiled()
    names = [str(n.name) for n in c.roadmap.nodes]
    assert names[:4] == ["s", "g", "west", "east"]
    for v in c.scenario.visits:
        node = c.roadmap.nodes[names.index(v.name)]
        assert (node.x, node.y) == pytest.approx((v.x, v.y), abs=1e-12)
    assert c.names["waypoints"]["west"]["role"] == "visit"


def test_files_carry_the_visit_actions_and_the_goal() -> None:
    c = compiled(_with_visit(1, eta=0.4))
    dom, prob = c.domain_text, c.problem_text
    assert "(visited ?w - waypoint)" in dom
    assert "(:action visit_east" in dom and "(:action visit_west" in dom
    east = dom[dom.index("(:action visit_east"):]
    east = east[:east.index("(:action", 5) if "(:action" in east[5:] else len(east)]
    assert "(robot_at east)" in east and "0.4)" in east and "(visited east)" in east
    west = dom[dom.index("(:action visit_west"):dom.index("(:action visit_east")]
    assert "(robot_at west)" in west and "<" not in west  # no eta at west
    goal = prob[prob.index("(:goal"):]
    assert "(visited west)" in goal and "(visited east)" in goal
    assert "robot_at" not in goal  # end: anywhere
    at_goal = compiled(room(end="goal")).problem_text
    assert "(robot_at g)" in at_goal[at_goal.index("(:goal"):]
    at_start = compiled(room(end="start")).problem_text
    assert "(robot_at s)" in at_start[at_start.index("(:goal"):]


def test_the_ground_enhsp_form_carries_the_visit_actions() -> None:
    from tmpgen.compiler.grounding import ground_schemas

    c = compiled(_with_visit(1, eta=0.4))
    ds, ps, back = ground_schemas(c.model)
    names = {t.name for t in ds.transitions}
    assert {"visit_west", "visit_east"} <= names
    assert back["visit_east"] == ("visit_east", ())
    assert any("visited" in str(g) for g in ps.goal)


def test_pddl_plus_tours_are_refused_in_one_line() -> None:
    with pytest.raises(CompileError, match=r"visits: a tour is compiled in the numeric flavour only") as err:
        compile(scenario(), options=CompileOptions(flavour="pddl+"))
    assert "\n" not in str(err.value)


# ------------------------------------------------------------------------------ the oracle


def enumerate_tours(tp: TourProblem, bound: float) -> dict[tuple[str, ...], float]:
    """The least cost of a plan per visit order, over *every* walk from the start whose distance
    stays below ``bound`` (no dominance, no estimate): depth-first over the compiled edges, with
    the horizon, the battery and the chance rows as the search has them, a visit marked on the
    first arrival that meets its eta (marking never hurts: the marked label has every option of
    the unmarked one).  Orders whose best plan costs ``bound`` or more are absent.  A walk is cut
    only where it cannot stay below ``bound``: its distance plus, for the farthest unvisited visit
    ``v``, the shortest way to ``v`` and from ``v`` to the end (plain Dijkstra here)."""
    p = tp.base
    out: dict[tuple[str, ...], float] = {}
    adj: dict[int, list[Any]] = {}
    for t in p.transitions:
        adj.setdefault(t.source, []).append(t)
    full = (1 << len(tp.visits)) - 1
    n = len(p.node_names)
    to = {v: _dijkstra_to(p, v) for v, _ in tp.visits}
    to_end = _dijkstra_to(p, tp.end) if tp.end is not None else [0.0] * n

    def rest(node: int, mask: int) -> float:
        return max([to[v][node] + to_end[v] for i, (v, _) in enumerate(tp.visits) if not mask >> i & 1]
                   + [to_end[node]])

    def mark(node: int, mask: int, order: tuple[str, ...], sigma: np.ndarray) -> tuple[int, tuple[str, ...]]:
        for i, (v, eta) in enumerate(tp.visits):
            if v == node and not mask >> i & 1 and (eta is None or p.trace(sigma) < eta):
                mask, order = mask | 1 << i, (*order, tp.name(i))
        return mask, order

    def walk(node: int, dist: float, time: float, charge: float, sigma: np.ndarray, mask: int,
             order: tuple[str, ...]) -> None:
        if mask == full and (tp.end is None or node == tp.end) and (
                tp.end_eta is None or p.trace(sigma) < tp.end_eta):
            j = dist + p.trace_weight * p.trace(sigma)
            if j < out.get(order, math.inf):
                out[order] = j
        for t in adj.get(node, ()):
            d2, t2 = dist + t.length, time + t.duration
            if d2 >= bound or t2 > p.horizon * (1 + 1e-9) or not t.allows(sigma):
                continue
            if d2 + rest(t.target, mask) >= bound:
                continue
            c2 = charge
            if p.battery is not None:
                c2 = p.battery.charge_after(charge, t.duration)
                if c2 < p.battery.threshold:
                    continue
            s2 = t.apply(sigma)
            m2, o2 = mark(t.target, mask, order, s2)
            walk(t.target, d2, t2, c2, s2, m2, o2)

    m0, o0 = mark(p.start, 0, (), p.sigma0)
    walk(p.start, 0.0, 0.0, p.battery.charge if p.battery is not None else math.inf, p.sigma0, m0, o0)
    return out


def _dijkstra_to(p: Any, goal: int) -> list[float]:
    """Shortest distance from every node to ``goal`` over the compiled edges."""
    import heapq

    back: dict[int, list[tuple[int, float]]] = {}
    for t in p.transitions:
        back.setdefault(t.target, []).append((t.source, t.length))
    dist = [math.inf] * len(p.node_names)
    dist[goal] = 0.0
    heap = [(0.0, goal)]
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        for u, w in back.get(v, ()):
            if d + w < dist[u]:
                dist[u] = d + w
                heapq.heappush(heap, (d + w, u))
    return dist


def small_room(**changes: Any) -> dict[str, Any]:
    """The room with few poses (the enumeration stays in the thousands of walks)."""
    d = room(**changes)
    d["planning"] = {**d["planning"], "poses": 4}
    return d


def test_exact_tour_equals_the_best_order_of_an_explicit_enumeration() -> None:
    c = compiled(small_room(visits=[{"name": "west", "x": 3.0, "y": 3.0}, {"name": "east", "x": 10.0, "y": 3.0},
                                    {"name": "south", "x": 8.0, "y": 1.0}]))
    tp = compiled_tour(c)
    r = tour_search(tp)
    assert r.solved and r.cost is not None
    best = enumerate_tours(tp, r.cost * 1.15)
    assert len(best) >= 2  # several orders compete
    order, j = min(best.items(), key=lambda kv: kv[1])
    assert r.cost == pytest.approx(j, rel=REL)
    assert best[r.order] == pytest.approx(r.cost, rel=REL)
    assert set(r.order) == {"west", "east", "south"}


@pytest.mark.slow
@settings(max_examples=6, deadline=None, derandomize=True)
@given(eta_east=st.sampled_from([None, 0.05, 0.1, 0.2, 0.4, 1.0]), end=st.sampled_from(["anywhere", "goal", "start"]))
def test_exact_tour_is_optimal_against_the_enumeration(eta_east: float | None, end: str) -> None:
    d = small_room(end=end)
    if eta_east is not None:
        d["visits"][1]["eta"] = eta_east
    tp = compiled_tour(compiled(d))
    r = tour_search(tp)
    if not r.solved:  # then no walk at all (within a generous length) makes the tour
        assert enumerate_tours(tp, 30.0) == {}
        return
    assert r.cost is not None
    best = enumerate_tours(tp, r.cost * (1 + 1e-6))
    assert min(best.values()) == pytest.approx(r.cost, rel=REL)


def _replay_tour(tp: TourProblem, plan: Plan) -> tuple[float, float, tuple[str, ...]]:
    """(distance, final trace, visits in plan order) of a sequential tour plan on the compiled
    numbers, each visit step checked at its node below its eta."""
    p = tp.base
    idx = {n.lower(): i for i, n in enumerate(p.node_names)}
    by = {(t.source, t.target): t for t in p.transitions}
    node, sigma, dist, made = p.start, p.sigma0, 0.0, []
    eta = {tp.name(i).lower(): (v, e) for i, (v, e) in enumerate(tp.visits)}
    for s in plan.steps:
        if s.action == GOTO:
            t = by[(idx[s.args[0].lower()], idx[s.args[1].lower()])]
            assert t.source == node and t.allows(sigma)
            sigma, dist, node = t.apply(sigma), dist + t.length, t.target
        else:
            name = s.action[len("visit_"):].lower()
            v, e = eta[name]
            assert node == v and (e is None or p.trace(sigma) < e), s
            made.append(name)
    return dist, p.trace(sigma), tuple(made)


# ------------------------------------------------------------------------------ the belief decides the order


@pytest.mark.slow
def test_the_short_order_arrives_too_uncertain_so_the_tour_turns_round() -> None:
    """West first is 1 m shorter (3 + 7 against 4 + 7), but east is then reached after 10 m of
    dead reckoning: with east's eta 0.4 the tour must go east first.  Without that eta the short
    order wins.  Both answers agree with the enumeration."""
    free = compiled_tour(compiled())
    r_free = tour_search(free)
    assert r_free.order == ("west", "east")
    dist, tr_end, made = _replay_tour(free, r_free.plan)
    assert made == ("west", "east")
    # in the short order the trace at east is far above 0.4
    at_east = _trace_at(free, r_free.plan, "east")
    assert at_east > 0.4

    strict = compiled_tour(compiled(_with_visit(1, eta=0.4)))
    r = tour_search(strict)
    assert r.solved and r.order == ("east", "west")
    assert r.cost is not None and r_free.cost is not None and r.cost > r_free.cost
    assert _trace_at(strict, r.plan, "east") < 0.4
    best = enumerate_tours(strict, r.cost * 1.3)
    assert ("west", "east") not in best  # no walk in the short order meets east's eta
    assert min(best.values()) == pytest.approx(r.cost, rel=REL)


def _trace_at(tp: TourProblem, plan: Plan | None, visit: str) -> float:
    assert plan is not None
    p = tp.base
    idx = {n.lower(): i for i, n in enumerate(p.node_names)}
    by = {(t.source, t.target): t for t in p.transitions}
    sigma = p.sigma0
    for s in plan.steps:
        if s.action == GOTO:
            sigma = by[(idx[s.args[0].lower()], idx[s.args[1].lower()])].apply(sigma)
        elif s.action == visit_action(visit):
            return float(p.trace(sigma))
    raise AssertionError(f"the plan never makes visit {visit}")


def test_infeasible_visit_is_proved_and_named() -> None:
    from tmpgen.solve import solve

    c = compiled(_with_visit(1, eta=0.01))  # east is 4 m from the start, sigma0's trace is 0.0053
    tp = compiled_tour(c)
    assert not tour_search(tp).solved
    res = solve(c, planner="exact")
    assert res.status.value == "unsolvable"
    assert "visit east" in res.message and "tour pre-check" in res.message
    # two visits each reachable alone but not together: the tour search says so
    both = compiled(room(visits=[{"name": "west", "x": 1.0, "y": 3.0, "eta": 0.3},
                                 {"name": "east", "x": 11.0, "y": 3.0, "eta": 0.3}]))
    r = tour_search(compiled_tour(both))
    assert not r.solved and r.reason is not None and "each visit alone is reachable" in r.reason


# ------------------------------------------------------------------------------ validation


def _verdict(c: Compiled, plan: Plan) -> Any:
    from tmpgen.check.validate import validate

    return validate(c, plan, execute=False)


def test_exact_tour_plan_is_valid_and_a_broken_one_names_the_visit() -> None:
    c = compiled(_with_visit(1, eta=0.4))
    r = tour_search(compiled_tour(c))
    assert r.plan is not None
    ok = _verdict(c, r.plan)
    assert ok.ok, ok.reasons
    assert ok.numbers["visit_trace_east"] < 0.4
    # skip the visit of east: the PDDL goal and the continuous check both name it
    skipped = Plan(tuple(s for s in r.plan.steps if s.action != visit_action("east")), timed=False)
    v = _verdict(c, skipped)
    assert not v.ok
    assert any("visited east" in x for x in v.reasons)
    assert any("visit east is never made" in x for x in v.reasons)
    # the short order, with the visit step forced: too uncertain at east
    free = tour_search(compiled_tour(compiled()))
    assert free.plan is not None
    v = _verdict(c, free.plan)
    assert not v.ok
    assert any(x.startswith("visit east: trace") and ">= its eta 0.4" in x for x in v.reasons), v.reasons


def test_a_visit_made_elsewhere_is_invalid() -> None:
    c = compiled()
    r = tour_search(compiled_tour(c))
    assert r.plan is not None
    steps = list(r.plan.steps)
    k = next(i for i, s in enumerate(steps) if s.action == visit_action("west"))
    moved = steps[:k] + steps[k + 1:] + [PlanStep(float(len(steps)), visit_action("west"), ())]
    v = _verdict(c, Plan(tuple(replace(s, time=float(i)) for i, s in enumerate(moved)), timed=False))
    assert not v.ok
    assert any("visit west is made at" in x for x in v.reasons), v.reasons


def test_end_is_checked() -> None:
    c = compiled(room(end="west"))  # end at a visit: east first, then west, and stop there
    r = tour_search(compiled_tour(c))
    assert r.plan is not None and r.path[-1] == "west"
    assert _verdict(c, r.plan).ok
    # stop at east: the path ends at the other visit (and west is never made)
    steps = list(r.plan.steps)
    k = next(i for i, s in enumerate(steps) if s.action == visit_action("east"))
    v = _verdict(c, Plan(tuple(steps[:k + 1]), timed=False))
    assert not v.ok and any("not at the end (west) 'west'" in x for x in v.reasons), v.reasons


def test_execution_counts_each_visit() -> None:
    from tmpgen.check.execution import check_execution, execution_from_report
    from tmpgen.check.planned import compiled_report

    c = compiled(_with_visit(1, eta=0.4))
    r = tour_search(compiled_tour(c))
    assert r.plan is not None
    ex = execution_from_report(compiled_report(c, r.plan))
    assert [name for name, _, _ in ex.visits] == ["east"]  # west has no eta
    check = check_execution(ex, runs=100, seed=0)
    assert [name for name, _, _ in check.visit_rates] == ["east"]
    assert check.to_json()["visit_rates"][0]["visit"] == "east"
    # the short order's plan executed: the robot is at east too uncertain in (almost) every run
    free = tour_search(compiled_tour(compiled()))
    assert free.plan is not None
    bad = check_execution(execution_from_report(compiled_report(c, free.plan)), runs=100, seed=0)
    assert bad.fragile and any(x.startswith("visit east:") for x in bad.reasons)


# ------------------------------------------------------------------------------ ENHSP


@pytest.mark.java
@pytest.mark.slow
def test_enhsp_and_exact_both_make_the_tour() -> None:
    from tmpgen.pipeline import run

    sc = scenario(_with_visit(1, eta=0.4))
    exact = run(sc, planner="exact", flavour="numeric", runs=100)
    enhsp = run(sc, planner="enhsp", flavour="numeric", runs=100, timeout=60)
    for done in (exact, enhsp):
        assert done.result.status.value == "solved", done.result.message
        plan = done.result.plan
        assert plan is not None
        assert done.compiled is not None
        tp = compiled_tour(done.compiled)
        dist, tr, made = _replay_tour(tp, plan)
        assert sorted(made) == ["east", "west"]
        assert made[0] == "east"  # the belief's order (east's eta)
    tp = compiled_tour(exact.compiled)  # type: ignore[arg-type]
    j_exact = _replay_cost(tp, exact.result.plan)
    j_enhsp = _replay_cost(tp, enhsp.result.plan)
    assert j_exact <= j_enhsp * (1 + 1e-9) + 1e-9


def _replay_cost(tp: TourProblem, plan: Plan | None) -> float:
    assert plan is not None
    dist, tr, _ = _replay_tour(tp, plan)
    return dist + tp.base.trace_weight * tr


def test_orders_are_permutations() -> None:  # the enumeration's bookkeeping on a three-visit tour
    d = small_room(visits=[{"name": "west", "x": 3.0, "y": 3.0}, {"name": "east", "x": 10.0, "y": 3.0},
                           {"name": "south", "x": 8.0, "y": 1.0}])
    tp = compiled_tour(compiled(d))
    r = tour_search(tp)
    assert r.cost is not None
    for order in enumerate_tours(tp, r.cost * 1.15):
        assert order in set(itertools.permutations(("west", "east", "south")))


# ------------------------------------------------------------------------------ ENHSP's guide on tours


def _product_walk(p: Any, visits: Sequence[int], end: int, v: int, owed: int) -> float:
    """Brute force: the least distance of a walk from node ``v`` that makes every visit in ``owed``
    (a bit mask; arriving at a visit's node makes it) and ends at ``end``: Dijkstra on the product
    of the roadmap and the visit sets.  Every real tour from there is such a walk."""
    import heapq

    out: dict[int, list[tuple[int, float]]] = {}
    for t in p.transitions:
        out.setdefault(t.source, []).append((t.target, t.length))

    def made(u: int, s: int) -> int:
        return s & ~sum(1 << i for i, w in enumerate(visits) if w == u)

    start = (v, made(v, owed))
    dist = {start: 0.0}
    heap = [(0.0, *start)]
    while heap:
        d, u, s = heapq.heappop(heap)
        if d > dist.get((u, s), math.inf):
            continue
        if u == end and s == 0:
            return d
        for x, w in out.get(u, ()):
            key = (x, made(x, s))
            if d + w < dist.get(key, math.inf):
                dist[key] = d + w
                heapq.heappush(heap, (d + w, *key))
    return math.inf


@settings(max_examples=8, deadline=None, derandomize=True)
@given(xs=st.lists(st.sampled_from([2.0, 3.0, 5.0, 8.0, 10.0]), min_size=2, max_size=3, unique=True))
def test_guide_tour_bounds_are_the_least_walk_through_the_visits(xs: list[float]) -> None:
    """The guide's per-visited-set distances (TourRest) never exceed, and here equal, the least walk
    of the brute-force product search: no tour is cut by the tour caps."""
    from tmpgen.planners.guide import compute_guide

    d = small_room(visits=[{"name": f"v{i}", "x": x, "y": 4.0} for i, x in enumerate(xs)], end="goal")
    c = compiled(d)
    g = compute_guide(c)
    p = g.problem
    idx = {n: i for i, n in enumerate(p.node_names)}
    visits = [idx[w] for w in g.visits]
    full = (1 << len(visits)) - 1
    for name, row in g.tour.items():
        v = idx[name]
        for s in range(full + 1):
            brute = _product_walk(p, visits, p.goal, v, s)
            assert row[s] <= brute * (1 + REL) + REL
            assert row[s] == pytest.approx(brute, rel=1e-9, abs=1e-9)


def _random_hall_tour() -> Scenario:
    """A fresh random hall (benchmarks/random_maps.py, seed 2, m = 30) with two visits, ending at g."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from random_maps import random_scenario

    d = random_scenario(2, poses=30)
    d["visits"] = [{"name": "v0", "x": 8.0, "y": 2.0}, {"name": "v1", "x": 11.0, "y": 5.0}]
    d["end"] = "goal"
    return scenario_from_dict(d, source="random_2.yaml")


def test_the_exact_optimum_passes_every_tour_check_of_the_guided_task() -> None:
    """Soundness of the tour caps as ENHSP reads them: the exact optimal tour, replayed through the
    guided ground task's own effects (total-dist, the visit flags, the staged numbers) under the
    cost bound ``J* (1 + 1e-9)``, passes ``check_tour``'s every condition after every goto."""
    from tmpgen.compiler.encoding import Assign, Cmp, evaluate
    from tmpgen.planners.guide import TOUR_CHECK, compute_guide, guided_schemas

    c = compile(_random_hall_tour(), options=NUMERIC)
    r = tour_search(compiled_tour(c))
    assert r.solved and r.cost is not None and r.plan is not None
    g = compute_guide(c)
    gds, gps, back, _ = guided_schemas(c.model, g, j_bound=r.cost * (1 + 1e-9))
    by_step: dict[Any, Any] = {}
    for t in gds.transitions:
        step = back.get(t.name.lower())
        if step is not None:
            by_step.setdefault((step[0], tuple(step[1])), t)  # the copies share the effects read here
    (check,) = [t for t in gds.transitions if t.name == TOUR_CHECK]
    values: dict[str, float] = {ref.name: float(v) for ref, v in gps.init_values if not ref.args}
    checked = 0
    for st_ in r.plan.steps:
        t = by_step[(st_.action, tuple(st_.args))]
        new = dict(values)
        for e in t.effects:
            if isinstance(e, Assign) and e.target.name in values:
                v = evaluate(e.value, lambda ref: values[ref.name])
                new[e.target.name] = v if e.kind == "assign" else values[e.target.name] + v
        values = new
        if st_.action == GOTO:
            for cond in check.conds:
                assert isinstance(cond, Cmp) and cond.op == "<="
                env = lambda ref: values[ref.name]  # noqa: E731
                assert evaluate(cond.a, env) <= evaluate(cond.b, env) + 1e-9
            checked += 1
    assert checked == sum(1 for s in r.plan.steps if s.action == GOTO) > 0
    assert all(v == 1.0 for k, v in values.items() if k.startswith("xvis"))
    # the caps do cut: the walk through the visits alone costs more than 0.9 J*
    assert g.tour_distance > 0.9 * r.cost


@pytest.mark.java
@pytest.mark.slow
def test_enhsp_tour_ending_at_the_goal_is_valid_and_near_the_exact_optimum() -> None:
    """The guided task (tour caps under the exact pre-check's cost bound): ENHSP's own tour on a
    fresh random hall (benchmarks/random_maps.py, seed 2, m = 30, two visits, ending at g) is VALID
    and within the anytime gap (1 %) of the exact optimum."""
    from tmpgen.compiler.params import ANYTIME
    from tmpgen.pipeline import run

    sc = _random_hall_tour()
    exact = run(sc, planner="exact", flavour="numeric", runs=50)
    enhsp = run(sc, planner="enhsp", flavour="numeric", runs=50, timeout=60, precheck=False)
    assert exact.result.status.value == "solved", exact.result.message
    assert enhsp.result.status.value == "solved", enhsp.result.message
    assert enhsp.result.plan_source in (None, "enhsp")  # ENHSP's own plan, not the pre-check's
    assert (enhsp.result.validation or {}).get("verdict") == "VALID"
    assert enhsp.compiled is not None
    tp = compiled_tour(enhsp.compiled)
    j_exact = _replay_cost(tp, exact.result.plan)
    j_enhsp = _replay_cost(tp, enhsp.result.plan)
    assert j_exact <= j_enhsp * (1 + REL) + REL
    assert j_enhsp <= j_exact * (1 + float(ANYTIME["gap"])) * (1 + 1e-6)
    _, _, made = _replay_tour(tp, enhsp.result.plan)
    assert sorted(made) == ["v0", "v1"]
