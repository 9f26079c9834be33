"""A plain attachments model of the (first-tuning) corridor, shared by the attachments tests.

Independent of the bundled scenario file on purpose: these tests pin the library's numerics, not
the scenario's tuning.
"""

from __future__ import annotations

import math

import numpy as np

from tmpgen.attachments import BeliefModel, MotionNoise

SIGMA0 = np.diag([0.01, 0.01, 0.002])


def wall_los(a, b) -> bool:
    """Line of sight blocked by the wall y = 2 for 4 <= x <= 8 (the corridor's first inner wall)."""
    (x0, y0), (x1, y1) = a, b
    if (y0 - 2.0) * (y1 - 2.0) >= 0:
        return True
    x = x0 + (2.0 - y0) * (x1 - x0) / (y1 - y0)
    return not (4.0 <= x <= 8.0)


def corridor_model(**kw) -> BeliefModel:
    """The corridor's sensor and landmarks as a plain model; keywords override fields."""
    base = dict(
        landmarks=((3.0, 3.6), (7.0, 0.4), (11.0, 3.6), (15.0, 0.4)),
        noise=MotionNoise(trans_var=0.004, drift=0.0015, turn=0.01), max_range=2.5,
        fov=math.radians(270), range_std=0.05, bearing_std=math.radians(2.0), line_of_sight=wall_los,
    )
    base.update(kw)
    return BeliefModel(**base)
