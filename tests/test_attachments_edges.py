"""Edge discretisation and tables: serial definition == vectorised tables, exact edge map, trace mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmpgen.attachments import AttachmentError, BeliefModel, EdgeCache, MotionNoise
from tmpgen.attachments.edges import (
    SYM_INDEX,
    apply_trace,
    edge_belief,
    edge_controls,
    edge_tables,
    fit_trace,
    predict_table,
    propagate_path,
    refit_traces,
    step_lengths,
    sym_mat,
    sym_vec,
    trace_path,
)
from tmpgen.attachments.ekf import kalman_cov_update, predict_cov
from tmpgen.attachments.models import jacobian_F, jacobian_H, motion, motion_noise
from tmpgen.attachments.sensing import visible_landmarks
from attachment_fixtures import SIGMA0  # tests/ is on sys.path (conftest.py)
from attachment_fixtures import corridor_model as _corridor_model

def corridor_model(**kw) -> BeliefModel:
    """The shared corridor model with the trace-fit reference of these tests."""
    return _corridor_model(**{"sigma_ref": tuple(map(tuple, SIGMA0)), "trace_range": (0.011, 0.44), **kw})


PATH = [(0.8, 2.0, 0.0), (3.0, 1.0, 0.0), (6.0, 1.0, 0.0), (9.0, 1.0, 0.0), (12.0, 1.0, 0.3),
        (15.0, 1.0, 0.0), (17.2, 2.0, 0.0)]


def _random_edges(n: int, seed: int) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a = (rng.uniform(0.5, 17.5), rng.uniform(0.3, 3.7), rng.uniform(-math.pi, math.pi))
        b = (a[0] + rng.uniform(-4, 4), a[1] + rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi))
        out.append((a, b))
    return out


# --------------------------------------------------------------------------- discretisation


@pytest.mark.parametrize("L, delta, expect", [
    (2.5, 1.0, [1.0, 1.0, 0.5]),
    (3.0, 1.0, [1.0, 1.0, 1.0]),
    (3.0 + 1e-12, 1.0, [1.0, 1.0, 1.0 + 1e-12]),
    (0.4, 1.0, [0.4]),
    (1.0, 0.5, [0.5, 0.5]),
    (0.0, 1.0, [0.0]),
])
def test_step_lengths(L, delta, expect):
    np.testing.assert_allclose(step_lengths(L, delta), expect)


def test_rotations_on_first_and_last_step():
    """Turn to the edge direction on the first step; the end pose's heading only when aligned."""
    us = edge_controls((0.0, 0.0, 0.5), (3.0, 0.0, -0.25), 1.0)
    assert [u[0] for u in us] == pytest.approx([-0.5, 0.0, 0.0])
    assert [u[2] for u in us] == pytest.approx([0.0, 0.0, 0.0])
    aligned = edge_controls((0.0, 0.0, 0.5), (3.0, 0.0, -0.25), 1.0, align_end=True)
    assert [u[2] for u in aligned] == pytest.approx([0.0, 0.0, -0.25])
    (one,) = edge_controls((0.0, 0.0, 0.5), (0.5, 0.0, -0.25), 1.0, align_end=True)
    assert one == pytest.approx((-0.5, 0.5, -0.25))
    eb = edge_belief(corridor_model(), (0.0, 0.0, 0.5), (3.0, 0.0, -0.25), 1.0)
    assert not eb.aligned and eb.steps[-1].pose_after == pytest.approx((3.0, 0.0, 0.0))
    eb = edge_belief(corridor_model(), (0.0, 0.0, 0.5), (3.0, 0.0, -0.25), 1.0, align_end=True)
    assert eb.aligned and eb.steps[-1].pose_after == pytest.approx((3.0, 0.0, -0.25))
    # rotations wrap: from heading 3 to an edge heading of -3 is a turn of 2 pi - 6
    assert edge_controls((0, 0, 3.0), (math.cos(-3.0), math.sin(-3.0), 0.0), 1.0)[0][0] == pytest.approx(2 * math.pi - 6)


@pytest.mark.parametrize("bad, match", [
    (dict(delta_trans=0.0), r"delta_trans: must be > 0, got 0\.0"),
    (dict(dfactor=-1.0), r"dfactor: must be > 0, got -1\.0"),
])
def test_edge_argument_errors(bad, match):
    args = dict(delta_trans=1.0, dfactor=1.0)
    args.update(bad)
    with pytest.raises(AttachmentError, match=match):
        edge_belief(corridor_model(), (0, 0, 0), (1, 0, 0), **args)


