"""tmpgen's exact belief-space planner: the optimality oracle for every other planner.

Best-first (A*) search over *labels* ``(waypoint, time, charge, Sigma)`` on the roadmap, with the
exact EKF covariance of every edge, the compiler's cost and every constraint of the PDDL+ model:

* cost = total distance + ``trace_weight`` * tr(Sigma_goal), full 3x3 trace (the paper's cost with
  ``CompileOptions.trace_weight``; the PDDL files' ``total-cost`` is the distance alone, ENHSP
  cannot take a belief-dependent metric, so the compiler leaves this cost to this planner);
* horizon: ``timing="steps"`` (default, the compiled model): an edge of n belief steps takes
  n * Delta, at most floor(T / Delta) steps in all; ``timing="continuous"``: an edge takes
  ``length / dFactor`` and the plan at most ``T`` (a relaxation of ``steps``);
* battery: charge(t) = c0 - (c0 - charge0) e^{k t} (``Battery.charge_after``, exact, so composing
  edges is exact too); ``battery_down`` once charge < threshold, and the goal needs
  ``not battery_down``.  The charge only falls, so checking it at the end of every edge is exact;
* eta: tr(Sigma_goal) < eta when the scenario sets one.

Edges are :class:`EdgeTransition` objects: one linear-fractional covariance map per edge,
``Sigma' = (A Sigma + B)(C Sigma + D)^-1``, the exact composition of the edge's EKF predict and
update steps (the Riccati recursion in Hamiltonian form; see ``tmpgen.belief.belief``).  Applying an edge
is one 3x3 solve.

Soundness of the pruning (why the result is optimal):

* the per-step Riccati maps are monotone in the PSD (Loewner) order:
  ``F S F^T + R`` is, and the update ``(S^-1 + H^T Q^-1 H)^-1`` is; so every edge map and every
  composition of them is monotone, and ``trace`` is monotone too;
* hence a label ``L2`` at a waypoint is *dominated* by ``L1`` at the same waypoint when
  ``dist1 <= dist2``, ``time1 <= time2``, ``charge1 >= charge2`` and ``Sigma2 - Sigma1 >= 0``:
  every continuation of ``L2`` is feasible for ``L1`` at no higher cost.  Dominated labels are
  pruned (the PSD test -- all principal minors of the difference >= 0, vectorised over a
  waypoint's labels -- runs only on the labels whose scalars and diagonal already dominate);
* the A* estimate is admissible: remaining distance (Dijkstra on edge lengths to the goal) plus
  ``trace_weight`` times a lower bound of the goal trace: by monotonicity ``map_W(Sigma) >=
  map_W(0)`` for any walk W, so a finish of >= 2 edges ends above ``min over 2-edge walks into g of
  tr(map(map(0)))`` and a 1-edge finish from Sigma ends at ``tr(map_e(Sigma))`` exactly (see
  ``_Search._trace_bounds``), lowered by a relative 1e-9 margin;
* an incumbent (the shortest plan by distance, or by time, when feasible) caps the search: labels
  with ``f >= its cost`` are never generated, and it is returned when nothing beats it;
* labels that cannot reach the goal inside the horizon or the battery (remaining *time* by
  Dijkstra on durations) are never generated.

With ``epsilon > 0`` (:func:`search`; the engine's default schedule once the exact search has
spent ``EXACT_LABELS``) a new label is also refused by a kept one within a factor ``1 + epsilon``
of its covariance: the plan is then within ``ExactResult.gap_bound`` of the optimum of every plan
that meets eta and the chance rows with that margin (the guarantee and its proof in
:func:`search`), and a search that finds nothing is repeated exactly, so "unsolvable" stays a proof.

Cycles are allowed (revisiting a landmark can lower the trace); the horizon bounds them, as every
edge has a positive duration.  A goal label is a candidate plan when it satisfies eta; it is pushed
as a *terminal* entry with its final cost, and the first terminal entry popped is optimal.  When the
queue empties the problem is proven unsolvable, with the reason.

The unified-planning engine around this search is :mod:`tmpgen.planners.exact.engine`; this
module imports nothing from unified-planning.
"""

from __future__ import annotations

import heapq
import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from ...attachments.edges import sym_vec
from ...compiler.encoding import FINISH
from ...errors import PlannerError
from ...graph import arc_distances
from ...plan import Plan, PlanStep
from ..status import Status
from .bounds import FORWARD_ROUNDS, FinishBounds, apply_maps, linear_trace, rows_fail, stack_rows
from .dominance import _Bucket, _Label
from .safe import BlindSafe
from .problem import ACTION, EdgeTransition, ExactProblem, ExactResult, SearchLimit

