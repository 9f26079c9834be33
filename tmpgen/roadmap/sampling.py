"""Stage 2: the potential-field RRT roadmap (the paper's Sec. III-A, Fig. 2).

:func:`sample_roadmap` grows a rapidly-exploring random tree of collision-free poses from the
start s, seeded by ``numpy.random.default_rng(scenario.planning.seed)``.  Each iteration:

1. with probability ``goal_bias`` (until g joined the tree) take an RRT-Connect style goal step:
   extend from the node nearest to g toward g again and again (steps 2, 5 and 6 only) until
   blocked or g joined; otherwise draw a target q uniformly in the bounding box of
   the free region that holds s;
2. extend the nearest tree node n toward q by at most ``step`` metres: ``q_new = n + min(1,
   step/|q-n|) (q - n)``;
3. **pull** -- while fewer than ``sampler.landmark_poses`` nodes see a landmark, a new node inside
   a landmark's potential field (distance <= ``field_radius``, default the sensor range) is moved
   a fraction ``pull`` of the way toward the nearest such landmark l: ``q_new <- q_new + pull
   (l - q_new)``;
4. **push** -- once enough nodes see landmarks, a new node *near* a landmark -- within ``(1 -
   pull) field_radius`` of it, the zone pulled nodes end up in -- is pushed ``push`` metres
   straight away from l instead, so the rest of the budget explores rather than piling up around
   landmarks (a moved node is kept only if it and its edge stay collision-free, else the unmoved
   q_new is used);
5. keep q_new when ``world.pose_free(q_new)`` and ``world.segment_free(n, q_new)`` (the robot's
   disc of radius r stays in free space along the whole edge, by construction of
   ``world.safe``) and it is at least ``0.1 step`` from every other node and from g;
6. as soon as a node is within ``connect_radius`` of g with a free segment, g joins the tree.

That is **phase 1**; it stops as soon as g has joined.  Its tree is trimmed, when larger, to
``(1 - RESERVE) m`` nodes (m = ``planning.poses``, s and g included; never below the s -> g tree
path): the path plus the earliest other nodes (:func:`_grow_tree`); if the path alone is longer
than m, the growth is repeated with derived seeds.  The rest of the budget goes to:

* **phase 2, landmark regions** -- every landmark's visible region (within sensor range, in line
  of sight) gets ``REGION_POSES`` poses when it has none: targets drawn in the sensor disc around
  the landmark, joined to the nearest node within ``connect_radius`` with a free segment to them,
  or, when none is that close (a room behind a door), reached by walking the free grid (cells of
  ``GRID_CELL`` m, breadth-first distances) from the node nearest along it, a node every ``step``
  metres (at most ``REGION_SPEND`` new nodes per landmark).  Before, a region off the first
  route often got none (the office's ``poster`` in room E);
* **phase 3, exploration** -- until m nodes: of ``EXPLORE_CANDIDATES`` candidates (uniform in
  the bounding box of the start's free region, or bridge-test points: the free midpoint of two
  nearby points in collision, found in doors and narrow passages) the one farthest from every
  node that a node within ``connect_radius`` sees joins (a dispersion sampler).  Before, the RRT
  kept growing from the first route it found, and a second, informative route often never
  existed (the detour hall's landmark lane).

:func:`densify` is the adaptive hook a solver calls when no safe plan exists: it adds poses in
given regions and around given failing edges, within a budget, with the same joins.
``max_iterations`` caps the whole growth.  Before any growth, start and goal must lie in the same connected component of
``world.safe`` (else the robot cannot pass between them at all: a closed room, a door narrower
than 2 r).

A node's heading is the heading the robot has when it arrives there along its shortest path from
s (:func:`arrival_headings`; s keeps mu0's theta, g the goal's theta): the heading model of
:mod:`tmpgen.attachments.edges`; ``Node.sees`` lists the landmarks measurable from its pose (sensor range, field of
view, line of sight), sorted by name.  Roadmap edges: among the pairs of nodes at most
``connect_radius`` apart whose segment is collision-free, each node keeps its
``sampler.max_neighbours`` nearest (ties by the neighbour's index; ``None``: all of them) and a pair
is an edge when either end keeps the other (the symmetric k-nearest graph); plus the tree edges,
always; in both directions, sorted by (source, target).

Nodes are ordered ``s, g, wp1 .. wpN`` (waypoints in creation order).  Same scenario and seed give
the same roadmap, bit for bit.  Neighbour pairs come from a shapely STRtree and all their
segments are checked in one vectorised ``shapely.covers`` call, so m = 1000 takes about 0.3 s.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from ..attachments.sensing import visible_landmarks
from ..errors import SamplingError
from ..scenario.geometry import WorldMap, build_world, with_clearance
from ..names import Name
from .roadmap import Edge, Node, Roadmap, shortest_from_start
from ..scenario.scenario import Scenario

#: New nodes closer than this fraction of ``step`` to an existing node are refused.
MIN_SEPARATION = 0.1
#: Phase 2: poses wanted in every landmark's visible region, and target draws per landmark.
REGION_POSES = 2
REGION_TRIES = 400
REGION_SPEND = 8
#: densify: grid walks tried per region and round (each one a breadth-first search of the grid).
REGION_WALKS = 3
#: Phase 3: candidates drawn per exploration node (uniform or bridge-test points).
EXPLORE_CANDIDATES = 12
#: Phase 3: weight of a candidate's clearance (distance to the walls minus the robot radius)
#: against its distance to the nearest node.
WALL_WEIGHT = 2.0
#: Share of the pose budget phase 1's tree leaves to phases 2 and 3 when it is larger.
RESERVE = 0.3
#: Largest cell side [m] of the grid phase 2 walks along (a quarter of ``step`` when smaller).
GRID_CELL = 0.2


@dataclass(frozen=True)
class _Tree:
    """The grown tree: positions, headings, parent indices (-1 for s) in creation order."""

    xy: np.ndarray  # (n, 2)
    theta: tuple[float, ...]
    parent: tuple[int, ...]
    goal: int  # index of g in creation order


def sample_roadmap(scenario: Scenario, world: WorldMap | None = None) -> Roadmap:
    """Sample ``scenario.planning.poses`` poses with the potential-field RRT and join them.

    Raises :class:`~tmpgen.errors.SamplingError` when start and goal cannot be connected (different
    free regions, or the tree did not reach g within the pose budget / ``max_iterations``).
    """
    if world is None:
        world = build_world(scenario.map, scenario.robot.radius)
    _check_same_region(scenario, world)
    world = with_clearance(world, scenario.planning.sampler.clearance, fixed_points(scenario))
    tree = _grow_tree(scenario, world)
    visits: list[int] = []
    if scenario.visits:
        tree, visits = _with_visits(scenario, world, tree)
    order = [0, tree.goal] + visits + [i for i in range(1, len(tree.parent)) if i != tree.goal and i not in visits]
    rank = {old: new for new, old in enumerate(order)}
    xy = tree.xy[order]
    tree_pairs = {(min(rank[i], rank[p]), max(rank[i], rank[p])) for i, p in enumerate(tree.parent) if p >= 0}
    return _roadmap(scenario, world, xy, tree_pairs)


def fixed_points(scenario: Scenario) -> tuple[tuple[float, float], ...]:
    """The poses the sampler does not choose: start, goal and the tour's visits (exempt from the
    clearance margin, like s and g)."""
    (sx, sy), (gx, gy) = scenario.start[:2], scenario.goal[:2]
    return ((float(sx), float(sy)), (float(gx), float(gy)), *((v.x, v.y) for v in scenario.visits))


def _with_visits(scenario: Scenario, world: WorldMap, tree: _Tree) -> tuple[_Tree, list[int]]:
    """The grown tree with every visit of a tour as a node: joined to the nearest node within
    ``connect_radius`` that sees it, else reached by walking the free grid from the nearest node
    (:meth:`_Growth.walk_to`, which may add poses beyond ``planning.poses``).  Returns the tree and
    the visits' indices in it; a visit no walk reaches is a :class:`SamplingError` naming it."""
    cfg = scenario.planning.sampler
    n0 = len(tree.parent)
    budget = max(n0, 8) * len(scenario.visits)
    growth = _Growth(scenario, world, capacity=n0 + budget + len(scenario.visits))
    growth.load(tree)
    growth.m = n0 + budget + len(scenario.visits)
    out = []
    for v in scenario.visits:
        q = np.array([v.x, v.y], dtype=float)
        d = np.hypot(growth.xy[:growth.n, 0] - q[0], growth.xy[:growth.n, 1] - q[1])
        new = -1
        for i in np.argsort(d, kind="stable").tolist():
            if d[i] > cfg.connect_radius:
                break
            if world.segment_free(tuple(growth.xy[i]), (v.x, v.y)):
                new = growth.add(q, i, math.atan2(q[1] - growth.xy[i, 1], q[0] - growth.xy[i, 0]))
                break
        if new < 0:
            new = growth.walk_to(q, budget)
        if new < 0:
            raise SamplingError(f"{scenario.source}: visit {v.name} at ({v.x:g}, {v.y:g}) cannot be joined to the "
                                f"roadmap (no free path from the sampled poses reaches it)")
        out.append(new)
    return growth.tree(), out