@pytest.mark.parametrize("seed", range(3))
def test_vectorised_tables_equal_serial_definition(seed):
    """Every step of edge_tables equals the per-step definition with the scalar model functions."""
    m = corridor_model()
    pairs = _random_edges(20, seed)
    align = [k % 3 == 0 for k in range(len(pairs))]
    for (a, b), eb, al in zip(pairs, edge_tables(m, pairs, 0.7, 2.0, align_end=align), align):
        pose = a
        us = edge_controls(a, b, 0.7, align_end=al)
        assert eb.n_steps == len(us)
        for st, u in zip(eb.steps, us):
            np.testing.assert_allclose(st.u, u, atol=1e-12)
            np.testing.assert_allclose(st.pose_before[:2], pose[:2], atol=1e-9)
            np.testing.assert_allclose(st.F, jacobian_F(pose, u), atol=1e-9)
            np.testing.assert_allclose(st.R, motion_noise(pose, u, m.noise), atol=1e-12)
            after = motion(pose, u)
            np.testing.assert_allclose(st.pose_after[:2], after[:2], atol=1e-9)
            assert math.cos(st.pose_after[2] - after[2]) == pytest.approx(1.0)
            vis = visible_landmarks(tuple(after), m.landmarks, m.max_range, m.fov, m.line_of_sight)
            assert st.visible == vis
            for H, i in zip(st.H, vis):
                np.testing.assert_allclose(H, jacobian_H(after, m.landmarks[i]), atol=1e-9)
            pose = tuple(after)
        np.testing.assert_allclose(eb.steps[-1].pose_after[:2], b[:2], atol=1e-9)
        end_heading = b[2] if al else math.atan2(b[1] - a[1], b[0] - a[0])
        assert math.cos(eb.steps[-1].pose_after[2] - end_heading) == pytest.approx(1.0)
        assert eb.nominal_time == pytest.approx(eb.length / 2.0)
        assert eb.n_observed == sum(1 for s in eb.steps if s.visible)


def test_tables_are_read_only():
    eb = edge_belief(corridor_model(), PATH[0], PATH[1], 1.0)
    with pytest.raises(ValueError):
        eb.A[0, 0] = 1.0
    with pytest.raises(ValueError):
        eb.steps[0].P[0, 0] = 1.0


# --------------------------------------------------------------------------- covariance-mode tables


def test_predict_table_is_the_predict_on_vec_sigma():
    rng = np.random.default_rng(0)
    F = jacobian_F((1.0, 2.0, 0.4), (0.3, 1.2, 0.0))
    R = motion_noise((1.0, 2.0, 0.4), (0.3, 1.2, 0.0), MotionNoise(0.004, 0.0015, 0.01))
    P, r = predict_table(F, R)
    for _ in range(5):
        A = rng.normal(size=(3, 3))
        S = A @ A.T
        np.testing.assert_allclose(P @ sym_vec(S) + r, sym_vec(predict_cov(S, F, R)), atol=1e-12)
    np.testing.assert_allclose(sym_mat(sym_vec(S)), S)
    assert SYM_INDEX == ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def test_step_rank1_update_equals_joseph_updates_of_visible_landmarks():
    m = corridor_model()
    eb = edge_belief(m, PATH[0], PATH[1], 1.0)
    S = SIGMA0
    for st in eb.steps:
        Sp = st.predict(S)
        joseph = Sp
        for H in st.H:
            joseph = kalman_cov_update(joseph, H, m.Q)
        np.testing.assert_allclose(st.apply(S), joseph, rtol=1e-9, atol=1e-15)
        assert len(st.w) <= 3 and (len(st.w) > 0) == st.observed
        S = joseph
    assert eb.n_observed > 0


@pytest.mark.parametrize("delta", [0.5, 1.0, 2.0, 3.0])
def test_linear_fractional_edge_map_equals_step_by_step(delta):
    m = corridor_model()
    pairs = list(zip(PATH, PATH[1:])) + _random_edges(15, 7)
    rng = np.random.default_rng(1)
    for eb in edge_tables(m, pairs, delta):
        for _ in range(3):
            A = rng.normal(size=(3, 3)) * 0.1
            S = A @ A.T + 1e-4 * np.eye(3)
            steps = eb.propagate(S)[-1]
            lft = eb.apply(S)
            assert np.abs(lft - steps).max() <= 1e-9 * np.abs(steps).max()
        assert np.abs(np.vstack([np.hstack([eb.A, eb.B]), np.hstack([eb.C, eb.D])])).max() == pytest.approx(1.0)


