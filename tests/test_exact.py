"""The exact planner's search against brute-force enumeration on small random roadmaps.

The edge maps here come from a small stand-in EKF (random odometry-like predict steps and
information-form updates composed in Hamiltonian form), so these tests exercise the search only;
``test_exact_corridor.py`` runs it on the real EKF tables.
"""

from __future__ import annotations

import math
import random
import re
from dataclasses import replace

import numpy as np
import pytest

from tmpgen.errors import PlannerError
from tmpgen.planners.exact import EdgeTransition, ExactProblem, SearchLimit, plan_of_path, search
from tmpgen.planners.status import Status
from tmpgen.plan import Plan
from tmpgen.scenario.scenario import Battery

# --------------------------------------------------------------------------- stand-in EKF


def _predict_h(F: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Hamiltonian of Sigma -> F Sigma F^T + R: [[F, R F^-T], [0, F^-T]]."""
    Fit = np.linalg.inv(F).T
    return np.block([[F, R @ Fit], [np.zeros((3, 3)), Fit]])


def _update_h(W: np.ndarray) -> np.ndarray:
    """Hamiltonian of Sigma -> (Sigma^-1 + W)^-1: [[I, 0], [W, I]]."""
    return np.block([[np.eye(3), np.zeros((3, 3))], [W, np.eye(3)]])


def _random_steps(rng: random.Random, length: float, sees: bool,
                  heading: float | None = None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Odometry-like steps (F, R, W) along an edge of ``length``: about 1 m per step, in direction
    ``heading`` (default: a random one, so the edges' Jacobians belong to no common geometry)."""
    n = max(1, math.ceil(length))
    steps = []
    th = rng.uniform(-math.pi, math.pi) if heading is None else heading
    for _ in range(n):
        d = length / n
        F = np.array([[1, 0, -d * math.sin(th)], [0, 1, d * math.cos(th)], [0, 0, 1.0]])
        V = np.array([[-d * math.sin(th), math.cos(th), 0], [d * math.cos(th), math.sin(th), 0], [1, 0, 1.0]])
        R = V @ np.diag([0.0015 * d, 0.004 * d, 0.0015 * d]) @ V.T
        W = np.zeros((3, 3))
        if sees and rng.random() < 0.7:
            h = np.array([[rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0], [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), -1.0]])
            W = h.T @ np.diag([1 / 0.05**2, 1 / math.radians(2.0) ** 2]) @ h
        steps.append((F, 0.5 * (R + R.T), 0.5 * (W + W.T)))
    return steps


def _compose(steps) -> np.ndarray:
    M = np.eye(6)
    for F, R, W in steps:
        M = _update_h(W) @ _predict_h(F, R) @ M
        M /= np.abs(M).max()  # a linear-fractional map is invariant to scaling
    return M


def _stepwise(sigma: np.ndarray, steps) -> np.ndarray:
    S = sigma
    for F, R, W in steps:
        S = F @ S @ F.T + R
        S = np.linalg.inv(np.linalg.inv(S) + W)
    return S


