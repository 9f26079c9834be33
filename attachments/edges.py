"""Belief tables per roadmap edge: discretisation, exact maps, and the compiler's coefficients.

An edge from pose (x_i, y_i, theta_i) to pose (x_j, y_j, theta_j), of length L and heading
h = atan2(y_j - y_i, x_j - x_i), is driven in n = ceil(L / delta_trans - 1e-9) steps (at least
one) of length delta_trans, the last one shorter when L is not a multiple.

The move (the heading model): step 1 carries rot1 = wrap(h - theta_i), i.e. the robot turns from
its heading at the start pose to the edge direction, then drives; the edge ends facing h and
theta_j is ignored, *unless* the edge is aligned (``align_end``: the caller's choice, tmpgen
aligns the edges into the goal, whose heading is part of the task), in which case step n also
carries rot2 = wrap(theta_j - h).  So a path s -> ... -> g turns once per node, by the angle
between the edge it arrives on and the edge it leaves on, when theta_i is the heading it arrives
with (the roadmap stores, per node, the arrival heading of its shortest path from the start:
``tmpgen.roadmap.sampling``).  The previous model turned to theta_j at the end of every edge and back at
the start of the next one, injecting turn * (rot2^2 + rot1^2) instead of turn * (rot2 + rot1)^2
per node: 13x the real turn variance on the corridor's shortest path (22.2 vs 1.7 rad^2, see
``docs/attachments.md``).  The rotation noise of rot1 is equivalent to adding turn * rot1^2 to
the heading variance before the step (V's first column equals F's third), so a larger turn only
adds positive semidefinite noise: the belief is monotone in it.  The
mean follows the nominal path (maximum-likelihood observations), so every Jacobian is known in
advance: after the predict of step k the landmarks visible from the pose after the step are
measured (range, field of view relative to the heading, line of sight), giving

    W_k = sum_{i visible} H_i^T Q^-1 H_i           (information gain, rank <= 3)

and the step's covariance map  Sigma -> ((F Sigma F^T + R)^-1 + W_k)^-1.

Tables (all computed once per (edge, delta_trans, dfactor), see :class:`EdgeCache`):

* per step, covariance mode: ``P`` (6x6) and ``r`` (6) with vec(F Sigma F^T + R) = P vec(Sigma) + r
  on vec(Sigma) = (s11, s12, s13, s22, s23, s33), and ``w``: the rank-1 factors of W_k
  (W_k = sum_r w_r w_r^T, r <= 3, from the eigen-decomposition, zero eigenvalues dropped, each
  factor's largest-magnitude component positive) so the update is <= 3 Sherman-Morrison steps
  Sigma <- Sigma - (Sigma w)(Sigma w)^T / (1 + w^T Sigma w), which equals the Kalman update.
* per edge, covariance mode: the matrix linear-fractional map Sigma' = (A Sigma + B)(C Sigma + D)^-1.
  With Sigma = X Y^-1, a predict is [X; Y] <- [[F, R F^-T], [0, F^-T]] [X; Y] (then
  X' Y'^-1 = (F X + R F^-T Y) Y^-1 F^T = F Sigma F^T + R) and an update is
  [X; Y] <- [[I, 0], [W, I]] [X; Y] (then X (Y + W X)^-1 = (Sigma^-1 + W)^-1).  The product of
  the step matrices is [[A, B], [C, D]]; the map is invariant under scaling the product, which is
  normalised to a largest entry of magnitude 1 after every step.  F is invertible (det F = 1).
* trace mode, per step and per edge: (a, b, c) with tr' ~ (a tr + b) / (c tr + 1), fitted on a
  set of prior covariances: by :func:`edge_tables` / :class:`EdgeCache` on the family
  Sigma = s * Sigma_ref / tr(Sigma_ref), s log-spaced over ``model.trace_range``; by
  :func:`roadmap_tables` (and :func:`refit_traces`) on the covariances that paths from the start
  bring to the edge's source (:mod:`priors`), which is far more accurate.  The edge fit maps the
  priors through the whole edge; the fit of step k maps their images after steps 1..k-1 through
  step k, i.e. the inputs that step actually sees.  Fit: linear least squares of
  a t + b - c t t' = t' weighted by 1 / t' (relative error); when it yields c < 0 the constrained
  optimum c = 0 is used (no pole for tr > 0).  Without observations the family's trace map is
  exactly affine; the approximation error is measured in ``docs/attachments.md``.
* per edge: ``length``, ``n_steps``, ``n_observed`` (steps with at least one landmark) and
  ``nominal_time`` = L / dfactor (the planning time to drive it at dfactor metres per time unit).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from . import batch
from .ekf import check_covariance, check_covariances, predict_cov, rank1_update
from .errors import AttachmentError
from .models import BeliefModel, MotionNoise
from .sensing import robust_counts, wrap_angle

#: Order of the six independent entries of a symmetric 3x3 matrix in the covariance tables.
SYM_INDEX: tuple[tuple[int, int], ...] = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))

Pose = tuple[float, float, float]
TraceCoeffs = tuple[float, float, float]

#: Scale factors applied to every prior covariance in :func:`refit_traces`.
DEFAULT_SCALES: tuple[float, ...] = (0.5, 1.0, 2.0)

#: Weight of each reference-family sample (priors weigh 1) in :func:`roadmap_tables`' fit.
FAMILY_WEIGHT: float = 0.1


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


_SYM_ROWS, _SYM_COLS = (tuple(i for i, _ in SYM_INDEX), tuple(j for _, j in SYM_INDEX))


def sym_vec(Sigma: np.ndarray) -> np.ndarray:
    """(s11, s12, s13, s22, s23, s33) of a symmetric 3x3 matrix, or of each of a stack (..., 3, 3)."""
    return np.asarray(Sigma, dtype=float)[..., _SYM_ROWS, _SYM_COLS]


def sym_mat(v: Sequence[float]) -> np.ndarray:
    """The symmetric 3x3 matrix with entries v = (s11, s12, s13, s22, s23, s33)."""
    S = np.zeros((3, 3))
    for k, (i, j) in enumerate(SYM_INDEX):
        S[i, j] = S[j, i] = v[k]
    return S


def predict_table(F: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P, r) with vec(F Sigma F^T + R) = P vec(Sigma) + r.

    (F Sigma F^T)_ij = sum_ab F_ia Sigma_ab F_jb; the input entry s_l = Sigma_ab = Sigma_ba
    appears once on the diagonal (a = b: coefficient F_ia F_ja) and twice off it
    (a != b: F_ia F_jb + F_ib F_ja).
    """
    P = np.empty((6, 6))
    for k, (i, j) in enumerate(SYM_INDEX):
        for m, (a, b) in enumerate(SYM_INDEX):
            P[k, m] = F[i, a] * F[j, a] if a == b else F[i, a] * F[j, b] + F[i, b] * F[j, a]
    return P, sym_vec(R)


