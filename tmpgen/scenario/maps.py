"""The map's side of reading a scenario: a ``map.ros_map`` map_server ``.yaml`` read and checked
(:func:`read_ros_map_yaml`), the polygons checked (:func:`check_map_polygons`), and the start,
goal, visits and landmarks checked against the map's free space (:func:`check_scenario_geometry`)
-- field paths and ScenarioError; the geometry itself is :mod:`tmpgen.scenario.geometry`'s."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import shapely
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon

from .. import limits
from ..errors import excerpt
from .fields import _Reader
from .geometry import build_world
from .resolve import _named, _read_named
from .types import MapSpec, RosMap

if TYPE_CHECKING:
    from .scenario import Scenario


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
