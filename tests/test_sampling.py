"""The potential-field RRT roadmap: structure, collision-freedom, determinism, landmark bias."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from tmpgen.attachments.sensing import visible_landmarks
from tmpgen.scenario.geometry import build_world, with_clearance
from tmpgen.roadmap.roadmap import Roadmap, shortest_from_start
from tmpgen.roadmap.sampling import densify, landmark_share, roadmap_edges, sample_roadmap
from tmpgen.scenario.scenario import Scenario, load_scenario

#: Tolerance of the collision checks below: ``world.safe`` approximates the eroded free space with
#: 16 chords per quarter circle, so it may reach r (1 - cos(pi / 32)) < 1 mm into the clearance.
TOL = 1e-3

CASES = [("corridor", 40, 1), ("corridor", 40, 4), ("office", 120, 2), ("ros_warehouse", 60, 1)]


def _capped(s: Scenario, k: int | None) -> Scenario:
    """``s`` with ``planning.sampler.max_neighbours = k`` (None: no cap)."""
    return replace(s, planning=replace(s.planning, sampler=replace(s.planning.sampler, max_neighbours=k)))


@cache
def _sampled(name: str, poses: int, seed: int, k: int | None | str = "default") -> tuple[Scenario, Roadmap]:
    s = load_scenario(name).with_planning(poses=poses, seed=seed)
    if k != "default":
        s = _capped(s, k)
    return s, sample_roadmap(s)


def _safe_world(s: Scenario):
    """The world the sampler joins nodes in: the sampler's clearance beyond the radius."""
    return with_clearance(build_world(s.map, s.robot.radius), s.planning.sampler.clearance,
                          (s.start[:2], s.goal[:2]))


def _pairs(edges) -> set[tuple[int, int]]:
    return {(e.source, e.target) for e in edges if e.source < e.target}


def _reachable(n: int, pairs: set[tuple[int, int]], start: int = 0) -> set[int]:
    adj: list[list[int]] = [[] for _ in range(n)]
    for i, j in pairs:
        adj[i].append(j)
        adj[j].append(i)
    seen, todo = {start}, [start]
    while todo:
        for j in adj[todo.pop()]:
            if j not in seen:
                seen.add(j)
                todo.append(j)
    return seen


def _symmetric_knn(xy: np.ndarray, candidates: set[tuple[int, int]], k: int) -> set[tuple[int, int]]:
    """Reference: node i keeps its k nearest candidates by (distance, index); the union of both ends."""
    nbrs: dict[int, list[tuple[float, int]]] = {i: [] for i in range(len(xy))}
    for i, j in candidates:
        d = float(np.hypot(*(xy[j] - xy[i])))
        nbrs[i].append((d, j))
        nbrs[j].append((d, i))
    keeps = {i: {j for _, j in sorted(lst)[:k]} for i, lst in nbrs.items()}
    return {(i, j) for i, j in candidates if j in keeps[i] or i in keeps[j]}


def _free_space(s: Scenario):
    """Free space rebuilt from the scenario's polygons, independently of ``tmpgen.scenario.geometry``."""
    if s.map.ros_map is not None:
        return build_world(s.map, s.robot.radius).free
    obstacles = shapely.union_all([Polygon(o.polygon) for o in s.map.obstacles])
    return Polygon(s.map.boundary).difference(obstacles)


@pytest.mark.parametrize(("name", "poses", "seed"), CASES)
def test_structure(name: str, poses: int, seed: int) -> None:
    s, rm = _sampled(name, poses, seed)
    assert len(rm.nodes) == poses
    assert [nd.name for nd in rm.nodes] == ["s", "g"] + [f"wp{i}" for i in range(1, poses - 1)]
    assert (rm.start, rm.goal) == (0, 1)
    assert rm.nodes[0].pose == tuple(map(float, s.start))
    assert rm.nodes[1].pose == tuple(map(float, s.goal))
    keys = [(e.source, e.target) for e in rm.edges]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)
    assert set(keys) == {(b, a) for a, b in keys}  # both directions
    for e in rm.edges:
        a, b = rm.nodes[e.source], rm.nodes[e.target]
        assert e.length == pytest.approx(math.dist(a.xy, b.xy), abs=1e-12)
        assert e.heading == pytest.approx(math.atan2(b.y - a.y, b.x - a.x), abs=1e-12)
    assert rm.scenario == s.name and rm.seed == seed