def random_problem(seed: int, *, n_min: int = 5, n_max: int = 7, slack: float = 1.5,
                   battery: Battery | None = None, eta_factor: float | None = None,
                   dfactor: float = 1.0, trace_weight: float | None = None):
    """A random roadmap of 5-7 nodes: s at (0, 2.5), g at (6, 2.5), the others between, edges < 3.6 m.

    Nodes are at least 1 m apart and the horizon is cut toward the shortest path until fewer than
    50 000 edge sequences fit in it, so brute force stays fast.
    """
    rng = random.Random(seed)
    while True:  # redraw until the goal is reachable (unreachable goals have their own test)
        n = rng.randint(n_min, n_max)
        pts = [(0.0, 2.5), (6.0, 2.5), *((rng.uniform(0.5, 5.5), rng.uniform(0, 5)) for _ in range(n - 2))]
        spread = min(math.dist(a, b) for i, a in enumerate(pts) for b in pts[:i])
        if spread > 1.0 and _reachable(pts, 3.6):
            break
    sees = [rng.random() < 0.5 for _ in range(n)]
    trans = []
    for i in range(n):
        for j in range(n):
            if i != j and math.dist(pts[i], pts[j]) < 3.6:
                L = math.dist(pts[i], pts[j])
                M = _compose(_random_steps(rng, L, sees[j]))
                trans.append(EdgeTransition.from_hamiltonian(i, j, L, L / dfactor, M))
    sigma0 = np.diag([0.01, 0.01, 0.002])
    names = tuple(["s", "g", *(f"wp{k}" for k in range(1, n - 1))])
    tw = trace_weight if trace_weight is not None else rng.choice([0.0, 10.0, 100.0, 300.0])
    base = ExactProblem(names, 0, 1, sigma0, tuple(trans), tw, 1e9)
    best = _brute_force(base, horizon_override=None, shortest_only=True)
    horizon = best * slack / dfactor
    for _ in range(30):
        if _count_sequences(trans, horizon, cap=50_000) < 50_000:
            break
        horizon = best / dfactor + 0.8 * (horizon - best / dfactor)
    else:  # pragma: no cover
        raise AssertionError(f"seed {seed}: brute force too large even at the shortest path's horizon")
    return ExactProblem(names, 0, 1, sigma0, tuple(trans), tw, horizon, battery,
                        None if eta_factor is None else eta_factor)


def _count_sequences(trans, horizon: float, cap: int) -> int:
    """How many edge sequences from node 0 fit in the horizon (stops counting at ``cap``)."""
    out: dict[int, list[EdgeTransition]] = {}
    for t in trans:
        out.setdefault(t.source, []).append(t)
    count, stack = 0, [(0, 0.0)]
    while stack and count < cap:
        v, tm = stack.pop()
        count += 1
        stack.extend((t.target, tm + t.duration) for t in out.get(v, []) if tm + t.duration <= horizon)
    return count


def _reachable(pts, radius: float) -> bool:
    seen, todo = {0}, [0]
    while todo:
        v = todo.pop()
        for j, q in enumerate(pts):
            if j not in seen and math.dist(pts[v], q) < radius:
                seen.add(j)
                todo.append(j)
    return 1 in seen


def _shortest(p: ExactProblem) -> float:
    dist = {p.start: 0.0}
    todo = [(0.0, p.start)]
    import heapq

    while todo:
        d, v = heapq.heappop(todo)
        if d > dist.get(v, math.inf):
            continue
        for t in p.transitions:
            if t.source == v and d + t.length < dist.get(t.target, math.inf):
                dist[t.target] = d + t.length
                heapq.heappush(todo, (d + t.length, t.target))
    return dist.get(p.goal, math.inf)


def _brute_force(p: ExactProblem, *, horizon_override=None, shortest_only=False, cap=400_000):
    """Enumerate every edge sequence from the start within the horizon (cycles included).

    Returns the best (cost, path, trace) of sequences ending at the goal that satisfy battery and
    eta, plus the smallest goal trace within horizon and battery.  ``shortest_only``: just the
    shortest distance (for building problems).
    """
    if shortest_only:
        return _shortest(p)
    out: dict[int, list[EdgeTransition]] = {}
    for t in p.transitions:
        out.setdefault(t.source, []).append(t)
    best = (math.inf, None, None)
    min_goal_trace = math.inf
    count = 0
    stack = [(p.start, 0.0, 0.0, p.battery.charge if p.battery else math.inf, p.sigma0, (p.start,))]
    while stack:
        v, d, tm, ch, S, path = stack.pop()
        count += 1
        assert count < cap, "brute force too large; adjust the generator"
        if v == p.goal:
            tr = p.trace(S)
            min_goal_trace = min(min_goal_trace, tr)
            if p.eta is None or tr < p.eta:
                c = d + p.trace_weight * tr
                if c < best[0] - 1e-12:
                    best = (c, path, tr)
        for t in out.get(v, []):
            nt = tm + t.duration
            if nt > p.horizon or not t.allows(S):  # the horizon and the chance rows on the entry covariance
                continue
            nc = p.battery.charge_after(ch, t.duration) if p.battery else math.inf
            if p.battery and nc < p.battery.threshold:
                continue
            stack.append((t.target, d + t.length, nt, nc, t.apply(S), path + (t.target,)))
    return best, min_goal_trace, count


