"""The extended Kalman filter of the paper: predict and (sequential, Joseph-form) update.

Predict (paper eq. predict)::

    mu'    = f(mu, u)
    Sigma' = F Sigma F^T + R,        F = df/dx(mu, u), R = V M V^T

Update with the measurement z_i = (range, bearing) of each visible landmark i in turn::

    nu     = z_i - h(mu, lm_i)        (bearing component wrapped to (-pi, pi])
    S      = H Sigma H^T + Q
    K      = Sigma H^T S^-1
    mu    <- mu + K nu                (heading wrapped)
    Sigma <- (I - K H) Sigma (I - K H)^T + K Q K^T      (Joseph form)

The Joseph form equals (I - K H) Sigma for the optimal gain but stays symmetric positive definite
under rounding.  When the observations are the maximum-likelihood ones (z_i = h(mu, lm_i), the
planning case) the mean does not move, every H is evaluated at the same pose, and the sequential
updates equal the information-form batch update Sigma <- (Sigma^-1 + sum_i H_i^T Q^-1 H_i)^-1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import AttachmentError
from .models import (
    MotionNoise, Vec, control_noise_many, jacobian_F, jacobian_H, jacobian_H_many, jacobians_many, measure, measure_many,
    motion, motion_many, motion_noise, motion_noise_many,
)
from .sensing import wrap_angle, wrap_many


def check_covariance(Sigma: np.ndarray, what: str = "Sigma") -> np.ndarray:
    """Sigma as a float (3, 3) array; raises AttachmentError unless symmetric positive semidefinite."""
    S = np.asarray(Sigma, dtype=float)
    if S.shape != (3, 3) or not np.all(np.isfinite(S)):
        raise AttachmentError(f"{what}: must be a finite 3x3 matrix, got {S.tolist()!r}")
    if not np.allclose(S, S.T, rtol=1e-9, atol=1e-12):
        raise AttachmentError(f"{what}: must be symmetric, got {S.tolist()!r}")
    if np.linalg.eigvalsh(0.5 * (S + S.T)).min() < -1e-12 * max(1.0, float(np.abs(S).max())):
        raise AttachmentError(f"{what}: must be positive semidefinite, got {S.tolist()!r}")
    return S


def check_covariances(stack: np.ndarray, what: str = "Sigma") -> np.ndarray:
    """Vectorised :func:`check_covariance` for an (N, 3, 3) stack."""
    S = np.asarray(stack, dtype=float)
    if S.ndim != 3 or S.shape[1:] != (3, 3) or not np.all(np.isfinite(S)):
        raise AttachmentError(f"{what}: must be a stack of finite 3x3 matrices, got shape {S.shape}")
    asym = np.abs(S - np.swapaxes(S, 1, 2)).max(axis=(1, 2)) > 1e-9 * np.maximum(np.abs(S).max(axis=(1, 2)), 1e-3)
    lam = np.linalg.eigvalsh(0.5 * (S + np.swapaxes(S, 1, 2))).min(axis=1) if len(S) else np.zeros(0)
    bad = asym | (lam < -1e-12 * np.maximum(1.0, np.abs(S).max(axis=(1, 2))))
    if np.any(bad):
        i = int(np.argmax(bad))
        raise AttachmentError(f"{what}[{i}]: must be symmetric positive semidefinite, got {S[i].tolist()!r}")
    return S


def predict_cov(Sigma: np.ndarray, F: np.ndarray, R: np.ndarray) -> np.ndarray:
    """F Sigma F^T + R, symmetrised."""
    S = F @ Sigma @ F.T + R
    return 0.5 * (S + S.T)


def predict(mu: Sequence[float], Sigma: np.ndarray, u: Sequence[float],
            noise: MotionNoise) -> tuple[np.ndarray, np.ndarray]:
    """EKF prediction for control u: (f(mu, u), F Sigma F^T + V M V^T), Jacobians at mu."""
    F = jacobian_F(mu, u)
    R = motion_noise(mu, u, noise)
    return motion(mu, u), predict_cov(np.asarray(Sigma, dtype=float), F, R)


def update(mu: Vec, Sigma: np.ndarray, z: Vec, lm: Sequence[float],
           Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """EKF update with one range-bearing measurement z of landmark lm (Joseph form)."""
    mu = np.asarray(mu, dtype=float)
    Sigma = np.asarray(Sigma, dtype=float)
    H = jacobian_H(mu, lm)
    nu = np.asarray(z, dtype=float) - measure(mu, lm)
    nu[1] = wrap_angle(nu[1])
    S = H @ Sigma @ H.T + Q
    K = np.linalg.solve(S, H @ Sigma).T  # Sigma H^T S^-1 (S, Sigma symmetric)
    mu2 = mu + K @ nu
    mu2[2] = wrap_angle(mu2[2])
    IKH = np.eye(3) - K @ H
    S2 = IKH @ Sigma @ IKH.T + K @ Q @ K.T
    return mu2, 0.5 * (S2 + S2.T)


def update_all(mu: Vec, Sigma: np.ndarray, zs: Sequence[Vec],
               lms: Sequence[Sequence[float]], Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sequential updates with measurement zs[i] of landmark lms[i], in the given order."""
    if len(zs) != len(lms):
        raise AttachmentError(f"update_all: {len(zs)} measurements for {len(lms)} landmarks")
    mu2, S2 = np.asarray(mu, dtype=float), np.asarray(Sigma, dtype=float)
    for z, lm in zip(zs, lms):
        mu2, S2 = update(mu2, S2, z, lm, Q)
    return mu2, S2


