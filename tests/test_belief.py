"""tmpgen.belief.belief: the adapter from Scenario / Roadmap / WorldMap to the attachment library."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tmpgen.attachments import EdgeCache, propagate_path, trace_path
from tmpgen.belief.belief import PathBelief, belief_model, edge_beliefs, path_belief
from tmpgen.errors import ScenarioError
from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import detour_paths
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import load_scenario


@pytest.fixture(scope="module")
def corridor():
    sc = load_scenario("corridor")
    world = build_world(sc.map, sc.robot.radius)
    return sc, world, sample_roadmap(sc, world)


@pytest.fixture(scope="module")
def tables(corridor):
    sc, world, rm = corridor
    return edge_beliefs(sc, rm, world)


_random_paths = detour_paths  # shortest paths under randomly scaled edge lengths


def test_belief_model_reads_the_scenario(corridor):
    sc, world, _ = corridor
    m = belief_model(sc, world)
    assert m.landmarks == tuple((lm.x, lm.y) for lm in sc.landmarks)
    np.testing.assert_allclose(m.Q, sc.sensor.Q)
    assert m.fov == pytest.approx(math.radians(sc.sensor.fov_deg)) and m.max_range == sc.sensor.range
    n = sc.robot.noise
    assert (m.noise.trans_var, m.noise.drift, m.noise.turn) == (n.trans, n.drift, n.turn)
    np.testing.assert_allclose(m.sigma_ref, sc.belief.Sigma0)
    tr0 = float(np.trace(sc.belief.Sigma0))
    assert m.trace_range == pytest.approx((tr0 / 2, 20 * tr0))
    assert m.line_of_sight((5.0, 1.0), (5.0, 3.0)) is False  # through wall1


def test_edge_beliefs_cover_every_edge_sorted(corridor, tables):
    sc, world, rm = corridor
    assert list(tables) == sorted((e.source, e.target) for e in rm.edges)
    for (i, j), eb in list(tables.items())[:50]:
        e = rm.edge(i, j)
        assert eb.length == pytest.approx(e.length, abs=1e-9)
        assert eb.start == rm.nodes[i].pose and eb.end == rm.nodes[j].pose
        assert eb.n_steps == max(1, math.ceil(e.length / sc.planning.delta_trans - 1e-9))
        assert eb.nominal_time == pytest.approx(e.length / sc.planning.dfactor)


def test_edge_beliefs_are_deterministic(corridor, tables):
    sc, world, rm = corridor
    again = edge_beliefs(sc, rm, world)
    for k in tables:
        assert tables[k].trace_coeffs == again[k].trace_coeffs
        np.testing.assert_array_equal(tables[k].A, again[k].A)


def test_node_visibility_matches_the_sampler(corridor, tables):
    """A step ending on a node measures what the node's position sees facing the way the robot
    arrives: the sampler's ``sees`` when it arrives with the node's heading (its shortest-path
    edge, or any edge into the goal, which turns to the goal's heading)."""
    from tmpgen.attachments.sensing import visible_landmarks

    sc, world, rm = corridor
    names = [lm.name for lm in sc.landmarks]
    lms = [(lm.x, lm.y) for lm in sc.landmarks]
    same = 0
    for (i, j), eb in tables.items():
        end = eb.steps[-1].pose_after
        seen = tuple(sorted(names[v] for v in eb.steps[-1].visible))
        assert eb.steps[-1].visible == visible_landmarks(end, lms, sc.sensor.range, sc.sensor.fov, world.line_of_sight)
        if math.cos(end[2] - rm.nodes[j].theta) > 1 - 1e-12:
            assert seen == rm.nodes[j].sees
            same += 1
    assert same >= len(rm.nodes) - 1  # every node but s is reached along its own heading at least once


def test_occlusion_by_the_maps_walls(corridor):
    sc, world, _ = corridor
    m = replace(belief_model(sc, world), landmarks=((6.0, 2.6),))
    below = EdgeCache(m).get((5.0, 1.0, math.pi / 2), (6.0, 1.0, math.pi / 2), 1.0)
    assert below.steps[0].visible == ()
    above = EdgeCache(m).get((5.0, 3.0, -math.pi / 2), (6.0, 3.0, -math.pi / 2), 1.0)
    assert above.steps[0].visible == (0,)


def test_delta_trans_and_dfactor(corridor):
    sc, world, rm = corridor
    fine = edge_beliefs(sc, rm, world, delta_trans=0.5, trace_fit="family")
    sc2 = sc.with_planning(dfactor=2.0)
    coarse = edge_beliefs(sc2, rm, world, trace_fit="family")
    k = max(fine, key=lambda k: fine[k].length)
    L = fine[k].length
    assert fine[k].n_steps == math.ceil(L / 0.5 - 1e-9)
    assert coarse[k].n_steps == math.ceil(L / 2.0 - 1e-9)
    assert coarse[k].nominal_time == pytest.approx(L / 2.0)
    # the exact covariance barely depends on the discretisation along an unobserved edge
    unobs = [k for k in fine if fine[k].n_observed == 0 and coarse[k].n_observed == 0]
    S = sc.belief.Sigma0
    for k in unobs[:10]:
        np.testing.assert_allclose(np.trace(fine[k].apply(S)), np.trace(coarse[k].apply(S)), rtol=0.15)


def test_path_belief_by_names_and_indices(corridor, tables):
    sc, world, rm = corridor
    path = _random_paths(rm, 1, 0)[0]
    by_idx = path_belief(sc, rm, world, path, tables=tables)
    by_name = path_belief(sc, rm, world, [rm.nodes[i].name for i in path], tables=tables)
    assert isinstance(by_idx, PathBelief) and by_idx.nodes == tuple(path) == by_name.nodes
    assert by_idx.goal_trace == pytest.approx(by_name.goal_trace)
    assert len(by_idx.covariances) == len(path)
    assert len(by_idx.step_covariances) == 1 + sum(e.n_steps for e in by_idx.edges)
    np.testing.assert_allclose(by_idx.covariances[-1], by_idx.step_covariances[-1], rtol=1e-9)
    assert by_idx.length == pytest.approx(sum(rm.edge(a, b).length for a, b in zip(path, path[1:])))
    assert by_idx.approx_traces[0] == by_idx.traces[0] == pytest.approx(float(np.trace(sc.belief.Sigma0)))
    # without tables: the same exact covariances from a fresh cache
    plain = path_belief(sc, rm, world, path)
    np.testing.assert_allclose(plain.covariances[-1], by_idx.covariances[-1], rtol=1e-12)


@pytest.mark.parametrize("path, match", [
    (["s", "nowhere"], r"corridor\.yaml: path: unknown roadmap node 'nowhere'"),
    ([], r"path: must name at least one node"),
])
def test_path_belief_errors(corridor, path, match):
    sc, world, rm = corridor
    with pytest.raises(ScenarioError, match=match):
        path_belief(sc, rm, world, path)


def test_path_belief_rejects_a_non_edge(corridor):
    sc, world, rm = corridor
    linked = {e.target for e in rm.out_edges[rm.start]}
    far = next(i for i in range(len(rm.nodes)) if i not in linked and i != rm.start)
    with pytest.raises(ScenarioError, match=rf"path: no roadmap edge {rm.start} -> {far}"):
        path_belief(sc, rm, world, [rm.start, far])


def test_bad_trace_fit_option(corridor):
    sc, world, rm = corridor
    with pytest.raises(ScenarioError, match=r"trace_fit: must be 'paths' or 'family', got 'magic'"):
        edge_beliefs(sc, rm, world, trace_fit="magic")


@pytest.mark.slow
def test_trace_mode_error_on_random_paths(corridor, tables):
    """The trace-mode goal trace against the exact EKF along 150 random roadmap paths: the fit on
    arrival priors is much better than the fit on the scaled initial covariance."""
    sc, world, rm = corridor
    family = edge_beliefs(sc, rm, world, trace_fit="family")
    S0 = sc.belief.Sigma0
    tr0 = float(np.trace(S0))
    errs = {"paths": [], "family": []}
    for p in _random_paths(rm, 150, 99):
        keys = list(zip(p, p[1:]))
        exact = np.trace(propagate_path(S0, [tables[k] for k in keys])[-1])
        for name, tab in (("paths", tables), ("family", family)):
            errs[name].append(abs(trace_path(tr0, [tab[k] for k in keys])[-1] - exact) / exact)
    assert np.mean(errs["paths"]) < 0.25  # 0.17 on the bundled corridor (see docs/attachments.md)
    # measured 0.071 vs 0.098 (with the heading model of docs/attachments.md; 0.5x before it,
    # when every edge's final turn to the node heading gave the family's shape more heading variance)
    assert np.mean(errs["paths"]) < 0.85 * np.mean(errs["family"])


def test_vectorised_line_of_sight_agrees_with_the_map(corridor):
    from tmpgen.belief.belief import line_of_sight_many

    sc, world, _ = corridor
    rng = np.random.default_rng(5)
    a = np.column_stack([rng.uniform(0, 18, 400), rng.uniform(0, 4, 400)])
    b = np.column_stack([rng.uniform(0, 18, 400), rng.uniform(0, 4, 400)])
    a[:5] = b[:5]  # zero-length segments
    a[5], b[5] = (5.0, 1.9), (7.0, 1.9)  # along wall1's surface: touching is allowed
    got = line_of_sight_many(world)(a, b)
    expect = [world.line_of_sight(tuple(p), tuple(q)) for p, q in zip(a, b)]
    assert got.tolist() == expect
    assert 50 < sum(expect) < 395  # both outcomes occur


def test_zero_initial_covariance_gets_a_positive_definite_reference(corridor):
    sc, world, rm = corridor
    zero = replace(sc, belief=replace(sc.belief, sigma0=((0.0, 0.0, 0.0),) * 3))
    m = belief_model(zero, world)
    assert np.linalg.eigvalsh(np.asarray(m.sigma_ref)).min() > 0
    tabs = edge_beliefs(zero, rm, world)
    path = _random_paths(rm, 1, 3)[0]
    pb = path_belief(zero, rm, world, path, tables=tabs)
    assert pb.traces[0] == 0.0 and pb.goal_trace > 0


def test_tables_in_edge_order_names_a_missing_edge():
    from tmpgen.belief.belief import tables_in_edge_order
    from tmpgen.errors import CompileError, PlannerError

    rm = sample_roadmap(load_scenario("corridor"))
    tables = {(e.source, e.target): i for i, e in enumerate(rm.edges)}
    pairs = tables_in_edge_order(rm, tables, CompileError)
    assert [(e.source, e.target) for e, _ in pairs] == sorted(tables)
    assert all(tables[(e.source, e.target)] == tb for e, tb in pairs)
    first = min(tables)
    del tables[first]
    for err in (CompileError, PlannerError):
        with pytest.raises(err, match=rf"no belief tables for roadmap edge {rm.nodes[first[0]].name} -> "
                                      rf"{rm.nodes[first[1]].name}$"):
            tables_in_edge_order(rm, tables, err)
