"""The stacked (vectorised) models and EKF steps equal the scalar ones, pose by pose."""

from __future__ import annotations

import numpy as np
import pytest

from tmpgen.attachments import AttachmentError, MotionNoise
from tmpgen.attachments import ekf, models
from tmpgen.attachments.sensing import wrap_angle, wrap_many

NOISE = MotionNoise(0.004, 0.0003, 0.002)
RNG = np.random.default_rng(11)
X = np.column_stack([RNG.uniform(-5, 5, 40), RNG.uniform(-5, 5, 40), RNG.uniform(-4, 4, 40)])
U = np.column_stack([RNG.uniform(-3, 3, 40), RNG.uniform(-1, 2, 40), RNG.uniform(-3, 3, 40)])
LM = np.column_stack([RNG.uniform(-6, 6, 40), RNG.uniform(-6, 6, 40)])


def _spd(n: int) -> np.ndarray:
    A = RNG.normal(size=(n, 3, 3)) * 0.1
    return A @ np.swapaxes(A, 1, 2) + 1e-3 * np.eye(3)


@pytest.mark.parametrize("stacked, scalar", [
    (lambda: models.motion_many(X, U), lambda i: models.motion(X[i], U[i])),
    (lambda: models.jacobians_many(X, U)[0], lambda i: models.jacobian_F(X[i], U[i])),
    (lambda: models.jacobians_many(X, U)[1], lambda i: models.jacobian_V(X[i], U[i])),
    (lambda: models.control_noise_many(U, NOISE), lambda i: np.diag(models.control_noise(U[i], NOISE))),
    (lambda: models.motion_noise_many(models.jacobians_many(X, U)[1], models.control_noise_many(U, NOISE)),
     lambda i: models.motion_noise(X[i], U[i], NOISE)),
    (lambda: models.measure_many(X, LM), lambda i: models.measure(X[i], LM[i])),
    (lambda: models.jacobian_H_many(X, LM), lambda i: models.jacobian_H(X[i], LM[i])),
    (lambda: wrap_many(U[:, 0] * 7.0), lambda i: wrap_angle(U[i, 0] * 7.0)),
], ids=["motion", "F", "V", "M", "R", "measure", "H", "wrap"])
def test_stacked_model_equals_scalar(stacked, scalar):
    got = stacked()
    for i in range(len(X)):
        np.testing.assert_allclose(got[i], scalar(i), rtol=1e-12, atol=1e-14)


def test_stacked_ekf_steps_equal_scalar():
    S = _spd(len(X))
    mu_p, S_p = ekf.predict_many(X, S, U, NOISE)
    z = models.measure_many(X, LM) + RNG.normal(size=(len(X), 2)) * 0.05
    mu_u, S_u = ekf.update_many(X, S, z, LM, np.diag([0.05**2, 0.02**2]))
    for i in range(len(X)):
        m1, s1 = ekf.predict(X[i], S[i], U[i], NOISE)
        np.testing.assert_allclose(mu_p[i], m1, atol=1e-12)
        np.testing.assert_allclose(S_p[i], s1, rtol=1e-10, atol=1e-14)
        m2, s2 = ekf.update(X[i], S[i], z[i], LM[i], np.diag([0.05**2, 0.02**2]))
        np.testing.assert_allclose(mu_u[i], m2, atol=1e-10)
        np.testing.assert_allclose(S_u[i], s2, rtol=1e-8, atol=1e-14)


def test_stacked_H_on_the_landmark_raises():
    with pytest.raises(AttachmentError, match=r"jacobian_H: pose \(1\.0, 2\.0, 0\.0\) is on landmark \(1\.0, 2\.0\)"):
        models.jacobian_H_many(np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0]]), np.array([[3.0, 3.0], [1.0, 2.0]]))
