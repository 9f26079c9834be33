"""tmpgen's exact belief-space planner: the optimality oracle for every other planner.

Best-first (A*) search over *labels* ``(waypoint, time, charge, Sigma)`` on the roadmap, with the
exact EKF covariance of every edge, the compiler's cost and every constraint of the PDDL+ model:

* cost = total distance + ``trace_weight`` * tr(Sigma_goal)   (the compiler's ``:metric``);
* horizon: the plan's time, sum of the edges' durations ``length / dFactor``, is at most ``T``;
* battery: charge(t) = c0 - (c0 - charge0) e^{k t} (``Battery.charge_after``, exact, so composing
  edges is exact too); ``battery_down`` once charge < threshold, and the goal needs
  ``not battery_down``.  The charge only falls, so checking it at the end of every edge is exact;
* eta: tr(Sigma_goal) < eta when the scenario sets one.

Edges are :class:`EdgeTransition` objects: one linear-fractional covariance map per edge,
``Sigma' = (A Sigma + B)(C Sigma + D)^-1``, the exact composition of the edge's EKF predict and
update steps (the Riccati recursion in Hamiltonian form; see ``tmpgen.belief``).  Applying an edge
is one 3x3 solve.

Soundness of the pruning (why the result is optimal):

* the per-step Riccati maps are monotone in the PSD (Loewner) order:
  ``F S F^T + R`` is, and the update ``(S^-1 + H^T Q^-1 H)^-1`` is; so every edge map and every
  composition of them is monotone, and ``trace`` is monotone too;
* hence a label ``L2`` at a waypoint is *dominated* by ``L1`` at the same waypoint when
  ``dist1 <= dist2``, ``time1 <= time2``, ``charge1 >= charge2`` and ``Sigma2 - Sigma1 >= 0``:
  every continuation of ``L2`` is feasible for ``L1`` at no higher cost.  Dominated labels are
  pruned (the PSD test -- the smallest eigenvalue of the difference -- runs only once the scalars
  already dominate, after a cheap diagonal pre-check);
* the A* estimate is admissible: remaining distance (Dijkstra on edge lengths to the goal) plus
  ``trace_weight * tr_lb`` where ``tr_lb = min over edges e into the goal of tr(map_e(0))`` (by
  monotonicity ``map_e(Sigma) >= map_e(0) = B_e D_e^-1``), lowered by a relative 1e-9 margin;
* labels that cannot reach the goal inside the horizon or the battery (remaining *time* by
  Dijkstra on durations) are never generated.

Cycles are allowed (revisiting a landmark can lower the trace); the horizon bounds them, as every
edge has a positive duration.  A goal label is a candidate plan when it satisfies eta; it is pushed
as a *terminal* entry with its final cost, and the first terminal entry popped is optimal.  When the
queue empties the problem is proven unsolvable, with the reason.

The module also registers the planner with unified-planning (:func:`register_engine`, no
import-time side effects): ``OneshotPlanner(name='tmpgen-exact')`` solves the problems that
``tmpgen.compile`` returns.
"""

from __future__ import annotations

import enum
import heapq
import math
import time as _time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import PlannerError
from .plan import Plan, PlanStep

if TYPE_CHECKING:
    from .roadmap import Roadmap
    from .scenario import Battery, Scenario

ENGINE_NAME = "tmpgen-exact"
ACTION = "goto_waypoint"

#: Relative margin taken off the trace lower bound (round-off of the edge maps).
_LB_MARGIN = 1e-9
#: Absolute tolerance of the PSD dominance test (eigenvalues of Sigma2 - Sigma1).
_PSD_TOL = 1e-13


class Status(enum.Enum):
    SOLVED_OPTIMALLY = "solved_optimally"
    UNSOLVABLE_PROVEN = "unsolvable_proven"


# --------------------------------------------------------------------------- edge maps


