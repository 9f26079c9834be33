"""tmpgen.graph.dijkstra against Bellman-Ford on random digraphs (the oracle), int and float weights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmpgen.graph import arc_distances, dijkstra, dijkstra_from


def bellman_ford(n: int, arcs: list[tuple[int, int, float]], source: int) -> list[float]:
    dist = [math.inf] * n
    dist[source] = 0
    for _ in range(n):
        for u, v, w in arcs:
            if dist[u] + w < dist[v]:
                dist[v] = dist[u] + w
    return dist


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("integer", [False, True])
def test_distances_and_predecessors(seed, integer):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 12))
    arcs = [(int(u), int(v), int(rng.integers(0, 5)) if integer else float(rng.uniform(0, 3)))
            for u, v in rng.integers(0, n, size=(int(rng.integers(0, 40)), 2)) if u != v]
    out: dict[int, list[tuple[int, float]]] = {}
    for u, v, w in arcs:
        out.setdefault(u, []).append((v, w))
    dist, prev = dijkstra(0, lambda v: out.get(v, ()), zero=0 if integer else 0.0)
    oracle = bellman_ford(n, arcs, 0)
    assert {v: d for v, d in enumerate(oracle) if math.isfinite(d)} == pytest.approx(dist)
    for v, p in prev.items():  # every predecessor arc is on a shortest path
        assert any(a == p and b == v and dist[p] + w == pytest.approx(dist[v]) for a, b, w in arcs)
    if integer:
        assert all(isinstance(d, int) for d in dist.values())


@pytest.mark.parametrize("seed", range(10))
def test_several_sources_are_the_least_of_single_sources(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 10))
    arcs = [(int(u), int(v), float(rng.uniform(0, 3))) for u, v in rng.integers(0, n, size=(25, 2)) if u != v]
    out: dict[int, list[tuple[int, float]]] = {}
    for u, v, w in arcs:
        out.setdefault(u, []).append((v, w))
    seeds = [(int(v), float(rng.uniform(0, 2))) for v in rng.integers(0, n, size=3)]
    dist, _ = dijkstra_from(seeds, lambda v: out.get(v, ()))
    for v in range(n):
        each = [d0 + bellman_ford(n, arcs, s)[v] for s, d0 in seeds]
        assert dist.get(v, math.inf) == pytest.approx(min(each))


@pytest.mark.parametrize("seed", range(20))
def test_arc_distances_forward_and_to_the_seeds(seed):
    """Forward: Bellman-Ford from the seed; to the seeds: Bellman-Ford on the reversed arcs."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 12))
    arcs = [(int(u), int(v), float(rng.uniform(0, 3)))
            for u, v in rng.integers(0, n, size=(int(rng.integers(0, 40)), 2)) if u != v]
    s = int(rng.integers(0, n))
    forward = arc_distances(arcs, [(s, 0.0)])
    back = arc_distances(arcs, [(s, 0.0)], to_seeds=True)
    assert [forward.get(v, math.inf) for v in range(n)] == pytest.approx(bellman_ford(n, arcs, s))
    assert [back.get(v, math.inf) for v in range(n)] == pytest.approx(bellman_ford(n, [(b, a, w) for a, b, w in arcs], s))
