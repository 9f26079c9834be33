"""Sound bounds on what any finish can still reach: the exact search's guide and the eta proof.

numpy only (no unified-planning).  Everything here is a *lower* bound on the goal trace of a
walk, or on the distance / time of a walk whose goal trace can still meet eta; the search
(:mod:`tmpgen.planners.exact.astar`) uses them to prune and to rank labels, and
:mod:`tmpgen.check.precheck` to prove a task infeasible before any planner runs.

**Dead reckoning telescopes.**  An edge whose map has no observation (``C == 0`` in its
linear-fractional form ``(A S + B)(C S + D)^-1``) is affine: ``map_e(S) = F_e S F_e' + Q_e`` with
``F_e = A / s``, ``s^2 = (A D')_{11}`` (the blocks are scaled copies of ``F`` and ``F^-T``) and
``Q_e = map_e(0)``.  For the odometry model every step Jacobian is ``[[I, b], [0, 1]]`` with
``b`` the step's displacement turned by 90 degrees, so ``F_e`` depends only on the two end points:
``F_e = T_y^-1 T_x`` for node potentials ``T_v``.  The potentials are built along a spanning forest
of the observation-free edges and *checked* on every such edge (relative 1e-7); a component where
the check fails is treated as observing (the generic, weaker bound below), so nothing depends on
the model being odometry.  Inside a checked component containing the goal ``g``, every
observation-free walk ``W: v -> g`` has ``F_W = F_vg = T_g^-1 T_v`` and, by induction on its edges,

    tr(map_W(S)) = tau_v(S) + q_W,   tau_v(S) = tr(F_vg S F_vg'),   q_W = sum_{e=(x,y) in W} c_e,
    c_e = tr(F_yg Q_e F_yg')  (>= 0),

exactly: the walk enters only through an additive, per-edge scalar ``q``.  ``tr`` is the
problem's trace, checked to be linear (``<P, S>``).

**A last observation bounds the rest.**  Any other finish is ``W1 . e . W2`` with ``e = (x, y)``
its last edge outside the checked part and ``W2`` observation-free from ``y`` (possibly empty,
``y = g``).  Every belief that reaches ``x`` is ``>= L_x`` (below), the maps are monotone, so the
goal trace is at least ``z_e + q_W2`` with ``z_e = tau_y(map_e(L_x))``.

**Forward lower bounds** ``L_v``: every covariance any walk from the start brings to ``v`` is
``>= L_v`` (Loewner).  Kleene iteration from ``L = 0``: ``L_v <- meet({map_e(L_u)} u {Sigma0 at
s})``, where ``meet(X, Y)`` is the lower bound of the simultaneous diagonalisation (``X = C C'``,
``C^-1 Y C^-T = U diag(d) U'``, ``meet = C U diag(min(1, d)) U' C'``, below both).  If every
``L_u`` is a valid lower bound, ``map_e(L_u) <= map_e(Sigma_u)`` for every reachable
``Sigma_u``, so the new ``L_v`` is one too: every iterate is sound, the iteration may stop at any
round (:data:`FORWARD_ROUNDS`).

**What the search reads** (per node ``v``, for a weight ``w_e`` = length or duration):

* ``front_v``: the Pareto set of ``(w_W, q_W)`` over observation-free walks ``v -> g`` (backward
  label-setting, ``q < eta``);
* ``obs_v``: the least ``w(W1) + w_e + w(W2)`` over finishes with a last generic edge whose
  bound ``z_e + q_W2 < eta`` (a backward Dijkstra from the edges' sources);
* so a label at ``v`` with covariance ``S`` needs at least
  ``min(obs_v, min{w : (w, q) in front_v, tau_v(S) + q < eta})`` more weight to end with a goal
  trace below eta (``inf``: it cannot, the label is dead);
* and its goal trace is at least ``min(tau_v(S) + qmin_v, zmin_v)`` (``zmin_v``: the least
  ``z_e + qmin_y`` over generic edges reachable from ``v``).

Round-off: the identities hold to about 1e-12 relative; every trace bound is lowered by a relative
:data:`MARGIN` (and every threshold raised by it) before it prunes anything.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ...graph import arc_distances

if TYPE_CHECKING:
    from .problem import EdgeTransition

__all__ = ["FinishBounds", "Potentials", "potentials", "forward_lower_bounds", "meet", "apply_maps", "stack_rows", "rows_fail", "linear_trace",
           "MARGIN", "FORWARD_ROUNDS"]

#: Relative margin by which every trace bound is lowered (round-off of the maps and potentials).
MARGIN = 1e-7
#: Relative tolerance of the telescoping check ``F_e == T_y^-1 T_x``.
TELESCOPE_TOL = 1e-7
#: Rounds of the forward Kleene iteration (each round is sound; more rounds, tighter bounds).
FORWARD_ROUNDS = 8
#: Front entries kept per node; past it one entry (w, qmin_v) stands for the rest (sound).
FRONT_CAP = 256


def apply_maps(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Stacked linear-fractional maps ``(A S + B)(C S + D)^-1`` (all (k, 3, 3)), symmetrised."""
    N = A @ S + B
    M = C @ S + D
    X = np.swapaxes(np.linalg.solve(np.swapaxes(M, -1, -2), np.swapaxes(N, -1, -2)), -1, -2)
    return 0.5 * (X + np.swapaxes(X, -1, -2))