def _roadmap(scenario: Scenario, world: WorldMap, xy: np.ndarray, pairs: set[tuple[int, int]]) -> Roadmap:
    """The roadmap of node positions ``xy`` (s, g, wp1, ...): edges by :func:`roadmap_edges` plus
    ``pairs`` (always kept), arrival headings, what every node sees."""
    cfg = scenario.planning.sampler
    edges = roadmap_edges(world, xy, cfg.connect_radius, pairs, max_neighbours=cfg.max_neighbours)
    _check_connected(len(xy), edges, scenario)
    nv = len(scenario.visits)  # a tour's visits are nodes 2 .. 2 + nv - 1, named by the visit
    names = [Name("s" if k == 0 else "g" if k == 1 else scenario.visits[k - 2].name if k < 2 + nv
                  else f"wp{k - 1 - nv}") for k in range(len(xy))]
    provisional = Roadmap(scenario=scenario.name, seed=scenario.planning.seed, edges=edges, start=0, goal=1,
                          nodes=tuple(Node(names[k], float(x), float(y), 0.0) for k, (x, y) in enumerate(xy.tolist())))
    theta = arrival_headings(provisional, float(scenario.start[2]), float(scenario.goal[2]))
    for k, v in enumerate(scenario.visits):
        if v.theta is not None:
            theta[2 + k] = float(v.theta)
    landmarks = [(lm.x, lm.y) for lm in scenario.landmarks]
    nodes = []
    for new, name in enumerate(names):
        pose = (float(xy[new, 0]), float(xy[new, 1]), float(theta[new]))
        seen = visible_landmarks(pose, landmarks, scenario.sensor.range, scenario.sensor.fov,
                                 world.line_of_sight)
        sees = tuple(sorted(scenario.landmarks[i].name for i in seen))
        nodes.append(Node(Name(name), pose[0], pose[1], pose[2], sees))
    return Roadmap(scenario=scenario.name, seed=scenario.planning.seed, nodes=tuple(nodes),
                   edges=edges, start=0, goal=1)


