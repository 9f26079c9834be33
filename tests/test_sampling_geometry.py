"""Property tests of the sampler on geometric edge cases: thin walls, narrow doors, closed rooms."""

from __future__ import annotations

import math

import pytest
import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon

from tmpgen.errors import SamplingError
from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import shortest_from_start
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import SamplerConfig, Scenario, scenario_from_dict

RADIUS = 0.2
SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def room(obstacles: list[list[list[float]]], *, start=(1.0, 2.0), goal=(9.0, 2.0), poses: int = 25,
         seed: int = 0, max_iterations: int = 4000, landmark=(2.0, 3.8)) -> Scenario:
    """A 10 m x 4 m room with the given obstacle polygons and one landmark."""
    return scenario_from_dict({
        "name": "hyp",
        "map": {"boundary": [[0, 0], [10, 0], [10, 4], [0, 4]],
                "obstacles": [{"name": f"o{i}", "polygon": p} for i, p in enumerate(obstacles)]},
        "robot": {"radius": RADIUS, "noise": {"trans": 0.004, "drift": 0.0015}},
        "sensor": {"range": 2.5, "range_std": 0.05, "bearing_std_deg": 2.0},
        "landmarks": [{"name": "lm1", "x": landmark[0], "y": landmark[1]}],
        "belief": {"mu0": [start[0], start[1], 0.0], "sigma0": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]},
        "goal": [goal[0], goal[1], 0.0],
        "planning": {"poses": poses, "seed": seed,
                     "sampler": {"step": 1.0, "connect_radius": 3.0, "max_iterations": max_iterations}},
    }, source="hyp.yaml")


def wall_with_door(x: float, thickness: float, door_y: float, door: float) -> list[list[list[float]]]:
    """A vertical wall at x (full height) with a door [door_y, door_y + door]."""
    x0, x1 = x - thickness / 2, x + thickness / 2
    parts = []
    sliver = 1e-6  # a wall piece thinner than this is no wall (the loader refuses zero-area polygons)
    if door_y > sliver:
        parts.append([[x0, 0], [x1, 0], [x1, door_y], [x0, door_y]])
    if door_y + door < 4 - sliver:
        parts.append([[x0, door_y + door], [x1, door_y + door], [x1, 4], [x0, 4]])
    return parts


def assert_collision_free(s: Scenario, rm) -> None:
    free = Polygon(s.map.boundary).difference(shapely.union_all([Polygon(o.polygon) for o in s.map.obstacles]))
    r = s.robot.radius - 1e-3
    for e in rm.edges:
        if e.source < e.target:
            seg = LineString([rm.nodes[e.source].xy, rm.nodes[e.target].xy])
            assert free.covers(seg.buffer(r)), (rm.nodes[e.source].name, rm.nodes[e.target].name)


@pytest.mark.slow
@SETTINGS
@given(thickness=st.floats(0.005, 0.3), x=st.floats(3.0, 7.0), door_y=st.floats(0.0, 3.0),
       seed=st.integers(0, 50))
def test_thin_wall_with_wide_door_never_crossed(thickness: float, x: float, door_y: float, seed: int) -> None:
    door = 1.0
    s = room(wall_with_door(x, thickness, door_y, door), seed=seed, poses=40)
    rm = sample_roadmap(s)
    assert_collision_free(s, rm)
    # every edge that gets from one side of the wall to the other passes through the door
    for e in rm.edges:
        a, b = rm.nodes[e.source], rm.nodes[e.target]
        if (a.x - x) * (b.x - x) < 0:
            y_cross = a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x)
            assert door_y + RADIUS - 1e-3 <= y_cross <= door_y + door - RADIUS + 1e-3


@SETTINGS
@given(door=st.floats(0.0, 2 * RADIUS - 0.01), door_y=st.floats(0.5, 3.0), thickness=st.floats(0.01, 0.3))
def test_door_narrower_than_the_robot_disconnects(door: float, door_y: float, thickness: float) -> None:
    s = room(wall_with_door(5.0, thickness, door_y, door))
    with pytest.raises(SamplingError, match=r"^hyp\.yaml: start and goal are not connected"):
        sample_roadmap(s)


@SETTINGS
@given(half=st.floats(0.3, 0.9), thickness=st.floats(0.01, 0.2))
def test_start_enclosed_by_walls(half: float, thickness: float) -> None:
    cx, cy = 2.0, 2.0
    o, i = half + thickness, half
    ring = [[cx - o, cy - o], [cx + o, cy - o], [cx + o, cy + o], [cx - o, cy + o]]
    hole = [[cx - i, cy - i], [cx - i, cy + i], [cx + i, cy + i], [cx + i, cy - i]]
    # the closed box as four wall polygons around the start
    walls = [
        [ring[0], ring[1], [cx + o, cy - i], [cx - o, cy - i]],
        [[cx - o, cy + i], [cx + o, cy + i], ring[2], ring[3]],
        [[cx - o, cy - i], hole[0], hole[1], [cx - o, cy + i]],
        [hole[3], [cx + o, cy - i], [cx + o, cy + i], hole[2]],
    ]
    s = room(walls, start=(cx, cy))
    with pytest.raises(SamplingError, match=r"start and goal are not connected: the goal \(9, 2\) is not in the free region"):
        sample_roadmap(s)