def update_nominal(mu: Sequence[float], Sigma: np.ndarray, lms: Sequence[Sequence[float]],
                   Q: np.ndarray) -> np.ndarray:
    """Covariance after sequential updates with the maximum-likelihood observations z = h(mu, lm)."""
    _, S2 = update_all(mu, Sigma, [measure(mu, lm) for lm in lms], lms, Q)
    return S2


def kalman_cov_update(Sigma: np.ndarray, H: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Joseph-form covariance update for one measurement Jacobian H (2x3) and noise Q."""
    S = H @ Sigma @ H.T + Q
    K = np.linalg.solve(S, H @ Sigma).T
    IKH = np.eye(3) - K @ H
    S2 = IKH @ Sigma @ IKH.T + K @ Q @ K.T
    return 0.5 * (S2 + S2.T)


def rank1_update(Sigma: np.ndarray, ws: Sequence[np.ndarray]) -> np.ndarray:
    """Sigma <- Sigma - (Sigma w)(Sigma w)^T / (1 + w^T Sigma w) for each w in ws.

    Sherman-Morrison: (Sigma^-1 + w w^T)^-1 = Sigma - Sigma w w^T Sigma / (1 + w^T Sigma w), so
    applying it for every factor of W = sum_r w_r w_r^T gives (Sigma^-1 + W)^-1, the information
    form of the Kalman update (equal to the Joseph update for the same H's, Q).
    """
    S = np.asarray(Sigma, dtype=float)
    for w in ws:
        Sw = S @ w
        S = S - np.outer(Sw, Sw) / (1.0 + float(w @ Sw))
    return 0.5 * (S + S.T)


# --------------------------------------------------------------------------- stacked (vectorised)


def predict_many(mu: np.ndarray, Sigma: np.ndarray, u: np.ndarray,
                 noise: MotionNoise) -> tuple[np.ndarray, np.ndarray]:
    """Stacked :func:`predict` for N filters at once: mu (N, 3), Sigma (N, 3, 3), u (N, 3)."""
    F, V = jacobians_many(mu, u)
    R = motion_noise_many(V, control_noise_many(u, noise))
    S = F @ Sigma @ np.swapaxes(F, 1, 2) + R
    return motion_many(mu, u), 0.5 * (S + np.swapaxes(S, 1, 2))


def update_many(mu: np.ndarray, Sigma: np.ndarray, z: np.ndarray, lm: np.ndarray,
                Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked :func:`update` (Joseph form, wrapped bearing innovation and heading) for N filters:
    mu (N, 3), Sigma (N, 3, 3), one measurement z (N, 2) of landmark lm (N, 2) or (2,) each."""
    H = jacobian_H_many(mu, lm)
    nu = np.asarray(z, dtype=float) - measure_many(mu, lm)
    nu[:, 1] = wrap_many(nu[:, 1])
    HS = H @ Sigma
    S = HS @ np.swapaxes(H, 1, 2) + Q
    K = np.swapaxes(np.linalg.solve(S, HS), 1, 2)  # Sigma H^T S^-1
    mu2 = mu + (K @ nu[:, :, None])[:, :, 0]
    mu2[:, 2] = wrap_many(mu2[:, 2])
    IKH = np.eye(3) - K @ H
    S2 = IKH @ Sigma @ np.swapaxes(IKH, 1, 2) + K @ Q @ np.swapaxes(K, 1, 2)
    return mu2, 0.5 * (S2 + np.swapaxes(S2, 1, 2))