def densify(scenario: Scenario, roadmap: Roadmap, world: WorldMap | None = None, *,
            regions: Sequence[Any] = (), edges: Sequence[tuple[int, int]] = (), budget: int = 10,
            seed: int | None = None) -> Roadmap:
    """The adaptive densify hook: ``roadmap`` with up to ``budget`` more poses where a belief-safe
    search failed, for a solver to call before it gives up ("no safe plan on this roadmap").

    ``regions``: shapely geometries (e.g. buffers around the poses where a chance constraint
    blocks, or a landmark's visible region): poses drawn uniformly in each region's collision-free
    part, joined to a node within ``connect_radius`` that sees them, or reached by walking the
    free grid from the nearest node (phase 2's :meth:`_Growth.walk_to`, at most ``REGION_WALKS``
    walks per region and round; a point too close to a node is redrawn); ``edges``: node index
    pairs (failing edges): per edge, of ``EXPLORE_CANDIDATES`` points near it (uniform along the
    segment, offset across it by up to ``connect_radius / 2``) the one with the largest clearance
    from the walls is added, i.e. an alternative pose away from the wall the edge grazes.  The
    budget is shared round robin: each round adds one pose per region, then one per edge, in the
    given order, until the budget is spent or a round adds nothing.

    Existing nodes keep their index, name and position (new ones are ``wp<next>``, appended) and
    every existing edge is kept; edges to the new poses follow :func:`roadmap_edges`; headings are
    recomputed (:func:`arrival_headings`: a new, shorter route changes them).  Deterministic for
    a given ``seed`` (default: the scenario's planning seed).  ``budget = 0`` returns an equal
    roadmap.
    """
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 0:
        raise ValueError(f"densify: budget must be an integer >= 0, got {budget!r}")
    if world is None:
        world = build_world(scenario.map, scenario.robot.radius)
    world = with_clearance(world, scenario.planning.sampler.clearance, fixed_points(scenario))
    n0 = len(roadmap.nodes)
    for i, j in edges:
        if not (0 <= i < n0 and 0 <= j < n0):
            raise ValueError(f"densify: edge ({i}, {j}) names no roadmap node (nodes: {n0})")
    growth = _Growth(scenario, world, capacity=n0 + budget)
    growth.m = n0 + budget
    growth.load(_Tree(xy=np.array([nd.xy for nd in roadmap.nodes], dtype=float),
                      theta=tuple(float(nd.theta) for nd in roadmap.nodes), parent=(-1,) * n0, goal=roadmap.goal))
    rng = np.random.default_rng([scenario.planning.seed if seed is None else seed, 7])
    parts = [shapely.intersection(region, world.safe) for region in regions]
    half = 0.5 * scenario.planning.sampler.connect_radius
    progress = True
    while progress and growth.n < growth.m:  # round robin: one pose per region and edge per round
        progress = False
        for part in parts:
            if part.is_empty or growth.n >= growth.m:
                continue
            minx, miny, maxx, maxy = part.bounds
            walks = 0
            for _ in range(REGION_TRIES):
                q = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
                if not part.covers(shapely.Point(q)) or growth.too_close(q):
                    continue
                if growth.join(q) >= 0:
                    progress = True
                    break
                if walks < REGION_WALKS:  # a grid walk is a breadth-first search: a few per region
                    walks += 1
                    if growth.walk_to(q, growth.m - growth.n) >= 0:
                        progress = True
                        break
        for i, j in edges:
            if growth.n >= growth.m:
                break
            a, b = growth.xy[i], growth.xy[j]
            d = b - a
            normal = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
            cands = [a + rng.random() * d + rng.uniform(-half, half) * normal for _ in range(EXPLORE_CANDIDATES)]
            for q in sorted((q for q in cands if world.pose_free(*q)), key=lambda q: -world.clearance(*q)):
                if growth.join(q) >= 0:
                    progress = True
                    break
    pairs = {(min(e.source, e.target), max(e.source, e.target)) for e in roadmap.edges}
    pairs |= {(min(k, p), max(k, p)) for k, p in enumerate(growth.parent) if p >= 0}
    return _roadmap(scenario, world, growth.xy[:growth.n].copy(), pairs)


def arrival_headings(roadmap: Roadmap, start_theta: float, goal_theta: float) -> list[float]:
    """Per node (in ``roadmap.nodes`` order): the heading the robot has there in the heading model
    of :mod:`tmpgen.attachments.edges` (an edge turns to its direction, drives, and does not turn
    again, except into the goal).

    s has mu0's heading and g the goal's (the edges into g end by turning to it); every other
    node the direction of the last edge of its shortest path (by length) from s
    (:func:`tmpgen.roadmap.roadmap.shortest_from_start`).  So the turn variance along any path that is a
    shortest path to each of its nodes -- the shortest s -> g path in particular -- is exactly the
    path's own: one turn per node, by the angle between the edge it arrives on and the edge it
    leaves on.  On other paths a node's turn is measured from this heading instead of the arriving
    edge's (``docs/attachments.md`` measures the difference).  Unreached nodes keep their heading.
    """
    _, prev = shortest_from_start(roadmap, lambda e: e.length)
    out = [float(roadmap.edge(prev[i], i).heading) if i in prev else float(nd.theta)
           for i, nd in enumerate(roadmap.nodes)]
    out[roadmap.start] = float(start_theta)
    out[roadmap.goal] = float(goal_theta)
    return out