# --------------------------------------------------------------------------- the edge map


@pytest.mark.parametrize("seed", range(6))
def test_linear_fractional_map_equals_stepwise_ekf(seed: int) -> None:
    rng = random.Random(seed)
    steps = _random_steps(rng, rng.uniform(0.5, 6.0), True)
    t = EdgeTransition.from_hamiltonian(0, 1, 1.0, 1.0, _compose(steps))
    for scale in (1e-4, 1.0, 30.0):
        S0 = scale * np.diag([1.0, 2.0, 0.3])
        exact = _stepwise(S0, steps)
        np.testing.assert_allclose(t.apply(S0), exact, rtol=1e-7, atol=1e-12 * scale)
    # the floor B D^-1 is the image of Sigma = 0 and lies below every image
    np.testing.assert_allclose(t.floor(), t.apply(np.zeros((3, 3))), rtol=1e-9, atol=1e-15)
    S = t.apply(np.diag([0.5, 0.5, 0.1]))
    assert np.linalg.eigvalsh(S - t.floor()).min() >= -1e-12


@pytest.mark.parametrize("bad, match", [
    (dict(length=0.0), "length must be > 0"),
    (dict(duration=-1.0), "duration must be > 0"),
    (dict(target=0), "self-loop"),
    (dict(A=np.eye(2)), "A: must be a finite 3x3"),
])
def test_edge_transition_validates(bad, match) -> None:
    args = dict(source=0, target=1, length=1.0, duration=1.0, A=np.eye(3), B=np.zeros((3, 3)),
                C=np.zeros((3, 3)), D=np.eye(3))
    args.update(bad)
    with pytest.raises(PlannerError, match=match):
        EdgeTransition(**args)


@pytest.mark.parametrize("bad, match", [
    (dict(start=1), "must be distinct"),
    (dict(trace_weight=-1.0), "trace_weight must be >= 0"),
    (dict(horizon=0.0), "horizon must be > 0"),
    (dict(eta=0.0), "eta must be > 0"),
    (dict(sigma0=-np.eye(3)), "positive semi-definite"),
])
def test_exact_problem_validates(bad, match) -> None:
    args = dict(node_names=("s", "g"), start=0, goal=1, sigma0=np.eye(3), transitions=(),
                trace_weight=1.0, horizon=10.0)
    args.update(bad)
    with pytest.raises(PlannerError, match=match):
        ExactProblem(**args)


# --------------------------------------------------------------------------- search vs brute force


def _check_against_brute_force(p: ExactProblem) -> None:
    (bcost, bpath, btrace), min_tr, _ = _brute_force(p)
    r = search(p)
    if bpath is None:
        assert r.status is Status.UNSOLVABLE, r
        assert r.plan is None and r.reason
        return
    assert r.status is Status.SOLVED, r.reason
    assert r.cost == pytest.approx(bcost, rel=1e-9, abs=1e-12)
    assert r.trace == pytest.approx(btrace, rel=1e-7, abs=1e-12)
    # the returned plan is itself feasible and costs what it says
    idx = {nm: i for i, nm in enumerate(p.node_names)}
    S, d, tm = p.sigma0, 0.0, 0.0
    assert r.path[0] == p.node_names[p.start] and r.path[-1] == p.node_names[p.goal]
    for step, (a, b) in zip(r.plan.steps, zip(r.path, r.path[1:])):
        assert step.action == "goto_waypoint" and step.args == (a, b)
        assert step.time == pytest.approx(tm)
        t = next(t for t in p.transitions if t.source == idx[a] and t.target == idx[b])
        S, d, tm = t.apply(S), d + t.length, tm + t.duration
    assert tm <= p.horizon
    assert d + p.trace_weight * p.trace(S) == pytest.approx(r.cost, rel=1e-12)
    assert r.time == pytest.approx(tm) and r.distance == pytest.approx(d)
    if p.eta is not None:
        assert r.trace < p.eta


