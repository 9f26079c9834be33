"""Sound lower bounds of the length of every *safe* finish: the chance rows seen through the
blind (observation-free) part of the roadmap.

numpy only.  The bounds of :mod:`.bounds` see eta but not the chance rows, so on a task where the
chance constraint (not eta) forces the detour -- a short, blind lane whose 3-sigma ellipse leaves
the free space near the goal -- every label in the short lane keeps ``f = dist + h_dist`` far
below the optimum.  The roadmap reaches each node of the lane along many parallel paths whose
covariances are close but incomparable in the Loewner order, so dominance keeps them all: the
ring hall (``tests/data/ring_hall.yaml``) at m = 200 piled up thousands of labels at the east end
of the lane, each one doomed (docs/notes/2026-12-22-safety-binding.md).

**The blind prefix.**  Every finish ``W`` from a label ``(u, S)`` (a walk ``u -> g``) starts with
a maximal prefix ``W1: u -> x`` of *telescoping* edges (affine, ``map_e(S) = F_e S F_e' + Q_e``,
in a component where the potentials of :func:`.bounds.potentials` check: ``F_W1 = T_x^-1 T_u``
whatever the walk) and then either ends (``x = g``) or takes an *exit*: an edge ``e = (x, z)``
that does not telescope (it observes a landmark, or its potentials fail).  Along ``W1`` the entry
covariance at every node ``y`` is

    Sigma_y = A_y S A_y' + sum_{e in W1[u..y]} F_zy Q_e F_zy',   A_y = T_y^-1 T_u,  F_zy = T_y^-1 T_z

(``z`` each edge's target), and every chance row is ``<G, Sigma> <= 1`` with ``G`` PSD.

**The noise a blind walk adds** (:meth:`BlindSafe._noise`).  ``<G, F_zy Q_e F_zy'> = <G~, Q~_e>``
with ``G~ = T_y^-T G T_y^-1`` and ``Q~_e = T_z Q_e T_z'``: a non-negative weight per edge (both
PSD), so over all blind walks from ``u`` to ``y`` the row reads at least ``<G, A_y S A_y'> +
QD_r(u)``, ``QD_r(u)`` the least sum of the weights (a shortest path, backward from ``y``).  This
is what makes the lane fail: its own dead-reckoning noise, not the belief it starts with.  Rows
are selected (at most :data:`NOISE_ROWS`, by their value at the covariance of the shortest walk
from the start; the others read ``<G, A_y S A_y'>`` alone): the choice decides the bound's
strength, never its soundness.

An edge (of ``W1``, or the exit) whose rows fail at that lower bound is in no safe finish's blind
prefix.  With ``P_S`` the edges that pass,

    len(W) >= len(W1) + [x != g] (len_e + H(z))  >=  D_S(u),

``D_S`` the least distance over ``P_S``'s telescoping edges to an *exit value*: 0 at the goal,
``len_e + H(z)`` for a passing exit ``e = (x, z)``; ``inf`` when no safe finish exists.  A child
``(y, S_y)`` of ``(u, S)`` along a telescoping edge has ``S_y >= A_y S A_y'`` and a finish from
it is the tail of a blind walk from ``u``, so ``D_S(y)`` bounds it as well: one pass per
expansion bounds every child (:meth:`BlindSafe.distances`).

**Whatever the belief** (:meth:`BlindSafe._safe_h`).  ``H(v)``: the same with covariance 0 (only
the noise term reads the rows; a finish safe from ``S`` is safe from 0), as a shortest path on
pairs ``(v, x)`` "blind since ``v``, now at ``x``": a passing telescoping edge leads to ``(v, z)``,
a passing exit to ``(z, z)`` (after it the belief is some ``S_z >= 0``, blind again), ``(v, g)``
ends.  Every safe finish from ``v`` is such a chain of the same length, so ``H(v) = Dm[v, v]``
(and ``from_start(x) = Dm[s, x]`` for plans blind since the start) bound it from below: a bound
per node for the search and for ENHSP's guide (:mod:`tmpgen.planners.guide`).

**Soundness.**  ``D_S`` and ``H`` are lower bounds of the length of every finish that meets its
chance rows, so the search's ``f = dist + max(h, need, H, D) + w lb`` stays admissible (A* stays
optimal), and pruning labels with ``f >=`` the incumbent's cost never removes a plan cheaper
than it: no optimal safe plan is lost.  The shortest paths run to convergence (only the
converged value is the least length).  Round-off: the transport equals the covariance's lower
bound up to ~1e-12 relative; a row fails only above ``1 + ROW_TOL``, noise weights are lowered by
a relative 1e-9.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ...attachments.edges import sym_vec
from ...graph import arc_distances, dijkstra_from
from .bounds import potentials

if TYPE_CHECKING:
    from .problem import EdgeTransition

__all__ = ["BlindSafe", "ROW_TOL"]

#: A row fails the transported covariance only above ``1 + ROW_TOL`` (round-off of the transport).
ROW_TOL = 1e-7
#: Rows given the least-noise term (:meth:`BlindSafe._noise`): at most this many, one per edge ...
NOISE_ROWS = 1500
#: ... those whose value at the reference covariance is at least this.
NOISE_MIN = 0.3
#: Also the per-label bound (:meth:`BlindSafe.distances` at each expansion), beside ``H``.
PER_LABEL = True


def _row_mats(rows: np.ndarray) -> np.ndarray:
    """Rows ``(g11, 2 g12, 2 g13, g22, 2 g23, g33)`` as the symmetric ``G`` with ``<G, S> = row @ sym_vec(S)``."""
    G = np.empty((len(rows), 3, 3))
    G[:, 0, 0], G[:, 1, 1], G[:, 2, 2] = rows[:, 0], rows[:, 3], rows[:, 5]
    G[:, 0, 1] = G[:, 1, 0] = 0.5 * rows[:, 1]
    G[:, 0, 2] = G[:, 2, 0] = 0.5 * rows[:, 2]
    G[:, 1, 2] = G[:, 2, 1] = 0.5 * rows[:, 4]
    return G


def _references(n: int, start: int, sigma0: np.ndarray, trans: list[EdgeTransition]) -> np.ndarray:
    """The covariance at every node of the shortest walk (by length) from the start, NaN where no
    walk arrives: the belief of the cheapest labels (used only to choose rows)."""
    adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    best: dict[tuple[int, int], int] = {}
    for i, t in enumerate(trans):
        adj[t.source].append((t.target, t.length))
        k = (t.source, t.target)
        if k not in best or t.length < trans[best[k]].length:
            best[k] = i
    dist, parent = dijkstra_from([(start, 0.0)], lambda v: adj[v])
    R = np.full((n, 3, 3), np.nan)
    R[start] = sigma0
    for v in sorted(dist, key=lambda u: (dist[u], u)):
        if v != start and v in parent:
            R[v] = trans[best[(parent[v], v)]].apply(R[parent[v]])
    return R


class BlindSafe:
    """The blind-prefix bound of the module docstring for one problem.

    ``enabled``: some edge carries a row and some edge telescopes.  ``tele[i]``: transition ``i``
    telescopes; :meth:`distances` gives ``D_S`` for a label at ``u``."""

    def __init__(self, n: int, start: int, goal: int, sigma0: np.ndarray, transitions: Sequence[EdgeTransition]):
        trans = list(transitions)
        self.n, self.start, self.goal = n, start, goal
        self.sigma0 = np.asarray(sigma0, dtype=float)
        pot = potentials(n, goal, trans)
        self.comp, self.T = pot.comp, pot.T
        self.bad = pot.bad
        self.Tinv = np.linalg.inv(pot.T)
        self.src = np.array([t.source for t in trans], dtype=np.intp)
        self.dst = np.array([t.target for t in trans], dtype=np.intp)
        self.length = np.array([t.length for t in trans], dtype=float)
        self.per_label = PER_LABEL
        self.tele = np.array([pot.telescopes(i, t.source) for i, t in enumerate(trans)], dtype=bool)
        found = arc_distances([(t.source, t.target, t.length) for t in trans], [(goal, 0.0)], to_seeds=True)
        self.h = np.array([found.get(v, math.inf) for v in range(n)], dtype=float)
        self._parts: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # per component (cached)
        rows = [(i, np.asarray(t.chance, dtype=float).reshape(-1, 6)) for i, t in enumerate(trans)
                if t.chance is not None and len(t.chance)]
        self.enabled = bool(rows) and bool(self.tele.any())
        self.rows = np.concatenate([r for _, r in rows]) if rows else np.zeros((0, 6))
        self.row_edge = np.concatenate([np.full(len(r), i) for i, r in rows]) if rows else np.zeros(0, np.intp)
        # the noise a blind walk adds before a row is read, bounded below (module docstring)
        self.noise_rows, self.QD = self._noise(n, trans, pot)
        self.H = self.h.copy()
        self.from_start = self.h.copy()
        self.rounds = 0
        if self.enabled:
            self._safe_h()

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
            y = self.src[self.row_edge[rows]]
            val = np.einsum("ij,ij->i", self.rows[rows], Sy[y])
            fail[self.row_edge[rows[val > 1.0 + ROW_TOL]]] = True
            if len(self.noise_rows):  # the selected rows with the least noise a blind walk adds
                nr = self.noise_rows
                val = np.einsum("ij,ij->i", self.rows[nr], Sy[self.src[self.row_edge[nr]]]) + self.QD[:, u]
                fail[self.row_edge[nr[val > 1.0 + ROW_TOL]]] = True
        ok = edges[~fail[edges]]
        D = np.full(self.n, math.inf)
        ex = ok[~self.tele[ok]]
        if len(ex):
            np.minimum.at(D, self.src[ex], self.length[ex] + self.H[self.dst[ex]])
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

    def _noise(self, n: int, trans: list[EdgeTransition], pot: Any) -> tuple[np.ndarray, np.ndarray]:
        """The selected rows (indices into ``rows``) and ``QD`` (rows, n): ``QD[r, u]`` the least
        ``sum_e <G~_r, Q~_e>`` over blind walks from ``u`` to the row's node ``y`` (``inf``: none).

        Along a blind walk the covariance at ``y`` is ``A_y S A_y' + sum_e F_zy Q_e F_zy'`` (``z``
        each edge's target, ``Q_e = map_e(0)``), and ``<G, F_zy Q_e F_zy'> = <G~, Q~_e>`` with
        ``G~ = T_y^-T G T_y^-1``, ``Q~_e = T_z Q_e T_z'`` (``F_zy = T_y^-1 T_z``): a non-negative
        weight per edge (both PSD; negative round-off is clamped to 0, which lowers it), so the
        least sum over walks is a shortest path (Bellman-Ford backward from ``y``, all rows at
        once).  Rows are selected by their value at the reference covariance of the shortest walk
        from the start (at most :data:`NOISE_ROWS`, those above :data:`NOISE_MIN`, one per edge):
        the selection decides only how strong the bound is, never whether it is sound.  Values
        above ``1 + ROW_TOL`` are kept as ``inf``: the row fails there whatever the covariance
        (its transported part is ``>= 0``), the same decision as with the value."""
        empty = (np.zeros(0, np.intp), np.zeros((0, n)))
        ti = np.flatnonzero(self.tele)
        if not len(ti) or not len(self.rows):
            return empty
        R = _references(n, self.start, self.sigma0, trans)
        y_all = self.src[self.row_edge]
        okR = np.all(np.isfinite(R[y_all]), axis=(1, 2))
        ref = np.full(len(self.rows), -math.inf)
        ref[okR] = np.einsum("ij,ij->i", self.rows[okR], sym_vec(R[y_all[okR]]))
        best: dict[int, int] = {}
        for r in np.argsort(-ref, kind="stable").tolist():
            if ref[r] < NOISE_MIN or len(best) >= NOISE_ROWS:
                break
            best.setdefault(int(self.row_edge[r]), r)
        sel = np.array(sorted(best.values()), dtype=np.intp)
        if not len(sel):
            return empty
        Ty = self.Tinv[y_all[sel]]
        Gt = np.swapaxes(Ty, -1, -2) @ _row_mats(self.rows[sel]) @ Ty
        Tz = pot.T[self.dst[ti]]
        Q = np.stack([trans[i].floor() for i in ti])
        Qt = Tz @ Q @ np.swapaxes(Tz, -1, -2)
        c = np.maximum(np.einsum("rij,eij->re", Gt, 0.5 * (Qt + np.swapaxes(Qt, -1, -2))), 0.0) * (1.0 - 1e-9)
        order = np.argsort(self.src[ti], kind="stable")
        es, ed, c = self.src[ti][order], self.dst[ti][order], c[:, order]
        heads = np.flatnonzero(np.r_[True, es[1:] != es[:-1]])
        QD = np.full((len(sel), n), math.inf)
        QD[np.arange(len(sel)), y_all[sel]] = 0.0
        active = np.arange(len(sel))
        sh = es[heads]
        for _ in range(n + 1):  # Bellman-Ford, only on the rows that changed last time
            sub = QD[active]
            best = np.minimum(sub[:, sh], np.minimum.reduceat(sub[:, ed] + c[active], heads, axis=1))
            best[best > 1.0 + ROW_TOL] = math.inf  # past 1 the row fails whatever S: the value is not needed
            changed = (best < sub[:, sh]).any(axis=1)
            if not changed.any():
                break
            QD[active[:, None], sh[None, :]] = best
            active = active[changed]
        return sel, QD

    def _safe_h(self) -> None:
        """``H[v]``: a lower bound of the length of every safe finish from ``v`` *whatever* the
        belief.  A shortest path on pairs ``(v, x)``, "blind since ``v``, now at ``x``": a
        telescoping edge ``(x, z)`` whose rows pass at covariance 0 from ``v`` (only the noise
        term reads them: a finish safe from ``S`` is safe from 0, rows and maps being monotone)
        leads to ``(v, z)``; a passing exit ``(x, z)`` to ``(z, z)`` (after it the belief is some
        ``S_z >= 0``, blind again from ``z``); ``(v, g)`` is the goal.  Every safe finish from ``v``
        is such a chain of the same length, so the least length of a chain from ``(v, v)``,
        ``Dm[v, v]``, bounds it from below.  Bellman-Ford from above, run to convergence (it must:
        only the converged value is the least length), all pairs at once."""
        n = self.n
        E = len(self.src)
        ok = np.ones((n, E), dtype=bool)  # edge e passes for a chain blind since v (covariance 0)
        ok &= self.comp[None, :][:, self.src] == self.comp[:, None]
        if len(self.noise_rows):
            vv, rr = np.nonzero(self.QD.T > 1.0 + ROW_TOL)  # the row fails from v at covariance 0
            ok[vv, self.row_edge[self.noise_rows[rr]]] = False
        unchecked = np.isin(self.comp, list(self.bad))
        ok[unchecked] = False
        self._ok = ok

        def grouped(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            idx = idx[np.argsort(self.src[idx], kind="stable")]
            heads = np.flatnonzero(np.r_[True, self.src[idx][1:] != self.src[idx][:-1]]) if len(idx) else idx
            return idx, heads

        tel, th = grouped(np.flatnonzero(self.tele))
        ex, eh = grouped(np.flatnonzero(~self.tele))
        Dm = np.full((n, n), math.inf)
        Dm[:, self.goal] = np.where(self.comp == self.comp[self.goal], 0.0, math.inf)
        lt, le = self.length[tel][None, :], self.length[ex][None, :]
        okt, oke = ok[:, tel], ok[:, ex]
        for _ in range(n * n + 1):
            new = Dm.copy()
            if len(tel):
                cand = np.where(okt, Dm[:, self.dst[tel]] + lt, math.inf)
                st = self.src[tel][th]
                new[:, st] = np.minimum(new[:, st], np.minimum.reduceat(cand, th, axis=1))
            if len(ex):
                cand = np.where(oke, np.diagonal(Dm)[self.dst[ex]][None, :] + le, math.inf)
                se = self.src[ex][eh]
                new[:, se] = np.minimum(new[:, se], np.minimum.reduceat(cand, eh, axis=1))
            self.rounds += 1
            if np.array_equal(new, Dm):
                break
            Dm = new
        D0 = np.diagonal(Dm).copy()
        self.H = np.where(unchecked, self.h, np.maximum(self.h, D0))
        # blind since the start: every finish from (start, x) is at least this long
        self.from_start = np.where(unchecked, self.h, np.maximum(self.h, Dm[self.start]))

    def prefixes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The forward twin of :meth:`_safe_h`, for ENHSP's guide: ``(blind, observed, blind_ok)``.

        ``blind[u]``: the least length of a safe prefix from the start to ``u`` that takes no exit
        (blind since the start, entry covariances ``>= A_y Sigma0 A_y'`` plus the noise term from
        the start); ``observed[u]``: of one that took an exit (after its last exit at ``z`` it is
        blind since ``z``, covariance ``>= 0`` plus the noise term from ``z``); ``blind_ok[e]``:
        edge ``e``'s rows pass for a prefix blind since the start (else no such prefix takes it).
        Both by Bellman-Ford to convergence on the pairs of :meth:`_safe_h`, forward: every safe
        prefix is such a chain of the same length, so each value is a lower bound (``inf``: no
        safe prefix reaches ``u`` that way); without rows or blind edges: zeros and all True."""
        n, E = self.n, len(self.src)
        if not self.enabled:
            return np.zeros(n), np.zeros(n), np.ones(E, dtype=bool)
        ok = self._ok
        s = self.start
        # blind since the start: the transported Sigma0 and the noise from s read the rows
        c = int(self.comp[s])
        ok0 = np.zeros(E, dtype=bool)
        if c not in self.bad:
            nodes, edges, rows = self._part(c)
            A = self.Tinv[nodes] @ self.T[s]
            Sy = np.zeros((n, 6))
            Sy[nodes] = sym_vec(A @ self.sigma0 @ np.swapaxes(A, -1, -2))
            fail = np.zeros(E, dtype=bool)
            if len(rows):
                y = self.src[self.row_edge[rows]]
                val = np.einsum("ij,ij->i", self.rows[rows], Sy[y])
                fail[self.row_edge[rows[val > 1.0 + ROW_TOL]]] = True
            if len(self.noise_rows):
                nr = self.noise_rows
                val = np.einsum("ij,ij->i", self.rows[nr], Sy[self.src[self.row_edge[nr]]]) + self.QD[:, s]
                fail[self.row_edge[nr[val > 1.0 + ROW_TOL]]] = True
            ok0[edges] = ~fail[edges]
        tel = np.flatnonzero(self.tele)
        ex = np.flatnonzero(~self.tele)
        blind = np.full(n, math.inf)
        blind[s] = 0.0
        t0 = tel[ok0[tel]]
        for _ in range(n + 1):
            new = blind.copy()
            np.minimum.at(new, self.dst[t0], blind[self.src[t0]] + self.length[t0])
            if np.array_equal(new, blind):
                break
            blind = new
        Fm = np.full((n, n), math.inf)  # Fm[v, x]: the least length to (v, x), after an exit
        e0 = ex[ok0[ex]]
        seed = np.full(n, math.inf)
        np.minimum.at(seed, self.dst[e0], blind[self.src[e0]] + self.length[e0])
        okt, oke = ok[:, tel], ok[:, ex]
        for _ in range(n * n + 1):
            nxt = Fm.copy()
            d = np.diagonal(nxt).copy()
            np.minimum(d, seed, out=d)
            if len(ex):  # an exit from (v, x) to (z, z), passing for v
                vals = np.where(oke, Fm[:, self.src[ex]] + self.length[ex][None, :], math.inf).min(axis=0, initial=math.inf)
                # the least over v of each exit's value, then per target z
                np.minimum.at(d, self.dst[ex], vals)
            np.fill_diagonal(nxt, np.minimum(np.diagonal(nxt), d))
            if len(tel):  # a blind edge from (v, x) to (v, y), passing for v
                cand = np.where(okt, nxt[:, self.src[tel]] + self.length[tel][None, :], math.inf)
                np.minimum.at(nxt.T, self.dst[tel], cand.T)  # a view: per target y, every v
            if np.array_equal(nxt, Fm):
                break
            Fm = nxt
        return blind, Fm.min(axis=0), ok0
