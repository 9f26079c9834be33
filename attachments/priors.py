"""Typical prior covariances at the roadmap's nodes, for fitting the trace-mode coefficients.

A trace-mode planner only knows tr(Sigma); how an edge changes the trace depends on the whole
covariance it starts from (a large heading variance makes the lateral variance grow fast).  So the
coefficients of an edge i -> j are best fitted on the covariances that paths from the start
actually bring to node i.  :func:`arrival_priors_arrays` collects them, vectorised, from spanning
trees grown from the start with the exact EKF (the edges' linear-fractional maps), in this order:

1. the minimum-trace tree: label-correcting search on the exact arrival trace (every round
   applies all edges leaving the nodes improved in the previous round and keeps, per node, the
   candidate with the smallest trace; the trace a belief planner minimises);
2. the shortest-path tree by length (Bellman-Ford, ties to the lowest edge index);
3. ``trees - 1`` shortest-path trees with every edge length multiplied by a random factor
   exp(U(-log 3, log 3)) (``rng`` passed in), i.e. plausible detours.

Each node keeps the distinct arrival covariances (duplicates removed, at most ``max_per_node``,
in the order above).  Deterministic for a given rng state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Protocol

import numpy as np

from .batch import inv3
from .ekf import check_covariance
from .errors import AttachmentError


class EdgeMap(Protocol):
    """What :func:`arrival_priors` reads of an edge (an :class:`~tmpgen.attachments.edges.EdgeBelief`
    has it): the blocks of its linear-fractional covariance map and its length.  A protocol, so
    this module does not import :mod:`.edges` (which builds on it)."""

    @property
    def A(self) -> np.ndarray: ...
    @property
    def B(self) -> np.ndarray: ...
    @property
    def C(self) -> np.ndarray: ...
    @property
    def D(self) -> np.ndarray: ...
    @property
    def length(self) -> float: ...


def apply_lft_stack(Phi: np.ndarray, S: np.ndarray) -> np.ndarray:
    """(A S + B)(C S + D)^-1 for stacks Phi (n, 6, 6) = [[A, B], [C, D]] and S (n, 3, 3)."""
    X = Phi[:, :3, :3] @ S + Phi[:, :3, 3:]
    Y = Phi[:, 3:, :3] @ S + Phi[:, 3:, 3:]
    out = X @ inv3(Y)
    return 0.5 * (out + np.swapaxes(out, 1, 2))


def _argmin_per_target(dst: np.ndarray, value: np.ndarray, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Per node: the smallest value over entries with that target, and the entry achieving it
    (lowest position on ties); -1 / inf where no entry targets the node."""
    best = np.full(n_nodes, np.inf)
    np.minimum.at(best, dst, value)
    hit = np.nonzero(value == best[dst])[0]
    entry = np.full(n_nodes, len(dst), dtype=np.int64)
    np.minimum.at(entry, dst[hit], hit)
    entry[entry == len(dst)] = -1
    return best, entry


def _shortest_tree(src: np.ndarray, dst: np.ndarray, w: np.ndarray, n_nodes: int, start: int) -> np.ndarray:
    """Parent edge per node of the shortest-path tree (Bellman-Ford from the improved nodes of
    the previous round, vectorised; ties to the lowest edge index); -1: none."""
    dist = np.full(n_nodes, np.inf)
    dist[start] = 0.0
    changed = np.zeros(n_nodes, dtype=bool)
    changed[start] = True
    for _ in range(n_nodes):
        e = np.nonzero(changed[src])[0]
        if len(e) == 0:
            break
        best = np.full(n_nodes, np.inf)
        np.minimum.at(best, dst[e], dist[src[e]] + w[e])
        changed = best < dist
        dist = np.minimum(dist, best)
    cand = dist[src] + w
    ok = np.isfinite(cand) & (cand == dist[dst]) & (dst != start)
    idx = np.nonzero(ok)[0]
    parent = np.full(n_nodes, len(src), dtype=np.int64)
    np.minimum.at(parent, dst[idx], idx)
    parent[parent == len(src)] = -1
    return parent


def _tree_covariances(parent: np.ndarray, src: np.ndarray, Phi: np.ndarray, start: int,
                      S0: np.ndarray) -> dict[int, np.ndarray]:
    """Covariances along a tree given by parent edges, level by level (batched)."""
    n = len(parent)
    cov = np.zeros((n, 3, 3))
    cov[start] = S0
    done = np.zeros(n, dtype=bool)
    done[start] = True
    has_parent = parent >= 0
    for _ in range(n):
        ready = has_parent & ~done
        ready[ready] = done[src[parent[ready]]]
        nodes = np.nonzero(ready)[0]
        if len(nodes) == 0:
            break
        e = parent[nodes]
        cov[nodes] = apply_lft_stack(Phi[e], cov[src[e]])
        done[nodes] = True
    return {int(i): cov[i] for i in np.nonzero(done)[0]}


