"""Stage 1: scenario files.

A scenario YAML file is read into a tree of frozen dataclasses, validated field by field.  Every
error is a :class:`~tmpgen.errors.ScenarioError` naming the file, the field path and the value,
e.g. ``corridor.yaml: sensor.range: must be > 0, got -3``.  The format is documented in
``docs/scenario.md``; :func:`json_schema` returns the matching JSON Schema for editors.

Units: metres, radians for poses and headings, degrees where the field name says ``_deg``,
planning time in the paper's time units (the robot covers ``dfactor`` metres per time unit).
"""

from __future__ import annotations

import difflib
import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import yaml
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon

from .. import limits
from ..errors import InputFileError, NameError_, ScenarioError, excerpt
from ..inputs import describe, resolve_inside
from .geometry import build_world
from ..names import Name, check_unique

Point = tuple[float, float]

#: Largest magnitude of an initial covariance entry [m^2, rad^2]: beyond it EKF products overflow.
SIGMA0_MAX = 1e6
#: Largest motion-noise variance rates, robot.noise.trans [m^2/m] and drift, turn [rad^2/m,
#: rad^2/rad^2]: 1e300 overflows the EKF's covariance to inf and its inverse to a singular matrix,
#: and a heading variance of 100 rad^2 per metre already leaves the EKF's linearisation (measured:
#: singular matrices at drift 1e3).  1e4 (a 100 m standard deviation per metre) and 10 (3 rad per
#: metre) are far beyond any robot.
NOISE_MAX = {"trans": 1e4, "drift": 10.0, "turn": 10.0}
#: Bounds of the sensor's standard deviations (sensor.range_std [m], sensor.bearing_std_deg [deg]):
#: their squares are the measurement noise Q, which the EKF inverts -- 1e-300 squares to 0
#: (singular), 1e300 to inf, and a range std of 0.1 mm already makes the update lose positive
#: definiteness (measured); 1 mm and 0.001 degrees are below any real range-bearing sensor.
SENSOR_STD = (1e-3, 1e6)
#: Largest chance-constraint k_sigma: k^2 overflows past 1e154; a probability below 1 in float
#: arithmetic gives k < 9, so 100 refuses only typing mistakes.
K_SIGMA_MAX = 100.0
#: Largest exponent of the battery law's factor exp(k t) over the horizon or an edge (the
#: compiler writes exp(k * duration) into PDDL; exp(710) overflows).
BATTERY_EXPONENT = 700.0
Pose = tuple[float, float, float]


# --------------------------------------------------------------------------- dataclasses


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


@dataclass(frozen=True)
class Scenario:
    name: Name
    source: str  # file name used in messages
    map: MapSpec
    robot: Robot
    sensor: Sensor
    landmarks: tuple[Landmark, ...]
    belief: Belief
    goal: Pose
    battery: Battery | None
    planning: Planning
    safety: Safety = field(default_factory=Safety)
    #: the tour (issue 27): poses to visit in any order, and where the robot must end
    #: (``goal``, ``start``, ``anywhere`` or a visit's name).  No visits and ``end == "goal"``:
    #: today's single-goal task, every output unchanged.
    visits: tuple[Visit, ...] = ()
    end: str = "goal"

    @property
    def start(self) -> Pose:
        return self.belief.mu0

    @property
    def is_tour(self) -> bool:
        """A task with visits (issue 27), not the single goal."""
        return bool(self.visits)

    def visit_eta(self, v: Visit) -> float | None:
        """The trace bound at visit ``v``: its own ``eta``, else ``planning.eta``."""
        return v.eta if v.eta is not None else self.planning.eta

    def with_planning(self, **changes: Any) -> "Scenario":
        """A copy with some planning values overridden (``None`` values are ignored), validated."""
        changes = {k: v for k, v in changes.items() if v is not None}
        if not changes:
            return self
        data = {f: getattr(self.planning, f) for f in ("poses", "delta", "dfactor", "horizon", "eta", "seed")}
        data.update(changes)
        r = _Reader(self.source)
        planning = _read_planning(r, {**data, "sampler": None}, self.planning.sampler)
        _check_battery_growth(r, self.battery, planning)
        return replace(self, planning=planning)

    def with_sensing(self, robust: bool | None = None, robust_k: float | None = None) -> "Scenario":
        """A copy with the robust sensing model switched on or off and its ``robust_k`` (``None``
        ignored), validated as in a file (``tmpgen solve``'s robust re-plan, names.json's
        ``sensing``)."""
        if robust is None and robust_k is None:
            return self
        s = self.sensor
        raw: dict[str, Any] = {"range": s.range, "fov_deg": s.fov_deg, "range_std": s.range_std,
                               "bearing_std_deg": s.bearing_std_deg, "robust": s.robust if robust is None else robust}
        k = s.robust_k if robust_k is None else robust_k
        if k is not None and raw["robust"]:
            raw["robust_k"] = k
        return replace(self, sensor=_read_sensor(_Reader(self.source), raw))

    def with_safety(self, k_sigma: float | None = None) -> "Scenario":
        """A copy with ``safety.k_sigma`` overridden (``None`` ignored), validated as in a file."""
        if k_sigma is None:
            return self
        return replace(self, safety=_read_safety(_Reader(self.source), {"k_sigma": k_sigma, "risk": self.safety.risk}))


# --------------------------------------------------------------------------- reading