@pytest.mark.parametrize("seed", range(40))
def test_search_equals_brute_force(seed: int) -> None:
    _check_against_brute_force(random_problem(seed, slack=1.1 + 0.1 * (seed % 4)))


@pytest.mark.parametrize("seed", range(20))
def test_search_equals_brute_force_with_battery(seed: int) -> None:
    bat = Battery(charge=random.Random(seed).uniform(25.0, 60.0), k=0.11, c0=101.0, threshold=20.0)
    _check_against_brute_force(random_problem(100 + seed, slack=1.6, battery=bat, dfactor=2.0))


@pytest.mark.parametrize("seed", range(20))
def test_search_equals_brute_force_with_eta(seed: int) -> None:
    p = random_problem(200 + seed, slack=1.5)
    (_, bpath, _), min_tr, _ = _brute_force(p)
    if not math.isfinite(min_tr):
        pytest.skip("goal unreachable in this draw")
    eta = min_tr * random.Random(seed).choice([0.9, 1.0, 1.0001, 1.05, 1.3])
    q = ExactProblem(p.node_names, p.start, p.goal, p.sigma0, p.transitions, p.trace_weight, p.horizon, None, eta)
    _check_against_brute_force(q)


def _with_chance(p: ExactProblem, seed: int) -> ExactProblem:
    """``p`` with random chance rows ``<G, Sigma> <= 1`` (G = g g' / h, PSD) on most edges, tight
    enough that some entry covariances break them."""
    rng = np.random.default_rng(seed)
    trans = []
    for t in p.transitions:
        rows = None
        if rng.random() < 0.7:
            rows = []
            for _ in range(rng.integers(1, 3)):
                g = rng.normal(size=3) * np.array([1.0, 1.0, 0.3])
                h = float(g @ (p.sigma0 * rng.uniform(1.0, 8.0)) @ g)
                G = np.outer(g, g) / h
                rows.append([G[0, 0], 2 * G[0, 1], 2 * G[0, 2], G[1, 1], 2 * G[1, 2], G[2, 2]])
        trans.append(EdgeTransition(t.source, t.target, t.length, t.duration, t.A, t.B, t.C, t.D, rows))
    return ExactProblem(p.node_names, p.start, p.goal, p.sigma0, tuple(trans), p.trace_weight, p.horizon,
                        p.battery, p.eta)


def test_empty_chance_rows_are_no_constraint() -> None:
    p = _line_problem(trace_weight=0.0)
    q = replace(p, transitions=tuple(replace(t, chance=np.zeros((0, 6))) for t in p.transitions))
    a, b = search(p), search(q)
    assert a.solved and b.solved and a.cost == b.cost and a.path == b.path and a.expanded == b.expanded
    assert all(t.allows(np.eye(3) * 1e6) for t in q.transitions)


@pytest.mark.parametrize("seed", range(25))
def test_search_equals_brute_force_with_chance_rows(seed: int) -> None:
    p = _with_chance(random_problem(400 + seed, slack=1.4), seed)
    if seed % 4 == 0:  # no trace in the cost, no eta: the covariance matters through the rows alone
        p = replace(p, trace_weight=0.0)
    assert any(t.chance is not None for t in p.transitions)
    _check_against_brute_force(p)
    # and the plan meets every row it crosses
    r = search(p)
    if r.solved:
        idx = {nm: i for i, nm in enumerate(p.node_names)}
        S = p.sigma0
        for a, b in zip(r.path, r.path[1:]):
            t = next(t for t in p.transitions if t.source == idx[a] and t.target == idx[b])
            assert t.allows(S)
            S = t.apply(S)


