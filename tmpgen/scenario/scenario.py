"""Stage 1: scenario files.

A scenario YAML file is read into a tree of frozen dataclasses, validated field by field.  Every
error is a :class:`~tmpgen.errors.ScenarioError` naming the file, the field path and the value,
e.g. ``corridor.yaml: sensor.range: must be > 0, got -3``.  The format is documented in
``docs/scenario.md``; :func:`json_schema` returns the matching JSON Schema for editors.

Units: metres, radians for poses and headings, degrees where the field name says ``_deg``,
planning time in the paper's time units (the robot covers ``dfactor`` metres per time unit).

This module holds the whole, :class:`Scenario`, and its readers :func:`load_scenario` and
:func:`scenario_from_dict`; the parts are modules beside it -- the dataclasses (:mod:`.types`), the
field-path accessors (:mod:`.fields`), the sections' readers (:mod:`.reader`), the map's checks
(:mod:`.maps`), strict YAML (:mod:`.yamlfile`), bundled names, paths and ``extends``
(:mod:`.resolve`).  Its ``__all__`` re-exports the dataclasses and the bundled-scenario lookup, so
``tmpgen.scenario.scenario`` stays the import path of the scenario API.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .. import limits
from ..errors import ScenarioError, excerpt
from .fields import _Reader
from .maps import check_scenario_geometry
from ..names import Name
from .reader import (
    _check_battery_growth, _read_battery, _read_belief, _read_end, _read_landmarks, _read_map, _read_planning,
    _read_robot, _read_safety, _read_sensor, _read_visits,
)
from .resolve import _load_tree, _root_of, bundled_scenarios, resolve_scenario_path
from .types import (
    END_KEYWORDS, Battery, Belief, Landmark, MapSpec, MotionNoise, Obstacle, Planning, Point, Pose, Robot, RosMap, Safety,
    SamplerConfig, Sensor, Visit,
)

__all__ = ["END_KEYWORDS", "Battery", "Belief", "Landmark", "MapSpec", "MotionNoise", "Obstacle", "Planning", "Point",
           "Pose", "Robot", "RosMap", "Safety", "SamplerConfig", "Scenario", "Sensor", "Visit", "bundled_scenarios",
           "load_scenario", "resolve_scenario_path", "scenario_from_dict"]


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


_TOP = {"name", "map", "robot", "sensor", "landmarks", "belief", "goal", "battery", "planning", "safety",
        "visits", "end"}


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