def stack_rows(rows: Sequence[ArrayLike | None]) -> tuple[np.ndarray, np.ndarray] | None:
    """The chance rows of several edges (each None, empty or (r, 6)) in one (R, 6) array, with the
    index of the edge each row belongs to; None when no edge has a row."""
    parts = [(i, np.asarray(r, dtype=float).reshape(-1, 6)) for i, r in enumerate(rows) if r is not None and np.size(r)]
    if not parts:
        return None
    return (np.concatenate([r for _, r in parts]), np.concatenate([np.full(len(r), i) for i, r in parts]))


def rows_fail(stacked: tuple[np.ndarray, np.ndarray], s6: np.ndarray) -> np.ndarray:
    """The edges (indices, repeated) of :func:`stack_rows` whose chance rows ``<g, Sigma> <= 1``
    the covariance entries ``s6`` (``attachments.edges.sym_vec``) break."""
    rows, owner = stacked
    return owner[rows @ s6 > 1.0]


def meet(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """A common lower bound of stacked PSD matrices ``X``, ``Y`` (k, 3, 3) in the Loewner order.

    With ``X = C C'`` (Cholesky) and ``C^-1 Y C^-T = U diag(d) U'``: ``C U diag(min(1, d)) U' C'``
    is ``<= X`` (as ``diag(min(1, d)) <= I``) and ``<= Y`` (as ``<= diag(d)``); ``d`` is shrunk by
    a relative 1e-9.  Where ``X`` is (numerically) singular the result is 0 (a valid lower bound of
    anything PSD).  Round-off: about ``cond(X) * 1e-16`` relative, far below :data:`MARGIN` for
    the covariances of the EKF (condition numbers up to ~1e6)."""
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    out = np.zeros_like(X)
    lam = np.linalg.eigvalsh(X)
    ok = lam[:, 0] > 1e-10 * np.maximum(lam[:, -1], 1e-300)
    if ok.any():
        C = np.linalg.cholesky(X[ok])
        Ci = np.linalg.inv(C)
        Z = Ci @ Y[ok] @ np.swapaxes(Ci, -1, -2)
        d, U = np.linalg.eigh(0.5 * (Z + np.swapaxes(Z, -1, -2)))
        d = np.minimum(d, 1.0) * (1.0 - 1e-9)
        d = np.where(d > 0, d, 0.0)  # Y PSD: d >= 0 up to round-off; clamping lowers the bound
        CU = C @ U
        out[ok] = (CU * d[:, None, :]) @ np.swapaxes(CU, -1, -2)
    return 0.5 * (out + np.swapaxes(out, -1, -2))


def forward_lower_bounds(n: int, start: int, sigma0: np.ndarray, transitions: Sequence[EdgeTransition],
                         rounds: int = FORWARD_ROUNDS) -> np.ndarray:
    """``L`` (n, 3, 3): every covariance that any walk from ``start`` (from ``sigma0``) brings to
    node ``v`` is ``>= L[v]`` (module docstring).  Nodes no walk reaches keep ``L = 0``."""
    L = np.zeros((n, 3, 3))
    if not transitions:
        L[start] = sigma0
        return L
    src = np.array([t.source for t in transitions])
    dst = np.array([t.target for t in transitions])
    A = np.stack([t.A for t in transitions])
    B = np.stack([t.B for t in transitions])
    C = np.stack([t.C for t in transitions])
    D = np.stack([t.D for t in transitions])
    order = np.argsort(dst, kind="stable")
    dst_sorted = dst[order]
    # reachability from the start (unreached nodes must not contribute map_e(0) as a "bound")
    reach = np.zeros(n, dtype=bool)
    reach[start] = True
    out: list[list[int]] = [[] for _ in range(n)]
    for i, (a, b) in enumerate(zip(src.tolist(), dst.tolist())):
        out[a].append(b)
    stack = [start]
    while stack:
        v = stack.pop()
        for u in out[v]:
            if not reach[u]:
                reach[u] = True
                stack.append(u)
    live = reach[src[order]]
    order, dst_sorted = order[live], dst_sorted[live]
    # the start's extra candidate Sigma0 goes first in its group (groups sorted by node)
    grp = np.concatenate([[start], dst_sorted])
    extra = np.asarray(sigma0, dtype=float)[None]
    srt = np.argsort(grp, kind="stable")
    grp = grp[srt]
    Ao, Bo, Co, Do, so = A[order], B[order], C[order], D[order], src[order]
    prev = None
    for _ in range(rounds):
        img = apply_maps(Ao, Bo, Co, Do, L[so])
        new = _meet_groups(np.concatenate([extra, img])[srt], grp, n)
        if prev is not None and np.allclose(new, prev, rtol=1e-9, atol=0.0):
            return new
        prev = L = new
    return L


def _meet_groups(vals: np.ndarray, grp: np.ndarray, n: int) -> np.ndarray:
    """Per node the meet of its rows of ``vals`` (``grp`` sorted): pairwise tree reduction, each
    level one vectorised :func:`meet` over all groups; 0 for nodes without rows."""
    while True:
        first = np.r_[True, grp[1:] != grp[:-1]]
        start_idx = np.maximum.accumulate(np.where(first, np.arange(len(grp)), 0))
        pos = np.arange(len(grp)) - start_idx
        nxt_same = np.r_[grp[1:] == grp[:-1], False]
        left = (pos % 2 == 0) & nxt_same  # paired with the next row
        if not left.any():
            break
        li = np.flatnonzero(left)
        merged = meet(vals[li], vals[li + 1])
        keep = ~np.r_[False, left[:-1]]  # drop the right partners
        vals = vals.copy()
        vals[li] = merged
        vals, grp = vals[keep], grp[keep]
    out = np.zeros((n, 3, 3))
    out[grp] = vals
    return out


def linear_trace(trace: Callable[[np.ndarray], float]) -> np.ndarray | None:
    """``P`` with ``trace(S) == <P, S>`` for symmetric ``S``, or ``None`` if ``trace`` is not linear."""
    P = np.zeros((3, 3))
    for i in range(3):
        for j in range(i, 3):
            E = np.zeros((3, 3))
            E[i, j] = E[j, i] = 1.0
            v = float(trace(E))
            if i == j:
                P[i, i] = v
            else:
                P[i, j] = P[j, i] = 0.5 * v
    rng = np.random.default_rng(0)
    for _ in range(4):
        G = rng.normal(size=(3, 3))
        S = G @ G.T
        if not math.isclose(float(trace(S)), float(np.sum(P * S)), rel_tol=1e-12, abs_tol=1e-12):
            return None
    if np.linalg.eigvalsh(P).min() < -1e-12:
        return None  # not monotone
    return P


@dataclass(frozen=True, eq=False)
class Potentials:
    """The telescoping structure of the observation-free edges (module docstring): ``F`` the
    congruence factor of each affine edge (by transition index), ``T`` (n, 3, 3) the node
    potentials (``F_e = T_y^-1 T_x`` on every edge of ``F`` in a component not in ``bad``),
    ``comp`` each node's component (its root node), ``bad`` the components where the check failed."""

    F: dict[int, np.ndarray]
    T: np.ndarray
    comp: np.ndarray
    bad: frozenset[int]

    def telescopes(self, i: int, source: int) -> bool:
        """Is transition ``i`` (from ``source``) an affine edge of a checked component?"""
        return i in self.F and int(self.comp[source]) not in self.bad


def potentials(n: int, goal: int, trans: Sequence[EdgeTransition]) -> Potentials:
    """Potentials along a spanning forest of the observation-free edges (rooted at ``goal`` first),
    checked on every such edge (relative :data:`TELESCOPE_TOL`; module docstring)."""
    F: dict[int, np.ndarray] = {}
    cand = [i for i, t in enumerate(trans) if not np.any(t.C)]
    if cand:
        A = np.stack([trans[i].A for i in cand])
        AD = A @ np.swapaxes(np.stack([trans[i].D for i in cand]), -1, -2)
        s2 = AD[:, 0, 0]
        good = (s2 > 0) & np.all(np.abs(AD - s2[:, None, None] * np.eye(3)) <= 1e-9 * np.abs(s2)[:, None, None],
                                 axis=(1, 2))
        for k in np.flatnonzero(good).tolist():
            F[cand[k]] = A[k] / math.sqrt(s2[k])
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for i in F:
        t = trans[i]
        adj[t.source].append((i, t.target))
        adj[t.target].append((i, t.source))
    T: list[np.ndarray | None] = [None] * n
    comp = [-1] * n
    order = [goal] + [v for v in range(n) if v != goal]
    for root in order:
        if comp[root] >= 0:
            continue
        comp[root] = root
        T[root] = np.eye(3)
        stack = [root]
        while stack:
            v = stack.pop()
            for i, u in adj[v]:
                if comp[u] >= 0:
                    continue
                t = trans[i]
                Tv = T[v]
                assert Tv is not None
                # F_e = T_y^-1 T_x: from x known, T_y = T_x F_e^-1; from y known, T_x = T_y F_e
                T[u] = Tv @ np.linalg.inv(F[i]) if t.source == v else Tv @ F[i]
                comp[u] = root
                stack.append(u)
    bad: set[int] = set()
    if F:
        keys = list(F)
        Fs = np.stack([F[i] for i in keys])
        Tx = np.stack([T[trans[i].source] for i in keys])  # type: ignore[misc]
        Ty = np.stack([T[trans[i].target] for i in keys])  # type: ignore[misc]
        err = np.abs(np.linalg.solve(Ty, Tx) - Fs).max(axis=(1, 2))
        tol = TELESCOPE_TOL * np.maximum(1.0, np.abs(Fs).max(axis=(1, 2)))
        bad = {comp[trans[keys[k]].source] for k in np.flatnonzero(err > tol).tolist()}
    return Potentials(F, np.stack([np.eye(3) if x is None else x for x in T]), np.array(comp), frozenset(bad))


@dataclass(frozen=True, eq=False)
class _Front:
    """One weight's bounds: per node the front (w ascending, q descending) and ``obs``.

    ``wpad``/``qpad`` (n, F + 1): the fronts padded to one width for the vectorised query of
    :meth:`FinishBounds.many` (``q`` padded with ``-inf``, ``w`` with ``inf``, so the number of
    entries with ``q >= thr`` indexes the first entry below ``thr``, or the padding)."""

    w: tuple[np.ndarray, ...]
    q: tuple[np.ndarray, ...]
    obs: np.ndarray
    wpad: np.ndarray
    qpad: np.ndarray


class FinishBounds:
    """The bounds of the module docstring for one problem (``ExactProblem``-like ``p``).

    ``lb_trace(v, S)``: a lower bound of the goal trace of every finish from ``(v, S)``;
    ``need(v, S, which)``: a lower bound of the ``which`` (``"length"`` or ``"duration"``) of every
    finish from ``(v, S)`` whose goal trace is below eta (``inf``: none is); ``start_trace``: the
    smallest goal trace any plan can reach is at least this.  ``transitions`` may be a subset of
    the problem's (e.g. without the edges the chance constraint blocks); ``lower`` are the forward
    lower bounds ``L_v`` (computed when not given)."""

    def __init__(self, n: int, start: int, goal: int, sigma0: np.ndarray, transitions: Sequence[EdgeTransition],
                 trace: Callable[[np.ndarray], float], eta: float | None,
                 lower: np.ndarray | None = None, rounds: int = FORWARD_ROUNDS):
        self.n, self.goal, self.eta = n, goal, eta
        P = linear_trace(trace)
        self.enabled = P is not None
        self.P = P if P is not None else np.eye(3)
        self.M = np.zeros((n, 3, 3))  # tau_v(S) = <M_v, S>; zero where v has no telescoping walk to g
        self.tele = np.zeros(n, dtype=bool)
        self.qmin = np.full(n, math.inf)
        self.zmin = np.full(n, math.inf)
        self._fronts: dict[str, _Front] = {}
        if not self.enabled:
            return
        self.lower = lower if lower is not None else forward_lower_bounds(n, start, np.asarray(sigma0, float),
                                                                          transitions, rounds)
        trans = list(transitions)
        generic = self._telescope(trans)
        self.qmin = self._qmin(trans)
        z = self._generic_z(trans, generic)
        self.zmin = self._zmin(trans, generic, z)
        if eta is not None:
            self._fronts = {which: self._front(trans, generic, z, which) for which in ("length", "duration")}

    # ........................................................ structure

    def _telescope(self, trans: list[EdgeTransition]) -> list[bool]:
        """Potentials on the observation-free components (:func:`potentials`); returns which
        transitions are generic."""
        n = self.n
        pot = potentials(n, self.goal, trans)
        F, T, comp, bad = pot.F, pot.T, pot.comp, pot.bad
        gcomp = comp[self.goal]
        ok_goal = gcomp not in bad
        Tg = T[self.goal]
        assert Tg is not None
        for v in range(n):
            if v == self.goal or (ok_goal and comp[v] == gcomp):
                Tv = T[v]
                assert Tv is not None
                Fvg = np.linalg.solve(Tg, Tv) if v != self.goal else np.eye(3)
                self.M[v] = Fvg.T @ self.P @ Fvg  # the empty walk at g: tau_g = trace
                self.tele[v] = True
        self.tele_edge = [i in F and ok_goal and comp[trans[i].source] == gcomp for i in range(len(trans))]
        self.c = np.zeros(len(trans))
        ti = [i for i, x in enumerate(self.tele_edge) if x]
        if ti:
            ts = [trans[i] for i in ti]
            Q = apply_maps(np.stack([t.A for t in ts]), np.stack([t.B for t in ts]), np.stack([t.C for t in ts]),
                       np.stack([t.D for t in ts]), np.zeros((len(ts), 3, 3)))
            self.c[ti] = np.maximum(np.einsum("kij,kij->k", self.M[[t.target for t in ts]], Q), 0.0)
        return [not x for x in self.tele_edge]

    def _qmin(self, trans: list[EdgeTransition]) -> np.ndarray:
        """Least ``q_W`` over telescoping walks ``v -> g`` (Dijkstra on ``c_e``, backward)."""
        return _dijkstra_back(self.n, self.goal, [(t.source, t.target, self.c[i]) for i, t in enumerate(trans)
                                                  if self.tele_edge[i]])

    def _generic_z(self, trans: list[EdgeTransition], generic: list[bool]) -> np.ndarray:
        """``z_e = tau_y(map_e(L_x))`` per transition (``inf`` where ``y`` has no telescoping walk to g)."""
        z = np.full(len(trans), math.inf)
        idx = [i for i, g in enumerate(generic) if g and self.tele[trans[i].target]]
        if idx:
            ts = [trans[i] for i in idx]
            X = apply_maps(np.stack([t.A for t in ts]), np.stack([t.B for t in ts]), np.stack([t.C for t in ts]),
                       np.stack([t.D for t in ts]), self.lower[[t.source for t in ts]])
            vals = np.einsum("kij,kij->k", self.M[[t.target for t in ts]], X)
            z[idx] = np.maximum(vals, 0.0)
        return z

    def _zmin(self, trans: list[EdgeTransition], generic: list[bool], z: np.ndarray) -> np.ndarray:
        """Least ``z_e + qmin_y`` over generic edges whose source is reachable from ``v``."""
        into: list[list[int]] = [[] for _ in range(self.n)]
        for t in trans:
            into[t.target].append(t.source)
        val = np.full(self.n, math.inf)
        cand = sorted((float(z[i] + self.qmin[t.target]), i) for i, t in enumerate(trans)
                      if generic[i] and math.isfinite(z[i] + self.qmin[t.target]))
        for zv, i in cand:  # increasing: the first value to reach a node is its minimum
            x = trans[i].source
            if val[x] <= zv:
                continue
            val[x] = zv
            stack = [x]
            while stack:
                v = stack.pop()
                for u in into[v]:
                    if val[u] > zv:
                        val[u] = zv
                        stack.append(u)
        return val

    def _front(self, trans: list[EdgeTransition], generic: list[bool], z: np.ndarray, which: str) -> _Front:
        n, eta = self.n, self.eta
        limit = math.inf if eta is None else eta * (1.0 + MARGIN)
        wt = [float(getattr(t, which)) for t in trans]
        into: list[list[int]] = [[] for _ in range(n)]
        for i, t in enumerate(trans):
            if self.tele_edge[i]:
                into[t.target].append(i)
        fw: list[list[float]] = [[] for _ in range(n)]
        fq: list[list[float]] = [[] for _ in range(n)]
        best = [math.inf] * n
        heap = [(0.0, 0.0, self.goal)] if self.tele[self.goal] else []
        while heap:
            w, q, v = heapq.heappop(heap)
            if q >= best[v]:
                continue
            if len(fw[v]) >= FRONT_CAP:  # one entry (w, qmin_v) stands for every later one
                q = float(self.qmin[v])
                if q >= best[v]:
                    continue
            best[v] = q
            fw[v].append(w)
            fq[v].append(q)
            for i in into[v]:
                nq = q + self.c[i]
                u = trans[i].source
                if nq < best[u] and nq < limit:
                    heapq.heappush(heap, (w + wt[i], nq, u))
        ws = tuple(np.array(x) for x in fw)
        qs = tuple(np.array(x) for x in fq)
        # obs: least w(W1) + w_e + w(W2) over generic e with z_e + q_W2 < eta
        seeds: list[tuple[float, int]] = []
        for i, t in enumerate(trans):
            if not generic[i] or not math.isfinite(z[i]):
                continue
            tail = _first_below(ws[t.target], qs[t.target], limit - z[i] * (1.0 - MARGIN))
            if math.isfinite(tail):
                seeds.append((wt[i] + tail, t.source))
        obs = _dijkstra_back(n, None, [(t.source, t.target, wt[i]) for i, t in enumerate(trans)], seeds)
        width = max((len(x) for x in ws), default=0)
        wpad = np.full((n, width + 1), math.inf)
        qpad = np.full((n, width + 1), -math.inf)
        for v in range(n):
            wpad[v, :len(ws[v])] = ws[v]
            qpad[v, :len(qs[v])] = qs[v]
        return _Front(ws, qs, obs, wpad, qpad)

    # ........................................................ queries

    def tau(self, v: int, S: np.ndarray) -> float:
        return float(np.sum(self.M[v] * S)) if self.tele[v] else math.inf

    def lb_trace(self, v: int, S: np.ndarray) -> float:
        """Lower bound of the goal trace of every finish from ``(v, S)`` (0 when disabled)."""
        if not self.enabled:
            return 0.0
        lin = self.tau(v, S) + self.qmin[v] if self.tele[v] else math.inf
        return max(0.0, min(lin, float(self.zmin[v])) * (1.0 - MARGIN))

    def need(self, v: int, S: np.ndarray, which: str = "length") -> float:
        """Lower bound of the ``which`` of every finish from ``(v, S)`` ending below eta (0 when
        there is no eta or the bounds are disabled; ``inf`` when no finish can)."""
        if not self.enabled or self.eta is None:
            return 0.0
        f = self._fronts[which]
        best = float(f.obs[v])
        if self.tele[v]:
            thr = self.eta * (1.0 + MARGIN) - self.tau(v, S) * (1.0 - MARGIN)
            best = min(best, _first_below(f.w[v], f.q[v], thr))
        return best

    def many(self, vs: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``need`` by length, ``need`` by duration and ``lb_trace`` for labels at nodes ``vs``
        (k,) with covariances ``S`` (k, 3, 3), the same numbers as the scalar methods."""
        k = len(vs)
        if not self.enabled:
            z = np.zeros(k)
            return z, z, z
        tau = np.einsum("kij,kij->k", self.M[vs], S)
        tele = self.tele[vs]
        lin = np.where(tele, tau + self.qmin[vs], math.inf)
        lbt = np.maximum(0.0, np.minimum(lin, self.zmin[vs]) * (1.0 - MARGIN))
        if self.eta is None:
            z = np.zeros(k)
            return z, z, lbt
        out = []
        thr = self.eta * (1.0 + MARGIN) - tau * (1.0 - MARGIN)
        for which in ("length", "duration"):
            f = self._fronts[which]
            first = (f.qpad[vs] >= thr[:, None]).sum(axis=1)  # q descending: the first entry below thr
            front = np.where(tele, f.wpad[vs, first], math.inf)
            out.append(np.minimum(f.obs[vs], front))
        return out[0], out[1], lbt

    def start_bound(self, start: int, sigma0: np.ndarray) -> float:
        """The smallest goal trace any walk from the start can reach is at least this."""
        return self.lb_trace(start, sigma0)


def _first_below(ws: np.ndarray, qs: np.ndarray, thr: float) -> float:
    """The least ``w`` of a front entry with ``q < thr`` (``qs`` descending, ``ws`` ascending)."""
    if not len(qs) or not qs[-1] < thr:
        return math.inf
    k = int(np.searchsorted(-qs, -thr, side="right"))  # first index with q < thr
    return float(ws[k])


def _dijkstra_back(n: int, goal: int | None, edges: list[tuple[int, int, float]],
                   seeds: list[tuple[float, int]] | None = None) -> np.ndarray:
    """Least ``seed + sum of weights`` from every node along ``edges`` (source, target, weight) to
    ``goal`` (value 0) or to the seeds ``(value, node)`` (:func:`tmpgen.graph.arc_distances` on the
    reversed edges)."""
    seeds = [*(seeds or []), *(((0.0, goal),) if goal is not None else ())]
    found = arc_distances(edges, [(v, d) for d, v in seeds], to_seeds=True)
    dist = np.full(n, math.inf)
    for v, d in found.items():
        dist[v] = d
    return dist
