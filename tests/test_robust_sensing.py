"""The robust sensing model (docs/attachments.md, "Robust sensing"; issue 24, point 1).

Oracles: brute force for the margins (every position within ``m_pos`` of the pose measures the
landmark, checked with the map's own line of sight), monotonicity of the rule, and the soundness
property the planner relies on -- along random walks of the roadmap whose entry covariances meet
every edge's chance rows, the validator's robust EKF at the actual belief is never larger than the
tables' (Loewner order) -- on a bundled scenario and on random maps (Hypothesis)."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st

from tmpgen.attachments.sensing import (GEOM_COLUMNS, GEOM_DIST, GEOM_FOV, GEOM_RANGE, GEOM_REST, GEOM_SHADOW, GEOM_U,
                                        position_margin, robust_counts, sensing_geometry, sensing_margins, visible)
from tmpgen.belief.belief import belief_model, edge_beliefs, path_belief
from tmpgen.belief.chance import roadmap_chance
from tmpgen.errors import SamplingError
from tmpgen.scenario.geometry import build_world, wall_segments
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
#: Loewner-order tolerance of the soundness property (the two propagations round differently).
LOEWNER_TOL = 1e-9


def _robust(sc):
    return dataclasses.replace(sc, sensor=dataclasses.replace(sc.sensor, robust=True))


@pytest.fixture(scope="module")
def lanes():
    return _robust(load_scenario(resolve_scenario_path("detour_lanes")))


def test_margins_against_brute_force(lanes) -> None:
    """Every position on circles of radius up to ``m_pos`` around a pose sees the landmark within
    range; a pose just beyond the range edge has a negative margin."""
    world = build_world(lanes.map, lanes.robot.radius)
    lms = np.array([(lm.x, lm.y) for lm in lanes.landmarks])
    rng = np.random.default_rng(0)
    minx, miny, maxx, maxy = world.safe.bounds
    pts, ids = [], []
    while len(pts) < 300:
        p = rng.uniform([minx, miny], [maxx, maxy])
        i = int(rng.integers(len(lms)))
        if world.safe.contains(__import__("shapely").Point(p)) and visible(
                (p[0], p[1], 0.0), lms[i], lanes.sensor.range, 2 * math.pi, world.line_of_sight):
            pts.append(p)
            ids.append(i)
    m_pos, m_fov = sensing_margins(np.array(pts), lms, np.array(ids), lanes.sensor.range, 2 * math.pi,
                                   wall_segments(world))
    assert np.all(np.isinf(m_fov)) and np.all(m_pos >= -1e-12)
    ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    for p, i, m in zip(pts, ids, m_pos):
        for rad in (0.5 * m, 0.999 * m):
            for a in ang:
                q = (p[0] + rad * math.cos(a), p[1] + rad * math.sin(a), 0.0)
                assert visible(q, lms[i], lanes.sensor.range, 2 * math.pi, world.line_of_sight), (p, i, m, q)
    far = sensing_margins(np.array([[0.0, 0.0]]), np.array([[3.5, 0.0]]), np.array([0]), 3.0, 2 * math.pi)[0]
    assert far[0] == pytest.approx(-0.5)


def test_bearing_margin() -> None:
    """fov 90 degrees, heading 0, landmark at 30 degrees: 15 degrees of margin."""
    _, m_fov = sensing_margins(np.array([[0.0, 0.0]]), np.array([[math.cos(math.pi / 6), math.sin(math.pi / 6)]]),
                               np.array([0]), 3.0, math.pi / 2, headings=np.array([0.0]))
    assert m_fov[0] == pytest.approx(math.pi / 12, rel=1e-12)
    with pytest.raises(ValueError, match="needs the poses' headings"):
        sensing_margins(np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([0]), 3.0, math.pi / 2)


def _geom_row(dist: float, ang: float, m_fov: float, shadow: float = math.inf, shadow_ang: float = 0.0,
              rest: float = math.inf, reach: float = 3.0) -> np.ndarray:
    g = np.zeros(GEOM_COLUMNS)
    g[GEOM_RANGE], g[GEOM_DIST], g[GEOM_U] = reach, dist, (math.cos(ang), math.sin(ang))
    for d_col, n_col in GEOM_SHADOW:
        g[d_col] = math.inf
    g[GEOM_SHADOW[0][0]], g[GEOM_SHADOW[0][1]] = shadow, (math.cos(shadow_ang), math.sin(shadow_ang))
    g[GEOM_REST], g[GEOM_FOV] = rest, m_fov
    return g


@given(st.floats(0.01, 2.0), st.floats(0.0, 1.0), st.floats(0.05, 2.9), st.floats(0.0, 6.28), st.floats(0.01, 3.0),
       st.floats(0.05, 3.0), st.floats(0.05, 3.0))
@settings(max_examples=200, deadline=None)
def test_rule_is_monotone(sx: float, shrink: float, dist: float, ang: float, m_fov: float, shadow: float,
                          rest: float) -> None:
    """A measurement counted at C is counted at every smaller covariance (the induction step of
    the soundness argument)."""
    C = np.diag([sx, 0.5 * sx, 0.1 * sx]) + 0.01 * sx
    smaller = C * shrink
    g = _geom_row(dist, ang, m_fov, shadow, ang + 1.0, rest)[None]
    a = robust_counts(C[None], g, 3.0)[0]
    b = robust_counts(smaller[None], g, 3.0)[0]
    assert b or not a


def test_rule_against_brute_force(lanes) -> None:
    """Oracle for the rule: wherever it counts a measurement at a covariance, every point of the
    k-sigma ellipse's boundary and of a grid inside it is within range of the landmark and sees it
    (the map's own line of sight); and it counts beyond the isotropic margin where the ellipse is
    thin towards the landmark (what the directional tests buy)."""
    import shapely

    world = build_world(lanes.map, lanes.robot.radius)
    lms = np.array([(lm.x, lm.y) for lm in lanes.landmarks])
    rng = np.random.default_rng(1)
    minx, miny, maxx, maxy = world.safe.bounds
    k, r = 3.0, lanes.sensor.range
    counted = beyond = 0
    ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    unit = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    inner = np.array([(a, b) for a in np.linspace(-1, 1, 7) for b in np.linspace(-1, 1, 7) if a * a + b * b <= 1])
    tries = 0
    while counted < 150 and tries < 20_000:
        tries += 1
        p = rng.uniform([minx, miny], [maxx, maxy])
        i = int(rng.integers(len(lms)))
        if not (world.safe.contains(shapely.Point(p)) and visible((p[0], p[1], 0.0), lms[i], r, 2 * math.pi,
                                                                   world.line_of_sight)):
            continue
        geom = sensing_geometry(p[None], lms, np.array([i]), r, 2 * math.pi, wall_segments(world))
        A = rng.normal(size=(2, 2)) * rng.uniform(0.02, 0.5)
        C = np.eye(3) * 1e-4
        C[:2, :2] += A @ A.T
        if not robust_counts(C[None], geom, k)[0]:
            continue
        counted += 1
        w, V = np.linalg.eigh(C[:2, :2])
        pts = np.concatenate([unit, inner]) @ (V * (k * np.sqrt(np.maximum(w, 0.0)))).T + p
        for q in pts:
            assert visible((q[0], q[1], 0.0), lms[i], r, 2 * math.pi, world.line_of_sight), (p, i, C, q)
        beyond += k * math.sqrt(w[-1]) > position_margin(geom)[0]
    assert counted >= 150 and beyond > 0


def _edge_checks(sc) -> tuple[int, int, float]:
    """Per usable edge whose tables count a measurement: entry covariances ``S`` (the rows'
    reference scaled by 1/16 ... 4) that the rows admit, and ``S_rob`` = ``S`` and ``S / 2`` (an
    actual belief at most the planned one: the induction hypothesis along a path); per step the
    tables' covariance from ``S`` against the robust EKF's from ``S_rob``.  Returns (edges with
    counted measurements, entries checked, the worst min eigenvalue of planned - robust)."""
    world = build_world(sc.map, sc.robot.radius)
    rm = sample_roadmap(sc, world)
    tables = edge_beliefs(sc, rm, world)
    ct = roadmap_chance(sc, rm, world, tables)
    model = belief_model(sc, world)
    edges = checked = 0
    worst = math.inf
    for key in sorted(tables):
        eb = tables[key]
        if not ct.usable(key) or not any(s.visible for s in eb.steps):
            continue
        edges += 1
        ref = np.asarray(ct[key].reference, dtype=float)
        for scale in (1 / 16, 1 / 4, 1.0, 2.0, 4.0):
            S = ref * scale
            if not ct[key].allows(S):
                continue
            plan_steps = eb.propagate(S)
            for shrink in (1.0, 0.5):
                rob_steps, _ = eb.propagate_robust(S * shrink, float(model.robust_k), model.Q)
                checked += 1
                for A, B in zip(plan_steps, rob_steps):
                    worst = min(worst, float(np.linalg.eigvalsh(A - B)[0]))
    return edges, checked, worst


def test_planned_covariance_bounds_the_robust_ekf(lanes) -> None:
    edges, checked, worst = _edge_checks(lanes)
    assert edges > 20 and checked > 2 * edges
    assert worst >= -LOEWNER_TOL


def test_the_nominal_plan_on_the_sensing_edge_is_flawed(lanes) -> None:
    """The issue's plan (s wp2 wp3 wp4 wp26 wp15 g, found under the paper's model): its only
    measurement has a 0.055 m margin; the robust EKF drops it and the goal trace passes eta."""
    world = build_world(lanes.map, lanes.robot.radius)
    rm = sample_roadmap(lanes, world)
    path = ["s", "wp2", "wp3", "wp4", "wp26", "wp15", "g"]
    nominal = path_belief(dataclasses.replace(lanes, sensor=dataclasses.replace(lanes.sensor, robust=False)),
                          rm, world, path)
    robust = path_belief(lanes, rm, world, path)
    assert nominal.goal_trace < lanes.planning.eta < robust.goal_trace
    assert robust.dropped == 1 and nominal.dropped == 0


sys.path.insert(0, str(ROOT / "benchmarks"))
from random_maps import random_scenario  # noqa: E402


@given(st.integers(0, 10_000))
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
def test_soundness_on_random_maps(seed: int) -> None:
    sc = _robust(scenario_from_dict(random_scenario(seed), source=f"random-{seed}.yaml"))
    try:
        _, _, worst = _edge_checks(sc)
    except SamplingError:  # a map whose blocks separate start and goal: no roadmap to check
        reject()
    assert worst >= -LOEWNER_TOL


def test_no_robust_plan_names_the_dropped_measurements(tmp_path) -> None:
    """detour_lanes at m = 40 has no plan when every counted measurement must arrive with 3-sigma
    confidence (``robust_k: 3``; docs/notes/2026-12-22-robust-sensing.md): exit 2, and the message
    says what robust sensing dropped, naming landmarks, edges and margins."""
    from tmpgen.pipeline import run

    p = tmp_path / "lanes.yaml"
    p.write_text("extends: detour_lanes\nname: lanes\nsensor: {robust: true, robust_k: 3}\n")
    done = run(p, output=tmp_path / "D", planner="exact")
    assert done.exit_code == 2
    msg = done.result.message
    assert "robust sensing dropped " in msg and " candidate measurements on the roadmap" in msg
    assert "the whole 3-sigma region" in msg
    names = {lm.name for lm in load_scenario(p).landmarks}
    assert any(f"{n} from " in msg for n in names) and "position margin" in msg


def test_robust_plan_holds_when_executed(tmp_path) -> None:
    """Issue 24, points 1 and 4 on the bundled eta-binding task: with robust sensing at its default
    confidence (95 % per counted measurement) the exact planner's plan is VALID, and executed
    (1 000 runs, the validator's Monte Carlo) it arrives within eta in at least 95 % of the runs
    (Wilson lower bound) with a mean arrival trace no larger than planned (the planned belief is an
    upper bound of the executed one).  (The nominal model's plan is FRAGILE: tests/test_execute.py.)"""
    from tmpgen.check.execution import load_execution, simulate_plan
    from tmpgen.pipeline import run

    p = tmp_path / "lanes.yaml"
    p.write_text("extends: detour_lanes\nname: lanes\nsensor: {robust: true}\n")
    done = run(p, output=tmp_path / "D", planner="exact", execute=False)
    assert done.exit_code == 0 and done.verdict is not None and done.verdict.ok
    s = simulate_plan(load_execution(tmp_path / "D"), runs=1000, seed=0)
    assert s.eta_rate is not None and s.eta_rate.lo >= 0.95
    assert s.final_trace.value <= s.planned_trace
