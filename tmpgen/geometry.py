"""The map as shapely geometry: free space, clearance, collision checks and line of sight.

:class:`WorldMap` is built once from a :class:`~tmpgen.scenario.MapSpec`:

* ``free`` -- the free space (boundary minus obstacles), a (Multi)Polygon;
* ``safe`` -- where the robot's centre may be: ``free`` eroded by the robot radius, so a pose is
  collision-free iff ``safe`` covers it and a straight edge is collision-free iff ``safe``
  covers the segment (equivalently: the segment buffered by the radius lies in ``free``);
* ``walls`` -- everything that blocks line of sight (obstacles and the outside of the boundary).

Geometry is prepared (``shapely.prepare``) so repeated predicates are fast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import LineString, MultiPolygon, Point, Polygon, box

if TYPE_CHECKING:  # only for annotations: geometry never imports scenario at run time
    from .scenario import MapSpec, RosMap, Scenario, _Reader


@dataclass(frozen=True, eq=False)
class WorldMap:
    free: Polygon | MultiPolygon
    safe: Polygon | MultiPolygon
    walls: Any  # shapely geometry blocking line of sight
    radius: float

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return self.free.bounds

    def pose_free(self, x: float, y: float) -> bool:
        return bool(self.safe.covers(Point(x, y)))

    def points_free(self, xy: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`pose_free` for an (N, 2) array."""
        return shapely.covers(self.safe, shapely.points(np.asarray(xy, dtype=float)))

    def segment_free(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        if a[0] == b[0] and a[1] == b[1]:
            return self.pose_free(*a)
        return bool(self.safe.covers(LineString([a, b])))

    def clearance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the nearest wall (negative outside the free space)."""
        p = Point(x, y)
        d = self.free.boundary.distance(p)
        return d if self.free.covers(p) else -d

    def line_of_sight(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """True when the segment a-b crosses no wall (touching a wall's surface is allowed)."""
        if a[0] == b[0] and a[1] == b[1]:
            return True
        seg = LineString([a, b])
        return not bool(self.walls.intersects(seg)) or _only_touches(self.walls, seg)


def _only_touches(walls: Any, seg: LineString) -> bool:
    inter = walls.intersection(seg)
    return inter.is_empty or inter.length <= 1e-9


def build_world(spec: "MapSpec", robot_radius: float) -> WorldMap:
    """Free space, robot-safe space and occluders from a map specification."""
    if spec.ros_map is not None:
        outer, obstacles = ros_map_geometry(spec.ros_map)
    else:
        outer = Polygon(spec.boundary).buffer(0)
        obstacles = shapely.union_all([Polygon(o.polygon).buffer(0) for o in spec.obstacles]) \
            if spec.obstacles else Polygon()
    free = outer.difference(obstacles) if not obstacles.is_empty else outer
    safe = free.buffer(-robot_radius, quad_segs=16)  # arcs within r(1 - cos(pi/32)) ~ 0.5 % of r
    minx, miny, maxx, maxy = outer.bounds
    frame = box(minx - 1, miny - 1, maxx + 1, maxy + 1).difference(outer)
    walls = shapely.union_all([frame, obstacles]) if not obstacles.is_empty else frame
    for g in (free, safe, walls):
        shapely.prepare(g)
    return WorldMap(free=free, safe=safe, walls=walls, radius=robot_radius)


def with_clearance(world: WorldMap, margin: float, keep: tuple[tuple[float, float], ...] = ()) -> WorldMap:
    """``world`` whose ``safe`` space keeps ``margin`` metres more from every wall.

    Near the points in ``keep`` (start and goal, which only need the robot radius) the plain safe
    space is kept within ``3 margin``, so they stay connected to the shrunk space (the nearest
    point with the extra margin is at most ``margin * sqrt(2)`` away, even in a corner).
    """
    if margin <= 0:
        return world
    parts = [world.safe.buffer(-margin, quad_segs=16)]
    parts += [world.safe.intersection(Point(p).buffer(3.0 * margin, quad_segs=16)) for p in keep]
    safe = shapely.union_all(parts)
    shapely.prepare(safe)
    return replace(world, safe=safe)


# --------------------------------------------------------------------------- ROS map_server


def read_ros_map_yaml(r: "_Reader", value: Any, base_dir: Path) -> "RosMap":
    """Read a map_server ``.yaml`` (named relative to the scenario file) and check its fields."""
    import yaml

    from .scenario import RosMap

    if not isinstance(value, str):
        raise r.fail("map.ros_map", f"must be the path of a map_server .yaml file, got {value!r}")
    path = (base_dir / value).resolve()
    try:
        meta = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise r.fail("map.ros_map", f"cannot read {value!r}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise r.fail("map.ros_map", f"{value!r} is not valid YAML: {exc}") from None
    p = f"map.ros_map({path.name})"
    meta = r.mapping(meta, p)
    image = meta.get("image")
    if not isinstance(image, str):
        raise r.fail(f"{p}.image", f"must be an image file name, got {image!r}")
    image_path = (path.parent / image).resolve()
    if not image_path.exists():
        raise r.fail(f"{p}.image", f"file not found: {image!r}")
    occ = r.number(meta.get("occupied_thresh", 0.65), f"{p}.occupied_thresh", gt=0, lt=1)
    free = r.number(meta.get("free_thresh", 0.196), f"{p}.free_thresh", gt=0, lt=1)
    if free >= occ:
        raise r.fail(f"{p}.free_thresh", f"must be < occupied_thresh ({occ}), got {free}")
    origin = r.vector(r.required(meta, "origin", p), f"{p}.origin", 3)
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise r.fail(f"{p}.negate", f"must be 0 or 1, got {negate!r}")
    return RosMap(
        yaml_path=path, image_path=image_path,
        resolution=r.number(r.required(meta, "resolution", p), f"{p}.resolution", gt=0),
        origin=origin,  # type: ignore[arg-type]
        occupied_thresh=occ, free_thresh=free, negate=bool(negate),
    )


def read_image(path: Path) -> np.ndarray:
    """Grey levels in [0, 255] of a PGM (P2/P5) or PNG image, row 0 at the top."""
    if path.suffix.lower() == ".pgm":
        return _read_pgm(path)
    import matplotlib.image as mpimg

    img = np.asarray(mpimg.imread(str(path)), dtype=float)
    if img.ndim == 3:
        img = img[..., :3].mean(axis=2)
    return img * 255.0 if img.max() <= 1.0 else img


def _read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos])
    magic, w, h, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    if magic == b"P5":
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        arr = np.frombuffer(data, dtype=dtype, count=w * h, offset=pos + 1).reshape(h, w)
    elif magic == b"P2":
        arr = np.array(data[pos:].split()[: w * h], dtype=int).reshape(h, w)
    else:
        raise ValueError(f"{path.name}: not a PGM image (magic {magic!r})")
    return arr.astype(float) * (255.0 / maxval)


def ros_map_geometry(m: "RosMap") -> tuple[Polygon, Any]:
    """(outer boundary, obstacles) of an occupancy grid, in metres, with map_server's rules.

    Occupancy p = (255 - v) / 255 (or v / 255 with ``negate``); a cell is occupied when
    p > occupied_thresh, free when p < free_thresh, unknown otherwise.  Unknown cells are treated
    as obstacles (the planner must not drive where the map knows nothing).  Image row 0 is the top
    of the map; ``origin`` is the pose of the lower-left pixel.
    """
    grey = read_image(m.image_path)
    p = grey / 255.0 if m.negate else (255.0 - grey) / 255.0
    blocked = ~(p < m.free_thresh)
    h, w = blocked.shape
    res = m.resolution
    ox, oy, _ = m.origin
    # Rectangles in integer pixel units (x right, y up from the bottom row) so that neighbouring
    # cells share exact edges and the union has no slivers; scaled to metres at the end.
    rects = []
    for row in range(h):
        cells = blocked[row]
        if not cells.any():
            continue
        y0 = h - 1 - row
        padded = np.concatenate([[False], cells, [False]])
        edges = np.flatnonzero(padded[1:] != padded[:-1])
        for a, b in zip(edges[::2], edges[1::2]):
            rects.append(box(int(a), y0, int(b), y0 + 1))
    outer = box(ox, oy, ox + w * res, oy + h * res)
    if not rects:
        return outer, Polygon()
    cells_union = shapely.union_all(rects)
    obstacles = shapely.affinity.affine_transform(cells_union, [res, 0, 0, res, ox, oy])
    return outer, obstacles


# --------------------------------------------------------------------------- scenario checks


def check_map_polygons(r: "_Reader", spec: "MapSpec") -> None:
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


def _checked_polygon(r: "_Reader", points: tuple, path: str, what: str) -> Polygon:
    poly = Polygon(points)
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        raise r.fail(path, f"{what} is not a valid simple polygon ({reason}), got {_pts(points)}")
    if poly.area <= 0:
        raise r.fail(path, f"{what} has zero area, got {_pts(points)}")
    return poly


def _pts(points: tuple) -> str:
    return "[" + ", ".join(f"[{x:g}, {y:g}]" for x, y in points) + "]"


def check_scenario_geometry(r: "_Reader", s: "Scenario") -> None:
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
    minx, miny, maxx, maxy = world.bounds
    for i, lm in enumerate(s.landmarks):
        if not world.free.covers(Point(lm.x, lm.y)):
            outside = not (minx <= lm.x <= maxx and miny <= lm.y <= maxy) or \
                world.free.convex_hull.disjoint(Point(lm.x, lm.y))
            where = "outside the map" if outside else "not in the map's free space (inside an obstacle?)"
            raise r.fail(f"landmarks[{i}]", f"landmark {lm.name} at ({lm.x:g}, {lm.y:g}) is {where}")
