"""The exact planner on a tour (issue 27): visits in any order, each with its own eta, then the end.

The search of :mod:`.astar` on the product of the roadmap and the visit set.  A label is
``(waypoint, visited set, time, charge, Sigma)`` with its distance; the visited set is a bit mask.
Arriving at a visit's node with ``trace(Sigma) < eta`` of that visit (or at a visit without eta)
marks it (the ``visit_<name>`` action of the numeric flavour, applied at once: marking never
hurts, a label that marks dominates the same label unmarked, since every continuation of the
unmarked one is open to the marked one and reaches a superset).  A label is a plan when every
visit is marked, it is at the end node (any node for ``end: anywhere``) and, with ``end_eta``,
``trace(Sigma) < end_eta``; its cost is ``distance + w trace(Sigma)``, the single goal's cost.

**Guarantee (optimality).** Labels are pruned only by dominance *within the same (waypoint,
visited set)* (the batched PSD test of :class:`.dominance._Bucket`: ``dist``, ``time`` no larger,
``charge`` no smaller, ``Sigma`` smaller in the Loewner order); by the monotonicity of every edge
map (the argument of :mod:`.astar`) every continuation of a dominated label is feasible for its
dominator at no higher cost, and each visit's ``trace < eta`` and each chance row ``<G, Sigma> <= 1``
are monotone in Sigma, so they too hold for the dominator.  The A* estimate is admissible: the
distance still to drive is at least the shortest walk from the label's waypoint through every
unvisited visit to the end on the roadmap's shortest distances (a dynamic programme over the
visit subsets, computed once; ``D(., end) = 0`` for ``end: anywhere``), and the trace term is
bounded below by 0.  The same bound on durations prunes labels that cannot finish within the horizon or
the battery (the charge only falls, ``Battery.charge_after``).  So the first plan popped is
optimal on the compiled task (its edges, chance rows, horizon in steps and battery); when the
queue empties no tour exists, and the reason says why.  Cycles are allowed (the horizon bounds
them).  Work grows with ``2^visits`` (``limits.VISITS``).
"""

from __future__ import annotations

import heapq
import math
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...attachments.edges import sym_vec
from ...errors import PlannerError
from ...graph import arc_distances
from ...plan import GOTO, Plan, PlanStep, visit_action
from ..status import Status
from .bounds import FinishBounds
from .dominance import _Bucket, _Label
from .problem import EdgeTransition, ExactProblem, ExactResult, SearchLimit

_HORIZON_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class TourProblem:
    """A tour on an :class:`ExactProblem`'s edges, start, covariance, horizon, battery, trace and
    weight (its ``goal`` and ``eta`` are not read): ``visits`` as ``(node, eta)`` (eta None: no
    bound there), ``end`` a node or None (anywhere), ``end_eta`` the bound at the end."""

    base: ExactProblem
    visits: tuple[tuple[int, float | None], ...]
    end: int | None
    end_eta: float | None = None

    def __post_init__(self) -> None:
        n = len(self.base.node_names)
        nodes = [v for v, _ in self.visits]
        if not nodes or len(set(nodes)) != len(nodes) or not all(0 <= v < n for v in nodes):
            raise PlannerError(f"tour: visits must be distinct node indices < {n}, got {nodes}")
        if self.base.start in nodes:
            raise PlannerError("tour: a visit at the start node")
        if self.end is not None and not 0 <= self.end < n:
            raise PlannerError(f"tour: end must be a node index < {n}, got {self.end}")
        for _, eta in self.visits:
            if eta is not None and not eta > 0:
                raise PlannerError(f"tour: a visit's eta must be > 0, got {eta}")

    def name(self, i: int) -> str:
        """The name of visit ``i`` (its node's)."""
        return self.base.node_names[self.visits[i][0]]


@dataclass(frozen=True, eq=False)
class TourResult(ExactResult):
    """An :class:`ExactResult` of a tour, with the visits in the order the plan makes them."""

    order: tuple[str, ...] = ()