def _brute_front(p: ExactProblem) -> list[tuple[float, float]]:
    """The non-dominated (distance, goal trace) pairs of every feasible walk (brute force)."""
    out: dict[int, list[EdgeTransition]] = {}
    for t in p.transitions:
        out.setdefault(t.source, []).append(t)
    pts = []
    stack = [(p.start, 0.0, 0.0, p.sigma0)]
    while stack:
        v, d, tm, S = stack.pop()
        if v == p.goal and (p.eta is None or p.trace(S) < p.eta):
            pts.append((d, p.trace(S)))
        for t in out.get(v, []):
            if tm + t.duration <= p.horizon and t.allows(S):
                stack.append((t.target, d + t.length, tm + t.duration, t.apply(S)))
    pts.sort()
    front: list[tuple[float, float]] = []
    for d, tr in pts:
        if not front or tr < front[-1][1] * (1 - 1e-12):
            if front and d <= front[-1][0] * (1 + 1e-12):
                front.pop()
            front.append((d, tr))
    return front


@pytest.mark.parametrize("seed", range(12))
def test_pareto_front_equals_brute_force(seed: int) -> None:
    from tmpgen.planners.exact import pareto_front

    p = random_problem(500 + seed, slack=1.4)
    if seed % 3 == 0:
        p = _with_chance(p, seed)
    want = _brute_front(p)
    got = pareto_front(p)
    assert got.complete and got.searches == len(got.points) + 1
    assert len(got.points) == len(want)
    for q, (d, tr) in zip(got.points, want):
        assert (q.distance, q.trace) == (pytest.approx(d, rel=1e-9), pytest.approx(tr, rel=1e-9))
    for w in (0.0, 10.0, 300.0):  # the front holds every weight's optimum
        r = search(replace(p, trace_weight=w))
        best = got.best(w)
        assert (r.solved, best is not None) == (bool(want), bool(want))
        if best is not None:
            assert best.cost(w) == pytest.approx(r.cost, rel=1e-9)


@pytest.mark.parametrize("eps", [1e-3, 0.05])
@pytest.mark.parametrize("seed", range(15))
def test_epsilon_dominance_stays_within_its_bound(seed: int, eps: float) -> None:
    """J* <= J_eps <= dist* + w (1 + eps)^k tr* (k: edges of the optimum; no eta, so no margin needed)."""
    p = random_problem(300 + seed, slack=1.3)
    (bcost, bpath, btrace), _, _ = _brute_force(p)
    r = search(p, epsilon=eps)
    assert r.solved and r.epsilon == eps
    k = len(bpath) - 1
    upper = bcost + p.trace_weight * ((1.0 + eps) ** k - 1.0) * btrace
    assert bcost * (1 - 1e-9) <= r.cost <= upper * (1 + 1e-9)


@pytest.mark.parametrize("eps", [1e-2, 0.3])
@pytest.mark.parametrize("seed", range(15))
def test_epsilon_gap_bound_holds_against_brute_force(seed: int, eps: float) -> None:
    """The a-posteriori ``gap_bound`` bounds ``J_eps - J*`` (no eta, no chance rows: no margin
    needed), is 0 for exact dominance, and ``optimal`` says which."""
    p = random_problem(700 + seed, slack=1.4)
    (bcost, _, _), _, _ = _brute_force(p)
    r = search(p, epsilon=eps)
    assert r.solved and not r.optimal and r.gap_bound is not None
    assert r.gap_bound > 0 if p.trace_weight > 0 else r.gap_bound == 0
    assert r.cost - bcost <= r.gap_bound * (1 + 1e-9) + 1e-12
    exact = search(p)
    assert exact.optimal and exact.gap_bound == 0.0 and exact.cost == pytest.approx(bcost, rel=1e-9)


