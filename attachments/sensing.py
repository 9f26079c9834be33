"""Which landmarks a range-bearing sensor measures from a pose.

A landmark at (lx, ly) is measured from pose (x, y, theta) when it is within ``max_range``,
inside the field of view (|bearing| <= fov / 2, bearing wrapped to (-pi, pi]) and the segment
from the robot to the landmark crosses no wall (``line_of_sight``, supplied by the caller so this
library stays independent of any map format).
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
