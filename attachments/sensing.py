"""Which landmarks a range-bearing sensor measures from a pose.

A landmark at (lx, ly) is measured from pose (x, y, theta) when it is within ``max_range``,
inside the field of view (|bearing| <= fov / 2, bearing wrapped to (-pi, pi]) and the segment
from the robot to the landmark crosses no wall (``line_of_sight``, supplied by the caller so this
library stays independent of any map format).

**Sensing geometry** (:func:`sensing_geometry`, the robust sensing model of ``docs/attachments.md``,
"Robust sensing").  For a measured pair (pose ``p``, landmark ``l``) the numbers the robust rule
(:func:`robust_counts`) tests the belief's ``k``-sigma ellipse against:

* the distance ``|l - p|`` and the unit vector ``u`` towards ``l`` (the range);
* the shadows: the shadow of a wall segment ``s = [a, b]`` seen from ``l`` is the set of positions
  whose segment to ``l`` meets ``s``; it is bounded by ``s`` and the two rays ``a + t (a - l)``,
  ``b + t (b - l)`` (``t >= 0``), so it is convex and its nearest point to ``p`` (outside it: ``p``
  sees ``l``) is the nearest point of those three pieces.  Segments that pass within ``1e-9`` m of
  ``l`` (a landmark on a wall) do not occlude it (the line of sight may touch a wall's surface);
* ``m_fov`` [rad], a *bearing* margin: ``fov / 2 - |beta|`` with ``beta`` the bearing of ``l``
  from ``p`` (``inf`` for a 360-degree sensor).  The bearing's linearisation in the pose is the
  second row of the measurement Jacobian ``H`` (``(dy / q, -dx / q, -1)``).

``m_pos`` (:func:`position_margin`, :func:`sensing_margins`), the isotropic *position* margin:
every position ``x`` with ``|x - p| <= m_pos`` is within range of ``l`` and sees it,
``m_pos = min(r - |l - p|, min_s dist(p, shadow_s))``.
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


#: Pair x segment entries per chunk of the shadow distances (memory: ~ 20 numbers each).
_SHADOW_CHUNK = 1 << 18

#: Shadows per measured pair that get a directional test (the nearest ones); the others share
#: one isotropic distance (``GEOM_REST``).
SHADOWS = 2

#: Columns of a sensing geometry row (:func:`sensing_geometry`, one row per measured pair):
#: the usable range, the distance to the landmark and the unit vector towards it, per directional
#: shadow its distance and the unit vector towards its nearest point, the distance to every other
#: shadow, and the bearing margin.  Distances have the margin taken off; a missing shadow is inf
#: with a zero vector.
GEOM_RANGE, GEOM_DIST, GEOM_U = 0, 1, slice(2, 4)
GEOM_SHADOW = tuple((4 + 3 * i, slice(5 + 3 * i, 7 + 3 * i)) for i in range(SHADOWS))
GEOM_REST = 4 + 3 * SHADOWS
GEOM_FOV = GEOM_REST + 1
GEOM_COLUMNS = GEOM_FOV + 1


def _nearest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Nearest points of segments ``a``-``b`` to points ``p`` (..., 2), broadcast."""
    ab = b - a
    L2 = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", p - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return a + t[..., None] * ab


def _nearest_on_ray(p: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Nearest points of rays ``a + t d`` (``t >= 0``) to points ``p``, broadcast."""
    d2 = np.einsum("...i,...i->...", d, d)
    t = np.maximum(np.einsum("...i,...i->...", p - a, d) / np.where(d2 > 0, d2, 1.0), 0.0)
    return a + t[..., None] * d


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points ``p`` (..., 2) to segments ``a``-``b`` (..., 2), broadcast."""
    q = _nearest_on_segment(p, a, b)
    return np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1])