@pytest.mark.parametrize(("name", "poses", "seed"), CASES)
def test_nodes_and_edges_are_collision_free_with_clearance(name: str, poses: int, seed: int) -> None:
    s, rm = _sampled(name, poses, seed)
    free = _free_space(s)
    shapely.prepare(free)
    r = s.robot.radius - TOL
    discs = [Point(nd.x, nd.y).buffer(r) for nd in rm.nodes]
    assert all(free.covers(d) for d in discs)
    corridors = [LineString([rm.nodes[e.source].xy, rm.nodes[e.target].xy]).buffer(r)
                 for e in rm.edges if e.source < e.target]
    assert shapely.covers(free, corridors).all()


@pytest.mark.parametrize(("name", "poses", "seed"), CASES[:3])
def test_without_cap_edges_are_all_free_pairs_within_radius(name: str, poses: int, seed: int) -> None:
    s, rm = _sampled(name, poses, seed, None)
    # edges keep the sampler's clearance beyond the radius (start and goal only need the radius)
    world = _safe_world(s)
    radius = s.planning.sampler.connect_radius
    pairs = {(e.source, e.target) for e in rm.edges}
    n = len(rm.nodes)
    for i in range(n):
        for j in range(i + 1, n):
            a, b = rm.nodes[i].xy, rm.nodes[j].xy
            if math.dist(a, b) <= radius and world.segment_free(a, b):
                assert (i, j) in pairs
    # and the longer ones are tree edges, so every node but s has an edge matching its heading


@pytest.mark.parametrize(("name", "poses", "seed"), CASES)
def test_headings_follow_tree_edges_and_sees_is_visibility(name: str, poses: int, seed: int) -> None:
    s, rm = _sampled(name, poses, seed)
    world = build_world(s.map, s.robot.radius)
    lms = [(lm.x, lm.y) for lm in s.landmarks]
    for i, nd in enumerate(rm.nodes):
        if i >= 2:  # a waypoint's heading is that of the tree edge it was grown along
            assert any(e.target == i and abs(e.heading - nd.theta) < 1e-9 for e in rm.edges), nd.name
        expected = visible_landmarks(nd.pose, lms, s.sensor.range, s.sensor.fov, world.line_of_sight)
        assert nd.sees == tuple(sorted(s.landmarks[k].name for k in expected))


def test_start_and_goal_are_connected() -> None:
    for case in CASES:
        _, rm = _sampled(*case)
        reached, _ = shortest_from_start(rm, lambda e: e.length)
        assert rm.goal in reached


def test_same_seed_same_bytes_other_seed_other_roadmap() -> None:
    s = load_scenario("corridor")
    a = json.dumps(sample_roadmap(s).to_json(), indent=2)
    b = json.dumps(sample_roadmap(load_scenario("corridor")).to_json(), indent=2)
    c = json.dumps(sample_roadmap(s.with_planning(seed=s.planning.seed + 1)).to_json(), indent=2)
    assert a == b
    assert a != c
    assert Roadmap.from_json(json.loads(a)).to_json() == json.loads(a)


def _uniform_share(s: Scenario, n: int = 3000) -> float:
    """Monte Carlo share of uniformly drawn free poses (uniform heading) that see a landmark."""
    world = build_world(s.map, s.robot.radius)
    rng = np.random.default_rng(12345)
    minx, miny, maxx, maxy = world.bounds
    pts = rng.uniform((minx, miny), (maxx, maxy), size=(4 * n, 2))
    pts = pts[world.points_free(pts)][:n]
    th = rng.uniform(-math.pi, math.pi, len(pts))
    lms = [(lm.x, lm.y) for lm in s.landmarks]
    return float(np.mean([bool(visible_landmarks((x, y, t), lms, s.sensor.range, s.sensor.fov,
                                                 world.line_of_sight)) for (x, y), t in zip(pts, th)]))


