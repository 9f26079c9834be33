"""Typical prior covariances at the roadmap's nodes, for fitting the trace-mode coefficients.

A trace-mode planner only knows tr(Sigma); how an edge changes the trace depends on the whole
covariance it starts from (a large heading variance makes the lateral variance grow fast).  So the
coefficients of an edge i -> j are best fitted on the covariances that paths from the start
actually bring to node i.  :func:`arrival_priors` collects them from several spanning trees of the
roadmap grown from the start with the exact EKF (linear-fractional edge maps):

* tree 0: shortest paths by length (Dijkstra);
* trees 1 .. trees-1: shortest paths with every edge length multiplied by a random factor
  exp(U(-log 3, log 3)) (``rng`` passed in), i.e. plausible detours;
* one more: greedy minimum-trace tree (Dijkstra on the exact trace at arrival, which is the
  objective a belief planner minimises).

Each node gets the distinct arrival covariances (duplicates removed, at most ``max_per_node``,
in tree order).  Deterministic for a given rng state.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping

import numpy as np

from .edges import EdgeBelief, apply_lft
from .ekf import check_covariance
from .errors import AttachmentError


def _tree(adj: dict[int, list[int]], tables: Mapping[tuple[int, int], EdgeBelief], start: int,
          Sigma0: np.ndarray, weight: dict[tuple[int, int], float] | None) -> dict[int, np.ndarray]:
    """Arrival covariance per reached node along a Dijkstra tree (weight None: by exact trace)."""
    cov = {start: Sigma0}
    best = {start: float(np.trace(Sigma0)) if weight is None else 0.0}
    done: set[int] = set()
    pq = [(best[start], start)]
    while pq:
        d, u = heapq.heappop(pq)
        if u in done:
            continue
        done.add(u)
        for v in adj.get(u, ()):
            if v in done:
                continue
            if weight is None:
                S = apply_lft(tables[(u, v)].blocks, cov[u])
                nd = float(np.trace(S))
            else:
                nd = d + weight[(u, v)]
            if nd < best.get(v, math.inf):
                best[v] = nd
                cov[v] = S if weight is None else apply_lft(tables[(u, v)].blocks, cov[u])
                heapq.heappush(pq, (nd, v))
    return cov


def arrival_priors(tables: Mapping[tuple[int, int], EdgeBelief], start: int, Sigma0: np.ndarray,
                   rng: np.random.Generator, trees: int = 8, max_per_node: int = 8) -> dict[int, tuple[np.ndarray, ...]]:
    """Distinct arrival covariances per node (sorted by node) along ``trees`` + 1 spanning trees."""
    if trees < 1:
        raise AttachmentError(f"arrival_priors: trees must be >= 1, got {trees!r}")
    S0 = check_covariance(Sigma0, "Sigma0")
    keys = sorted(tables)
    adj: dict[int, list[int]] = {}
    for i, j in keys:
        adj.setdefault(i, []).append(j)
    found: dict[int, list[np.ndarray]] = {}
    seen: dict[int, set[tuple[float, ...]]] = {}
    span = math.log(3.0)
    for t in range(trees + 1):
        if t == trees:
            weight = None
        else:
            f = np.exp(rng.uniform(-span, span, len(keys))) if t else np.ones(len(keys))
            weight = {k: tables[k].length * float(x) for k, x in zip(keys, f)}
        for node, S in sorted(_tree(adj, tables, start, S0, weight).items()):
            sig = tuple(np.round(S, 12).ravel().tolist())
            if sig in seen.setdefault(node, set()) or len(found.get(node, ())) >= max_per_node:
                continue
            seen[node].add(sig)
            found.setdefault(node, []).append(S)
    return {n: tuple(found[n]) for n in sorted(found)}
