"""ENHSP on the paper's cost: guided greedy search under a tightening cost bound (anytime), and
the distance / trace trade-off front it finds.

ENHSP cannot minimise ``J = dist + w tr(Sigma_g)`` itself (it crashes on a ``:metric`` that reads
a covariance fluent, docs/solve.md), but it accepts ``J < J_b`` as a linear goal condition.  So
:func:`anytime_solve` runs greedy search (:data:`tmpgen.compiler.params.ANYTIME`) on the guided
ground task (:func:`tmpgen.planners.guide.guided_task`: dead edges left out, per-edge and
per-node finish bounds as preconditions) and bisects the cost:

* ``lo`` starts at the guide's lower bound of every plan's cost (the least ``len + rest + w lbt``
  over the start's edges; ``inf``: no plan exists, no ENHSP run);
* round 1, optimistic: ``J < lo (1 + gap)``.  A plan closes the gap at once; "unsolvable" raises
  ``lo`` to that bound.  With ``known``, the cost of a plan tmpgen's exact pre-check found
  (``tmpgen.solve``), round 1 demands ``J < known (1 + gap)`` instead (a task with a plan), and a
  plan within ``gap`` of ``known`` ends the loop;
* round 2 (only without a plan): no bound.  No plan (proven) means no plan of the task exists
  (the guide only removes what no plan meeting eta can use);
* then the interval ``[lo, J_best]``, ``J_best`` the least cost of a plan found, evaluated by
  tmpgen on the compiled numbers (:func:`tmpgen.planners.guide.path_cost`), not ENHSP's;
* each round demands ``J < J_b`` with ``J_b`` between them (:data:`ANYTIME` ``split``): a plan
  lowers ``J_best`` to its cost; ENHSP proving the bounded task unsolvable raises ``lo`` to
  ``J_b``, a sound certificate (every plan costs at least ``J_b``); a round that runs out of its
  time share raises the next ``J_b`` halfway to ``J_best`` (no certificate);
* until ``J_best - lo <= gap * J_best``, the time budget is spent, or :data:`ANYTIME`
  ``max_rounds``.  The result carries ``J_best``, ``lo`` and the rounds (bound, status, plan's
  distance and trace, time): ``(J_best - lo) / lo`` bounds the gap to the exact optimum whenever
  ``lo`` came from a proof.

:func:`anytime_front` repeats it for several trace weights ``w`` (weighted sums): each point is
the plan of least ``dist + w tr`` that ENHSP found; together they trace the distance / trace
trade-off (its convex hull), beside the exact front of
:func:`tmpgen.planners.exact.pareto_front`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import PlannerError
from ..compiler.grounding import GroundTask
from ..plan import GOTO
from .guide import Guide, compute_guide, guided_task, path_cost
from ..compiler.params import ANYTIME
from .status import Status

__all__ = ["Round", "AnytimeOutcome", "anytime_solve", "FrontPoint", "EnhspFront", "anytime_front", "RunOnce"]

#: ``run(task, params, timeout) -> SolveResult``: one ENHSP run on a ground task (tmpgen.solve's).
RunOnce = Callable[[GroundTask, Sequence[str], "float | None"], Any]


@dataclass(frozen=True, kw_only=True)
class Round:
    """One ENHSP run of the loop: the cost bound it demanded (None: none), its status and time,
    and the plan's distance, goal trace and cost (None without a plan)."""

    bound: float | None
    status: Status
    seconds: float
    actions: int
    distance: float | None = None
    trace: float | None = None
    cost: float | None = None
    expanded: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {"bound": self.bound, "status": self.status.value, "seconds": round(self.seconds, 3),
                "actions": self.actions, "distance": self.distance, "trace": self.trace, "cost": self.cost,
                "expanded": self.expanded}


@dataclass(frozen=True, kw_only=True)
class AnytimeOutcome:
    """The loop's result: ``result`` (the best plan's run, or the run that ended the search without
    a plan), the best ``cost`` (None: no plan), the certified ``lower`` bound of every plan's cost,
    whether the ``gap`` tolerance was met (``closed``), and the rounds."""

    result: Any
    cost: float | None
    lower: float
    closed: bool
    rounds: tuple[Round, ...]
    guide_seconds: float
    reason: str

    @property
    def gap(self) -> float | None:
        """``(cost - lower) / lower``: the proven bound of the relative gap to the optimum."""
        if self.cost is None or not self.lower > 0:
            return None
        return max(0.0, (self.cost - self.lower) / self.lower)


def _path(result: Any) -> list[tuple[str, str]]:
    return [tuple(s.args) for s in result.plan.steps if s.action == GOTO]  # type: ignore[misc]