def test_landmark_seeing_share_beats_uniform_sampling_on_the_corridor() -> None:
    s = load_scenario("corridor")
    shares = [landmark_share(sample_roadmap(s.with_planning(seed=k))) for k in range(8)]
    uniform = _uniform_share(s)
    assert 0.3 < uniform < 0.85  # the Monte Carlo itself is sane (4 landmarks, 4 m, 270 deg)
    assert np.mean(shares) > uniform + 0.04, (shares, uniform)
    assert min(shares) > uniform - 0.05, (shares, uniform)


def test_pull_and_push_change_the_roadmap() -> None:
    from dataclasses import replace

    s = load_scenario("corridor")
    # a shorter sensor range, so that not every pose of the corridor sees a landmark anyway
    s = replace(s, sensor=replace(s.sensor, range=2.5))

    lms = np.array([(lm.x, lm.y) for lm in s.landmarks])

    def close(**kw: float) -> float:
        """Share of poses within 1 m of a landmark (where the pull puts them)."""
        sc = replace(s, planning=replace(s.planning, sampler=replace(s.planning.sampler, **kw)))
        shares = []
        for k in range(6):
            xy = np.array([nd.xy for nd in sample_roadmap(sc.with_planning(seed=k)).nodes])
            d = np.hypot(xy[:, None, 0] - lms[None, :, 0], xy[:, None, 1] - lms[None, :, 1]).min(axis=1)
            shares.append(np.mean(d < 1.0))
        return float(np.mean(shares))

    # measured 0.44 against 0.08 (the share that *sees* a landmark is about the same, 0.46-0.48:
    # in this corridor most poses are in range anyway)
    assert close() > close(pull=0.0, push=0.0, landmark_poses=0) + 0.2


# --------------------------------------------------------------------------- max_neighbours

#: (scenario, poses, seed) where the default cap of 20 binds on some nodes (measured).
DENSE = [("corridor", 80, 0), ("corridor", 120, 0), ("office", 120, 2), ("ros_warehouse", 120, 1)]


@pytest.mark.parametrize("k", [1, 3, 20])
@pytest.mark.parametrize(("name", "poses", "seed"), DENSE)
def test_cap_keeps_the_symmetric_k_nearest_graph(name: str, poses: int, seed: int, k: int) -> None:
    s, rm = _sampled(name, poses, seed)
    world = _safe_world(s)
    xy = np.array([nd.xy for nd in rm.nodes])
    radius = s.planning.sampler.connect_radius
    candidates = _pairs(roadmap_edges(world, xy, radius))  # every free pair within the radius
    kept = _pairs(roadmap_edges(world, xy, radius, max_neighbours=k))
    assert kept == _symmetric_knn(xy, candidates, k)
    assert kept <= candidates
    for i in range(len(xy)):  # each node keeps (at least) its k nearest candidates
        mine = sorted((float(np.hypot(*(xy[j] - xy[i]))), j) for a, b in candidates if i in (a, b)
                      for j in [b if a == i else a])
        assert all(tuple(sorted((i, j))) in kept for _, j in mine[:k])
    # a dropped pair is beyond the k nearest of both of its ends
    rank = {}
    for i in range(len(xy)):
        mine = sorted((float(np.hypot(*(xy[j] - xy[i]))), j) for a, b in candidates if i in (a, b)
                      for j in [b if a == i else a])
        rank.update({(i, j): r for r, (_, j) in enumerate(mine)})
    for i, j in candidates - kept:
        assert rank[i, j] >= k and rank[j, i] >= k


