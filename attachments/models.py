"""Motion and measurement models of the paper, with their Jacobians and noise.

State x = (x, y, theta) [m, m, rad]; control u = (rot1, trans, rot2) [rad, m, rad] (odometry
model, Thrun et al. ch. 5.4, PythonRobotics style); landmark lm = (lx, ly) [m].

Motion model f(x, u)::

    x'     = x + trans * cos(theta + rot1)
    y'     = y + trans * sin(theta + rot1)
    theta' = theta + rot1 + rot2            (wrapped to (-pi, pi])

Jacobians (write c = cos(theta + rot1), s = sin(theta + rot1))::

    F = df/dx = [[1, 0, -trans*s],        V = df/du = [[-trans*s, c, 0],
                 [0, 1,  trans*c],                     [ trans*c, s, 0],
                 [0, 0,  1      ]]                     [ 1,       0, 1]]

  d x'/d theta = -trans*s and d y'/d theta = trans*c (chain rule on cos/sin of theta + rot1);
  rot1 enters exactly like theta in x', y' and with coefficient 1 in theta', hence V's first
  column equals F's third; trans only scales (c, s); rot2 only enters theta'.  det F = 1, so F
  is always invertible (the Hamiltonian edge map in :mod:`edges` relies on it).

Motion noise, in control space and scaled with the step (the lead's convention)::

    M = diag(turn*rot1^2 + drift*|trans|, trans_var*|trans|, turn*rot2^2 + drift*|trans|)
    R = V M V^T

``trans_var`` [m^2/m] is the variance of the driven length per metre, ``drift`` [rad^2/m] the
variance of each rotation per metre driven and ``turn`` [rad^2/rad^2] the variance of a rotation
per squared radian turned.  Because the variances grow linearly with the distance driven, splitting
a straight drive of length L into n steps adds the same control noise in total (trans_var * L for
the length, 2 * drift * L for the heading) whatever n is; see ``docs/attachments.md`` for the
remaining O(delta_trans) effect on the lateral variance.

Measurement model h(x, lm) (range, bearing), with dx = lx - x, dy = ly - y, q = dx^2 + dy^2::

    range   = sqrt(q)
    bearing = atan2(dy, dx) - theta         (wrapped to (-pi, pi])

    H = dh/dx = [[-dx/sqrt(q), -dy/sqrt(q),  0],
                 [ dy/q,       -dx/q,       -1]]

  d sqrt(q)/dx = (1 / (2 sqrt q)) * 2 dx * (-1); d atan2(dy, dx)/d x = dy / q and
  d atan2(dy, dx)/d y = -dx / q (since d dx/dx = -1, d dy/dy = -1).  The measurement noise is
  Q = diag(range_std^2, bearing_std^2).  h is undefined at the landmark itself (q = 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Union

import numpy as np

from .errors import AttachmentError
from .sensing import wrap_angle

#: A pose or measurement vector: a sequence of floats or a 1-d numpy array.
Vec = Union[Sequence[float], np.ndarray]

LineOfSight = Callable[[tuple[float, float], tuple[float, float]], bool]
#: Vectorised line of sight: (n, 2) robot positions, (n, 2) landmark positions -> (n,) bools.
LineOfSightMany = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class MotionNoise:
    """Odometry noise coefficients (see the module docstring): all variances, all >= 0."""

    trans_var: float  # [m^2 / m]
    drift: float  # [rad^2 / m]
    turn: float  # [rad^2 / rad^2]

    def __post_init__(self) -> None:
        for name in ("trans_var", "drift", "turn"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise AttachmentError(f"MotionNoise.{name}: must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class BeliefModel:
    """Everything the belief layer needs, as plain numbers (no scenario, no map types).

    ``landmarks``: (lx, ly) per landmark, in the order the indices refer to; ``max_range`` [m] and
    ``fov`` [rad] of the sensor; ``range_std`` [m] and ``bearing_std`` [rad] its noise;
    ``line_of_sight(a, b)`` tells whether the segment a-b is unobstructed (``None``: always);
    ``line_of_sight_many(A, B)`` optionally does the same for (n, 2) arrays at once (it must
    agree with ``line_of_sight``; the edge tables use it when given);
    ``sigma_ref``: the reference covariance *shape* used to fit the trace-mode coefficients
    (see :mod:`edges`), normally the initial covariance; ``trace_range``: the interval of traces
    the fit is made on, as multiples of tr(sigma_ref);
    ``robust_k``: the robust sensing model's confidence (``docs/attachments.md``, "Robust
    sensing": a measurement counts only where the whole ``robust_k``-sigma region of the pose
    measures it; None: every measurement from the nominal pose counts, the paper's model);
    ``occluders``: the wall segments ``((ax, ay), (bx, by))`` whose shadows bound the line-of-sight
    margin (the robust model; the line of sight itself is ``line_of_sight``).
    """

    landmarks: tuple[tuple[float, float], ...]
    noise: MotionNoise
    max_range: float
    fov: float
    range_std: float
    bearing_std: float
    line_of_sight: LineOfSight | None = None
    line_of_sight_many: LineOfSightMany | None = None
    sigma_ref: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 0.1))
    trace_range: tuple[float, float] = (0.2, 20.0)
    robust_k: float | None = None
    occluders: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = ()

    def __post_init__(self) -> None:
        if self.robust_k is not None and not (self.robust_k > 0 and math.isfinite(self.robust_k)):
            raise AttachmentError(f"BeliefModel.robust_k: must be > 0 or None, got {self.robust_k!r}")
        for i, lm in enumerate(self.landmarks):
            if len(lm) != 2 or not all(math.isfinite(float(c)) for c in lm):
                raise AttachmentError(f"BeliefModel.landmarks[{i}]: must be a finite (x, y), got {lm!r}")
        if not (self.max_range > 0 and math.isfinite(self.max_range)):
            raise AttachmentError(f"BeliefModel.max_range: must be > 0, got {self.max_range!r}")
        if not (0 < self.fov <= 2 * math.pi + 1e-12):
            raise AttachmentError(f"BeliefModel.fov: must be in (0, 2*pi], got {self.fov!r}")
        for name in ("range_std", "bearing_std"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise AttachmentError(f"BeliefModel.{name}: must be > 0, got {v!r}")
        ref = np.asarray(self.sigma_ref, dtype=float)
        if ref.shape != (3, 3) or not np.allclose(ref, ref.T) or np.linalg.eigvalsh(ref).min() <= 0:
            raise AttachmentError(f"BeliefModel.sigma_ref: must be a symmetric positive definite 3x3, got {self.sigma_ref!r}")
        lo, hi = self.trace_range
        if not (0 < lo < hi and math.isfinite(hi)):
            raise AttachmentError(f"BeliefModel.trace_range: must be 0 < lo < hi, got {self.trace_range!r}")

    @property
    def Q(self) -> np.ndarray:
        """Measurement noise covariance diag(range_std^2, bearing_std^2)."""
        return np.diag([self.range_std**2, self.bearing_std**2])

    @property
    def occluder_array(self) -> np.ndarray:
        """``occluders`` as an (M, 2, 2) array."""
        return np.asarray(self.occluders, dtype=float).reshape(-1, 2, 2)

    @property
    def landmark_array(self) -> np.ndarray:
        """Landmarks as an (L, 2) array."""
        return np.asarray(self.landmarks, dtype=float).reshape(-1, 2)


# --------------------------------------------------------------------------- motion


def motion(x: Sequence[float], u: Sequence[float]) -> np.ndarray:
    """f(x, u): the pose after the odometry control u = (rot1, trans, rot2) from pose x."""
    a = x[2] + u[0]
    return np.array([x[0] + u[1] * math.cos(a), x[1] + u[1] * math.sin(a), wrap_angle(a + u[2])])


def jacobian_F(x: Sequence[float], u: Sequence[float]) -> np.ndarray:
    """F = df/dx at (x, u) (derivation in the module docstring)."""
    a = x[2] + u[0]
    t = u[1]
    return np.array([[1.0, 0.0, -t * math.sin(a)], [0.0, 1.0, t * math.cos(a)], [0.0, 0.0, 1.0]])


def jacobian_V(x: Sequence[float], u: Sequence[float]) -> np.ndarray:
    """V = df/du at (x, u) (derivation in the module docstring)."""
    a = x[2] + u[0]
    t = u[1]
    c, s = math.cos(a), math.sin(a)
    return np.array([[-t * s, c, 0.0], [t * c, s, 0.0], [1.0, 0.0, 1.0]])


def control_noise(u: Sequence[float], noise: MotionNoise) -> np.ndarray:
    """M: the covariance of the control noise for control u (diagonal, scaled with the step)."""
    t = abs(u[1])
    return np.diag([
        noise.turn * u[0] ** 2 + noise.drift * t,
        noise.trans_var * t,
        noise.turn * u[2] ** 2 + noise.drift * t,
    ])


def motion_noise(x: Sequence[float], u: Sequence[float], noise: MotionNoise) -> np.ndarray:
    """R = V M V^T: the control noise mapped to state space at (x, u)."""
    V = jacobian_V(x, u)
    R = V @ control_noise(u, noise) @ V.T
    return 0.5 * (R + R.T)


# --------------------------------------------------------------------------- measurement


def measure(x: Vec, lm: Sequence[float]) -> np.ndarray:
    """h(x, lm) = (range, bearing) of landmark lm from pose x (bearing wrapped)."""
    dx, dy = lm[0] - x[0], lm[1] - x[1]
    return np.array([math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - x[2])])


def jacobian_H(x: Vec, lm: Sequence[float]) -> np.ndarray:
    """H = dh/dx at x for landmark lm (derivation in the module docstring)."""
    dx, dy = lm[0] - x[0], lm[1] - x[1]
    q = dx * dx + dy * dy
    if q <= 1e-18:
        raise AttachmentError(f"jacobian_H: pose {tuple(x)} is on landmark {tuple(lm)} (range 0)")
    r = math.sqrt(q)
    return np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, -1.0]])


def information(x: Sequence[float], lms: Sequence[Sequence[float]], Q: np.ndarray) -> np.ndarray:
    """W = sum_i H_i^T Q^-1 H_i over the landmarks lms measured from x (3x3, PSD)."""
    Qi = np.linalg.inv(Q)
    W = np.zeros((3, 3))
    for lm in lms:
        H = jacobian_H(x, lm)
        W += H.T @ Qi @ H
    return 0.5 * (W + W.T)


# --------------------------------------------------------------------------- stacked (vectorised)
#
# The same formulas for stacks: x, u of shape (..., 3), landmarks (..., 2), broadcast against each
# other; used where many poses are processed at once (the Monte Carlo of :mod:`simulate`, the
# edge tables of :mod:`batch`).  Tests check them against the scalar functions above.


def motion_many(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Stacked :func:`motion`: f(x, u) for (..., 3) poses and controls (heading wrapped)."""
    from .sensing import wrap_many

    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    a = x[..., 2] + u[..., 0]
    return np.stack([x[..., 0] + u[..., 1] * np.cos(a), x[..., 1] + u[..., 1] * np.sin(a),
                     wrap_many(a + u[..., 2])], axis=-1)