def _start_lower(guide: Guide) -> float:
    """A lower bound of every plan's cost: the least over the start's edges of their ``len + rest +
    w lbt`` (any plan takes one of them first; ``blind_rest`` for a blind one, the plan being blind
    since the start), or the safe-finish bound of every plan's distance plus ``w`` times the
    start's trace bound."""
    p = guide.problem
    start = p.node_names[p.start]
    # the start is blind since the start: a telescoping first edge's finish is at least blind_rest
    firsts = [g.length + max(g.rest, g.blind_rest) + guide.trace_weight * g.trace_lb
              for (a, _), g in guide.edges.items() if a == start]
    if not firsts:
        return 0.0
    # a tour ending at g: its distance is at least the shortest walk through every visit (guide.tour_distance)
    return max(0.0, min(firsts), max(guide.start_distance, guide.tour_distance) + guide.trace_weight * guide.start_trace)


def _share(rest: float | None) -> float | None:
    """The time a bounded round may take of ``rest``."""
    if rest is None:
        return None
    return max(float(ANYTIME["min_round"]), rest * float(ANYTIME["round_share"]))


def anytime_solve(compiled: Any, run: RunOnce, *, timeout: float | None, guide: Guide | None = None,
                  params: Sequence[str] | None = None, gap: float | None = None,
                  model: Any = None, known: float | None = None) -> AnytimeOutcome:
    """The module docstring's loop on ``compiled`` (numeric flavour, covariance belief).

    ``run`` runs ENHSP once; ``params``/``gap`` default to :data:`ANYTIME`; ``guide``/``model``:
    a precomputed guide and the numbers model it belongs to (default: the task's).  ``known``: the
    cost of a plan known to exist (``tmpgen.solve``'s exact pre-check found it): round 1 demands
    ``J < max(lo, known) (1 + gap)``, a task with a plan, instead of the optimistic bound that
    ENHSP may spend its time proving unsolvable (detour_lanes at m = 200: 28 s), and the loop
    stops once ENHSP's plan costs at most ``known (1 + gap)`` (its proven gap stays what ``lo``
    gives: ``known`` is a plan's cost, not a bound of the optimum's)."""
    t0 = time.monotonic()
    deadline = None if timeout is None else t0 + timeout
    model = compiled.model if model is None else model
    guide = compute_guide(compiled) if guide is None else guide
    plist = tuple(ANYTIME["params"] if params is None else params)
    tol = float(ANYTIME["gap"] if gap is None else gap)
    split = float(ANYTIME["split"])
    rounds: list[Round] = []

    def left() -> float | None:
        return None if deadline is None else deadline - time.monotonic()

    def one(bound: float | None, share: float | None) -> tuple[Any, Round]:
        task, kept = guided_task(model, guide, j_bound=bound, grid=float(ANYTIME["cap_grid"]))
        t = time.monotonic()
        res = run(task, plist, share)
        dist = trace = cost = None
        if res.status is Status.SOLVED and res.plan is not None:
            dist, trace = path_cost(guide, _path(res))
            cost = dist + guide.trace_weight * trace
        r = Round(bound=bound, status=res.status, seconds=time.monotonic() - t, actions=kept, distance=dist,
                  trace=trace, cost=cost, expanded=res.stats.get("expanded"))
        rounds.append(r)
        return res, r

    lower = _start_lower(guide)
    if not math.isfinite(lower):  # no first edge can finish below eta: no plan exists
        return AnytimeOutcome(result=None, cost=None, lower=lower, closed=True, rounds=(),
                              guide_seconds=guide.seconds, reason="no edge from the start can finish below eta")
    best: Any = None
    best_cost = math.inf
    # round 1, optimistic: a plan within the tolerance of the lower bound (or of the known plan's cost) ends it
    rest = left()
    first = max(lower, known) if known is not None and math.isfinite(known) else lower
    res, r = one(first * (1.0 + tol) if first > 0 else None,
                 # at least min_round (ENHSP's start-up) when the budget has it; never past the budget (what
                 # the guide took may have spent it: then ENHSP gets 10 ms and says "timeout" as ever)
                 None if rest is None else max(0.01, min(rest, max(float(ANYTIME["min_round"]),
                                                                    rest * float(ANYTIME["first_share"])))))
    if r.cost is not None:
        best, best_cost = res, r.cost
    elif res.status is Status.UNSOLVABLE and r.bound is not None:
        lower = r.bound
    elif r.bound is None or res.status not in (Status.TIMEOUT, Status.MEMORY):
        return AnytimeOutcome(result=res, cost=None, lower=lower, closed=res.status is Status.UNSOLVABLE,
                              rounds=tuple(rounds), guide_seconds=guide.seconds, reason=res.status.value)
    if best is None:  # round 2: no bound; no plan (proven) means none exists
        rest = left()
        if rest is not None and rest <= float(ANYTIME["min_round"]):  # round 1 overran the budget
            return AnytimeOutcome(result=res, cost=None, lower=lower, closed=False, rounds=tuple(rounds),
                                  guide_seconds=guide.seconds, reason="time budget spent")
        res, r = one(None, rest)
        if r.cost is None:
            return AnytimeOutcome(result=res, cost=None, lower=lower, closed=res.status is Status.UNSOLVABLE,
                                  rounds=tuple(rounds), guide_seconds=guide.seconds,
                                  reason="no plan" if res.status is Status.UNSOLVABLE else res.status.value)
        best, best_cost = res, r.cost
    reason = ""
    bump = 0.0  # after a round without an answer, ask for less
    while True:
        if best_cost - lower <= tol * best_cost:
            reason = f"gap closed ({100 * tol:g} %)"
            break
        if known is not None and best_cost <= known * (1.0 + tol):
            reason = f"within {100 * tol:g} % of the exact pre-check's plan ({known:.6g})"
            break
        if len(rounds) >= int(ANYTIME["max_rounds"]):
            reason = f"{len(rounds)} rounds"
            break
        rest = left()
        if rest is not None and rest <= float(ANYTIME["min_round"]):
            reason = "time budget spent"
            break
        frac = split + (1.0 - split) * bump
        bound = lower + frac * (best_cost - lower)
        bound = min(bound, best_cost * (1.0 - 0.5 * tol))  # at least half the tolerance lower
        res, r = one(bound, _share(rest))
        if r.cost is not None and r.cost < best_cost:
            best, best_cost, bump = res, r.cost, 0.0
        elif res.status is Status.UNSOLVABLE:
            lower, bump = max(lower, bound), 0.0
        elif res.status in (Status.TIMEOUT, Status.MEMORY) or r.cost is not None:
            bump = 0.5 + 0.5 * bump  # no answer in its share (or no improvement): a looser bound next
            if bump > 0.9:
                reason = "rounds without an answer"
                break
        else:  # a crash or bad output: stop with what we have
            reason = f"round {len(rounds)}: {res.status.value}: {res.message}"
            break
    return AnytimeOutcome(result=best, cost=best_cost, lower=lower, closed=best_cost - lower <= tol * best_cost,
                          rounds=tuple(rounds), guide_seconds=guide.seconds, reason=reason)


