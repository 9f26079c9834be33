"""The collision chance constraint: linear conditions on an edge's entry covariance (numpy only).

The check it must imply (``tmpgen.check.validate``): at every checkpoint ``p_j`` of an edge
(:meth:`~tmpgen.attachments.edges.EdgeBelief.checkpoints`: every ``spacing`` metres, the belief
between the planning steps' measurements is the prediction from the step's entry covariance,
``C(s) = F(s) S_{k-1} F(s)' + R(s)``, the last one of a step its covariance before the update), the
``k``-sigma ellipse of the position block ``P_j`` (``{x : (x - p_j)' P_j^-1 (x - p_j) <= k^2}``)
lies in the safe space (free space eroded by the robot radius ``r``).

1. **Walls as half-planes.**  The free space's boundary is a set of segments.  For a segment ``s``
   let ``q`` be its point nearest to ``p``, ``d_s = |q - p| - r`` and ``n = (q - p) / |q - p|``.
   The capsule ``C_s = s (+) disc(r)`` (the centre positions that hit ``s``) is convex and its
   point nearest to ``p`` is ``p + d_s n``, so ``C_s`` lies in the half-plane
   ``{x : n.(x - p) >= d_s}``.  The ellipse reaches ``max n.(x - p) = k sqrt(n' P n)`` in direction
   ``n``, hence ``k^2 n' P n < d_s^2`` keeps it off ``C_s``.  If that holds for every segment, the
   (connected) ellipse, which contains ``p`` in the safe space, meets no capsule: it lies in the
   safe space.  shapely's eroded polygon (``WorldMap.safe``) replaces the arcs around convex wall
   corners by inscribed chords, so it contains the true safe space, and the validator's 32-gon is
   inscribed in the ellipse: the validator's check follows.
2. **Far walls at once.**  Only segments within ``near`` metres *beyond the nearest one* get their
   own direction: with ``b_s`` the distance from ``p`` to segment ``s``'s bounding box (a lower
   bound of the distance to ``s``), the segments with ``d_s < min_s b_s + near``.  Every other
   segment is at least ``D = min(b_s, d_s of the dropped ones) >= near`` away, so
   ``k^2 tr(P_j) <= (D - r)^2`` (which implies ``k^2 lambda_max(P_j) <= (D - r)^2``) keeps the
   ellipse off all of them.  The threshold is relative because a fixed one made the trace bound
   bind in open space: in a 4.5 m lane both side walls are 2.25 m away, beyond a fixed 2 m, and
   ``tr <= (1.8 / 3)^2`` refused routes whose lateral ellipses fit with room to spare
   (``scenarios/detour_lanes.yaml``: no safe route at a fixed 2 m, the validator accepts the
   short lane).
3. **A sound linear bound on the entry covariance.**  Along a fixed nominal path each step is
   ``Sigma -> U(F Sigma F' + R)`` with the information-form update ``U(X) = (X^-1 + W)^-1``.  The
   predict is affine and monotone; ``U`` is monotone and matrix-concave (the Riccati map; Sinopoli
   et al., "Kalman filtering with intermittent observations", IEEE TAC 2004, Lemma 1), and the
   composition of concave monotone maps with affine monotone maps is concave and monotone.  So
   for every vector ``v`` the scalar ``phi(Sigma) = v' S_j(Sigma) v`` is concave on the PSD cone,
   and its tangent at any reference ``Sigma_ref`` is an upper bound:

       v' S_j(Sigma) v <= v' S_j(Sigma_ref) v + v' DS_j[Sigma - Sigma_ref] v     for all Sigma >= 0.

   The derivative is a congruence: ``dU = M dX M'`` with ``M = (I + X W)^-1`` (from
   ``d(A^-1) = -A^-1 dA A^-1`` with ``A = X^-1 + W``: ``dU = U X^-1 dX X^-1 U`` and
   ``U X^-1 = (I + X W)^-1``), so ``DS_j[D] = Phi_j D Phi_j'`` with
   ``Phi_j = M_j F_j ... M_1 F_1`` along the reference trajectory.  With ``g = Phi_j' v``:

       v' S_j(Sigma) v <= c + g' Sigma g,      c = v' S_j(Sigma_ref) v - g' Sigma_ref g.

   A checkpoint inside step ``k`` is the affine, increasing ``C(s) = F(s) S_{k-1} F(s)' + R(s)`` of
   the step's entry covariance, so the same holds with ``Phi = F(s) Phi_{k-1}`` and the reference
   ``C_ref(s) = F(s) S_{k-1}(ref) F(s)' + R(s)``.

   For a wall (``v = (n, 0)``) the condition ``k^2 n' P_j n <= d^2`` is therefore implied by
   ``g' Sigma g <= h`` with ``h = (d / k)^2 - c``; for the far walls (``E = diag(1, 1, 0)``)
   ``tr(E S_j) <= tr(E S_j(ref)) + <Phi_j' E Phi_j, Sigma - ref>`` gives the same form with a
   rank-2 matrix.  Each condition is ``<G, Sigma> <= 1`` with ``G = g g' / h`` (PSD); ``h <= 0``
   means no covariance satisfies it (the step pose is too close to a wall even for an exact
   belief, or the tangent says so): the edge is *blocked*.
4. **Few conditions per edge.**  Conditions are grouped by the direction of ``n`` (``bins``
   sectors of the plane, plus one group for the far walls; an edge left with more than
   :data:`MAX_ROWS` groups is regrouped in :data:`FALLBACK_BINS` sectors); a group ``{G_i}`` is
   replaced by one ``alpha B``: for any positive definite ``B``, ``alpha = max_i lambda_max(B^-1 G_i)``
   gives ``G_i <= alpha B`` (Loewner) for every member, so ``<alpha B, Sigma> <= 1`` implies every
   member's condition for every PSD ``Sigma`` (sound whatever ``B`` is; the computed ``alpha`` is
   raised by ``1e-12`` plus :data:`_ROUNDING` times an upper bound of ``B``'s condition number, the
   relative error of the eigenvalue through ``B``'s Cholesky factor).  The candidates are
   the cover ``B`` (below), ``B = sum_i G_i`` and ``B = G_top`` (the member largest at the
   reference), the last two each plus a ridge ``rho tr(.) I`` for every ``rho`` in :data:`_RIDGES`;
   the one smallest at the reference is kept.  **The cover** is the best ``B`` there is: the row's
   value at the reference ``<alpha B, ref>`` is smallest for the trace-smallest matrix above every
   member in ``ref``'s coordinates (``ref = L L'``, ``H_i = L' G_i L``, ``min tr Y s.t. Y >= H_i``).
   For rank-1 members ``H_i = h_i h_i'`` (``Y >= h h'`` iff ``h' Y^-1 h <= 1``: an ellipsoid through
   the points ``h_i``) its Lagrange dual is ``max (tr M_mu^(1/2))^2`` over weights ``mu`` in the simplex,
   ``M_mu = sum_i mu_i H_i``, attained at ``Y ~ M_mu^(1/2)``; :func:`_cover_candidates` climbs it with the
   multiplicative update ``mu_i <- mu_i lambda_max(Y^-1/2 H_i Y^-1/2)^2`` (members outside the
   current cover gain weight; Khachiyan's for the minimum-volume ellipsoid, with the exponent 2 as a
   longer step: within 3.6 % of the dual's bound after 10 updates where the exponent 1 was within 7 % after 16,
   ``tests/test_attachments_chance.py``) and offers ``L^-T M_mu^(1/2) L^-1`` after :data:`_COVER_SNAPSHOTS`
   updates.  Optimality is not needed for soundness (``alpha`` makes any ``B`` sound); what it buys
   (``benchmarks/bench_chance_merge.py``): the merged row over its largest member at the reference,
   median / 90th / 99th percentile 1.14 / 1.82 / 3.10 before, 1.05 / 1.29 / 1.76 with the cover on
   corridor_battery, whose refused edge wp4->wp19 now passes (the paper's battery run has a safe
   plan).  The ridge matters for the other candidates:
   with ``B = sum_i G_i`` and a negligible ridge, two members that are *nearly*
   (not exactly) parallel give ``alpha = 1`` (``B^-1/2 G_i B^-1/2`` are complementary rank-1
   projectors), i.e. the row is the *sum* of the members, not their maximum -- on the corridor that
   made a merged row up to 7x its largest member (2.92 vs 0.40) (docs/notes/2026-12-15-chance-conservatism.md).
5. **Margin.**  Distances are reduced by ``margin`` metres (default 1 mm) before anything else,
   which absorbs the rounding of the PDDL's covariance arithmetic and of shapely's predicates.
6. **Robust sensing** (``docs/attachments.md``, "Robust sensing").  Where the tables count a
   measurement only on the condition that the ``k``-sigma region of the predicted belief passes
   the rule's tests (``batch.robust_choice``, ``sensing.robust_counts``), the tests join the rows
   at the step's predicted covariance ``C`` (the step's last checkpoint, before its update), each
   through the tangent of point 3 (``C`` is increasing and concave in the entry covariance along
   the tables' own trajectory) and each implying its test: the range, split at the reference into
   ``u' C u <= (t s_u)^2`` and ``v' C v <= (t s_v)^2`` (``t`` the reference ellipse's scale at the
   range: then ``(dist + k sqrt(u' C u))^2 + k^2 v' C v <= range^2``); the nearest shadows,
   ``k^2 n' C n <= d^2``; these rank-one rows join the wall sectors of their direction; the other
   shadows, ``k^2 tr(E C) <= rest^2`` (implies ``lambda_max``), with the far walls; the bearing,
   ``k^2 J C J' <= m_fov^2`` (group ``bins + 2``).  ``k`` is the sensing one (``sensing_k``, the
   tables' ``robust_k``).  So an entry covariance that meets the rows makes every counted
   measurement robust: the robust rule applied to the *actual* belief counts at least those (by
   induction over the steps: its predicted covariance is never larger, so the same tests hold),
   and its covariance is never larger than the tables' -- the planned belief bounds the
   validator's.

Result per edge: :class:`EdgeChance` -- ``rows`` (m, 6): the condition ``rows @ sym_vec(Sigma) <= 1``
on the entry covariance (entries ``(s11, s12, s13, s22, s23, s33)``, off-diagonal coefficients
doubled), i.e. a linear precondition on the six covariance fluents.  The compiler writes these
rows into ``goto_waypoint``'s precondition and tmpgen's exact planner tests the same rows
(:meth:`EdgeChance.allows`), so both answer the same task.

Trace mode (one fluent ``tr``): ``<G, Sigma> <= lambda_max(G) tr(Sigma)`` for PSD ``G``, so
``tr(Sigma) <= trace_bound = 1 / max_c lambda_max(G_c)`` implies the rows -- sound when the trace
fluent is an upper bound of the true trace.  The trace-mode fit (``edges.fit_trace``) is a least-
squares fit, not an upper bound; see ``docs/encoding.md`` ("Chance constraint") for what that
means for trace-mode plans.

Confidence: ``k`` is the validator's ``k_sigma``; a probability ``p`` that the position lies in the
ellipse (two degrees of freedom: ``P(chi^2_2 <= k^2) = 1 - exp(-k^2 / 2)``) converts by
:func:`k_from_probability`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .edges import SYM_INDEX, EdgeBelief, sym_vec
from .sensing import GEOM_COLUMNS, GEOM_DIST, GEOM_FOV, GEOM_RANGE, GEOM_REST, GEOM_SHADOW, GEOM_U
from .errors import AttachmentError

__all__ = ["EdgeChance", "ChanceTables", "chance_tables", "chance_arrays", "live_edges", "k_from_probability",
           "probability_from_k", "DEFAULT_K", "DEFAULT_NEAR", "DEFAULT_MARGIN", "DEFAULT_BINS",
           "tangent_bound", "step_covariances", "checkpoint_arrays", "DEFAULT_SPACING"]

#: The validator's default confidence (3-sigma ellipses).
DEFAULT_K: float = 3.0
#: Segments within this [m] beyond a checkpoint's nearest one get their own direction; the rest one trace bound.
DEFAULT_NEAR: float = 2.0
#: Safety margin [m] taken off every wall distance.
DEFAULT_MARGIN: float = 1e-3
#: Checkpoint spacing along an edge [m]: the validator's default ``step`` (``tmpgen.check.validate``).
DEFAULT_SPACING: float = 0.05
#: Direction sectors per edge (conditions per edge: at most bins + 1).  64 sectors keep the
#: merged rows within ~3 % of the unmerged conditions on the corridor (measured before the ridge
#: candidates of point 4: 980 of the 1 012 exactly-safe test entries pass at 64 sectors, 934 at 8).
DEFAULT_BINS: int = 64
#: Most rows an edge keeps; an edge with more is recomputed with :data:`FALLBACK_BINS` sectors.
MAX_ROWS: int = 12
FALLBACK_BINS: int = 8

#: Relative rounding of a merge candidate's factorisation per unit of its condition number (64 eps).
_ROUNDING = 64 * float(np.finfo(float).eps)
#: Ridges tried in the merge (fractions of the group's trace; point 4 of the module docstring).
_RIDGES = (1e-9, 1e-3, 1e-2, 3e-2, 1e-1, 3e-1)
_E = np.diag([1.0, 1.0, 0.0])
#: Multiplicity of each SYM_INDEX entry in <G, Sigma> = sum_ab G_ab Sigma_ab.
_MULT = np.array([1.0 if i == j else 2.0 for i, j in SYM_INDEX])


def k_from_probability(p: float) -> float:
    """``k`` whose ellipse holds the position with probability ``p``: ``sqrt(-2 ln(1 - p))``."""
    if not (isinstance(p, (int, float)) and 0.0 < p < 1.0):
        raise AttachmentError(f"probability: must be in (0, 1), got {p!r}")
    return math.sqrt(-2.0 * math.log1p(-float(p)))


def probability_from_k(k: float) -> float:
    """The position mass of the ``k``-sigma ellipse: ``1 - exp(-k^2 / 2)`` (inverse of the above)."""
    return -math.expm1(-0.5 * float(k) ** 2)


@dataclass(frozen=True, eq=False)
class EdgeChance:
    """The chance constraint of one edge on its entry covariance (see the module docstring).

    ``rows`` (m, 6), read-only: the edge may be taken from ``Sigma`` iff
    ``rows @ sym_vec(Sigma) <= 1`` for every row (a linear precondition on s11 .. s33);
    ``trace_bound``: ``tr(Sigma) <= trace_bound`` implies every row (``inf`` without rows);
    ``blocked``: no covariance satisfies the constraint (then ``rows`` is empty and
    ``trace_bound`` is 0); ``reference``: the entry covariance the tangents were taken at;
    ``clearance``: the smallest wall distance minus radius and margin over the checkpoints [m]
    (a lower bound where the nearest wall is beyond ``near``: its box distance).
    """

    rows: np.ndarray
    trace_bound: float
    blocked: bool
    reference: np.ndarray
    clearance: float

    def value(self, Sigma: np.ndarray) -> float:
        """``max_c rows_c . sym_vec(Sigma)`` (0 without rows; ``inf`` when blocked)."""
        if self.blocked:
            return math.inf
        if not len(self.rows):
            return 0.0
        return float(np.max(self.rows @ sym_vec(Sigma)))

    def allows(self, Sigma: np.ndarray) -> bool:
        """The constraint holds at entry covariance ``Sigma`` (no tolerance: the margin is inside)."""
        return self.value(Sigma) <= 1.0

    def allows_many(self, stack: np.ndarray) -> np.ndarray:
        """:meth:`allows` for an (N, 3, 3) stack."""
        S = np.asarray(stack, dtype=float).reshape(-1, 3, 3)
        if self.blocked:
            return np.zeros(len(S), dtype=bool)
        if not len(self.rows):
            return np.ones(len(S), dtype=bool)
        v = np.stack([S[:, i, j] for i, j in SYM_INDEX], axis=1)
        return np.all(v @ self.rows.T <= 1.0, axis=1)


@dataclass(frozen=True, eq=False)
class ChanceTables:
    """Per edge key (``(source, target)`` node indices, sorted) its :class:`EdgeChance`, the
    parameters they were computed with, the blocked edges (sorted) and ``dead``: the edges no
    reachable belief can take (blocked ones included; :func:`live_edges`; empty until computed)."""

    edges: Mapping[tuple[int, int], EdgeChance]
    k_sigma: float
    near: float
    margin: float
    radius: float
    dead: frozenset[tuple[int, int]] = frozenset()

    def usable(self, key: tuple[int, int]) -> bool:
        """Edge ``key`` is neither blocked nor dead."""
        return key not in self.dead and not self.edges[key].blocked

    @property
    def blocked(self) -> tuple[tuple[int, int], ...]:
        return tuple(k for k in sorted(self.edges) if self.edges[k].blocked)

    def __getitem__(self, key: tuple[int, int]) -> EdgeChance:
        return self.edges[key]


# --------------------------------------------------------------------------- kernels


def _inv3(M: np.ndarray) -> np.ndarray:
    return np.linalg.inv(M)


def step_covariances(F: np.ndarray, R: np.ndarray, W: np.ndarray, Sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Covariances after each of the n steps ``(F_j, R_j, W_j)`` from ``Sigma``, and the tangents
    ``Phi_j`` (module docstring, point 3): ``(S, Phi)``, both (n, 3, 3)."""
    S = np.asarray(Sigma, dtype=float)
    Phi = np.eye(3)
    outS, outP = [], []
    for Fj, Rj, Wj in zip(F, R, W):
        X = Fj @ S @ Fj.T + Rj
        M = _inv3(np.eye(3) + X @ Wj)
        S = M @ X
        S = 0.5 * (S + S.T)
        Phi = M @ Fj @ Phi
        outS.append(S)
        outP.append(Phi)
    return np.asarray(outS).reshape(-1, 3, 3), np.asarray(outP).reshape(-1, 3, 3)