@pytest.mark.parametrize(("name", "poses", "seed"), DENSE)
def test_default_cap_binds_and_keeps_tree_edges_and_connectivity(name: str, poses: int, seed: int) -> None:
    s, rm = _sampled(name, poses, seed)
    _, full = _sampled(name, poses, seed, None)
    assert s.planning.sampler.max_neighbours == 20
    assert _pairs(rm.edges) < _pairs(full.edges)  # the cap binds here ...
    # ... on the roadmap's edges only (headings are arrival headings, so they follow the edges)
    assert [(nd.name, nd.x, nd.y) for nd in rm.nodes] == [(nd.name, nd.x, nd.y) for nd in full.nodes]
    for i, nd in enumerate(rm.nodes[2:], start=2):  # the tree edge each waypoint grew along stays
        assert any(e.target == i and abs(e.heading - nd.theta) < 1e-9 for e in rm.edges), nd.name
    assert _reachable(len(rm.nodes), _pairs(rm.edges)) == set(range(len(rm.nodes)))


@pytest.mark.parametrize("seed", [0, 6])
def test_cap_of_one_still_connects_every_pose(seed: int) -> None:
    """With k = 1 the spanning RRT tree alone keeps every pose reachable from s."""
    s, rm = _sampled("corridor", 100, seed, 1)
    n = len(rm.nodes)
    assert _reachable(n, _pairs(rm.edges)) == set(range(n))
    assert len(_pairs(rm.edges)) >= n - 1
    for i, nd in enumerate(rm.nodes[2:], start=2):
        assert any(e.target == i and abs(e.heading - nd.theta) < 1e-9 for e in rm.edges), nd.name


@pytest.mark.parametrize("k", [1, 4])
def test_extra_pairs_always_stay_under_the_cap(k: int) -> None:
    s, rm = _sampled("corridor", 120, 0)
    world = _safe_world(s)
    xy = np.array([nd.xy for nd in rm.nodes])
    radius = s.planning.sampler.connect_radius
    kept = _pairs(roadmap_edges(world, xy, radius, max_neighbours=k))
    extra = {(0, 1), (3, 70), (5, 6)}
    with_extra = roadmap_edges(world, xy, radius, extra, max_neighbours=k)
    assert _pairs(with_extra) == kept | extra
    keys = [(e.source, e.target) for e in with_extra]
    assert keys == sorted(keys) and set(keys) == {(b, a) for a, b in keys}


@pytest.mark.parametrize(("xy", "expected"), [
    # node 0 has two candidates at the same distance (0.5): it keeps the lower index (1); node 2
    # prefers its own closer neighbour 4, so the pair (0, 2) is beyond k = 1 at both ends
    ([[2.0, 1.0], [1.5, 1.0], [2.5, 1.0], [1.2, 1.0], [2.8, 1.0]], [(0, 1), (1, 3), (2, 4)]),
    # the same points with 1 and 2 swapped: now node 0 keeps (0, 1) at x = 2.5
    ([[2.0, 1.0], [2.5, 1.0], [1.5, 1.0], [1.2, 1.0], [2.8, 1.0]], [(0, 1), (1, 4), (2, 3)]),
])
def test_ties_are_broken_by_the_neighbour_index(xy: list[list[float]], expected: list[tuple[int, int]]) -> None:
    s = load_scenario("corridor")
    world = build_world(s.map, s.robot.radius)
    pts = np.array(xy)
    assert len(_pairs(roadmap_edges(world, pts, 0.6))) == 4  # uncapped: every pair within 0.6 m
    assert sorted(_pairs(roadmap_edges(world, pts, 0.6, max_neighbours=1))) == expected
    assert sorted(_pairs(roadmap_edges(world, pts, 0.6, max_neighbours=2))) == \
        sorted(_pairs(roadmap_edges(world, pts, 0.6)))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "poses", "seed"), [*CASES, ("corridor", 200, 6)])
def test_null_and_a_cap_that_never_binds_agree(name: str, poses: int, seed: int) -> None:
    _, full = _sampled(name, poses, seed, None)
    _, huge = _sampled(name, poses, seed, 10**6)
    assert json.dumps(huge.to_json()) == json.dumps(full.to_json())


@pytest.mark.parametrize("name", ["corridor", "corridor_battery", "corridor_battery_low", "office", "ros_warehouse"])
def test_default_cap_does_not_change_the_bundled_roadmaps(name: str) -> None:
    """At the bundled poses and seeds no node has more than 20 free candidates."""
    s = load_scenario(name)
    a = json.dumps(sample_roadmap(s).to_json(), indent=2)
    b = json.dumps(sample_roadmap(_capped(s, None)).to_json(), indent=2)
    assert a == b
    if name.startswith("corridor"):
        assert len(json.loads(a)["edges"]) == 498


