"""Sound pre-checks that prove a task infeasible before any planner runs.

:func:`eta_precheck`: the goal-trace bounds of :mod:`tmpgen.planners.exact.bounds` from the
start.  Every edge map is monotone in the entry covariance, so lower bounds propagate: the
smallest goal trace any route (any walk, cycles included, ignoring horizon and battery) can reach
is at least ``min_trace``, and every route whose goal trace can still be below eta takes at least
``need_time`` time units (``n * Delta`` per edge, the compiled model).  ``min_trace >= eta``, or
``need_time`` beyond the horizon or the battery's time to its threshold, proves that no plan
exists.  ``feasible`` True proves nothing.

:func:`battery_precheck`: the fastest roadmap path against the battery.  An edge takes
``length / dFactor`` time units of driving (the robot covers dFactor metres per time unit);
Dijkstra from the start gives the fastest arrival ``t_g`` at the goal.  The battery falls below
its threshold after ``t_b = Battery.time_to_threshold()`` of driving, and the charge at the goal
of any path is ``charge_after(charge, its driving time) <= charge_after(charge, t_g)`` (the law
only discharges), so ``t_g > t_b`` proves that every path arrives with the battery down: no plan
exists, whatever the planner.  ``feasible`` True proves nothing (a path may exist).

:func:`reach_precheck`: the goal against the compiled edges (after the chance constraint's
drops) and the step bound.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..roadmap.roadmap import Roadmap, shortest_from_start
from ..scenario.scenario import Scenario

if TYPE_CHECKING:
    from ..compiler.encoding import Model


@dataclass(frozen=True)
class Precheck:
    """The battery pre-check: is there a roadmap path driven before the battery is down?"""

    feasible: bool
    fastest_time: float
    battery_time: float
    seconds: float
    reason: str


def fastest_arrival(roadmap: Roadmap, speed: float) -> float:
    """Least driving time from start to goal over the roadmap (``inf`` when unreachable)."""
    dist, _ = shortest_from_start(roadmap, lambda e: float(e.length) / speed)
    return dist.get(roadmap.goal, math.inf)


def battery_precheck(scenario: Scenario, roadmap: Roadmap) -> Precheck | None:
    """The pre-check of the module docstring (``None`` when the scenario has no battery)."""
    if scenario.battery is None:
        return None
    t0 = time.perf_counter()
    speed = float(scenario.planning.dfactor)
    t_g = fastest_arrival(roadmap, speed)
    bat = scenario.battery
    t_b = bat.time_to_threshold()
    feasible = t_g <= t_b
    left = bat.charge_after(bat.charge, t_g) if math.isfinite(t_g) else -math.inf
    reason = (f"fastest roadmap path takes {t_g:.3f} time units (length / dFactor {speed:g}); the battery "
              f"({bat.charge:g} %) falls below {bat.threshold:g} % after {t_b:.3f}: "
              + ("a path may exist" if feasible else f"every path arrives with the battery down (at most {left:.2f} %)"))
    return Precheck(feasible, t_g, t_b, time.perf_counter() - t0, reason)


@dataclass(frozen=True)
class EtaPrecheck:
    """The eta pre-check: can any route end with a goal trace below eta in time?

    ``min_trace``: the smallest goal trace any route reaches is at least this; ``need_time``: a
    route that can end below eta takes at least this long (``inf``: none can); ``time_budget``:
    the horizon (whole steps) or, with a battery, the time to its threshold if shorter."""

    feasible: bool
    eta: float
    min_trace: float
    need_time: float
    need_length: float
    time_budget: float
    seconds: float
    reason: str


@dataclass(frozen=True)
class Bottleneck:
    """A roadmap edge the chance constraint left out that leaves the part of the roadmap the start
    reaches: where the safe search stops.  ``clearance``: the segment's distance to the walls
    minus the robot radius [m] (a k-sigma ellipse fits along it only while k sigma stays below
    it); ``sigma``: sqrt of the largest eigenvalue of the position block of the smallest-trace
    belief the safe routes found bring to ``source`` (:func:`safe_beliefs`; None: none found).

    ``leaves_at``: the validator's check of the edge driven from that belief (k-sigma ellipses,
    32-gons, at the validator's 5 cm checkpoints, :func:`exact_leaves`): the first checkpoint
    whose ellipse leaves the safe space, or None when every ellipse fits -- then the edge was
    dropped by the linear rows' conservatism, not by the geometry (not computed: ``checked``
    False)."""

    source: str
    target: str
    clearance: float
    sigma: float | None
    checked: bool = False
    leaves_at: tuple[float, float] | None = None


@dataclass(frozen=True)
class ReachCheck:
    """Can the goal be reached at all over the compiled edges (within the step bound)?

    ``reached``: poses reachable from the start over the compiled edges (an outer bound on the
    poses a safe plan can visit); ``safe``: poses a concrete belief reaches over edges whose chance
    rows it meets (:func:`safe_beliefs`, an inner bound; equal to ``reached`` without the chance
    constraint); ``nearest``: the reached pose nearest to the goal; ``bottlenecks``: dropped edges
    out of the reached part, nearest to the goal first."""

    feasible: bool
    steps_needed: int | None  # fewest belief steps start -> goal over the compiled edges (None: unreachable)
    step_bound: int
    dropped: int  # edges the chance constraint left out
    reached: int  # poses reachable from the start over the compiled edges
    seconds: float
    reason: str
    safe: int = 0
    nearest: str | None = None
    bottlenecks: tuple[Bottleneck, ...] = ()


def eta_precheck(scenario: Scenario, roadmap: Roadmap, tables: dict | None = None, *,
                 world: Any = None, chance: Any = None, compiled: bool = False,
                 problem: Any = None, eta: Any = ...) -> EtaPrecheck | None:
    """The pre-check of the module docstring (``None`` when there is no eta).

    ``eta``: the goal bound (default: the scenario's ``planning.eta``; a compiled task passes the
    one it was planned at, ``Compiled.planned_at.eta``).

    ``tables``: the per-edge belief tables (``tmpgen.belief.belief.edge_beliefs``, or a compiled task's
    numbers through ``tmpgen.planners.exact.tables_from_model`` with ``compiled=True``);
    computed when not given.  ``chance``: see ``problem_from_tables`` (edges the collision chance
    constraint blocks are no routes).  ``problem``: the ``ExactProblem`` of those tables, when the
    caller has it (``tmpgen.planners.exact.compiled_problem``; its cost weight plays no part here)."""
    if eta is ...:
        eta = scenario.planning.eta
    if eta is None:
        return None
    from ..planners.exact.bounds import FinishBounds
    from ..planners.exact import problem_from_tables

    t0 = time.perf_counter()
    if problem is None:
        if tables is None:
            from ..belief.belief import edge_beliefs
            from ..scenario.geometry import build_world

            world = world if world is not None else build_world(scenario.map, scenario.robot.radius)
            tables = edge_beliefs(scenario, roadmap, world, scenario.planning.delta_trans)
        problem = problem_from_tables(scenario, roadmap, tables, trace_weight=0.0, chance=chance, compiled=compiled)
    p = problem
    fb = FinishBounds(len(p.node_names), p.start, p.goal, p.sigma0, p.transitions, p.trace, eta)
    lb = fb.start_bound(p.start, p.sigma0)
    need_t = fb.need(p.start, p.sigma0, "duration")
    need_l = fb.need(p.start, p.sigma0, "length")
    bat = scenario.battery
    t_b = bat.time_to_threshold() if bat is not None else math.inf
    budget = min(p.horizon, t_b)
    what = "the battery's" if t_b < p.horizon else "the horizon's"
    if math.isinf(lb):  # no walk reaches the goal over the transitions at all
        feasible = False
        why = (f" over the edges the collision chance constraint leaves ({p.dropped_edges} left out)"
               if p.dropped_edges else " on the roadmap")
        reason = f"no route reaches trace < eta {eta:g}: no route reaches the goal{why}"
    elif lb >= eta:
        feasible = False
        reason = f"no route reaches trace < eta {eta:g}: the smallest reachable goal trace is at least {lb:.4g}"
    elif need_t > budget:
        feasible = False
        reason = (f"no route within {what} {budget:.4g} time units reaches trace < eta {eta:g}: "
                  + (f"every route that can takes at least {need_t:.4g}" if math.isfinite(need_t)
                     else "no route can")
                  + f" (the smallest reachable goal trace is at least {lb:.4g})")
    else:
        feasible = True
        reason = (f"the smallest reachable goal trace is at least {lb:.4g} (eta {eta:g}); a route below eta takes "
                  f"at least {need_t:.4g} of {budget:.4g} time units: a plan may exist")
    return EtaPrecheck(feasible, float(eta), lb, need_t, need_l, budget, time.perf_counter() - t0, reason)


#: Bottleneck edges a reach pre-check's reason names (nearest to the goal first).
NAMED_BOTTLENECKS = 3


def reach_precheck(model: "Model", roadmap: Roadmap, *, world: Any = None, scenario: Scenario | None = None,
                   safe: dict[str, Any] | None = None) -> ReachCheck:
    """The goal against the compiled edges: a plan is a path over them (the chance constraint's
    blocked and dead edges are not in the model, ``tmpgen.attachments.chance.live_edges``) of at
    most ``model.step_bound`` belief steps (horizon and battery: the ``need`` precondition), so
    ``model.to_goal[start] > step_bound`` proves that no plan exists, whatever the planner.

    The reason (one line) says where the safe part of the roadmap ends: how many poses the start
    reaches, their extent, the one nearest to the goal, and the dropped edges out of that part
    (:class:`Bottleneck`, nearest to the goal first: how close they pass to a wall -- ``world``,
    the :class:`~tmpgen.scenario.geometry.WorldMap`, gives the clearance; without it the edge is named
    only -- and the position sigma the safe routes bring to their source; with ``scenario`` too,
    whether the validator's ellipses fit along the first :data:`NAMED_BOTTLENECKS` of them from
    that belief), so that a user (or ``tmpgen.densify``) knows where poses are missing.
    ``safe``: :func:`safe_beliefs` of ``model`` when the caller has it (computed otherwise)."""
    t0 = time.perf_counter()
    need = int(model.to_goal.get(model.start, model.step_bound + 1))
    bound = int(model.step_bound)
    seen = _reached(model)
    feasible = need <= bound
    dropped = int(model.chance_dropped)
    k = model.k_sigma
    if k is None:
        safe = None
    elif safe is None:
        safe = safe_beliefs(model, roadmap)
    n_safe = len(seen) if safe is None else len(safe)
    near = nearest_to_goal(roadmap, seen)
    necks = bottlenecks(model, roadmap, seen, world=world, safe=safe) if k is not None else ()
    if scenario is not None and world is not None and necks and k is not None and not feasible:
        necks = tuple(exact_leaves(scenario, roadmap, world, b, safe[b.source], float(k))
                      if i < NAMED_BOTTLENECKS and b.sigma is not None and safe is not None else b
                      for i, b in enumerate(necks))
    why = (f"; the chance constraint (k = {k:g}) left out {dropped} edges whose {k:g}-sigma position ellipses "
           "leave the safe space from every reachable belief") if k is not None and dropped else ""
    if feasible:
        reason = f"the goal is {need} belief steps away over the compiled edges (bound {bound}){why}"
    elif model.goal in seen:
        reason = (f"the goal needs {need} belief steps over the compiled edges, more than the bound of {bound} "
                  f"(horizon / battery){why}")
    else:
        nx, ny = roadmap.nodes[roadmap.index[near]].pose[:2]
        reason = (f"no compiled roadmap path reaches the goal {model.goal}: the start reaches {len(seen)} of "
                  f"{len(model.waypoints)} poses ({_extent(roadmap, seen)}), "
                  f"the nearest to the goal is {near} at ({nx:.2f}, {ny:.2f}), "
                  f"{_to_goal(roadmap, near):.2f} m away" + _safe_text(roadmap, seen, safe) + why
                  + _necks_text(necks, k, dropped))
        if scenario is not None and world is not None and safe is not None and len(safe) < len(seen) \
                and not any(b.sigma is not None for b in necks[:NAMED_BOTTLENECKS]):
            reason += "; " + safe_part(model, roadmap, scenario, world)  # the named edges are beyond the safe part
    return ReachCheck(feasible, need if model.goal in seen else None, bound, dropped, len(seen),
                      time.perf_counter() - t0, reason, safe=n_safe, nearest=near, bottlenecks=necks)


def _extent(roadmap: Roadmap, names: Any) -> str:
    xs = [roadmap.nodes[roadmap.index[n]].pose[0] for n in names]
    ys = [roadmap.nodes[roadmap.index[n]].pose[1] for n in names]
    return f"x {min(xs):.1f}..{max(xs):.1f} m, y {min(ys):.1f}..{max(ys):.1f} m"


def _safe_text(roadmap: Roadmap, seen: set[str], safe: dict[str, Any] | None) -> str:
    """The inner bound, when it is smaller than the outer one."""
    if safe is None or len(safe) >= len(seen):
        return ""
    near = nearest_to_goal(roadmap, safe)
    return (f"; a belief meeting every chance row on its way was found at {len(safe)} of them "
            f"({_extent(roadmap, safe)}, nearest to the goal {near}, {_to_goal(roadmap, near):.2f} m away)")


def _reached(model: Any) -> set[str]:
    """Poses reachable from the start over the compiled edges."""
    out: dict[str, list[str]] = {}
    for e in model.edges:
        out.setdefault(e.source, []).append(e.target)
    seen = {model.start}
    stack = [model.start]
    while stack:
        for w in out.get(stack.pop(), ()):
            if w not in seen:
                seen.add(w)
                stack.append(w)
    return seen


def goal_order(roadmap: Roadmap, world: Any) -> Any:
    """Sort key of a pose name: its distance to the goal through the free space (with ``world``,
    :func:`tmpgen.roadmap.sampling.geodesic_to`), then in a straight line, then the name."""
    import numpy as np

    gx, gy = roadmap.nodes[roadmap.goal].pose[:2]
    xy = np.array([nd.xy for nd in roadmap.nodes], dtype=float)
    straight = np.hypot(xy[:, 0] - gx, xy[:, 1] - gy)
    if world is not None:
        from ..roadmap.sampling import geodesic_to

        free = geodesic_to(world, (gx, gy))(xy)
    else:
        free = straight
    return lambda name: (float(free[roadmap.index[name]]), float(straight[roadmap.index[name]]), name)


def _to_goal(roadmap: Roadmap, name: str) -> float:
    """Straight-line distance from pose ``name`` to the goal [m]."""
    gx, gy = roadmap.nodes[roadmap.goal].pose[:2]
    nx, ny = roadmap.nodes[roadmap.index[name]].pose[:2]
    return math.hypot(nx - gx, ny - gy)


def edges_out(roadmap: Roadmap, inside: Any) -> set[tuple[str, str]]:
    """The roadmap edges (as pose names) from a pose in ``inside`` to one outside it."""
    names = [nd.name for nd in roadmap.nodes]
    return {(names[e.source], names[e.target]) for e in roadmap.edges
            if names[e.source] in inside and names[e.target] not in inside}


def nearest_to_goal(roadmap: Roadmap, names: Any) -> str:
    """Of the poses ``names``, the one nearest to the goal (straight line; ties by name)."""
    return min(sorted(names), key=lambda n: _to_goal(roadmap, n))


def safe_beliefs(model: Any, roadmap: Roadmap) -> dict[str, Any]:
    """Per pose the smallest-trace entry covariance found for it over edges whose chance rows the
    belief meets (a label-correcting search from Sigma0, one label per pose, the compiled edge
    maps and rows: the numbers the PDDL holds).  Every pose in the result is reached by a
    concrete belief that meets every row on its way -- an inner bound of the safely reachable
    poses (one label per pose is not complete: a larger-trace belief can meet a row a smaller
    one fails); horizon and battery are ignored."""
    import heapq

    import numpy as np

    from ..attachments.edges import sym_vec
    from ..planners.exact.bounds import apply_maps, rows_fail, stack_rows

    # per source its out-edges stacked once: targets, the maps' blocks (k, 3, 3) and the chance
    # rows (R, 6) with the out-edge each belongs to; a popped pose's children in one batched solve
    by_source: dict[str, list[Any]] = {}
    for e in model.edges:
        by_source.setdefault(e.source, []).append(e)
    out: dict[str, tuple[list[str], tuple[Any, ...], Any]] = {}
    for v, es in by_source.items():
        H = np.stack([np.asarray(e.lft, dtype=float).reshape(6, 6) for e in es])
        out[v] = ([e.target for e in es], (H[:, :3, :3], H[:, :3, 3:], H[:, 3:, :3], H[:, 3:, 3:]),
                  stack_rows([getattr(e, "chance", None) for e in es]))
    S0 = np.asarray(model.sigma0, dtype=float)
    best: dict[str, Any] = {model.start: S0}
    heap = [(float(np.trace(S0)), model.start)]
    while heap:
        tr, v = heapq.heappop(heap)
        S = best[v]
        if tr > float(np.trace(S)) + 1e-15 or v not in out:
            continue
        targets, (A, B, C, D), stacked = out[v]
        ok = np.ones(len(targets), dtype=bool)
        if stacked is not None:
            ok[rows_fail(stacked, sym_vec(S))] = False
        idx = np.flatnonzero(ok)
        for i, nxt in zip(idx.tolist(), apply_maps(A[idx], B[idx], C[idx], D[idx], S)):
            t = float(np.trace(nxt))
            target = targets[i]
            if target not in best or t < float(np.trace(best[target])) - 1e-15:
                best[target] = nxt
                heapq.heappush(heap, (t, target))
    return best


def bottlenecks(model: Any, roadmap: Roadmap, reached: Any, *, world: Any = None,
                safe: dict[str, Any] | None = None) -> tuple[Bottleneck, ...]:
    """The roadmap edges out of ``reached`` (pose names) that the model left out, nearest to the
    goal first (their target's distance through the free space with ``world``, else the straight
    line); see :class:`Bottleneck`."""
    import numpy as np
    import shapely

    compiled = {(e.source, e.target) for e in model.edges}
    order = goal_order(roadmap, world)
    cands = sorted(edges_out(roadmap, reached) - compiled, key=lambda st: (order(st[1]), st))
    boundary = world.safe.boundary if world is not None else None
    out = []
    for s, t in cands:
        a, b = roadmap.nodes[roadmap.index[s]].pose[:2], roadmap.nodes[roadmap.index[t]].pose[:2]
        clear = float(shapely.distance(boundary, shapely.LineString([a, b]))) if boundary is not None else math.nan
        S = None if safe is None else safe.get(s)
        sigma = None if S is None else float(math.sqrt(max(np.linalg.eigvalsh(np.asarray(S)[:2, :2])[-1], 0.0)))
        out.append(Bottleneck(s, t, clear, sigma))
    return tuple(out)


def exact_leaves(scenario: Scenario, roadmap: Roadmap, world: Any, neck: Bottleneck, Sigma: Any,
                 k: float) -> Bottleneck:
    """``neck`` with the validator's check of its edge driven from entry covariance ``Sigma``: the
    edge's belief tables (:func:`tmpgen.belief.belief.belief_model`, the compile's step length; aligned
    to the goal's heading when it ends there), its checkpoints every
    :data:`~tmpgen.attachments.chance.DEFAULT_SPACING` m, each k-sigma ellipse
    (:func:`tmpgen.scenario.geometry.ellipse_polygon`) covered by ``world.safe`` or not."""
    from dataclasses import replace

    import numpy as np

    from ..attachments.chance import DEFAULT_SPACING
    from ..attachments.edges import edge_belief
    from ..belief.belief import belief_model
    from ..scenario.geometry import ellipse_polygon

    bm = belief_model(scenario, world)
    i, j = roadmap.index[neck.source], roadmap.index[neck.target]
    eb = edge_belief(bm, roadmap.nodes[i].pose, roadmap.nodes[j].pose, scenario.planning.delta_trans,
                     scenario.planning.dfactor, align_end=j == roadmap.goal)
    poses, covs = eb.checkpoints(np.asarray(Sigma, dtype=float), DEFAULT_SPACING, bm.noise)
    for p, P in zip(poses, covs):
        if not world.safe.covers(ellipse_polygon(p[:2], P[:2, :2], k)):
            return replace(neck, checked=True, leaves_at=(float(p[0]), float(p[1])))
    return replace(neck, checked=True, leaves_at=None)


def safe_part(model: "Model", roadmap: Roadmap, scenario: Scenario, world: Any) -> str:
    """Where the safe search stops when the goal is reachable over the compiled edges but a
    planner found no plan meeting the chance constraint (the pre-check cannot say): the poses a
    belief reaches meeting every chance row (:func:`safe_beliefs`), the one nearest to the goal,
    and the first :data:`NAMED_BOTTLENECKS` roadmap edges out of them, nearest to the goal (through
    the free space) first,
    each with the validator's check driven from the safe belief (:func:`exact_leaves`): where the
    ellipse leaves, or that it fits and the linear rows refuse the edge.  One clause, "" when the
    model has no chance constraint or the goal is safely reached."""
    k = model.k_sigma
    if k is None:
        return ""
    safe = safe_beliefs(model, roadmap)
    if model.goal in safe:
        return ""
    near = nearest_to_goal(roadmap, safe)
    order = goal_order(roadmap, world)
    out = sorted(edges_out(roadmap, safe), key=lambda st: (order(st[1]), st))
    parts = []
    for a, b in out[:NAMED_BOTTLENECKS]:
        r = exact_leaves(scenario, roadmap, world, Bottleneck(a, b, math.nan, None), safe[a], float(k))
        parts.append(f"{a}->{b} (" + ("the ellipses fit from the safe belief: the linear rows refuse it"
                                      if r.leaves_at is None else
                                      f"the {k:g}-sigma ellipse leaves at ({r.leaves_at[0]:.2f}, {r.leaves_at[1]:.2f})")
                     + ")")
    return (f"where the safe search stops: a belief meeting every chance row reaches {len(safe)} of "
            f"{len(roadmap.nodes)} poses ({_extent(roadmap, safe)}), the nearest to the goal is {near}, "
            f"{_to_goal(roadmap, near):.2f} m away"
            + (", edges out of them nearest to the goal: " + ", ".join(parts) if parts else ""))


def _necks_text(necks: tuple[Bottleneck, ...], k: float | None, dropped: int) -> str:
    if k is None or not dropped:
        return ""
    if not necks:
        return "; no dropped edge leaves the reached poses"
    parts = []
    for b in necks[:NAMED_BOTTLENECKS]:
        why = []
        if math.isfinite(b.clearance):
            why.append(f"{b.clearance:.2f} m from a wall: {k:g} sigma <= {b.clearance:.2f} m needs "
                       f"sigma <= {b.clearance / k:.3f} m")
        why.append(f"no safe route found to {b.source}" if b.sigma is None
                   else f"the safe routes bring sigma {b.sigma:.3f} m to {b.source}")
        if b.checked:
            why.append("from there the ellipses fit at every checkpoint: the linear rows refuse it"
                       if b.leaves_at is None else
                       f"from there the {k:g}-sigma ellipse leaves the safe space at "
                       f"({b.leaves_at[0]:.2f}, {b.leaves_at[1]:.2f})")
        parts.append(f"{b.source}->{b.target} ({', '.join(why)})")
    more = f", and {len(necks) - NAMED_BOTTLENECKS} more" if len(necks) > NAMED_BOTTLENECKS else ""
    return (f"; {len(necks)} of them {'leaves' if len(necks) == 1 else 'leave'} the reached poses, nearest to the goal: " + ", ".join(parts) + more)


@dataclass(frozen=True)
class TourPrecheck:
    """The tour pre-check (issue 27): can every visit be reached, each below its own eta, in time?
    ``visit``: the first visit (scenario order) proved unreachable, None when none is."""

    feasible: bool
    visit: str | None
    seconds: float
    reason: str


def tour_precheck(scenario: Scenario, roadmap: Roadmap, problem: Any, visits: Any) -> TourPrecheck:
    """Each visit of a tour against the compiled numbers, one at a time (``visits``: ``(node index,
    eta)`` as :class:`tmpgen.planners.exact.tour.TourProblem` holds them; ``problem`` the compiled
    task's ``ExactProblem``).

    Sound: a tour is a walk from the start that passes each visit's node with ``trace < eta`` of
    that visit, within the horizon and the battery.  Its prefix up to visit ``v`` is a route to
    ``v`` meeting ``v``'s eta in time, so :func:`eta_precheck` on the task with ``v`` as its goal
    and ``v``'s eta as its bound (or, for a visit without eta, the fastest arrival over the
    compiled edges against the horizon and the battery's time to its threshold) proving that no
    such route exists proves that no tour exists.  ``feasible`` True proves nothing (the visits
    may exclude one another: the exact tour search decides that)."""
    from dataclasses import replace

    from ..graph import arc_distances

    t0 = time.perf_counter()
    names = problem.node_names
    bat = scenario.battery
    budget = min(problem.horizon, bat.time_to_threshold() if bat is not None else math.inf)
    fastest = arc_distances(((t.source, t.target, float(t.duration)) for t in problem.transitions),
                            [(problem.start, 0.0)])
    for v, eta in visits:
        name = names[v]
        if eta is not None:
            check = eta_precheck(scenario, roadmap, problem=replace(problem, goal=v), eta=eta)
            if check is not None and not check.feasible:
                reason = check.reason.replace("goal trace", "trace at the visit").replace("the goal", f"visit {name}")
                return TourPrecheck(False, name, time.perf_counter() - t0, f"visit {name}: {reason}")
        t = fastest.get(v, math.inf)
        if not math.isfinite(t):
            why = (f" (the collision chance constraint left out {problem.dropped_edges} edges)"
                   if problem.dropped_edges else "")
            return TourPrecheck(False, name, time.perf_counter() - t0,
                                f"visit {name}: no route over the compiled edges reaches it{why}")
        if t > budget:
            return TourPrecheck(False, name, time.perf_counter() - t0,
                                f"visit {name}: the fastest route takes {t:.4g} time units, more than the "
                                f"{budget:.4g} the horizon and the battery allow")
    return TourPrecheck(True, None, time.perf_counter() - t0, "every visit alone is reachable below its eta")
