"""A sound lower bound of the length of every *safe* finish: which beliefs can no longer leave a
node safely within a distance budget (the collision chance constraint's rows, backward).

numpy only.  The bounds of :mod:`.bounds` see eta but not the chance rows, so on a task where the
chance constraint (not eta) forces the detour -- a short, blind lane whose 3-sigma ellipse leaves
the free space near the goal -- every label in the short lane keeps ``f = dist + h_dist`` far
below the optimum, and the search expands every combination of them (the ring hall,
``scenarios/ring_hall.yaml``).  :class:`SafeFinish` gives per label ``(v, S)`` a lower bound of the
length of every finish from ``v`` whose every edge meets its chance rows at its entry covariance.

**Doomed sets.**  For a node ``v`` and a budget ``d`` let ``D_v(d)`` be the set of covariances
``S`` from which *no* safe finish (a walk ``v -> g``, every edge's rows ``<G, Sigma_entry> <= 1``
met) is shorter than ``d``.  Every edge map is monotone (Loewner) and every row has ``G`` PSD, so
``D_v(d)`` is an up-set: ``S in D_v(d)`` and ``S' >= S`` give ``S' in D_v(d)`` (a finish safe
from ``S'`` is safe from ``S``).  It shrinks as ``d`` grows, contains everything for ``d <=
h_v`` (no walk to the goal is shorter than the shortest one) and satisfies, for ``v != g``,

    D_v(d) = intersection over out-edges e = (v, y) of  ( V_e  union  map_e^-1( D_y(d - len_e) ) ),

``V_e`` the covariances that break one of ``e``'s rows.  At the goal the empty finish is safe:
``D_g(d)`` is empty for ``d > 0``.

**Principal up-sets.**  Per node a reference covariance ``R_v`` (positive definite: the
covariance of the shortest walk from the start, exactly the cheap, blind labels the search must
discard) and per budget level ``k`` a threshold ``t_v[k]`` stand for the inner approximation
``{S : S >= t_v[k] R_v}`` of ``D_v(d_v[k])``.  Budgets lie on a per-node grid ``d_v[k] = h_v + k
delta_v``.  The thresholds come from the recursion, which needs only the principal element
``t R_u`` (up-sets are closed upwards, the maps and rows monotone):

* ``t R_u`` breaks a row ``G`` of ``e`` once ``t >= rho_e = (1 + 1e-9) / max_r <G_r, R_u>``
  (then every ``S >= t R_u`` has ``<G, S> >= t <G, R_u> > 1``);
* ``map_e(t R_u) >= s R_y`` (``s = t_y[j]``, ``j`` the first level of ``y`` with ``d_y[j] >= d -
  len_e``: ``D_y(d_y[j])`` lies inside ``D_y(d - len_e)``) puts every ``S >= t R_u`` into
  ``map_e^-1(D_y(d - len_e))``.  For an edge without observation (``C == 0``) the map is affine,
  ``map_e(t R) = t X_e + Q_e`` with ``Q_e = map_e(0)``, ``X_e = map_e(R_u) - Q_e``, and the least
  such ``t`` is ``theta_e(s) = lambda_max(X_e^-1/2 (s R_y - Q_e) X_e^-1/2)`` (``<= 0``: every
  ``t``).  For an observing edge only ``s = 0`` is used (every ``S`` maps into the doomed set),
  otherwise ``theta_e = inf``: weaker, still sound.

So ``t_u[k] = max over out-edges of min(rho_e, theta_e(t_y[j]))`` (0 without out-edges, ``inf``
at the goal for ``d > 0``).  Kleene iteration from "nothing doomed" (``t = inf`` except level 0,
where ``t = 0``): if every ``{S >= t_y R_y}`` lies inside ``D_y``, the new ``{S >= t_u R_u}`` lies
inside ``D_u`` by the recursion above, so **every iterate is sound** and the iteration may stop
at any round (:data:`SAFE_ROUNDS`, or when nothing changes).

**What the search reads.**  A label ``(v, S)`` with ``mu = lambda_min(R_v^-1/2 S R_v^-1/2)`` has
``S >= mu R_v``; the largest level with ``t_v[k] <= mu`` puts ``S`` in ``D_v(d_v[k])``: every safe
finish from it is at least ``d_v[k]`` long (:meth:`SafeFinish.need`).  Pruning by it never
removes an optimal safe plan: the search's ``f = dist + max(h, need, need_safe) + w lb`` stays a
lower bound of the cost of every safe, feasible completion, so A* stays optimal, and a label with
``f`` above the incumbent has no completion cheaper than it.  Round-off: ``theta`` and ``rho`` are
raised by a relative 1e-9 (plus 1e-12 absolute), ``mu`` lowered by 1e-9 before the comparison.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ...graph import arc_distances, dijkstra_from
from .bounds import apply_maps, meet

if TYPE_CHECKING:
    from .problem import EdgeTransition

__all__ = ["SafeFinish", "SAFE_LEVELS", "SAFE_ROUNDS"]

#: Budget levels per node (the grid ``h_v + k delta_v``, ``k < SAFE_LEVELS``).
SAFE_LEVELS = 48
#: Most rounds of the backward Kleene iteration (every round is sound).
SAFE_ROUNDS = 400
#: Grid spacing: ``delta_v = max(SAFE_STEP_MIN, h_v / SAFE_STEP_DIV)`` [m].
SAFE_STEP_MIN = 0.25
SAFE_STEP_DIV = 12.0
_REL = 1e-9
SAFE_REFERENCE = "meet"
#: The ladder of scales ``T`` at which the observing edges' maps are evaluated (theta's upper bounds).
_LADDER = np.geomspace(1e-3, 1e5, 84)


def _sym6_to_mats(rows: np.ndarray) -> np.ndarray:
    """Rows ``(g11, 2 g12, 2 g13, g22, 2 g23, g33)`` as symmetric matrices ``G`` with ``<G, S> = row @ sym_vec(S)``."""
    r = np.asarray(rows, dtype=float).reshape(-1, 6)
    G = np.empty((len(r), 3, 3))
    G[:, 0, 0], G[:, 1, 1], G[:, 2, 2] = r[:, 0], r[:, 3], r[:, 5]
    G[:, 0, 1] = G[:, 1, 0] = 0.5 * r[:, 1]
    G[:, 0, 2] = G[:, 2, 0] = 0.5 * r[:, 2]
    G[:, 1, 2] = G[:, 2, 1] = 0.5 * r[:, 4]
    return G


def _inv_sqrt(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``X^-1/2`` of stacked symmetric matrices and which were (numerically) positive definite."""
    lam, U = np.linalg.eigh(X)
    ok = lam[:, 0] > 1e-12 * np.maximum(np.abs(lam[:, -1]), 1e-300)
    inv = np.where(ok[:, None], 1.0 / np.sqrt(np.where(lam > 0, lam, 1.0)), 0.0)
    return (U * inv[:, None, :]) @ np.swapaxes(U, -1, -2), ok


