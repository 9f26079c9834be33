"""Adaptive densification: more roadmap poses where the belief-safe search stops, within a budget.

With the collision chance constraint a roadmap can hold no safe route although the map has one:
its edges graze walls (a door crossed at an angle), or no pose lies where a landmark shrinks the
belief before a narrow passage.  :func:`densify_compiled` is what ``tmpgen solve --densify N``
runs before it gives up.  Each round:

1. the **safe part** of the roadmap: the poses a concrete belief reaches over compiled edges whose
   chance rows it meets (:func:`tmpgen.precheck.safe_beliefs`);
2. the **frontier**: the roadmap edges out of the safe part, nearest to the goal first (the
   dropped ones and those whose rows the safe belief fails), at most :data:`FRONTIER_EDGES`;
3. :func:`tmpgen.sampling.densify` adds up to ``ceil(budget / ROUNDS)`` poses (at least
   :data:`ROUND_MIN`): per frontier edge a pose near it with the largest wall clearance (the
   middle of a door, away from the wall the edge grazes), and poses in regions: a disc of
   ``connect_radius`` around the frontier edges' ends, and the visible disc (sensor range) of the
   landmark nearest to the frontier (a pose that measures it shrinks the belief before the passage);
4. the task is recompiled on the larger roadmap (beliefs, chance rows, dropped edges: the
   compile of :func:`tmpgen.compiler.compile`, nothing reused) and checked again.

It stops when the safe part holds the goal and the reach pre-check passes (a safe route exists
on the roadmap, up to the horizon: the planner decides), when the budget is spent, or when a
round adds no pose.  Existing poses keep their names and positions (the new ones are appended),
so a plan on the densified roadmap is a plan of the same scenario.  Deterministic: the round's
seed is derived from the scenario's planning seed and the round number.  Nothing happens unless
asked (budget 0): the bundled roadmaps are those of :func:`tmpgen.sampling.sample_roadmap`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import shapely

from .errors import PlannerError

__all__ = ["DensifyRound", "Densified", "densify_compiled", "ROUNDS", "ROUND_MIN", "FRONTIER_EDGES"]

#: The budget is spread over this many rounds (fewer when it is small).
ROUNDS = 4
#: Fewest poses one round adds (unless the budget left is smaller).
ROUND_MIN = 4
#: Frontier edges one round densifies around (nearest to the goal first).
FRONTIER_EDGES = 6


@dataclass(frozen=True)
class DensifyRound:
    """One round: the roadmap it checked (``poses``), what the check found, the poses it added."""

    poses: int
    reached: int  # poses the start reaches over the compiled edges
    safe: int  # poses a belief reaches meeting every chance row on its way
    goal_safe: bool
    nearest: str  # the safe pose nearest to the goal
    added: int
    seconds: float


@dataclass(frozen=True)
class Densified:
    """The result of :func:`densify_compiled`: the last compiled task and the rounds."""

    compiled: Any
    rounds: tuple[DensifyRound, ...]
    budget: int

    @property
    def added(self) -> int:
        return sum(r.added for r in self.rounds)

    @property
    def goal_safe(self) -> bool:
        return bool(self.rounds) and self.rounds[-1].goal_safe

    def summary(self) -> str:
        """One line: what densification did (appended to the solve message)."""
        if not self.rounds:
            return f"densify: budget {self.budget}, nothing to do"
        first, last = self.rounds[0], self.rounds[-1]
        state = ("a safe route to the goal exists on the roadmap" if last.goal_safe
                 else f"the goal is still not safely reached (the safe part: {last.safe} poses, nearest {last.nearest})")
        return (f"densify: {self.added} of {self.budget} poses added in {len(self.rounds) - 1} rounds "
                f"({first.poses} -> {last.poses} poses, safely reached {first.safe} -> {last.safe}); {state}")


def _frontier(compiled: Any, safe: dict[str, Any]) -> list[tuple[int, int]]:
    """Roadmap edges (node indices) out of the safe part, nearest to the goal first."""
    rm = compiled.roadmap
    gx, gy = rm.nodes[rm.goal].pose[:2]
    names = [nd.name for nd in rm.nodes]
    pairs = sorted({(e.source, e.target) for e in rm.edges if names[e.source] in safe and names[e.target] not in safe},
                   key=lambda p: (math.hypot(rm.nodes[p[1]].x - gx, rm.nodes[p[1]].y - gy), p))
    return pairs[:FRONTIER_EDGES]


def _regions(compiled: Any, world: Any, frontier: list[tuple[int, int]], safe: dict[str, Any]) -> list[Any]:
    """Discs around the frontier's ends (or around the safe pose nearest to the goal) and the
    visible disc of the landmark nearest to the first frontier edge."""
    from .precheck import nearest_to_goal

    rm, sc = compiled.roadmap, compiled.scenario
    r = float(sc.planning.sampler.connect_radius)
    if frontier:
        pts = [rm.nodes[i].xy for i, _ in frontier[:2]] + [rm.nodes[j].xy for _, j in frontier[:2]]
    else:
        pts = [rm.nodes[rm.index[nearest_to_goal(rm, safe)]].xy]
    regions = [shapely.Point(*p).buffer(0.5 * r) for p in pts]
    if sc.landmarks:
        fx, fy = pts[0]
        lm = min(sc.landmarks, key=lambda lm: (math.hypot(lm.x - fx, lm.y - fy), lm.name))
        regions.append(shapely.Point(lm.x, lm.y).buffer(float(sc.sensor.range)))
    return regions


def densify_compiled(compiled: Any, budget: int, *, world: Any = None) -> Densified:
    """Densify ``compiled``'s roadmap where the safe search stops (module docstring), at most
    ``budget`` poses; returns the last compiled task (``compiled`` itself when nothing was added)."""
    from .compiler import compile
    from .geometry import build_world
    from .precheck import nearest_to_goal, reach_precheck, safe_beliefs
    from .sampling import densify

    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 0:
        raise PlannerError(f"--densify: must be an integer >= 0 of poses, got {budget!r}")
    sc = compiled.scenario
    world = world if world is not None else build_world(sc.map, sc.robot.radius)
    path = (compiled.names.get("scenario") or {}).get("path")
    rounds: list[DensifyRound] = []
    left = budget
    per_round = max(ROUND_MIN, math.ceil(budget / ROUNDS))
    k = 0
    while True:
        t0 = time.perf_counter()
        check = reach_precheck(compiled.model, compiled.roadmap, world=world)
        safe = safe_beliefs(compiled.model, compiled.roadmap)
        goal_safe = compiled.model.goal in safe and check.feasible
        near = nearest_to_goal(compiled.roadmap, safe)
        if goal_safe or left <= 0:
            rounds.append(DensifyRound(len(compiled.roadmap.nodes), check.reached, len(safe), goal_safe, near, 0,
                                       time.perf_counter() - t0))
            break
        frontier = _frontier(compiled, safe)
        regions = _regions(compiled, world, frontier, safe)
        want = min(left, per_round)
        rm = densify(sc, compiled.roadmap, world, regions=regions, edges=frontier, budget=want,
                     seed=sc.planning.seed + 1000 * (k + 1))
        added = len(rm.nodes) - len(compiled.roadmap.nodes)
        rounds.append(DensifyRound(len(compiled.roadmap.nodes), check.reached, len(safe), goal_safe, near, added,
                                   time.perf_counter() - t0))
        if added == 0:
            break
        left -= added
        k += 1
        compiled = compile(sc, roadmap=rm, options=compiled.options, world=world, scenario_path=path)
    return Densified(compiled, tuple(rounds), budget)
