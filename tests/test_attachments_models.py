"""Motion / measurement models: Jacobians against finite differences, noise conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmpgen.attachments import AttachmentError, BeliefModel, MotionNoise
from tmpgen.attachments.models import (
    control_noise,
    information,
    jacobian_F,
    jacobian_H,
    jacobian_V,
    measure,
    motion,
    motion_noise,
)
from tmpgen.attachments.sensing import wrap_angle

RNG_SEEDS = range(8)
EPS = 1e-6


def _num_jac(fun, x0: np.ndarray, angle_rows: tuple[int, ...]) -> np.ndarray:
    """Central differences, wrapping the angle outputs of the difference."""
    cols = []
    for k in range(len(x0)):
        d = np.zeros(len(x0))
        d[k] = EPS
        diff = np.asarray(fun(x0 + d)) - np.asarray(fun(x0 - d))
        for r in angle_rows:
            diff[r] = wrap_angle(diff[r])
        cols.append(diff / (2 * EPS))
    return np.column_stack(cols)


def _pose_control(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)])
    u = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.01, 3.0), rng.uniform(-math.pi, math.pi)])
    return x, u


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_F_matches_finite_differences(seed):
    x, u = _pose_control(seed)
    num = _num_jac(lambda xx: motion(xx, u), x, (2,))
    np.testing.assert_allclose(jacobian_F(x, u), num, atol=1e-7)


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_V_matches_finite_differences(seed):
    x, u = _pose_control(seed)
    num = _num_jac(lambda uu: motion(x, uu), u, (2,))
    np.testing.assert_allclose(jacobian_V(x, u), num, atol=1e-7)


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_H_matches_finite_differences(seed):
    rng = np.random.default_rng(100 + seed)
    x = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)])
    lm = x[:2] + rng.uniform(0.5, 3.0) * np.array([math.cos(a := rng.uniform(0, 6.28)), math.sin(a)])
    num = _num_jac(lambda xx: measure(xx, lm), x, (1,))
    np.testing.assert_allclose(jacobian_H(x, lm), num, atol=1e-7)


def test_motion_and_measure_hand_values():
    np.testing.assert_allclose(motion((1.0, 2.0, 0.0), (math.pi / 2, 2.0, -math.pi / 4)), [1.0, 4.0, math.pi / 4], atol=1e-12)
    np.testing.assert_allclose(measure((0.0, 0.0, math.pi / 2), (1.0, 1.0)), [math.sqrt(2), -math.pi / 4])
    # heading wraps to (-pi, pi]
    assert motion((0, 0, 3.0), (0.5, 1.0, 0.0))[2] == pytest.approx(3.5 - 2 * math.pi)


def test_det_F_is_one():
    x, u = _pose_control(3)
    assert np.linalg.det(jacobian_F(x, u)) == pytest.approx(1.0)


def test_control_noise_convention():
    n = MotionNoise(trans_var=0.004, drift=0.0015, turn=0.01)
    M = control_noise((0.5, 2.0, -0.25), n)
    np.testing.assert_allclose(np.diag(M), [0.01 * 0.25 + 0.003, 0.008, 0.01 * 0.0625 + 0.003])
    assert np.count_nonzero(M - np.diag(np.diag(M))) == 0
    # R = V M V^T, symmetric PSD
    x = (1.0, 1.0, 0.3)
    R = motion_noise(x, (0.5, 2.0, -0.25), n)
    V = jacobian_V(x, (0.5, 2.0, -0.25))
    np.testing.assert_allclose(R, V @ M @ V.T, atol=1e-15)
    assert np.linalg.eigvalsh(R).min() >= -1e-15


@pytest.mark.parametrize("n_steps", [1, 2, 5, 10])
def test_control_noise_total_is_discretisation_independent(n_steps):
    n = MotionNoise(trans_var=0.004, drift=0.0015, turn=0.01)
    L = 3.0
    total = sum(np.diag(control_noise((0.0, L / n_steps, 0.0), n)) for _ in range(n_steps))
    np.testing.assert_allclose(total, [0.0015 * L, 0.004 * L, 0.0015 * L])


def test_information_is_sum_of_HtQiH():
    Q = np.diag([0.05**2, math.radians(2) ** 2])
    x = (1.0, 1.0, 0.2)
    lms = [(2.0, 1.5), (0.0, 3.0)]
    W = information(x, lms, Q)
    expect = sum(jacobian_H(x, lm).T @ np.linalg.inv(Q) @ jacobian_H(x, lm) for lm in lms)
    np.testing.assert_allclose(W, expect)
    assert np.linalg.matrix_rank(W) == 3


def test_H_at_landmark_is_an_error():
    with pytest.raises(AttachmentError, match=r"on landmark \(1\.0, 2\.0\)"):
        jacobian_H((1.0, 2.0, 0.0), (1.0, 2.0))


@pytest.mark.parametrize("kwargs, match", [
    (dict(trans_var=-1.0, drift=0.0, turn=0.0), r"MotionNoise\.trans_var: must be a finite number >= 0, got -1\.0"),
    (dict(trans_var=0.0, drift=float("nan"), turn=0.0), r"MotionNoise\.drift"),
    (dict(trans_var=0.0, drift=0.0, turn="x"), r"MotionNoise\.turn.*'x'"),
])
def test_motion_noise_validation(kwargs, match):
    with pytest.raises(AttachmentError, match=match):
        MotionNoise(**kwargs)


_GOOD = dict(landmarks=((1.0, 2.0),), noise=MotionNoise(0.01, 0.001, 0.01), max_range=3.0, fov=math.pi,
             range_std=0.1, bearing_std=0.02)


@pytest.mark.parametrize("change, match", [
    (dict(max_range=0.0), r"max_range: must be > 0, got 0\.0"),
    (dict(fov=7.0), r"fov: must be in \(0, 2\*pi\], got 7\.0"),
    (dict(range_std=-0.1), r"range_std: must be > 0, got -0\.1"),
    (dict(bearing_std=0.0), r"bearing_std: must be > 0"),
    (dict(landmarks=((1.0, float("inf")),)), r"landmarks\[0\]: must be a finite"),
    (dict(sigma_ref=((1, 0, 0), (0, 1, 0), (0, 0, -1))), r"sigma_ref: must be a symmetric positive definite"),
    (dict(trace_range=(1.0, 0.5)), r"trace_range: must be 0 < lo < hi, got \(1\.0, 0\.5\)"),
])
def test_belief_model_validation(change, match):
    with pytest.raises(AttachmentError, match=match):
        BeliefModel(**{**_GOOD, **change})


def test_belief_model_Q():
    m = BeliefModel(**_GOOD)
    np.testing.assert_allclose(m.Q, np.diag([0.01, 0.0004]))
    assert m.landmark_array.shape == (1, 2)