def roadmap_edges(world: WorldMap, xy: np.ndarray, connect_radius: float,
                  extra_pairs: set[tuple[int, int]] = frozenset(),  # type: ignore[assignment]
                  *, max_neighbours: int | None = None) -> tuple[Edge, ...]:
    """Directed edges (both directions, sorted) of the free pairs within ``connect_radius``.

    Candidate pairs come from an STRtree ``dwithin`` query; all their segments are checked against
    ``world.safe`` in one vectorised ``shapely.covers`` call.  With ``max_neighbours = k``, each
    node ranks its free candidates by (distance, neighbour index) and keeps the first k; a pair
    stays when either end keeps the other (the symmetric k-nearest graph).  ``None`` keeps every
    free pair.  ``extra_pairs`` (i < j, e.g. the tree edges) are always kept -- the caller vouches
    that they are collision-free.
    """
    if max_neighbours is not None and (isinstance(max_neighbours, bool)
                                       or not isinstance(max_neighbours, (int, np.integer))
                                       or max_neighbours < 1):
        raise ValueError(f"max_neighbours must be an integer >= 1 or None, got {max_neighbours!r}")
    pts = np.asarray(shapely.points(xy))
    strtree = shapely.STRtree(pts)
    a, b = strtree.query(pts, predicate="dwithin", distance=connect_radius)
    keep = a < b
    a, b = a[keep], b[keep]
    if len(a):
        segs = shapely.linestrings(np.stack([xy[a], xy[b]], axis=1))
        free = shapely.covers(world.safe, segs)
        a, b = a[free], b[free]
    if max_neighbours is not None and len(a):
        kept = _k_nearest_pairs(xy, a, b, max_neighbours)
        a, b = a[kept], b[kept]
    if extra_pairs:
        extra = np.array(sorted(extra_pairs), dtype=np.intp).reshape(-1, 2)
        both = np.unique(np.concatenate([np.stack([a, b], axis=1), extra]), axis=0)
        a, b = both[:, 0], both[:, 1]
    src = np.concatenate([a, b])
    dst = np.concatenate([b, a])
    order = np.lexsort((dst, src))
    src, dst = src[order], dst[order]
    d = xy[dst] - xy[src]
    lengths = np.hypot(d[:, 0], d[:, 1])
    headings = np.arctan2(d[:, 1], d[:, 0])
    return tuple(Edge(int(i), int(j), float(ln), float(h))
                 for i, j, ln, h in zip(src.tolist(), dst.tolist(), lengths.tolist(), headings.tolist()))


def _k_nearest_pairs(xy: np.ndarray, a: np.ndarray, b: np.ndarray, k: int) -> np.ndarray:
    """Mask of the undirected pairs (a[p], b[p]) that one end ranks among its k nearest.

    Every pair is seen from both ends; the (source, distance, neighbour) lexsort groups each
    source's candidates, nearest first, ties by neighbour index, and a candidate's rank is its
    offset from the start of its group.
    """
    n_pairs = len(a)
    degree = np.bincount(np.concatenate([a, b]), minlength=len(xy))
    if degree.max() <= k:  # the cap does not bind anywhere
        return np.ones(n_pairs, dtype=bool)
    d = xy[b] - xy[a]
    dist = np.hypot(d[:, 0], d[:, 1])
    src = np.concatenate([a, b])
    nbr = np.concatenate([b, a])
    pair = np.concatenate([np.arange(n_pairs), np.arange(n_pairs)])
    order = np.lexsort((nbr, np.concatenate([dist, dist]), src))
    src_sorted = src[order]
    starts = np.flatnonzero(np.r_[True, src_sorted[1:] != src_sorted[:-1]])
    counts = np.diff(np.r_[starts, len(src_sorted)])
    rank = np.arange(len(src_sorted)) - np.repeat(starts, counts)
    kept = np.zeros(n_pairs, dtype=bool)
    kept[pair[order[rank < k]]] = True
    return kept


def geodesic_to(world: WorldMap, target: Sequence[float], cell: float = GRID_CELL) -> Any:
    """A function from (N, 2) points to their distance [m] to ``target`` through the free space:
    breadth-first cell distances on the grid of collision-free cell centres (``cell`` m, 4-neighbour,
    so up to sqrt(2) times the Euclidean length of a diagonal path) of ``world.safe``'s part that
    holds ``target``; ``inf`` where that part is not reached.  What "nearest to the goal" should
    mean behind walls (densification ranks the frontier by it)."""
    region = _region_of(world, float(target[0]), float(target[1]))
    bounds = region.bounds if region is not None else world.safe.bounds
    grid = _Grid(world, bounds, cell)
    dist = grid.distances_to(np.asarray(target[:2], dtype=float))

    def field(xy: np.ndarray) -> np.ndarray:
        return dist[grid.cell_of(np.asarray(xy, dtype=float).reshape(-1, 2))] * cell
    return field