def sensing_geometry(points: np.ndarray, landmarks: np.ndarray, lm_index: np.ndarray, max_range: float,
                     fov: float, occluders: np.ndarray | None = None, headings: np.ndarray | None = None,
                     margin: float = 0.0) -> np.ndarray:
    """The robust rule's geometry of measured pairs (module docstring), ``(V, GEOM_COLUMNS)``:
    ``points`` (V, 2) the poses' positions, ``landmarks`` (L, 2), ``lm_index`` (V,) the landmark of
    each pair, ``occluders`` (M, 2, 2) the wall segments (None: no line of sight test),
    ``headings`` (V,) the poses' headings (needed for a field of view below 360 degrees);
    ``margin`` [m] is taken off the range and every shadow distance (rounding).

    Each segment's shadow is convex (bounded by the segment and two rays), so the nearest point
    ``q`` of a shadow to ``p`` gives the half-plane ``{x : n.(x - p) >= |q - p|}``,
    ``n = (q - p) / |q - p|``, that contains the shadow: the :data:`SHADOWS` nearest shadows are
    kept as ``(|q - p|, n)``, the others as the least distance to them."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    idx = np.asarray(lm_index, dtype=np.int64).reshape(-1)
    lms = np.asarray(landmarks, dtype=float).reshape(-1, 2)
    lm = lms[idx]
    out = np.zeros((len(p), GEOM_COLUMNS))
    out[:, GEOM_RANGE] = max_range - margin
    dl = lm - p
    dist = np.hypot(dl[:, 0], dl[:, 1])
    out[:, GEOM_DIST] = dist
    out[:, GEOM_U] = dl / np.where(dist > 0, dist, 1.0)[:, None]
    for d_col, _ in GEOM_SHADOW:
        out[:, d_col] = np.inf
    out[:, GEOM_REST] = np.inf
    seg = np.zeros((0, 2, 2)) if occluders is None else np.asarray(occluders, dtype=float).reshape(-1, 2, 2)
    if len(seg) and len(p):
        for i in np.unique(idx).tolist():  # per landmark: only the segments that can occlude it
            rows = np.nonzero(idx == i)[0]
            l = lms[i]
            dseg = _point_segment_distance(l[None], seg[:, 0], seg[:, 1])
            near = seg[(dseg > 1e-9) & (dseg <= max_range)]
            if not len(near):
                continue
            a, b = near[None, :, 0], near[None, :, 1]
            step = max(1, _SHADOW_CHUNK // len(near))
            for c0 in range(0, len(rows), step):
                r = rows[c0:c0 + step]
                q = p[r][:, None, :]
                cands = np.stack([_nearest_on_segment(q, a, b), _nearest_on_ray(q, a, a - l),
                                  _nearest_on_ray(q, b, b - l)], axis=2)  # (r, segments, 3, 2)
                vec = cands - q[:, :, None, :]
                dd = np.hypot(vec[..., 0], vec[..., 1])
                j = np.argmin(dd, axis=2)
                d = np.take_along_axis(dd, j[..., None], axis=2)[..., 0]  # (r, segments)
                v = np.take_along_axis(vec, j[..., None, None], axis=2)[:, :, 0, :]
                order = np.argsort(d, axis=1, kind="stable")
                for s_i, (d_col, n_col) in enumerate(GEOM_SHADOW):
                    if s_i >= d.shape[1]:
                        break
                    o = order[:, s_i]
                    ds = d[np.arange(len(r)), o]
                    vs = v[np.arange(len(r)), o]
                    out[r, d_col] = ds - margin
                    out[r, n_col] = vs / np.where(ds > 0, ds, 1.0)[:, None]
                if d.shape[1] > SHADOWS:
                    out[r, GEOM_REST] = d[np.arange(len(r))[:, None], order[:, SHADOWS:]].min(axis=1) - margin
    if fov >= 2.0 * math.pi - 1e-12:
        out[:, GEOM_FOV] = np.inf
    else:
        if headings is None:
            raise ValueError("sensing_margins: a field of view below 360 degrees needs the poses' headings")
        beta = wrap_many(np.arctan2(dl[:, 1], dl[:, 0]) - np.asarray(headings, dtype=float))
        out[:, GEOM_FOV] = fov / 2.0 - np.abs(beta)
    return out


def position_margin(geom: np.ndarray) -> np.ndarray:
    """The isotropic position margin of geometry rows: every position within it of the pose is in
    range and sees the landmark (``min(range - dist, every shadow distance)``)."""
    g = np.asarray(geom, dtype=float).reshape(-1, GEOM_COLUMNS)
    m = g[:, GEOM_RANGE] - g[:, GEOM_DIST]
    for d_col, _ in GEOM_SHADOW:
        m = np.minimum(m, g[:, d_col])
    return np.minimum(m, g[:, GEOM_REST])


def sensing_margins(points: np.ndarray, landmarks: np.ndarray, lm_index: np.ndarray, max_range: float,
                    fov: float, occluders: np.ndarray | None = None,
                    headings: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(m_pos, m_fov)`` of measured pairs (module docstring; :func:`sensing_geometry`'s
    arguments): the isotropic position margin and the bearing margin."""
    g = sensing_geometry(points, landmarks, lm_index, max_range, fov, occluders, headings)
    return position_margin(g), g[:, GEOM_FOV]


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


