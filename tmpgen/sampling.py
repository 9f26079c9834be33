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

Growth stops once g has joined and the tree has m = ``planning.poses`` nodes (s and g
included).  If g joins only after the m-th node, the tree is trimmed back to m nodes: the s -> g
tree path plus the earliest other nodes (see :func:`_grow_tree`); if that path alone is longer
than m, the growth is repeated with derived seeds.  ``max_iterations`` caps the whole growth.  Before any growth, start and goal must lie in the same connected component of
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
from dataclasses import dataclass

import numpy as np
import shapely

from .attachments.sensing import visible_landmarks
from .errors import SamplingError
from .geometry import WorldMap, build_world, with_clearance
from .names import Name
from .roadmap import Edge, Node, Roadmap, shortest_from_start
from .scenario import Scenario

#: New nodes closer than this fraction of ``step`` to an existing node are refused.
MIN_SEPARATION = 0.1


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
    world = with_clearance(world, scenario.planning.sampler.clearance,
                           (scenario.start[:2], scenario.goal[:2]))
    tree = _grow_tree(scenario, world)
    order = [0, tree.goal] + [i for i in range(1, len(tree.parent)) if i != tree.goal]
    rank = {old: new for new, old in enumerate(order)}
    xy = tree.xy[order]
    tree_pairs = {(min(rank[i], rank[p]), max(rank[i], rank[p])) for i, p in enumerate(tree.parent) if p >= 0}
    cfg = scenario.planning.sampler
    edges = roadmap_edges(world, xy, cfg.connect_radius, tree_pairs, max_neighbours=cfg.max_neighbours)
    _check_connected(len(xy), edges, scenario)
    names = [Name("s" if k == 0 else "g" if k == 1 else f"wp{k - 1}") for k in range(len(xy))]
    provisional = Roadmap(scenario=scenario.name, seed=scenario.planning.seed, edges=edges, start=0, goal=1,
                          nodes=tuple(Node(names[k], float(x), float(y), 0.0) for k, (x, y) in enumerate(xy.tolist())))
    theta = arrival_headings(provisional, float(scenario.start[2]), float(scenario.goal[2]))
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


def arrival_headings(roadmap: Roadmap, start_theta: float, goal_theta: float) -> list[float]:
    """Per node (in ``roadmap.nodes`` order): the heading the robot has there in the heading model
    of :mod:`tmpgen.attachments.edges` (an edge turns to its direction, drives, and does not turn
    again, except into the goal).

    s has mu0's heading and g the goal's (the edges into g end by turning to it); every other
    node the direction of the last edge of its shortest path (by length) from s
    (:func:`tmpgen.roadmap.shortest_from_start`).  So the turn variance along any path that is a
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
            return _trimmed(tree, path, m)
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
        return (self.goal >= 0 and self.n >= self.m) or self.n >= len(self.xy)

    def run(self, rng: np.random.Generator, max_iterations: int) -> None:
        minx, miny, maxx, maxy = self.bounds
        while self.iterations < max_iterations and not self.done():
            self.iterations += 1
            if self.goal < 0 and rng.random() < self.cfg.goal_bias:
                self.connect_goal()
                continue
            q = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
            self.extend(q, self.nearest(q), field_moves=True)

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
