"""The finish bounds (``tmpgen.planners.exact.bounds``) against brute-force enumeration of walks.

Two stand-in EKFs: the odometry one of ``test_exact.py`` (each edge with its own random heading,
so dead reckoning does *not* telescope and the generic bound is all there is), and a consistent one
whose steps follow the segment between the nodes (the model's structure: ``F_e = T_y^-1 T_x``).
Every bound must lie below the brute-force value: the least goal trace over the walks from a label,
the least length / duration of a walk that ends below eta, and every covariance a walk brings to a
node must lie above the forward bound ``L_v``.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from test_exact import _compose, _random_steps, random_problem  # tests/ is on sys.path (conftest.py)
from tmpgen.planners.exact.bounds import FinishBounds, forward_lower_bounds, meet
from tmpgen.planners.exact import EdgeTransition, ExactProblem, search


def _consistent_problem(seed: int, eta_scale: float | None = 1.0) -> ExactProblem:
    """Nodes in a 6 x 5 box, edges < 3.6 m; every step moves along the segment (so F telescopes),
    some nodes see a 'landmark' (random information on the steps into them)."""
    rng = random.Random(seed)
    while True:  # redraw until the goal is reachable
        p = _draw(rng)
        r = search(p)
        if r.solved:
            break
    return ExactProblem(p.node_names, 0, 1, p.sigma0, p.transitions, 1.0, r.time + 3.0, None, None)


def _draw(rng: random.Random) -> ExactProblem:
    while True:
        n = rng.randint(5, 7)
        pts = [(0.0, 2.5), (6.0, 2.5), *((rng.uniform(0.5, 5.5), rng.uniform(0, 5)) for _ in range(n - 2))]
        if min(math.dist(a, b) for i, a in enumerate(pts) for b in pts[:i]) > 1.0:
            break
    sees = [rng.random() < 0.4 for _ in range(n)]
    trans = []
    for i in range(n):
        for j in range(n):
            L = math.dist(pts[i], pts[j])
            if i == j or L >= 3.6:
                continue
            th = math.atan2(pts[j][1] - pts[i][1], pts[j][0] - pts[i][0])
            steps = _random_steps(rng, L, sees[j] and rng.random() < 0.8, heading=th)
            trans.append(EdgeTransition.from_hamiltonian(i, j, L, float(len(steps)), _compose(steps)))
    names = tuple(["s", "g", *(f"wp{k}" for k in range(1, n - 1))])
    sigma0 = np.diag([0.01, 0.01, 0.002])
    return ExactProblem(names, 0, 1, sigma0, tuple(trans), 0.0, 1e9, None, None)


def _walks(p: ExactProblem, v: int, S: np.ndarray, max_time: float):
    """Every walk from (v, S) within ``max_time``: yields (node, length, duration, covariance)."""
    out: dict[int, list[EdgeTransition]] = {}
    for t in p.transitions:
        out.setdefault(t.source, []).append(t)
    stack = [(v, 0.0, 0.0, S)]
    count = 0
    while stack:
        u, d, tm, X = stack.pop()
        count += 1
        assert count < 300_000
        yield u, d, tm, X
        for t in out.get(u, []):
            if tm + t.duration <= max_time:
                stack.append((t.target, d + t.length, tm + t.duration, t.apply(X)))


def _check_bounds(p: ExactProblem, max_time: float) -> int:
    n = len(p.node_names)
    walks = list(_walks(p, p.start, p.sigma0, max_time))
    L = forward_lower_bounds(n, p.start, p.sigma0, p.transitions)
    for u, _, _, X in walks:  # every reachable covariance lies above L_u
        assert np.linalg.eigvalsh(X - L[u]).min() >= -1e-10 * np.trace(X)
    goal_traces = [p.trace(X) for u, _, _, X in walks if u == p.goal]
    eta = float(np.quantile(goal_traces, 0.3))  # binding: most walks miss it
    q = ExactProblem(p.node_names, p.start, p.goal, p.sigma0, p.transitions, 1.0, p.horizon, None, eta)
    fb = FinishBounds(n, q.start, q.goal, q.sigma0, q.transitions, q.trace, q.eta, lower=L)
    assert fb.start_bound(q.start, q.sigma0) <= min(goal_traces)
    checked = 0
    # labels: the first covariances that walks bring to each node; finishes from them by brute force
    for u, d, tm, X in walks[:: max(1, len(walks) // 40)]:
        rest = max_time - tm
        fin = [(dd, tt, q.trace(Y)) for w, dd, tt, Y in _walks(q, u, X, rest) if w == q.goal]
        if not fin:
            continue
        assert fb.lb_trace(u, X) <= min(f[2] for f in fin) * (1 + 1e-9)
        ok = [f for f in fin if f[2] < eta]
        if ok:
            assert fb.need(u, X, "length") <= min(f[0] for f in ok) + 1e-9
            assert fb.need(u, X, "duration") <= min(f[1] for f in ok) + 1e-9
        checked += 1
    return checked


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("model, telescopes", [(_consistent_problem, True), (random_problem, False)],
                         ids=["consistent", "random-headings"])
def test_bounds_below_brute_force(model, telescopes, seed: int) -> None:
    p = model(seed)
    fb = FinishBounds(len(p.node_names), p.start, p.goal, p.sigma0, p.transitions, p.trace, 0.1)
    # dead reckoning telescopes when the steps follow the node geometry; with random headings the
    # check refuses the potentials wherever the observation-free edges close a cycle
    if telescopes:
        assert fb.tele.sum() > 1
    assert _check_bounds(p, p.horizon) > 0


@pytest.mark.parametrize("seed", range(5))
def test_meet_is_below_both(seed: int) -> None:
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(200, 3, 3))
    H = rng.normal(size=(200, 3, 3))
    # covariances as the EKF makes them: scales 1e-4 .. 10, condition numbers up to about 1e4
    X = (G @ np.swapaxes(G, 1, 2) + 1e-4 * np.eye(3)) * 10.0 ** rng.uniform(-4, 1, size=(200, 1, 1))
    Y = (H @ np.swapaxes(H, 1, 2) + 1e-4 * np.eye(3)) * 10.0 ** rng.uniform(-4, 1, size=(200, 1, 1))
    M = meet(X, Y)
    for A in (X, Y):
        lam = np.linalg.eigvalsh(A - M)
        assert (lam.min(axis=1) >= -1e-10 * np.trace(A, axis1=1, axis2=2)).all()
    assert (np.linalg.eigvalsh(M).min(axis=1) >= -1e-15).all()
    np.testing.assert_allclose(meet(X, X), X, rtol=1e-6, atol=1e-12)  # the meet of equals is itself


def test_nonlinear_trace_disables_the_bounds() -> None:
    p = _consistent_problem(1)
    fb = FinishBounds(len(p.node_names), p.start, p.goal, p.sigma0, p.transitions,
                      lambda S: float(np.trace(S)) ** 2, 0.1)
    assert not fb.enabled and fb.lb_trace(0, p.sigma0) == 0.0 and fb.need(0, p.sigma0) == 0.0


@pytest.mark.parametrize("seed", range(10))
def test_search_with_and_without_the_guide_agree(seed: int) -> None:
    p = _consistent_problem(seed)
    goal = [p.trace(X) for u, _, _, X in _walks(p, p.start, p.sigma0, p.horizon) if u == p.goal]
    q = ExactProblem(p.node_names, p.start, p.goal, p.sigma0, p.transitions, 5.0, p.horizon, None,
                     float(np.quantile(goal, 0.2)))
    a, b = search(q), search(q, guide=False)
    assert a.status is b.status
    if a.solved:
        assert a.cost == pytest.approx(b.cost, rel=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_batched_bounds_equal_the_scalar_ones(seed: int) -> None:
    p = _consistent_problem(seed)
    fb = FinishBounds(len(p.node_names), p.start, p.goal, p.sigma0, p.transitions, p.trace, 0.1)
    walks = list(_walks(p, p.start, p.sigma0, p.horizon))[:200]
    vs = np.array([u for u, _, _, _ in walks])
    S = np.stack([X for _, _, _, X in walks])
    nl, nt, lb = fb.many(vs, S)
    for k, (u, _, _, X) in enumerate(walks):
        assert nl[k] == fb.need(u, X, "length") and nt[k] == fb.need(u, X, "duration")
        assert lb[k] == pytest.approx(fb.lb_trace(u, X), rel=1e-12, abs=1e-15)