@dataclass(eq=False)
class _TourLabel(_Label):
    mask: int = 0
    marked: tuple[int, ...] = ()  # visits marked on arrival here (indices into TourProblem.visits)


def _to(seed: int, trans: Sequence[EdgeTransition], n: int, weight: str) -> np.ndarray:
    dist = arc_distances(((t.source, t.target, float(getattr(t, weight))) for t in trans), [(seed, 0.0)],
                         to_seeds=True)
    return np.array([dist.get(v, math.inf) for v in range(n)], dtype=float)


class TourRest:
    """The shortest-path TSP relaxation of a tour: :meth:`h` ``(node, mask)`` is the least
    (distance, duration) of a walk on the roadmap's shortest paths from ``node`` through every
    visit not in ``mask`` to the end.  **Sound** (a lower bound of every completion): any walk
    from ``node`` that makes the unvisited visits (in some order) and ends at the end passes their
    nodes in that order, each leg at least the shortest path between its ends; the dynamic
    programme takes the least order.  Used by the exact tour search (its A* estimate) and by the
    ENHSP guide (:mod:`tmpgen.planners.guide`'s per-visited-set caps)."""

    def __init__(self, tp: TourProblem):
        self.tp = tp
        p = tp.base
        n = len(p.node_names)
        self.full = (1 << len(tp.visits)) - 1
        # shortest distances / durations from every node to each visit and to the end
        self.d_visit = [(_to(v, p.transitions, n, "length"), _to(v, p.transitions, n, "duration")) for v, _ in tp.visits]
        if tp.end is None:
            self.d_end = (np.zeros(n), np.zeros(n))
        else:
            self.d_end = (_to(tp.end, p.transitions, n, "length"), _to(tp.end, p.transitions, n, "duration"))
        self._h: dict[tuple[int, int], tuple[float, float]] = {}
        self.rest: list[list[list[float]]] = [[], []]
        self._tsp(0)
        self._tsp(1)

    def _tsp(self, which: int) -> None:
        """``self.rest[which][mask][i]``: the least ``which`` (0 distance, 1 duration) of a walk from
        visit ``i`` through every visit not in ``mask`` (``i`` itself excluded from the count) to
        the end, on the roadmap's shortest paths (a dynamic programme over subsets: the exact
        shortest-path TSP relaxation, admissible)."""
        k = len(self.tp.visits)
        nodes = [v for v, _ in self.tp.visits]
        d = [[float(self.d_visit[j][which][nodes[i]]) for j in range(k)] for i in range(k)]
        end = [float(self.d_end[which][nodes[i]]) for i in range(k)]
        rest = [[math.inf] * k for _ in range(1 << k)]
        for mask in range(self.full, -1, -1):  # supersets first
            for i in range(k):
                if mask == self.full:
                    rest[mask][i] = end[i]
                    continue
                best = math.inf
                for j in range(k):
                    if not mask >> j & 1:
                        best = min(best, d[i][j] + rest[mask | 1 << j][j])
                rest[mask][i] = best
        self.rest[which] = rest

    def h(self, node: int, mask: int) -> tuple[float, float]:
        """Admissible (distance, duration) still needed from ``node`` with ``mask`` visited: the
        shortest walk through the unvisited visits to the end (:meth:`_tsp`)."""
        key = (node, mask)
        got = self._h.get(key)
        if got is None:
            if mask == self.full:
                got = (float(self.d_end[0][node]), float(self.d_end[1][node]))
            else:
                out = []
                for which in (0, 1):
                    out.append(min(float(self.d_visit[i][which][node]) + self.rest[which][mask | 1 << i][i]
                                   for i in range(len(self.tp.visits)) if not mask >> i & 1))
                got = (out[0], out[1])
            self._h[key] = got
        return got