def test_path_propagation_and_trace_behaviour():
    """The trace falls at steps seeing a landmark and grows at steps without one."""
    m = corridor_model()
    ebs = edge_tables(m, list(zip(PATH, PATH[1:])), 1.0)
    S = SIGMA0
    seen = grew = 0
    for eb in ebs:
        for st in eb.steps:
            pred = st.predict(S)
            post = st.apply(S)
            assert np.trace(pred) > np.trace(S)  # driving adds noise (diagonal-ish priors here)
            if st.visible:
                assert np.trace(post) < np.trace(pred)
                seen += 1
            else:
                np.testing.assert_array_equal(post, pred)
                grew += 1
            S = post
    assert seen >= 4 and grew >= 4
    nodes = propagate_path(SIGMA0, ebs)
    steps = propagate_path(SIGMA0, ebs, steps=True)
    assert len(nodes) == len(ebs) + 1 and len(steps) == 1 + sum(e.n_steps for e in ebs)
    np.testing.assert_allclose(nodes[-1], steps[-1], rtol=1e-9)
    np.testing.assert_allclose(nodes[-1], S, rtol=1e-9)


def test_occluded_landmark_is_not_used():
    """Behind the wall y = 2 (x in [4, 8]) a landmark 1.6 m away is not measured."""
    m = corridor_model(landmarks=((6.0, 2.6),))
    below = edge_belief(m, (5.0, 1.0, math.pi / 2), (6.0, 1.0, math.pi / 2), 1.0)
    assert below.steps[0].visible == () and not below.steps[0].W.any()
    np.testing.assert_allclose(below.apply(SIGMA0), below.steps[0].predict(SIGMA0), rtol=1e-12)
    open_sky = corridor_model(landmarks=((6.0, 2.6),), line_of_sight=None)
    seen = edge_belief(open_sky, (5.0, 1.0, math.pi / 2), (6.0, 1.0, math.pi / 2), 1.0)
    assert seen.steps[0].visible == (0,)
    assert np.trace(seen.apply(SIGMA0)) < np.trace(below.apply(SIGMA0))


