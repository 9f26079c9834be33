"""The parts of a scenario as frozen dataclasses: the map (obstacles, a ROS occupancy grid), the
robot and its motion noise, the sensor, the landmarks, the initial belief, the battery law, the
safety bound, the sampler and planning values, a tour's visits.  The whole, :class:`Scenario`, is
:mod:`tmpgen.scenario.scenario`'s (its ``with_planning``/``with_safety`` validate through the
reader, which builds these parts: :mod:`.reader`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..names import Name

Point = tuple[float, float]
Pose = tuple[float, float, float]


@dataclass(frozen=True)
class Obstacle:
    """A polygonal obstacle or wall (metres, counter-clockwise or not)."""

    name: Name
    polygon: tuple[Point, ...]


@dataclass(frozen=True)
class RosMap:
    """A ROS map_server occupancy grid (the ``.yaml`` and its image)."""

    yaml_path: Path
    image_path: Path
    resolution: float
    origin: tuple[float, float, float]
    occupied_thresh: float
    free_thresh: float
    negate: bool


@dataclass(frozen=True)
class MapSpec:
    """The known map: an outer boundary with obstacles inside, or a ROS occupancy grid."""

    boundary: tuple[Point, ...] | None
    obstacles: tuple[Obstacle, ...]
    ros_map: RosMap | None = None


@dataclass(frozen=True)
class MotionNoise:
    """Odometry noise in control space, scaled with the step (see ``attachments.models``).

    ``trans``: variance of delta_trans per metre travelled [m^2/m];
    ``drift``: variance of each rotation per metre travelled [rad^2/m];
    ``turn``: variance of a rotation per squared radian turned [rad^2/rad^2].
    """

    trans: float
    drift: float
    turn: float


@dataclass(frozen=True)
class Robot:
    radius: float
    speed: float  # m/s of the real robot, used to report execution time in seconds
    noise: MotionNoise


@dataclass(frozen=True)
class Landmark:
    name: Name
    x: float
    y: float


@dataclass(frozen=True)
class Sensor:
    """Range-bearing sensor: maximum range [m], field of view [deg] and noise std devs."""

    range: float
    fov_deg: float
    range_std: float
    bearing_std_deg: float
    #: the robust sensing model (docs/attachments.md, "Robust sensing"): a measurement counts in
    #: the planning belief only where the whole ``robust_k``-sigma region of the pose measures it;
    #: False (the default for now): wherever the nominal pose does (the paper's model)
    robust: bool = False
    #: the robust model's confidence per counted measurement, as a k of the position ellipse
    #: (None: the 95 % ellipse, k = 2.45, the eta promise the execution check tests by default;
    #: ``tmpgen.belief.belief.sensing_k``); ``safety.k_sigma`` is the collision constraint's
    robust_k: float | None = None

    @property
    def fov(self) -> float:
        return math.radians(self.fov_deg)

    @property
    def Q(self) -> np.ndarray:
        """Measurement noise covariance diag(sigma_r^2, sigma_phi^2)."""
        return np.diag([self.range_std**2, math.radians(self.bearing_std_deg) ** 2])


@dataclass(frozen=True)
class Belief:
    mu0: Pose
    sigma0: tuple[tuple[float, float, float], ...]

    @property
    def Sigma0(self) -> np.ndarray:
        return np.array(self.sigma0, dtype=float)


@dataclass(frozen=True)
class Battery:
    """Battery law d(charge)/dt = -k (c0 - charge); ``battery_down`` once charge < threshold."""

    charge: float
    k: float
    c0: float
    threshold: float

    def charge_after(self, charge: float, dt: float) -> float:
        """Exact solution of the discharge law after ``dt`` time units."""
        return self.c0 - (self.c0 - charge) * math.exp(self.k * dt)

    def time_to_threshold(self, charge: float | None = None) -> float:
        """Time until the charge falls to the threshold, starting at ``charge``."""
        c = self.charge if charge is None else charge
        if c <= self.threshold:
            return 0.0
        if self.k == 0 or c >= self.c0:
            return math.inf
        return math.log((self.c0 - self.threshold) / (self.c0 - c)) / self.k


@dataclass(frozen=True)
class Safety:
    """The collision chance constraint: every planned pose's ``k_sigma`` position ellipse inside
    the safe space (``tmpgen.attachments.chance``; the validator checks the same ``k``).  A file
    gives ``k_sigma`` or ``probability`` (the ellipse's position mass, ``1 - exp(-k^2 / 2)``).
    ``risk``: a path-level bound on the probability that a run touches a wall (docs/validate.md,
    "Path-level risk"): the validator's Boole bound over the plan's checkpoints must not exceed
    it, and ``tmpgen solve`` raises ``k_sigma`` until it does (None: no path-level bound)."""

    k_sigma: float = 3.0
    risk: float | None = None

    @property
    def probability(self) -> float:
        return -math.expm1(-0.5 * self.k_sigma ** 2)


@dataclass(frozen=True)
class SamplerConfig:
    """Knobs of the potential-field RRT (see ``tmpgen.roadmap.sampling``)."""

    step: float = 1.5  # RRT extension step [m]
    landmark_poses: int = 20  # landmark-seeing poses wanted before the field turns to pushing
    pull: float = 0.6  # fraction of the way a sample near a landmark is pulled toward it
    push: float = 0.5  # distance [m] a new node is pushed away once enough poses see landmarks
    field_radius: float | None = None  # radius of a landmark's potential field (default: sensor range)
    connect_radius: float = 4.0  # roadmap edges join nodes at most this far apart [m]
    max_iterations: int = 20000
    goal_bias: float = 0.05
    clearance: float = 0.1  # extra margin [m] beyond the robot radius kept by nodes and edges (not by s, g)
    max_neighbours: int | None = 20  # roadmap: each node keeps its k nearest free neighbours (None: all)


@dataclass(frozen=True)
class Planning:
    poses: int = 40
    delta: float = 1.0
    dfactor: float = 1.0
    horizon: float = 20.0
    eta: float | None = None
    seed: int = 0
    sampler: SamplerConfig = field(default_factory=SamplerConfig)

    @property
    def delta_trans(self) -> float:
        """Length of one belief step, delta_trans = Delta * dFactor [m]."""
        return self.delta * self.dfactor


@dataclass(frozen=True)
class Visit:
    """A pose the robot must reach (issue 27, ``visits:``), in any order.  ``eta``: the trace bound
    at this visit (None: the scenario's ``planning.eta``, which may be None too: no bound);
    ``theta``: the heading at the visit (None: the roadmap's arrival heading, like any pose)."""

    name: Name
    x: float
    y: float
    theta: float | None = None
    eta: float | None = None


#: What ``end:`` may name besides a visit: the goal pose (the default), the start pose, or no
#: constraint on where the robot stops.
END_KEYWORDS = ("goal", "start", "anywhere")
