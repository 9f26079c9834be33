"""The potential-field RRT roadmap: structure, collision-freedom, determinism, landmark bias."""

from __future__ import annotations

import json
import math
from functools import cache

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from tmpgen.attachments.sensing import visible_landmarks
from tmpgen.geometry import build_world, with_clearance
from tmpgen.roadmap import Roadmap
from tmpgen.sampling import landmark_share, roadmap_edges, sample_roadmap
from tmpgen.scenario import Scenario, load_scenario

#: Tolerance of the collision checks below: ``world.safe`` approximates the eroded free space with
#: 16 chords per quarter circle, so it may reach r (1 - cos(pi / 32)) < 1 mm into the clearance.
TOL = 1e-3

CASES = [("corridor", 40, 1), ("corridor", 40, 4), ("office", 120, 2), ("ros_warehouse", 60, 1)]


@cache
def _sampled(name: str, poses: int, seed: int) -> tuple[Scenario, Roadmap]:
    s = load_scenario(name).with_planning(poses=poses, seed=seed)
    return s, sample_roadmap(s)


def _free_space(s: Scenario):
    """Free space rebuilt from the scenario's polygons, independently of ``tmpgen.geometry``."""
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
def test_edges_are_all_free_pairs_within_radius(name: str, poses: int, seed: int) -> None:
    s, rm = _sampled(name, poses, seed)
    # edges keep the sampler's clearance beyond the radius (start and goal only need the radius)
    world = with_clearance(build_world(s.map, s.robot.radius), s.planning.sampler.clearance,
                           (s.start[:2], s.goal[:2]))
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
        seen, todo = {rm.start}, [rm.start]
        while todo:
            for e in rm.out_edges[todo.pop()]:
                if e.target not in seen:
                    seen.add(e.target)
                    todo.append(e.target)
        assert rm.goal in seen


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

    def share(**kw: float) -> float:
        sc = replace(s, planning=replace(s.planning, sampler=replace(s.planning.sampler, **kw)))
        return float(np.mean([landmark_share(sample_roadmap(sc.with_planning(seed=k))) for k in range(6)]))

    assert share() > share(pull=0.0, push=0.0, landmark_poses=0)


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
    assert_reach = {rm.start}
    frontier = [rm.start]
    while frontier:
        for e in rm.out_edges[frontier.pop()]:
            if e.target not in assert_reach:
                assert_reach.add(e.target)
                frontier.append(e.target)
    assert rm.goal in assert_reach