@pytest.mark.parametrize("seed", range(8))
def test_exact_first_schedule(seed: int) -> None:
    """``exact_labels``: the exact search while it fits in the budget (optimal), else the epsilon
    search within its gap bound; the labels of both stages are counted."""
    p = random_problem(900 + seed, slack=1.4)
    (bcost, _, _), _, _ = _brute_force(p)
    exact = search(p)
    roomy = search(p, epsilon=0.05, exact_labels=exact.generated + 1)
    assert roomy.optimal and roomy.cost == exact.cost and roomy.generated == exact.generated
    if exact.generated > 1:
        tight = search(p, epsilon=0.05, exact_labels=1)
        assert tight.solved and not tight.optimal and tight.epsilon == 0.05
        assert tight.cost - bcost <= tight.gap_bound * (1 + 1e-9) + 1e-12
        assert tight.generated > search(p, epsilon=0.05).generated
        with pytest.raises(SearchLimit, match="more than 1 labels"):  # max_labels caps both stages
            search(p, epsilon=0.05, exact_labels=5, max_labels=1)
    with pytest.raises(PlannerError, match="exact_labels must be >= 1"):
        search(p, epsilon=0.05, exact_labels=0)


def _walk_edges(p: ExactProblem, cost: float) -> int:
    """The most edges of a walk s -> g with length <= cost within the horizon (brute force)."""
    out: dict[int, list[EdgeTransition]] = {}
    for t in p.transitions:
        out.setdefault(t.source, []).append(t)
    best = 0
    stack = [(p.start, 0.0, 0.0, 0)]
    while stack:
        v, d, tm, k = stack.pop()
        if v == p.goal:
            best = max(best, k)
        for t in out.get(v, []):
            if tm + t.duration <= p.horizon and d + t.length <= cost:
                stack.append((t.target, d + t.length, tm + t.duration, k + 1))
    return best


@pytest.mark.parametrize("seed", range(10))
def test_max_edges_bounds_every_walk_below_the_cost(seed: int) -> None:
    from tmpgen.planners.exact.astar import _Search

    p = random_problem(800 + seed, slack=1.4)
    run = _Search(p, None, None)
    d0 = run.h_dist[p.start]
    for cost in (d0, 1.2 * d0, 2.0 * d0):
        assert _walk_edges(p, cost) <= run.max_edges(cost)
    assert run.max_edges(0.5 * d0) == 0


def test_epsilon_search_that_finds_nothing_is_repeated_exactly() -> None:
    p = _line_problem(eta=1e-6)
    r = search(p, epsilon=0.1)
    assert r.status is Status.UNSOLVABLE and r.reason.startswith("no route reaches trace < eta")
    with pytest.raises(PlannerError, match="epsilon must be >= 0"):
        search(p, epsilon=-1.0)


# --------------------------------------------------------------------------- unsolvable, proven


def _line_problem(**kw) -> ExactProblem:
    """s -> wp1 -> g on a line, 2 m and 3 m, plus the way back; predict-only maps (no landmarks)."""
    rng = random.Random(7)
    pts = {0: 0.0, 2: 2.0, 1: 5.0}
    names = ("s", "g", "wp1")
    trans = []
    for a, b in [(0, 2), (2, 0), (2, 1), (1, 2)]:
        L = abs(pts[a] - pts[b])
        trans.append(EdgeTransition.from_hamiltonian(a, b, L, L, _compose(_random_steps(rng, L, False))))
    args = dict(node_names=names, start=0, goal=1, sigma0=np.diag([0.01, 0.01, 0.002]),
                transitions=tuple(trans), trace_weight=10.0, horizon=20.0)
    args.update(kw)
    return ExactProblem(**args)


def test_horizon_too_short_is_proven_with_reason() -> None:
    r = search(_line_problem(horizon=4.9))
    assert r.status is Status.UNSOLVABLE and r.plan is None
    assert r.reason == "no roadmap path within the horizon T = 4.9: the shortest path s -> g takes 5 time units"


def test_battery_too_low_is_proven_with_reason() -> None:
    bat = Battery(charge=40.0, k=0.11, c0=101.0, threshold=20.0)  # 3.1 time units to the threshold
    r = search(_line_problem(battery=bat))
    assert r.status is Status.UNSOLVABLE
    assert r.reason is not None and r.reason.startswith(
        f"no roadmap path within the battery's {bat.time_to_threshold():.4g} time units")
    ok = search(_line_problem(battery=Battery(charge=80.0, k=0.11, c0=101.0, threshold=20.0)))
    assert ok.solved and ok.charge == pytest.approx(101.0 - 21.0 * math.exp(0.11 * 5.0))