# --------------------------------------------------------------------------- the front


@dataclass(frozen=True)
class FrontPoint:
    """A plan ENHSP found: its distance, goal trace and the trace weight ``w`` it minimised."""

    distance: float
    trace: float
    weight: float
    path: tuple[tuple[str, str], ...] = field(repr=False)

    def cost(self, trace_weight: float) -> float:
        return self.distance + trace_weight * self.trace


@dataclass(frozen=True)
class EnhspFront:
    """ENHSP's distance / trace points (by increasing distance, each not dominated by another),
    whether the last eta was proven unreachable (``complete``), and the time."""

    points: tuple[FrontPoint, ...]
    complete: bool
    searches: int
    seconds: float

    def best(self, trace_weight: float) -> FrontPoint | None:
        return min(self.points, key=lambda q: (q.cost(trace_weight), q.distance), default=None)


def anytime_front(compiled: Any, run: RunOnce, *, timeout: float | None, weights: Sequence[float] | None = None,
                  params: Sequence[str] | None = None, gap: float | None = None) -> EnhspFront:
    """ENHSP's trade-off curve by weighted sums: for each ``w`` of ``weights`` (default
    :data:`ANYTIME` ``front_weights``) :func:`anytime_solve` on the cost ``dist + w tr`` (the task's
    eta still bounds the trace), each with an equal share of the time left; the points found, the
    dominated ones dropped.  (Weighted sums reach the points on the front's convex hull; every
    point is a plan ENHSP found, evaluated on the compiled numbers.)  ``complete`` is True when
    every weight's loop closed its gap."""
    t0 = time.monotonic()
    deadline = None if timeout is None else t0 + timeout
    ws = tuple(float(w) for w in (ANYTIME["front_weights"] if weights is None else weights))
    if not ws or any(not (math.isfinite(w) and w >= 0) for w in ws):
        raise PlannerError(f"front weights must be finite numbers >= 0, got {ws}")
    points: list[FrontPoint] = []
    searches = 0
    closed = True
    for i, w in enumerate(ws):
        rest = None if deadline is None else deadline - time.monotonic()
        if rest is not None and rest <= float(ANYTIME["min_round"]):
            closed = False
            break
        share = None if rest is None else rest / (len(ws) - i)
        guide = compute_guide(compiled, trace_weight=w)
        out = anytime_solve(compiled, run, timeout=share, guide=guide, params=params, gap=gap)
        searches += len(out.rounds)
        closed = closed and out.closed
        if out.cost is None:
            continue
        dist, tr = path_cost(guide, _path(out.result))
        points.append(FrontPoint(dist, tr, w, tuple(_path(out.result))))
    kept: list[FrontPoint] = []
    for q in sorted(points, key=lambda q: (q.distance, q.trace)):
        if not kept or q.trace < kept[-1].trace:
            kept.append(q)
    return EnhspFront(tuple(kept), closed, searches, time.monotonic() - t0)


def rounds_json(rounds: Sequence[Round]) -> list[Mapping[str, Any]]:
    return [r.to_json() for r in rounds]
