"""The one shortest-path routine (Dijkstra), for every graph tmpgen searches: the roadmap from its
start (:func:`tmpgen.roadmap.roadmap.shortest_from_start`), the exact planner's remaining distance and
time to the goal and its finish bounds (:mod:`tmpgen.planners.exact`), the ENHSP guide's
distances (:mod:`tmpgen.planners.guide`), the compiler's fewest steps to the goal
(:func:`tmpgen.compiler.encoding.steps_to_goal`).  :func:`arc_distances` is the form for a list of arcs,
forward or to the seeds over the reversed arcs.  Standard library only.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

N = TypeVar("N", int, str)  # node ids: hashable and ordered (ties pop the smaller node first)


def dijkstra(source: N, neighbours: Callable[[N], Iterable[tuple[N, Any]]], *,
             zero: float = 0.0) -> tuple[dict[N, Any], dict[N, N]]:
    """Shortest distances from ``source`` under non-negative arc weights.

    ``neighbours(v)`` yields ``(u, w)``: an arc ``v -> u`` of weight ``w >= 0`` (give the reversed
    arcs for distances *to* a node).  Returns (distance of every reached node, predecessor of
    every reached node but ``source``).  Deterministic: equal distances pop the smaller node
    first, and an equal distance found later does not replace a predecessor.  ``zero`` is the
    source's distance (``0`` for integer weights: the sums stay ``int``).
    """
    return dijkstra_from([(source, zero)], neighbours)


def dijkstra_from(seeds: Iterable[tuple[N, Any]], neighbours: Callable[[N], Iterable[tuple[N, Any]]]
                  ) -> tuple[dict[N, Any], dict[N, N]]:
    """:func:`dijkstra` from several sources, each with its own starting value: the least
    ``value + path weight`` over every seed ``(node, value)``; seeds have no predecessor."""
    dist: dict[N, Any] = {}
    heap: list[tuple[Any, N]] = []
    for v, d in seeds:
        if d < dist.get(v, math.inf):
            dist[v] = d
            heap.append((d, v))
    heapq.heapify(heap)
    prev: dict[N, N] = {}
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        for u, w in neighbours(v):
            nd = d + w
            if nd < dist.get(u, math.inf):
                dist[u], prev[u] = nd, v
                heapq.heappush(heap, (nd, u))
    return dist, prev


def arc_distances(arcs: Iterable[tuple[N, N, Any]], seeds: Iterable[tuple[N, Any]], *,
                  to_seeds: bool = False) -> dict[N, Any]:
    """Least ``seed value + path weight`` over the ``arcs`` ``(source, target, weight >= 0)``:
    from the seeds ``(node, value)`` forward, or with ``to_seeds`` from every node *to* the seeds
    (:func:`dijkstra_from` on the reversed arcs).  Nodes that reach no seed are absent."""
    adjacent: dict[N, list[tuple[N, Any]]] = {}
    for a, b, w in arcs:
        if to_seeds:
            adjacent.setdefault(b, []).append((a, w))
        else:
            adjacent.setdefault(a, []).append((b, w))
    dist, _ = dijkstra_from(seeds, lambda v: adjacent.get(v, ()))
    return dist