def test_eta_too_small_is_proven_with_best_trace() -> None:
    free = search(_line_problem())
    assert free.solved and free.path == ("s", "wp1", "g")
    r = search(_line_problem(eta=free.trace * 0.99))
    assert r.status is Status.UNSOLVABLE
    assert r.reason.startswith(f"no route reaches trace < eta {free.trace * 0.99:.4g} within the horizon")
    m = re.search(r"the smallest goal trace any route reaches is at least ([0-9.e-]+)", r.reason)
    assert m and 0 < float(m.group(1)) <= free.trace  # a sound lower bound of the true minimum
    ok = search(_line_problem(eta=free.trace * 1.01))
    assert ok.solved and ok.cost == pytest.approx(free.cost)


def test_unreachable_goal() -> None:
    p = _line_problem()
    q = ExactProblem(p.node_names, 0, 1, p.sigma0, tuple(t for t in p.transitions if t.target != 1), 1.0, 20.0)
    assert search(q).reason == "goal g is not reachable from s on the roadmap"


def test_revisiting_a_landmark_can_pay() -> None:
    """A detour through a strongly observing node beats the direct edge once trace weighs enough."""
    sigma0 = np.diag([0.5, 0.5, 0.1])
    big_noise = _predict_h(np.eye(3), np.diag([0.3, 0.3, 0.05]))
    observe = _update_h(np.diag([400.0, 400.0, 100.0])) @ big_noise
    names = ("s", "g", "lm")
    trans = (
        EdgeTransition.from_hamiltonian(0, 1, 1.0, 1.0, big_noise),
        EdgeTransition.from_hamiltonian(0, 2, 1.0, 1.0, observe),
        EdgeTransition.from_hamiltonian(2, 0, 1.0, 1.0, big_noise),
        EdgeTransition.from_hamiltonian(1, 2, 1.0, 1.0, observe),
        EdgeTransition.from_hamiltonian(2, 1, 1.0, 1.0, _predict_h(np.eye(3), np.diag([1e-4, 1e-4, 1e-5]))),
    )
    cheap = search(ExactProblem(names, 0, 1, sigma0, trans, 0.0, 10.0))
    assert cheap.path == ("s", "g") and cheap.cost == pytest.approx(1.0)
    heavy = search(ExactProblem(names, 0, 1, sigma0, trans, 100.0, 10.0))
    assert heavy.path == ("s", "lm", "g")
    # passing through g and coming back is a plan too (cycles through the goal)
    p3 = ExactProblem(names, 0, 1, sigma0, tuple(t for t in trans if (t.source, t.target) != (0, 2)), 100.0, 10.0)
    assert search(p3).path == ("s", "g", "lm", "g")
    (bc, _, _), _, _ = _brute_force(p3)
    assert search(p3).cost == pytest.approx(bc)


def test_plan_of_path_times_and_sequential() -> None:
    p = _line_problem()
    edges = [p.transitions[0], p.transitions[2]]
    timed = plan_of_path(edges, p.node_names)
    assert timed.to_pddl() == ("0.000000: (goto_waypoint s wp1)\n2.000000: (goto_waypoint wp1 g)\n"
                               "5.000000: (finish g)\n")  # the PDDL+ flavour's final action at the arrival
    assert Plan.parse(timed.to_pddl()) == timed
    seq = plan_of_path(edges, p.node_names, timed=False)
    assert [s.time for s in seq.steps] == [0.0, 1.0] and not seq.timed


def test_search_is_deterministic() -> None:
    p = random_problem(3)
    a, b = search(p), search(p)
    assert a.plan == b.plan and a.cost == b.cost and a.expanded == b.expanded


def test_runaway_guard_raises_planner_error() -> None:
    p = _line_problem(eta=1e-6, horizon=40.0)  # no plan: without the finish bounds the search looks at everything
    with pytest.raises(PlannerError, match="more than 3 labels generated"):
        search(p, max_labels=3, guide=False)
    with pytest.raises(PlannerError, match="timeout after 0 labels expanded"):
        search(p, timeout=-1.0, guide=False)
    assert search(p, max_labels=3).status is Status.UNSOLVABLE  # the bounds prove it at the root


