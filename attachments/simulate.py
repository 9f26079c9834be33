"""Monte Carlo of the true noisy robot and sensor, with the EKF running on the simulated data.

Per run: the true start is drawn from N(mu0, Sigma0); every planned control u (open loop, as the
plan commands it) is executed as u + e with e ~ N(0, M(u)); after each step the landmarks visible
from the *true* pose are measured as z = h(x_true, lm) + v, v ~ N(0, Q); the EKF predicts with the
nominal u (Jacobians at its estimate) and updates sequentially, in ascending landmark order
(Joseph form, wrapped bearing innovation) on those measurements.

All runs advance together (numpy stacks over runs: :func:`~tmpgen.attachments.models.motion_many`,
:func:`~tmpgen.attachments.ekf.predict_many`, :func:`~tmpgen.attachments.ekf.update_many`, the
vectorised visibility of :mod:`batch`).  The random generator is passed in
(``numpy.random.Generator``) and consumed in a fixed order -- the R true starts
(``multivariate_normal(mu0, Sigma0, size=R)``), then per step an (R, 3) standard normal for the
control noise and an (R, L, 2) one for the measurement noise of every landmark, used or not -- so
runs are reproducible and a per-run loop on the scalar models given the same draws gives the same
numbers (a test checks it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .batch import _visibility
from .ekf import check_covariance, check_covariances, predict_many, update_many
from .errors import AttachmentError
from .models import BeliefModel, control_noise_many, measure_many, motion_many
from .sensing import wrap_many

Control = tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Arrays over (run, time): ``true_poses`` and ``estimates`` (R, K+1, 3), ``covariances``
    (R, K+1, 3, 3) of the EKF, ``n_measurements`` (R, K+1) landmarks measured after each step,
    ``controls`` (R, K, 3) the controls commanded (before their noise)."""

    true_poses: np.ndarray
    estimates: np.ndarray
    covariances: np.ndarray
    n_measurements: np.ndarray
    controls: np.ndarray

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


def control_to_many(mu: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(rot1, trans, rot2) from poses mu (N, 3) to target ((N, 3) or (3,)): turn toward it, drive
    the distance, turn to its heading (a deadbeat go-to-pose law: noise-free, it lands on target)."""
    d = np.asarray(target, dtype=float)[..., :2] - mu[:, :2]
    trans = np.hypot(d[:, 0], d[:, 1])
    rot1 = np.where(trans > 1e-12, wrap_many(np.arctan2(d[:, 1], d[:, 0]) - mu[:, 2]), 0.0)
    return np.column_stack([rot1, trans, wrap_many(np.asarray(target, dtype=float)[..., 2] - mu[:, 2] - rot1)])


def simulate(model: BeliefModel, controls: Sequence[Sequence[float]] | np.ndarray, mu0: Sequence[float] | np.ndarray,
             Sigma0: np.ndarray, rng: np.random.Generator, runs: int = 1, *,
             targets: Sequence[Sequence[float]] | np.ndarray | None = None,
             true_start: np.ndarray | None = None) -> SimulationResult:
    """``runs`` Monte Carlo runs of the controls from the belief N(mu0, Sigma0), all at once.

    ``true_start`` (runs, 3) continues runs from known true poses instead of drawing them; mu0
    and Sigma0 may then be per-run stacks, (runs, 3) and (runs, 3, 3) (a run resumed mid-plan).

    Open loop by default: every run executes ``controls`` as planned, so the true robot drifts away
    from the nominal path (heading noise integrates into lateral error).  With ``targets`` (one
    pose per control, e.g. the steps' ``pose_after``) the runs are closed loop, as a waypoint
    follower: the control of step k is recomputed from the current estimate to targets[k]
    (:func:`control_to_many`); the true robot then stays near the nominal path, where the planning
    tables are computed.
    """
    if targets is not None and len(targets) != len(controls):
        raise AttachmentError(f"simulate: {len(targets)} targets for {len(controls)} controls")
    if not (isinstance(runs, (int, np.integer)) and runs >= 1):
        raise AttachmentError(f"simulate: runs must be >= 1, got {runs!r}")
    if not isinstance(rng, np.random.Generator):
        raise AttachmentError(f"simulate: rng must be a numpy.random.Generator, got {type(rng).__name__}")
    S0 = np.asarray(Sigma0, dtype=float)
    S0 = check_covariances(S0, "Sigma0") if S0.ndim == 3 else check_covariance(S0, "Sigma0")
    m0 = np.asarray(mu0, dtype=float)
    if true_start is None and (S0.ndim != 2 or m0.shape != (3,)):
        raise AttachmentError("simulate: per-run mu0/Sigma0 stacks need true_start")
    us = np.asarray(controls, dtype=float).reshape(-1, 3)
    tg = None if targets is None else np.asarray(targets, dtype=float).reshape(-1, 3)
    K = len(us)
    Q = model.Q
    Lq = np.linalg.cholesky(Q)
    lms = model.landmark_array
    L = len(lms)
    true = np.empty((runs, K + 1, 3))
    est = np.empty((runs, K + 1, 3))
    cov = np.empty((runs, K + 1, 3, 3))
    cmd = np.empty((runs, K, 3))
    nmeas = np.zeros((runs, K + 1), dtype=int)
    if true_start is None:
        x = rng.multivariate_normal(m0, S0, size=runs)
        x[:, 2] = wrap_many(x[:, 2])
    else:
        x = np.array(true_start, dtype=float).reshape(runs, 3)
    mu = np.broadcast_to(m0, (runs, 3)).copy()
    S = np.broadcast_to(S0, (runs, 3, 3)).copy()
    true[:, 0], est[:, 0], cov[:, 0] = x, mu, S
    for k in range(K):
        u = control_to_many(mu, tg[k]) if tg is not None else np.broadcast_to(us[k], (runs, 3)).copy()
        e = rng.standard_normal((runs, 3)) * np.sqrt(control_noise_many(u, model.noise))
        x = motion_many(x, u + e)
        mu, S = predict_many(mu, S, u, model.noise)
        v = rng.standard_normal((runs, L, 2)) @ Lq.T
        run_of, lm_of = _visibility(model, x)
        for i in range(L):
            sel = run_of[lm_of == i]
            if len(sel):
                z = measure_many(x[sel], lms[i]) + v[sel, i]
                z[:, 1] = wrap_many(z[:, 1])
                mu[sel], S[sel] = update_many(mu[sel], S[sel], z, lms[i], Q)
        true[:, k + 1], est[:, k + 1], cov[:, k + 1], cmd[:, k] = x, mu, S, u
        nmeas[:, k + 1] = np.bincount(run_of, minlength=runs)
    return SimulationResult(true, est, cov, nmeas, cmd)


def path_controls(steps: Sequence[object]) -> list[Control]:
    """The controls ``u`` of a sequence of steps (anything with a ``u`` attribute)."""
    return [tuple(s.u) for s in steps]  # type: ignore[attr-defined,misc]
