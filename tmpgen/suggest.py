"""When no safe plan exists on the roadmap: landmarks that would make one, verified by the planner.

"No safe plan" after the chance constraint usually means that the belief arrives at a narrow
passage too uncertain for its k-sigma ellipse to fit.  The remedy a robotics user has is a
landmark (a beacon, a fiducial on the door frame) that the robot measures before the passage.
:func:`suggest_landmarks` places such landmarks greedily and proves the result with the planner:

1. the **safe part** of the roadmap: the poses a concrete belief reaches over compiled edges whose
   chance rows it meets (:func:`tmpgen.check.precheck.safe_beliefs`, the numbers of the PDDL);
2. the **frontier edge**: of the roadmap edges out of the safe part, the one whose target is nearest
   to the goal through the free space (the order of the pre-check's bottlenecks);
3. where it fails: the validator's k-sigma ellipses along that edge driven from the safe belief
   (:func:`tmpgen.check.precheck.exact_leaves`), the first checkpoint whose ellipse leaves the safe
   space (the edge's midpoint when every ellipse fits and the linear rows refuse it);
4. a landmark on the wall nearest to that point, :data:`INSET` metres into the free space (as real
   landmarks sit on walls and door frames; the scenario requires landmarks in the free space);
5. the task is compiled again on the **same roadmap** with the landmarks added (beliefs, chance
   rows, everything: :func:`tmpgen.compiler.compiler.compile`), and the loop repeats until the
   safe part holds the goal, or ``max_landmarks`` are placed, or the time budget ends.

When the safe part holds the goal, the exact planner solves the augmented task (the chance rows,
eta, horizon and battery: a safe plan, optimal on that roadmap) and the validator checks its plan
at the requested k (exact EKF, k-sigma ellipses, and the Monte Carlo execution check: the verdict
must be VALID, not FRAGILE).  ``verified`` is True only when both pass.

What it guarantees: with ``verified``, the scenario with exactly these landmarks added has a safe
plan on this roadmap (the plan is written).  What it does not: the placement is greedy, not the
fewest landmarks; a failure (``verified`` False) proves nothing about other placements.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from .errors import PlannerError, ScenarioError

if TYPE_CHECKING:
    from .compiler.compiler import Compiled
    from .plan import Plan

__all__ = ["Suggestion", "SuggestedLandmark", "suggest_landmarks", "INSET", "MAX_LANDMARKS"]

#: A suggested landmark's distance from the wall into the free space [m].
INSET: float = 0.05
#: Landmarks :func:`suggest_landmarks` places at most, unless told.
MAX_LANDMARKS: int = 6
#: Two suggestions closer than this [m] are one place (the loop stops rather than repeat itself).
SAME: float = 0.1
#: Name prefix of suggested landmarks (``beacon1``, ``beacon2``...; a taken name gets a suffix).
PREFIX: str = "beacon"


@dataclass(frozen=True, kw_only=True)
class SuggestedLandmark:
    """One suggested landmark: its ``name`` and position, and the frontier edge (``source`` ->
    ``target``) whose failure it answers, failing at ``fails_at`` (the validator's first leaving
    ellipse, or the edge's midpoint)."""

    name: str
    x: float
    y: float
    source: str
    target: str
    fails_at: tuple[float, float]

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "x": self.x, "y": self.y, "edge": [self.source, self.target],
                "fails_at": list(self.fails_at)}


@dataclass(frozen=True, kw_only=True)
class Suggestion:
    """The answer of :func:`suggest_landmarks`: the ``landmarks`` placed (in order), whether the
    augmented task's safe part holds the goal (``reaches``) and whether the exact planner's plan on
    it passes the validator at the requested k (``verified``), that ``plan`` with its cost ``cost``
    and goal trace ``trace`` (None when not verified), ``why`` not when not, and ``seconds``."""

    landmarks: tuple[SuggestedLandmark, ...]
    reaches: bool
    verified: bool
    plan: "Plan | None"
    cost: float | None
    trace: float | None
    k_sigma: float
    why: str
    seconds: float

    def text(self) -> str:
        """The clause a user reads after "no safe plan"."""
        where = ", ".join(f"({lm.x:.2f}, {lm.y:.2f})" for lm in self.landmarks)
        n = len(self.landmarks)
        what = f"{n} landmark{'s' if n != 1 else ''} at {where}"
        if self.verified:
            return (f"{what} would make it feasible on this roadmap (verified: the exact planner's plan, J {self.cost if self.cost is not None else math.nan:.4g}, "
                    f"VALID at k = {self.k_sigma:g})")
        return f"no placement of up to {n} landmarks was verified ({what} tried: {self.why})"

    def yaml(self) -> str:
        """The landmarks as scenario YAML list items, to paste under ``landmarks:``."""
        return "".join(f"  - {{name: {lm.name}, x: {lm.x:.3f}, y: {lm.y:.3f}}}\n" for lm in self.landmarks)

    def to_json(self) -> dict[str, Any]:
        return {"landmarks": [lm.to_json() for lm in self.landmarks], "reaches": self.reaches,
                "verified": self.verified, "cost": self.cost, "trace": self.trace, "k_sigma": self.k_sigma,
                "why": self.why, "seconds": round(self.seconds, 3)}


def wall_point(world: Any, at: tuple[float, float], inset: float = INSET) -> tuple[float, float] | None:
    """The point of the free space's boundary nearest to ``at``, moved ``inset`` metres towards
    ``at`` (into the free space); None when that point is not in the free space."""
    import shapely
    import shapely.ops

    p = shapely.Point(at)
    q = shapely.ops.nearest_points(world.free.boundary, p)[0]
    dx, dy = at[0] - q.x, at[1] - q.y
    d = math.hypot(dx, dy)
    if d < 1e-9:
        return None
    x, y = q.x + inset * dx / d, q.y + inset * dy / d
    return (x, y) if world.free.covers(shapely.Point(x, y)) else None


