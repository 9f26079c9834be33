"""Vectorised (numpy, over all edges and steps at once) construction of the edge tables.

Pure array functions; :mod:`edges` wraps their results in dataclasses.  The maths is documented
in :mod:`edges` and :mod:`models`; the formulas here are the same ones, written for stacks:

* steps are flattened over edges: edge e owns steps ``offsets[e] : offsets[e + 1]``;
* the pose before step k of edge e is p_i + k * delta_trans * (cos h, sin h) with heading
  theta_i for k = 0 and h afterwards (the nominal path), the pose after it is f(pose, u), except
  that the last step ends exactly on the end position (f gives it up to rounding, ~1e-15), facing
  h, or the end pose's heading where the edge is aligned (``align_end``);
* F, V, M, R, H, W, the 6x6 predict tables P, r, the rank-1 factors, the Hamiltonian step
  matrices and their per-edge products, and the trace fits are computed as stacked arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from .errors import AttachmentError
from .models import BeliefModel, control_noise_many, jacobian_H_many, jacobians_many, motion_many, motion_noise_many
from .sensing import GEOM_FOV, position_margin, robust_counts, sensing_geometry, visible
from .sensing import wrap_many as wrap

SYM_I = np.array([0, 0, 0, 1, 1, 2])
SYM_J = np.array([0, 1, 2, 1, 2, 2])


def inv3(M: np.ndarray) -> np.ndarray:
    """Inverses of a stack of 3x3 matrices by the adjugate (faster than LAPACK for 3x3 stacks)."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    out = np.empty_like(M)
    out[..., 0, 0], out[..., 1, 0], out[..., 2, 0] = A, B, C
    out[..., 0, 1], out[..., 1, 1], out[..., 2, 1] = c * h - b * i, a * i - c * g, b * g - a * h
    out[..., 0, 2], out[..., 1, 2], out[..., 2, 2] = b * f - c * e, c * d - a * f, a * e - b * d
    return out / det[..., None, None]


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
    #: robust sensing (``sensing.sensing_geometry``, margin :data:`ROBUST_MARGIN` taken off): each
    #: measurement's geometry row, and whether the tables count it (W sums the counted ones); the
    #: paper's model: None (every measurement counts)
    vis_geom: np.ndarray | None = None  # (V, GEOM_COLUMNS)
    vis_counted: np.ndarray | None = None  # (V,) bool

    def margins(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(m_pos, m_fov, counted)``: the isotropic position margin, the bearing margin and the
        tables' choice; the paper's model (inf, inf, all) where unset."""
        V = len(self.vis_step)
        inf = np.full(V, np.inf)
        if self.vis_geom is None:
            return inf, inf, np.ones(V, dtype=bool) if self.vis_counted is None else self.vis_counted
        return (position_margin(self.vis_geom), self.vis_geom[:, GEOM_FOV],
                np.ones(V, dtype=bool) if self.vis_counted is None else self.vis_counted)


def build_steps(model: BeliefModel, starts: np.ndarray, ends: np.ndarray, delta_trans: float,
                align_end: np.ndarray | None = None) -> StepArrays:
    """Discretise E edges starts[e] -> ends[e] ((E, 3) poses) and compute F, R, H, W per step.

    The move of an edge (see ``edges``): turn from the start pose's heading to the edge direction
    h, drive; only where ``align_end[e]`` (default: nowhere) the last step also turns to the end
    pose's heading, otherwise the edge ends facing h (the end pose's heading is ignored)."""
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
    align = np.zeros(len(n), dtype=bool) if align_end is None else np.asarray(align_end, dtype=bool).reshape(-1)
    if align.shape != n.shape:
        raise AttachmentError(f"align_end: need one flag per edge ({len(n)}), got {align.shape}")
    offsets = np.concatenate([[0], np.cumsum(n)])
    e = np.repeat(np.arange(len(n)), n)
    k = np.arange(offsets[-1]) - offsets[e]
    first, last = k == 0, k == n[e] - 1
    u = np.zeros((len(e), 3))
    u[:, 0] = np.where(first, wrap(h[e] - P0[e, 2]), 0.0)
    u[:, 1] = np.where(last, L[e] - (n[e] - 1) * delta_trans, delta_trans)
    u[:, 2] = np.where(last & align[e], wrap(P1[e, 2] - h[e]), 0.0)
    c, s = np.cos(h[e]), np.sin(h[e])
    before = np.column_stack([P0[e, 0] + k * delta_trans * c, P0[e, 1] + k * delta_trans * s,
                              np.where(first, P0[e, 2], h[e])])
    after = motion_many(before, u)
    el = e[last]  # the last step ends exactly on the end position (f gives it up to rounding)
    after[last] = np.column_stack([P1[el, 0], P1[el, 1], np.where(align[el], wrap(P1[el, 2]), after[last, 2])])
    F, V = jacobians_many(before, u)
    R = motion_noise_many(V, control_noise_many(u, model.noise))
    vis_step, vis_lm = _visibility(model, after)
    H = jacobian_H_many(after[vis_step], model.landmark_array[vis_lm]) if len(vis_step) else np.zeros((0, 2, 3))
    W = information(model, H, vis_step, len(e))
    if model.robust_k is None:
        return StepArrays(L, h, n, offsets, e, u, before, after, F, R, W, vis_step, vis_lm, H)
    geom = sensing_geometry(after[vis_step, :2], model.landmark_array, vis_lm, model.max_range, model.fov,
                            model.occluder_array, after[vis_step, 2], margin=ROBUST_MARGIN)
    return StepArrays(L, h, n, offsets, e, u, before, after, F, R, W, vis_step, vis_lm, H,
                      geom, np.ones(len(vis_step), dtype=bool))


#: Metres taken off every position margin of the robust sensing model (rounding, as the chance
#: constraint's ``DEFAULT_MARGIN``).
ROBUST_MARGIN: float = 1e-3
#: The robust model's choice of the measurements an edge's tables count (:func:`robust_choice`)
#: asks the reference belief to fit its margins at ``CHOICE_INFLATION`` times the confidence: the
#: tables then hold, with the chance rows that guarantee them, for entry beliefs up to about
#: ``CHOICE_INFLATION ** 2`` times the reference covariance (a choice, not a soundness matter).
CHOICE_INFLATION: float = 1.25


def information(model: BeliefModel, H: np.ndarray, vis_step: np.ndarray, steps: int,
                mask: np.ndarray | None = None) -> np.ndarray:
    """``W`` (steps, 3, 3): per step the sum of ``H' Q^-1 H`` over its measurements (``mask``: those)."""
    Qi = np.linalg.inv(model.Q)
    W = np.zeros((steps, 3, 3))
    sel = slice(None) if mask is None else np.asarray(mask, dtype=bool)
    np.add.at(W, vis_step[sel], np.einsum("vai,ab,vbj->vij", H[sel], Qi, H[sel]))
    return 0.5 * (W + np.swapaxes(W, 1, 2))


