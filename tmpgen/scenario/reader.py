"""The sections of a scenario file read and validated (``map``, ``robot``, ``sensor``,
``landmarks``, ``belief``, ``battery``, ``safety``, ``planning`` and its ``sampler``, a tour's
``visits`` and ``end``) into the dataclasses of :mod:`.types`, with the bounds their values must
respect (also the JSON Schema's, :mod:`.schema`)."""

from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from .. import limits
from ..errors import NameError_, excerpt
from .fields import _Reader, _fmt
from .maps import read_ros_map_yaml
from ..names import check_unique
from .types import (
    END_KEYWORDS, Battery, Belief, Landmark, MapSpec, MotionNoise, Obstacle, Planning, Robot, Safety, SamplerConfig,
    Sensor, Visit,
)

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

#: Node names the sampler gives roadmap poses; a landmark may not use one (they share PDDL objects).
_NODE_NAME = re.compile(r"s|g|wp[0-9]+", re.IGNORECASE)  # with fullmatch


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
