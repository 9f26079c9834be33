"""The exact distance / goal-trace Pareto front, by the epsilon-constraint method over :func:`.astar.search`."""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, replace


from ...errors import PlannerError
from ...plan import Plan
from .astar import search
from .problem import ExactProblem, SearchLimit


@dataclass(frozen=True, eq=False)
class FrontPoint:
    """One point of the distance / goal-trace Pareto front: a plan no other plan beats on both."""

    distance: float
    trace: float
    time: float
    path: tuple[str, ...]
    plan: Plan

    def cost(self, trace_weight: float) -> float:
        """The paper's cost ``distance + trace_weight * trace`` of this plan."""
        return self.distance + trace_weight * self.trace


@dataclass(frozen=True, eq=False)
class Front:
    """The front, by increasing distance (decreasing trace).  ``complete``: every plan is weakly
    dominated by a point (the last search proved that no plan has a smaller trace); False when
    ``max_points`` or ``timeout`` cut it short.  ``seconds``: the wall time of all the searches."""

    points: tuple[FrontPoint, ...]
    complete: bool
    searches: int
    seconds: float

    def best(self, trace_weight: float) -> FrontPoint | None:
        """The point of least ``distance + trace_weight * trace``: the exact optimum of that cost
        when the front is complete (the optimum of a monotone cost lies on the front)."""
        return min(self.points, key=lambda q: (q.cost(trace_weight), q.distance), default=None)


def pareto_front(problem: ExactProblem, *, timed: bool = True, max_points: int = 64,
                 timeout: float | None = None, epsilon: float = 0.0) -> Front:
    """The exact distance / goal-trace Pareto front of ``problem``'s plans (within its horizon,
    battery, chance rows and, if set, ``tr < eta``), by the epsilon-constraint method.

    Search ``k`` (``trace_weight`` 0) finds the shortest plan with trace below ``eta_k``
    (``eta_0`` the problem's eta, or none), then ``eta_{k+1}`` = its trace, until no plan is left.
    Every plan ``(d, t)`` is weakly dominated by a point: take the first ``k`` with ``t_k <= t``;
    the plan met ``t < t_{k-1}``, so ``d_k <= d``.  Points another point dominates (equal
    distances) are dropped.  ``epsilon`` as in :func:`search` (each point's distance is then within
    that bound)."""
    if max_points < 1:
        raise PlannerError(f"max_points must be >= 1, got {max_points}")
    t0 = _time.perf_counter()
    eta = problem.eta
    points: list[FrontPoint] = []
    searches = 0
    complete = False
    while len(points) < max_points:
        left = None if timeout is None else timeout - (_time.perf_counter() - t0)
        if left is not None and left <= 0:
            break
        try:
            r = search(replace(problem, trace_weight=0.0, eta=eta), timed=timed, timeout=left, epsilon=epsilon)
        except SearchLimit:
            break
        searches += 1
        if not r.solved:
            complete = True
            break
        assert r.trace is not None and r.distance is not None and r.time is not None and r.plan is not None
        if points and r.distance <= points[-1].distance:
            points.pop()  # same distance, smaller trace: the earlier point is dominated
        points.append(FrontPoint(r.distance, r.trace, r.time, r.path, r.plan))
        eta = r.trace
    return Front(tuple(points), complete, searches, _time.perf_counter() - t0)