def landmark_share(roadmap: Roadmap) -> float:
    """Fraction of the roadmap's poses that see at least one landmark."""
    return sum(1 for nd in roadmap.nodes if nd.sees) / len(roadmap.nodes)


# --------------------------------------------------------------------------- internals


def _region_of(world: WorldMap, x: float, y: float):
    """The connected component of ``world.safe`` that covers (x, y), or None."""
    p = shapely.Point(x, y)
    for part in shapely.get_parts(world.safe):
        if part.covers(p):
            return part
    return None


def _check_same_region(scenario: Scenario, world: WorldMap) -> None:
    sx, sy, _ = scenario.start
    gx, gy, _ = scenario.goal
    start = _region_of(world, sx, sy)
    if start is None or not start.covers(shapely.Point(gx, gy)):
        raise SamplingError(
            f"{scenario.source}: start and goal are not connected: the goal ({gx:g}, {gy:g}) is not "
            f"in the free region of the start ({sx:g}, {sy:g}) for a robot of radius "
            f"{scenario.robot.radius:g} m (closed walls or a door narrower than "
            f"{2 * scenario.robot.radius:g} m?)")


def _grow_tree(scenario: Scenario, world: WorldMap) -> _Tree:
    """The potential-field RRT of the module docstring, trimmed to exactly ``poses`` nodes.

    The tree grows until g has joined it and it has ``m = planning.poses`` nodes.  When g joins
    only after the m-th node, the tree is trimmed back to m nodes: the s -> g tree path plus the
    earliest other nodes in creation order.  Every node's parent was created before it, so this
    set is closed under "parent of" -- it is still a tree, and every heading still belongs to a
    kept tree edge.  If the path alone has more than m nodes, the growth is repeated with the
    derived streams ``default_rng([seed, k])``, k = 1 .. ``ATTEMPTS - 1`` (``max_iterations``
    caps all attempts together) -- still a pure function of the seed.
    """
    cfg = scenario.planning.sampler
    m = scenario.planning.poses
    seed = scenario.planning.seed
    iterations, needed = 0, []
    for attempt in range(ATTEMPTS):
        growth = _Growth(scenario, world, capacity=m + cfg.max_iterations)
        growth.run(np.random.default_rng(seed if attempt == 0 else [seed, attempt]),
                   cfg.max_iterations - iterations)
        iterations += growth.iterations
        if growth.goal < 0:
            raise SamplingError(
                f"{scenario.source}: start and goal are not connected in the roadmap: the tree from s "
                f"did not reach g in planning.sampler.max_iterations = {cfg.max_iterations} iterations "
                f"({growth.n} nodes; try a larger sampler.step, connect_radius or max_iterations)")
        tree = growth.tree()
        path = _tree_path(tree.parent, tree.goal)
        if len(path) <= m:
            keep = max(len(path), min(tree_len := len(tree.parent), m - int(RESERVE * m)))
            growth.load(_trimmed(tree, path, min(keep, tree_len)))
            rng = np.random.default_rng([seed, attempt, 1])
            growth.cover_landmarks(rng, cfg.max_iterations - iterations)
            growth.explore(rng, cfg.max_iterations - iterations)
            iterations += growth.iterations
            tree = growth.tree()
            return _trimmed(tree, _tree_path(tree.parent, tree.goal), min(m, len(tree.parent)))
        needed.append(len(path))
    raise SamplingError(
        f"{scenario.source}: start and goal are not connected in the roadmap with planning.poses = {m}: "
        f"the tree path from s to g needed {min(needed)} poses or more in {ATTEMPTS} attempts "
        "(raise planning.poses or sampler.step)")


#: Growths (seeds ``seed``, ``[seed, 1]``, ...) tried before giving up on a short enough s -> g path.
ATTEMPTS = 8


def _trimmed(tree: _Tree, path: list[int], m: int) -> _Tree:
    """The s -> g ``path`` plus the earliest other nodes, m in all (a tree: parents come first)."""
    if len(tree.parent) == m:
        return tree
    keep = set(path)
    for i in range(len(tree.parent)):
        if len(keep) == m:
            break
        keep.add(i)
    order = sorted(keep)
    rank = {old: new for new, old in enumerate(order)}
    return _Tree(xy=tree.xy[order], theta=tuple(tree.theta[i] for i in order),
                 parent=tuple(-1 if tree.parent[i] < 0 else rank[tree.parent[i]] for i in order),
                 goal=rank[tree.goal])


def _tree_path(parent: tuple[int, ...], node: int) -> list[int]:
    """Indices from the root to ``node`` following parents."""
    path = [node]
    while parent[path[-1]] >= 0:
        path.append(parent[path[-1]])
    return path[::-1]


