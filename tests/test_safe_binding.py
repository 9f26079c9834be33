"""Safety-binding tasks (issue 25, point 2): the safe-finish bound of
``tmpgen.planners.exact.safe`` is sound (it never cuts an optimal safe plan: the exact search with
it equals the search without it, and it lies below the shortest safe finish found by brute
force), and the ring hall (``tests/data/ring_hall.yaml``, where only the chance constraint forces
the loop) is solved VALID by both planners."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tmpgen.compiler.compiler import compile
from tmpgen.compiler.encoding import CompileOptions
from tmpgen.errors import SamplingError
from tmpgen.planners.exact import SearchLimit, compiled_problem, search
from tmpgen.planners.exact.safe import BlindSafe
from tmpgen.scenario.scenario import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
RING = ROOT / "tests" / "data" / "ring_hall.yaml"
sys.path.insert(0, str(ROOT / "benchmarks"))
from random_maps import random_scenario  # noqa: E402

#: Relative tolerance on J between two exact searches of the same task (same floats, different order).
J_TOL = 1e-9


def _problem(seed: int, poses: int):
    sc = scenario_from_dict(random_scenario(seed, poses=poses), source=f"random-{seed}.yaml")
    try:
        c = compile(sc, options=CompileOptions(flavour="numeric"))
    except SamplingError:
        return None
    return compiled_problem(c)


def _same(a, b) -> None:
    assert a.status is b.status
    if a.solved:
        assert math.isclose(a.cost, b.cost, rel_tol=J_TOL), (a.cost, b.cost)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), eta=st.sampled_from([0.15, 5.0]))
def test_safe_bound_keeps_the_optimum_on_random_maps(seed: int, eta: float) -> None:
    """The oracle: exact with the safe-finish bound equals exact without it (same J, or both
    unsolvable), on small random maps, eta binding (0.15) or loose (5: only the chance rows bind)."""
    p = _problem(seed, 14)
    if p is None:
        return
    p = replace(p, eta=eta)
    try:
        plain = search(p, epsilon=0.0, timeout=20, safe=False)
    except SearchLimit:
        return
    _same(search(p, epsilon=0.0, timeout=40, safe=True), plain)


def _labels(p, k: int, rng: np.random.Generator):
    """Beliefs the search can meet: random walks from the start, edge maps applied, chance rows met."""
    out: dict[int, list[np.ndarray]] = {}
    by = {}
    for t in p.transitions:
        by.setdefault(t.source, []).append(t)
    for _ in range(k):
        v, S = p.start, p.sigma0
        for _step in range(int(rng.integers(1, 8))):
            es = [t for t in by.get(v, []) if t.allows(S)]
            if not es:
                break
            t = es[int(rng.integers(len(es)))]
            v, S = t.target, t.apply(S)
            out.setdefault(v, []).append(S)
    return out


#: (node, belief) pairs each example of the shortest-safe-finish oracle checks (each a search):
#: the example's cost is bounded by the count, not by the clock.
FINISH_CHECKS = 8


@pytest.mark.slow  # about a minute: one exact search per checked (node, belief) pair
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000))
def test_safe_bound_below_the_shortest_safe_finish(seed: int) -> None:
    """``H[v]`` and ``D_S(v)`` are at most the length of the shortest safe finish from ``(v, S)``
    (the exact search from there, distance only, no eta, with the safe bounds off: the reference)."""
    p = _problem(seed, 14)
    if p is None:
        return
    n = len(p.node_names)
    bs = BlindSafe(n, p.start, p.goal, p.sigma0, p.transitions)
    if not bs.enabled:
        return
    pairs = [(v, S) for v, Ss in sorted(_labels(p, 12, np.random.default_rng(seed)).items()) if v != p.goal
             for S in Ss[:2]][:FINISH_CHECKS]
    for v, S in pairs:
        D = bs.distances(v, S)
        bound = max(float(bs.H[v]), 0.0 if D is None else float(D[v]))
        q = replace(p, start=v, sigma0=S, trace_weight=0.0, eta=None, horizon=1e6, battery=None)
        try:
            r = search(q, epsilon=0.0, timeout=10, safe=False)
        except SearchLimit:
            continue
        if r.solved:
            assert bound <= r.distance * (1 + 1e-9) + 1e-9, (p.node_names[v], bound, r.distance)


def test_ring_hall_exact_valid(tmp_path: Path) -> None:
    """The ring hall, m = 45: the exact planner's plan takes the loop (the short lane breaks the
    chance rows) and the validator calls it VALID."""
    from tmpgen.pipeline import run

    done = run(str(RING), output=tmp_path, planner="exact", timeout=60, execute=False)
    assert done.verdict is not None and done.verdict.ok, done.result.message
    assert done.result.path[-1]["role"] == "goal"
    # the short lane is 15.5 m; the safe plan goes round the block
    assert done.result.stats["distance"] > 20.0


@pytest.mark.java
@pytest.mark.slow
def test_ring_hall_default_valid(tmp_path: Path) -> None:
    """The default solve (ENHSP's guided loop after the exact pre-check) on the ring hall: VALID."""
    from tmpgen.pipeline import run

    done = run(str(RING), output=tmp_path, timeout=120, execute=False)
    assert done.verdict is not None and done.verdict.ok, done.result.message


def test_ring_hall_short_lane_is_unsafe() -> None:
    """What makes the ring hall safety-binding: without the chance constraint the optimum is the
    short lane (distance about 15.5 m), with it the loop."""
    sc = load_scenario(RING)
    c = compile(sc, options=CompileOptions(flavour="numeric", chance=False))
    r = search(compiled_problem(c), epsilon=0.0, timeout=30)
    assert r.solved and r.distance < 16.0


def test_ring_hall_same_optimum_with_and_without_the_safe_bounds() -> None:
    """On the task the bounds were made for, the exact optimum does not move (J within J_TOL)."""
    c = compile(load_scenario(RING), options=CompileOptions(flavour="numeric"))
    p = compiled_problem(c)
    _same(search(p, epsilon=0.0, timeout=60, safe=True), search(p, epsilon=0.0, timeout=60, safe=False))


def test_the_guide_keeps_every_safe_front_plan_on_the_ring_hall() -> None:
    """ENHSP's guided task with the safe-finish bounds (H in every rest, the (observed) split with
    the blind-since-start bound) keeps every plan of the exact front under a bound just above its
    own cost: replayed step by step through the guided schemas, each is enabled and ends at the
    goal (the soundness of the caps, on a task whose chance rows bind)."""
    from test_anytime import _front, _replay  # tests/ is on sys.path (conftest.py)

    from tmpgen.planners.anytime import _start_lower
    from tmpgen.planners.guide import OBSERVED_SUFFIX, compute_guide, guided_schemas, path_cost

    c = compile(load_scenario(RING), options=CompileOptions(flavour="numeric"))
    front = _front(c, points=4)
    assert front.points
    guide = compute_guide(c)
    w = guide.trace_weight
    assert _start_lower(guide) <= min(q.cost(w) for q in front.points) * (1 + 1e-9)
    for q in front.points:
        dist, tr = path_cost(guide, list(zip(q.path, q.path[1:])))
        assert dist == pytest.approx(q.distance, rel=1e-9) and tr == pytest.approx(q.trace, rel=1e-7)
        for blind, grid in ((True, 0.0), (False, 0.0), (True, 0.25)):
            gds, gps, back, _ = guided_schemas(c.model, guide, j_bound=q.cost(w) * (1 + 1e-7), blind=blind, grid=grid)
            assert any(t.name.endswith(OBSERVED_SUFFIX) for t in gds.transitions)
            assert _replay(c, gds, gps, back, q.path), (q.path, blind, grid)