# --------------------------------------------------------------------------- the PSD test


@pytest.mark.parametrize("seed", range(5))
def test_principal_minor_test_agrees_with_eigenvalues(seed: int) -> None:
    from tmpgen.planners.exact.dominance import _Bucket

    rng = np.random.default_rng(seed)
    mats = []
    for _ in range(400):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        lam = rng.choice([-1.0, 1.0], size=3, p=[0.3, 0.7]) * 10.0 ** rng.uniform(-8, 0, size=3)
        if rng.random() < 0.2:
            lam[rng.integers(3)] = 0.0  # singular PSD differences (equal along one direction)
        mats.append((Q * lam) @ Q.T)
    D6 = np.array([[M[0, 0], M[0, 1], M[0, 2], M[1, 1], M[1, 2], M[2, 2]] for M in mats])
    got = _Bucket._psd(D6, 0.0)
    for M, ok in zip(mats, got):
        ev = np.linalg.eigvalsh(M)
        scale = np.abs(ev).max()
        if ok:  # never accepts an indefinite difference beyond round-off
            assert ev[0] >= -1e-12 * scale
        if ev[0] > 1e-6 * scale:  # accepts every clearly positive definite one
            assert ok


@pytest.mark.parametrize("eps", [0.0, 1e-2])
@pytest.mark.parametrize("seed", range(3))
def test_batched_dominance_agrees_with_brute_force(seed: int, eps: float) -> None:
    """``_Bucket.dominated_many`` (one batch over several buckets) against the definition, one
    pair at a time by eigenvalues: ``a`` dominates ``b`` iff its scalars are no worse and
    ``(1 + eps) Sigma_b - Sigma_a`` is PSD (clear cases only; ties are round-off's)."""
    from tmpgen.attachments.edges import sym_vec
    from tmpgen.planners.exact.dominance import _Bucket, _Label

    rng = np.random.default_rng(seed)

    def spd() -> np.ndarray:
        L = rng.normal(size=(3, 3))
        return L @ L.T + 0.05 * np.eye(3)

    def label(node: int) -> _Label:
        return _Label(node, float(rng.integers(0, 4)), float(rng.integers(0, 4)), float(rng.integers(0, 4)),
                      spd(), None, None)

    buckets = [_Bucket(True, eps) for _ in range(4)]
    kept: list[list[_Label]] = [[] for _ in buckets]
    for _ in range(60):  # fill the buckets through the search's own rule
        lab = label(int(rng.integers(len(buckets))))
        if not _Bucket.dominated_many([buckets[lab.node]], [lab], sym_vec(lab.sigma)[None])[0]:
            buckets[lab.node].add(lab, sym_vec(lab.sigma))
    for b, k in zip(buckets, kept):
        k.extend(lab for lab in b.labels if lab.alive)
    seen = {True: 0, False: 0}
    for _ in range(50):
        labs = [label(v) for v in range(len(buckets))]
        for lab in labs:  # half of them above a kept label (a dominated query, unless a tie)
            if kept[lab.node] and rng.random() < 0.5:
                a = kept[lab.node][int(rng.integers(len(kept[lab.node])))]
                lab.dist, lab.time, lab.charge = a.dist + 1.0, a.time, a.charge
                lab.sigma = a.sigma + 0.1 * spd()
        got = _Bucket.dominated_many(buckets, labs, sym_vec(np.stack([lab.sigma for lab in labs])))
        for lab, g in zip(labs, got.tolist()):
            margins = [np.linalg.eigvalsh((1.0 + eps) * lab.sigma - a.sigma)[0] for a in kept[lab.node]
                       if a.dist <= lab.dist and a.time <= lab.time and a.charge >= lab.charge]
            if any(m > 1e-9 for m in margins):
                assert g
                seen[True] += 1
            elif all(m < -1e-9 for m in margins):
                assert not g
                seen[False] += 1
    assert min(seen.values()) > 20, seen  # both verdicts exercised
