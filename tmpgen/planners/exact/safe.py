"""A sound lower bound of the length of every *safe* finish: the chance rows seen through the
blind (observation-free) part of the roadmap.

numpy only.  The bounds of :mod:`.bounds` see eta but not the chance rows, so on a task where the
chance constraint (not eta) forces the detour -- a short, blind lane whose 3-sigma ellipse leaves
the free space near the goal -- every label in the short lane keeps ``f = dist + h_dist`` far
below the optimum.  The dense roadmap reaches each node of the lane along many parallel paths
whose covariances are close but incomparable in the Loewner order, so dominance keeps them all:
the ring hall (``tests/data/ring_hall.yaml``) at m = 200 piles up thousands of labels at the east
end of the lane, each one doomed.

**The blind prefix.**  Every finish ``W`` from a label ``(u, S)`` (a walk ``u -> g``) starts with
a maximal prefix ``W1: u -> x`` of *telescoping* edges (affine, ``map_e(S) = F_e S F_e' + Q_e``,
in a component where the potentials of :func:`.bounds.potentials` check: ``F_W1 = T_x^-1 T_u``
whatever the walk) and then either ends (``x = g``) or takes an *exit*: an edge ``e = (x, z)``
that does not telescope (it observes a landmark, or its potentials fail).  Along ``W1`` the entry
covariance at every node ``y`` is

    Sigma_y = F_uy S F_uy' + Q_{W1[u..y]}  >=  A_y S A_y',   A_y = T_y^-1 T_u,

(``Q`` a sum of PSD terms), and every chance row is ``<G, Sigma> <= 1`` with ``G`` PSD, so an edge
(of ``W1``, or the exit) whose rows fail at ``A_y S A_y'`` is in no safe finish's blind prefix.
Hence, with ``P_S`` the edges that pass at the transported covariance,

    len(W) >= len(W1) + [x != g] (len_e + h(z))  >=  D_S(u),

``D_S`` the least distance over ``P_S``'s telescoping edges to an *exit value*: 0 at the goal,
``len_e + h(z)`` for a passing exit edge ``e = (x, z)`` (``h`` the roadmap distance to the goal);
``inf`` when no safe finish exists at all.  A child ``(y, S_y)`` of ``(u, S)`` along a telescoping
edge has ``S_y >= A_y S A_y'`` too, and every finish from it is the tail of a walk from ``u``
through the same component, so ``D_S(y)`` bounds the child's finishes as well: one pass per
expansion bounds every child (:meth:`BlindSafe.distances`).

**Soundness.**  ``D_S`` is a lower bound of the length of every finish that meets its chance
rows, so the search's ``f = dist + max(h, need, D) + w lb`` stays admissible (A* stays optimal),
and pruning labels with ``f >= `` the incumbent's cost never removes a plan cheaper than it: no
optimal safe plan is lost.  Round-off: ``A_y S A_y'`` equals the covariance's lower bound up to
~1e-12 relative; a row fails only above ``1 + ROW_TOL``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ...attachments.edges import sym_vec
from ...graph import arc_distances
from .bounds import potentials

if TYPE_CHECKING:
    from .problem import EdgeTransition

__all__ = ["BlindSafe", "ROW_TOL"]

#: A row fails the transported covariance only above ``1 + ROW_TOL`` (round-off of the transport).
ROW_TOL = 1e-7


class BlindSafe:
    """The blind-prefix bound of the module docstring for one problem.

    ``enabled``: some edge carries a row and some edge telescopes.  ``tele[i]``: transition ``i``
    telescopes; :meth:`distances` gives ``D_S`` for a label at ``u``."""

    def __init__(self, n: int, goal: int, transitions: Sequence[EdgeTransition]):
        trans = list(transitions)
        self.n, self.goal = n, goal
        pot = potentials(n, goal, trans)
        self.comp, self.T = pot.comp, pot.T
        self.bad = pot.bad
        self.Tinv = np.linalg.inv(pot.T)
        self.src = np.array([t.source for t in trans], dtype=np.intp)
        self.dst = np.array([t.target for t in trans], dtype=np.intp)
        self.length = np.array([t.length for t in trans], dtype=float)
        self.tele = np.array([pot.telescopes(i, t.source) for i, t in enumerate(trans)], dtype=bool)
        found = arc_distances([(t.source, t.target, t.length) for t in trans], [(goal, 0.0)], to_seeds=True)
        self.h = np.array([found.get(v, math.inf) for v in range(n)], dtype=float)
        rows = [(i, np.asarray(t.chance, dtype=float).reshape(-1, 6)) for i, t in enumerate(trans)
                if t.chance is not None and len(t.chance)]
        self.enabled = bool(rows) and bool(self.tele.any())
        self.rows = np.concatenate([r for _, r in rows]) if rows else np.zeros((0, 6))
        self.row_edge = np.concatenate([np.full(len(r), i) for i, r in rows]) if rows else np.zeros(0, np.intp)
        self.exit_value = self.length + self.h[self.dst]  # an exit edge's bound of the rest
        # per component: its nodes, its edges (by source), and its rows
        self._parts: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _part(self, c: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nodes, edges (sourced in the component) and row indices of component ``c`` (cached)."""
        got = self._parts.get(c)
        if got is None:
            nodes = np.flatnonzero(self.comp == c)
            inside = np.isin(self.src, nodes)
            edges = np.flatnonzero(inside)
            rows = np.flatnonzero(inside[self.row_edge]) if len(self.row_edge) else np.zeros(0, np.intp)
            got = self._parts[c] = (nodes, edges, rows)
        return got

    def distances(self, u: int, S: np.ndarray) -> np.ndarray | None:
        """``D_S`` (n,) for a label ``(u, S)``: at every node ``y`` of ``u``'s component a lower
        bound of the length of every safe finish from ``y`` with a covariance ``>= A_y S A_y'``
        (``inf``: none), ``0`` elsewhere; None when ``u``'s component is not checked."""
        c = int(self.comp[u])
        if not self.enabled or c in self.bad:
            return None
        nodes, edges, rows = self._part(c)
        A = self.Tinv[nodes] @ self.T[u]  # (k, 3, 3): F from u to each node of the component
        Sy = np.zeros((self.n, 6))
        Sy[nodes] = sym_vec(A @ S @ np.swapaxes(A, -1, -2))
        fail = np.zeros(len(self.src), dtype=bool)
        if len(rows):
            r = rows[np.einsum("ij,ij->i", self.rows[rows], Sy[self.src[self.row_edge[rows]]]) > 1.0 + ROW_TOL]
            fail[self.row_edge[r]] = True
        ok = edges[~fail[edges]]
        D = np.full(self.n, math.inf)
        ex = ok[~self.tele[ok]]
        if len(ex):
            np.minimum.at(D, self.src[ex], self.exit_value[ex])
        if self.comp[self.goal] == c:
            D[self.goal] = 0.0
        walk = ok[self.tele[ok]]
        s, d, ln = self.src[walk], self.dst[walk], self.length[walk]
        for _ in range(len(nodes) + 1):  # Bellman-Ford over the passing telescoping edges
            cand = D[d] + ln
            better = cand < D[s]
            if not better.any():
                break
            np.minimum.at(D, s[better], cand[better])
        out = np.zeros(self.n)
        out[nodes] = D[nodes]
        return out