def _pairs_of(bounds: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The measurement indices of ``steps`` (``bounds``: ``searchsorted(vis_step, arange(S + 1))``)
    and, for each, its position in ``steps``."""
    lo, hi = bounds[steps], bounds[steps + 1]
    c = hi - lo
    owner = np.repeat(np.arange(len(steps)), c)
    first = np.repeat(np.cumsum(c) - c, c)
    return np.repeat(lo, c) + (np.arange(int(c.sum())) - first), owner


def robust_choice(model: BeliefModel, st: StepArrays, refs: np.ndarray,
                  inflation: float = CHOICE_INFLATION) -> StepArrays:
    """``st`` with the measurements its tables count chosen by the robust rule along each edge
    from the reference entry covariance ``refs[e]`` ((E, 3, 3)): step by step, predict, count the
    candidates whose margins hold at ``inflation * robust_k`` (:func:`sensing.robust_counts`),
    update with the counted ones.  The tables (W) then sum the counted measurements only; the
    chance rows (``chance.chance_arrays``, sensing conditions) make them hold for every entry
    belief the rows admit.  The paper's model (``robust_k`` None): ``st`` unchanged."""
    if model.robust_k is None or st.vis_geom is None or not len(st.vis_step):
        return st
    geom = st.vis_geom
    k = float(model.robust_k) * float(inflation)
    Qi = np.linalg.inv(model.Q)
    Y = np.einsum("vai,ab,vbj->vij", st.H, Qi, st.H)
    bounds = np.searchsorted(st.vis_step, np.arange(len(st.edge_of) + 1))
    counted = np.zeros(len(st.vis_step), dtype=bool)
    W = np.zeros_like(st.W)
    S = np.array(refs, dtype=float).reshape(-1, 3, 3).copy()
    for j in range(int(st.n.max(initial=0))):
        es = np.nonzero(st.n > j)[0]
        s = st.offsets[es] + j
        P = st.F[s] @ S[es] @ np.swapaxes(st.F[s], 1, 2) + st.R[s]
        pairs, owner = _pairs_of(bounds, s)
        if len(pairs):
            ok = robust_counts(P[owner], geom[pairs], k)
            counted[pairs[ok]] = True
            Wj = np.zeros((len(s), 3, 3))
            np.add.at(Wj, owner[ok], Y[pairs[ok]])
            W[s] = Wj
            Sn = inv3(inv3(P) + Wj)
        else:
            Sn = P
        S[es] = 0.5 * (Sn + np.swapaxes(Sn, 1, 2))
    W = 0.5 * (W + np.swapaxes(W, 1, 2))
    return replace(st, W=W, vis_counted=counted)


def _visibility(model: BeliefModel, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(step, landmark) pairs measured, sorted: a vectorised range / fov prefilter with a 1e-9
    margin, then the exact predicate ``sensing.visible`` once per distinct (pose, landmark)
    candidate, or ``model.line_of_sight_many`` (vectorised) for the line of sight when given."""
    lms = model.landmark_array
    empty = np.zeros(0, dtype=np.int64)
    if len(lms) == 0 or len(poses) == 0:
        return empty, empty
    dx = lms[None, :, 0] - poses[:, None, 0]
    dy = lms[None, :, 1] - poses[:, None, 1]
    cand = np.hypot(dx, dy) <= model.max_range + 1e-9
    if model.fov < 2.0 * math.pi - 1e-12:
        cand &= np.abs(wrap(np.arctan2(dy, dx) - poses[:, None, 2])) <= model.fov / 2.0 + 1e-9
    steps, ids = np.nonzero(cand)  # row-major: sorted by step, then landmark
    if len(steps) == 0:
        return empty, empty
    rows = np.column_stack([poses[steps], ids.astype(float)])
    uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    u_pose, u_id = uniq[:, :3], uniq[:, 3].astype(np.int64)
    if model.line_of_sight_many is not None:
        keep = np.array([visible(tuple(p), model.landmarks[i], model.max_range, model.fov, None)
                         for p, i in zip(u_pose.tolist(), u_id.tolist())], dtype=bool)
        if np.any(keep):
            k = np.nonzero(keep)[0]
            keep[k] = np.asarray(model.line_of_sight_many(u_pose[k, :2], lms[u_id[k]]), dtype=bool)
    else:
        keep = np.array([visible(tuple(p), model.landmarks[i], model.max_range, model.fov, model.line_of_sight)
                         for p, i in zip(u_pose.tolist(), u_id.tolist())], dtype=bool)
    ok = keep[inverse]
    return steps[ok], ids[ok]


def predict_tables(F: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked (P, r): vec(F Sigma F^T + R) = P vec(Sigma) + r (see ``edges.predict_table``)."""
    Ia, Ja = SYM_I[:, None], SYM_J[:, None]
    A, B = SYM_I[None, :], SYM_J[None, :]
    off = (SYM_I != SYM_J).astype(float)[None, None, :]
    P = F[:, Ia, A] * F[:, Ja, B] + off * F[:, Ia, B] * F[:, Ja, A]
    return P, R[:, SYM_I, SYM_J]


def rank1_stack(W: np.ndarray, rtol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """(w, keep): w[s, :, r] the factors of W[s] by descending eigenvalue, keep[s, r] whether the
    eigenvalue is > rtol * the largest (and > 0); each factor's largest-|.| component positive.
    Only the steps with W != 0 are decomposed."""
    w = np.zeros((len(W), 3, 3))
    keep = np.zeros((len(W), 3), dtype=bool)
    obs = np.nonzero(np.any(W != 0.0, axis=(1, 2)))[0]
    if len(obs) == 0:
        return w, keep
    lam, U = np.linalg.eigh(W[obs])
    lam, U = lam[:, ::-1], U[:, :, ::-1]
    top = lam[:, :1]
    k = (lam > rtol * top) & (top > 0)
    wo = U * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]
    idx = np.argmax(np.abs(wo), axis=1)  # (n, 3)
    sign = np.where(np.take_along_axis(wo, idx[:, None, :], axis=1)[:, 0, :] < 0, -1.0, 1.0)
    w[obs] = wo * sign[:, None, :]
    keep[obs] = k
    return w, keep


def lft_products(st: StepArrays) -> np.ndarray:
    """Per edge the normalised product of the Hamiltonian step matrices, (E, 6, 6).

    Step matrix [[I, 0], [W, I]] [[F, R F^-T], [0, F^-T]] = [[F, R F^-T], [W F, (I + W R) F^-T]].
    F = I + N with N nilpotent (only N[0, 2], N[1, 2] are non-zero, so N^2 = 0), hence
    F^-1 = I - N = 2 I - F.
    """
    S = len(st.edge_of)
    Fit = np.swapaxes(2.0 * np.eye(3) - st.F, 1, 2)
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


_CHUNK = 2048  # edges per chunk of the trace-fit propagation (keeps the working set in cache)


def trace_fits(st: StepArrays, samples: np.ndarray, mask: np.ndarray, *, shared: bool = False,
               node_of_edge: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Fitted (a, b, c) per step (S, 3) and per edge (E, 3).

    ``samples`` (G, K, 3, 3) with ``mask`` (G, K) marking the real ones: the prior covariances an
    edge is fitted on; edge e uses group 0 when ``shared``, group ``node_of_edge[e]`` when given,
    else group e.  Every step maps the samples exactly, Sigma -> (I + Sp W)^-1 Sp with
    Sp = F Sigma F^T + R, and its fit relates the traces before and after it.
    """
    E = len(st.n)
    if shared:
        group = np.zeros(E, dtype=np.int64)
    elif node_of_edge is not None:
        group = np.asarray(node_of_edge, dtype=np.int64)
    else:
        group = np.arange(E)
    K = samples.shape[1]
    t_in_all = np.zeros((len(st.edge_of), K))
    t_out_all = np.zeros_like(t_in_all)
    t_first = np.zeros((E, K))
    t_last = np.zeros((E, K))
    observed = np.any(st.W != 0.0, axis=(1, 2))
    strace = np.trace(samples, axis1=2, axis2=3)
    for c0 in range(0, E, _CHUNK):
        c1 = min(E, c0 + _CHUNK)
        fam = samples[group[c0:c1]]
        t = strace[group[c0:c1]].copy()
        t_first[c0:c1] = t
        n = st.n[c0:c1]
        for k in range(int(n.max())):
            sel = np.nonzero(n > k)[0]
            s = st.offsets[c0 + sel] + k
            F, R = st.F[s][:, None], st.R[s][:, None]
            Sp = F @ fam[sel] @ np.swapaxes(F, 2, 3) + R
            obs = observed[s]
            if np.any(obs):
                Spo = Sp[obs]
                out = inv3(np.eye(3) + Spo @ st.W[s[obs]][:, None]) @ Spo
                Sp[obs] = 0.5 * (out + np.swapaxes(out, 2, 3))
            fam[sel] = Sp
            t_in_all[s] = t[sel]
            t[sel] = np.trace(Sp, axis1=2, axis2=3)
            t_out_all[s] = t[sel]
        t_last[c0:c1] = t
    emask = mask[group]
    return fit_trace_stack(t_in_all, t_out_all, emask[st.edge_of]), fit_trace_stack(t_first, t_last, emask)


def _weighted_lstsq(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Stacked least squares min |A x - y| via column-scaled normal equations (tiny ridge)."""
    scale = np.sqrt(np.einsum("nki,nki->ni", A, A))
    scale = np.where(scale > 0, scale, 1.0)
    As = A / scale[:, None, :]
    G = np.einsum("nki,nkj->nij", As, As) + 1e-13 * np.eye(A.shape[2])
    g = np.einsum("nki,nk->ni", As, y)
    return np.linalg.solve(G, g[..., None])[..., 0] / scale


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
    sol = _weighted_lstsq(A, m)
    bad = ~(sol[:, 2] >= 0) | ~np.all(np.isfinite(sol), axis=1)
    if np.any(bad):
        sol2 = _weighted_lstsq(A[bad][:, :, :2], m[bad])
        sol[bad] = np.column_stack([sol2, np.zeros(len(sol2))])
    return sol


def family(model: BeliefModel, k: int = 12) -> np.ndarray:
    """The reference family s * Sigma_ref / tr(Sigma_ref), s geometric over ``model.trace_range``."""
    ref = np.asarray(model.sigma_ref, dtype=float)
    ref = ref / np.trace(ref)
    lo, hi = model.trace_range
    return np.geomspace(lo, hi, k)[:, None, None] * ref[None, :, :]


def stack_samples(priors: Sequence[Sequence[np.ndarray] | np.ndarray], scales: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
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