def test_capped_roadmap_is_deterministic() -> None:
    s = load_scenario("corridor").with_planning(poses=200)
    a = json.dumps(sample_roadmap(s).to_json(), indent=2)
    b = json.dumps(sample_roadmap(load_scenario("corridor").with_planning(poses=200)).to_json(), indent=2)
    assert a == b


@pytest.mark.slow
def test_cap_shrinks_the_dense_corridor() -> None:
    """Measured: corridor (seed 6) at m = 400 has 47 142 directed edges uncapped, 9 020 with k = 20."""
    s, rm = _sampled("corridor", 400, 6)
    _, full = _sampled("corridor", 400, 6, None)
    assert len(full.edges) > 40000
    assert len(rm.edges) < 12000
    assert len(rm.edges) <= 20 * len(rm.nodes) * 2  # each node adds at most k pairs, both directions
    assert rm.goal in _reachable(len(rm.nodes), _pairs(rm.edges), rm.start)
    assert max(sum(1 for _ in rm.out_edges[i]) for i in range(len(rm.nodes))) < \
        max(sum(1 for _ in full.out_edges[i]) for i in range(len(full.nodes)))


@pytest.mark.parametrize("k", [0, -3, 2.5, True, "many"])
def test_roadmap_edges_refuses_a_bad_cap(k) -> None:
    s = load_scenario("corridor")
    world = build_world(s.map, s.robot.radius)
    xy = np.array([[1.0, 1.0], [1.5, 1.0], [3.0, 1.0]])
    with pytest.raises(ValueError, match=r"max_neighbours must be an integer >= 1 or None, got "):
        roadmap_edges(world, xy, 1.0, max_neighbours=k)


def test_roadmap_edges_keeps_extra_pairs() -> None:
    s = load_scenario("corridor")
    world = build_world(s.map, s.robot.radius)
    xy = np.array([[1.0, 1.0], [1.5, 1.0], [3.0, 1.0]])
    edges = roadmap_edges(world, xy, 1.0, {(0, 2)})
    assert [(e.source, e.target) for e in edges] == [(0, 1), (0, 2), (1, 0), (2, 0)]


@pytest.mark.parametrize("seed", range(6))
def test_tight_budget_is_trimmed_to_a_valid_tree(seed: int) -> None:
    """With m barely above the s -> g path length, g joins late and the tree is trimmed to m."""
    s = load_scenario("corridor").with_planning(poses=14, seed=seed)
    rm = sample_roadmap(s)
    assert len(rm.nodes) == 14
    for i, nd in enumerate(rm.nodes[2:], start=2):
        assert any(e.target == i and abs(e.heading - nd.theta) < 1e-9 for e in rm.edges), nd.name
    reached, _ = shortest_from_start(rm, lambda e: e.length)
    assert rm.goal in reached


def test_shortest_path_names_the_unreachable_goal() -> None:
    from tmpgen.errors import SamplingError
    from tmpgen.roadmap.roadmap import shortest_path

    rm = sample_roadmap(load_scenario("corridor"))
    path = shortest_path(rm, lambda e: e.length)
    assert path[0] == rm.start and path[-1] == rm.goal
    assert all(any(e.target == b for e in rm.out_edges[a]) for a, b in zip(path, path[1:]))
    cut = Roadmap(scenario=rm.scenario, seed=rm.seed, nodes=rm.nodes,
                  edges=tuple(e for e in rm.edges if rm.goal not in (e.source, e.target)), start=rm.start, goal=rm.goal)
    with pytest.raises(SamplingError, match=r"roadmap of 'corridor': the goal g is not reachable from the start"):
        shortest_path(cut, lambda e: e.length)


# --------------------------------------------------------------------------- coverage, densify