class _TourSearch:
    def __init__(self, tp: TourProblem, max_labels: int | None, deadline: float | None):
        self.tp, self.p = tp, tp.base
        p = self.p
        n = len(p.node_names)
        self.n = n
        self.full = (1 << len(tp.visits)) - 1
        self.out: list[list[EdgeTransition]] = [[] for _ in range(n)]
        for t in sorted(p.transitions, key=lambda t: (t.source, t.target)):
            self.out[t.source].append(t)
        self.at: list[list[int]] = [[] for _ in range(n)]
        for i, (v, _) in enumerate(tp.visits):
            self.at[v].append(i)
        rest = TourRest(tp)  # the shortest-path TSP relaxation (admissible)
        self.d_visit, self.d_end, self.h = rest.d_visit, rest.d_end, rest.h
        self.max_labels, self.deadline = max_labels, deadline
        self.horizon = p.horizon * (1.0 + _HORIZON_TOL)
        use_cov = (p.trace_weight > 0 or tp.end_eta is not None or any(e is not None for _, e in tp.visits)
                   or any(t.chance is not None and len(t.chance) for t in p.transitions))
        self.use_cov = use_cov
        self.buckets: dict[tuple[int, int], _Bucket] = {}
        self.expanded = self.generated = 0
        # the belief's finish bounds towards each visit with an eta, and towards the end with its eta
        # (:class:`.bounds.FinishBounds`, monotone in Sigma): see :meth:`belief_rest`
        self.fb: list[tuple[int, FinishBounds] | None] = [
            None if eta is None else (i, FinishBounds(n, p.start, v, p.sigma0, p.transitions, p.trace, eta))
            for i, (v, eta) in enumerate(tp.visits)]
        self.fb_end = (None if tp.end is None or tp.end_eta is None else
                       FinishBounds(n, p.start, tp.end, p.sigma0, p.transitions, p.trace, tp.end_eta))

    def feasible_rest(self, node: int, mask: int, t: float, charge: float) -> bool:
        rest = self.h(node, mask)[1]
        if not math.isfinite(rest) or t + rest > self.horizon:
            return False
        b = self.p.battery
        return b is None or b.charge_after(charge, rest) >= b.threshold

    def belief_rest(self, node: int, mask: int, sigma: np.ndarray, t: float, charge: float) -> float | None:
        """A lower bound of the distance still to drive from ``(node, Sigma)`` with ``mask``
        visited, from the belief: for each unvisited visit ``i`` with an eta, every completion
        first drives to visit ``i`` arriving below its eta (at least ``need_i(node, Sigma)``
        long, :meth:`.bounds.FinishBounds.need`, and at least as long in time), then from visit
        ``i`` to the end (at least its shortest distance); the end's eta likewise.  None when one
        of them cannot be met at all, or not within the horizon or the battery: no completion
        exists (sound: the bounds hold for every walk from ``(node, Sigma)``)."""
        best = 0.0
        b = self.p.battery
        for entry in self.fb:
            if entry is None or mask >> entry[0] & 1:
                continue
            i, fb = entry
            need_t = float(fb.need(node, sigma, "duration"))
            if not math.isfinite(need_t) or t + need_t > self.horizon:
                return None
            if b is not None and b.charge_after(charge, need_t) < b.threshold:
                return None
            best = max(best, float(fb.need(node, sigma, "length")) + float(self.d_end[0][self.tp.visits[i][0]]))
        if self.fb_end is not None:
            need_t = float(self.fb_end.need(node, sigma, "duration"))
            if not math.isfinite(need_t) or t + need_t > self.horizon:
                return None
            best = max(best, float(self.fb_end.need(node, sigma, "length")))
        return best

    def mark(self, node: int, mask: int, sigma: np.ndarray) -> tuple[int, tuple[int, ...]]:
        got = []
        tr = None
        for i in self.at[node]:
            if mask >> i & 1:
                continue
            eta = self.tp.visits[i][1]
            if eta is not None:
                tr = self.p.trace(sigma) if tr is None else tr
                if not tr < eta:
                    continue
            got.append(i)
            mask |= 1 << i
        return mask, tuple(got)

    def is_goal(self, lab: _TourLabel) -> bool:
        tp = self.tp
        if lab.mask != self.full or (tp.end is not None and lab.node != tp.end):
            return False
        return tp.end_eta is None or self.p.trace(lab.sigma) < tp.end_eta

    def insert(self, lab: _TourLabel) -> bool:
        key = (lab.node, lab.mask)
        b = self.buckets.get(key)
        if b is None:
            b = self.buckets[key] = _Bucket(self.use_cov, 0.0)
        s6 = sym_vec(lab.sigma[None])
        if _Bucket.dominated_many([b], [lab], s6)[0]:
            return False
        b.add(lab, s6[0])
        return True

    def run(self) -> tuple[_TourLabel | None, float | None]:
        p, w = self.p, self.p.trace_weight
        mask0, marked0 = self.mark(p.start, 0, p.sigma0)
        root = _TourLabel(p.start, 0.0, 0.0, p.battery.charge if p.battery is not None else math.inf, p.sigma0,
                          None, None, mask=mask0, marked=marked0)
        heap: list[tuple[float, int, int, _TourLabel]] = []
        seq = 0
        bound = math.inf
        if (self.feasible_rest(root.node, root.mask, 0.0, root.charge)
                and self.belief_rest(root.node, root.mask, root.sigma, 0.0, root.charge) is not None):
            self.insert(root)
            heap.append((self.h(root.node, root.mask)[0], 1, 0, root))
        while heap:
            f, kind, _, lab = heapq.heappop(heap)
            if kind == 0:
                return lab, f
            if not lab.alive:
                continue
            if f >= bound:
                continue
            if self.deadline is not None and self.expanded % 256 == 0 and _time.perf_counter() > self.deadline:
                raise SearchLimit(f"tmpgen-exact (tour): timeout after {self.expanded} labels expanded", "time")
            self.expanded += 1
            if self.is_goal(lab):
                final = lab.dist + w * p.trace(lab.sigma)
                if final < bound:
                    bound = final
                    seq += 1
                    heapq.heappush(heap, (final, 0, seq, lab))
            for t in self.out[lab.node]:
                if not t.allows(lab.sigma):
                    continue
                tt = lab.time + t.duration
                charge = lab.charge if p.battery is None else p.battery.charge_after(lab.charge, t.duration)
                if p.battery is not None and charge < p.battery.threshold:
                    continue
                sigma = t.apply(lab.sigma)
                mask, marked = self.mark(t.target, lab.mask, sigma)
                if not self.feasible_rest(t.target, mask, tt, charge):
                    continue
                more = self.belief_rest(t.target, mask, sigma, tt, charge)
                if more is None:
                    continue
                dist = lab.dist + t.length
                fc = dist + max(self.h(t.target, mask)[0], more)
                if fc >= bound:
                    continue
                child = _TourLabel(t.target, dist, tt, charge, sigma, lab, t, mask=mask, marked=marked)
                self.generated += 1
                if self.max_labels is not None and self.generated > self.max_labels:
                    raise SearchLimit(f"tmpgen-exact (tour): more than {self.max_labels} labels generated", "labels")
                if self.insert(child):
                    seq += 1
                    heapq.heappush(heap, (fc, 1, seq, child))
        return None, None

    def reason(self) -> str:
        p, tp = self.p, self.tp
        names = p.node_names
        s = names[p.start]
        for i, (v, _) in enumerate(tp.visits):
            if not math.isfinite(self.d_visit[i][1][p.start]):
                why = f" (the collision chance constraint left out {p.dropped_edges} edges)" if p.dropped_edges else ""
                return f"visit {tp.name(i)} is not reachable from {s} on the roadmap{why}"
        if tp.end is not None and not math.isfinite(self.d_end[1][p.start]):
            return f"the end {names[tp.end]} is not reachable from {s} on the roadmap"
        for entry in self.fb:
            if entry is None:
                continue
            i, fb = entry
            need_t = float(fb.need(p.start, p.sigma0, "duration"))
            eta = tp.visits[i][1]
            if not math.isfinite(need_t):
                return (f"visit {tp.name(i)}: no route from {s} arrives there with trace < its eta {eta:g} (the "
                        f"smallest trace any route brings there is at least {fb.lb_trace(p.start, p.sigma0):.4g})")
            if need_t > p.horizon:
                return (f"visit {tp.name(i)}: every route from {s} that arrives there with trace < its eta {eta:g} "
                        f"takes at least {need_t:.4g} time units, beyond the horizon")
        need = self.h(p.start, 0)[1]
        if need > p.horizon:
            return (f"no tour within the horizon {p.horizon_text or 'T = ' + f'{p.horizon:.4g}'}: any tour takes "
                    f"at least {need:.4g} time units")
        return ("no tour meets every visit's eta, the end's eta, the horizon, the battery and the collision chance "
                "constraint together (each visit alone is reachable)")


