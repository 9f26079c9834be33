"""The map as shapely geometry: free space, clearance, collision checks and line of sight.

:class:`WorldMap` is built once from a :class:`~tmpgen.scenario.types.MapSpec`:

* ``free`` -- the free space (boundary minus obstacles), a (Multi)Polygon;
* ``safe`` -- where the robot's centre may be: ``free`` eroded by the robot radius, so a pose is
  collision-free iff ``safe`` covers it and a straight edge is collision-free iff ``safe``
  covers the segment (equivalently: the segment buffered by the radius lies in ``free``);
* ``walls`` -- everything that blocks line of sight (obstacles and the outside of the boundary).

Geometry is prepared (``shapely.prepare``) so repeated predicates are fast.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import LineString, MultiPolygon, Point, Polygon, box
from shapely.geometry.base import BaseGeometry

from ..errors import ValidationError


if TYPE_CHECKING:  # only for annotations: geometry never imports scenario (scenario imports geometry)
    from .scenario import Scenario
    from .types import MapSpec, RosMap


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
        return np.asarray(shapely.covers(self.safe, shapely.points(np.asarray(xy, dtype=float))), dtype=bool)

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


def wall_segments(world: WorldMap) -> np.ndarray:
    """The free space's boundary as (M, 2, 2) segments (every ring of every part, in shapely's order)."""
    parts = shapely.get_parts(shapely.get_rings(shapely.get_parts(world.free)))
    segs = []
    for ring in parts:
        c = np.asarray(ring.coords, dtype=float)[:, :2]
        if len(c) >= 2:
            segs.append(np.stack([c[:-1], c[1:]], axis=1))
    return np.concatenate(segs) if segs else np.zeros((0, 2, 2))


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
    parts: list[BaseGeometry] = [world.safe.buffer(-margin, quad_segs=16)]
    parts += [world.safe.intersection(Point(p).buffer(3.0 * margin, quad_segs=16)) for p in keep]
    safe = cast("Polygon | MultiPolygon", shapely.union_all(parts))  # the union of polygons' parts
    shapely.prepare(safe)
    return replace(world, safe=safe)


#: Vertices of the ellipse polygon (inscribed: radial error ``1 - cos(pi / 32)`` = 0.5 %).
ELLIPSE_VERTICES = 32


def ellipse_polygon(mean: Sequence[float], P: np.ndarray, k: float, vertices: int = ELLIPSE_VERTICES) -> Polygon:
    """The ``k``-sigma ellipse of the 2x2 covariance ``P`` at ``mean`` as a shapely polygon.

    Vertices ``mean + k (sqrt(l1) cos(a) v1 + sqrt(l2) sin(a) v2)`` for ``a = 2 pi i / vertices``
    with ``P = l1 v1 v1^T + l2 v2 v2^T`` (a degenerate ``P`` gives a degenerate, empty-area
    polygon; negative round-off eigenvalues are clipped to 0).  The one home of the ellipse that
    validate, simulate, plot, replan and the pre-checks test against the safe space.
    """
    P = np.asarray(P, dtype=float)
    if P.shape != (2, 2) or not np.all(np.isfinite(P)):
        raise ValidationError(f"ellipse: covariance must be a finite 2x2 matrix, got {P.tolist()}")
    lam, vec = np.linalg.eigh(0.5 * (P + P.T))
    axes = vec * (k * np.sqrt(np.clip(lam, 0.0, None)))
    a = 2.0 * math.pi * np.arange(vertices) / vertices
    pts = np.asarray(mean[:2], dtype=float) + np.cos(a)[:, None] * axes[:, 0] + np.sin(a)[:, None] * axes[:, 1]
    return shapely.Polygon(pts)


# --------------------------------------------------------------------------- ROS map_server


def read_image(path: Path) -> np.ndarray:
    """Grey levels in [0, 255] of a PGM (P2/P5) or PNG image, row 0 at the top.

    The file must be a regular file of at most ``limits.IMAGE_BYTES`` and the image at most
    ``limits.IMAGE_PIXELS``; anything else -- a directory, a device, a truncated or malformed
    image -- is a :class:`~tmpgen.errors.ScenarioError` naming the image file.
    """
    from .. import limits
    from ..errors import InputFileError, ScenarioError
    from ..fileio import read_input

    try:
        data = read_input(path, limits.IMAGE_BYTES, "map image")
    except InputFileError as exc:
        raise ScenarioError(path.name, "", str(exc)) from None
    if path.suffix.lower() == ".pgm" or data[:2] in (b"P2", b"P5"):
        return _read_pgm(data, path.name)
    return _read_raster(data, path.name)


def _read_raster(data: bytes, source: str) -> np.ndarray:
    """A PNG (or another format Pillow, matplotlib's image backend, reads): size checked from the
    header before any pixel is decoded."""
    import io

    import matplotlib.image as mpimg
    from PIL import Image

    from .. import limits
    from ..errors import ScenarioError

    try:
        with Image.open(io.BytesIO(data)) as im:
            w, h = im.size
        if w * h > limits.IMAGE_PIXELS:
            raise ScenarioError(source, "", f"image of {w} x {h} pixels exceeds the {limits.IMAGE_PIXELS} pixel limit")
        img = np.asarray(mpimg.imread(io.BytesIO(data)), dtype=float)
    except ScenarioError:
        raise
    except Exception as exc:  # noqa: BLE001 -- any decoder failure of a third-party format reader
        if type(exc).__name__ == "UnidentifiedImageError":
            raise ScenarioError(source, "", "not a readable image (neither PGM nor a format Pillow knows)") from None
        raise ScenarioError(source, "", f"not a readable image ({type(exc).__name__}: {str(exc)[:120]})") from None
    if img.ndim == 3:
        img = img[..., :3].mean(axis=2)
    if img.ndim != 2 or img.size == 0 or not np.all(np.isfinite(img)):
        raise ScenarioError(source, "", f"not a usable grey-level image (shape {img.shape})")
    return img * 255.0 if img.max() <= 1.0 else img


_PGM_SPACE = b" \t\r\n\v\f"


def _read_pgm(data: bytes, source: str) -> np.ndarray:
    """A binary (P5) or plain (P2) PGM: magic, width, height, maxval (whitespace and ``#``
    comments between them), then the pixels.  Every malformed, truncated or oversized header or
    pixel block is refused (a :class:`~tmpgen.errors.ScenarioError`); the parser reads each byte
    at most once, so it terminates on every input."""
    from .. import limits
    from ..errors import ScenarioError

    def fail(msg: str) -> ScenarioError:
        return ScenarioError(source, "", msg)

    magic = data[:2]
    if magic not in (b"P2", b"P5"):
        raise fail("not a PGM image (it does not start with P5 or P2)")
    n, pos, fields = len(data), 2, []
    for what in ("width", "height", "maxval"):
        while pos < n and (data[pos] in _PGM_SPACE or data[pos] == 0x23):  # whitespace, '#' comment
            if data[pos] == 0x23:
                end = data.find(b"\n", pos)
                pos = n if end < 0 else end + 1
            else:
                pos += 1
        start = pos
        while pos < n and data[pos] not in _PGM_SPACE and data[pos] != 0x23:
            pos += 1
        token = data[start:pos]
        if not token:
            raise fail(f"truncated PGM header: no {what}")
        if not token.isdigit() or len(token) > 9 or int(token) < 1:
            raise fail(f"PGM {what} must be a positive integer of at most 9 digits, got a token of {len(token)} byte{'s' * (len(token) != 1)}")
        fields.append(int(token))
    w, h, maxval = fields
    if maxval > 65535:
        raise fail(f"PGM maxval must be at most 65535, got {maxval}")
    if w * h > limits.IMAGE_PIXELS:
        raise fail(f"image of {w} x {h} pixels exceeds the {limits.IMAGE_PIXELS} pixel limit")
    if magic == b"P5":
        if pos >= n or data[pos] not in _PGM_SPACE:
            raise fail("truncated PGM: no pixel data after the header")
        pos += 1  # exactly one whitespace byte before the raster
        dtype = np.dtype(np.uint8) if maxval < 256 else np.dtype(">u2")
        need = w * h * dtype.itemsize
        if n - pos < need:
            raise fail(f"truncated PGM: {n - pos} bytes of pixel data, {need} expected for {w} x {h}")
        arr = np.frombuffer(data, dtype=dtype, count=w * h, offset=pos).reshape(h, w).astype(float)
    else:
        words = data[pos:].split()
        if len(words) < w * h:
            raise fail(f"truncated PGM: {len(words)} pixel values, {w * h} expected for {w} x {h}")
        words = words[: w * h]
        if not all(t.isdigit() and len(t) <= 5 for t in words):
            bad = next(t for t in words if not (t.isdigit() and len(t) <= 5))
            raise fail(f"PGM pixel values must be integers of at most 5 digits, got a token of {len(bad)} byte{'s' * (len(bad) != 1)}")
        arr = np.array([int(t) for t in words], dtype=float).reshape(h, w)
    if arr.max() > maxval:
        raise fail(f"PGM pixel value {arr.max():g} exceeds maxval {maxval}")
    return arr * (255.0 / maxval)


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


def check_roadmap(world: WorldMap, roadmap: Any, scenario: "Scenario", source: str = "roadmap") -> None:
    """A roadmap given from outside (``tmpgen build --roadmap``, a build directory's names.json)
    must fit the scenario's map as a sampled one does: start and goal at the scenario's start and
    goal poses, every node collision-free for the robot's radius (not inside a wall), every edge
    a collision-free segment whose recorded length is the distance of its nodes."""
    from ..errors import ScenarioError

    def fail(field: str, msg: str) -> ScenarioError:
        return ScenarioError(source, field, msg)

    for which, idx, want in (("start", roadmap.start, scenario.start), ("goal", roadmap.goal, scenario.goal)):
        nd = roadmap.nodes[idx]
        if math.hypot(nd.x - want[0], nd.y - want[1]) > 1e-6:
            raise fail(which, f"node {nd.name} at ({nd.x:g}, {nd.y:g}) is not the scenario's {which} "
                              f"({want[0]:g}, {want[1]:g})")
    free = world.points_free(np.array([nd.xy for nd in roadmap.nodes], dtype=float).reshape(-1, 2))
    for i, ok in enumerate(free):
        if not ok:
            nd = roadmap.nodes[i]
            raise fail(f"nodes[{i}]", f"node {nd.name} at ({nd.x:g}, {nd.y:g}) is not collision-free for a robot "
                                      f"of radius {world.radius:g} (inside or too close to a wall)")
    seen: set[tuple[int, int]] = set()
    for k, e in enumerate(roadmap.edges):
        a, b = roadmap.nodes[e.source], roadmap.nodes[e.target]
        dist = math.hypot(b.x - a.x, b.y - a.y)
        if abs(e.length - dist) > 1e-6 * max(1.0, dist):
            raise fail(f"edges[{k}].length", f"edge {a.name} -> {b.name} has length {e.length:g}, its nodes are "
                                             f"{dist:g} apart")
        pair = (min(e.source, e.target), max(e.source, e.target))
        if pair in seen:
            continue
        seen.add(pair)
        if not world.segment_free(a.xy, b.xy):
            raise fail(f"edges[{k}]", f"edge {a.name} -> {b.name} is not collision-free for a robot of radius "
                                      f"{world.radius:g} (it crosses a wall)")

