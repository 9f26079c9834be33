"""The collision chance constraint (attachments.chance): tangent bound, oracle, merging, API."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tmpgen.attachments import AttachmentError
from tmpgen.attachments.chance import (
    chance_arrays,
    chance_tables,
    k_from_probability,
    probability_from_k,
    step_covariances,
    tangent_bound,
)
from tmpgen.attachments.edges import edge_tables, sym_vec
from attachment_fixtures import SIGMA0, corridor_model

# A corridor 20 x 4 m: outer walls and the inner wall x 4..8 at y 2 (0.2 m thick)
OUTER = [(0.0, 0.0), (20.0, 0.0), (20.0, 4.0), (0.0, 4.0)]
INNER = [(4.0, 1.9), (8.0, 1.9), (8.0, 2.1), (4.0, 2.1)]
RADIUS = 0.2


def _segments() -> np.ndarray:
    rings = [OUTER + OUTER[:1], INNER + INNER[:1]]
    return np.concatenate([np.stack([np.asarray(r[:-1]), np.asarray(r[1:])], axis=1) for r in rings])


def _safe():
    free = shapely.Polygon(OUTER).difference(shapely.Polygon(INNER))
    return free.buffer(-RADIUS, quad_segs=16)


EDGES = [((0.8, 1.0, 0.0), (3.5, 1.0, 0.0)), ((3.5, 1.0, 0.0), (8.5, 1.0, 0.0)), ((8.5, 1.0, 0.0), (11.0, 3.0, 1.0)),
         ((11.0, 2.0, 0.0), (15.0, 2.2, 0.0)), ((1.0, 3.0, 0.0), (3.0, 1.0, -1.0)), ((15.0, 1.0, 3.0), (12.0, 1.2, 3.0))]


def _random_psd(rng: np.random.Generator) -> np.ndarray:
    A = rng.normal(size=(3, 3)) * rng.uniform(0.005, 0.5, size=3)
    return A @ A.T + 1e-8 * np.eye(3)


@pytest.fixture(scope="module")
def tables():
    ebs = edge_tables(corridor_model(), EDGES, 0.25)
    return {(i, i + 1): eb for i, eb in enumerate(ebs)}


def test_probability_and_k_round_trip():
    assert k_from_probability(probability_from_k(3.0)) == pytest.approx(3.0, rel=1e-12)
    assert probability_from_k(3.0) == pytest.approx(1 - math.exp(-4.5))
    with pytest.raises(AttachmentError, match="probability: must be in"):
        k_from_probability(1.0)


def test_tangent_is_an_upper_bound_and_matches_finite_differences(tables):
    rng = np.random.default_rng(1)
    for eb in tables.values():
        F = np.stack([s.F for s in eb.steps])
        R = np.stack([s.R for s in eb.steps])
        W = np.stack([s.W for s in eb.steps])
        ref = _random_psd(rng)
        # Loewner upper bound at random covariances (small ones, large ones)
        for _ in range(20):
            S = _random_psd(rng) * rng.choice([0.01, 1.0, 30.0])
            exact = np.stack(eb.propagate(S))
            bound = tangent_bound(F, R, W, ref, S)
            lam = np.linalg.eigvalsh(bound - exact)
            assert lam.min() >= -1e-9 * max(1.0, np.abs(exact).max())
        # the tangent is the derivative: finite differences
        D = _random_psd(rng) - _random_psd(rng)
        h = 1e-6
        Sp, _ = step_covariances(F, R, W, ref + h * D)
        Sm, _ = step_covariances(F, R, W, ref - h * D)
        _, Phi = step_covariances(F, R, W, ref)
        fd = (Sp - Sm) / (2 * h)
        np.testing.assert_allclose(Phi @ D @ np.swapaxes(Phi, 1, 2), fd, rtol=1e-5, atol=1e-8)


def test_step_covariances_equal_the_ekf(tables):
    for eb in tables.values():
        S, _ = step_covariances(np.stack([s.F for s in eb.steps]), np.stack([s.R for s in eb.steps]),
                                np.stack([s.W for s in eb.steps]), SIGMA0)
        np.testing.assert_allclose(S, np.stack(eb.propagate(SIGMA0)), rtol=1e-9, atol=1e-12)


NOISE = corridor_model().noise
NOISE3 = (NOISE.trans_var, NOISE.drift, NOISE.turn)


def test_checkpoints_are_the_validators(tables):
    from tmpgen.attachments.chance import checkpoint_arrays

    for eb in tables.values():
        st = eb._batch.arrays
        sl = slice(eb._offset, eb._offset + eb.n_steps)
        step, F, R, xy = checkpoint_arrays(st.u[sl], st.before[sl], st.after[sl], st.R[sl], NOISE3, 0.05)
        poses, covs = eb.checkpoints(SIGMA0, 0.05, NOISE)
        np.testing.assert_allclose(xy, poses[:, :2], atol=1e-12)
        entry = [SIGMA0] + eb.propagate(SIGMA0)[:-1]
        mine = np.stack([F[c] @ entry[step[c]] @ F[c].T + R[c] for c in range(len(step))])
        np.testing.assert_allclose(mine, covs, rtol=1e-10, atol=1e-14)


@pytest.mark.slow
@pytest.mark.parametrize("k_sigma", [1.0, 3.0])
def test_oracle_constraint_implies_every_ellipse_inside_the_safe_space(tables, k_sigma):
    """Random entry covariances scaled onto the constraint's boundary (the worst case): the
    planning model's k-sigma ellipse at every checkpoint of the validator (every 5 cm, the
    prediction between measurements) lies in the safe space (the validator's test)."""
    from tmpgen.scenario.geometry import ellipse_polygon

    rng = np.random.default_rng(7)
    refs = {i: SIGMA0 * s for i, s in enumerate([1, 3, 0.3, 10, 1, 2])}
    ch = chance_tables(tables, refs, _segments(), radius=RADIUS, k_sigma=k_sigma, noise=NOISE3)
    safe = _safe()
    checked = 0
    for key, eb in tables.items():
        c = ch[key]
        assert not c.blocked
        assert 1 <= len(c.rows) <= 12
        for _ in range(12):
            S = _random_psd(rng)
            S = S / (c.value(S) * (1 + 1e-12))
            assert c.allows(S) and c.value(S) == pytest.approx(1.0)
            poses, covs = eb.checkpoints(S, 0.05, NOISE)
            polys = [ellipse_polygon(p[:2], C[:2, :2], k_sigma) for p, C in zip(poses, covs)]
            assert shapely.covers(safe, np.array(polys, dtype=object)).all()
            checked += 1
            # the trace bound implies the rows
            t = np.trace(S)
            assert c.allows(S * min(1.0, c.trace_bound / t))
    assert checked == 12 * len(tables)


def test_the_constraint_is_not_vacuous(tables):
    """Some entry covariance fails it, and a small one passes it (tangent at a small reference)."""
    ch = chance_tables(tables, {i: SIGMA0 for i in range(6)}, _segments(), radius=RADIUS)
    for c in ch.edges.values():
        assert c.allows(SIGMA0 * 0.1)
        assert not c.allows(np.eye(3))


def test_blocked_edge_near_a_wall():
    """An edge 0.25 m from a wall with a 0.2 m robot cannot carry a 3-sigma ellipse of any belief
    after its motion noise: blocked, no rows, trace bound 0; allows nothing."""
    eb = edge_tables(corridor_model(landmarks=()), [((1.0, 0.45, 0.0), (9.0, 0.45, 0.0))], 0.5)[0]
    ch = chance_tables({(0, 1): eb}, {0: SIGMA0}, _segments(), radius=RADIUS)
    c = ch[(0, 1)]
    assert c.blocked and c.rows.shape == (0, 6) and c.trace_bound == 0.0
    assert not c.allows(np.zeros((3, 3)))
    assert ch.blocked == ((0, 1),)


def test_rows_are_psd_and_readonly(tables):
    ch = chance_tables(tables, {i: SIGMA0 for i in range(6)}, _segments(), radius=RADIUS)
    for c in ch.edges.values():
        with pytest.raises(ValueError):
            c.rows[0, 0] = 1.0
        for r in c.rows:
            G = np.array([[r[0], r[1] / 2, r[2] / 2], [r[1] / 2, r[3], r[4] / 2], [r[2] / 2, r[4] / 2, r[5]]])
            assert np.linalg.eigvalsh(G).min() >= -1e-12 * np.abs(G).max()
        assert c.allows_many(np.stack([SIGMA0 * 0.1, np.eye(3)])).tolist() == [True, False]
        assert c.value(SIGMA0) == pytest.approx(float(np.max(c.rows @ sym_vec(SIGMA0))))


def test_deterministic(tables):
    a = chance_tables(tables, {i: SIGMA0 for i in range(6)}, _segments(), radius=RADIUS)
    b = chance_tables(tables, {i: SIGMA0 for i in range(6)}, _segments(), radius=RADIUS)
    for k in a.edges:
        assert a[k].rows.tobytes() == b[k].rows.tobytes()


@pytest.mark.parametrize("kw, match", [
    ({"k_sigma": 0.0}, "k_sigma: must be > 0"),
    ({"near": 0.1}, "near: must exceed radius"),
    ({"bins": 0}, "bins: must be >= 1"),
])
def test_bad_parameters(kw, match):
    z = np.zeros((1, 3, 3))
    with pytest.raises(AttachmentError, match=match):
        chance_arrays(z, z, z, np.zeros((1, 3)), np.array([0, 1]), z, _segments(), radius=RADIUS, **kw)


def test_missing_reference(tables):
    with pytest.raises(AttachmentError, match="no reference covariance for node 0"):
        chance_tables(tables, {}, _segments(), radius=RADIUS)


# An open hall 20 x 12 m: from its middle lane every wall is beyond the default 2 m
HALL = [(0.0, 0.0), (20.0, 0.0), (20.0, 12.0), (0.0, 12.0)]


def _hall_segments() -> np.ndarray:
    ring = np.asarray(HALL + HALL[:1])
    return np.stack([ring[:-1], ring[1:]], axis=1)


@pytest.mark.parametrize("k_sigma", [1.0, 3.0])
def test_far_walls_are_bounded_at_their_own_distance(k_sigma):
    """Walls 5-6 m away: the far-wall trace bound uses their distance (module docstring, point 2),
    so a belief whose 3-sigma ellipses clear them by metres passes (a fixed 2 m would have bounded
    tr(P) by (1.8 / 3)^2 = 0.36 and refused it), and beliefs on the constraint's boundary still
    keep every validator ellipse inside the safe space (the oracle)."""
    from tmpgen.scenario.geometry import ellipse_polygon

    eb = edge_tables(corridor_model(landmarks=()), [((5.0, 6.0, 0.0), (11.0, 6.0, 0.0))], 0.25)[0]
    ch = chance_tables({(0, 1): eb}, {0: SIGMA0}, _hall_segments(), radius=RADIUS, k_sigma=k_sigma, noise=NOISE3)
    c = ch[(0, 1)]
    assert not c.blocked and c.clearance == pytest.approx(5.0 - RADIUS - 1e-3, abs=0.05)  # first checkpoint 5 cm in
    wide = np.diag([0.3, 0.3, 1e-4])  # 3 sigma = 1.6 m at the entry, 5 m to the nearest wall
    assert c.allows(wide)
    safe = shapely.Polygon(HALL).buffer(-RADIUS, quad_segs=16)
    rng = np.random.default_rng(3)
    for _ in range(12):
        S = _random_psd(rng)
        S = S / (c.value(S) * (1 + 1e-12))
        poses, covs = eb.checkpoints(S, 0.05, NOISE)
        polys = [ellipse_polygon(p[:2], C[:2, :2], k_sigma) for p, C in zip(poses, covs)]
        assert shapely.covers(safe, np.array(polys, dtype=object)).all()


def _groups(rng: np.random.Generator, rank: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random merge groups of 1-30 members ``G = V'V`` (rank 1: ``V``'s second row zero), each with a
    random reference covariance: ``(V, inv, ref)`` as ``_merge`` takes them (members shuffled)."""
    sizes = rng.integers(1, 31, size=40)
    inv = np.repeat(np.arange(len(sizes)), sizes)
    V = rng.normal(size=(len(inv), 2, 3)) * rng.uniform(0.1, 10.0, size=(len(inv), 1, 3))
    if rank == 1:
        V[:, 1] = 0.0
    ref = np.stack([_random_psd(rng) for _ in sizes])
    perm = rng.permutation(len(inv))
    return V[perm], inv[perm], ref


@pytest.mark.parametrize("degenerate", [False, True])
@pytest.mark.parametrize("rank", [1, 2])
def test_merged_row_dominates_every_member(rank, degenerate):
    """The merge's soundness (module docstring, point 4): each group's row ``alpha B`` is above
    every member in the Loewner order, so ``row . Sigma <= 1`` implies each member's condition --
    also when the references are (nearly) singular, where a cover may not factor and the other
    candidates stand in."""
    from tmpgen.attachments.chance import _merge

    V, inv, ref = _groups(np.random.default_rng(rank), rank)
    if degenerate:
        ref = np.stack([np.diag([1.0, 10.0 ** -(4 * (k % 5)), 0.0]) for k in range(len(ref))])
    Gm = _merge(V, inv, ref)
    G = np.swapaxes(V, 1, 2) @ V
    gap = np.linalg.eigvalsh(Gm[inv] - G)[:, 0]
    assert (gap >= -1e-12 * np.linalg.eigvalsh(G)[:, -1]).all()


def test_merged_row_is_near_the_smallest_cover():
    """The cover candidate against the oracle of weak duality: for rank-1 members and any weights
    ``mu`` in the simplex, ``(tr (sum mu_i H_i)^(1/2))^2 <= min {tr Y : Y >= H_i}`` (``H_i`` in the
    reference's coordinates).  The dual, climbed independently here by Frank-Wolfe for 2 000 steps,
    bounds the merged row's value at the reference from below: the row is never below it (or the
    merge would not dominate) and within 4 % of it in every group (the plain candidates alone,
    ``sum G_i`` and ``G_top`` with ridges, were up to 2.4x it in this sample)."""
    from tmpgen.attachments.chance import _merge

    V, inv, ref = _groups(np.random.default_rng(7), 1)
    val = np.einsum("kij,kji->k", _merge(V, inv, ref), ref)
    for k in range(len(ref)):
        L = np.linalg.cholesky(ref[k])
        h = V[inv == k, 0] @ L  # H_i = h_i h_i'
        mu = np.full(len(h), 1.0 / len(h))
        for t in range(2000):
            w, U = np.linalg.eigh((h.T * mu) @ h)
            Mih = (U / np.sqrt(np.maximum(w, 1e-300))) @ U.T  # M^-1/2: the gradient of tr M^1/2 is M^-1/2 / 2
            i = int(np.argmax(np.einsum("ni,ij,nj->n", h, Mih, h)))
            mu *= 1.0 - 2.0 / (t + 3)
            mu[i] += 2.0 / (t + 3)
        w = np.linalg.eigvalsh((h.T * mu) @ h)
        lower = float(np.sum(np.sqrt(np.maximum(w, 0.0)))) ** 2
        assert lower * (1 - 1e-9) <= val[k] <= 1.04 * lower, k


def _merge_one_group(V: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray, float, float]:
    """The merge of one group written out plainly, member by member (the oracle of the batched
    ``_merge``; module docstring, point 4): the candidates ``sum G_i`` and ``G_top`` with every ridge,
    the covers after the weight updates of ``_COVER_SNAPSHOTS``, each scaled by
    ``alpha = max_i lambda_max(B^-1 G_i)`` (a 3 x 3 eigensolver per member) and the rounding
    allowance; returns the kept row's value at ``ref``, the row, the runner-up's relative gap and
    the kept candidate's condition bound (``cond``)."""
    from tmpgen.attachments import chance as ch

    G = [v.T @ v for v in V]
    top = G[int(np.argmax([np.trace(g @ ref) for g in G]))]
    cands = [(b + (rho * np.trace(b) + 1e-300) * np.eye(3), False) for b in (sum(G), top) for rho in ch._RIDGES]
    L = np.linalg.cholesky(ref + (1e-12 * np.trace(ref) if np.trace(ref) > 0 else 1.0) * np.eye(3))
    Linv = np.linalg.inv(L)
    Vt = [v @ L for v in V]
    mu = np.full(len(V), 1.0 / len(V))
    covers = []
    for it in range(1, max(ch._COVER_SNAPSHOTS) + 1):
        w, U = np.linalg.eigh(sum(m * (vt.T @ vt) for m, vt in zip(mu, Vt)))
        w = np.maximum(w, 1e-12 * max(w[-1], 1e-300))
        Y = U @ np.diag(np.sqrt(w)) @ U.T
        if it in ch._COVER_SNAPSHOTS:
            covers.append(Y)
        Yi = np.linalg.inv(Y)
        lam = np.array([np.linalg.eigvalsh(vt @ Yi @ vt.T)[-1] for vt in Vt])
        if lam.max() <= (1.0 + ch._COVER_TOL) * float(mu @ lam):
            break
        mu = mu * lam ** 2
        mu = mu / mu.sum()
    covers += [Y] * (len(ch._COVER_SNAPSHOTS) - len(covers))
    for Yc in covers:
        B = Linv.T @ (Yc + ch._COVER_RIDGE * np.trace(Yc) * np.eye(3)) @ Linv
        cands.append((0.5 * (B + B.T), True))
    vals = []
    for B, optional in cands:
        try:
            Li = np.linalg.inv(np.linalg.cholesky(B))
        except np.linalg.LinAlgError:
            if optional:
                continue
            raise
        Bi = Li.T @ Li
        cond = np.linalg.norm(B) * np.sum(Li * Li)
        alpha = max(np.linalg.eigvalsh(v @ Bi @ v.T)[-1] for v in V) * (1.0 + 1e-12 + ch._ROUNDING * cond)
        vals.append((float(np.trace(alpha * B @ ref)), alpha * B, float(cond)))
    vals.sort(key=lambda x: x[0])
    gap = (vals[1][0] - vals[0][0]) / vals[0][0] if len(vals) > 1 else np.inf
    return vals[0][0], vals[0][1], gap, vals[0][2]


_member = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
#: Relative agreement of a merged row's matrix between the batched and the plain merge (see the test).
ROW_REL = 1e-6


@settings(max_examples=60, deadline=None)
@given(groups=st.lists(st.tuples(hnp.arrays(float, st.tuples(st.integers(1, 10), st.just(2), st.just(3)), elements=_member),
                                 hnp.arrays(float, (3, 3), elements=_member), st.booleans()),
                       min_size=1, max_size=6),
       seed=st.integers(0, 2 ** 16))
def test_batched_merge_equals_the_plain_one(groups, seed):
    """The batched merge (members of all groups at once, shuffled, by ``bincount``, ``reduceat``
    and the precomputed quadratic monomials) against :func:`_merge_one_group`, group by group, on
    Hypothesis' inputs (rank-1 and rank-2 members, any reference).  Tolerance: both compute
    ``alpha`` to the rounding of ``B``'s factor, ``eps cond`` relative, and both add
    ``1e-12 + 64 eps cond`` for it (module docstring, point 4), so they agree within
    ``1e-9 + 2 * 64 eps cond``: the row's value at the reference, and the row itself (against its
    largest entry, 100x that) unless two candidates are within 1e-6 of each other (then either is
    the merge's choice)."""
    from tmpgen.attachments.chance import _ROUNDING
    from tmpgen.attachments.chance import _merge

    Vs, refs = [], []
    for V, A, rank1 in groups:
        V = V.copy()
        if rank1:
            V[:, 1] = 0.0
        assume(np.all(np.linalg.norm(V.reshape(len(V), -1), axis=1) > 1e-2))
        Vs.append(V)
        refs.append(A @ A.T + 1e-3 * np.eye(3))
    inv = np.concatenate([np.full(len(V), k) for k, V in enumerate(Vs)])
    V = np.concatenate(Vs)
    perm = np.random.default_rng(seed).permutation(len(inv))
    ref = np.stack(refs)
    Gm = _merge(V[perm], inv[perm], ref)
    for k, (Vk, r) in enumerate(zip(Vs, refs)):
        val, row, gap, cond = _merge_one_group(Vk, r)
        tol = 1e-9 + 2 * _ROUNDING * cond
        assert abs(np.trace(Gm[k] @ r) - val) <= tol * val, k
        if gap > 1e-6:  # the cover's multiplicative updates sum the members in another (shuffled) order:
            # its matrix agrees to ~1e-7 relative where the update is ill-conditioned (Hypothesis found
            # 1.6e-7), while the row's value at the reference, the number the planner uses, agrees to tol
            assert np.abs(Gm[k] - row).max() <= max(100 * tol, ROW_REL) * np.abs(row).max(), k
