"""Belief tables per roadmap edge: discretisation, exact maps, and the compiler's coefficients.

An edge from pose (x_i, y_i, theta_i) to pose (x_j, y_j, theta_j), of length L and heading
h = atan2(y_j - y_i, x_j - x_i), is driven in n = ceil(L / delta_trans - 1e-9) steps (at least
one) of length delta_trans, the last one shorter when L is not a multiple.  Step 1 carries
rot1 = wrap(h - theta_i), step n carries rot2 = wrap(theta_j - h), the others no rotation.  The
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
* trace mode, per step and per edge: (a, b, c) with tr' ~ (a tr + b) / (c tr + 1), fitted on the
  family Sigma = s * Sigma_ref / tr(Sigma_ref), s log-spaced over ``model.trace_range`` (the edge
  fit maps the family through the whole edge; the fit of step k maps the family's images after
  steps 1..k-1 through step k, i.e. the inputs that step actually sees).  Fit: linear least
  squares of a t + b - c t t' = t' weighted by 1 / t' (relative error); when it yields c < 0 the
  fit falls back to c = 0 (no pole for tr > 0).  Without observations the family's trace map is
  exactly affine; the approximation error is measured in ``docs/attachments.md``.
* per edge: ``length``, ``n_steps``, ``n_observed`` (steps with at least one landmark) and
  ``nominal_time`` = L / dfactor (the planning time to drive it at dfactor metres per time unit).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .ekf import check_covariance, predict_cov, rank1_update
from .errors import AttachmentError
from .models import BeliefModel, jacobian_F, jacobian_H, motion, motion_noise
from .sensing import visible_landmarks, wrap_angle

#: Order of the six independent entries of a symmetric 3x3 matrix in the covariance tables.
SYM_INDEX: tuple[tuple[int, int], ...] = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))

Pose = tuple[float, float, float]
TraceCoeffs = tuple[float, float, float]

_N_FIT = 25  # samples of the trace family per fit


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def sym_vec(Sigma: np.ndarray) -> np.ndarray:
    """(s11, s12, s13, s22, s23, s33) of a symmetric 3x3 matrix."""
    S = np.asarray(Sigma, dtype=float)
    return np.array([S[i, j] for i, j in SYM_INDEX])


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


def apply_trace(coeffs: TraceCoeffs, tr: float) -> float:
    """(a tr + b) / (c tr + 1)."""
    a, b, c = coeffs
    return (a * tr + b) / (c * tr + 1.0)


def fit_trace(t_in: np.ndarray, t_out: np.ndarray) -> TraceCoeffs:
    """(a, b, c) minimising sum ((a t + b - c t t' - t') / t')^2 over the samples; c >= 0."""
    t_in = np.asarray(t_in, dtype=float)
    t_out = np.asarray(t_out, dtype=float)
    A = np.column_stack([t_in, np.ones_like(t_in), -t_in * t_out]) / t_out[:, None]
    sol, *_ = np.linalg.lstsq(A, np.ones_like(t_in), rcond=None)
    a, b, c = (float(v) for v in sol)
    if not c >= 0.0 or not all(math.isfinite(v) for v in (a, b, c)):
        sol, *_ = np.linalg.lstsq(A[:, :2], np.ones_like(t_in), rcond=None)
        a, b, c = float(sol[0]), float(sol[1]), 0.0
    return (a, b, c)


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
class EdgeBelief:
    """The belief tables of one directed edge (see the module docstring)."""

    start: Pose
    end: Pose
    length: float
    heading: float
    delta_trans: float
    dfactor: float
    steps: tuple[StepBelief, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    trace_coeffs: TraceCoeffs

    @property
    def n_steps(self) -> int:
        return len(self.steps)

    @property
    def n_observed(self) -> int:
        return sum(1 for s in self.steps if s.visible)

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

    def apply_trace(self, tr: float) -> float:
        """The trace-mode approximation of the whole edge."""
        return apply_trace(self.trace_coeffs, tr)


# --------------------------------------------------------------------------- construction


def step_lengths(length: float, delta_trans: float) -> list[float]:
    """The n = max(1, ceil(L / delta_trans - 1e-9)) step lengths of an edge (last one shorter)."""
    if not (delta_trans > 0 and math.isfinite(delta_trans)):
        raise AttachmentError(f"delta_trans: must be > 0, got {delta_trans!r}")
    if not (length >= 0 and math.isfinite(length)):
        raise AttachmentError(f"edge length: must be >= 0, got {length!r}")
    n = max(1, math.ceil(length / delta_trans - 1e-9))
    return [delta_trans] * (n - 1) + [length - (n - 1) * delta_trans]


def edge_controls(start: Sequence[float], end: Sequence[float], delta_trans: float) -> list[tuple[float, float, float]]:
    """The controls (rot1, trans, rot2) of the steps of the edge start -> end."""
    L = math.hypot(end[0] - start[0], end[1] - start[1])
    h = math.atan2(end[1] - start[1], end[0] - start[0]) if L > 0 else float(start[2])
    lengths = step_lengths(L, delta_trans)
    us = [[0.0, t, 0.0] for t in lengths]
    us[0][0] = wrap_angle(h - start[2])
    us[-1][2] = wrap_angle(end[2] - h)
    return [tuple(u) for u in us]  # type: ignore[misc]


def _visible(model: BeliefModel, pose: Pose) -> tuple[int, ...]:
    return visible_landmarks(pose, model.landmarks, model.max_range, model.fov, model.line_of_sight)


def _lft_step(Phi: np.ndarray, F: np.ndarray, R: np.ndarray, W: np.ndarray) -> np.ndarray:
    """[[I,0],[W,I]] [[F, R F^-T],[0, F^-T]] Phi, normalised to a largest entry of 1."""
    Fit = np.linalg.inv(F).T
    step = np.zeros((6, 6))
    step[:3, :3] = F
    step[:3, 3:] = R @ Fit
    step[3:, 3:] = Fit
    step[3:, :3] = W @ F
    step[3:, 3:] += W @ R @ Fit
    out = step @ Phi
    return out / np.abs(out).max()


def _family(model: BeliefModel) -> tuple[np.ndarray, np.ndarray]:
    """The fitting family: traces s and covariances s * Sigma_ref / tr(Sigma_ref), (K, 3, 3)."""
    ref = np.asarray(model.sigma_ref, dtype=float)
    ref = ref / np.trace(ref)
    lo, hi = model.trace_range
    s = np.geomspace(lo, hi, _N_FIT)
    return s, s[:, None, None] * ref[None, :, :]


def _batched_step(S: np.ndarray, F: np.ndarray, R: np.ndarray, W: np.ndarray) -> np.ndarray:
    """((F S F^T + R)^-1 + W)^-1 for a stack S of covariances, as S' (I + W S')^-1."""
    Sp = F @ S @ F.T + R
    if not W.any():
        return Sp
    out = np.linalg.solve(np.eye(3) + Sp @ W, Sp)  # (I + Sp W)^-1 Sp = (Sp^-1 + W)^-1
    return 0.5 * (out + np.swapaxes(out, 1, 2))


def edge_belief(model: BeliefModel, start: Sequence[float], end: Sequence[float], delta_trans: float,
                dfactor: float = 1.0) -> EdgeBelief:
    """All belief tables of the edge start -> end (poses (x, y, theta)) for step length delta_trans."""
    if not (dfactor > 0 and math.isfinite(dfactor)):
        raise AttachmentError(f"dfactor: must be > 0, got {dfactor!r}")
    p0: Pose = (float(start[0]), float(start[1]), float(start[2]))
    p1: Pose = (float(end[0]), float(end[1]), float(end[2]))
    L = math.hypot(p1[0] - p0[0], p1[1] - p0[1])
    h = math.atan2(p1[1] - p0[1], p1[0] - p0[0]) if L > 0 else p0[2]
    Qi = np.linalg.inv(model.Q)
    lms = model.landmarks
    s_fam, fam = _family(model)
    t_in = s_fam
    Phi = np.eye(6)
    raw = []
    pose = p0
    for k, u in enumerate(edge_controls(p0, p1, delta_trans)):
        F = jacobian_F(pose, u)
        R = motion_noise(pose, u, model.noise)
        after = tuple(float(v) for v in motion(pose, u))
        vis = _visible(model, after)  # type: ignore[arg-type]
        Hs = tuple(_readonly(jacobian_H(after, lms[i])) for i in vis)
        W = np.zeros((3, 3))
        for H in Hs:
            W += H.T @ Qi @ H
        W = 0.5 * (W + W.T)
        Phi = _lft_step(Phi, F, R, W)
        fam = _batched_step(fam, F, R, W)
        t_out = np.trace(fam, axis1=1, axis2=2)
        P, r = predict_table(F, R)
        raw.append(StepBelief(
            index=k, length=float(u[1]), u=u, pose_before=pose, pose_after=after,  # type: ignore[arg-type]
            F=_readonly(F), R=_readonly(R), visible=vis, H=Hs, W=_readonly(W), w=rank1_factors(W),
            P=_readonly(P), r=_readonly(r), trace_coeffs=fit_trace(t_in, t_out),
        ))
        t_in = t_out
        pose = after  # type: ignore[assignment]
    return EdgeBelief(
        start=p0, end=p1, length=L, heading=h, delta_trans=float(delta_trans), dfactor=float(dfactor),
        steps=tuple(raw), A=_readonly(Phi[:3, :3]), B=_readonly(Phi[:3, 3:]), C=_readonly(Phi[3:, :3]),
        D=_readonly(Phi[3:, 3:]), trace_coeffs=fit_trace(s_fam, t_in),
    )


class EdgeCache:
    """Edge tables of one model, computed once per (start, end, delta_trans, dfactor).

    An explicit object (no module state): create one per model and reuse it across calls.
    """

    def __init__(self, model: BeliefModel):
        self.model = model
        self._store: dict[tuple, EdgeBelief] = {}

    def __len__(self) -> int:
        return len(self._store)

    def get(self, start: Sequence[float], end: Sequence[float], delta_trans: float,
            dfactor: float = 1.0) -> EdgeBelief:
        key = (tuple(float(v) for v in start), tuple(float(v) for v in end), float(delta_trans), float(dfactor))
        eb = self._store.get(key)
        if eb is None:
            eb = edge_belief(self.model, start, end, delta_trans, dfactor)
            self._store[key] = eb
        return eb


# --------------------------------------------------------------------------- paths


def propagate_path(Sigma0: np.ndarray, edges: Sequence[EdgeBelief], *, steps: bool = False) -> list[np.ndarray]:
    """Exact covariances along a path of edges: [Sigma0, after edge 1, ...] (or after every step)."""
    S = check_covariance(Sigma0, "Sigma0")
    out = [S]
    for eb in edges:
        if steps:
            out.extend(eb.propagate(out[-1]))
        else:
            out.append(eb.apply(out[-1]))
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