@SETTINGS
# the door must pass the robot with the sampler's clearance margin on both sides
@pytest.mark.slow
@given(gap=st.floats(2 * (RADIUS + SamplerConfig().clearance) + 0.15, 1.2), seed=st.integers(0, 20))
def test_narrow_door_just_wider_than_the_robot_is_found(gap: float, seed: int) -> None:
    s = room(wall_with_door(5.0, 0.1, 1.5, gap), seed=seed, poses=60, max_iterations=20000)
    rm = sample_roadmap(s)
    assert len(rm.nodes) == 60
    assert_collision_free(s, rm)


def test_budget_too_small_to_reach_the_goal() -> None:
    s = room([], poses=3)  # s, g and one waypoint cannot bridge 8 m with 1 m steps
    with pytest.raises(SamplingError, match=r"^hyp\.yaml: start and goal are not connected in the roadmap with "
                                            r"planning\.poses = 3: the tree path from s to g needed \d+ poses"):
        sample_roadmap(s)


def test_iteration_cap_reached_before_the_goal() -> None:
    s = room(wall_with_door(5.0, 0.1, 1.5, 0.6), max_iterations=5)
    with pytest.raises(SamplingError, match=r"the tree from s did not reach g in planning\.sampler\.max_iterations = 5"):
        sample_roadmap(s)


def test_world_free_matches_polygons() -> None:
    s = room(wall_with_door(5.0, 0.1, 1.0, 1.0))
    world = build_world(s.map, s.robot.radius)
    assert world.free.area == pytest.approx(40 - 0.1 * 3.0)
    assert world.pose_free(1.0, 2.0) and not world.pose_free(5.0, 3.0) and not world.pose_free(5.0, 2.25)
    assert world.pose_free(5.0, 1.5)  # centre of the door
    assert not world.line_of_sight((4.0, 3.0), (6.0, 3.0)) and world.line_of_sight((4.0, 1.5), (6.0, 1.5))
    assert math.isclose(world.clearance(1.0, 2.0), 1.0)


def test_no_landmarks_plain_rrt() -> None:
    from dataclasses import replace

    s = replace(room([]), landmarks=())
    rm = sample_roadmap(s)
    assert len(rm.nodes) == 25 and all(nd.sees == () for nd in rm.nodes)
    assert_collision_free(s, rm)


@pytest.mark.slow
@SETTINGS
@given(seed=st.integers(0, 10_000))
def test_any_seed_is_deterministic_and_valid(seed: int) -> None:
    s = room(wall_with_door(5.0, 0.2, 0.5, 1.5), seed=seed)
    a, b = sample_roadmap(s), sample_roadmap(s)
    assert a == b
    assert_collision_free(s, a)


@pytest.mark.slow
@SETTINGS
@given(seed=st.integers(0, 10_000), k=st.integers(1, 25))
def test_capped_roadmap_is_a_connected_subgraph_through_the_door(seed: int, k: int) -> None:
    """``max_neighbours`` only drops edges: same poses, still collision-free, every pose reachable."""
    from dataclasses import replace

    full = room(wall_with_door(5.0, 0.1, 1.5, 1.0), seed=seed, poses=80)
    full = replace(full, planning=replace(full.planning, sampler=replace(full.planning.sampler, max_neighbours=None)))
    capped = replace(full, planning=replace(full.planning, sampler=replace(full.planning.sampler, max_neighbours=k)))
    a, b = sample_roadmap(capped), sample_roadmap(full)
    assert [(nd.name, nd.x, nd.y) for nd in a.nodes] == [(nd.name, nd.x, nd.y) for nd in b.nodes]
    pairs = {(e.source, e.target) for e in a.edges}
    assert pairs <= {(e.source, e.target) for e in b.edges}
    assert_collision_free(capped, a)
    reached, _ = shortest_from_start(a, lambda e: e.length)
    assert set(reached) == set(range(len(a.nodes)))
    # a pose has at most k kept neighbours of its own, plus the pairs its neighbours keep and the tree edges
    assert len(pairs) <= 2 * (k * len(a.nodes) + len(a.nodes) - 1)


def _crossings(rm, x: float) -> int:
    """Edges that reach the wall's line x from either side or lie on it.  A pose can sit on the line
    only in the doorway (the wall keeps every other pose at the robot's radius plus the clearance),
    so a route through a doorway pose counts: seed 3 with a 0.81 m door at y 1.75 puts wp3 at
    x = 5.0 exactly, and no edge had its ends strictly on opposite sides."""
    return sum(1 for e in rm.edges if (rm.nodes[e.source].x - x) * (rm.nodes[e.target].x - x) <= 0)


@SETTINGS
@given(door=st.floats(0.7, 1.2), door_y=st.floats(0.3, 2.5), seed=st.integers(0, 10_000))
@example(door=0.8125, door_y=1.75, seed=3)  # the route runs through a pose on the wall's line
def test_a_narrow_door_to_a_landmark_room_gets_edges_through_it(door: float, door_y: float, seed: int) -> None:
    """Start and goal in the left room, the only landmark behind a narrow door (down to 0.1 m of
    play for the robot and the sampler's clearance): the landmark region gets poses, so the door
    gets edges through it, whatever the seed (phase 2 walks the free grid through the door)."""
    s = room(wall_with_door(5.0, 0.1, door_y, door), start=(1.0, 1.0), goal=(3.5, 3.0), seed=seed, poses=30,
             landmark=(8.5, 2.0))
    rm = sample_roadmap(s)
    assert_collision_free(s, rm)
    assert _crossings(rm, 5.0) > 0
    assert sum(1 for nd in rm.nodes if nd.x > 5.0 and math.hypot(nd.x - 8.5, nd.y - 2.0) <= 2.5) >= 2

