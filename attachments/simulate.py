"""Monte Carlo of the true noisy robot and sensor, with the EKF running on the simulated data.

Per run: the true start is drawn from N(mu0, Sigma0); every planned control u (open loop, as the
plan commands it) is executed as u + e with e ~ N(0, M(u)); after each step the landmarks visible
from the *true* pose are measured as z = h(x_true, lm) + v, v ~ N(0, Q); the EKF predicts with the
nominal u (Jacobians at its estimate) and updates sequentially (Joseph form, wrapped bearing
innovation) on those measurements.  The random generator is passed in (``numpy.random.Generator``),
so runs are reproducible.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .ekf import check_covariance, predict, update
from .errors import AttachmentError
from .models import BeliefModel, control_noise, measure, motion
from .sensing import visible_landmarks, wrap_angle

Control = tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Arrays over (run, time): ``true_poses`` and ``estimates`` (R, K+1, 3), ``covariances``
    (R, K+1, 3, 3) of the EKF, ``n_measurements`` (R, K+1) landmarks measured after each step."""

    true_poses: np.ndarray
    estimates: np.ndarray
    covariances: np.ndarray
    n_measurements: np.ndarray

    @property
    def errors(self) -> np.ndarray:
        """true - estimate, heading wrapped, (R, K+1, 3)."""
        e = self.true_poses - self.estimates
        e[..., 2] = (e[..., 2] + np.pi) % (2 * np.pi) - np.pi
        return e

    def nees(self) -> np.ndarray:
        """Normalised estimation error squared e^T Sigma^-1 e, (R, K+1)."""
        e = self.errors
        return np.einsum("rki,rki->rk", e, np.linalg.solve(self.covariances, e[..., None])[..., 0])


def _control_to(mu: np.ndarray, target: Sequence[float]) -> Control:
    """(rot1, trans, rot2) from pose mu to target: turn toward it, drive, turn to its heading."""
    dx, dy = target[0] - mu[0], target[1] - mu[1]
    trans = math.hypot(dx, dy)
    rot1 = wrap_angle(math.atan2(dy, dx) - mu[2]) if trans > 1e-12 else 0.0
    return (rot1, trans, wrap_angle(target[2] - mu[2] - rot1))


def simulate(model: BeliefModel, controls: Sequence[Sequence[float]], mu0: Sequence[float],
             Sigma0: np.ndarray, rng: np.random.Generator, runs: int = 1, *,
             targets: Sequence[Sequence[float]] | None = None) -> SimulationResult:
    """``runs`` Monte Carlo runs of the controls from the belief N(mu0, Sigma0).

    Open loop by default: every run executes ``controls`` as planned, so the true robot drifts away
    from the nominal path (heading noise integrates into lateral error).  With ``targets`` (one
    pose per control, e.g. the steps' ``pose_after``) the runs are closed loop, as a waypoint
    follower: the control of step k is recomputed from the current estimate to targets[k]
    (turn toward it, drive the distance, turn to its heading); the true robot then stays near the
    nominal path, where the planning tables are computed.
    """
    if targets is not None and len(targets) != len(controls):
        raise AttachmentError(f"simulate: {len(targets)} targets for {len(controls)} controls")
    if runs < 1:
        raise AttachmentError(f"simulate: runs must be >= 1, got {runs!r}")
    if not isinstance(rng, np.random.Generator):
        raise AttachmentError(f"simulate: rng must be a numpy.random.Generator, got {type(rng).__name__}")
    S0 = check_covariance(Sigma0, "Sigma0")
    m0 = np.asarray(mu0, dtype=float)
    us = [tuple(float(v) for v in u) for u in controls]
    K = len(us)
    Q = model.Q
    Lq = np.linalg.cholesky(Q)
    lms = model.landmarks
    true = np.empty((runs, K + 1, 3))
    est = np.empty((runs, K + 1, 3))
    cov = np.empty((runs, K + 1, 3, 3))
    nmeas = np.zeros((runs, K + 1), dtype=int)
    for r in range(runs):
        x = rng.multivariate_normal(m0, S0)
        x[2] = wrap_angle(x[2])
        mu, S = m0.copy(), S0.copy()
        true[r, 0], est[r, 0], cov[r, 0] = x, mu, S
        for k, u in enumerate(us):
            if targets is not None:
                u = _control_to(mu, targets[k])
            M = control_noise(u, model.noise)
            noisy = np.asarray(u) + rng.standard_normal(3) * np.sqrt(np.diag(M))
            x = motion(x, noisy)
            mu, S = predict(mu, S, u, model.noise)
            vis = visible_landmarks(tuple(x), lms, model.max_range, model.fov, model.line_of_sight)
            for i in vis:
                z = measure(x, lms[i]) + Lq @ rng.standard_normal(2)
                z[1] = wrap_angle(z[1])
                mu, S = update(mu, S, z, lms[i], Q)
            true[r, k + 1], est[r, k + 1], cov[r, k + 1] = x, mu, S
            nmeas[r, k + 1] = len(vis)
    return SimulationResult(true, est, cov, nmeas)


def path_controls(steps: Sequence[object]) -> list[Control]:
    """The controls ``u`` of a sequence of steps (anything with a ``u`` attribute)."""
    return [tuple(s.u) for s in steps]  # type: ignore[attr-defined,misc]
