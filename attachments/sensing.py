"""Which landmarks a range-bearing sensor measures from a pose.

A landmark at (lx, ly) is measured from pose (x, y, theta) when it is within ``max_range``,
inside the field of view (|bearing| <= fov / 2, bearing wrapped to (-pi, pi]) and the segment
from the robot to the landmark crosses no wall (``line_of_sight``, supplied by the caller so this
library stays independent of any map format).

**Sensing margins** (:func:`sensing_margins`, the robust sensing model of ``docs/attachments.md``,
"Robust sensing").  For a measured pair (pose ``p``, landmark ``l``) two numbers say how far the
pose may move before the measurement is lost:

* ``m_pos`` [m], a *position* margin: every position ``x`` with ``|x - p| <= m_pos`` is within
  range of ``l`` and sees it.  ``m_pos = min(r - |l - p|, min_s dist(p, shadow_s))`` where the
  shadow of a wall segment ``s = [a, b]`` seen from ``l`` is the set of positions whose segment
  to ``l`` meets ``s``; it is bounded by ``s`` and the two rays ``a + t (a - l)``,
  ``b + t (b - l)`` (``t >= 0``), so the distance from ``p`` (outside it: ``p`` sees ``l``) to the
  shadow is the least distance to those three pieces.  Segments that pass within ``1e-9`` m of
  ``l`` (a landmark on a wall) do not occlude it (the line of sight may touch a wall's surface).
* ``m_fov`` [rad], a *bearing* margin: ``fov / 2 - |beta|`` with ``beta`` the bearing of ``l``
  from ``p`` (``inf`` for a 360-degree sensor).  The bearing's linearisation in the pose is the
  second row of the measurement Jacobian ``H`` (``(dy / q, -dx / q, -1)``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

LineOfSight = Callable[[tuple[float, float], tuple[float, float]], bool]


def wrap_angle(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def wrap_many(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi], element-wise (the convention of :func:`wrap_angle`)."""
    return np.pi - np.remainder(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points ``p`` (..., 2) to segments ``a``-``b`` (..., 2), broadcast."""
    ab = b - a
    L2 = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", p - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    q = a + t[..., None] * ab
    return np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1])


def _point_ray_distance(p: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Distances from points ``p`` to rays ``a + t d`` (``t >= 0``), broadcast."""
    d2 = np.einsum("...i,...i->...", d, d)
    t = np.maximum(np.einsum("...i,...i->...", p - a, d) / np.where(d2 > 0, d2, 1.0), 0.0)
    q = a + t[..., None] * d
    return np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1])


#: Pairs per chunk of the shadow distances (memory: ~ chunk * segments * 8 numbers).
_SHADOW_CHUNK = 1 << 20


def sensing_margins(points: np.ndarray, landmarks: np.ndarray, lm_index: np.ndarray, max_range: float,
                    fov: float, occluders: np.ndarray | None = None,
                    headings: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(m_pos, m_fov)`` of measured pairs (module docstring): ``points`` (V, 2) the poses'
    positions, ``landmarks`` (L, 2), ``lm_index`` (V,) the landmark of each pair, ``occluders``
    (M, 2, 2) the wall segments (None: no line of sight test), ``headings`` (V,) the poses'
    headings (needed for a field of view below 360 degrees)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    idx = np.asarray(lm_index, dtype=np.int64).reshape(-1)
    lms = np.asarray(landmarks, dtype=float).reshape(-1, 2)
    lm = lms[idx]
    m_pos = max_range - np.hypot(lm[:, 0] - p[:, 0], lm[:, 1] - p[:, 1])
    seg = np.zeros((0, 2, 2)) if occluders is None else np.asarray(occluders, dtype=float).reshape(-1, 2, 2)
    if len(seg) and len(p):
        for i in np.unique(idx).tolist():  # per landmark: only the segments that can occlude it
            rows = np.nonzero(idx == i)[0]
            l = lms[i]
            dl = _point_segment_distance(l[None], seg[:, 0], seg[:, 1])
            near = seg[(dl > 1e-9) & (dl <= max_range)]
            if not len(near):
                continue
            a, b = near[None, :, 0], near[None, :, 1]
            step = max(1, _SHADOW_CHUNK // len(near))
            for c0 in range(0, len(rows), step):
                r = rows[c0:c0 + step]
                q = p[r][:, None, :]
                d = np.minimum(_point_segment_distance(q, a, b),
                               np.minimum(_point_ray_distance(q, a, a - l), _point_ray_distance(q, b, b - l)))
                m_pos[r] = np.minimum(m_pos[r], d.min(axis=1))
    if fov >= 2.0 * math.pi - 1e-12:
        m_fov = np.full(len(p), np.inf)
    else:
        if headings is None:
            raise ValueError("sensing_margins: a field of view below 360 degrees needs the poses' headings")
        beta = wrap_many(np.arctan2(lm[:, 1] - p[:, 1], lm[:, 0] - p[:, 0]) - np.asarray(headings, dtype=float))
        m_fov = fov / 2.0 - np.abs(beta)
    return m_pos, m_fov


def visible(pose: Sequence[float], landmark: Sequence[float], max_range: float, fov: float,
            line_of_sight: LineOfSight | None = None) -> bool:
    """True when ``landmark`` is measured from ``pose`` (range, field of view, line of sight)."""
    x, y, th = pose[0], pose[1], pose[2]
    dx, dy = landmark[0] - x, landmark[1] - y
    if math.hypot(dx, dy) > max_range:
        return False
    if fov < 2.0 * math.pi - 1e-12 and abs(wrap_angle(math.atan2(dy, dx) - th)) > fov / 2.0:
        return False
    return line_of_sight is None or line_of_sight((x, y), (landmark[0], landmark[1]))


def visible_landmarks(pose: Sequence[float], landmarks: Sequence[Sequence[float]], max_range: float,
                      fov: float, line_of_sight: LineOfSight | None = None) -> tuple[int, ...]:
    """Indices (ascending) of the landmarks measured from ``pose``."""
    return tuple(i for i, lm in enumerate(landmarks) if visible(pose, lm, max_range, fov, line_of_sight))


def robust_counts(P: np.ndarray, H: np.ndarray, m_pos: np.ndarray, m_fov: np.ndarray, k: float) -> np.ndarray:
    """Which candidate measurements count under the robust rule at predicted covariances ``P``
    ((V, 3, 3), one per candidate): the ``k``-sigma position ellipse fits in the position margin,
    ``k sqrt(lambda_max(P_xy)) <= m_pos``, and the bearing's ``k``-sigma interval in the bearing
    margin, ``k sqrt(J P J') <= m_fov`` with ``J = H[1]`` (module docstring)."""
    P = np.asarray(P, dtype=float).reshape(-1, 3, 3)
    a, b, c = P[:, 0, 0], P[:, 0, 1], P[:, 1, 1]
    lam = 0.5 * (a + c) + np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
    J = np.asarray(H, dtype=float).reshape(-1, 2, 3)[:, 1, :]
    var_b = np.einsum("vi,vij,vj->v", J, P, J)
    ok_pos = (m_pos > 0) & (k * k * lam <= m_pos * m_pos)
    ok_fov = ~np.isfinite(m_fov) | ((m_fov > 0) & (k * k * var_b <= m_fov * m_fov))
    return ok_pos & ok_fov
