"""The heading model of a move (docs/attachments.md, "The move"): turn to the edge direction, drive,
turn to the goal's heading only on the edges into the goal.  Measured by the turn variance the
planning tables inject along roadmap paths, against the paths' own direction changes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tmpgen.attachments import propagate_path
from tmpgen.attachments.sensing import wrap_angle
from tmpgen.belief.belief import edge_beliefs
from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import detour_paths, shortest_path
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import load_scenario


def _real_turns(sc, rm, path) -> float:
    """Sum of squared turns a robot following ``path`` makes: from mu0's heading onto the first
    edge, at every node from the arriving edge onto the leaving one, and onto the goal's heading."""
    th, total = float(sc.start[2]), 0.0
    for a, b in zip(path, path[1:]):
        h = math.atan2(rm.nodes[b].y - rm.nodes[a].y, rm.nodes[b].x - rm.nodes[a].x)
        total += wrap_angle(h - th) ** 2
        th = h
    return total + wrap_angle(float(sc.goal[2]) - th) ** 2


def _injected(tables, path) -> float:
    return sum(st.u[0] ** 2 + st.u[2] ** 2 for a, b in zip(path, path[1:]) for st in tables[(a, b)].steps)


@pytest.fixture(scope="module", params=["corridor", "office", "ros_warehouse"])
def bundled(request):
    sc = load_scenario(request.param)
    world = build_world(sc.map, sc.robot.radius)
    rm = sample_roadmap(sc, world)
    return sc, world, rm, edge_beliefs(sc, rm, world)


def test_shortest_path_injects_exactly_its_own_turns(bundled):
    """Along the shortest s -> g path the tables turn exactly as the path does (one turn per node);
    the model before this one injected 22.2 rad^2 on the corridor where the path turns 1.7."""
    sc, _, rm, tables = bundled
    path = shortest_path(rm, lambda e: e.length)
    assert _injected(tables, path) == pytest.approx(_real_turns(sc, rm, path), rel=1e-9, abs=1e-12)


def test_detours_inject_about_their_own_turns(bundled):
    """On other paths a node's turn is measured from its shortest-path arrival heading: measured
    0.79-0.98 of the real turn variance on average over 40 random detours (was 2.7-3.3x)."""
    sc, _, rm, tables = bundled
    paths = detour_paths(rm, 40, 3)
    injected = sum(_injected(tables, p) for p in paths)
    real = sum(_real_turns(sc, rm, p) for p in paths)
    assert 0.6 * real < injected < 1.2 * real, (injected, real)


def test_heading_variance_oracle_without_landmarks(bundled):
    """With no landmark the heading is a sum of independent noises (theta' = theta + rot1 + rot2):
    s33 at the goal = s33_0 + turn * sum(rot^2) + 2 drift L exactly, whatever the path; with the
    path's real turns on the shortest path."""
    sc, world, rm, _ = bundled
    blind = replace(sc, landmarks=())
    tables = edge_beliefs(blind, rm, world)
    nz = sc.robot.noise
    for path in [shortest_path(rm, lambda e: e.length)] + detour_paths(rm, 5, 7):
        S = propagate_path(sc.belief.Sigma0, [tables[k] for k in zip(path, path[1:])])[-1]
        L = sum(rm.edge(a, b).length for a, b in zip(path, path[1:]))
        expect = sc.belief.Sigma0[2, 2] + nz.turn * _injected(tables, path) + 2 * nz.drift * L
        assert S[2, 2] == pytest.approx(expect, rel=1e-9)
    path = shortest_path(rm, lambda e: e.length)
    S = propagate_path(sc.belief.Sigma0, [tables[k] for k in zip(path, path[1:])])[-1]
    L = sum(rm.edge(a, b).length for a, b in zip(path, path[1:]))
    assert S[2, 2] == pytest.approx(sc.belief.Sigma0[2, 2] + nz.turn * _real_turns(sc, rm, path) + 2 * nz.drift * L,
                                    rel=1e-9)


def test_node_headings_are_shortest_path_arrival_headings(bundled):
    sc, _, rm, _ = bundled
    from tmpgen.roadmap.roadmap import shortest_from_start

    _, prev = shortest_from_start(rm, lambda e: e.length)
    assert rm.nodes[rm.start].theta == pytest.approx(sc.start[2])
    assert rm.nodes[rm.goal].theta == pytest.approx(sc.goal[2])
    for i, nd in enumerate(rm.nodes):
        if i not in (rm.start, rm.goal):
            assert np.cos(nd.theta - rm.edge(prev[i], i).heading) == pytest.approx(1.0)
