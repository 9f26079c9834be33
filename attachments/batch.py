"""Vectorised (numpy, over all edges and steps at once) construction of the edge tables.

Pure array functions; :mod:`edges` wraps their results in dataclasses.  The maths is documented
in :mod:`edges` and :mod:`models`; the formulas here are the same ones, written for stacks:

* steps are flattened over edges: edge e owns steps ``offsets[e] : offsets[e + 1]``;
* the pose before step k of edge e is p_i + k * delta_trans * (cos h, sin h) with heading
  theta_i for k = 0 and h afterwards (the nominal path), the pose after it is f(pose, u);
* F, V, M, R, H, W, the 6x6 predict tables P, r, the rank-1 factors, the Hamiltonian step
  matrices and their per-edge products, and the trace fits are computed as stacked arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import AttachmentError
from .models import BeliefModel
from .sensing import visible

SYM_I = np.array([0, 0, 0, 1, 1, 2])
SYM_J = np.array([0, 1, 2, 1, 2, 2])


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi] (the convention of ``sensing.wrap_angle``)."""
    return np.pi - np.remainder(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


@dataclass(frozen=True, eq=False)
class StepArrays:
    """Flattened step data of E edges with S steps in total (see the module docstring)."""

    length: np.ndarray  # (E,)
    heading: np.ndarray  # (E,)
    n: np.ndarray  # (E,) steps per edge
    offsets: np.ndarray  # (E + 1,)
    edge_of: np.ndarray  # (S,)
    u: np.ndarray  # (S, 3)
    before: np.ndarray  # (S, 3)
    after: np.ndarray  # (S, 3)
    F: np.ndarray  # (S, 3, 3)
    R: np.ndarray  # (S, 3, 3)
    W: np.ndarray  # (S, 3, 3)
    vis_step: np.ndarray  # (V,) step of each (step, landmark) measurement, sorted
    vis_lm: np.ndarray  # (V,) landmark of each measurement
    H: np.ndarray  # (V, 2, 3)


def build_steps(model: BeliefModel, starts: np.ndarray, ends: np.ndarray, delta_trans: float) -> StepArrays:
    """Discretise E edges starts[e] -> ends[e] ((E, 3) poses) and compute F, R, H, W per step."""
    if not (delta_trans > 0 and math.isfinite(delta_trans)):
        raise AttachmentError(f"delta_trans: must be > 0, got {delta_trans!r}")
    P0 = np.asarray(starts, dtype=float).reshape(-1, 3)
    P1 = np.asarray(ends, dtype=float).reshape(-1, 3)
    if P0.shape != P1.shape or not (np.all(np.isfinite(P0)) and np.all(np.isfinite(P1))):
        raise AttachmentError(f"edges: need matching finite (E, 3) start and end poses, got {P0.shape}, {P1.shape}")
    d = P1[:, :2] - P0[:, :2]
    L = np.hypot(d[:, 0], d[:, 1])
    h = np.where(L > 0, np.arctan2(d[:, 1], d[:, 0]), P0[:, 2])
    n = np.maximum(1, np.ceil(L / delta_trans - 1e-9)).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(n)])
    e = np.repeat(np.arange(len(n)), n)
    k = np.arange(offsets[-1]) - offsets[e]
    first, last = k == 0, k == n[e] - 1
    u = np.zeros((len(e), 3))
    u[:, 0] = np.where(first, wrap(h[e] - P0[e, 2]), 0.0)
    u[:, 1] = np.where(last, L[e] - (n[e] - 1) * delta_trans, delta_trans)
    u[:, 2] = np.where(last, wrap(P1[e, 2] - h[e]), 0.0)
    c, s = np.cos(h[e]), np.sin(h[e])
    before = np.column_stack([P0[e, 0] + k * delta_trans * c, P0[e, 1] + k * delta_trans * s,
                              np.where(first, P0[e, 2], h[e])])
    a = before[:, 2] + u[:, 0]
    ca, sa = np.cos(a), np.sin(a)
    t = u[:, 1]
    after = np.column_stack([before[:, 0] + t * ca, before[:, 1] + t * sa, wrap(a + u[:, 2])])
    F = np.broadcast_to(np.eye(3), (len(e), 3, 3)).copy()
    F[:, 0, 2] = -t * sa
    F[:, 1, 2] = t * ca
    V = np.zeros((len(e), 3, 3))
    V[:, 0, 0], V[:, 0, 1] = -t * sa, ca
    V[:, 1, 0], V[:, 1, 1] = t * ca, sa
    V[:, 2, 0] = V[:, 2, 2] = 1.0
    at = np.abs(t)
    nz = model.noise
    m = np.column_stack([nz.turn * u[:, 0] ** 2 + nz.drift * at, nz.trans_var * at, nz.turn * u[:, 2] ** 2 + nz.drift * at])
    R = np.einsum("sij,sj,skj->sik", V, m, V)
    R = 0.5 * (R + np.swapaxes(R, 1, 2))
    vis_step, vis_lm = _visibility(model, after)
    H = _jac_H(after[vis_step], model.landmark_array[vis_lm]) if len(vis_step) else np.zeros((0, 2, 3))
    Qi = np.linalg.inv(model.Q)
    W = np.zeros((len(e), 3, 3))
    np.add.at(W, vis_step, np.einsum("vai,ab,vbj->vij", H, Qi, H))
    W = 0.5 * (W + np.swapaxes(W, 1, 2))
    return StepArrays(L, h, n, offsets, e, u, before, after, F, R, W, vis_step, vis_lm, H)


