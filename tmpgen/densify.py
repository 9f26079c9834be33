"""Adaptive densification: more roadmap poses where the belief-safe search stops, within a budget.

With the collision chance constraint a roadmap can hold no safe route although the map has one:
its edges graze walls (a door crossed at an angle), or no pose lies where a landmark shrinks the
belief before a narrow passage.  :func:`densify_compiled` is what ``tmpgen solve --densify N``
runs before it gives up.  Each round:

1. the **safe part** of the roadmap: the poses a concrete belief reaches over compiled edges whose
   chance rows it meets (:func:`tmpgen.check.precheck.safe_beliefs`);
2. the **frontier**: the roadmap edges out of the safe part, nearest to the goal through the
   free space first (:func:`tmpgen.roadmap.sampling.geodesic_to`: a room's far corner is not "near" a goal
   behind its wall), the dropped ones and those whose rows the safe belief fails, at most
   :data:`FRONTIER_EDGES`;
3. :func:`tmpgen.roadmap.sampling.densify` adds up to ``ceil(budget / ROUNDS)`` poses (at least
   :data:`ROUND_MIN`), round robin over regions, then edges: poses on a straight lane through
   the narrowest place of the first :data:`LANES` frontier edges (:func:`passage_lane`: a door
   crossed with no turn), a disc of ``connect_radius / 2`` around the frontier edges' ends, the
   visible disc (sensor range) of the landmark nearest to the frontier (a pose that measures it
   shrinks the belief before the passage); per frontier edge a pose near it with the largest
   wall clearance (away from the wall the edge grazes);
4. the task is recompiled on the larger roadmap (beliefs, chance rows, dropped edges: the
   compile of :func:`tmpgen.compiler.compiler.compile`, nothing reused) and checked again.

It stops when the safe part holds the goal and the reach pre-check passes (a safe route exists
on the roadmap, up to the horizon: the planner decides), when the budget is spent, or when a
round adds no pose.  Existing poses keep their names and positions (the new ones are appended),
so a plan on the densified roadmap is a plan of the same scenario.  Deterministic: the round's
seed is derived from the scenario's planning seed and the round number.  ``tmpgen solve`` runs it by
default (:data:`tmpgen.arguments.DENSIFY_POSES` poses within :data:`tmpgen.arguments.DENSIFY_SECONDS`
seconds of rounds); only a roadmap with no safe route to the goal grows, so a task that has one
is solved on the roadmap :func:`tmpgen.roadmap.sampling.sample_roadmap` drew.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import shapely
import shapely.ops

from .errors import PlannerError

__all__ = ["DensifyRound", "Densified", "densify_compiled", "frontier_edges", "passage_lane", "ROUNDS", "ROUND_MIN", "FRONTIER_EDGES"]

#: The budget is spread over this many rounds (fewer when it is small).
ROUNDS = 4
#: Fewest poses one round adds (unless the budget left is smaller).
ROUND_MIN = 4
#: Frontier edges one round densifies around (nearest to the goal first).
FRONTIER_EDGES = 6
#: Frontier edges whose narrowest point gets a lane (nearest to the goal first).
LANES = 2
#: A frontier edge's narrowest point is a passage when its clearance is below this [m].
PASSAGE_CLEARANCE = 0.6
#: Lane poses: offsets [m] along the passage axis from its middle (0: the middle itself).
LANE_OFFSETS = (0.0, -0.5, 0.5, -1.0, 1.0, -1.5, 1.5)
#: Length [m] of the rays that find a passage's opposite side.
RAY = 3.0
#: Radius [m] of the small disc each lane pose is drawn in.
LANE_TOLERANCE = 0.05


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
    seconds: float | None = None  # the time budget, None: poses only
    out_of_time: bool = False  # the time budget ended the rounds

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
        cut = f", the {self.seconds:g} s budget ended" if self.out_of_time else ""
        return (f"densify: {self.added} of {self.budget} poses added in {len(self.rounds) - 1} rounds{cut} "
                f"({first.poses} -> {last.poses} poses, safely reached {first.safe} -> {last.safe}); {state}")


def frontier_edges(compiled: Any, safe: dict[str, Any], to_goal: Any = None) -> list[tuple[int, int]]:
    """Roadmap edges (node indices) out of the safe part, nearest to the goal first: by their
    target's distance to the goal through the free space (``to_goal``, a
    :func:`tmpgen.roadmap.sampling.geodesic_to` field; straight line when None), ties by the pair."""
    import numpy as np

    rm = compiled.roadmap
    names = [nd.name for nd in rm.nodes]
    pairs = sorted({(e.source, e.target) for e in rm.edges if names[e.source] in safe and names[e.target] not in safe})
    if not pairs:
        return []
    ends = np.array([rm.nodes[j].xy for _, j in pairs], dtype=float)
    gx, gy = rm.nodes[rm.goal].xy
    straight = np.hypot(ends[:, 0] - gx, ends[:, 1] - gy)
    d = to_goal(ends) if to_goal is not None else straight
    order = sorted(range(len(pairs)), key=lambda k: (float(d[k]), float(straight[k]), pairs[k]))
    return [pairs[k] for k in order][:FRONTIER_EDGES]


def passage_lane(world: Any, a: Any, b: Any) -> list[tuple[float, float]]:
    """Points of a straight lane through the narrowest place of segment a-b.

    p: the segment's point nearest to the walls (of 51 evenly spaced); no lane unless its
    clearance is below :data:`PASSAGE_CLEARANCE`.  The passage's middle: from p, w1 is the
    nearest point of the safe space's boundary and w2 the nearest boundary point hit by a fan of
    25 rays (+-60 degrees around the direction away from w1, :data:`RAY` m long): the opposite
    side; their midpoint is the next p (three times: a door's middle between its two jambs).  The axis is perpendicular to w2 - w1 (through a door: across the wall), and the lane
    is middle + t axis for t in :data:`LANE_OFFSETS`, the collision-free ones.  A lane is driven
    with no turn, and a turn is what blows the heading variance up before a door."""
    import numpy as np

    boundary = world.safe.boundary
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    pts = a + np.linspace(0.0, 1.0, 51)[:, None] * (b - a)
    clear = shapely.distance(boundary, shapely.points(pts))
    if float(np.min(clear)) >= PASSAGE_CLEARANCE:
        return []
    p = pts[int(np.argmin(clear))]
    across = None
    for _ in range(3):
        w1 = shapely.ops.nearest_points(boundary, shapely.Point(*p))[0]
        n = np.array([p[0] - w1.x, p[1] - w1.y])
        if float(np.hypot(*n)) < 1e-9:
            return []
        base = math.atan2(n[1], n[0])
        best = None
        for da in np.linspace(-math.pi / 3, math.pi / 3, 25):  # the fan's shortest ray ends at the opposite side
            d = np.array([math.cos(base + da), math.sin(base + da)])
            hit = shapely.intersection(shapely.LineString([p, p + RAY * d]), boundary)
            if hit.is_empty:
                continue
            w = shapely.ops.nearest_points(hit, shapely.Point(*p))[0]
            dist = math.hypot(w.x - p[0], w.y - p[1])
            if dist > 1e-6 and (best is None or dist < best[0]):
                best = (dist, w)
        if best is None:
            return []
        w2 = best[1]
        across = np.array([w2.x - w1.x, w2.y - w1.y])
        p = np.array([0.5 * (w1.x + w2.x), 0.5 * (w1.y + w2.y)])
    if across is None or float(np.hypot(*across)) < 1e-9:
        return []
    axis = np.array([-across[1], across[0]]) / float(np.hypot(*across))
    lane = [p + t * axis for t in LANE_OFFSETS]
    return [(float(x), float(y)) for x, y in lane if world.pose_free(x, y)]


def _regions(compiled: Any, world: Any, frontier: list[tuple[int, int]], safe: dict[str, Any]) -> list[Any]:
    """Small discs on the lanes through the first frontier edges' passages (:func:`passage_lane`),
    discs around the frontier's ends (or around the safe pose nearest to the goal) and the
    visible disc of the landmark nearest to the first frontier edge."""
    from .check.precheck import nearest_to_goal

    rm, sc = compiled.roadmap, compiled.scenario
    r = float(sc.planning.sampler.connect_radius)
    if frontier:
        pts = [rm.nodes[i].xy for i, _ in frontier[:2]] + [rm.nodes[j].xy for _, j in frontier[:2]]
    else:
        pts = [rm.nodes[rm.index[nearest_to_goal(rm, safe)]].xy]
    lanes = [q for i, j in frontier[:LANES] for q in passage_lane(world, rm.nodes[i].xy, rm.nodes[j].xy)]
    regions = [shapely.Point(*q).buffer(LANE_TOLERANCE) for q in lanes]
    regions += [shapely.Point(*p).buffer(0.5 * r) for p in pts]
    if sc.landmarks:
        fx, fy = pts[0]
        lm = min(sc.landmarks, key=lambda lm: (math.hypot(lm.x - fx, lm.y - fy), lm.name))
        regions.append(shapely.Point(lm.x, lm.y).buffer(float(sc.sensor.range)))
    return regions


def densify_compiled(compiled: Any, budget: int, *, world: Any = None, seconds: float | None = None) -> Densified:
    """Densify ``compiled``'s roadmap where the safe search stops (module docstring), at most
    ``budget`` poses; returns the last compiled task (``compiled`` itself when nothing was added).
    ``seconds``: no round after the first starts when, as long as the round before, it would end
    after that many seconds (None: the pose budget alone; a time budget makes the poses added
    depend on the machine's speed)."""
    from .compiler.compiler import compile
    from .check.precheck import nearest_to_goal, reach_precheck, safe_beliefs
    from .roadmap.sampling import densify

    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 0:
        raise PlannerError(f"--densify: must be an integer >= 0 of poses, got {budget!r}")
    sc = compiled.scenario
    world = world if world is not None else compiled.world
    from .roadmap.sampling import geodesic_to

    to_goal = geodesic_to(world, sc.goal[:2])
    path = (compiled.names.get("scenario") or {}).get("path")
    rounds: list[DensifyRound] = []
    left = budget
    per_round = max(ROUND_MIN, math.ceil(budget / ROUNDS))
    k = 0
    start = last = time.perf_counter()
    while True:
        t0 = time.perf_counter()
        took, last = t0 - last, t0  # the round before (its compile included)
        safe = safe_beliefs(compiled.model, compiled.roadmap)
        check = reach_precheck(compiled.model, compiled.roadmap, world=world, safe=safe)
        goal_safe = compiled.model.goal in safe and check.feasible
        near = nearest_to_goal(compiled.roadmap, safe)
        # no round starts that would end after the budget, were it as long as the one before
        out_of_time = seconds is not None and k > 0 and (t0 - start) + took > seconds
        if goal_safe or left <= 0 or out_of_time:
            rounds.append(DensifyRound(len(compiled.roadmap.nodes), check.reached, len(safe), goal_safe, near, 0,
                                       time.perf_counter() - t0))
            break
        frontier = frontier_edges(compiled, safe, to_goal)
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
    return Densified(compiled, tuple(rounds), budget, seconds=seconds, out_of_time=out_of_time)