def tour_plan(tp: TourProblem, lab: _TourLabel) -> tuple[Plan, tuple[str, ...], tuple[str, ...]]:
    """The sequential (numeric-flavour) plan of a goal label: ``goto_waypoint`` per edge and
    ``visit_<name>`` right after the arrival that marks it; the waypoint path and the visit order."""
    chain = []
    node: _TourLabel | None = lab
    while node is not None:
        chain.append(node)
        node = node.parent  # type: ignore[assignment]
    chain.reverse()
    names = tp.base.node_names
    steps: list[PlanStep] = []
    order: list[str] = []

    def visits_of(lb: _TourLabel) -> None:
        for i in lb.marked:
            steps.append(PlanStep(float(len(steps)), visit_action(tp.name(i)), ()))
            order.append(tp.name(i))

    visits_of(chain[0])
    for lb in chain[1:]:
        e = lb.edge
        assert e is not None
        steps.append(PlanStep(float(len(steps)), GOTO, (names[e.source], names[e.target])))
        visits_of(lb)
    path = tuple(names[lb.node] for lb in chain)
    return Plan(tuple(steps), timed=False), path, tuple(order)


def tour_search(tp: TourProblem, *, max_labels: int | None = None, timeout: float | None = None) -> TourResult:
    """The optimal tour (module docstring), or the proof that none exists; ``max_labels`` and
    ``timeout`` [s] guard against runaway searches (:class:`SearchLimit`, never a wrong "no plan")."""
    t0 = _time.perf_counter()
    run = _TourSearch(tp, max_labels, None if timeout is None else t0 + timeout)
    lab, cost = run.run()
    seconds = _time.perf_counter() - t0
    p = tp.base
    if lab is None or cost is None:
        return TourResult(Status.UNSOLVABLE, None, None, None, None, None, None, (), None, run.expanded,
                          run.generated, seconds, run.reason())
    plan, path, order = tour_plan(tp, lab)
    return TourResult(Status.SOLVED, plan, cost, p.trace(lab.sigma), lab.dist, lab.time,
                      None if p.battery is None else lab.charge, path, lab.sigma.copy(), run.expanded,
                      run.generated, seconds, None, 0.0, 0.0, order=order)