def _visibility(model: BeliefModel, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(step, landmark) pairs measured, via a vectorised range / fov prefilter with a margin and
    then ``sensing.visible`` (the one definition, with line of sight) on the candidates."""
    lms = model.landmark_array
    if len(lms) == 0 or len(poses) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    dx = lms[None, :, 0] - poses[:, None, 0]
    dy = lms[None, :, 1] - poses[:, None, 1]
    cand = np.hypot(dx, dy) <= model.max_range + 1e-9
    if model.fov < 2.0 * math.pi - 1e-12:
        cand &= np.abs(wrap(np.arctan2(dy, dx) - poses[:, None, 2])) <= model.fov / 2.0 + 1e-9
    steps, ids = np.nonzero(cand)  # row-major: sorted by step, then landmark
    keep = np.array([visible(tuple(poses[s]), model.landmarks[i], model.max_range, model.fov, model.line_of_sight)
                     for s, i in zip(steps.tolist(), ids.tolist())], dtype=bool)
    return steps[keep] if len(keep) else steps, ids[keep] if len(keep) else ids


def _jac_H(x: np.ndarray, lm: np.ndarray) -> np.ndarray:
    """Stacked H = dh/dx (see ``models.jacobian_H``)."""
    dx, dy = lm[:, 0] - x[:, 0], lm[:, 1] - x[:, 1]
    q = dx * dx + dy * dy
    if np.any(q <= 1e-18):
        i = int(np.argmax(q <= 1e-18))
        raise AttachmentError(f"jacobian_H: pose {tuple(x[i])} is on landmark {tuple(lm[i])} (range 0)")
    r = np.sqrt(q)
    H = np.zeros((len(q), 2, 3))
    H[:, 0, 0], H[:, 0, 1] = -dx / r, -dy / r
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = dy / q, -dx / q, -1.0
    return H


def predict_tables(F: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked (P, r): vec(F Sigma F^T + R) = P vec(Sigma) + r (see ``edges.predict_table``)."""
    Ia, Ja = SYM_I[:, None], SYM_J[:, None]
    A, B = SYM_I[None, :], SYM_J[None, :]
    off = (SYM_I != SYM_J).astype(float)[None, None, :]
    P = F[:, Ia, A] * F[:, Ja, B] + off * F[:, Ia, B] * F[:, Ja, A]
    return P, R[:, SYM_I, SYM_J]


def rank1_stack(W: np.ndarray, rtol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """(w, keep): w[s, :, r] the factors of W[s] by descending eigenvalue, keep[s, r] whether the
    eigenvalue is > rtol * the largest (and > 0); each factor's largest-|.| component positive."""
    lam, U = np.linalg.eigh(W)
    lam, U = lam[:, ::-1], U[:, :, ::-1]
    top = lam[:, :1]
    keep = (lam > rtol * top) & (top > 0)
    w = U * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]
    idx = np.argmax(np.abs(w), axis=1)  # (S, 3)
    sign = np.where(np.take_along_axis(w, idx[:, None, :], axis=1)[:, 0, :] < 0, -1.0, 1.0)
    return w * sign[:, None, :], keep


def lft_products(st: StepArrays) -> np.ndarray:
    """Per edge the normalised product of the Hamiltonian step matrices, (E, 6, 6).

    Step matrix [[I, 0], [W, I]] [[F, R F^-T], [0, F^-T]] = [[F, R F^-T], [W F, (I + W R) F^-T]].
    """
    S = len(st.edge_of)
    Fit = np.swapaxes(np.linalg.inv(st.F), 1, 2)
    G = np.zeros((S, 6, 6))
    G[:, :3, :3] = st.F
    G[:, :3, 3:] = st.R @ Fit
    G[:, 3:, :3] = st.W @ st.F
    G[:, 3:, 3:] = (np.eye(3) + st.W @ st.R) @ Fit
    E = len(st.n)
    Phi = np.broadcast_to(np.eye(6), (E, 6, 6)).copy()
    for k in range(int(st.n.max()) if E else 0):
        sel = np.nonzero(st.n > k)[0]
        prod = G[st.offsets[sel] + k] @ Phi[sel]
        Phi[sel] = prod / np.abs(prod).max(axis=(1, 2))[:, None, None]
    return Phi


def trace_fits(st: StepArrays, samples: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fitted (a, b, c) per step (S, 3) and per edge (E, 3).

    ``samples`` (E, K, 3, 3): the prior covariances each edge is fitted on (``mask`` (E, K) marks
    the real ones); every step maps the samples exactly, Sigma -> (I + Sp W)^-1 Sp with
    Sp = F Sigma F^T + R, and its fit relates the traces before and after it.
    """
    fam = np.array(samples, dtype=float)
    t0 = np.trace(fam, axis1=2, axis2=3)
    t_in_all = np.zeros((len(st.edge_of), fam.shape[1]))
    t_out_all = np.zeros_like(t_in_all)
    t = t0.copy()
    for k in range(int(st.n.max()) if len(st.n) else 0):
        sel = np.nonzero(st.n > k)[0]
        s = st.offsets[sel] + k
        F, R, W = st.F[s][:, None], st.R[s][:, None], st.W[s][:, None]
        Sp = F @ fam[sel] @ np.swapaxes(F, 2, 3) + R
        out = np.linalg.solve(np.eye(3) + Sp @ W, Sp)
        fam[sel] = 0.5 * (out + np.swapaxes(out, 2, 3))
        t_in_all[s] = t[sel]
        t[sel] = np.trace(fam[sel], axis1=2, axis2=3)
        t_out_all[s] = t[sel]
    return fit_trace_stack(t_in_all, t_out_all, mask[st.edge_of]), fit_trace_stack(t0, t, mask)


def fit_trace_stack(t_in: np.ndarray, t_out: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Stacked (a, b, c) minimising sum_k m_k ((a t + b - c t t' - t') / t')^2, c >= 0 (else refit
    with c = 0); t_in, t_out (N, K), mask (N, K) of 0/1 weights."""
    t_in = np.asarray(t_in, dtype=float)
    t_out = np.asarray(t_out, dtype=float)
    m = np.ones_like(t_in) if mask is None else np.asarray(mask, dtype=float)
    if np.any((t_out <= 0) & (m > 0)):
        raise AttachmentError("fit_trace: traces after the map must be > 0")
    tt = np.where(m > 0, t_out, 1.0)
    A = np.stack([t_in / tt, 1.0 / tt, -t_in], axis=2) * m[..., None]
    y = m
    sol = (np.linalg.pinv(A) @ y[..., None])[..., 0]
    bad = ~(sol[:, 2] >= 0) | ~np.all(np.isfinite(sol), axis=1)
    if np.any(bad):
        sol2 = (np.linalg.pinv(A[bad][:, :, :2]) @ y[bad][..., None])[..., 0]
        sol[bad] = np.column_stack([sol2, np.zeros(len(sol2))])
    return sol


def family(model: BeliefModel, k: int = 25) -> np.ndarray:
    """The reference family s * Sigma_ref / tr(Sigma_ref), s geometric over ``model.trace_range``."""
    ref = np.asarray(model.sigma_ref, dtype=float)
    ref = ref / np.trace(ref)
    lo, hi = model.trace_range
    return np.geomspace(lo, hi, k)[:, None, None] * ref[None, :, :]


def stack_samples(priors: Sequence[Sequence[np.ndarray]], scales: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Pad per-edge prior lists (each scaled by every ``scales``) to (E, K, 3, 3) plus a mask."""
    K = max(len(p) for p in priors) * len(scales)
    out = np.broadcast_to(np.eye(3), (len(priors), K, 3, 3)).copy()
    mask = np.zeros((len(priors), K))
    for e, ps in enumerate(priors):
        if len(ps) == 0:
            raise AttachmentError(f"refit_traces: edge {e} has no prior covariance")
        arr = np.asarray(ps, dtype=float)
        scaled = (np.asarray(scales, dtype=float)[:, None, None, None] * arr[None]).reshape(-1, 3, 3)
        out[e, : len(scaled)] = scaled
        mask[e, : len(scaled)] = 1.0
    return out, mask