def rank1_factors(W: np.ndarray, rtol: float = 1e-12) -> tuple[np.ndarray, ...]:
    """w_r (descending eigenvalue) with W = sum_r w_r w_r^T; eigenvalues <= rtol * max dropped."""
    lam, U = np.linalg.eigh(0.5 * (W + W.T))
    top = float(lam.max()) if lam.size else 0.0
    if top <= 0.0:
        return ()
    out = []
    for k in np.argsort(-lam, kind="stable"):
        if lam[k] <= rtol * top:
            continue
        w = math.sqrt(float(lam[k])) * U[:, k]
        if w[int(np.argmax(np.abs(w)))] < 0:
            w = -w
        out.append(_readonly(w))
    return tuple(out)


def apply_lft(blocks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], Sigma: np.ndarray) -> np.ndarray:
    """(A Sigma + B)(C Sigma + D)^-1, symmetrised."""
    A, B, C, D = blocks
    X = A @ Sigma + B
    Y = C @ Sigma + D
    S = np.linalg.solve(Y.T, X.T).T
    return 0.5 * (S + S.T)


def apply_lft_matrix(H: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    """:func:`apply_lft` with the four blocks packed as one 6x6 matrix ``[[A, B], [C, D]]`` (the
    row-major 36 numbers the compiler's model keeps per edge)."""
    H = np.asarray(H, dtype=float).reshape(6, 6)
    return apply_lft((H[:3, :3], H[:3, 3:], H[3:, :3], H[3:, 3:]), Sigma)


def apply_trace(coeffs: TraceCoeffs, tr: float) -> float:
    """(a tr + b) / (c tr + 1)."""
    a, b, c = coeffs
    return (a * tr + b) / (c * tr + 1.0)


def fit_trace(t_in: Sequence[float], t_out: Sequence[float]) -> TraceCoeffs:
    """(a, b, c) minimising sum ((a t + b - c t t' - t') / t')^2 over the samples; c >= 0."""
    a, b, c = batch.fit_trace_stack(np.asarray(t_in, dtype=float)[None], np.asarray(t_out, dtype=float)[None])[0]
    return (float(a), float(b), float(c))


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True, eq=False)
class StepBelief:
    """One discretisation step of an edge (arrays are read-only).

    ``u`` = (rot1, trans, rot2); ``F``, ``R`` at ``pose_before``; ``visible``: indices of the
    landmarks measured from ``pose_after`` (ascending), ``H`` their Jacobians there, ``W`` the
    information gain, ``w`` its rank-1 factors; ``P``, ``r`` the predict as a map on vec(Sigma);
    ``trace_coeffs`` the fitted (a, b, c) of the whole step (predict + update).
    """

    index: int
    length: float
    u: tuple[float, float, float]
    pose_before: Pose
    pose_after: Pose
    F: np.ndarray
    R: np.ndarray
    visible: tuple[int, ...]
    H: tuple[np.ndarray, ...]
    W: np.ndarray
    w: tuple[np.ndarray, ...]
    P: np.ndarray
    r: np.ndarray
    trace_coeffs: TraceCoeffs
    #: every landmark in range, field of view and line of sight of ``pose_after`` (ascending), with
    #: its Jacobian, its robust sensing margins ``(m_pos, m_fov)`` (isotropic position, bearing; inf
    #: in the paper's model) and its geometry row (``sensing.sensing_geometry``: what the robust rule
    #: tests); ``visible`` are the ones the tables count
    candidates: tuple[int, ...] = ()
    candidate_H: tuple[np.ndarray, ...] = ()
    margins: tuple[tuple[float, float], ...] = ()
    geometry: tuple[tuple[float, ...], ...] = ()

    @property
    def observed(self) -> bool:
        return bool(self.visible)

    def predict(self, Sigma: np.ndarray) -> np.ndarray:
        """F Sigma F^T + R."""
        return predict_cov(np.asarray(Sigma, dtype=float), self.F, self.R)

    def apply(self, Sigma: np.ndarray) -> np.ndarray:
        """The exact step: predict, then the rank-1 updates of every visible landmark."""
        return rank1_update(self.predict(Sigma), self.w)