class _Growth:
    """One growth of the tree (mutable, local to :func:`_grow_tree`)."""

    def __init__(self, scenario: Scenario, world: WorldMap, capacity: int):
        self.scenario, self.world = scenario, world
        self.cfg = cfg = scenario.planning.sampler
        self.m = scenario.planning.poses
        sx, sy, sth = scenario.start
        self.goal_xy = np.array(scenario.goal[:2], dtype=float)
        self.lms = np.array([(lm.x, lm.y) for lm in scenario.landmarks], dtype=float).reshape(-1, 2)
        self.landmarks = [tuple(p) for p in self.lms]
        self.field = cfg.field_radius if cfg.field_radius is not None else scenario.sensor.range
        self.rng_range = float(scenario.sensor.range)
        self._grid: _Grid | None = None
        self.bounds = _region_of(world, sx, sy).bounds
        self.min_sep = MIN_SEPARATION * cfg.step
        self.xy = np.empty((capacity, 2), dtype=float)
        self.xy[0] = (sx, sy)
        self.theta = [float(sth)]
        self.parent = [-1]
        self.n = 1
        self.goal = -1
        self.iterations = 0
        self.seeing = int(bool(_sees(world, scenario, self.landmarks, (sx, sy, sth))))

    def tree(self) -> _Tree:
        return _Tree(xy=self.xy[:self.n].copy(), theta=tuple(self.theta), parent=tuple(self.parent),
                     goal=self.goal)

    def done(self) -> bool:
        return self.goal >= 0 or self.n >= len(self.xy)

    def run(self, rng: np.random.Generator, max_iterations: int) -> None:
        """Phase 1: the potential-field RRT until g joins (see the module docstring)."""
        minx, miny, maxx, maxy = self.bounds
        while self.iterations < max_iterations and not self.done():
            self.iterations += 1
            if self.goal < 0 and rng.random() < self.cfg.goal_bias:
                self.connect_goal()
                continue
            q = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
            self.extend(q, self.nearest(q), field_moves=True)

    def load(self, tree: _Tree) -> None:
        """Restart phases 2 and 3 from ``tree`` (phase 1's tree, trimmed); iterations restart at 0."""
        self.n = len(tree.parent)
        self.xy[:self.n] = tree.xy
        self.theta, self.parent, self.goal = list(tree.theta), list(tree.parent), tree.goal
        self.iterations = 0

    # ------------------------------------------------------------------ phases 2 and 3

    def in_region(self, k: int) -> int:
        """Nodes in landmark k's visible region (within sensor range, in line of sight)."""
        lm = self.landmarks[k]
        d = np.hypot(self.xy[:self.n, 0] - lm[0], self.xy[:self.n, 1] - lm[1])
        return sum(1 for i in np.flatnonzero(d <= self.rng_range).tolist()
                   if self.world.line_of_sight(tuple(self.xy[i]), lm))

    def cover_landmarks(self, rng: np.random.Generator, max_iterations: int) -> None:
        """Phase 2: every landmark's visible region gets ``REGION_POSES`` poses (if it has free,
        reachable points, within ``REGION_SPEND`` new nodes per landmark): targets drawn uniformly
        in the sensor disc around the landmark, kept when collision-free and in line of sight,
        joined to the nearest node within ``connect_radius`` that sees them; when none does, the
        tree is extended one ``step`` toward the target instead (an RRT biased to the region)."""
        for k, lm in enumerate(self.landmarks):
            have, tries, start_n = self.in_region(k), 0, self.n
            while have < REGION_POSES and self.n < self.m and self.n - start_n < REGION_SPEND \
                    and tries < REGION_TRIES and self.iterations < max_iterations:
                tries += 1
                self.iterations += 1
                r = self.rng_range * math.sqrt(rng.random())
                a = rng.uniform(-math.pi, math.pi)
                q = np.array([lm[0] + r * math.cos(a), lm[1] + r * math.sin(a)])
                if not (self.world.pose_free(*q) and self.world.line_of_sight(tuple(q), lm)):
                    continue
                if self.join(q) >= 0:
                    have = self.in_region(k)
                elif self.walk_to(q, REGION_SPEND - (self.n - start_n)) >= 0:
                    have = self.in_region(k)

    def explore(self, rng: np.random.Generator, max_iterations: int) -> None:
        """Phase 3: until the budget is spent, of ``EXPLORE_CANDIDATES`` collision-free candidates
        (uniform in the start's region, plus bridge-test points: the free midpoint of two nearby
        points in collision, which lands in doors and narrow passages) join the one with the
        largest ``min(distance to the nearest node, WALL_WEIGHT * clearance)`` that some node within
        ``connect_radius`` sees: a dispersion sampler over the free space that does not push poses
        against the walls (where no uncertainty ellipse fits), so the budget spreads over every
        route's middle instead of densifying the first route."""
        minx, miny, maxx, maxy = self.bounds
        sigma = 0.5 * self.cfg.step
        while self.n < self.m and self.iterations < max_iterations:
            self.iterations += 1
            cands = []
            for _ in range(EXPLORE_CANDIDATES):
                q = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
                if self.world.pose_free(*q):
                    cands.append(q)
                else:  # bridge test
                    q2 = q + rng.normal(0.0, sigma, 2)
                    mid = 0.5 * (q + q2)
                    if not self.world.pose_free(*q2) and self.world.pose_free(*mid):
                        cands.append(mid)
            if not cands:
                continue
            C = np.array(cands)
            d = np.hypot(C[:, None, 0] - self.xy[None, :self.n, 0], C[:, None, 1] - self.xy[None, :self.n, 1]).min(axis=1)
            walls = shapely.distance(self.world.free.boundary, shapely.points(C)) - self.world.radius
            score = np.minimum(d, WALL_WEIGHT * walls)
            for i in np.argsort(-score, kind="stable").tolist():
                if self.join(C[i]) >= 0:
                    break

    def walk_to(self, q: np.ndarray, spend: int) -> int:
        """Grow the tree along a free path to q: the grid path (:class:`_Grid`, geodesic distance
        to q's cell) from the node nearest to q along it, one node every ``step`` metres at most
        (the farthest path cell the last node sees), until q joins or ``spend`` nodes are used.
        Reaches rooms behind doors that straight extensions toward q keep hitting the walls of.
        Returns q's index, or -1."""
        grid = self.grid()
        dist = grid.distances_to(q)
        node_cells = grid.cell_of(self.xy[:self.n])
        d_nodes = dist[node_cells]
        if not np.isfinite(d_nodes).any():
            return -1
        cur = int(np.argmin(d_nodes))
        path = grid.descend(int(node_cells[cur]), dist)
        used = 0
        while used < spend and self.n < self.m:
            here = tuple(self.xy[cur])
            if math.hypot(q[0] - here[0], q[1] - here[1]) <= self.cfg.step and self.world.segment_free(here, tuple(q)):
                d = np.hypot(self.xy[:self.n, 0] - q[0], self.xy[:self.n, 1] - q[1])
                if d.min() < self.min_sep:
                    return -1
                return self.add(q, cur, math.atan2(q[1] - here[1], q[0] - here[0]))
            best = None
            for c in path:
                p = grid.centre(c)
                if math.hypot(p[0] - here[0], p[1] - here[1]) > self.cfg.step:
                    break
                if self.world.segment_free(here, tuple(p)):
                    best = p
            if best is None:
                return -1
            d = np.hypot(self.xy[:self.n, 0] - best[0], self.xy[:self.n, 1] - best[1])
            if d.min() < self.min_sep:  # an existing node is there already: continue from it
                nxt = int(np.argmin(d))
                if nxt == cur:
                    return -1
                cur = nxt
            else:
                cur = self.add(best, cur, math.atan2(best[1] - here[1], best[0] - here[0]))
                used += 1
            path = grid.descend(int(grid.cell_of(self.xy[cur][None])[0]), dist)
        return -1

    def grid(self) -> "_Grid":
        if self._grid is None:
            self._grid = _Grid(self.world, self.bounds, min(GRID_CELL, 0.25 * self.cfg.step))
        return self._grid

    def too_close(self, q: np.ndarray) -> bool:
        """q is nearer than ``MIN_SEPARATION * step`` to a node (no node can be added there)."""
        return bool(np.min(np.hypot(self.xy[:self.n, 0] - q[0], self.xy[:self.n, 1] - q[1])) < self.min_sep)

    def join(self, q: np.ndarray) -> int:
        """Add q as a node whose parent is the nearest node within ``connect_radius`` with a free
        segment to it; -1 when q is too close to a node (``MIN_SEPARATION``) or none sees it."""
        d = np.hypot(self.xy[:self.n, 0] - q[0], self.xy[:self.n, 1] - q[1])
        if d.min() < self.min_sep:
            return -1
        for i in np.argsort(d, kind="stable").tolist():
            if d[i] > self.cfg.connect_radius:
                return -1
            if self.world.segment_free(tuple(self.xy[i]), tuple(q)):
                th = math.atan2(q[1] - self.xy[i, 1], q[0] - self.xy[i, 0])
                new = self.add(q, i, th)
                self.seeing += int(bool(_sees(self.world, self.scenario, self.landmarks, (q[0], q[1], th))))
                return new
        return -1

    def nearest(self, q: np.ndarray) -> int:
        d = self.xy[:self.n] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def connect_goal(self) -> None:
        """Goal-biased step, RRT-Connect style: keep extending toward g until blocked or joined."""
        near = self.nearest(self.goal_xy)
        while self.goal < 0 and not self.done():
            new = self.extend(self.goal_xy, near, field_moves=False)
            if new < 0:
                return
            near = new

    def extend(self, q: np.ndarray, near: int, *, field_moves: bool) -> int:
        """Steps 2-6 of the module docstring; the new node's index, or -1 when refused."""
        cfg, world, xy = self.cfg, self.world, self.xy
        dist = math.hypot(*(q - xy[near]))
        if dist < 1e-12:
            return -1
        q_new = xy[near] + (q - xy[near]) * min(1.0, cfg.step / dist)
        if field_moves and len(self.lms):
            if self.seeing < cfg.landmark_poses:
                q_new = _moved(world, self.lms, self.field, xy[near], q_new, pull=cfg.pull)
            elif cfg.push > 0:
                q_new = _moved(world, self.lms, self.field * (1.0 - cfg.pull), xy[near], q_new,
                               push=cfg.push)
        origin = tuple(xy[near])
        if not (world.pose_free(*q_new) and world.segment_free(origin, tuple(q_new))):
            return -1
        if self.goal < 0 and math.hypot(*(q_new - self.goal_xy)) < self.min_sep:
            if world.segment_free(origin, tuple(self.goal_xy)):  # reached g itself
                self.goal = self.add(self.goal_xy, near, float(self.scenario.goal[2]))
                return self.goal
            return -1
        others = xy[:self.n] if self.goal >= 0 else np.vstack([xy[:self.n], self.goal_xy])
        if np.min(np.hypot(others[:, 0] - q_new[0], others[:, 1] - q_new[1])) < self.min_sep:
            return -1
        th = math.atan2(q_new[1] - xy[near, 1], q_new[0] - xy[near, 0])
        new = self.add(q_new, near, th)
        self.seeing += int(bool(_sees(world, self.scenario, self.landmarks, (q_new[0], q_new[1], th))))
        if self.goal < 0 and self.n < len(self.xy) \
                and math.hypot(*(q_new - self.goal_xy)) <= cfg.connect_radius \
                and world.segment_free(tuple(q_new), tuple(self.goal_xy)):
            self.goal = self.add(self.goal_xy, new, float(self.scenario.goal[2]))
        return new

    def add(self, q: np.ndarray, parent: int, theta: float) -> int:
        self.xy[self.n] = q
        self.theta.append(theta)
        self.parent.append(parent)
        self.n += 1
        return self.n - 1


