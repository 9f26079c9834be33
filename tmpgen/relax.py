"""When the chance constraint leaves no plan: the largest confidence that has one (issue 25, point 3).

A user whose task ends in "no safe plan on this roadmap" needs to know how far it is from one.
:func:`largest_confidence` answers with the largest ``k`` (the chance constraint's ellipse size)
for which the roadmap has a plan, found by the exact planner on the same roadmap and belief
tables, and that plan -- which is *not* safe at the requested ``k`` and is never returned as a
success: ``tmpgen solve`` writes it apart (``relaxed/plan.pddl``) and says so.

Method: the distance / goal-trace Pareto front of the task *without* the chance constraint (the
exact planner, fast there: no rows), at most :data:`FRONT_POINTS` plans, each within eta, the
horizon and the battery; for each plan the validator's own margin along its checkpoints,
``min_j c_j / sqrt(lambda_max(P_j))`` (``c_j`` the mean's distance to the unsafe set): the plan's
``k``-sigma ellipses lie in the safe space for every ``k`` up to it (the ellipse lies in the disc
of radius ``k sqrt(lambda_max)``).  The answer is the plan with the largest margin: a *lower
bound* of the largest feasible ``k`` (another route might do better), with a plan that the
validator passes at that ``k``.  No plan without the constraint: the constraint is not the cause,
and there is nothing to relax.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import PlannerError, ScenarioError

if TYPE_CHECKING:
    from .compiler.compiler import Compiled
    from .plan import Plan

__all__ = ["Bottleneck", "Relaxed", "largest_confidence", "FRONT_POINTS"]

#: Plans of the unconstrained front whose margins are compared.
FRONT_POINTS: int = 12


@dataclass(frozen=True, kw_only=True)
class Bottleneck:
    """Where the relaxed plan's margin is smallest (:class:`tmpgen.check.validate.MarginProfile`):
    the mean position ``x``, ``y``, its ``clearance`` to the walls beyond the robot's radius, the
    ``sigma_reached`` there (``sqrt(lambda_max)`` of the position covariance, the exact EKF) and the
    ``sigma_needed`` by the requested ``k`` (``clearance / k``: the k-sigma disc fits the clearance)."""

    x: float
    y: float
    clearance: float
    sigma_reached: float
    sigma_needed: float

    def text(self, k: float) -> str:
        return (f"the bottleneck is at ({self.x:.2f}, {self.y:.2f}): {self.clearance:.2f} m of clearance needs "
                f"sigma <= {self.sigma_needed:.3f} m at k = {k:g}, the best route reaches sigma {self.sigma_reached:.3f} m there")

    def to_json(self) -> dict[str, float]:
        return {"x": self.x, "y": self.y, "clearance": self.clearance, "sigma_reached": self.sigma_reached,
                "sigma_needed": self.sigma_needed}


@dataclass(frozen=True, kw_only=True)
class Relaxed:
    """The answer of :func:`largest_confidence`: ``k_sigma`` the largest ellipse size found with a
    plan (a lower bound of the largest feasible one), ``plan`` that plan (waypoint path ``path``,
    cost ``cost``, goal trace ``trace``), ``compared`` plans of the front, ``seconds`` spent,
    ``bottleneck`` where that plan's margin is smallest."""

    k_sigma: float
    k_requested: float
    compared: int
    plan: "Plan"
    path: tuple[str, ...]
    cost: float
    trace: float
    seconds: float
    bottleneck: Bottleneck

    def note(self, where: str) -> str:
        """The line a user reads: what was found, where it was written, and that it is not safe."""
        return (f"the best confidence found on this roadmap is k = {self.k_sigma:.3g} (requested "
                f"{self.k_requested:g}; the largest margin of {self.compared} plans without the chance constraint): "
                f"{len(self.path) - 1} edges, J {self.cost:.6g}, goal trace {self.trace:.4g}, written to {where} -- NOT "
                f"safe at {self.k_requested:g} sigma, not a solution")

    def to_json(self) -> dict[str, Any]:
        return {"k_sigma": self.k_sigma, "k_requested": self.k_requested, "compared": self.compared,
                "path": list(self.path), "cost": self.cost, "trace": self.trace, "seconds": round(self.seconds, 3),
                "bottleneck": self.bottleneck.to_json(), "safe": False}


def largest_confidence(compiled: "Compiled", *, timeout: float = 20.0) -> Relaxed | None:
    """The plan of the task without the chance constraint whose ellipses keep the largest margin
    (module docstring), or None (no chance constraint, no plan without it either, or none within
    ``timeout`` seconds)."""
    from .belief.belief import edge_beliefs
    from .planners.exact import exact_front
    from .check.validate import margin_profile

    model = compiled.model
    if not model.chance or model.k_sigma is None or model.options.belief != "covariance":
        return None
    t0 = time.monotonic()
    sc, rm, world = compiled.scenario, compiled.roadmap, compiled.world
    try:
        tables = edge_beliefs(sc, rm, world, sc.planning.delta_trans)
        front = exact_front(sc, rm, world=world, tables=tables, timed=model.options.flavour == "pddl+",
                            max_points=FRONT_POINTS, timeout=max(0.1, timeout - (time.monotonic() - t0)))
    except (PlannerError, ScenarioError):
        return None
    if not front.points:
        return None
    w = float(model.options.trace_weight)
    scored = [(margin_profile(sc, rm, world, [rm.index[n] for n in p.path]), p) for p in front.points]
    prof, best = max(scored, key=lambda mp: (float(mp[0].margin.min()), -mp[1].cost(w)))
    j, k_req = prof.worst, float(model.k_sigma)
    neck = Bottleneck(x=float(prof.xy[j, 0]), y=float(prof.xy[j, 1]), clearance=float(prof.clearance[j]),
                      sigma_reached=float(prof.sigma[j]), sigma_needed=float(prof.clearance[j]) / k_req)
    return Relaxed(k_sigma=float(prof.margin.min()), k_requested=k_req, compared=len(scored), plan=best.plan,
                   path=tuple(best.path), cost=float(best.cost(w)), trace=float(best.trace),
                   seconds=time.monotonic() - t0, bottleneck=neck)