#: Relative margin taken off the trace lower bound (round-off of the edge maps).
_LB_MARGIN = 1e-9
#: Relative tolerance of the horizon test (sums of n * Delta in floating point; far below one step).
_HORIZON_TOL = 1e-9


def _dijkstra_to(goal: int, n: int, transitions: Sequence[EdgeTransition],
                 weight: Callable[[EdgeTransition], float]) -> list[float]:
    """Shortest ``weight`` from every node to ``goal`` (:func:`tmpgen.graph.arc_distances` to it;
    ``inf`` where the goal cannot be reached)."""
    dist = arc_distances(((t.source, t.target, weight(t)) for t in transitions), [(goal, 0.0)], to_seeds=True)
    return [dist.get(v, math.inf) for v in range(n)]



def _has_chance(p: ExactProblem) -> bool:
    """Does any edge carry a chance row (an empty row set, as for an edge no wall constrains, is none)?"""
    return any(t.chance is not None and len(t.chance) for t in p.transitions)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


class _Search:
    """One A* run over labels (state kept here, not in module globals)."""

    #: What a run precomputes from the problem alone (read-only during the search): another run
    #: on the same problem with the same ``guide`` shares it (``prep``).
    _SHARED = ("out", "h_dist", "h_time", "lb2", "direct", "node_lb", "node_lb_arr", "P", "arrays", "maps",
               "goal_maps", "direct_maps", "chance", "bounds", "safe", "out_tele")
    guide: bool
    use_safe: bool

    def __init__(self, p: ExactProblem, max_labels: int | None, deadline: float | None, eps: float = 0.0,
                 guide: bool = True, prep: "_Search | None" = None, safe: bool = True):
        self.p = p
        self.max_labels = max_labels
        self.deadline = deadline
        self.eps = eps
        n = len(p.node_names)
        # the covariance matters when the cost, eta or a chance row reads it
        use_cov = p.trace_weight > 0 or p.eta is not None or _has_chance(p)
        if prep is not None and prep.p is p and prep.guide == guide and prep.use_safe == safe:
            for name in self._SHARED:
                setattr(self, name, getattr(prep, name))
        else:
            self.out: list[list[EdgeTransition]] = [[] for _ in range(n)]
            for t in sorted(p.transitions, key=lambda t: (t.source, t.target)):
                self.out[t.source].append(t)
            self.h_dist = _dijkstra_to(p.goal, n, p.transitions, lambda t: t.length)
            self.h_time = _dijkstra_to(p.goal, n, p.transitions, lambda t: t.duration)
            self._trace_bounds(n)
            self._out_arrays(n)
            # the finish bounds (tmpgen.planners.exact_bounds): eta-aware remaining distance and time,
            # and a covariance-dependent goal-trace bound; None when the covariance plays no part
            # without eta the forward lower bounds only sharpen lb_trace a little: not worth their rounds
            self.bounds = (FinishBounds(n, p.start, p.goal, p.sigma0, p.transitions, p.trace, p.eta,
                                        rounds=FORWARD_ROUNDS if p.eta is not None else 0)
                           if use_cov and guide else None)
            # the blind-prefix bound (tmpgen.planners.exact.safe): the chance rows along the
            # observation-free part, only where rows exist
            self.safe = BlindSafe(n, p.start, p.goal, p.sigma0, p.transitions) if guide and safe and _has_chance(p) else None
            if self.safe is not None and not self.safe.enabled:
                self.safe = None
            index = {id(t): i for i, t in enumerate(p.transitions)}
            self.out_tele = ([self.safe.tele[[index[id(t)] for t in self.out[v]]] if self.out[v] else np.zeros(0, bool)
                              for v in range(n)] if self.safe is not None else [])
        self.guide = guide
        self.use_safe = safe
        self.buckets = [_Bucket(use_cov, eps) for _ in range(n)]
        self.horizon = p.horizon * (1.0 + _HORIZON_TOL)
        self.charge0 = p.battery.charge if p.battery is not None else math.inf
        self.expanded = 0
        self.generated = 0
        self.best_goal_trace = math.inf  # smallest trace of a goal label within horizon and battery

    # .................................................................. trace lower bounds

    def _trace_bounds(self, n: int) -> None:
        """Admissible lower bounds of the goal trace (monotonicity of the edge maps).

        For a walk W into the goal, ``map_W(Sigma) >= map_W(0)``, and a longer walk's image of 0
        dominates the image of 0 of its last two edges, so every walk of >= 2 edges ends with a
        trace >= ``lb2 = min over 2-edge walks into g of tr(map_e2(map_e1(0)))``; a 1-edge finish
        e: v -> g from covariance Sigma ends exactly at ``tr(map_e(Sigma))``.  Per node (without a
        covariance): ``node_lb[v] = min(lb2, min_e tr(map_e(0)))`` over v's edges into g, ``lb2``
        for the others (g itself included: leaving and coming back takes >= 2 edges).
        """
        p = self.p
        into: list[list[EdgeTransition]] = [[] for _ in range(n)]
        for t in sorted(p.transitions, key=lambda t: (t.source, t.target)):
            into[t.target].append(t)
        into_goal = into[p.goal]
        floors = {id(t): t.floor() for t in into_goal}
        lb2 = math.inf
        for e2 in into_goal:
            if not into[e2.source]:
                continue
            S = np.stack([e1.floor() for e1 in into[e2.source]])  # (k, 3, 3) images of 0
            N = e2.A @ S + e2.B
            M = e2.C @ S + e2.D
            X = np.linalg.solve(M.transpose(0, 2, 1), N.transpose(0, 2, 1)).transpose(0, 2, 1)
            lb2 = min(lb2, min(p.trace(0.5 * (x + x.T)) for x in X))
        self.lb2 = self._margin(lb2)
        self.direct: list[list[EdgeTransition]] = [[] for _ in range(n)]
        self.node_lb = [self.lb2] * n
        for t in into_goal:
            self.direct[t.source].append(t)
            self.node_lb[t.source] = min(self.node_lb[t.source], self._margin(p.trace(floors[id(t)])))
        self.node_lb = [0.0 if not math.isfinite(v) else v for v in self.node_lb]
        self.node_lb_arr = np.array(self.node_lb, dtype=float)
        self.P = linear_trace(p.trace)  # trace(S) = <P, S>, or None (then the scalar path)

    @staticmethod
    def _margin(lb: float) -> float:
        return lb if not math.isfinite(lb) else max(0.0, lb * (1.0 - _LB_MARGIN) - 1e-15)

    def _label_lb(self, node: int, sigma: np.ndarray) -> float:
        """The goal-trace lower bound of a label (``node_lb`` refined by its direct finishes)."""
        if not self.direct[node]:
            return self.node_lb[node]
        lb = min(self.p.trace(t.apply(sigma)) for t in self.direct[node])
        return min(self.lb2, self._margin(lb)) if math.isfinite(self.lb2) else self._margin(lb)

    # .................................................................. feasibility

    def _charge_after(self, charge: float, dt: float) -> float:
        b = self.p.battery
        return math.inf if b is None else b.charge_after(charge, dt)

    def _can_finish(self, node: int, t: float, charge: float) -> bool:
        """Can a label at ``node`` still reach the goal within the horizon and the battery?"""
        rest = self.h_time[node]
        if not math.isfinite(rest) or t + rest > self.horizon:
            return False
        b = self.p.battery
        return b is None or self._charge_after(charge, rest) >= b.threshold

    def _insert_many(self, labs: Sequence[_Label], S6: np.ndarray) -> list[bool]:
        """Add each of ``labs`` (``S6``: their covariances' entries) to its node's Pareto set unless
        dominated, killing the labels it dominates; which were added.  Labels bound for distinct
        nodes are tested in one batch (:meth:`_Bucket.dominated_many`), as the children of one
        expansion are; otherwise one at a time, so that each sees the ones before it."""
        nodes = [lab.node for lab in labs]
        batches = [range(len(labs))] if len(set(nodes)) == len(nodes) else [[j] for j in range(len(labs))]
        added = []
        for batch in batches:
            group = [labs[j] for j in batch]
            dom = _Bucket.dominated_many([self.buckets[lab.node] for lab in group], group, S6[list(batch)])
            for j, lab, d in zip(batch, group, dom.tolist()):
                if not d:
                    self.buckets[lab.node].add(lab, S6[j])
                added.append(not d)
        return added

    # .................................................................. main loop

    def _out_arrays(self, n: int) -> None:
        """Per node, arrays over its out-edges for the vectorised child filter (:meth:`_children`):
        durations, lengths, remaining time at the target, ``h_dist + w * node_lb`` at the target
        and, with a battery, ``e^{k duration}`` and ``e^{k rest}``; the out-edges' maps and targets
        (all children of a label in one solve).  Each is a slice of one array over all out-edges
        in node order, stacked once."""
        p = self.p
        k = p.battery.k if p.battery is not None else 0.0
        flat = [t for v in range(n) for t in self.out[v]]
        offs = np.cumsum([0] + [len(self.out[v]) for v in range(n)]).tolist()
        tg = np.array([t.target for t in flat], dtype=np.intp)
        dur = np.array([t.duration for t in flat], dtype=float)
        length = np.array([t.length for t in flat], dtype=float)
        rest = np.asarray(self.h_time, dtype=float)[tg] if flat else np.zeros(0)
        hl = (np.asarray(self.h_dist, dtype=float)[tg] + p.trace_weight * self.node_lb_arr[tg]) if flat else np.zeros(0)
        finite = np.where(np.isfinite(rest), rest, 0.0)  # unreachable targets fail the horizon test anyway
        edur, erest = np.exp(k * dur), np.exp(k * finite)
        if flat:
            A, B, C, D = (np.stack([getattr(t, x) for t in flat]) for x in "ABCD")
        self.arrays = []
        self.maps: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None] = []
        for v in range(n):
            a, b = offs[v], offs[v + 1]
            sl = slice(a, b)
            self.arrays.append((dur[sl], length[sl], rest[sl], hl[sl], edur[sl], erest[sl]))
            self.maps.append(None if a == b else (A[sl], B[sl], C[sl], D[sl], tg[sl]))
        # the one-edge finishes of every out-edge's target, per node: indices into one stack of the
        # edges into the goal, with the out-edge index of each row (the children's exact 1-edge
        # goal-trace bound in one batched solve)
        into_goal = [t for t in flat if t.target == p.goal]
        gidx = {id(t): i for i, t in enumerate(into_goal)}
        self.goal_maps = (tuple(np.stack([getattr(t, x) for t in into_goal]) for x in "ABCD")
                          if into_goal else None)
        self.direct_maps: list[tuple[np.ndarray, np.ndarray] | None] = []
        for v in range(n):
            rows2 = [(i, gidx[id(d)]) for i, t in enumerate(self.out[v]) for d in self.direct[t.target]]
            self.direct_maps.append(None if not rows2 else (np.array([i for i, _ in rows2], dtype=np.intp),
                                                            np.array([j for _, j in rows2], dtype=np.intp)))
        # chance rows of every out-edge of a node, stacked, with the out-edge index of each row
        self.chance = [stack_rows([t.chance for t in self.out[v]]) for v in range(n)]

    def _children(self, lab: _Label, bound: float) -> list[int]:
        """Indices of ``lab``'s out-edges whose child can still finish within the horizon and the
        battery and whose ``f`` (with the node bound) is below ``bound`` -- the scalar tests of
        :meth:`_can_finish` on all out-edges at once."""
        dur, length, rest, hl, edur, erest = self.arrays[lab.node]
        if not len(dur):
            return []
        nt = lab.time + dur
        ok = (nt + rest <= self.horizon) & (lab.dist + length + hl < bound)
        b = self.p.battery
        if b is not None:
            nc = b.c0 - (b.c0 - lab.charge) * edur
            ok &= b.c0 - (b.c0 - nc) * erest >= b.threshold
        ch = self.chance[lab.node]
        if ch is not None:  # the collision chance constraint on the entry covariance
            ok[rows_fail(ch, sym_vec(lab.sigma))] = False
        return np.flatnonzero(ok).tolist()

    def _child_fs(self, lab: _Label, idx: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Covariances (k, 3, 3) and ``f`` (k,) of ``lab``'s children along out-edges ``idx`` (all
        in one batched solve); ``f = inf`` when a child cannot finish within the horizon and the
        battery with a goal trace below eta.

        ``f = dist + max(h_dist, need_length) + w * max(lb_old, lb_trace)``: ``need_length`` (the
        least distance of a finish that can still meet eta) and ``lb_trace`` (the least goal trace
        of any finish) are the covariance-dependent bounds of :class:`FinishBounds`; ``lb_old`` the
        1- and 2-edge bounds of :meth:`_trace_bounds`.  Each term bounds its own part of the cost
        of every feasible finish from below, so the sum is admissible."""
        p, w = self.p, self.p.trace_weight
        maps = self.maps[lab.node]
        assert maps is not None  # idx is not empty: the node has out-edges
        A, B, C, D, tg = maps
        ii = np.asarray(idx, dtype=np.intp)
        N = A[ii] @ lab.sigma + B[ii]
        M = C[ii] @ lab.sigma + D[ii]
        X = np.swapaxes(np.linalg.solve(np.swapaxes(M, 1, 2), np.swapaxes(N, 1, 2)), 1, 2)
        S = 0.5 * (X + np.swapaxes(X, 1, 2))
        vs = tg[ii]
        dur, length = self.arrays[lab.node][0][ii], self.arrays[lab.node][1][ii]
        old = self._children_lb(lab.node, ii, vs, S)
        hd = np.asarray(self.h_dist)[vs]
        fb = self.bounds
        if fb is None:
            return S, lab.dist + length + hd + w * old
        need_l, need_t, lbt = fb.many(vs, S)
        if self.safe is not None:  # every safe finish's blind prefix (BlindSafe): along telescoping edges
            need_l = np.maximum(need_l, self.safe.H[vs])  # whatever the belief
            ds = self.safe.distances(lab.node, lab.sigma) if self.safe.per_label else None
            if ds is not None:
                need_l = np.where(self.out_tele[lab.node][ii], np.maximum(need_l, ds[vs]), need_l)
        f = lab.dist + length + np.maximum(hd, need_l) + w * np.maximum(old, lbt)
        dead = lab.time + dur + need_t > self.horizon
        b = p.battery
        if b is not None:
            nc = b.c0 - (b.c0 - lab.charge) * np.exp(b.k * dur)
            with np.errstate(over="ignore", invalid="ignore"):
                dead |= ~(b.c0 - (b.c0 - nc) * np.exp(b.k * np.where(np.isfinite(need_t), need_t, 0.0)) >= b.threshold)
            dead |= ~np.isfinite(need_t)
        return S, np.where(dead, math.inf, f)

    def _children_lb(self, node: int, ii: np.ndarray, vs: np.ndarray, S: np.ndarray) -> np.ndarray:
        """:meth:`_label_lb` of the children along out-edges ``ii`` of ``node`` (targets ``vs``,
        covariances ``S``): every one-edge finish of every child in one batched solve."""
        base = self.node_lb_arr[vs]
        dm = self.direct_maps[node]
        if self.p.trace_weight <= 0 or dm is None:
            return base
        if self.P is None:  # a trace that is not linear: one child at a time
            return np.array([self._label_lb(int(v), S[k]) if self.direct[v] else self.node_lb[v]
                             for k, v in enumerate(vs.tolist())])
        owner, which = dm
        assert self.goal_maps is not None  # a direct finish is an edge into the goal
        pos = np.full(len(self.out[node]), -1, dtype=np.intp)
        pos[ii] = np.arange(len(ii))
        sel = np.flatnonzero(pos[owner] >= 0)
        if not len(sel):
            return base
        rows = pos[owner[sel]]
        A, B, C, D = (x[which[sel]] for x in self.goal_maps)
        X = apply_maps(A, B, C, D, S[rows])
        tr = np.einsum("ij,kij->k", self.P, X)
        mins = np.full(len(ii), math.inf)
        np.minimum.at(mins, rows, tr)
        lbd = np.maximum(0.0, mins * (1.0 - _LB_MARGIN) - 1e-15)
        return np.where(np.isfinite(mins), np.minimum(self.lb2, lbd), base)

    def _follow(self, h: list[float], weight: Callable[[EdgeTransition], float]) -> _Label | None:
        """The label at the goal of a shortest path (by ``weight``, ``h`` its Dijkstra table)."""
        p = self.p
        lab = _Label(p.start, 0.0, 0.0, self.charge0, p.sigma0, None, None)
        if not math.isfinite(h[p.start]):
            return None
        while lab.node != p.goal:
            t = min(self.out[lab.node], key=lambda t: (weight(t) + h[t.target], t.target))
            if not t.allows(lab.sigma):
                return None  # the shortest path breaks the chance constraint: no incumbent from it
            lab = _Label(t.target, lab.dist + t.length, lab.time + t.duration,
                         self._charge_after(lab.charge, t.duration), t.apply(lab.sigma), lab, t)
        return lab

    def incumbent(self) -> tuple[_Label | None, float]:
        """A first plan (shortest by distance or by time, if feasible) and its cost: an upper bound
        that keeps labels with ``f >= cost`` from ever being generated."""
        p = self.p
        best: tuple[_Label | None, float] = (None, math.inf)
        for lab in (self._follow(self.h_dist, lambda t: t.length), self._follow(self.h_time, lambda t: t.duration)):
            if lab is None or lab.time > self.horizon:
                continue
            if p.battery is not None and lab.charge < p.battery.threshold:
                continue
            tr = p.trace(lab.sigma)
            self.best_goal_trace = min(self.best_goal_trace, tr)
            if p.eta is not None and not tr < p.eta:
                continue
            cost = lab.dist + p.trace_weight * tr
            if cost < best[1]:
                best = (lab, cost)
        return best

    def run(self) -> tuple[_Label | None, float | None]:
        """A* over labels; returns the optimal goal label and its cost, or (None, None)."""
        p = self.p
        w = p.trace_weight
        root = _Label(p.start, 0.0, 0.0, self.charge0, p.sigma0, None, None)
        heap: list[tuple[float, int, int, _Label]] = []
        seq = 0
        inc, bound = self.incumbent()  # prune f >= bound; the incumbent is optimal if nothing beats it
        if self._can_finish(p.start, 0.0, self.charge0):
            self._insert_many([root], sym_vec(p.sigma0[None]))
            heapq.heappush(heap, (self.h_dist[p.start] + w * self._label_lb(p.start, p.sigma0), 1, seq, root))
        while heap:
            f, kind, _, lab = heapq.heappop(heap)
            if kind == 0:  # terminal entry: the cheapest complete plan, all open f are >= its cost
                return lab, f
            if not lab.alive:
                continue
            if f >= bound:  # every open label is at least as expensive as the incumbent
                break
            if self.deadline is not None and self.expanded % 256 == 0 and _time.perf_counter() > self.deadline:
                raise SearchLimit(f"tmpgen-exact: timeout after {self.expanded} labels expanded", "time")
            self.expanded += 1
            if lab.node == p.goal:
                tr = p.trace(lab.sigma)
                self.best_goal_trace = min(self.best_goal_trace, tr)
                if p.eta is None or tr < p.eta:
                    final = lab.dist + w * tr
                    if final < bound:
                        bound, inc = final, None
                        seq += 1
                        heapq.heappush(heap, (final, 0, seq, lab))
            idx = self._children(lab, bound)
            if not idx:
                continue
            covs, fs = self._child_fs(lab, idx)
            keep = np.flatnonzero(fs < bound).tolist()
            if not keep:
                continue
            if self.max_labels is not None and self.generated + len(keep) > self.max_labels:
                self.generated = self.max_labels + 1
                raise SearchLimit(f"tmpgen-exact: more than {self.max_labels} labels generated", "labels")
            self.generated += len(keep)
            out = self.out[lab.node]
            kids = [_Label(out[idx[k]].target, lab.dist + out[idx[k]].length, lab.time + out[idx[k]].duration,
                           self._charge_after(lab.charge, out[idx[k]].duration), covs[k], lab, out[idx[k]])
                    for k in keep]
            for k, child, added in zip(keep, kids, self._insert_many(kids, sym_vec(covs[keep]))):
                if added:
                    seq += 1
                    heapq.heappush(heap, (float(fs[k]), 1, seq, child))
        if inc is not None:
            return inc, bound
        return None, None

    # .................................................................. the epsilon guarantee

    def max_edges(self, cost: float) -> int:
        """The most edges of any walk ``s -> g`` of length ``<= cost`` and duration within the
        horizon: ``k`` such that the shortest walk of exactly ``k`` edges meets both (a walk of
        ``k`` edges is at least as long, and lasts at least as long, as the shortest of that many
        edges; by length and by duration separately, each a necessary condition).  ``k`` runs up to
        ``horizon / min duration``, the most edges any plan can have."""
        p = self.p
        if not p.transitions:
            return 0
        src = np.array([t.source for t in p.transitions], dtype=np.intp)
        dst = np.array([t.target for t in p.transitions], dtype=np.intp)
        ln = np.array([t.length for t in p.transitions])
        du = np.array([t.duration for t in p.transitions])
        n = len(p.node_names)
        dl = np.full(n, math.inf)
        dt = np.full(n, math.inf)
        dl[p.start] = dt[p.start] = 0.0
        limit = cost * (1.0 + 1e-12) + 1e-12
        best = 0
        for k in range(1, int(self.horizon / du.min()) + 1):
            nl = np.full(n, math.inf)
            nt = np.full(n, math.inf)
            np.minimum.at(nl, dst, dl[src] + ln)
            np.minimum.at(nt, dst, dt[src] + du)
            dl, dt = nl, nt
            if dl[p.goal] <= limit and dt[p.goal] <= self.horizon:
                best = k
            if not (np.isfinite(dt) & (dt <= self.horizon)).any():
                break
        return best

    def gap_bound(self, cost: float) -> float:
        """The a-posteriori bound of :func:`search`: ``cost - J(W) <= ((1 + eps)^K - 1) * min(cost -
        d_min, w eta)`` for every plan ``W`` with the margin and ``J(W) <= cost`` (0 when ``eps`` is 0
        or the cost ignores the trace).  ``d_min``: a lower bound of ``dist(W)``, the shortest
        roadmap distance or, with eta, the least length of a finish from the start that can end
        below eta (:meth:`FinishBounds.need`), whichever is larger; ``K = max_edges(cost - w lb)``
        with ``lb`` the least goal trace of any walk (``dist(W) <= J(W) - w tr(W)``)."""
        p = self.p
        if self.eps == 0.0 or p.trace_weight == 0.0:
            return 0.0
        d_min = self.h_dist[p.start]
        lb = 0.0
        if self.bounds is not None:
            lb = self.bounds.lb_trace(p.start, p.sigma0)
            if p.eta is not None:
                d_min = max(d_min, self.bounds.need(p.start, p.sigma0, "length"))
        trace_part = max(0.0, cost - d_min)
        if p.eta is not None:
            trace_part = min(trace_part, p.trace_weight * p.eta)
        k = self.max_edges(cost - p.trace_weight * lb)
        return math.expm1(k * math.log1p(self.eps)) * trace_part

    # .................................................................. explanations

    def reason(self) -> str:
        p = self.p
        names = p.node_names
        s, g = names[p.start], names[p.goal]
        shortest = self.h_time[p.start]
        if not math.isfinite(shortest):
            why = (f" (the collision chance constraint left out {p.dropped_edges} edges)" if p.dropped_edges else "")
            return f"goal {g} is not reachable from {s} on the roadmap{why}"
        if shortest > p.horizon:
            return (f"no roadmap path within the horizon {p.horizon_text or 'T = ' + _fmt(p.horizon)}: the shortest path "
                    f"{s} -> {g} takes {_fmt(shortest)} time units")
        b = p.battery
        if b is not None and b.charge_after(b.charge, shortest) < b.threshold:
            return (f"no roadmap path within the battery's {_fmt(b.time_to_threshold())} time units "
                    f"(charge {_fmt(b.charge)} -> threshold {_fmt(b.threshold)}); the shortest path "
                    f"{s} -> {g} takes {_fmt(shortest)}")
        if p.eta is not None:
            lb = self.bounds.lb_trace(p.start, p.sigma0) if self.bounds is not None else 0.0
            chance = " and the collision chance constraint" if _has_chance(p) else ""
            return (f"no route reaches trace < eta {_fmt(p.eta)} within the horizon{chance} and the battery"
                    + (f" (the smallest goal trace any route reaches is at least {_fmt(lb)})" if lb > 0 else ""))
        if _has_chance(p):
            return f"no plan from {s} to {g} within the horizon and the battery meets the collision chance constraint"
        return f"no plan from {s} to {g} within the horizon and the battery"  # pragma: no cover


def plan_of_path(edges: Sequence[EdgeTransition], node_names: Sequence[str], *, timed: bool = True) -> Plan:
    """The plan of an edge sequence: one ``goto_waypoint from to`` per edge.

    Timed plans start each action when the previous edge ends (cumulative durations, summed in
    order, the same float arithmetic the search used) and end with the PDDL+ flavour's final
    action ``finish`` at the arrival (VAL checks the goal at the last happening); sequential plans
    use the step index.
    """
    steps = []
    t = 0.0
    for i, e in enumerate(edges):
        steps.append(PlanStep(t if timed else float(i), ACTION, (node_names[e.source], node_names[e.target])))
        t += e.duration
    if timed and edges:
        steps.append(PlanStep(t, FINISH, (node_names[edges[-1].target],)))
    return Plan(tuple(steps), timed=timed)


def search(problem: ExactProblem, *, timed: bool = True, max_labels: int | None = None,
           timeout: float | None = None, epsilon: float = 0.0, guide: bool = True,
           exact_labels: int | None = None, safe: bool = True) -> ExactResult:
    """Run the exact search on an :class:`ExactProblem`.

    ``max_labels``/``timeout`` [s] only guard against runaway searches: exceeding them raises
    :class:`~tmpgen.errors.PlannerError` (never a wrong 'unsolvable').

    ``epsilon`` (default 0: optimal) turns on epsilon-dominance (:class:`_Bucket`).  Guarantee:
    the plan returned is truly feasible (its own covariances meet eta and the chance rows), and
    its cost ``J`` is at most ``dist(W) + w (1 + epsilon)^k tr_k(W)`` for every plan ``W`` of ``k``
    edges whose covariances, inflated by ``(1 + epsilon)^i`` after ``i`` edges, still meet every
    chance row and eta.  Why: the edge maps are monotone and sub-homogeneous (``map(c S) <= c map(S)``
    for ``c >= 1``: the predict adds ``R <= c R``, the update is ``((cS)^-1 + W)^-1 <=
    c (S^-1 + W)^-1``), so a witness that is within ``(1 + epsilon)^i`` of ``W``'s label after ``i``
    edges has a child within ``(1 + epsilon)^i`` after edge ``i + 1``, and a refusal there adds one
    factor.  In particular, if the optimum ``W*`` meets its constraints with that margin,
    ``J <= J* + w ((1 + epsilon)^k - 1) tr(W*)``.  A search with ``epsilon > 0`` that finds no plan
    proves nothing, so it is repeated with ``epsilon = 0``: "unsolvable" is always a proof.
    The returned ``gap_bound`` turns this into a number (:meth:`_Search.gap_bound`): for every
    plan ``W`` with that margin and ``J(W) <= J``, ``J - J(W) <= ((1 + epsilon)^K - 1) * min(J -
    d_min, w eta)``: ``W`` has at most ``K`` edges (the most edges of any walk no longer than
    ``J - w lb`` within the horizon, :meth:`_Search.max_edges`; ``lb`` the least goal trace of any
    walk), and ``w tr(W) = J(W) - dist(W)`` is at most ``J - d_min`` (``d_min``: the shortest
    roadmap distance, or with eta the least length of a route that can end below it) and below
    ``w eta``.

    ``exact_labels`` (with ``epsilon > 0``): first the exact search (``epsilon = 0``) within that
    many generated labels; only when it runs out, the epsilon search (so small tasks still get
    the optimum, ``optimal`` says which).  The engine's default is this schedule with
    :data:`EXACT_LABELS` and :data:`EPSILON`.

    ``guide=False`` switches the finish bounds (:mod:`~tmpgen.planners.exact_bounds`) off (for
    tests and benchmarks; the result is the same, the search slower); ``safe=False`` only the
    safe-finish bounds of :mod:`~tmpgen.planners.exact.safe` (the chance rows seen through the
    blind part of the roadmap: the oracle tests compare both).
    """
    if not (math.isfinite(epsilon) and epsilon >= 0):
        raise PlannerError(f"epsilon must be >= 0, got {epsilon}")
    if exact_labels is not None and exact_labels < 1:
        raise PlannerError(f"exact_labels must be >= 1, got {exact_labels}")
    t0 = _time.perf_counter()
    deadline = None if timeout is None else t0 + timeout
    spent = (0, 0)  # labels of a first exact stage that ran out (counted in the result)
    prep: _Search | None = None  # a run whose precomputed tables the next one shares
    if epsilon > 0 and exact_labels is not None:
        budget = exact_labels if max_labels is None else min(exact_labels, max_labels)
        first = prep = _Search(problem, budget, deadline, 0.0, guide, safe=safe)
        try:
            lab, cost = first.run()
            return _result(problem, first, lab, cost, timed, _time.perf_counter() - t0)
        except SearchLimit as exc:
            if exc.kind != "labels" or budget == max_labels:
                raise
            spent = (first.expanded, first.generated)
    run = _Search(problem, max_labels, deadline, epsilon, guide, prep, safe=safe)
    lab, cost = run.run()
    if lab is None and epsilon > 0:
        run = _Search(problem, max_labels, deadline, 0.0, guide, run, safe=safe)
        lab, cost = run.run()
    r = _result(problem, run, lab, cost, timed, _time.perf_counter() - t0)
    return replace(r, expanded=r.expanded + spent[0], generated=r.generated + spent[1])


def _result(problem: ExactProblem, run: _Search, lab: _Label | None, cost: float | None, timed: bool,
            seconds: float) -> ExactResult:
    """The :class:`ExactResult` of a finished run (its goal label, or the proof)."""
    if lab is None:
        return ExactResult(Status.UNSOLVABLE, None, None, None, None, None, None, (), None,
                           run.expanded, run.generated, seconds, run.reason())
    edges: list[EdgeTransition] = []
    node = lab
    while node.edge is not None:
        edges.append(node.edge)
        node = node.parent  # type: ignore[assignment]
    edges.reverse()
    names = problem.node_names
    path = tuple([names[problem.start], *(names[e.target] for e in edges)])
    assert cost is not None
    return ExactResult(
        Status.SOLVED, plan_of_path(edges, names, timed=timed), cost, problem.trace(lab.sigma),
        lab.dist, lab.time, None if problem.battery is None else lab.charge, path, lab.sigma.copy(),
        run.expanded, run.generated, seconds, None, run.eps, run.gap_bound(cost))