@dataclass(frozen=True, eq=False)
class StepBatch:
    """The arrays behind the steps of a batch of edges (shared, read-only); ``step_coeffs``
    (S, 3) are the per-step trace coefficients.  Internal: edges build their steps from it."""

    arrays: batch.StepArrays
    P: np.ndarray
    r: np.ndarray
    w: np.ndarray
    keep: np.ndarray
    step_coeffs: np.ndarray
    vis_bounds: np.ndarray

    @cached_property
    def _lists(self) -> tuple[list, list, list, list, list, list, list, list, list]:
        """Python lists of the per-step scalars, converted once per batch."""
        st = self.arrays
        m_pos, m_fov, counted = st.margins()
        return (st.u.tolist(), st.before.tolist(), st.after.tolist(), st.vis_lm.tolist(),
                self.step_coeffs.tolist(), self.keep.tolist(), counted.tolist(),
                list(zip(m_pos.tolist(), m_fov.tolist())),
                [] if st.vis_geom is None else [tuple(g) for g in st.vis_geom.tolist()])

    def step(self, s: int, k: int) -> StepBelief:
        st = self.arrays
        u_l, b_l, a_l, vis_l, c_l, keep_l, cnt_l, mar_l, geo_l = self._lists
        v0, v1 = int(self.vis_bounds[s]), int(self.vis_bounds[s + 1])
        u = tuple(u_l[s])
        mine = [v for v in range(v0, v1) if cnt_l[v]]
        return StepBelief(
            index=k, length=u[1], u=u, pose_before=tuple(b_l[s]), pose_after=tuple(a_l[s]),  # type: ignore[arg-type]
            F=st.F[s], R=st.R[s], visible=tuple(vis_l[v] for v in mine), H=tuple(st.H[v] for v in mine), W=st.W[s],
            w=tuple(self.w[s, :, j] for j in range(3) if keep_l[s][j]), P=self.P[s], r=self.r[s],
            trace_coeffs=tuple(c_l[s]),  # type: ignore[arg-type]
            candidates=tuple(vis_l[v0:v1]), candidate_H=tuple(st.H[v0:v1]), margins=tuple(mar_l[v0:v1]),
            geometry=tuple(geo_l[v0:v1]),  # empty in the paper's model (no robust rule to test)
        )