def _sym3(M: Any, what: str) -> np.ndarray:
    a = np.array(M, dtype=float)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise PlannerError(f"{what}: must be a finite 3x3 matrix, got shape {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class EdgeTransition:
    """One roadmap edge as the search sees it.

    ``source``/``target`` are node indices, ``length`` [m] is the distance added to the cost and
    ``duration`` [time units] the time it takes (``length / dFactor``).  The covariance map is
    linear-fractional: ``Sigma' = (A Sigma + B)(C Sigma + D)^-1`` (the Hamiltonian form of the
    edge's composed EKF steps); it is applied as ``X = N M^-1`` with ``N = A Sigma + B``,
    ``M = C Sigma + D``, i.e. ``X^T = solve(M^T, N^T)``, then symmetrised.
    """

    source: int
    target: int
    length: float
    duration: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        if self.source == self.target:
            raise PlannerError(f"edge {self.source}->{self.target}: a self-loop is not an edge")
        if not (math.isfinite(self.length) and self.length > 0):
            raise PlannerError(f"edge {self.source}->{self.target}: length must be > 0, got {self.length}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise PlannerError(f"edge {self.source}->{self.target}: duration must be > 0, got {self.duration}")
        for name in "ABCD":
            object.__setattr__(self, name, _sym3(getattr(self, name), f"edge {self.source}->{self.target}: {name}"))
        for name in "ABCD":
            getattr(self, name).setflags(write=False)

    @classmethod
    def from_hamiltonian(cls, source: int, target: int, length: float, duration: float,
                         M: Any) -> "EdgeTransition":
        """From a 6x6 matrix [[A, B], [C, D]]."""
        m = np.asarray(M, dtype=float)
        if m.shape != (6, 6):
            raise PlannerError(f"edge {source}->{target}: Hamiltonian map must be 6x6, got shape {m.shape}")
        return cls(source, target, length, duration, m[:3, :3], m[:3, 3:], m[3:, :3], m[3:, 3:])

    def apply(self, sigma: np.ndarray) -> np.ndarray:
        """The covariance after the edge, starting from ``sigma`` (3x3, PSD)."""
        N = self.A @ sigma + self.B
        M = self.C @ sigma + self.D
        X = np.linalg.solve(M.T, N.T).T
        return 0.5 * (X + X.T)

    def floor(self) -> np.ndarray:
        """``map(0) = B D^-1``: by monotonicity no covariance after this edge is smaller."""
        X = np.linalg.solve(self.D.T, self.B.T).T
        return 0.5 * (X + X.T)


# --------------------------------------------------------------------------- problem and result


@dataclass(frozen=True, eq=False)
class ExactProblem:
    """Everything the search needs, in node indices (no scenario, no geometry).

    ``trace`` maps a covariance to the scalar that the metric and eta read (by default the full
    trace; the compiler's definition is passed by :func:`exact_plan`).  It must be monotone in the
    PSD order (any trace of a principal sub-block is).
    """

    node_names: tuple[str, ...]
    start: int
    goal: int
    sigma0: np.ndarray
    transitions: tuple[EdgeTransition, ...]
    trace_weight: float
    horizon: float
    battery: "Battery | None" = None
    eta: float | None = None
    trace: Callable[[np.ndarray], float] = field(default=lambda s: float(np.trace(s)))

    def __post_init__(self) -> None:
        n = len(self.node_names)
        if n < 2:
            raise PlannerError(f"the roadmap needs at least 2 nodes, got {n}")
        if not (0 <= self.start < n and 0 <= self.goal < n) or self.start == self.goal:
            raise PlannerError(f"start {self.start} and goal {self.goal} must be distinct node indices < {n}")
        s = _sym3(self.sigma0, "sigma0")
        if not np.allclose(s, s.T, atol=1e-12) or np.linalg.eigvalsh(s).min() < -1e-12:
            raise PlannerError(f"sigma0 must be symmetric positive semi-definite, got {s.tolist()}")
        object.__setattr__(self, "sigma0", s)
        for t in self.transitions:
            if not (0 <= t.source < n and 0 <= t.target < n):
                raise PlannerError(f"edge {t.source}->{t.target}: node index out of range (n = {n})")
        if not (math.isfinite(self.trace_weight) and self.trace_weight >= 0):
            raise PlannerError(f"trace_weight must be >= 0, got {self.trace_weight}")
        if not self.horizon > 0:
            raise PlannerError(f"horizon must be > 0, got {self.horizon}")
        if self.eta is not None and not self.eta > 0:
            raise PlannerError(f"eta must be > 0, got {self.eta}")


@dataclass(frozen=True, eq=False)
class ExactResult:
    """The optimal plan, or the proof that none exists.

    ``plan`` is a :class:`~tmpgen.plan.Plan` of ``goto_waypoint`` steps (times = cumulative edge
    durations); ``cost`` = ``distance + trace_weight * trace``; ``time`` the plan's duration and
    ``charge`` the battery at the goal (``None`` without a battery); ``path`` the waypoint names;
    ``expanded``/``generated`` count labels; ``seconds`` is the wall time of the search (for
    reports only).  ``reason`` says why no plan exists (``None`` when solved).
    """

    status: Status
    plan: Plan | None
    cost: float | None
    trace: float | None
    distance: float | None
    time: float | None
    charge: float | None
    path: tuple[str, ...]
    sigma: np.ndarray | None
    expanded: int
    generated: int
    seconds: float
    reason: str | None = None

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED_OPTIMALLY


# --------------------------------------------------------------------------- the search


@dataclass(eq=False)
class _Label:
    node: int
    dist: float
    time: float
    charge: float
    sigma: np.ndarray
    diag: np.ndarray
    parent: "_Label | None"
    edge: EdgeTransition | None
    alive: bool = True


def _dijkstra_to(goal: int, n: int, transitions: Sequence[EdgeTransition],
                 weight: Callable[[EdgeTransition], float]) -> list[float]:
    """Shortest ``weight`` from every node to ``goal`` (Dijkstra on the reversed edges)."""
    into: list[list[EdgeTransition]] = [[] for _ in range(n)]
    for t in transitions:
        into[t.target].append(t)
    dist = [math.inf] * n
    dist[goal] = 0.0
    heap = [(0.0, goal)]
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        for t in into[v]:
            nd = d + weight(t)
            if nd < dist[t.source]:
                dist[t.source] = nd
                heapq.heappush(heap, (nd, t.source))
    return dist


def _dominates(a: _Label, b: _Label) -> bool:
    """a dominates b: no worse in distance, time, charge, and Sigma_b - Sigma_a >= 0 (PSD)."""
    if a.dist > b.dist or a.time > b.time or a.charge < b.charge:
        return False
    if np.any(a.diag > b.diag + _PSD_TOL):
        return False
    return bool(np.linalg.eigvalsh(b.sigma - a.sigma)[0] >= -_PSD_TOL)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


class _Search:
    """One A* run over labels (state kept here, not in module globals)."""

    def __init__(self, p: ExactProblem, max_labels: int | None, deadline: float | None):
        self.p = p
        self.max_labels = max_labels
        self.deadline = deadline
        n = len(p.node_names)
        self.out: list[list[EdgeTransition]] = [[] for _ in range(n)]
        for t in sorted(p.transitions, key=lambda t: (t.source, t.target)):
            self.out[t.source].append(t)
        self.h_dist = _dijkstra_to(p.goal, n, p.transitions, lambda t: t.length)
        self.h_time = _dijkstra_to(p.goal, n, p.transitions, lambda t: t.duration)
        into_goal = [t for t in p.transitions if t.target == p.goal]
        lb = min((p.trace(t.floor()) for t in into_goal), default=0.0)
        self.trace_lb = max(0.0, lb * (1.0 - _LB_MARGIN) - 1e-15)
        self.labels: list[list[_Label]] = [[] for _ in range(n)]
        self.charge0 = p.battery.charge if p.battery is not None else math.inf
        self.expanded = 0
        self.generated = 0
        self.best_goal_trace = math.inf  # smallest trace of a goal label within horizon and battery

    # .................................................................. feasibility

    def _charge_after(self, charge: float, dt: float) -> float:
        b = self.p.battery
        return math.inf if b is None else b.charge_after(charge, dt)

    def _can_finish(self, node: int, t: float, charge: float) -> bool:
        """Can a label at ``node`` still reach the goal within the horizon and the battery?"""
        rest = self.h_time[node]
        if not math.isfinite(rest) or t + rest > self.p.horizon:
            return False
        b = self.p.battery
        return b is None or self._charge_after(charge, rest) >= b.threshold

    def _insert(self, lab: _Label) -> bool:
        """Add ``lab`` to its node's Pareto set unless dominated; kill the labels it dominates."""
        bucket = self.labels[lab.node]
        for other in bucket:
            if _dominates(other, lab):
                return False
        keep = []
        for other in bucket:
            if _dominates(lab, other):
                other.alive = False
            else:
                keep.append(other)
        keep.append(lab)
        self.labels[lab.node] = keep
        return True

    # .................................................................. main loop

    def run(self) -> tuple[_Label | None, float | None]:
        p = self.p
        w = p.trace_weight
        root = _Label(p.start, 0.0, 0.0, self.charge0, p.sigma0, np.diag(p.sigma0).copy(), None, None)
        heap: list[tuple[float, int, int, _Label]] = []
        seq = 0
        best_terminal = math.inf
        if self._can_finish(p.start, 0.0, self.charge0):
            self._insert(root)
            heapq.heappush(heap, (self.h_dist[p.start] + w * self.trace_lb, 1, seq, root))
        while heap:
            f, kind, _, lab = heapq.heappop(heap)
            if kind == 0:  # terminal entry: the cheapest complete plan, all open f are >= its cost
                return lab, f
            if not lab.alive:
                continue
            self.expanded += 1
            if self.deadline is not None and self.expanded % 256 == 0 and _time.perf_counter() > self.deadline:
                raise PlannerError(f"tmpgen-exact: timeout after {self.expanded} labels expanded")
            if lab.node == p.goal:
                tr = p.trace(lab.sigma)
                self.best_goal_trace = min(self.best_goal_trace, tr)
                if p.eta is None or tr < p.eta:
                    final = lab.dist + w * tr
                    if final < best_terminal:
                        best_terminal = final
                        seq += 1
                        heapq.heappush(heap, (final, 0, seq, lab))
            for t in self.out[lab.node]:
                nt = lab.time + t.duration
                nc = self._charge_after(lab.charge, t.duration)
                if not self._can_finish(t.target, nt, nc):
                    continue
                nd = lab.dist + t.length
                nf = nd + self.h_dist[t.target] + w * self.trace_lb
                if nf >= best_terminal:
                    continue
                s = t.apply(lab.sigma)
                child = _Label(t.target, nd, nt, nc, s, np.diag(s).copy(), lab, t)
                self.generated += 1
                if self.max_labels is not None and self.generated > self.max_labels:
                    raise PlannerError(f"tmpgen-exact: more than {self.max_labels} labels generated")
                if self._insert(child):
                    seq += 1
                    heapq.heappush(heap, (nf, 1, seq, child))
        return None, None

    # .................................................................. explanations

    def reason(self) -> str:
        p = self.p
        names = p.node_names
        s, g = names[p.start], names[p.goal]
        shortest = self.h_time[p.start]
        if not math.isfinite(shortest):
            return f"goal {g} is not reachable from {s} on the roadmap"
        if shortest > p.horizon:
            return (f"no roadmap path within the horizon T = {_fmt(p.horizon)}: the shortest path "
                    f"{s} -> {g} takes {_fmt(shortest)} time units")
        b = p.battery
        if b is not None and b.charge_after(b.charge, shortest) < b.threshold:
            return (f"no roadmap path within the battery's {_fmt(b.time_to_threshold())} time units "
                    f"(charge {_fmt(b.charge)} -> threshold {_fmt(b.threshold)}); the shortest path "
                    f"{s} -> {g} takes {_fmt(shortest)}")
        if p.eta is not None and math.isfinite(self.best_goal_trace):
            return (f"best reachable goal trace {_fmt(self.best_goal_trace)} >= eta {_fmt(p.eta)} "
                    f"(every path within the horizon and the battery)")
        return f"no plan from {s} to {g} within the horizon and the battery"  # pragma: no cover


def plan_of_path(edges: Sequence[EdgeTransition], node_names: Sequence[str], *, timed: bool = True) -> Plan:
    """The plan of an edge sequence: one ``goto_waypoint from to`` per edge.

    Timed plans start each action when the previous edge ends (cumulative durations, summed in
    order, the same float arithmetic the search used); sequential plans use the step index.
    """
    steps = []
    t = 0.0
    for i, e in enumerate(edges):
        steps.append(PlanStep(t if timed else float(i), ACTION, (node_names[e.source], node_names[e.target])))
        t += e.duration
    return Plan(tuple(steps), timed=timed)


def search(problem: ExactProblem, *, timed: bool = True, max_labels: int | None = None,
           timeout: float | None = None) -> ExactResult:
    """Run the exact search on an :class:`ExactProblem`.

    ``max_labels``/``timeout`` [s] only guard against runaway searches: exceeding them raises
    :class:`~tmpgen.errors.PlannerError` (never a wrong 'unsolvable').
    """
    t0 = _time.perf_counter()
    run = _Search(problem, max_labels, None if timeout is None else t0 + timeout)
    lab, cost = run.run()
    seconds = _time.perf_counter() - t0
    if lab is None:
        return ExactResult(Status.UNSOLVABLE_PROVEN, None, None, None, None, None, None, (), None,
                           run.expanded, run.generated, seconds, run.reason())
    edges: list[EdgeTransition] = []
    node = lab
    while node.edge is not None:
        edges.append(node.edge)
        node = node.parent  # type: ignore[assignment]
    edges.reverse()
    names = problem.node_names
    path = tuple([names[problem.start], *(names[e.target] for e in edges)])
    return ExactResult(
        Status.SOLVED_OPTIMALLY, plan_of_path(edges, names, timed=timed), cost, problem.trace(lab.sigma),
        lab.dist, lab.time, None if problem.battery is None else lab.charge, path, lab.sigma.copy(),
        run.expanded, run.generated, seconds, None)
