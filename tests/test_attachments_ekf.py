"""EKF predict / update: hand-computed cases, Joseph form, rank-1 (Sherman-Morrison) equivalence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmpgen.attachments import AttachmentError, MotionNoise
from tmpgen.attachments.edges import rank1_factors
from tmpgen.attachments.ekf import (
    check_covariance,
    check_covariances,
    kalman_cov_update,
    predict,
    rank1_update,
    update,
    update_all,
    update_nominal,
)
from tmpgen.attachments.models import jacobian_H, measure


def _random_spd(rng: np.random.Generator, scale: float = 0.1) -> np.ndarray:
    A = rng.normal(size=(3, 3)) * scale
    return A @ A.T + 1e-3 * np.eye(3)


def test_predict_hand_computed():
    """x = 0, u = (0, 1, 0): F = [[1,0,0],[0,1,1],[0,0,1]], R = [[tv,0,0],[0,d,d],[0,d,2d]]."""
    tv, d = 0.004, 0.0015
    a, b, c = 0.01, 0.02, 0.003
    mu, S = predict((0.0, 0.0, 0.0), np.diag([a, b, c]), (0.0, 1.0, 0.0), MotionNoise(tv, d, 0.5))
    np.testing.assert_allclose(mu, [1.0, 0.0, 0.0])
    expect = np.array([[a + tv, 0, 0], [0, b + c + d, c + d], [0, c + d, c + 2 * d]])
    np.testing.assert_allclose(S, expect, atol=1e-15)


def test_update_hand_computed():
    """Pose 0, landmark (2, 0), Sigma = I, Q = diag(1, 0.75): S = 2 I, K = H^T / 2."""
    Q = np.diag([1.0, 0.75])
    mu, S = update((0.0, 0.0, 0.0), np.eye(3), (2.1, 0.05), (2.0, 0.0), Q)
    np.testing.assert_allclose(mu, [-0.05, -0.0125, -0.025], atol=1e-15)
    np.testing.assert_allclose(S, [[0.5, 0, 0], [0, 0.875, -0.25], [0, -0.25, 0.5]], atol=1e-15)


def test_bearing_innovation_is_wrapped():
    """A measured bearing of -pi + 0.01 for a predicted pi - 0.01 is an innovation of +0.02."""
    Q = np.diag([0.01, 0.01])
    mu = (0.0, 0.0, 0.0)
    lm = (-2.0, 0.0 + 2.0 * math.tan(0.01))  # bearing ~ pi - 0.01
    z_pred = measure(mu, lm)
    z = np.array([z_pred[0], z_pred[1] + 0.02 - 2 * math.pi])
    m1, _ = update(mu, np.eye(3) * 0.01, z, lm, Q)
    m2, _ = update(mu, np.eye(3) * 0.01, np.array([z_pred[0], z_pred[1] + 0.02]), lm, Q)
    np.testing.assert_allclose(m1, m2, atol=1e-12)
    assert abs(m1[2]) < 0.02  # a small correction, not a 2 pi jump


@pytest.mark.parametrize("seed", range(5))
def test_joseph_equals_standard_form_and_stays_spd(seed):
    rng = np.random.default_rng(seed)
    S = _random_spd(rng)
    x = rng.uniform(-1, 1, 3)
    H = jacobian_H(x, x[:2] + rng.uniform(0.5, 2, 2))
    Q = np.diag([0.05**2, 0.03**2])
    J = kalman_cov_update(S, H, Q)
    K = S @ H.T @ np.linalg.inv(H @ S @ H.T + Q)
    np.testing.assert_allclose(J, (np.eye(3) - K @ H) @ S, atol=1e-12)
    np.testing.assert_array_equal(J, J.T)
    assert np.linalg.eigvalsh(J).min() > 0


@pytest.mark.parametrize("n_landmarks", [1, 2, 3, 5])
def test_rank1_updates_equal_sequential_joseph_updates(n_landmarks):
    rng = np.random.default_rng(n_landmarks)
    S = _random_spd(rng)
    x = np.array([0.3, -0.2, 0.4])
    lms = [x[:2] + rng.uniform(-2, 2, 2) for _ in range(n_landmarks)]
    Q = np.diag([0.05**2, math.radians(2) ** 2])
    seq = update_nominal(x, S, lms, Q)
    W = sum(jacobian_H(x, lm).T @ np.linalg.inv(Q) @ jacobian_H(x, lm) for lm in lms)
    ws = rank1_factors(W)
    assert len(ws) == min(3, 2 * n_landmarks)
    np.testing.assert_allclose(sum(np.outer(w, w) for w in ws), W, rtol=1e-10)
    np.testing.assert_allclose(rank1_update(S, ws), seq, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(seq, np.linalg.inv(np.linalg.inv(S) + W), rtol=1e-8)


def test_rank1_factors_drop_zero_terms_and_fix_signs():
    w0 = np.array([1.0, -2.0, 0.5])
    ws = rank1_factors(np.outer(w0, w0))
    assert len(ws) == 1
    np.testing.assert_allclose(ws[0], -w0)  # largest-magnitude component made positive
    assert rank1_factors(np.zeros((3, 3))) == ()


def test_update_all_length_mismatch():
    with pytest.raises(AttachmentError, match="2 measurements for 1 landmarks"):
        update_all((0, 0, 0), np.eye(3), [(1, 0), (1, 0)], [(1, 0)], np.eye(2))


@pytest.mark.parametrize("bad, match", [
    (np.ones((2, 2)), r"Sigma: must be a finite 3x3 matrix"),
    (np.array([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), r"Sigma: must be symmetric"),
    (np.diag([1.0, -1.0, 1.0]), r"Sigma: must be positive semidefinite"),
])
def test_check_covariance_errors(bad, match):
    with pytest.raises(AttachmentError, match=match):
        check_covariance(bad)


def test_check_covariances_names_the_bad_one():
    stack = np.stack([np.eye(3), np.diag([1.0, -1.0, 1.0])])
    with pytest.raises(AttachmentError, match=r"prior\[1\]: must be symmetric positive semidefinite"):
        check_covariances(stack, "prior")
    assert check_covariances(np.stack([np.eye(3)] * 2)).shape == (2, 3, 3)