def _names(taken: set[str], count: int) -> list[str]:
    out: list[str] = []
    i = 1
    while len(out) < count:
        name = f"{PREFIX}{i}"
        if name not in taken:
            out.append(name)
        i += 1
    return out


def _frontier(compiled: "Compiled", safe: dict[str, Any]) -> SuggestedLandmark | None:
    """Step 2-4 of the module docstring on ``compiled`` (``name`` left empty), or None when no
    frontier edge has a wall point to offer."""
    from .check.precheck import Bottleneck, edges_out, goal_order, exact_leaves

    rm, world = compiled.roadmap, compiled.world
    k = float(compiled.model.k_sigma or 0.0)  # suggest_landmarks runs only with the chance constraint
    order = goal_order(rm, world)
    for a, b in sorted(edges_out(rm, safe), key=lambda st: (order(st[1]), st)):
        leaves = exact_leaves(compiled.scenario, rm, world, Bottleneck(a, b, math.nan, None), safe[a], k).leaves_at
        if leaves is None:
            pa, pb = rm.nodes[rm.index[a]].xy, rm.nodes[rm.index[b]].xy
            leaves = ((pa[0] + pb[0]) / 2, (pa[1] + pb[1]) / 2)
        spot = wall_point(world, leaves)
        if spot is not None:
            return SuggestedLandmark(name="", x=round(spot[0], 3), y=round(spot[1], 3), source=a, target=b,
                                     fails_at=(round(float(leaves[0]), 3), round(float(leaves[1]), 3)))
    return None


def _augmented(compiled: "Compiled", placed: list[SuggestedLandmark]) -> "Compiled":
    from .compiler.compiler import compile as compile_task
    from .scenario.types import Landmark

    sc = compiled.scenario
    extra = tuple(Landmark(lm.name, lm.x, lm.y) for lm in placed)  # type: ignore[arg-type]
    return compile_task(replace(sc, landmarks=sc.landmarks + extra), roadmap=compiled.roadmap,
                        options=compiled.options, world=compiled.world)


def _verify(compiled: "Compiled", timeout: float) -> tuple["Plan | None", float | None, float | None, str]:
    """The exact planner on ``compiled`` and the validator (its execution check included) on its plan."""
    from .check.validate import validate
    from .solve import solve

    res = solve(compiled, planner="exact", timeout=max(1.0, timeout), anytime=False)
    if res.plan is None:
        return None, None, None, f"the exact planner: {res.status.value}"
    verdict = validate(compiled, res.plan)
    if verdict.label != "VALID":
        return None, None, None, f"the validator's verdict on the plan is {verdict.label}: " + "; ".join(verdict.reasons)[:200]
    cost = res.stats.get("cost")  # the exact planner's distance + trace_weight * trace
    trace = None if res.trace_at_goal is None else float(res.trace_at_goal)
    return res.plan, None if cost is None else float(cost), trace, ""


def suggest_landmarks(compiled: "Compiled", *, max_landmarks: int = MAX_LANDMARKS,
                      timeout: float = 60.0) -> Suggestion | None:
    """Landmarks that make a safe plan exist on ``compiled``'s roadmap (module docstring), or None
    when the task has no chance constraint, or its safe part already holds the goal (then the
    constraint is not what stops the planner), or no frontier edge offers a wall point."""
    from .check.precheck import safe_beliefs

    model = compiled.model
    if not model.chance or model.k_sigma is None or max_landmarks < 1:
        return None
    t0 = time.monotonic()
    safe = safe_beliefs(model, compiled.roadmap)
    if model.goal in safe:
        return None
    taken = {str(lm.name) for lm in compiled.scenario.landmarks}
    names = _names(taken, max_landmarks)
    placed: list[SuggestedLandmark] = []
    current, why = compiled, ""
    try:
        while len(placed) < max_landmarks:
            nxt = _frontier(current, safe)
            if nxt is None:
                why = "no frontier edge has a wall point beside it"
                break
            if any(math.hypot(lm.x - nxt.x, lm.y - nxt.y) < SAME for lm in placed):
                why = f"the frontier did not move past ({nxt.x:.2f}, {nxt.y:.2f})"
                break
            nxt = replace(nxt, name=names[len(placed)])
            current = _augmented(compiled, [*placed, nxt])
            placed.append(nxt)
            safe = safe_beliefs(current.model, current.roadmap)
            if current.model.goal in safe:
                break
            if time.monotonic() - t0 > timeout:
                why = f"the {timeout:g} s budget ended"
                break
        else:
            why = f"the safe part still stops at {len(safe)} of {len(compiled.roadmap.nodes)} poses"
    except (PlannerError, ScenarioError) as exc:  # a placement the scenario refuses: say so, keep the rest
        why = f"a placement failed: {exc}"
    if not placed:
        return None
    reaches = current.model.goal in safe
    plan = cost = trace = None
    if reaches:
        plan, cost, trace, why = _verify(current, timeout - (time.monotonic() - t0))
    if plan is None and not why:
        why = "the safe part does not reach the goal"
    return Suggestion(landmarks=tuple(placed), reaches=reaches, verified=plan is not None, plan=plan, cost=cost,
                      trace=trace, k_sigma=float(model.k_sigma), why=why,
                      seconds=time.monotonic() - t0)