@pytest.mark.parametrize("name", ["corridor", "office", "ros_warehouse"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_landmark_region_gets_poses(name: str, seed: int) -> None:
    """Phase 2: at least REGION_POSES poses within sensor range and line of sight of every
    landmark (the office's poster in room E and lamp in room D had none at several seeds)."""
    from tmpgen.roadmap.sampling import REGION_POSES

    s = load_scenario(name).with_planning(seed=seed)
    world = _safe_world(s)
    rm = sample_roadmap(s)
    assert len(rm.nodes) == s.planning.poses
    for lm in s.landmarks:
        inside = [nd for nd in rm.nodes if math.hypot(nd.x - lm.x, nd.y - lm.y) <= s.sensor.range
                  and world.line_of_sight(nd.xy, (lm.x, lm.y))]
        assert len(inside) >= REGION_POSES, lm.name


def test_densify_adds_poses_in_regions_and_near_failing_edges() -> None:
    s = load_scenario("office")
    rm = sample_roadmap(s)
    region = shapely.Point(8.5, 13.5).buffer(2.0)  # around the lamp, room D
    e = rm.edges[5]
    more = densify(s, rm, regions=[region], edges=[(e.source, e.target)], budget=6)
    assert len(more.nodes) == len(rm.nodes) + 6
    assert [(nd.name, nd.x, nd.y) for nd in more.nodes[:len(rm.nodes)]] == [(nd.name, nd.x, nd.y) for nd in rm.nodes]
    assert _pairs(rm.edges) <= _pairs(more.edges)  # every edge kept
    new = more.nodes[len(rm.nodes):]
    assert [nd.name for nd in new] == [f"wp{k}" for k in range(len(rm.nodes) - 1, len(rm.nodes) + 5)]
    assert sum(1 for nd in new if region.covers(shapely.Point(nd.xy))) == 3  # round robin: region, edge, ...
    seg = shapely.LineString([rm.nodes[e.source].xy, rm.nodes[e.target].xy])
    assert sum(1 for nd in new if seg.distance(shapely.Point(nd.xy)) <= 0.5 * s.planning.sampler.connect_radius) >= 3
    world = _safe_world(s)
    for ed in more.edges:
        assert world.segment_free(more.nodes[ed.source].xy, more.nodes[ed.target].xy)
    assert _reachable(len(more.nodes), _pairs(more.edges)) == set(range(len(more.nodes)))
    assert densify(s, rm, regions=[region], edges=[(e.source, e.target)], budget=6) == more  # deterministic
    assert densify(s, rm, budget=0) == rm


@pytest.mark.parametrize(("kw", "match"), [
    (dict(budget=-1), r"densify: budget must be an integer >= 0, got -1"),
    (dict(edges=[(0, 999)]), r"densify: edge \(0, 999\) names no roadmap node \(nodes: 40\)"),
])
def test_densify_errors(kw, match) -> None:
    s = load_scenario("corridor")
    with pytest.raises(ValueError, match=match):
        densify(s, sample_roadmap(s), **kw)


def test_geodesic_to_goes_round_the_walls() -> None:
    """The free-space distance behind a wall is the way round through the door, not the straight line."""
    from tmpgen.roadmap.sampling import GRID_CELL, geodesic_to

    s = load_scenario("office")
    world = build_world(s.map, s.robot.radius)
    field = geodesic_to(world, s.goal[:2])
    pts = np.array([s.goal[:2], (6.5, 5.0), (3.0, 5.0), (3.0, 7.5)])
    d = field(pts)
    assert d[0] == 0.0
    straight = np.hypot(pts[:, 0] - s.goal[0], pts[:, 1] - s.goal[1])
    assert np.all(d[1:] >= straight[1:] - 2 * GRID_CELL)  # never shorter than the straight line
    assert d[2] < d[1]  # room A: by its door (x 2.5-3.5) nearer than its east wall, which is nearer in a straight line
    assert straight[2] > straight[1]
    assert d[3] < d[2]  # through the door into the hallway
    inside = field(np.array([(3.0, 6.0 - 0.5), (3.0, 6.0 + 0.5)]))
    assert np.all(np.isfinite(inside))