def _min_trace_tree(src: np.ndarray, dst: np.ndarray, Phi: np.ndarray, n_nodes: int, start: int,
                    S0: np.ndarray, max_rounds: int) -> dict[int, np.ndarray]:
    cov = np.zeros((n_nodes, 3, 3))
    tr = np.full(n_nodes, np.inf)
    cov[start], tr[start] = S0, float(np.trace(S0))
    changed = np.zeros(n_nodes, dtype=bool)
    changed[start] = True
    for _ in range(max_rounds):
        e = np.nonzero(changed[src])[0]
        if len(e) == 0:
            break
        cand = apply_lft_stack(Phi[e], cov[src[e]])
        ctr = np.trace(cand, axis1=1, axis2=2)
        best, entry = _argmin_per_target(dst[e], ctr, n_nodes)
        better = best < tr * (1.0 - 1e-12)
        better[start] = False
        nodes = np.nonzero(better)[0]
        cov[nodes] = cand[entry[nodes]]
        tr[nodes] = best[nodes]
        changed = better
    return {int(i): cov[i] for i in np.nonzero(np.isfinite(tr))[0]}


def arrival_priors_arrays(src: np.ndarray, dst: np.ndarray, lengths: np.ndarray, Phi: np.ndarray,
                          n_nodes: int, start: int, Sigma0: np.ndarray, rng: np.random.Generator,
                          trees: int = 8, max_per_node: int = 4) -> list[np.ndarray]:
    """Per node (index) an (k, 3, 3) array of distinct arrival covariances (k = 0: unreached).

    Edge e runs src[e] -> dst[e], has length lengths[e] and the normalised Hamiltonian product
    Phi[e] (6x6) of its steps.
    """
    if trees < 1:
        raise AttachmentError(f"arrival_priors: trees must be >= 1, got {trees!r}")
    if max_per_node < 1:
        raise AttachmentError(f"arrival_priors: max_per_node must be >= 1, got {max_per_node!r}")
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    S0 = check_covariance(Sigma0, "Sigma0")
    found: list[list[np.ndarray]] = [[] for _ in range(n_nodes)]
    seen: list[set[tuple[float, ...]]] = [set() for _ in range(n_nodes)]

    def add(covs: dict[int, np.ndarray]) -> None:
        for node, S in sorted(covs.items()):
            if len(found[node]) >= max_per_node:
                continue
            sig = tuple(np.round(S, 12).ravel().tolist())
            if sig not in seen[node]:
                seen[node].add(sig)
                found[node].append(S)

    add(_min_trace_tree(src, dst, Phi, n_nodes, start, S0, max_rounds=4 * n_nodes))
    span = math.log(3.0)
    L = np.asarray(lengths, dtype=float)
    for t in range(trees):
        w = L if t == 0 else L * np.exp(rng.uniform(-span, span, len(L)))
        add(_tree_covariances(_shortest_tree(src, dst, w, n_nodes, start), src, Phi, start, S0))
    return [np.array(f).reshape(-1, 3, 3) for f in found]


def arrival_priors(tables: Mapping[tuple[int, int], EdgeMap], start: int, Sigma0: np.ndarray,
                   rng: np.random.Generator, trees: int = 8, max_per_node: int = 4) -> dict[int, tuple[np.ndarray, ...]]:
    """:func:`arrival_priors_arrays` for a mapping (source, target) -> :class:`EdgeMap` (an EdgeBelief); reached nodes
    only, sorted."""
    keys = sorted(tables)
    if not keys:
        return {}
    src = np.array([k[0] for k in keys])
    dst = np.array([k[1] for k in keys])
    n_nodes = int(max(src.max(), dst.max(), start)) + 1
    Phi = np.empty((len(keys), 6, 6))  # [[A, B], [C, D]] per edge (np.block per edge cost 0.8 s at m = 400)
    for i, k in enumerate(keys):
        t = tables[k]
        Phi[i, :3, :3], Phi[i, :3, 3:], Phi[i, 3:, :3], Phi[i, 3:, 3:] = t.A, t.B, t.C, t.D
    lengths = np.array([tables[k].length for k in keys])
    out = arrival_priors_arrays(src, dst, lengths, Phi, n_nodes, start, Sigma0, rng, trees, max_per_node)
    return {i: tuple(p) for i, p in enumerate(out) if len(p)}