def tangent_bound(F: np.ndarray, R: np.ndarray, W: np.ndarray, ref: np.ndarray,
                  Sigma: np.ndarray) -> np.ndarray:
    """The tangent upper bound ``S_j(ref) + Phi_j (Sigma - ref) Phi_j'`` of every step covariance
    (n, 3, 3): ``>= S_j(Sigma)`` in the Loewner order for every PSD ``Sigma`` (tests check it)."""
    S, Phi = step_covariances(F, R, W, ref)
    D = np.asarray(Sigma, dtype=float) - np.asarray(ref, dtype=float)
    return S + Phi @ D @ np.swapaxes(Phi, 1, 2)


def _propagate(F: np.ndarray, R: np.ndarray, W: np.ndarray, offsets: np.ndarray, n: np.ndarray,
               refs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`step_covariances` for all edges at once: (S_total, 3, 3) covariances and tangents."""
    Sall = np.empty_like(F)
    Pall = np.empty_like(F)
    S = np.array(refs, dtype=float)
    Phi = np.broadcast_to(np.eye(3), S.shape).copy()
    eye = np.eye(3)
    for k in range(int(n.max()) if len(n) else 0):
        sel = np.nonzero(n > k)[0]
        idx = offsets[sel] + k
        Fk = F[idx]
        X = Fk @ S[sel] @ np.swapaxes(Fk, 1, 2) + R[idx]
        M = np.linalg.inv(eye + X @ W[idx])
        Sn = M @ X
        Sn = 0.5 * (Sn + np.swapaxes(Sn, 1, 2))
        Pn = M @ Fk @ Phi[sel]
        S[sel], Phi[sel] = Sn, Pn
        Sall[idx], Pall[idx] = Sn, Pn
    return Sall, Pall


def checkpoint_arrays(u: np.ndarray, before: np.ndarray, after: np.ndarray, R: np.ndarray,
                      noise: tuple[float, float, float], spacing: float) -> tuple[np.ndarray, ...]:
    """Every step's checkpoints, as :meth:`EdgeBelief.checkpoints` places them: ``(step, F, R, xy)``
    with ``step`` (C,) the step index, ``F``, ``R`` (C, 3, 3) the partial predict
    ``C = F S_{k-1} F' + R`` and ``xy`` (C, 2) the pose; ``noise`` = (trans_var, drift, turn)."""
    if not (spacing > 0 and math.isfinite(spacing)):
        raise AttachmentError(f"checkpoint spacing: must be > 0 m, got {spacing!r}")
    t = u[:, 1]
    n = np.maximum(1, np.ceil(t / spacing - 1e-9)).astype(np.int64)
    step = np.repeat(np.arange(len(t)), n)
    j = np.arange(int(n.sum())) - np.repeat(np.concatenate([[0], np.cumsum(n)[:-1]]), n) + 1
    last = j == n[step]
    sj = np.where(last, t[step], j * spacing)
    rot1, rot2 = u[step, 0], np.where(last, u[step, 2], 0.0)
    a = before[step, 2] + rot1
    ca, sa = np.cos(a), np.sin(a)
    F = np.broadcast_to(np.eye(3), (len(step), 3, 3)).copy()
    F[:, 0, 2] = -sj * sa
    F[:, 1, 2] = sj * ca
    V = np.zeros((len(step), 3, 3))
    V[:, 0, 0], V[:, 0, 1] = -sj * sa, ca
    V[:, 1, 0], V[:, 1, 1] = sj * ca, sa
    V[:, 2, 0] = V[:, 2, 2] = 1.0
    trans_var, drift, turn = noise
    asj = np.abs(sj)
    m = np.column_stack([turn * rot1 ** 2 + drift * asj, trans_var * asj, turn * rot2 ** 2 + drift * asj])
    Rc = (V * m[:, None, :]) @ np.swapaxes(V, 1, 2)
    Rc = np.where(last[:, None, None], R[step], 0.5 * (Rc + np.swapaxes(Rc, 1, 2)))
    xy = np.where(last[:, None], after[step, :2], before[step, :2] + sj[:, None] * np.column_stack([ca, sa]))
    return step, F, Rc, xy


def _nearest(points: np.ndarray, seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance and unit direction from each point (N, 2) to its paired segment (N, 2, 2)."""
    a, b = seg[:, 0], seg[:, 1]
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    t = np.where(L2 > 0, np.einsum("ij,ij->i", points - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0)
    q = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    v = q - points
    d = np.hypot(v[:, 0], v[:, 1])
    u = v / np.where(d > 0, d, 1.0)[:, None]
    return d, u


def _sym_rows(G: np.ndarray) -> np.ndarray:
    """(N, 3, 3) symmetric -> (N, 6) coefficients on sym_vec (off-diagonals doubled)."""
    return np.stack([G[:, i, j] for i, j in SYM_INDEX], axis=1) * _MULT


def chance_arrays(F: np.ndarray, R: np.ndarray, W: np.ndarray, after: np.ndarray, offsets: np.ndarray,
                  refs: np.ndarray, segments: np.ndarray, *, radius: float, k_sigma: float = DEFAULT_K,
                  near: float = DEFAULT_NEAR, margin: float = DEFAULT_MARGIN, bins: int = DEFAULT_BINS,
                  checkpoints: tuple[np.ndarray, ...] | None = None,
                  sensing: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                  max_rows: int | None = None, fallback_bins: int = FALLBACK_BINS,
                  sensing_k: float | None = None) -> list[tuple[np.ndarray, bool, float]]:
    """The constraint of E edges from flat step arrays (the vectorised core of :func:`chance_tables`).

    ``sensing``: the robust sensing conditions (point 6 of the module docstring) of the measurements
    the tables count, ``(step, geometry, J)`` per measurement (its step in these arrays, its
    ``sensing.sensing_geometry`` row, the bearing's Jacobian (3,)), at ``sensing_k`` (None: ``k_sigma``).

    ``F, R, W`` (S, 3, 3) and ``after`` (S, 3) per step, edge ``e`` owning steps
    ``offsets[e]:offsets[e + 1]``; ``refs`` (E, 3, 3) the reference entry covariances;
    ``segments`` (M, 2, 2) the free space's boundary segments; ``checkpoints``: the output of
    :func:`checkpoint_arrays` for these steps (None: check the covariance after each step at
    ``after``, the update included).  Per edge ``(rows, blocked, clearance)`` (module docstring).

    ``max_rows``: an edge whose conditions fall into more than this many groups is regrouped in
    ``min(bins, fallback_bins)`` sectors (point 4).  A group's row depends only on its own members
    (the merge is batched over groups, each computed on its own), so deciding this from the group
    count before the merge gives the rows a second pass over those edges alone would give, without
    computing their conditions twice or merging groups that are thrown away.
    """
    if not (k_sigma > 0 and math.isfinite(k_sigma)):
        raise AttachmentError(f"k_sigma: must be > 0, got {k_sigma!r}")
    if not (near > radius + margin and math.isfinite(near)):
        raise AttachmentError(f"near: must exceed radius + margin ({radius + margin:g} m), got {near!r}")
    if bins < 1:
        raise AttachmentError(f"bins: must be >= 1, got {bins!r}")
    offsets = np.asarray(offsets, dtype=np.int64)
    n = np.diff(offsets)
    E = len(n)
    seg = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    Sstep, Pstep = _propagate(F, R, W, offsets, n, refs)
    step_edge = np.repeat(np.arange(E), n)
    if checkpoints is None:
        Sref, Phi, edge_of = Sstep, Pstep, step_edge
        pts = np.asarray(after, dtype=float)[:, :2]
    else:  # the step's entry (previous step's result, or the edge's reference) through the partial predict
        cstep, Fc, Rc, pts = checkpoints
        first = np.zeros(len(step_edge), dtype=bool)
        first[offsets[:-1][n > 0]] = True
        prev = np.maximum(np.arange(len(step_edge)) - 1, 0)
        S_in = np.where(first[:, None, None], refs[step_edge], Sstep[prev])
        P_in = np.where(first[:, None, None], np.eye(3), Pstep[prev])
        Sref = Fc @ S_in[cstep] @ np.swapaxes(Fc, 1, 2) + Rc
        Phi = Fc @ P_in[cstep]
        edge_of = step_edge[cstep]
    k2 = float(k_sigma) ** 2
    # candidate segments per step: bounding boxes within `near` (exact distances below)
    if len(seg):
        st_i, sg_i, thr, far_d = _candidate_segments(pts, seg, near)
    else:
        st_i = sg_i = np.zeros(0, dtype=np.int64)
        thr = far_d = np.full(len(pts), np.inf)
    d, u = _nearest(pts[st_i], seg[sg_i])
    keep = d < thr[st_i]
    np.minimum.at(far_d, st_i[~keep], d[~keep])  # every far segment is at least far_d away (>= near)
    st_i, sg_i, d, u = st_i[keep], sg_i[keep], d[keep], u[keep]
    dd = d - radius - margin
    clear = far_d - radius - margin
    np.minimum.at(clear, st_i, dd)
    # wall conditions g' Sigma g <= h, g = Phi' (n, 0)
    v = np.concatenate([u, np.zeros((len(u), 1))], axis=1)
    g = np.einsum("sji,sj->si", Phi[st_i], v)
    c = np.einsum("si,sij,sj->s", v, Sref[st_i], v) - np.einsum("si,sij,sj->s", g, refs[edge_of[st_i]], g)
    h = np.where(dd > 0, np.maximum(dd, 0.0) ** 2 / k2, -1.0) - c
    ang = np.arctan2(u[:, 1], u[:, 0])
    grp = _sector(ang, bins)
    # far walls: tr(E S_j) <= (far_d_j - r - margin)^2 / k^2 (no far segment: no condition)
    far = np.where(np.isfinite(far_d), (far_d - radius - margin) ** 2 / k2, np.inf)
    Gfar = np.swapaxes(Phi, 1, 2) @ _E @ Phi
    cfar = np.einsum("sii->s", _E @ Sref) - np.einsum("sij,sji->s", Gfar, refs[edge_of])
    hfar = far - cfar
    # every condition as (edge, group, V, h) with G = V'V: a wall's V is (g', 0), the far walls' the
    # position rows of Phi (G_far = Phi' E Phi), so lambda_max(L G L') = lambda_max((V L')(V L')'),
    # a 2 x 2 eigenvalue in closed form (no batched 3 x 3 eigensolver over every condition)
    all_e = np.concatenate([edge_of[st_i], edge_of])
    all_g = np.concatenate([grp, np.full(len(pts), bins)])
    all_V = np.concatenate([np.stack([g, np.zeros_like(g)], axis=1), Phi[:, :2, :]])
    all_h = np.concatenate([h, hfar])
    all_a = np.concatenate([ang, np.full(len(pts), np.nan)])  # a wall condition's direction
    if sensing is not None and len(sensing[0]):
        se, sg, sV, sh, sa = _sensing_conditions(F, R, Sstep, Pstep, offsets, n, refs, step_edge, sensing,
                                                 k2 if sensing_k is None else float(sensing_k) ** 2, bins)
        all_e, all_g = np.concatenate([all_e, se]), np.concatenate([all_g, sg])
        all_V, all_h = np.concatenate([all_V, sV]), np.concatenate([all_h, sh])
        all_a = np.concatenate([all_a, sa])
    bad = all_h <= 0
    blocked = np.zeros(E, dtype=bool)
    blocked[all_e[bad]] = True
    ok = ~bad & ~blocked[all_e] & np.isfinite(all_h)
    all_e, all_g, all_h, all_a = all_e[ok], all_g[ok], all_h[ok], all_a[ok]
    all_V = all_V[ok] / np.sqrt(all_h)[:, None, None]
    if max_rows is not None:  # too many directions: fewer, wider sectors for these edges
        all_g = _regroup(all_e, all_g, all_a, E, bins, max_rows, min(bins, fallback_bins))
    key = all_e * (bins + 3) + all_g
    ukeys, inv = np.unique(key, return_inverse=True)
    Gm = _merge(all_V, inv, refs[ukeys // (bins + 3)])
    rows = _sym_rows(Gm)
    owner = ukeys // (bins + 3)
    start = np.searchsorted(owner, np.arange(E + 1))
    clear_e = np.full(E, np.inf)
    if len(pts):  # per checkpoint
        np.minimum.at(clear_e, edge_of, clear)
    out = []
    for e in range(E):
        if blocked[e]:
            out.append((np.zeros((0, 6)), True, float(clear_e[e])))
        else:
            out.append((rows[start[e]:start[e + 1]], False, float(clear_e[e])))
    return out


#: Checkpoints per block of the checkpoint x segment distance matrix (keeps its temporaries in cache).
_BLOCK = 2048


def _candidate_segments(pts: np.ndarray, seg: np.ndarray, near: float
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per checkpoint (N, 2) the segments (M, 2, 2) whose bounding box is within ``near`` beyond the
    nearest box (point 2): ``(checkpoint, segment)`` index pairs, the threshold ``thr`` and
    ``far_d``, the least box distance of the others; in blocks of :data:`_BLOCK` checkpoints (each
    row on its own, so the same numbers as one matrix)."""
    lo, hi = seg.min(axis=1), seg.max(axis=1)
    st, sg, thr, far = [], [], np.empty(len(pts)), np.empty(len(pts))
    for b in range(0, len(pts), _BLOCK):
        p = pts[b:b + _BLOCK]
        gap = np.maximum(0.0, np.maximum(lo[None] - p[:, None], p[:, None] - hi[None]))
        box = np.hypot(gap[..., 0], gap[..., 1])  # distance to the segment's box <= distance to it
        t = box.min(axis=1) + near  # per checkpoint: within `near` beyond the nearest wall's box
        near_ = box < t[:, None]
        i, j = np.nonzero(near_)
        st.append(i + b)
        sg.append(j)
        thr[b:b + _BLOCK] = t
        box[near_] = np.inf
        far[b:b + _BLOCK] = box.min(axis=1)
    return np.concatenate(st), np.concatenate(sg), thr, far


def _sector(ang: np.ndarray, bins: int) -> np.ndarray:
    """The direction sector (0 .. bins - 1) of each angle [rad]."""
    return np.minimum((np.mod(ang, 2 * np.pi) / (2 * np.pi) * bins).astype(np.int64), bins - 1)


def _regroup(e: np.ndarray, g: np.ndarray, ang: np.ndarray, E: int, bins: int, max_rows: int,
             fewer: int) -> np.ndarray:
    """The conditions' groups with the edges that have more than ``max_rows`` groups in ``fewer``
    sectors: a wall condition (``g < bins``) by its direction ``ang``, the far walls and sensing
    groups (``bins``, ``bins + 1``, ``bins + 2``) renumbered after the new sectors, as if the edge
    had been computed with ``bins = fewer`` (the same rows, in the same order)."""
    count = np.bincount(np.unique(e * (bins + 3) + g) // (bins + 3), minlength=E)
    redo = (count > max_rows)[e]
    if not np.any(redo):
        return g
    wall, other = redo & (g < bins), redo & (g >= bins)
    out = g.copy()
    out[wall] = _sector(ang[wall], fewer)
    out[other] = g[other] - bins + fewer
    return out


def _sensing_conditions(F: np.ndarray, R: np.ndarray, Sstep: np.ndarray, Pstep: np.ndarray, offsets: np.ndarray,
                        n: np.ndarray, refs: np.ndarray, step_edge: np.ndarray,
                        sensing: tuple[np.ndarray, np.ndarray, np.ndarray], k2: float,
                        bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(edge, group, V, h, direction) of the robust sensing conditions (module docstring, point 6):
    per counted measurement at step ``s``, on the predicted covariance ``C = F_s S_{s-1} F_s' + R_s``
    (tangent ``F_s Phi_{s-1}``), each test of ``sensing.robust_counts`` as rows:

    * range, ``(dist + k s_u)^2 + (k s_v)^2 <= range^2``: split at the reference ``C_ref`` into
      ``u' C u <= (t s_u,ref)^2`` and ``v' C v <= (t s_v,ref)^2`` with ``t`` the scale at which the
      reference's ellipse touches the range (``(dist + k t s_u)^2 + (k t s_v)^2 = range^2``); both
      rank-one, in the wall sector of their direction;
    * each directional shadow, ``k^2 n' C n <= d^2``: rank one, in the sector of ``n``;
    * the other shadows, ``k^2 tr(E C) <= rest^2`` (implies the ``lambda_max`` test), with the far walls
      (group ``bins``);
    * for a field of view below 360 degrees, ``k^2 J C J' <= m_fov^2`` (group ``bins + 2``)."""
    step, geom, J = (np.asarray(a) for a in sensing)
    step = step.astype(np.int64)
    geom = geom.reshape(-1, GEOM_COLUMNS)
    first = np.zeros(len(step_edge), dtype=bool)
    first[offsets[:-1][n > 0]] = True
    prev = np.maximum(step - 1, 0)
    e = step_edge[step]
    f = first[step]
    S_in = np.where(f[:, None, None], refs[e], Sstep[prev])
    P_in = np.where(f[:, None, None], np.eye(3), Pstep[prev])
    Fs = F[step]
    C = Fs @ S_in @ np.swapaxes(Fs, 1, 2) + R[step]
    Phi = Fs @ P_in
    ref_e = refs[e]
    out_e: list[np.ndarray] = []
    out_g: list[np.ndarray] = []
    out_V: list[np.ndarray] = []
    out_h: list[np.ndarray] = []
    out_a: list[np.ndarray] = []

    def vector_row(v3: np.ndarray, bound: np.ndarray, sel: np.ndarray, group: np.ndarray, ang: np.ndarray) -> None:
        """``v' C v <= bound`` (``v3`` (N, 3)) through the tangent, for the measurements ``sel``."""
        g = np.einsum("sji,sj->si", Phi[sel], v3)
        c = np.einsum("si,sij,sj->s", v3, C[sel], v3) - np.einsum("si,sij,sj->s", g, ref_e[sel], g)
        out_e.append(e[sel])
        out_g.append(group)
        out_V.append(np.stack([g, np.zeros_like(g)], axis=1))
        out_h.append(np.where(bound > 0, bound, -1.0) - c)
        out_a.append(ang)

    def rank_one(w: np.ndarray, bound: np.ndarray, rows: np.ndarray | None = None) -> None:
        """``w' C w <= bound`` (w (N, 2) unit, in the xy plane), in the wall sector of ``w``."""
        ang = np.arctan2(w[:, 1], w[:, 0])
        vector_row(np.concatenate([w, np.zeros((len(w), 1))], axis=1), bound,
                   np.arange(len(e)) if rows is None else rows, _sector(ang, bins), ang)

    # range: the reference ellipse's scale t at the range, then one row along u and one across
    k = math.sqrt(k2)
    u = geom[:, GEOM_U]
    v = np.stack([-u[:, 1], u[:, 0]], axis=1)
    Cxy = C[:, :2, :2]
    su = np.sqrt(np.maximum(np.einsum("si,sij,sj->s", u, Cxy, u), 1e-18))
    sv = np.sqrt(np.maximum(np.einsum("si,sij,sj->s", v, Cxy, v), 1e-18))
    dist, reach = geom[:, GEOM_DIST], geom[:, GEOM_RANGE]
    qa = k2 * (su * su + sv * sv)
    qb = 2.0 * dist * k * su
    qc = dist * dist - reach * reach
    t = np.where(qc < 0, (-qb + np.sqrt(np.maximum(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa), -1.0)
    rank_one(u, np.where(t > 0, (t * su) ** 2, -1.0))
    rank_one(v, np.where(t > 0, (t * sv) ** 2, -1.0))
    for d_col, n_col in GEOM_SHADOW:  # the nearest shadows, each by its half-plane
        d = geom[:, d_col]
        has = np.nonzero(np.isfinite(d))[0]
        if len(has):
            rank_one(geom[has][:, n_col], np.where(d[has] > 0, d[has] ** 2 / k2, -1.0), has)
    rest = geom[:, GEOM_REST]
    has = np.nonzero(np.isfinite(rest))[0]
    if len(has):  # every other shadow: tr(E C) <= rest^2 / k^2
        Gp = np.swapaxes(Phi[has], 1, 2) @ _E @ Phi[has]
        cp = np.einsum("sii->s", _E @ C[has]) - np.einsum("sij,sji->s", Gp, ref_e[has])
        out_e.append(e[has])
        out_g.append(np.full(len(has), bins))
        out_V.append(Phi[has][:, :2, :])
        out_h.append(np.where(rest[has] > 0, rest[has] ** 2 / k2, -1.0) - cp)
        out_a.append(np.full(len(has), np.nan))
    m_fov = geom[:, GEOM_FOV]
    fin = np.nonzero(np.isfinite(m_fov))[0]
    if len(fin):  # the bearing: J C J' <= m_fov^2 / k^2
        vector_row(J[fin], np.where(m_fov[fin] > 0, m_fov[fin] ** 2 / k2, -1.0), fin, np.full(len(fin), bins + 2),
                   np.full(len(fin), np.nan))
    return (np.concatenate(out_e), np.concatenate(out_g), np.concatenate(out_V), np.concatenate(out_h),
            np.concatenate(out_a))


def _merge(V: np.ndarray, inv: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """One row per group (module docstring, point 4): members ``G_i = V_i' V_i`` ((N, 2, 3) ``V``)
    of group ``inv[i]``, reference covariances ``ref`` (K, 3, 3); returns ``alpha B`` (K, 3, 3) for
    the candidate ``B`` smallest at the reference, ``alpha = max_i lambda_max(B^-1 G_i)``."""
    K = len(ref)
    order = np.argsort(inv, kind="stable")  # members by group, for np.maximum.reduceat
    V, inv = V[order], inv[order]
    starts = np.searchsorted(inv, np.arange(K))
    G = np.swapaxes(V, 1, 2) @ V
    Bsum = _group_sum(G, inv, K)
    # the member largest at the reference (its direction is the one that binds)
    mval = np.einsum("sij,sji->s", G, ref[inv])
    top = np.maximum.reduceat(mval, starts)
    first = np.full(K, len(inv) - 1)
    np.minimum.at(first, inv[mval >= top[inv]], np.nonzero(mval >= top[inv])[0])
    Gtop = G[first]
    cands = [(Bsum, r, False) for r in _RIDGES] + [(Gtop, r, False) for r in _RIDGES]
    cands += [(Y, 0.0, True) for Y in _cover_candidates(V, inv, starts, ref)]
    P = _quad_monomials(V)
    Gm = np.zeros((K, 3, 3))
    best = np.full(K, np.inf)
    for base, rho, optional in cands:
        # every candidate PD matrix B gives a sound alpha B; keep the one smallest at the reference
        B = base + (rho * np.einsum("kii->k", base) + 1e-300)[:, None, None] * np.eye(3)
        try:
            Li = np.linalg.inv(np.linalg.cholesky(B))
        except np.linalg.LinAlgError:
            if optional:  # a cover too ill-conditioned to factor (a reference near singular): the others stand
                continue
            raise
        lam = _lam_quad(P, _sym6(np.swapaxes(Li, 1, 2) @ Li)[inv])
        # rounding, on the safe side: of the eigenvalue (1e-12), and of B's factor and its inverse
        # B^-1 = L^-T L^-1, whose relative error grows with B's condition number (bounded above by
        # ||B||_F ||L^-1||_F^2; _lam_quad's docstring)
        cond = np.sqrt(np.einsum("kij,kij->k", B, B)) * np.einsum("kij,kij->k", Li, Li)
        alpha = np.maximum.reduceat(lam, starts) * (1.0 + 1e-12 + _ROUNDING * cond)
        cand = alpha[:, None, None] * B
        val = np.einsum("kij,kji->k", cand, ref)
        better = val < best
        best[better] = val[better]
        Gm[better] = cand[better]
    return Gm


#: Iterations of the cover's weight update after which a candidate is taken (point 4).
_COVER_SNAPSHOTS = (3, 10)
#: A group whose weighted members are within this of its largest is done (the dual's optimum).
_COVER_TOL = 3e-2
#: The cover's ridge in the reference's coordinates (:func:`_cover`).
_COVER_RIDGE = 1e-5


def _cover_candidates(V: np.ndarray, inv: np.ndarray, starts: np.ndarray, ref: np.ndarray) -> list[np.ndarray]:
    """The cover candidates of the merge (module docstring, point 4): near the smallest ``<B, ref>``
    over ``B >= G_i`` for every member ``G_i = V_i' V_i`` of each group (members sorted by group
    ``inv``, group ``k``'s first at ``starts[k]``), one (K, 3, 3) stack per :data:`_COVER_SNAPSHOTS`.
    Not necessarily optimal (a one-member group's is exact): the caller's ``alpha`` makes any sound."""
    K = len(ref)
    if not len(V) or not _COVER_SNAPSHOTS:
        return []
    scale = np.einsum("kii->k", ref)
    L = np.linalg.cholesky(ref + np.where(scale > 0, 1e-12 * scale, 1.0)[:, None, None] * np.eye(3))
    Linv = np.linalg.inv(L)
    P = _quad_monomials(V @ L[inv])  # Vt_i = V_i L, H_i = Vt_i' Vt_i
    H6 = (P[:, 0] + P[:, 2]) * _UNDOUBLE  # the entries of H_i (the monomials' off-diagonals are doubled)
    count = np.diff(np.append(starts, len(inv)))
    mu = 1.0 / count[inv].astype(float)
    Y = np.zeros((K, 3, 3))  # the latest cover per group, in ref's coordinates
    act = np.arange(K)  # the groups still updated (a one-member group is done at once)
    out = []
    for it in range(1, max(_COVER_SNAPSHOTS) + 1):
        w, U = np.linalg.eigh(_group_sum6(mu, H6, inv, len(act)))
        w = np.maximum(w, 1e-12 * np.maximum(w[:, -1:], 1e-300))
        Y[act] = (U * np.sqrt(w)[:, None, :]) @ np.swapaxes(U, 1, 2)
        if it in _COVER_SNAPSHOTS:
            out.append(_cover(Linv, Y))
        Yi = (U / np.sqrt(w)[:, None, :]) @ np.swapaxes(U, 1, 2)  # Y^-1 with Y = M^1/2
        lam = _lam_quad(P, _sym6(Yi)[inv])  # lambda_max(Y^-1/2 H_i Y^-1/2) = lambda_max(Vt_i Y^-1 Vt_i')
        top = np.maximum.reduceat(lam, starts)
        # at the optimum every weighted member has the group's largest value: such a group is done
        going = top > (1.0 + _COVER_TOL) * np.bincount(inv, weights=mu * lam, minlength=len(act))
        keep = going[inv]
        P, H6, mu, inv = P[keep], H6[keep], mu[keep] * lam[keep] ** 2, inv[keep]
        act = act[going]
        if not len(act):
            break
        inv = np.cumsum(going)[inv] - 1  # renumber the groups left
        starts = np.searchsorted(inv, np.arange(len(act)))
        mu = mu / np.bincount(inv, weights=mu, minlength=len(act))[inv]
    while len(out) < len(_COVER_SNAPSHOTS):  # converged early: the last cover stands for the rest
        out.append(_cover(Linv, Y))
    return out


def _cover(Linv: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``L^-T (Y + rho tr(Y) I) L^-1`` (a cover back in the covariance's coordinates, exactly
    symmetric): the optimal ``Y`` is singular when the members span fewer than three directions,
    and ``alpha`` would then be ruled by rounding in the null space; the ridge
    (:data:`_COVER_RIDGE`) costs at most ``3 rho`` of the value."""
    Y = Y + (_COVER_RIDGE * np.einsum("kii->k", Y))[:, None, None] * np.eye(3)
    B = np.swapaxes(Linv, 1, 2) @ Y @ Linv
    return 0.5 * (B + np.swapaxes(B, 1, 2))


#: Halves the doubled off-diagonal coefficients of a :func:`_quad_monomials` form (exactly).
_UNDOUBLE = np.array([1.0 if i == j else 0.5 for i, j in SYM_INDEX])


def _group_sum6(mu: np.ndarray, H6: np.ndarray, inv: np.ndarray, K: int) -> np.ndarray:
    """:func:`_group_sum` of ``mu_i H_i`` from the six entries ``H6`` (N, 6) of each member."""
    out = np.empty((K, 3, 3))
    for c, (i, j) in enumerate(SYM_INDEX):
        out[:, i, j] = out[:, j, i] = np.bincount(inv, weights=mu * H6[:, c], minlength=K)
    return out


def _group_sum(G: np.ndarray, inv: np.ndarray, K: int) -> np.ndarray:
    """Per group the sum of its members' symmetric 3 x 3 ``G`` (N, 3, 3): (K, 3, 3), by one
    ``bincount`` per upper entry (``np.add.at`` over the blocks took most of the merge's time)."""
    out = np.empty((K, 3, 3))
    for i, j in SYM_INDEX:
        out[:, i, j] = out[:, j, i] = np.bincount(inv, weights=G[:, i, j], minlength=K)
    return out


def _quad_monomials(V: np.ndarray) -> np.ndarray:
    """(N, 3, 6) linear forms of the 2 x 2 ``V M V'`` = ``[[a, b], [b, c]]`` (rows a, b, c) in the
    six entries ``_sym6(M)`` of a symmetric 3 x 3 ``M``, for (N, 2, 3) ``V``: taken once per member,
    so each merge candidate costs one gather and one (6,)-dot per member and entry."""
    out = np.empty((len(V), 3, 6))
    for r, (p, q) in enumerate(((V[:, 0], V[:, 0]), (V[:, 0], V[:, 1]), (V[:, 1], V[:, 1]))):
        for c, (i, j) in enumerate(SYM_INDEX):  # p' M q on (M00, M01, M02, M11, M12, M22)
            out[:, r, c] = p[:, i] * q[:, i] if i == j else p[:, i] * q[:, j] + p[:, j] * q[:, i]
    return out


def _sym6(M: np.ndarray) -> np.ndarray:
    """(K, 6) upper entries (SYM_INDEX order, not doubled) of (K, 3, 3) symmetric ``M``."""
    return np.stack([M[:, i, j] for i, j in SYM_INDEX], axis=1)


def _lam_quad(P: np.ndarray, M6: np.ndarray) -> np.ndarray:
    """lambda_max(V M V') per member from its :func:`_quad_monomials` ``P`` (N, 3, 6) and its group's
    ``_sym6(M)`` (N, 6), in closed form as :func:`_lam_max_2x2`.

    Rounding, for ``M = B^-1 = L^-T L^-1`` formed from the Cholesky factor's inverse: every entry of
    the computed product is within ``3 eps ||L^-1||_F^2`` of the exact one (a 3-term dot product of
    entries of ``L^-1``), so ``|v' (M + dM) v - v' M v| <= 3 eps ||L^-1||_F^2 |v|^2 <= 3 eps
    ||L^-1||_F^2 lambda_max(B) v' M v``: a relative error below ``3 eps cond`` with the caller's
    ``cond = ||B||_F ||L^-1||_F^2 >= lambda_max(B) ||L^-1||_F^2``, and the monomials and the
    closed-form root add a few ``eps`` more -- inside the caller's ``1e-12 + 64 eps cond``."""
    abc = np.einsum("nkj,nj->nk", P, M6)
    a, b, c = abc[:, 0], abc[:, 1], abc[:, 2]
    return 0.5 * (a + c) + np.hypot(0.5 * (a - c), b)


def _lam_max_2x2(Wm: np.ndarray) -> np.ndarray:
    """lambda_max(W' W) = lambda_max(W W') for (N, 2, 3) ``Wm``: the larger root of the 2 x 2
    ``[[a, b], [b, c]] = W W'``, ``(a + c) / 2 + hypot((a - c) / 2, b)`` (exact up to rounding,
    which the caller's ``1 + 1e-12`` covers)."""
    a = np.einsum("ni,ni->n", Wm[:, 0], Wm[:, 0])
    b = np.einsum("ni,ni->n", Wm[:, 0], Wm[:, 1])
    c = np.einsum("ni,ni->n", Wm[:, 1], Wm[:, 1])
    return 0.5 * (a + c) + np.hypot(0.5 * (a - c), b)


def chance_tables(tables: Mapping[tuple[int, int], EdgeBelief], refs: Mapping[int, np.ndarray],
                  segments: np.ndarray, *, radius: float, k_sigma: float = DEFAULT_K,
                  near: float = DEFAULT_NEAR, margin: float = DEFAULT_MARGIN,
                  bins: int = DEFAULT_BINS, noise: tuple[float, float, float] | None = None,
                  spacing: float = DEFAULT_SPACING, sensing_k: float | None = None) -> ChanceTables:
    """The :class:`EdgeChance` of every edge of ``tables`` (``(source, target) -> EdgeBelief``, the
    step model the validator checks), tangents at ``refs[source]`` (an entry covariance per
    source node), walls ``segments`` (M, 2, 2), robot ``radius`` [m].  ``noise`` (trans_var,
    drift, turn, the model's): check the validator's checkpoints every ``spacing`` metres (the
    prediction between measurements); None: only the covariance after each step.  ``sensing_k``: the
    robust sensing conditions' ``k`` (the tables' ``BeliefModel.robust_k``; None: ``k_sigma``)."""
    keys = sorted(tables)
    if not keys:
        return ChanceTables({}, float(k_sigma), float(near), float(margin), float(radius))
    F, R, W, after, U, before, n = [], [], [], [], [], [], []
    sens: list[tuple[np.ndarray, ...]] = []
    at = 0
    for kk in keys:
        eb = tables[kk]
        st = eb._batch.arrays
        sl = slice(eb._offset, eb._offset + eb.n_steps)
        if st.vis_geom is not None:  # robust sensing: the counted measurements of these steps
            _, _, counted = st.margins()
            lo, hi = np.searchsorted(st.vis_step, [sl.start, sl.stop])
            c = np.nonzero(counted[lo:hi])[0] + lo
            sens.append((st.vis_step[c] - sl.start + at, st.vis_geom[c], st.H[c, 1, :]))
        at += eb.n_steps
        F.append(st.F[sl])
        R.append(st.R[sl])
        W.append(st.W[sl])
        after.append(st.after[sl])
        U.append(st.u[sl])
        before.append(st.before[sl])
        n.append(eb.n_steps)
    offsets = np.concatenate([[0], np.cumsum(n)])
    try:
        ref = np.stack([np.asarray(refs[kk[0]], dtype=float) for kk in keys])
    except KeyError as exc:
        raise AttachmentError(f"chance_tables: no reference covariance for node {exc.args[0]}") from None
    F_all, R_all, W_all, A_all = np.concatenate(F), np.concatenate(R), np.concatenate(W), np.concatenate(after)
    Uc, Bc = np.concatenate(U), np.concatenate(before)

    sensing_all = None
    if sens:
        sensing_all = (np.concatenate([x[0] for x in sens]),
                       np.concatenate([x[1] for x in sens]).reshape(-1, GEOM_COLUMNS),
                       np.concatenate([x[2] for x in sens]).reshape(-1, 3))

    cps = None if noise is None else checkpoint_arrays(Uc, Bc, A_all, R_all, noise, spacing)
    res = chance_arrays(F_all, R_all, W_all, A_all, offsets, ref, segments, radius=radius, k_sigma=k_sigma,
                        near=near, margin=margin, bins=bins, checkpoints=cps, sensing=sensing_all,
                        max_rows=MAX_ROWS, fallback_bins=FALLBACK_BINS, sensing_k=sensing_k)
    lmax = _max_eigs([rows_e for rows_e, _, _ in res])
    edges = {}
    for kk, r, (rows_e, blocked, clear), lm in zip(keys, ref, res, lmax):
        rows = np.array(rows_e, dtype=float)
        rows.setflags(write=False)
        r = np.array(r)
        r.setflags(write=False)
        tb = 0.0 if blocked else (math.inf if not len(rows) else 1.0 / lm)
        edges[kk] = EdgeChance(rows=rows, trace_bound=tb, blocked=blocked, reference=r, clearance=clear)
    return ChanceTables(edges, float(k_sigma), float(near), float(margin), float(radius))


def _max_eigs(rows: list[np.ndarray]) -> np.ndarray:
    """Per edge the largest over its rows of lambda_max of the symmetric matrix each row stands for
    (nan without rows), one batched eigensolver for all edges."""
    n = np.array([len(r) for r in rows], dtype=np.int64)
    out = np.full(len(rows), np.nan)
    if not n.sum():
        return out
    R = np.concatenate([np.asarray(r, dtype=float).reshape(-1, 6) for r in rows])
    G = np.zeros((len(R), 3, 3))
    for c, (i, j) in enumerate(SYM_INDEX):
        G[:, i, j] = G[:, j, i] = R[:, c] / _MULT[c]
    lam = np.linalg.eigvalsh(G)[:, -1]
    has = n > 0
    out[has] = np.maximum.reduceat(lam, np.concatenate([[0], np.cumsum(n)[:-1]])[has])
    return out


def live_edges(chance: ChanceTables, floors: Mapping[tuple[int, int], np.ndarray], start: int,
               Sigma0: np.ndarray) -> tuple[frozenset[tuple[int, int]], int]:
    """The edges whose constraint some reachable belief can meet, and how many rounds it took.

    Soundness (monotone propagation): every step map is monotone, so a belief that arrives at
    node ``v`` over edge ``e`` is ``S_e(Sigma) >= S_e(0) = floors[e]`` (``floors``: the edge map
    applied to the zero covariance), and at the start it may also be ``Sigma0``.  The rows are
    PSD, so ``row . Sigma >= row . L`` whenever ``Sigma >= L``: an edge ``(v, j)`` whose rows fail at
    every such lower bound of ``v`` (over the live edges into ``v``, and ``Sigma0`` at the start)
    fails at every belief that can reach ``v``; it is dead, and so is every edge out of a node that
    only dead edges (or none) reach.  Repeated to a fixed point; blocked edges are dead from the
    start.  A plan uses live edges only.
    """
    S0 = np.asarray(Sigma0, dtype=float)
    live = {k for k, c in chance.edges.items() if not c.blocked}
    rounds = 0
    while True:
        rounds += 1
        into: dict[int, list[np.ndarray]] = {}
        for (i, j) in sorted(live):
            into.setdefault(j, []).append(np.asarray(floors[(i, j)], dtype=float))
        into.setdefault(start, []).append(S0)
        dead = set()
        for key in sorted(live):
            lbs = into.get(key[0])
            if not lbs or not any(chance.edges[key].allows(L) for L in lbs):
                dead.add(key)
        if not dead:
            return frozenset(live), rounds
        live -= dead