@dataclass(frozen=True, eq=False)
class EdgeBelief:
    """The belief tables of one directed edge (see the module docstring).

    ``steps`` is built on first access from the shared arrays of the batch the edge was
    computed in (so computing many edges does not create millions of small objects up front).
    """

    start: Pose
    end: Pose
    length: float
    heading: float
    delta_trans: float
    dfactor: float
    n_steps: int
    n_observed: int
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    trace_coeffs: TraceCoeffs
    _batch: StepBatch = field(repr=False)
    _offset: int = field(repr=False)
    aligned: bool = False  # the last step turns to the end pose's heading (``align_end``)

    @cached_property
    def steps(self) -> tuple[StepBelief, ...]:
        return tuple(self._batch.step(self._offset + k, k) for k in range(self.n_steps))

    @property
    def nominal_time(self) -> float:
        """L / dfactor: planning time units to drive the edge at dfactor metres per unit."""
        return self.length / self.dfactor

    @property
    def blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (self.A, self.B, self.C, self.D)

    @property
    def visible(self) -> tuple[int, ...]:
        """Landmarks measured anywhere along the edge (ascending)."""
        return tuple(sorted({i for s in self.steps for i in s.visible}))

    def apply(self, Sigma: np.ndarray) -> np.ndarray:
        """Covariance at the end of the edge via the linear-fractional map (exact)."""
        return apply_lft(self.blocks, check_covariance(Sigma))

    def propagate(self, Sigma: np.ndarray) -> list[np.ndarray]:
        """Covariances after every step, step by step (exact); the last is the edge's end."""
        S = check_covariance(Sigma)
        out = []
        for st in self.steps:
            S = st.apply(S)
            out.append(S)
        return out

    def propagate_robust(self, Sigma: np.ndarray, k: float, Q: np.ndarray) -> tuple[list[np.ndarray], int]:
        """Covariances after every step under the robust sensing rule at the *actual* belief
        (``docs/attachments.md``, "Robust sensing"): per step, predict, then update (Joseph form,
        all at once) with the candidates whose margins hold at the predicted covariance
        (:func:`~tmpgen.attachments.sensing.robust_counts` at ``k``); ``Q`` the measurement noise.
        Returns the covariances and how many candidate measurements were dropped."""
        S = check_covariance(Sigma)
        Q = np.asarray(Q, dtype=float)
        out, dropped = [], 0
        for st in self.steps:
            P = st.predict(S)
            if st.candidates:
                Hc = np.asarray(st.candidate_H, dtype=float).reshape(-1, 2, 3)
                geom = np.asarray(st.geometry, dtype=float).reshape(len(Hc), -1)
                ok = robust_counts(np.broadcast_to(P, (len(Hc), 3, 3)), geom, k)
                dropped += int(np.count_nonzero(~ok))
                if np.any(ok):
                    Hs = Hc[ok].reshape(-1, 3)
                    Qs = np.kron(np.eye(int(np.count_nonzero(ok))), Q)
                    K = np.linalg.solve(Hs @ P @ Hs.T + Qs, Hs @ P).T
                    IKH = np.eye(3) - K @ Hs
                    P = IKH @ P @ IKH.T + K @ Qs @ K.T
                    P = 0.5 * (P + P.T)
            S = P
            out.append(S)
        return out, dropped

    def apply_trace(self, tr: float) -> float:
        """The trace-mode approximation of the whole edge."""
        return apply_trace(self.trace_coeffs, tr)

    def checkpoint_maps(self, spacing: float, noise: MotionNoise) -> list[Checkpoint]:
        """The checkpoints of the edge (see :meth:`checkpoints`) as affine maps of the covariance
        *before* their step: checkpoint c's covariance is ``c.F S_{c.step} c.F^T + c.R`` with
        ``S_k`` the covariance before step k (``S_0`` the edge's entry covariance).  What a
        collision chance constraint must bound to imply the validator's ellipse check: with
        ``S_k``'s tangent ``Phi_k`` (``DS_k[D] = Phi_k D Phi_k^T``) the checkpoint's is
        ``c.F Phi_k``."""
        from .models import control_noise, jacobian_F, jacobian_V

        if not (spacing > 0 and math.isfinite(spacing)):
            raise AttachmentError(f"checkpoint spacing: must be > 0 m, got {spacing!r}")
        out = []
        for k, st in enumerate(self.steps):
            rot1, t, rot2 = st.u
            n = max(1, math.ceil(t / spacing - 1e-9))
            a = st.pose_before[2] + rot1
            for j in range(1, n):
                u = (rot1, j * spacing, 0.0)
                V = jacobian_V(st.pose_before, u)
                R = V @ control_noise(u, noise) @ V.T
                pose = (st.pose_before[0] + u[1] * math.cos(a), st.pose_before[1] + u[1] * math.sin(a), a)
                out.append(Checkpoint(k, pose, _readonly(jacobian_F(st.pose_before, u)), _readonly(0.5 * (R + R.T))))
            out.append(Checkpoint(k, st.pose_after, st.F, st.R))  # the step's predict, before its update
        return out

    def checkpoints(self, Sigma: np.ndarray, spacing: float, noise: MotionNoise, *,
                    after_steps: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Poses (K, 3) and covariances (K, 3, 3) along the edge driven from entry covariance
        ``Sigma``, at most ``spacing`` metres apart: the belief *between* measurements
        (``noise``: the model's motion noise, the one the tables were built with).

        The model is the planning model itself (one motion and measurement model, see
        ``docs/attachments.md``): the robot measures only at the end of each step of length
        ``delta_trans``.  Inside step k, after driving s of its t metres (0 < s <= t), the belief
        is the prediction from the step's entry covariance Sigma_{k-1} with the partial control
        u(s) = (rot1_k, s, 0) (rot2_k at s = t):

            Sigma(s) = F(s) Sigma_{k-1} F(s)^T + V(s) M(u(s)) V(s)^T

        which is exact for this motion model (its noise grows linearly with the distance
        driven).  Points s = spacing, 2 spacing, ..., t per step; the last one is the step's
        predicted covariance *before* its update (the update only shrinks it: it is the larger
        of the two at the same pose).  Every checkpoint covariance is an affine, increasing
        function of the step's entry covariance, itself an increasing, matrix-concave function of
        the edge's entry covariance (predicts are affine, updates Riccati maps), so bounds that
        rely on monotonicity and concavity along an edge hold at every checkpoint too
        (:meth:`checkpoint_maps` gives the affine maps).  ``after_steps``: the covariances after
        every step when they come from elsewhere (the robust sensing rule at the actual belief,
        :meth:`propagate_robust`), instead of this edge's tables.
        """
        maps = self.checkpoint_maps(spacing, noise)
        befores = [check_covariance(Sigma)]
        if after_steps is not None:
            if len(after_steps) != self.n_steps:
                raise AttachmentError(f"checkpoints: need {self.n_steps} step covariances, got {len(after_steps)}")
            befores.extend(np.asarray(S, dtype=float) for S in after_steps)
        else:
            for st in self.steps:
                befores.append(st.apply(befores[-1]))
        poses = np.array([c.pose for c in maps], dtype=float).reshape(-1, 3)
        covs = np.array([predict_cov(befores[c.step], c.F, c.R) for c in maps], dtype=float).reshape(-1, 3, 3)
        return poses, covs


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """A point of an edge where the belief is checked: its pose and the affine map
    ``Sigma -> F Sigma F^T + R`` from the covariance before step ``step`` (0-based) to its own."""

    step: int
    pose: Pose
    F: np.ndarray
    R: np.ndarray


# --------------------------------------------------------------------------- construction


def step_lengths(length: float, delta_trans: float) -> list[float]:
    """The n = max(1, ceil(L / delta_trans - 1e-9)) step lengths of an edge (last one shorter)."""
    if not (delta_trans > 0 and math.isfinite(delta_trans)):
        raise AttachmentError(f"delta_trans: must be > 0, got {delta_trans!r}")
    if not (length >= 0 and math.isfinite(length)):
        raise AttachmentError(f"edge length: must be >= 0, got {length!r}")
    n = max(1, math.ceil(length / delta_trans - 1e-9))
    return [delta_trans] * (n - 1) + [length - (n - 1) * delta_trans]


def edge_controls(start: Sequence[float], end: Sequence[float], delta_trans: float, *,
                  align_end: bool = False) -> list[tuple[float, float, float]]:
    """The controls (rot1, trans, rot2) of the steps of the edge start -> end (the heading model
    of the module docstring: rot2 = 0 unless ``align_end``)."""
    L = math.hypot(end[0] - start[0], end[1] - start[1])
    h = math.atan2(end[1] - start[1], end[0] - start[0]) if L > 0 else float(start[2])
    lengths = step_lengths(L, delta_trans)
    us = [[0.0, t, 0.0] for t in lengths]
    us[0][0] = wrap_angle(h - start[2])
    us[-1][2] = wrap_angle(end[2] - h) if align_end else 0.0
    return [tuple(u) for u in us]  # type: ignore[misc]


def _objects(st: batch.StepArrays, Phi: np.ndarray, step_c: np.ndarray, edge_c: np.ndarray,
             starts: np.ndarray, ends: np.ndarray, delta_trans: float, dfactor: float,
             align: np.ndarray) -> list[EdgeBelief]:
    """Wrap the arrays of a batch in EdgeBelief objects (steps built lazily)."""
    P, r = batch.predict_tables(st.F, st.R)
    w, keep = batch.rank1_stack(st.W)
    for arr in (st.u, st.before, st.after, st.F, st.R, st.W, st.H, P, r, w, Phi, step_c):
        arr.setflags(write=False)
    vis_bounds = np.searchsorted(st.vis_step, np.arange(len(st.edge_of) + 1))
    shared = StepBatch(st, P, r, w, keep, step_c, vis_bounds)
    observed = np.any(st.W != 0.0, axis=(1, 2)).astype(np.int64)
    n_obs = [int(v) for v in np.add.reduceat(observed, st.offsets[:-1])] if len(st.n) else []
    P0, P1 = starts.tolist(), ends.tolist()
    L, h, n, off, ec = st.length.tolist(), st.heading.tolist(), st.n.tolist(), st.offsets.tolist(), edge_c.tolist()
    al = np.asarray(align, dtype=bool).tolist()
    d, f = float(delta_trans), float(dfactor)
    return [
        EdgeBelief(tuple(P0[e]), tuple(P1[e]), L[e], h[e], d, f, n[e], n_obs[e],  # type: ignore[arg-type]
                   Phi[e, :3, :3], Phi[e, :3, 3:], Phi[e, 3:, :3], Phi[e, 3:, 3:], tuple(ec[e]), shared, off[e],  # type: ignore[arg-type]
                   bool(al[e]))
        for e in range(len(n))
    ]


def _build(model: BeliefModel, starts: np.ndarray, ends: np.ndarray, delta_trans: float,
           dfactor: float, align: np.ndarray) -> list[EdgeBelief]:
    st = batch.build_steps(model, starts, ends, delta_trans, align)
    st = batch.robust_choice(model, st, np.broadcast_to(np.asarray(model.sigma_ref, dtype=float), (len(st.n), 3, 3)))
    fam = batch.family(model)
    step_c, edge_c = batch.trace_fits(st, fam[None], np.ones((1, fam.shape[0])), shared=True)
    return _objects(st, batch.lft_products(st), step_c, edge_c, starts, ends, delta_trans, dfactor, align)


def _align_flags(align_end: Sequence[bool] | None, n: int) -> np.ndarray:
    flags = np.zeros(n, dtype=bool) if align_end is None else np.asarray(align_end, dtype=bool).reshape(-1)
    if flags.shape != (n,):
        raise AttachmentError(f"align_end: need one flag per edge ({n}), got {len(flags)}")
    return flags


def edge_tables(model: BeliefModel, pairs: Sequence[tuple[Sequence[float], Sequence[float]]],
                delta_trans: float, dfactor: float = 1.0, *,
                align_end: Sequence[bool] | None = None) -> list[EdgeBelief]:
    """The tables of many edges (start pose, end pose) at once, vectorised; same order as pairs.

    ``align_end[e]``: edge e ends by turning to its end pose's heading (default: no edge does;
    see the module docstring).  The trace coefficients are fitted on the model's reference
    family; :func:`refit_traces` refits them on actual priors.
    """
    if not (dfactor > 0 and math.isfinite(dfactor)):
        raise AttachmentError(f"dfactor: must be > 0, got {dfactor!r}")
    if len(pairs) == 0:
        return []
    starts = np.array([p[0] for p in pairs], dtype=float)
    ends = np.array([p[1] for p in pairs], dtype=float)
    if starts.shape[1:] != (3,) or ends.shape[1:] != (3,):
        raise AttachmentError(f"edge_tables: poses must be (x, y, theta), got {pairs[0]!r}")
    return _build(model, starts, ends, delta_trans, dfactor, _align_flags(align_end, len(pairs)))


def edge_belief(model: BeliefModel, start: Sequence[float], end: Sequence[float], delta_trans: float,
                dfactor: float = 1.0, *, align_end: bool = False) -> EdgeBelief:
    """All belief tables of the edge start -> end (poses (x, y, theta)) for step length delta_trans."""
    return edge_tables(model, [(start, end)], delta_trans, dfactor, align_end=[align_end])[0]


def refit_traces(edges: Sequence[EdgeBelief], priors: Sequence[Sequence[np.ndarray]],
                 scales: Sequence[float] = DEFAULT_SCALES) -> list[EdgeBelief]:
    """Copies of ``edges`` whose trace coefficients are fitted on ``priors[e]`` (the covariances
    a planner actually brings to edge e's start), each also scaled by every factor in ``scales``.

    Everything but the trace coefficients is unchanged (vectorised over all edges).
    """
    if len(edges) != len(priors):
        raise AttachmentError(f"refit_traces: {len(edges)} edges but {len(priors)} prior lists")
    if not edges:
        return []
    for ps in priors:
        if len(ps):
            check_covariances(np.asarray(ps, dtype=float).reshape(-1, 3, 3), "prior")
    samples, mask = batch.stack_samples(priors, scales)
    n = np.array([eb.n_steps for eb in edges])
    steps = [(eb._batch.arrays, eb._offset + k) for eb in edges for k in range(eb.n_steps)]
    st = batch.StepArrays(
        length=np.array([eb.length for eb in edges]), heading=np.array([eb.heading for eb in edges]), n=n,
        offsets=np.concatenate([[0], np.cumsum(n)]), edge_of=np.repeat(np.arange(len(n)), n),
        u=np.zeros((0, 3)), before=np.zeros((0, 3)), after=np.zeros((0, 3)),
        F=np.stack([a.F[s] for a, s in steps]), R=np.stack([a.R[s] for a, s in steps]),
        W=np.stack([a.W[s] for a, s in steps]),
        vis_step=np.zeros(0, dtype=np.int64), vis_lm=np.zeros(0, dtype=np.int64), H=np.zeros((0, 2, 3)),
    )
    step_c, edge_c = batch.trace_fits(st, samples, mask)
    out = []
    for e, eb in enumerate(edges):
        o = int(st.offsets[e])
        coeffs = eb._batch.step_coeffs.copy()
        coeffs[eb._offset: eb._offset + eb.n_steps] = step_c[o: o + eb.n_steps]
        coeffs.setflags(write=False)
        out.append(replace(eb, trace_coeffs=tuple(edge_c[e].tolist()), _batch=replace(eb._batch, step_coeffs=coeffs)))
    return out


def roadmap_tables(model: BeliefModel, poses: Sequence[Sequence[float]], pairs: Sequence[tuple[int, int]],
                   delta_trans: float, dfactor: float, *, start: int, Sigma0: np.ndarray,
                   rng: np.random.Generator, trees: int = 8, max_per_node: int = 4,
                   scales: Sequence[float] = DEFAULT_SCALES,
                   family_weight: float = FAMILY_WEIGHT,
                   align_to: Sequence[int] = ()) -> dict[tuple[int, int], EdgeBelief]:
    """Every edge (i, j) of a roadmap (node ``poses``) in one vectorised pass, with the trace
    coefficients fitted on arrival priors (:func:`tmpgen.attachments.priors.arrival_priors_arrays`:
    ``trees`` randomised shortest-path trees plus the minimum-trace tree from ``start``), each
    prior scaled by ``scales``, plus the model's reference family with weight ``family_weight``
    (so beliefs far outside the priors' range, e.g. on long detours, still get a sane map).
    Edges whose source no tree reaches (unreachable from the start) are fitted on Sigma0 and the
    family.  Edges into a node of ``align_to`` end by turning to its heading (tmpgen: the goal).
    Keys in sorted order."""
    from .priors import arrival_priors_arrays  # priors builds on this module's tables

    if not (dfactor > 0 and math.isfinite(dfactor)):
        raise AttachmentError(f"dfactor: must be > 0, got {dfactor!r}")
    keys = sorted((int(i), int(j)) for i, j in pairs)
    if not keys:
        return {}
    P = np.asarray(poses, dtype=float).reshape(-1, 3)
    src = np.array([k[0] for k in keys])
    dst = np.array([k[1] for k in keys])
    if src.min() < 0 or max(src.max(), dst.max()) >= len(P) or not 0 <= start < len(P):
        raise AttachmentError(f"roadmap_tables: node index out of range (nodes: {len(P)}, start: {start})")
    S0 = check_covariance(Sigma0, "Sigma0")
    align = np.isin(dst, np.asarray(list(align_to), dtype=np.int64))
    st = batch.build_steps(model, P[src], P[dst], delta_trans, align)
    Phi = batch.lft_products(st)
    priors = arrival_priors_arrays(src, dst, st.length, Phi, len(P), start, S0, rng, trees=trees,
                                   max_per_node=max_per_node)
    if model.robust_k is not None and len(st.vis_step):
        # robust sensing: the counted measurements chosen from the mean arrival prior of each
        # edge's source (S0 where no tree arrives), then the priors of the robust tables
        refs = np.stack([np.mean(p, axis=0) if len(p) else S0 for p in priors])[src]
        st = batch.robust_choice(model, st, refs)
        Phi = batch.lft_products(st)
        priors = arrival_priors_arrays(src, dst, st.length, Phi, len(P), start, S0, rng, trees=trees,
                                       max_per_node=max_per_node)
    per_node = [p if len(p) else S0[None] for p in priors]  # unreached nodes: Sigma0 (irrelevant)
    samples, mask = batch.stack_samples(per_node, scales)
    if family_weight > 0:  # the reference family, lightly weighted, keeps extrapolation sane
        fam = batch.family(model)
        samples = np.concatenate([samples, np.broadcast_to(fam, (len(P),) + fam.shape)], axis=1)
        mask = np.concatenate([mask, np.full((len(P), len(fam)), float(family_weight))], axis=1)
    step_c, edge_c = batch.trace_fits(st, samples, mask, node_of_edge=src)
    return dict(zip(keys, _objects(st, Phi, step_c, edge_c, P[src], P[dst], delta_trans, dfactor, align)))


class EdgeCache:
    """Edge tables of one model, computed once per (start, end, delta_trans, dfactor).

    An explicit object (no module state): create one per model and reuse it across calls.
    """

    def __init__(self, model: BeliefModel):
        self.model = model
        self._store: dict[tuple, EdgeBelief] = {}

    def __len__(self) -> int:
        return len(self._store)

    @staticmethod
    def _key(start: Sequence[float], end: Sequence[float], delta_trans: float, dfactor: float,
             align_end: bool) -> tuple:
        return (tuple(float(v) for v in start), tuple(float(v) for v in end), float(delta_trans), float(dfactor),
                bool(align_end))

    def get(self, start: Sequence[float], end: Sequence[float], delta_trans: float,
            dfactor: float = 1.0, *, align_end: bool = False) -> EdgeBelief:
        """The tables of one edge (computed on first use)."""
        return self.get_many([(start, end)], delta_trans, dfactor, align_end=[align_end])[0]

    def get_many(self, pairs: Sequence[tuple[Sequence[float], Sequence[float]]], delta_trans: float,
                 dfactor: float = 1.0, *, align_end: Sequence[bool] | None = None) -> list[EdgeBelief]:
        """The tables of many edges, the missing ones computed in one vectorised batch."""
        flags = _align_flags(align_end, len(pairs)).tolist()
        keys = [self._key(a, b, delta_trans, dfactor, f) for (a, b), f in zip(pairs, flags)]
        missing = sorted({k for k in keys if k not in self._store})
        if missing:
            built = edge_tables(self.model, [(k[0], k[1]) for k in missing], delta_trans, dfactor,
                                align_end=[k[4] for k in missing])
            self._store.update(zip(missing, built))
        return [self._store[k] for k in keys]


# --------------------------------------------------------------------------- paths


def propagate_path(Sigma0: np.ndarray, edges: Sequence[EdgeBelief], *, steps: bool = False) -> list[np.ndarray]:
    """Exact covariances along a path of edges: [Sigma0, after edge 1, ...] (or after every step).

    Always step by step (Joseph-form updates): the composed linear-fractional map of an edge is
    exact in exact arithmetic but its 6x6 product loses conditioning over many fine steps with
    strong updates (at 0.05 m steps it can even return an indefinite matrix), so the reference
    never relies on it.  Planners use the map at their own (coarse) discretisation, where it
    agrees with this to ~1e-12.
    """
    S = check_covariance(Sigma0, "Sigma0")
    out = [S]
    for eb in edges:
        covs = eb.propagate(out[-1])
        if steps:
            out.extend(covs)
        else:
            out.append(covs[-1] if covs else out[-1])
    return out


def trace_path(tr0: float, edges: Sequence[EdgeBelief], *, steps: bool = False) -> list[float]:
    """Trace-mode approximation along a path: [tr0, after edge 1, ...] (or after every step)."""
    out = [float(tr0)]
    for eb in edges:
        if steps:
            for st in eb.steps:
                out.append(apply_trace(st.trace_coeffs, out[-1]))
        else:
            out.append(eb.apply_trace(out[-1]))
    return out


def tables_digest(tables: Mapping[tuple[int, int], EdgeBelief]) -> str:
    """A SHA-256 of everything an edge's tables hold (hex): per edge its key, ``n_steps``, the
    LFT blocks and its step arrays (every array of its batch, hashed once per batch, and its
    place in it).  Equal digests mean equal tables, so results computed from them can be cached
    (``tmpgen.cache``)."""
    import dataclasses
    import hashlib

    h = hashlib.sha256(b"tables-1")
    batches: dict[int, int] = {}
    for key in sorted(tables):
        eb = tables[key]
        b = id(eb._batch)
        if b not in batches:
            batches[b] = len(batches)
            st = eb._batch.arrays
            for f in dataclasses.fields(st):
                a = getattr(st, f.name)
                h.update(f.name.encode() + (b"-" if a is None else repr((a.dtype.str, a.shape)).encode()))
                if a is not None:
                    h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((key, batches[b], eb._offset, eb.n_steps, eb.aligned)).encode())
        for m in (eb.A, eb.B, eb.C, eb.D):
            h.update(np.ascontiguousarray(m, dtype=float).tobytes())
    return h.hexdigest()