class SafeFinish:
    """The doomed-set thresholds of the module docstring for one problem.

    ``need(vs, S)``: per label a lower bound of the length of every safe finish (``h_v`` at least
    where nothing more is known).  ``enabled`` is False when no edge carries a row."""

    def __init__(self, n: int, start: int, goal: int, sigma0: np.ndarray, transitions: Sequence[EdgeTransition],
                 *, levels: int = SAFE_LEVELS, rounds: int = SAFE_ROUNDS):
        self.n, self.goal, self.levels = n, goal, levels
        trans = list(transitions)
        self.enabled = any(t.chance is not None and len(t.chance) for t in trans)
        self.h = np.full(n, math.inf)
        self.t = np.full((n, levels), math.inf)
        self.W = np.zeros((n, 3, 3))
        self.ref_ok = np.zeros(n, dtype=bool)
        self.rounds = 0
        if not self.enabled or not trans:
            return
        found = arc_distances([(t.source, t.target, t.length) for t in trans], [(goal, 0.0)], to_seeds=True)
        for v, d in found.items():
            self.h[v] = d
        self.delta = np.maximum(SAFE_STEP_MIN, np.where(np.isfinite(self.h), self.h, 0.0) / SAFE_STEP_DIV)
        self.grid = self.h[:, None] + self.delta[:, None] * np.arange(levels)[None, :]
        R = self._references(n, start, np.asarray(sigma0, dtype=float), trans)
        self.W, ok = _inv_sqrt(np.where(np.isfinite(R), R, 0.0))
        self.ref_ok = ok & np.all(np.isfinite(R), axis=(1, 2))
        self._solve(trans, R, rounds)

    # ........................................................ construction

    @staticmethod
    def _references(n: int, start: int, sigma0: np.ndarray, trans: list[EdgeTransition]) -> np.ndarray:
        """``R_v``: the covariance at ``v`` of the shortest walk from the start (a Dijkstra tree by
        length; NaN where no walk arrives).  Any positive definite choice is sound; this one is the
        belief of the cheapest labels, the ones a blind short cut produces."""
        out: list[list[tuple[int, tuple[float, int]]]] = [[] for _ in range(n)]
        for i, t in enumerate(trans):
            out[t.source].append((t.target, (t.length, i)))
        adj = {v: [(u, w) for u, (w, _) in out[v]] for v in range(n)}
        dist, parent = dijkstra_from([(start, 0.0)], lambda v: adj[v])
        best: dict[tuple[int, int], int] = {}
        for i, t in enumerate(trans):  # the cheapest edge between two nodes (the tree's)
            k = (t.source, t.target)
            if k not in best or t.length < trans[best[k]].length:
                best[k] = i
        R = np.full((n, 3, 3), np.nan)
        R[start] = sigma0
        for v in sorted(dist, key=lambda u: (dist[u], u)):
            if v == start or v not in parent:
                continue
            u = parent[v]
            R[v] = trans[best[(u, v)]].apply(R[u])
        if SAFE_REFERENCE == "tree":
            return R
        # the meet of the one-edge arrivals from every in-neighbour's tree covariance: below each
        M = R.copy()
        for i, t in enumerate(trans):
            if t.target == start or not np.all(np.isfinite(R[t.source])) or not np.all(np.isfinite(M[t.target])):
                continue
            M[t.target] = meet(M[t.target][None], t.apply(R[t.source])[None])[0]
        return M

    def _solve(self, trans: list[EdgeTransition], R: np.ndarray, rounds: int) -> None:
        n, K, goal = self.n, self.levels, self.goal
        src = np.array([t.source for t in trans], dtype=np.intp)
        dst = np.array([t.target for t in trans], dtype=np.intp)
        length = np.array([t.length for t in trans])
        usable = self.ref_ok[src] & self.ref_ok[dst] & np.isfinite(self.h[dst]) & (src != goal)
        # rho_e: the least t at which t R_u breaks one of e's rows
        rho = np.full(len(trans), math.inf)
        for i, t in enumerate(trans):
            if t.chance is None or not len(t.chance) or not self.ref_ok[t.source]:
                continue
            G = _sym6_to_mats(t.chance)
            psd = np.linalg.eigvalsh(G)[:, 0] >= -1e-12 * np.maximum(np.abs(G).max(axis=(1, 2)), 1e-300)
            if not psd.any():
                continue
            vals = np.einsum("rij,ij->r", G[psd], R[t.source])
            top = float(vals.max())
            if top > 0:
                rho[i] = (1.0 + _REL) / top + 1e-12
        # theta_e(s) = lambda_max(s M1 - M0) for the affine edges
        affine = np.array([not np.any(t.C) for t in trans]) & usable
        ia = np.flatnonzero(affine)
        M1 = np.zeros((len(ia), 3, 3))
        M0 = np.zeros((len(ia), 3, 3))
        if len(ia):
            Q = np.stack([trans[i].floor() for i in ia])
            X = np.stack([trans[i].apply(R[src[i]]) for i in ia]) - Q
            Xi, okx = _inv_sqrt(X)
            M1 = Xi @ R[dst[ia]] @ Xi
            M0 = Xi @ Q @ Xi
            ia, M1, M0 = ia[okx], M1[okx], M0[okx]
        # every other usable edge (observing): nu[e, i] = lambda_min(R_y^-1/2 map_e(T_i R_u) R_y^-1/2)
        # on a geometric ladder T_i; map_e(T_i R_u) >= nu R_y, so theta_e(s) <= the first T_i with
        # nu[e, i] >= s (monotone in i, as the map is)
        other = np.flatnonzero(usable & ~np.isin(np.arange(len(trans)), ia))
        nu = np.zeros((len(other), len(_LADDER)))
        if len(other):
            A, B, Cm, D = (np.stack([getattr(trans[i], x) for i in other]) for x in "ABCD")
            Wy = self.W[dst[other]]
            Ru = R[src[other]]
            for k, T in enumerate(_LADDER):
                Y = apply_maps(A, B, Cm, D, T * Ru)
                nu[:, k] = np.linalg.eigvalsh(Wy @ Y @ Wy)[:, 0] * (1.0 - _REL)
            nu = np.maximum.accumulate(nu, axis=1)  # monotone in T: a larger T proves as much
        # the downstream level of each (edge, level): the first d_y[j] >= d_u[k] - len_e
        budget = self.grid[src] - length[:, None]  # (E, K)
        with np.errstate(invalid="ignore"):
            j = np.ceil((budget - self.h[dst][:, None]) / self.delta[dst][:, None] - 1e-12)
        j = np.where(np.isfinite(j), j, K)  # an unreachable target: never used (usable False)
        j = np.clip(j, 0, K).astype(np.intp)  # K: beyond y's grid, nothing known (s = inf)
        t = np.full((n, K + 1), math.inf)  # column K: beyond the grid
        t[:, 0] = 0.0  # no finish is shorter than h_v
        t[goal, 1:K] = math.inf
        t[goal, 0] = 0.0 if self.h[goal] <= 0 else math.inf
        has_out = np.bincount(src, minlength=n) > 0
        for r in range(rounds):
            s = t[dst[:, None], j]  # (E, K)
            theta = np.where(s == 0.0, 0.0, math.inf)
            if len(other):
                so = s[other]  # (O, K)
                first = (nu[:, None, :] < so[..., None]).sum(axis=2)  # ladder steps that do not reach s
                th = np.append(_LADDER, math.inf)[first]
                theta[other] = np.where(so == 0.0, 0.0, th)
            if len(ia):
                sa = s[ia]  # (A, K)
                fin = np.isfinite(sa)
                Mx = np.where(fin[..., None, None], sa[..., None, None], 0.0) * M1[:, None] - M0[:, None]
                lam = np.linalg.eigvalsh(Mx)[..., -1]
                th = np.maximum(lam, 0.0) * (1.0 + _REL) + 1e-12
                theta[ia] = np.where(fin, np.where(sa == 0.0, 0.0, th), math.inf)
            tau = np.minimum(rho[:, None], theta)
            tau = np.where(usable[:, None], tau, math.inf)  # nothing known through the edge
            new = np.full((n, K), -math.inf)
            np.maximum.at(new, src, tau)
            new = np.where(has_out[:, None], new, 0.0)
            new[:, 0] = 0.0
            new[goal, 1:] = math.inf
            new = np.minimum(new, t[:, :K])  # monotone: a doomed set never shrinks (each iterate sound)
            self.rounds = r + 1
            if np.array_equal(new, t[:, :K]):
                break
            t[:, :K] = new
        # a larger budget dooms less: {S >= t[k] R} lies inside D(d[k]), inside D(d[k-1]), so the
        # thresholds may be lowered to the least of the levels above (sound, and nondecreasing)
        self.t = np.minimum.accumulate(t[:, :K][:, ::-1], axis=1)[:, ::-1]

    # ........................................................ queries

    def need(self, vs: np.ndarray, S: np.ndarray) -> np.ndarray:
        """Per label ``(vs[i], S[i])`` a lower bound of the length of every safe finish (module
        docstring); ``0`` where the bound knows nothing (disabled, or no reference at the node)."""
        vs = np.asarray(vs, dtype=np.intp)
        out = np.zeros(len(vs))
        if not self.enabled or not len(vs):
            return out
        ok = self.ref_ok[vs]
        if not ok.any():
            return out
        W = self.W[vs[ok]]
        mu = np.linalg.eigvalsh(W @ S[ok] @ W)[:, 0] * (1.0 - _REL)
        tv = self.t[vs[ok]]  # (k, K) nondecreasing
        lvl = (tv <= mu[:, None]).sum(axis=1) - 1  # the last level doomed (t[0] = 0 <= mu always)
        lvl = np.clip(lvl, 0, self.levels - 1)
        vals = self.grid[vs[ok], lvl]
        out[ok] = np.where(np.isfinite(vals), vals, 0.0)
        return out