def jacobians_many(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked (F, V) = (df/dx, df/du) at (x, u), each (..., 3, 3) (see :func:`jacobian_F`, :func:`jacobian_V`)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    a = x[..., 2] + u[..., 0]
    t = u[..., 1]
    c, s = np.cos(a), np.sin(a)
    shape = np.broadcast_shapes(x.shape, u.shape)[:-1]
    F = np.broadcast_to(np.eye(3), (*shape, 3, 3)).copy()
    F[..., 0, 2], F[..., 1, 2] = -t * s, t * c
    V = np.zeros((*shape, 3, 3))
    V[..., 0, 0], V[..., 0, 1] = -t * s, c
    V[..., 1, 0], V[..., 1, 1] = t * c, s
    V[..., 2, 0] = V[..., 2, 2] = 1.0
    return F, V


def control_noise_many(u: np.ndarray, noise: MotionNoise) -> np.ndarray:
    """Stacked diagonal of :func:`control_noise`, (..., 3): the control-noise variances of u."""
    u = np.asarray(u, dtype=float)
    t = np.abs(u[..., 1])
    return np.stack([noise.turn * u[..., 0] ** 2 + noise.drift * t, noise.trans_var * t,
                     noise.turn * u[..., 2] ** 2 + noise.drift * t], axis=-1)


def motion_noise_many(V: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Stacked :func:`motion_noise`: R = V diag(m) V^T (symmetrised) from V (..., 3, 3) and m (..., 3)."""
    R = (V * m[..., None, :]) @ np.swapaxes(V, -1, -2)
    return 0.5 * (R + np.swapaxes(R, -1, -2))


def measure_many(x: np.ndarray, lm: np.ndarray) -> np.ndarray:
    """Stacked :func:`measure`: (range, bearing) (..., 2) of landmarks lm (..., 2) from poses x (..., 3)."""
    from .sensing import wrap_many

    x = np.asarray(x, dtype=float)
    lm = np.asarray(lm, dtype=float)
    dx, dy = lm[..., 0] - x[..., 0], lm[..., 1] - x[..., 1]
    return np.stack([np.hypot(dx, dy), wrap_many(np.arctan2(dy, dx) - x[..., 2])], axis=-1)


def jacobian_H_many(x: np.ndarray, lm: np.ndarray) -> np.ndarray:
    """Stacked :func:`jacobian_H`, (..., 2, 3); raises AttachmentError for a pose on its landmark."""
    x = np.asarray(x, dtype=float)
    lm = np.asarray(lm, dtype=float)
    dx, dy = lm[..., 0] - x[..., 0], lm[..., 1] - x[..., 1]
    q = dx * dx + dy * dy
    if np.any(q <= 1e-18):
        i = np.unravel_index(int(np.argmax(q <= 1e-18)), q.shape)
        xb, lb = np.broadcast_to(x, (*q.shape, 3)), np.broadcast_to(lm, (*q.shape, 2))
        raise AttachmentError(f"jacobian_H: pose {tuple(xb[i].tolist())} is on landmark {tuple(lb[i].tolist())} (range 0)")
    r = np.sqrt(q)
    H = np.zeros((*q.shape, 2, 3))
    H[..., 0, 0], H[..., 0, 1] = -dx / r, -dy / r
    H[..., 1, 0], H[..., 1, 1], H[..., 1, 2] = dy / q, -dx / q, -1.0
    return H