def tour_of(base: ExactProblem, model: object) -> TourProblem:
    """The :class:`TourProblem` of a compiled tour on ``base`` (the compiled task's edges, chance
    rows, horizon and battery, :func:`.build.compiled_problem` or :func:`.build.problem_from_tables`):
    the numbers model's visits with their etas, its end (None: anywhere) and the end's eta (the
    model's ``eta``, the goal condition ``trace < eta`` of :func:`tmpgen.compiler.schema.task_goal`)."""
    visits = getattr(model, "visits", ())
    if not visits:
        raise PlannerError("tour: the compiled task has no visits")
    idx = {str(name).lower(): i for i, name in enumerate(base.node_names)}
    end = getattr(model, "end", None)
    try:
        return TourProblem(base, tuple((idx[w.lower()], eta) for w, eta in visits),
                           None if end is None else idx[end.lower()], getattr(model, "eta", None))
    except KeyError as exc:
        raise PlannerError(f"tour: the roadmap has no node {exc.args[0]!r} (a visit or the end)") from None


def compiled_tour(compiled: object) -> TourProblem:
    """A compiled tour's :class:`TourProblem` (:func:`tour_of` on :func:`.build.compiled_problem`)."""
    from .build import compiled_problem

    return tour_of(compiled_problem(compiled), getattr(compiled, "model"))