def test_field_of_view_and_range():
    m = corridor_model(landmarks=((2.0, 0.0), (-2.0, 0.0), (4.0, 0.0)), fov=math.radians(90), line_of_sight=None)
    eb = edge_belief(m, (-0.5, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)
    assert eb.steps[0].visible == (0,)  # behind the robot: out of fov; 4 m: out of range
    assert eb.visible == (0,)


@pytest.mark.parametrize("L", [1.0, 2.0, 4.0])
def test_noise_discretisation_invariance(L):
    """Straight drive from Sigma = 0: along-track and heading variances do not depend on
    delta_trans at all; the lateral variance converges at O(delta_trans)."""
    m = corridor_model(landmarks=())
    zero = np.zeros((3, 3))
    finals = {d: edge_belief(m, (0.0, 0.0, 0.0), (L, 0.0, 0.0), d).propagate(zero)[-1]
              for d in (L, L / 2, L / 4, L / 8, L / 64)}
    for S in finals.values():
        assert S[0, 0] == pytest.approx(0.004 * L)
        assert S[2, 2] == pytest.approx(2 * 0.0015 * L)
    ref = finals[L / 64][1, 1]
    errs = [abs(finals[d][1, 1] - ref) for d in (L / 2, L / 4, L / 8)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.1 * ref


# --------------------------------------------------------------------------- trace mode


def test_fit_trace_recovers_exact_rational_map():
    t = np.geomspace(0.01, 1.0, 20)
    a, b, c = 0.8, 0.01, 3.0
    np.testing.assert_allclose(fit_trace(t, (a * t + b) / (c * t + 1)), (a, b, c), rtol=1e-8)
    # an affine map gives c = 0
    np.testing.assert_allclose(fit_trace(t, 1.2 * t + 0.05), (1.2, 0.05, 0.0), atol=1e-10)
    assert apply_trace((a, b, c), 0.5) == pytest.approx((0.4 + 0.01) / 2.5)


def test_unobserved_edge_trace_fit_is_exact_on_the_reference_family():
    m = corridor_model(landmarks=())
    eb = edge_belief(m, (1.0, 1.0, 0.2), (4.0, 1.5, -0.1), 1.0)
    assert eb.trace_coeffs[2] == 0.0
    for s in (0.02, 0.1, 0.3):
        S = s * SIGMA0 / np.trace(SIGMA0)
        assert eb.apply_trace(s) == pytest.approx(np.trace(eb.apply(S)), rel=1e-9)


def test_observed_edge_trace_fit_is_close_on_its_family():
    m = corridor_model()
    eb = edge_belief(m, PATH[0], PATH[1], 1.0)
    assert eb.n_observed > 0 and eb.trace_coeffs[2] > 0
    for s in (0.011, 0.05, 0.2):
        S = s * SIGMA0 / np.trace(SIGMA0)
        assert eb.apply_trace(s) == pytest.approx(np.trace(eb.apply(S)), rel=0.1)


def test_refit_on_priors_fits_those_priors():
    m = corridor_model()
    ebs = edge_tables(m, list(zip(PATH, PATH[1:])), 1.0)
    nodes = propagate_path(SIGMA0, ebs)
    refit = refit_traces(ebs, [[S] for S in nodes[:-1]], scales=(1.0,))
    for eb, new, S in zip(ebs, refit, nodes):
        assert new.apply_trace(np.trace(S)) == pytest.approx(np.trace(eb.apply(S)), rel=1e-6)
        assert new.A is eb.A and np.shares_memory(new.steps[0].P, eb.steps[0].P)  # only the trace fit changes
        assert new.steps[0].trace_coeffs != eb.steps[0].trace_coeffs
    approx = trace_path(np.trace(SIGMA0), refit)
    np.testing.assert_allclose(approx, [np.trace(S) for S in nodes], rtol=1e-5)
    per_step = trace_path(np.trace(SIGMA0), refit, steps=True)
    assert len(per_step) == 1 + sum(e.n_steps for e in refit)
    assert per_step[-1] == pytest.approx(np.trace(nodes[-1]), rel=1e-3)


def test_refit_argument_errors():
    eb = edge_belief(corridor_model(), PATH[0], PATH[1], 1.0)
    with pytest.raises(AttachmentError, match="1 edges but 2 prior lists"):
        refit_traces([eb], [[SIGMA0], [SIGMA0]])
    with pytest.raises(AttachmentError, match="edge 0 has no prior covariance"):
        refit_traces([eb], [[]])


# --------------------------------------------------------------------------- cache


def test_cache_computes_each_edge_once():
    cache = EdgeCache(corridor_model())
    e1 = cache.get(PATH[0], PATH[1], 1.0)
    assert cache.get(PATH[0], PATH[1], 1.0) is e1
    assert cache.get(PATH[0], PATH[1], 0.5) is not e1
    many = cache.get_many([(PATH[1], PATH[2]), (PATH[0], PATH[1])], 1.0)
    assert many[1] is e1 and len(cache) == 3


def test_tables_are_deterministic():
    pairs = _random_edges(10, 3)
    a = edge_tables(corridor_model(), pairs, 1.0)
    b = edge_tables(corridor_model(), list(reversed(pairs)), 1.0)[::-1]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.A, y.A)
        assert x.trace_coeffs == y.trace_coeffs
        assert [s.trace_coeffs for s in x.steps] == [s.trace_coeffs for s in y.steps]


def test_inv3_matches_numpy():
    from tmpgen.attachments.batch import inv3

    M = np.random.default_rng(0).normal(size=(50, 3, 3)) + 2 * np.eye(3)
    np.testing.assert_allclose(inv3(M), np.linalg.inv(M), rtol=1e-10, atol=1e-12)


def test_checkpoints_are_the_prediction_between_measurements():
    """Checkpoint at s metres into a step = the one-step prediction of a drive of s metres with the
    same turn (an independent edge of length s, no landmark); at the step's end = the step's own
    predict (before its update); the next step starts from the update."""
    from dataclasses import replace as dc_replace

    m = corridor_model()
    blind = dc_replace(m, landmarks=())
    start, end = (1.0, 1.0, 0.4), (4.2, 2.1, 0.0)
    eb = edge_belief(m, start, end, 1.0, align_end=True)
    S0 = np.diag([0.01, 0.02, 0.003])
    poses, covs = eb.checkpoints(S0, 0.3, m.noise)
    per_step = [math.ceil(st.length / 0.3 - 1e-9) for st in eb.steps]
    assert len(poses) == len(covs) == sum(per_step)
    S, k = S0, 0
    for st, n in zip(eb.steps, per_step):
        for j in range(1, n + 1):
            s = st.length if j == n else 0.3 * j
            a = st.pose_before[2] + st.u[0]
            p = (st.pose_before[0] + s * math.cos(a), st.pose_before[1] + s * math.sin(a), a)
            np.testing.assert_allclose(poses[k][:2], p[:2], atol=1e-9)
            one = edge_belief(blind, st.pose_before, p, 10.0)  # one step of s metres, same rot1
            expect = one.steps[0].predict(S)
            if j == n:  # the step's rot2 only adds heading variance
                expect = st.predict(S)
            np.testing.assert_allclose(covs[k][:2, :2], expect[:2, :2], rtol=1e-9, atol=1e-15)
            np.testing.assert_allclose(covs[k], expect, rtol=1e-9, atol=1e-15)
            k += 1
        S = st.apply(S)
    with pytest.raises(AttachmentError, match=r"checkpoint spacing: must be > 0 m, got 0"):
        eb.checkpoints(S0, 0, m.noise)