class _Reader:
    """Field-path aware accessors that raise ScenarioError with file, path and value.

    ``provenance`` maps field paths (``sensor``, ``sensor.range``, ``landmarks``...) to the file
    that set them (see ``extends``); an error names the file of the longest matching path, so a
    bad value inherited from a base scenario is reported against the base file.
    """

    def __init__(self, source: str, provenance: dict[str, Path] | None = None):
        self.source = source
        self.provenance = provenance or {}

    def origin(self, path: str) -> Path | None:
        """The file that set field ``path`` (or the closest enclosing field), if known."""
        best: str | None = None
        for key in self.provenance:
            if path == key or path.startswith((f"{key}.", f"{key}[", f"{key}(")):
                if best is None or len(key) > len(best):
                    best = key
        return None if best is None else self.provenance[best]

    def fail(self, path: str, message: str) -> ScenarioError:
        origin = self.origin(path) if path else None
        return ScenarioError(origin.name if origin is not None else self.source, path, message)

    def mapping(self, value: Any, path: str, *, allowed: set[str] | None = None, whole_file: bool = False) -> dict:
        if not isinstance(value, dict):
            if not path or whole_file:  # a whole file's contents: described, never quoted
                raise self.fail(path, f"the top level must be a mapping of fields, got {describe(value)}")
            raise self.fail(path, f"must be a mapping, got {excerpt(value)}")
        bad_keys = sorted((k for k in value if not isinstance(k, str)), key=repr)
        if bad_keys:
            raise self.fail(path, f"field names must be strings, got {excerpt(bad_keys[0])}")
        if allowed is not None:
            unknown = sorted(set(value) - allowed)
            if unknown:
                hint = difflib.get_close_matches(unknown[0], sorted(allowed), n=1)
                did = f"did you mean {excerpt(hint[0])}? " if hint else ""
                key = _short_key(unknown[0])
                raise self.fail(
                    f"{path}.{key}" if path else key,
                    f"unknown field ({did}allowed: {', '.join(sorted(allowed))})",
                )
        return value

    def required(self, d: dict, key: str, path: str) -> Any:
        if key not in d or d[key] is None:
            raise self.fail(_join(path, key), "is required")
        return d[key]

    def number(self, value: Any, path: str, *, gt: float | None = None, ge: float | None = None,
               le: float | None = None, lt: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(path, f"must be a number, got {excerpt(value)}{_yaml_float_hint(value)}")
        try:
            v = float(value)
        except OverflowError:  # an integer beyond float range (YAML ints are unbounded)
            raise self.fail(path, f"must be finite, got {excerpt(value)}") from None
        if not math.isfinite(v):
            raise self.fail(path, f"must be finite, got {excerpt(value)}")
        if gt is not None and not v > gt:
            raise self.fail(path, f"must be > {_fmt(gt)}, got {_fmt(value)}")
        if ge is not None and not v >= ge:
            raise self.fail(path, f"must be >= {_fmt(ge)}, got {_fmt(value)}")
        if lt is not None and not v < lt:
            raise self.fail(path, f"must be < {_fmt(lt)}, got {_fmt(value)}")
        if le is not None and not v <= le:
            raise self.fail(path, f"must be <= {_fmt(le)}, got {_fmt(value)}")
        return v

    def integer(self, value: Any, path: str, *, ge: int | None = None, le: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(path, f"must be an integer, got {excerpt(value)}")
        if ge is not None and value < ge:
            raise self.fail(path, f"must be >= {ge}, got {excerpt(value)}")
        if le is not None and value > le:
            raise self.fail(path, f"must be <= {le}, got {excerpt(value)}")
        return value

    def vector(self, value: Any, path: str, n: int, *, bound: float | None = None) -> tuple[float, ...]:
        """``n`` finite numbers, each at most ``bound`` in magnitude when given."""
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(path, f"must be a list of {n} numbers, got {excerpt(value)}")
        lo = None if bound is None else -bound
        return tuple(self.number(v, f"{path}[{i}]", ge=lo, le=bound) for i, v in enumerate(value))

    def name(self, value: Any, path: str) -> Name:
        try:
            return Name(value, what="name")
        except NameError_ as exc:
            raise self.fail(path, str(exc).removeprefix("name: ")) from None

    def points(self, value: Any, path: str, *, min_len: int = 3) -> tuple[Point, ...]:
        if not isinstance(value, (list, tuple)) or len(value) < min_len:
            raise self.fail(path, f"must be a list of at least {min_len} [x, y] points, got {excerpt(value)}")
        return tuple(self.vector(p, f"{path}[{i}]", 2, bound=limits.COORDINATE)  # type: ignore[misc]
                     for i, p in enumerate(value))


_SCI = re.compile(r"([-+]?[0-9]+)(\.[0-9]*)?([eE])([-+]?)([0-9]+)")  # with fullmatch


def _yaml_float_hint(value: Any) -> str:
    """YAML 1.1 (PyYAML) reads ``1e-7`` and ``1.0e300`` as text: it wants a dot in the mantissa
    and a sign in the exponent.  The spelling it reads as the number the user meant, or ''."""
    m = _SCI.fullmatch(value.strip()) if isinstance(value, str) else None
    if m is None:
        return ""
    whole, frac, e, sign, exp = m.groups()
    return f" (YAML reads {value.strip()} as text: write {whole}{frac or '.0'}{e}{sign or '+'}{exp})"


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _short_key(key: str) -> str:
    """A field name as it may appear in a field path of a message (cut when absurdly long)."""
    from ..limits import EXCERPT

    return key if len(key) <= EXCERPT else key[:EXCERPT] + "..."


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return str(int(v))
    return excerpt(v) if not isinstance(v, str) else str(v)


def _read_map(r: _Reader, raw: Any, base_dir: Path, root: Path | None) -> MapSpec:
    m = r.mapping(raw, "map", allowed={"boundary", "obstacles", "ros_map"})
    if "ros_map" in m and m["ros_map"] is not None:
        if m.get("boundary") is not None or m.get("obstacles"):
            raise r.fail("map.ros_map", "cannot be combined with map.boundary or map.obstacles")

        return MapSpec(boundary=None, obstacles=(), ros_map=read_ros_map_yaml(r, m["ros_map"], base_dir, root))
    boundary = r.points(r.required(m, "boundary", "map"), "map.boundary")
    obstacles = []
    raw_obs = m.get("obstacles") or []
    if not isinstance(raw_obs, list):
        raise r.fail("map.obstacles", f"must be a list, got {excerpt(raw_obs)}")
    for i, o in enumerate(raw_obs):
        p = f"map.obstacles[{i}]"
        o = r.mapping(o, p, allowed={"name", "polygon"})
        name = r.name(o.get("name", f"obstacle{i}"), f"{p}.name")
        obstacles.append(Obstacle(name, r.points(r.required(o, "polygon", p), f"{p}.polygon")))
    try:
        check_unique([o.name for o in obstacles], what="obstacle names")
    except NameError_ as exc:
        raise r.fail("map.obstacles", str(exc)) from None
    return MapSpec(boundary=boundary, obstacles=tuple(obstacles))


def _read_robot(r: _Reader, raw: Any) -> Robot:
    d = r.mapping(raw, "robot", allowed={"radius", "speed", "noise"})
    n = r.mapping(r.required(d, "noise", "robot"), "robot.noise", allowed={"trans", "drift", "turn"})
    noise = MotionNoise(
        trans=r.number(r.required(n, "trans", "robot.noise"), "robot.noise.trans", ge=0, le=NOISE_MAX["trans"]),
        drift=r.number(r.required(n, "drift", "robot.noise"), "robot.noise.drift", ge=0, le=NOISE_MAX["drift"]),
        turn=r.number(n.get("turn", 0.0), "robot.noise.turn", ge=0, le=NOISE_MAX["turn"]),
    )
    if noise.trans == 0 and noise.drift == 0:
        raise r.fail("robot.noise", "trans and drift cannot both be 0 (the belief would never grow)")
    return Robot(
        radius=r.number(r.required(d, "radius", "robot"), "robot.radius", gt=0),
        speed=r.number(d.get("speed", 0.5), "robot.speed", gt=0),
        noise=noise,
    )


def _read_sensor(r: _Reader, raw: Any) -> Sensor:
    d = r.mapping(raw, "sensor", allowed={"range", "fov_deg", "range_std", "bearing_std_deg", "robust", "robust_k"})
    robust = d.get("robust", False)
    if not isinstance(robust, bool):
        raise r.fail("sensor.robust", f"must be true or false, got {excerpt(robust)}")
    robust_k = None
    if d.get("robust_k") is not None:
        robust_k = r.number(d["robust_k"], "sensor.robust_k", gt=0, le=10)
        if not robust:
            raise r.fail("sensor.robust_k", f"is the robust sensing model's confidence and needs sensor.robust: true, "
                                            f"got robust_k {excerpt(d['robust_k'])} with robust false")
    return Sensor(
        robust=robust,
        robust_k=robust_k,
        range=r.number(r.required(d, "range", "sensor"), "sensor.range", gt=0),
        fov_deg=r.number(d.get("fov_deg", 360.0), "sensor.fov_deg", gt=0, le=360),
        range_std=r.number(r.required(d, "range_std", "sensor"), "sensor.range_std", ge=SENSOR_STD[0],
                           le=SENSOR_STD[1]),
        bearing_std_deg=r.number(r.required(d, "bearing_std_deg", "sensor"), "sensor.bearing_std_deg",
                                 ge=SENSOR_STD[0], le=SENSOR_STD[1]),
    )


def _read_landmarks(r: _Reader, raw: Any) -> tuple[Landmark, ...]:
    if not isinstance(raw, list):
        raise r.fail("landmarks", f"must be a list, got {excerpt(raw)}")
    out = []
    for i, lm in enumerate(raw):
        p = f"landmarks[{i}]"
        lm = r.mapping(lm, p, allowed={"name", "x", "y"})
        out.append(Landmark(
            name=r.name(r.required(lm, "name", p), f"{p}.name"),
            x=r.number(r.required(lm, "x", p), f"{p}.x", ge=-limits.COORDINATE, le=limits.COORDINATE),
            y=r.number(r.required(lm, "y", p), f"{p}.y", ge=-limits.COORDINATE, le=limits.COORDINATE),
        ))
    for i, lm in enumerate(out):
        if _NODE_NAME.fullmatch(lm.name):
            raise r.fail(f"landmarks[{i}].name",
                         f"{excerpt(lm.name)} is reserved for roadmap poses (s, g, wp1, wp2, ...)")
    try:
        check_unique([lm.name for lm in out], what="landmark names")
    except NameError_ as exc:
        raise r.fail("landmarks", str(exc)) from None
    return tuple(out)


def _read_belief(r: _Reader, raw: Any) -> Belief:
    d = r.mapping(raw, "belief", allowed={"mu0", "sigma0"})
    mu0 = r.vector(r.required(d, "mu0", "belief"), "belief.mu0", 3, bound=limits.COORDINATE)
    raw_s = r.required(d, "sigma0", "belief")
    if not isinstance(raw_s, list) or len(raw_s) != 3:
        raise r.fail("belief.sigma0", f"must be a 3x3 matrix (list of 3 rows), got {excerpt(raw_s)}")
    rows = tuple(r.vector(row, f"belief.sigma0[{i}]", 3) for i, row in enumerate(raw_s))
    S = np.array(rows)
    if np.abs(S).max() > SIGMA0_MAX:
        raise r.fail("belief.sigma0", f"entries must be at most {SIGMA0_MAX:g} in magnitude (a standard "
                                      f"deviation of 1 km or 1000 rad), got {excerpt(raw_s)}")
    if not np.allclose(S, S.T, rtol=0, atol=1e-12):
        raise r.fail("belief.sigma0", f"must be symmetric, got {excerpt(raw_s)}")
    try:
        smallest = float(np.linalg.eigvalsh(S).min())
    except np.linalg.LinAlgError:
        smallest = math.nan
    if not smallest > 0:
        raise r.fail("belief.sigma0", f"must be positive definite, got {excerpt(raw_s)}")
    return Belief(mu0=mu0, sigma0=rows)  # type: ignore[arg-type]


def _read_battery(r: _Reader, raw: Any) -> Battery | None:
    if raw is None:
        return None
    d = r.mapping(raw, "battery", allowed={"charge", "k", "c0", "threshold"})
    charge = r.number(r.required(d, "charge", "battery"), "battery.charge", ge=0, le=100)
    b = Battery(
        charge=charge,
        k=r.number(d.get("k", 0.11), "battery.k", ge=0),
        c0=r.number(d.get("c0", 101.0), "battery.c0", gt=100),
        threshold=r.number(d.get("threshold", 20.0), "battery.threshold", ge=0, lt=100),
    )
    if b.charge <= b.threshold:
        raise r.fail("battery.charge", f"must be above battery.threshold ({_fmt(b.threshold)}), got {_fmt(charge)}")
    return b


def _read_safety(r: _Reader, raw: Any) -> Safety:
    if raw is None:
        return Safety()
    d = r.mapping(raw, "safety", allowed={"k_sigma", "probability", "risk"})
    risk = None if d.get("risk") is None else r.number(d["risk"], "safety.risk", gt=0, lt=1)
    if "k_sigma" in d and "probability" in d:
        raise r.fail("safety", f"give k_sigma or probability, not both, got {_fmt(d)}")
    if "probability" in d:
        p = r.number(d["probability"], "safety.probability", gt=0, lt=1)
        k = math.sqrt(-2.0 * math.log1p(-p))
        if not k > 0:  # a probability so small that k^2 / 2 underflows
            raise r.fail("safety.probability", f"must be at least 1e-300, got {_fmt(p)}")
        return Safety(k_sigma=k, risk=risk)
    k = r.number(d.get("k_sigma", Safety.k_sigma), "safety.k_sigma", gt=0, le=K_SIGMA_MAX)
    if not k * k > 0:
        raise r.fail("safety.k_sigma", f"must be at least 1e-150 (its square underflows), got {_fmt(k)}")
    return Safety(k_sigma=k, risk=risk)


def _read_sampler(r: _Reader, raw: Any, base: SamplerConfig) -> SamplerConfig:
    if raw is None:
        return base
    keys = {"step", "landmark_poses", "pull", "push", "field_radius", "connect_radius", "max_iterations", "goal_bias",
            "clearance", "max_neighbours"}
    d = r.mapping(raw, "planning.sampler", allowed=keys)
    p = "planning.sampler"
    fr = d.get("field_radius", base.field_radius)
    k = d.get("max_neighbours", base.max_neighbours)  # null: no cap
    return SamplerConfig(
        step=r.number(d.get("step", base.step), f"{p}.step", gt=0),
        landmark_poses=r.integer(d.get("landmark_poses", base.landmark_poses), f"{p}.landmark_poses", ge=0),
        pull=r.number(d.get("pull", base.pull), f"{p}.pull", ge=0, le=1),
        push=r.number(d.get("push", base.push), f"{p}.push", ge=0),
        field_radius=None if fr is None else r.number(fr, f"{p}.field_radius", gt=0),
        connect_radius=r.number(d.get("connect_radius", base.connect_radius), f"{p}.connect_radius", gt=0),
        max_iterations=r.integer(d.get("max_iterations", base.max_iterations), f"{p}.max_iterations", ge=1),
        goal_bias=r.number(d.get("goal_bias", base.goal_bias), f"{p}.goal_bias", ge=0, le=1),
        clearance=r.number(d.get("clearance", base.clearance), f"{p}.clearance", ge=0),
        max_neighbours=None if k is None else r.integer(k, f"{p}.max_neighbours", ge=1),
    )


def _read_planning(r: _Reader, raw: Any, base_sampler: SamplerConfig | None = None) -> Planning:
    d = r.mapping(raw if raw is not None else {}, "planning",
                  allowed={"poses", "delta", "dfactor", "horizon", "eta", "seed", "sampler"})
    default = Planning()
    eta = d.get("eta")
    planning = Planning(
        poses=r.integer(d.get("poses", default.poses), "planning.poses", ge=2, le=limits.POSES),
        delta=r.number(d.get("delta", default.delta), "planning.delta", gt=0),
        dfactor=r.number(d.get("dfactor", default.dfactor), "planning.dfactor", gt=0),
        horizon=r.number(d.get("horizon", default.horizon), "planning.horizon", gt=0),
        eta=None if eta is None else r.number(eta, "planning.eta", gt=0),
        seed=r.integer(d.get("seed", default.seed), "planning.seed", ge=0),
        sampler=_read_sampler(r, d.get("sampler"), base_sampler or SamplerConfig()),
    )
    _check_planning_sizes(r, planning)
    return planning


def _check_planning_sizes(r: _Reader, p: Planning) -> None:
    """Bound the sizes planning values imply before anything is allocated (``tmpgen.limits``):
    the belief steps of a roadmap edge, ceil(connect_radius / (Delta * dFactor)), and the
    horizon's steps, floor(T / Delta).  ``planning.delta: 1e-7`` would otherwise ask the belief
    layer for tens of GiB."""
    dt = p.delta_trans
    if not dt > 0:
        raise r.fail("planning.dfactor", f"Delta * dFactor = {_fmt(p.delta)} * {_fmt(p.dfactor)} underflows to 0")
    steps = p.sampler.connect_radius / dt
    if not steps <= limits.STEPS_PER_EDGE:
        raise r.fail("planning.delta", f"{_fmt(p.delta)} (with dfactor {_fmt(p.dfactor)}) gives {steps:.3g} belief "
                                       f"steps on an edge of sampler.connect_radius = {_fmt(p.sampler.connect_radius)} "
                                       f"m; at most {limits.STEPS_PER_EDGE} are allowed (raise Delta or dFactor)")
    h = p.horizon / p.delta
    if not h <= limits.HORIZON_STEPS:
        raise r.fail("planning.horizon", f"{_fmt(p.horizon)} is {h:.3g} steps of Delta = {_fmt(p.delta)}; at most "
                                         f"{limits.HORIZON_STEPS} are allowed")


_TOP = {"name", "map", "robot", "sensor", "landmarks", "belief", "goal", "battery", "planning", "safety",
        "visits", "end"}

#: Node names the sampler gives roadmap poses; a landmark may not use one (they share PDDL objects).
_NODE_NAME = re.compile(r"s|g|wp[0-9]+", re.IGNORECASE)  # with fullmatch


def scenario_from_dict(data: Any, *, source: str = "<scenario>", base_dir: Path | None = None,
                       provenance: dict[str, Path] | None = None) -> Scenario:
    """Validate a parsed YAML document and build the :class:`Scenario`.

    ``provenance`` (field path -> file, as built by :func:`load_scenario` for ``extends``) decides
    which file an error names and which directory a ``map.ros_map`` path is relative to.
    """
    r = _Reader(source, provenance)
    if isinstance(data, dict) and "extends" in data:
        raise r.fail("extends", "is resolved by load_scenario(path); scenario_from_dict needs the merged document")
    d = r.mapping(data, "", allowed=_TOP)
    map_origin = r.origin("map.ros_map")
    top = base_dir or Path.cwd()
    map_dir = map_origin.parent if map_origin is not None else top
    map_root = _root_of(map_origin, top) if map_origin is not None else top
    scenario = Scenario(
        name=r.name(r.required(d, "name", ""), "name"),
        source=source,
        map=_read_map(r, r.required(d, "map", ""), map_dir, map_root),
        robot=_read_robot(r, r.required(d, "robot", "")),
        sensor=_read_sensor(r, r.required(d, "sensor", "")),
        landmarks=_read_landmarks(r, r.required(d, "landmarks", "")),
        belief=_read_belief(r, r.required(d, "belief", "")),
        goal=r.vector(r.required(d, "goal", ""), "goal", 3, bound=limits.COORDINATE),  # type: ignore[arg-type]
        battery=_read_battery(r, d.get("battery")),
        planning=_read_planning(r, d.get("planning")),
        safety=_read_safety(r, d.get("safety")),
    )
    if "end" in d and "visits" not in d:
        raise r.fail("end", f"needs visits: (without them the task ends at goal), got {excerpt(d['end'])}")
    if "visits" in d:
        visits = _read_visits(r, d.get("visits"), scenario.landmarks)
        scenario = replace(scenario, visits=visits, end=_read_end(r, d.get("end", "goal"), visits))

    _check_battery_growth(r, scenario.battery, scenario.planning)
    check_scenario_geometry(r, scenario)
    return scenario


def _read_visits(r: _Reader, raw: Any, landmarks: tuple[Landmark, ...]) -> tuple[Visit, ...]:
    """``visits: [{name, x, y, theta?, eta?}]``: at least one; names are PDDL identifiers (they
    name roadmap nodes), unique, not a reserved node name (s, g, wpN) nor a landmark's."""
    if not isinstance(raw, list) or not raw:
        raise r.fail("visits", f"must be a non-empty list of poses {{name, x, y}}, got {excerpt(raw)}")
    if len(raw) > limits.VISITS:
        raise r.fail("visits", f"at most {limits.VISITS} visits are allowed (the planners' visited sets are "
                               f"bit masks), got {len(raw)}")
    out = []
    for i, v in enumerate(raw):
        p = f"visits[{i}]"
        v = r.mapping(v, p, allowed={"name", "x", "y", "theta", "eta"})
        out.append(Visit(
            name=r.name(r.required(v, "name", p), f"{p}.name"),
            x=r.number(r.required(v, "x", p), f"{p}.x", ge=-limits.COORDINATE, le=limits.COORDINATE),
            y=r.number(r.required(v, "y", p), f"{p}.y", ge=-limits.COORDINATE, le=limits.COORDINATE),
            theta=None if v.get("theta") is None else r.number(v["theta"], f"{p}.theta", ge=-limits.COORDINATE,
                                                                le=limits.COORDINATE),
            eta=None if v.get("eta") is None else r.number(v["eta"], f"{p}.eta", gt=0),
        ))
    lm_names = {lm.name.lower() for lm in landmarks}
    first: dict[str, int] = {}
    for i, v in enumerate(out):
        j = first.setdefault(v.name.lower(), i)
        if j != i:
            raise r.fail(f"visits[{i}].name", f"duplicate visit name {excerpt(v.name)} (visits[{j}] has it; "
                                              f"PDDL names ignore case)")
    for i, v in enumerate(out):
        if _NODE_NAME.fullmatch(v.name) or v.name.lower() in END_KEYWORDS:
            raise r.fail(f"visits[{i}].name",
                         f"{excerpt(v.name)} is reserved (roadmap poses s, g, wp1, ...; end: goal, start, anywhere)")
        if v.name.lower() in lm_names:
            raise r.fail(f"visits[{i}].name", f"{excerpt(v.name)} is already a landmark's name")
    try:
        check_unique([v.name for v in out], what="visit names")
    except NameError_ as exc:
        raise r.fail("visits", str(exc)) from None
    return tuple(out)


def _read_end(r: _Reader, raw: Any, visits: tuple[Visit, ...]) -> str:
    """``end:``: ``goal`` (default), ``start``, ``anywhere`` or the name of a visit."""
    names = {v.name.lower(): v.name for v in visits}
    if isinstance(raw, str) and raw in END_KEYWORDS:
        return raw
    if isinstance(raw, str) and raw.lower() in names:
        return names[raw.lower()]
    choices = ", ".join((*END_KEYWORDS, *(v.name for v in visits)))
    hint = difflib.get_close_matches(raw, [*END_KEYWORDS, *names.values()], n=1) if isinstance(raw, str) else []
    more = f" (did you mean {hint[0]!r}?)" if hint else ""
    raise r.fail("end", f"must be one of {choices}, got {excerpt(raw)}{more}")


def _check_battery_growth(r: _Reader, battery: Battery | None, p: Planning) -> None:
    """The battery law's factor exp(k t) must stay finite over the horizon and over the longest
    edge the sampler makes (``BATTERY_EXPONENT``): ``battery.k: 1.0e+300`` would otherwise
    overflow in the compiler."""
    if battery is None or battery.k == 0:
        return
    t = max(p.horizon, p.sampler.connect_radius / p.dfactor)
    if not battery.k * t <= BATTERY_EXPONENT:
        raise r.fail("battery.k", f"{_fmt(battery.k)} makes the discharge factor exp(k t) overflow within "
                                  f"t = {t:.3g} time units (the horizon or the longest edge); k * t must be at "
                                  f"most {BATTERY_EXPONENT:g}")


# --------------------------------------------------------------------------- the map and its geometry
# (the reader's side: field paths and ScenarioError; the geometry itself is tmpgen.scenario.geometry's)


def read_ros_map_yaml(r: _Reader, value: Any, base_dir: Path, root: Path | None) -> RosMap:
    """Read a map_server ``.yaml`` (named relative to ``base_dir``, the folder of the scenario
    file that sets it) and check its fields; the file and its image must be inside ``root``
    (:func:`tmpgen.inputs.resolve_inside`; None: a bundled scenario's map, not restricted)."""
    if not isinstance(value, str):
        raise r.fail("map.ros_map", f"must be the path of a map_server .yaml file, got {excerpt(value)}")
    path = _named(r, "map.ros_map", value, base_dir, root)
    meta = _read_named(r, "map.ros_map", value, path, limits.MAP_YAML_BYTES, "map_server .yaml file",
                       parse_errors_here=True)
    p = f"map.ros_map({path.name})"
    meta = r.mapping(meta, p, whole_file=True)
    image = meta.get("image")
    if not isinstance(image, str):
        raise r.fail(f"{p}.image", f"must be an image file name, got {excerpt(image)}")
    image_path = _named(r, f"{p}.image", image, path.parent, root)
    if not image_path.exists():
        raise r.fail(f"{p}.image", f"file not found: {excerpt(image)}")
    if not image_path.is_file():
        raise r.fail(f"{p}.image", f"not a regular file: {excerpt(image)}")
    occ = r.number(meta.get("occupied_thresh", 0.65), f"{p}.occupied_thresh", gt=0, lt=1)
    free = r.number(meta.get("free_thresh", 0.196), f"{p}.free_thresh", gt=0, lt=1)
    if free >= occ:
        raise r.fail(f"{p}.free_thresh", f"must be < occupied_thresh ({occ}), got {free}")
    origin = r.vector(r.required(meta, "origin", p), f"{p}.origin", 3, bound=limits.COORDINATE)
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise r.fail(f"{p}.negate", f"must be 0 or 1, got {excerpt(negate)}")
    return RosMap(
        yaml_path=path, image_path=image_path,
        resolution=r.number(r.required(meta, "resolution", p), f"{p}.resolution", gt=0, le=limits.COORDINATE
                            / math.sqrt(limits.IMAGE_PIXELS)),
        origin=origin,  # type: ignore[arg-type]
        occupied_thresh=occ, free_thresh=free, negate=bool(negate),
    )


def check_map_polygons(r: _Reader, spec: MapSpec) -> None:
    """Boundary and obstacles must be valid simple polygons, obstacles inside the boundary."""
    if spec.ros_map is not None or spec.boundary is None:
        return
    outer = _checked_polygon(r, spec.boundary, "map.boundary", "the boundary")
    for i, o in enumerate(spec.obstacles):
        path = f"map.obstacles[{i}].polygon"
        poly = _checked_polygon(r, o.polygon, path, f"obstacle {o.name}")
        if not outer.covers(poly):
            where = "outside" if not outer.intersects(poly) else "partly outside"
            raise r.fail(path, f"obstacle {o.name} is {where} map.boundary, got {_pts(o.polygon)}")


def _checked_polygon(r: _Reader, points: tuple, path: str, what: str) -> Polygon:
    poly = Polygon(points)
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        raise r.fail(path, f"{what} is not a valid simple polygon ({reason}), got {_pts(points)}")
    if poly.area <= 0:
        raise r.fail(path, f"{what} has zero area, got {_pts(points)}")
    return poly


def _pts(points: tuple) -> str:
    return "[" + ", ".join(f"[{x:g}, {y:g}]" for x, y in points) + "]"


def check_scenario_geometry(r: _Reader, s: Scenario) -> None:
    """Start, goal and landmarks must make sense on the map (named errors otherwise)."""
    check_map_polygons(r, s.map)
    world = build_world(s.map, s.robot.radius)
    if world.free.is_empty or world.free.area <= 0:
        raise r.fail("map", "has no free space (do the obstacles cover the whole boundary?)")
    if world.safe.is_empty:
        raise r.fail("robot.radius", f"the robot does not fit anywhere in the map, got {s.robot.radius}")
    x, y, _ = s.belief.mu0
    if not world.pose_free(x, y):
        raise r.fail("belief.mu0", f"start ({x}, {y}) is not collision-free for a robot of radius {s.robot.radius}")
    gx, gy, _ = s.goal
    if not world.pose_free(gx, gy):
        raise r.fail("goal", f"goal ({gx}, {gy}) is not collision-free for a robot of radius {s.robot.radius}")
    if math.hypot(gx - x, gy - y) < 1e-9:
        raise r.fail("goal", f"goal ({gx}, {gy}) is the start pose")
    for i, v in enumerate(s.visits):
        if not world.pose_free(v.x, v.y):
            raise r.fail(f"visits[{i}]", f"visit {v.name} at ({v.x:g}, {v.y:g}) is not collision-free for a "
                                         f"robot of radius {s.robot.radius}")
        for what, (px, py) in (("the start pose", (x, y)), ("the goal pose", (gx, gy))):
            if math.hypot(v.x - px, v.y - py) < 1e-9:
                raise r.fail(f"visits[{i}]", f"visit {v.name} at ({v.x:g}, {v.y:g}) is {what}")
        for j, w in enumerate(s.visits[:i]):
            if math.hypot(v.x - w.x, v.y - w.y) < 1e-9:
                raise r.fail(f"visits[{i}]", f"visit {v.name} at ({v.x:g}, {v.y:g}) is visit {w.name}'s pose")
    minx, miny, maxx, maxy = world.bounds
    for i, lm in enumerate(s.landmarks):
        if not world.free.covers(ShapelyPoint(lm.x, lm.y)):
            outside = not (minx <= lm.x <= maxx and miny <= lm.y <= maxy) or \
                world.free.convex_hull.disjoint(ShapelyPoint(lm.x, lm.y))
            where = "outside the map" if outside else "not in the map's free space (inside an obstacle?)"
            raise r.fail(f"landmarks[{i}]", f"landmark {lm.name} at ({lm.x:g}, {lm.y:g}) is {where}")


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file.  A bare name (``corridor``) means a bundled one.

    A file may start from another one with ``extends: other.yaml`` (relative to the file, inside
    its folder: :func:`tmpgen.inputs.resolve_inside`) or ``extends: office`` (a bundled name): the
    two documents are deep-merged, mappings key by key, every other value (lists included)
    replaced by the extending file's.  Chains are allowed, cycles are refused.
    """
    from os import PathLike

    from ..arguments import check_type

    check_type("load_scenario", "path", path, (str, PathLike), "a scenario path or a bundled name")
    p = resolve_scenario_path(path)
    if not p.exists() and not p.suffix:
        names = ", ".join(sorted(bundled_scenarios()))
        raise ScenarioError(str(path), "", f"no such file and no bundled scenario of that name (bundled: {names})")
    data, provenance = _load_tree(p, ())
    return scenario_from_dict(data, source=p.name, base_dir=p.parent, provenance=provenance)


def _load_tree(p: Path, chain: tuple[Path, ...]) -> tuple[dict, dict[str, Path]]:
    """The merged document of ``p`` and its ``extends`` ancestors, with each field's file."""
    return _tree_of(_read_yaml(p), p, chain, p.parent)


def _root_of(file: Path, root: Path | None) -> Path | None:
    """The folder ``file``'s paths must stay in: ``root`` (the folder of the scenario the user
    gave: :mod:`tmpgen.inputs`), or None for a bundled file (package data, trusted: its paths are
    only resolved, wherever an installer put -- or linked -- the files)."""
    from importlib.resources import files

    dirs = {Path(os.path.realpath(str(files("tmpgen.scenarios"))))}
    dirs.update(Path(os.path.realpath(f)).parent for f in bundled_scenarios().values())
    real = Path(os.path.realpath(file))
    return None if any(d in real.parents for d in dirs) else root


def _tree_of(data: Any, p: Path, chain: tuple[Path, ...], root: Path | None) -> tuple[dict, dict[str, Path]]:
    """:func:`_load_tree` of the document ``data`` read from ``p``; every ``extends`` inside
    ``root`` (:func:`_root_of`)."""
    root = _root_of(p, root)
    r = _Reader(p.name)
    d = r.mapping(data, "")
    if "extends" not in d:
        return d, _provenance(d, p, "")
    parent_name = d["extends"]
    if not isinstance(parent_name, str) or not parent_name:
        raise r.fail("extends", f"must be the path of a scenario file or a bundled name, got {excerpt(parent_name)}")
    parent = _named(r, "extends", parent_name, p.parent, root, bundled=bundled_scenarios())
    here = p.resolve()
    if parent in (*chain, here):
        cycle = " -> ".join(q.name for q in (*chain, here, parent))
        raise r.fail("extends", f"cycle of extends: {cycle}")
    if not parent.exists() and re.fullmatch(r"[A-Za-z0-9_-]+", parent_name):
        names = sorted(bundled_scenarios())
        hint = difflib.get_close_matches(parent_name, names, n=1)
        did = f"did you mean {excerpt(hint[0])}? " if hint else ""
        raise r.fail("extends", f"{excerpt(parent_name)} is neither a file in the folder nor a bundled scenario "
                                f"({did}bundled: {', '.join(names)})")
    data = _read_named(r, "extends", parent_name, parent, limits.SCENARIO_BYTES, "scenario file")
    base, base_prov = _tree_of(data, parent, (*chain, here), root)
    child = {k: v for k, v in d.items() if k != "extends"}
    return _merge(base, base_prov, child, p, "")


def _named(r: _Reader, field: str, value: str, folder: Path, root: Path | None, *,
           bundled: dict[str, Path] | None = None) -> Path:
    """:func:`tmpgen.inputs.resolve_inside` with its refusal worded against ``field`` of ``r``'s
    file; ``root`` None (a bundled file): resolved without the policy."""
    if root is None:
        if bundled is not None and value in bundled and not (folder / value).is_file():
            return Path(os.path.realpath(bundled[value]))
        return Path(os.path.realpath(folder / value))
    try:
        return resolve_inside(value, folder, root=root, bundled=bundled)
    except InputFileError as exc:
        raise r.fail(field, str(exc)) from None


def _read_named(r: _Reader, field: str, value: str, path: Path, limit: int, what: str, *,
                parse_errors_here: bool = False) -> Any:
    """The YAML document of ``path``, which ``field`` of ``r``'s file names as ``value``: a file
    that cannot be read (missing, a directory, a FIFO, too large, not UTF-8) is reported against
    that field; a parse error names ``path`` itself (a scenario of the ``extends`` chain), or that
    field too with ``parse_errors_here`` (a map_server file)."""
    from ..fileio import read_text

    try:
        text = read_text(path, limit, what)
    except InputFileError as exc:
        why = str(exc)
        if why.startswith("is "):
            raise r.fail(field, f"{excerpt(value)} {why}") from None
        raise r.fail(field, f"cannot read {excerpt(value)}: {why.removeprefix('cannot read file: ')}") from None
    try:
        return load_yaml(text, source=path.name)
    except ScenarioError as exc:
        if not parse_errors_here:
            raise
        raise r.fail(field, f"cannot read {excerpt(value)}: {exc.detail}") from None


def _read_yaml(p: Path, *, limit: int = limits.SCENARIO_BYTES, what: str = "scenario file") -> Any:
    """A YAML file read with :func:`load_yaml` (``limit`` bytes at most, a regular file)."""
    from ..fileio import read_text

    try:
        text = read_text(p, limit, what)
    except InputFileError as exc:
        raise ScenarioError(p.name, "", str(exc)) from None
    return load_yaml(text, source=p.name)


def load_yaml(text: str, *, source: str) -> Any:
    """Parse one YAML document with :class:`_StrictLoader`: safe tags only, no duplicate keys, at
    most ``limits.NESTING`` levels and ``limits.YAML_NODES`` nodes with every alias expanded,
    no recursive alias.  Every failure is a :class:`ScenarioError` naming ``source``."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 -- a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = str(getattr(exc, "problem", None) or exc)
        raise ScenarioError(source, "", f"not valid YAML{where}: {problem[:200]}") from None
    except ValueError as exc:  # Python refuses str -> int beyond 4300 digits
        if "digits" in str(exc):
            raise ScenarioError(source, "", "not usable YAML: an integer of more than 4300 digits") from None
        raise ScenarioError(source, "", f"not usable YAML: {str(exc)[:200]}") from None


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys (PyYAML silently keeps the last one), deep
    nesting (its composer recurses once per level) and documents whose aliases expand beyond
    ``limits.YAML_NODES`` nodes (a kilobyte of nested aliases can stand for 10^9 nodes: PyYAML
    shares them, but every walk over the data -- the ``extends`` provenance, a message quoting a
    value -- would expand them)."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > limits.NESTING:
                raise yaml.composer.ComposerError(None, None, f"nested deeper than {limits.NESTING} levels",
                                                  self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def get_single_node(self) -> Any:
        node = super().get_single_node()
        if node is not None:
            _check_expansion(node)
        return node


def _check_expansion(root: yaml.Node) -> None:
    """Count the nodes of ``root`` with aliases expanded (each shared node counted once per use,
    memoised: linear in the composed graph), refusing recursive aliases."""
    size: dict[int, int] = {}
    active: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]

    def children(n: yaml.Node) -> list[yaml.Node]:
        if isinstance(n, yaml.SequenceNode):
            return list(n.value)
        if isinstance(n, yaml.MappingNode):
            return [x for kv in n.value for x in kv]
        return []

    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            active.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children(node))
            if size[key] > limits.YAML_NODES:
                raise yaml.composer.ComposerError(
                    None, None, f"aliases expand to more than {limits.YAML_NODES} nodes", node.start_mark)
            continue
        if key in size:
            continue
        if key in active:
            raise yaml.composer.ComposerError(None, None, "recursive alias (a node containing itself)",
                                              node.start_mark)
        active.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children(node) if id(c) not in size)


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in out
        except TypeError:  # unhashable key: let the field checks report it
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable field name {excerpt(key)}", key_node.start_mark) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate field {excerpt(key)}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _provenance(value: Any, origin: Path, path: str) -> dict[str, Path]:
    """Every field path of ``value`` (mappings recursively, lists as leaves) -> ``origin``."""
    out: dict[str, Path] = {}
    if isinstance(value, dict):
        for k, v in value.items():
            sub = _join(path, str(k))
            out[sub] = origin
            out.update(_provenance(v, origin, sub))
    return out


def _merge(base: dict, base_prov: dict[str, Path], child: dict, origin: Path,
           path: str) -> tuple[dict, dict[str, Path]]:
    """Deep-merge ``child`` over ``base`` (mappings merged, everything else replaced)."""
    merged = dict(base)
    prov = dict(base_prov)
    for k, v in child.items():
        sub = _join(path, str(k))
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            merged[k], prov = _merge(base[k], prov, v, origin, sub)
        else:
            merged[k] = v
            prov = {q: f for q, f in prov.items()
                    if not q.startswith((f"{sub}.", f"{sub}[", f"{sub}("))}
            prov.update(_provenance(v, origin, sub))
        prov[sub] = origin
    return merged, prov


def bundled_scenarios() -> dict[str, Path]:
    """The scenarios shipped inside the package, by name."""
    from importlib.resources import files

    root = files("tmpgen.scenarios")
    return {Path(str(f)).stem: Path(str(f)) for f in sorted(root.iterdir(), key=lambda f: f.name)
            if f.name.endswith(".yaml")}


def resolve_scenario_path(path: str | Path) -> Path:
    p = Path(path)
    if p.exists() or p.suffix:
        return p
    bundled = bundled_scenarios()
    if str(path) in bundled:
        return bundled[str(path)]
    return p