class _Grid:
    """Cells of side ``h`` over ``bounds`` whose centres are collision-free (``world.safe``);
    4-neighbour breadth-first distances on them (a geodesic distance in cells)."""

    def __init__(self, world: WorldMap, bounds: tuple[float, float, float, float], h: float):
        minx, miny, maxx, maxy = bounds
        self.x0, self.y0, self.h = minx, miny, h
        self.nx = max(1, int(math.ceil((maxx - minx) / h)))
        self.ny = max(1, int(math.ceil((maxy - miny) / h)))
        ix, iy = np.meshgrid(np.arange(self.nx), np.arange(self.ny), indexing="xy")
        centres = np.column_stack([minx + (ix.ravel() + 0.5) * h, miny + (iy.ravel() + 0.5) * h])
        self.free = np.asarray(world.points_free(centres), dtype=bool)

    def centre(self, c: int) -> np.ndarray:
        return np.array([self.x0 + (c % self.nx + 0.5) * self.h, self.y0 + (c // self.nx + 0.5) * self.h])

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        ix = np.clip(((xy[:, 0] - self.x0) / self.h).astype(int), 0, self.nx - 1)
        iy = np.clip(((xy[:, 1] - self.y0) / self.h).astype(int), 0, self.ny - 1)
        return iy * self.nx + ix

    def _neighbours(self, c: int) -> list[int]:
        x, y = c % self.nx, c // self.nx
        out = []
        if x > 0:
            out.append(c - 1)
        if x < self.nx - 1:
            out.append(c + 1)
        if y > 0:
            out.append(c - self.nx)
        if y < self.ny - 1:
            out.append(c + self.nx)
        return out

    def distances_to(self, q: np.ndarray) -> np.ndarray:
        """Cell distance of every cell to q's cell (inf: blocked or another component)."""
        dist = np.full(self.nx * self.ny, np.inf)
        c0 = int(self.cell_of(np.asarray(q, dtype=float)[None])[0])
        dist[c0] = 0.0
        todo = deque([c0])
        while todo:
            c = todo.popleft()
            for n in self._neighbours(c):
                if self.free[n] and dist[n] == np.inf:
                    dist[n] = dist[c] + 1.0
                    todo.append(n)
        return dist

    def descend(self, c: int, dist: np.ndarray) -> list[int]:
        """Cells from c down the distances to 0 (steepest descent, ties by cell index)."""
        path = []
        while np.isfinite(dist[c]) and dist[c] > 0:
            c = min((n for n in self._neighbours(c) if dist[n] < dist[c]), key=lambda n: (dist[n], n))
            path.append(c)
        return path


def _sees(world: WorldMap, scenario: Scenario, landmarks: list, pose: tuple) -> tuple[int, ...]:
    return visible_landmarks(pose, landmarks, scenario.sensor.range, scenario.sensor.fov,
                             world.line_of_sight)


def _nearest_landmark(lms: np.ndarray, q: np.ndarray, field: float) -> int:
    """Index of the nearest landmark whose field (radius ``field``) holds q, or -1."""
    d = np.hypot(lms[:, 0] - q[0], lms[:, 1] - q[1])
    k = int(np.argmin(d))
    return k if d[k] <= field else -1


def _moved(world: WorldMap, lms: np.ndarray, field: float, origin: np.ndarray, q_new: np.ndarray,
           *, pull: float = 0.0, push: float = 0.0) -> np.ndarray:
    """q_new under the potential field of the nearest landmark l whose field holds it.

    Pull: ``q_new + pull (l - q_new)`` (a fraction of the way to l); push: ``q_new + push (q_new -
    l) / |q_new - l|`` (``push`` metres away from l).  The moved node is kept only when it and
    its edge from ``origin`` stay collision-free; otherwise q_new is returned unchanged.
    """
    k = _nearest_landmark(lms, q_new, field)
    if k < 0:
        return q_new
    away = q_new - lms[k]
    norm = math.hypot(*away)
    if norm < 1e-12:
        return q_new
    q = q_new - pull * away + push * away / norm
    if world.pose_free(*q) and world.segment_free(tuple(origin), tuple(q)):
        return q
    return q_new


def _check_connected(n: int, edges: tuple[Edge, ...], scenario: Scenario) -> None:
    adj: list[list[int]] = [[] for _ in range(n)]
    for e in edges:
        adj[e.source].append(e.target)
    seen = {0}
    todo = deque([0])
    while todo:
        for j in adj[todo.popleft()]:
            if j not in seen:
                seen.add(j)
                todo.append(j)
    if 1 not in seen:
        raise SamplingError(f"{scenario.source}: start s and goal g are not connected in the roadmap")
    for k, v in enumerate(scenario.visits):
        if 2 + k not in seen:
            raise SamplingError(f"{scenario.source}: visit {v.name} is not connected to the start in the roadmap")