def robust_counts(P: np.ndarray, geom: np.ndarray, k: float) -> np.ndarray:
    """Which candidate measurements count under the robust rule at predicted covariances ``P``
    ((V, 3, 3), one per candidate with its :func:`sensing_geometry` row): the ``k``-sigma position
    ellipse lies in range and outside every shadow, and the bearing's ``k``-sigma interval in the
    bearing margin (module docstring, "The rule").  With ``s_u = sqrt(u' P u)`` and
    ``s_v = sqrt(v' P v)`` along and across the direction ``u`` to the landmark:

    * range: ``(dist + k s_u)^2 + (k s_v)^2 <= range^2`` (the box) or
      ``dist + k sqrt(lambda_max(P_xy)) <= range`` (the disc): a point ``x = p + d`` of the ellipse
      has ``|u.d| <= k s_u`` and ``|v.d| <= k s_v``, so ``|l - x|^2 = (dist - u.d)^2 + (v.d)^2`` is
      at most the box's left side, and ``|d| <= k sqrt(lambda_max)``;
    * each directional shadow ``(d_s, n_s)``: ``k sqrt(n_s' P n_s) <= d_s`` (the ellipse's extent
      towards the shadow's half-plane);
    * the other shadows: ``k sqrt(lambda_max(P_xy)) <= rest``;
    * bearing: ``k sqrt(J P J') <= m_fov``, ``J`` the bearing's row of ``H`` -- its derivative in the
      pose, ``(dy / q, -dx / q, -1)`` with ``(dx, dy) = dist u`` and ``q = dist^2``.

    Every test is monotone in ``P`` (Loewner order): a measurement counted at ``P`` is counted at
    every smaller covariance."""
    P = np.asarray(P, dtype=float).reshape(-1, 3, 3)
    g = np.asarray(geom, dtype=float).reshape(-1, GEOM_COLUMNS)
    Pxy = P[:, :2, :2]
    u = g[:, GEOM_U]
    v = np.stack([-u[:, 1], u[:, 0]], axis=1)
    su2 = np.einsum("vi,vij,vj->v", u, Pxy, u)
    sv2 = np.einsum("vi,vij,vj->v", v, Pxy, v)
    a, b, c = P[:, 0, 0], P[:, 0, 1], P[:, 1, 1]
    lam = 0.5 * (a + c) + np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
    reach, dist = g[:, GEOM_RANGE], g[:, GEOM_DIST]
    box = (dist + k * np.sqrt(np.maximum(su2, 0.0))) ** 2 + k * k * sv2 <= reach * reach
    disc = dist + k * np.sqrt(lam) <= reach
    ok = (dist < reach) & (box | disc)
    for d_col, n_col in GEOM_SHADOW:
        d, n = g[:, d_col], g[:, n_col]
        var = np.einsum("vi,vij,vj->v", n, Pxy, n)
        ok &= ~np.isfinite(d) | ((d > 0) & (k * k * var <= d * d))
    rest = g[:, GEOM_REST]
    ok &= ~np.isfinite(rest) | ((rest > 0) & (k * k * lam <= rest * rest))
    q = np.maximum(dist * dist, 1e-18)
    J = np.stack([dist * u[:, 1] / q, -dist * u[:, 0] / q, -np.ones(len(g))], axis=1)
    var_b = np.einsum("vi,vij,vj->v", J, P, J)
    m_fov = g[:, GEOM_FOV]
    ok &= ~np.isfinite(m_fov) | ((m_fov > 0) & (k * k * var_b <= m_fov * m_fov))
    return ok
