"""ROS map_server import: the shipped warehouse map, the image readers and the map .yaml checks."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from tmpgen.errors import ScenarioError
from tmpgen.scenario.geometry import build_world, read_image, ros_map_geometry
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import bundled_scenarios, load_scenario

MAPS = bundled_scenarios()["ros_warehouse"].parent / "maps"


@pytest.fixture(scope="module")
def warehouse():
    s = load_scenario("ros_warehouse")
    return s, build_world(s.map, s.robot.radius)


def test_map_metadata(warehouse) -> None:
    s, _ = warehouse
    m = s.map.ros_map
    assert m is not None and s.map.boundary is None
    assert m.image_path.name == "warehouse.pgm" and m.resolution == 0.1
    assert m.origin == (-1.0, -1.0, 0.0) and not m.negate
    assert (m.free_thresh, m.occupied_thresh) == (0.196, 0.65)


def test_image_is_small_and_read_row_major() -> None:
    img = read_image(MAPS / "warehouse.pgm")
    assert img.shape == (120, 200)
    assert (MAPS / "warehouse.pgm").stat().st_size < 30_000
    assert set(np.unique(img)) == {0.0, 205.0, 254.0}


def test_free_area_is_the_free_pixels(warehouse) -> None:
    _, world = warehouse
    img = read_image(MAPS / "warehouse.pgm")
    free_pixels = int(np.sum((255.0 - img) / 255.0 < 0.196))
    assert world.free.area == pytest.approx(free_pixels * 0.1 * 0.1, rel=1e-9)
    assert world.bounds == pytest.approx((-0.8, -0.8, 18.8, 10.8))  # inside the 0.2 m outer walls


@pytest.mark.parametrize(("x", "y", "free"), [
    (0.0, 0.5, True),      # the start corner
    (9.0, 4.0, True),      # aisle between the shelves
    (16.65, 4.6, True),    # in the door of the partition wall
    (5.0, 1.9, False),     # inside a shelf
    (16.65, 2.0, False),   # inside the partition wall
    (-0.95, 5.0, False),   # outer wall
    (18.0, 10.0, False),   # unknown cells count as obstacles
])
def test_known_points(warehouse, x: float, y: float, free: bool) -> None:
    _, world = warehouse
    assert world.pose_free(x, y) is free
    assert (world.clearance(x, y) > 0) is free


def test_generator_reproduces_the_shipped_image(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("make_warehouse", MAPS / "_make_warehouse.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.write_pgm(tmp_path / "w.pgm", mod.warehouse())
    assert (tmp_path / "w.pgm").read_bytes() == (MAPS / "warehouse.pgm").read_bytes()


def test_roadmap_on_the_grid_map(warehouse) -> None:
    s, world = warehouse
    rm = sample_roadmap(s, world)
    assert len(rm.nodes) == s.planning.poses
    assert all(world.pose_free(nd.x, nd.y) for nd in rm.nodes)
    # the goal is behind the partition wall, so some edge passes the door
    assert any(min(a.x, b.x) < 16.5 < max(a.x, b.x)
               for e in rm.edges for a, b in [(rm.nodes[e.source], rm.nodes[e.target])])


def _copy_scenario(tmp_path: Path, meta: dict) -> Path:
    (tmp_path / "maps").mkdir()
    shutil.copy(MAPS / "warehouse.pgm", tmp_path / "maps" / "warehouse.pgm")
    (tmp_path / "maps" / "warehouse.yaml").write_text(yaml.safe_dump(meta), encoding="utf-8")
    target = tmp_path / "ros.yaml"
    shutil.copy(bundled_scenarios()["ros_warehouse"], target)
    return target


GOOD = yaml.safe_load((MAPS / "warehouse.yaml").read_text(encoding="utf-8"))


@pytest.mark.parametrize(("change", "message"), [
    ({"resolution": -0.1}, r"map\.ros_map\(warehouse\.yaml\)\.resolution: must be > 0, got -0\.1"),
    ({"resolution": None}, r"map\.ros_map\(warehouse\.yaml\)\.resolution: is required"),
    ({"image": "missing.pgm"}, r"map\.ros_map\(warehouse\.yaml\)\.image: file not found: 'missing\.pgm'"),
    ({"image": 3}, r"map\.ros_map\(warehouse\.yaml\)\.image: must be an image file name, got 3"),
    ({"free_thresh": 0.7}, r"map\.ros_map\(warehouse\.yaml\)\.free_thresh: must be < occupied_thresh \(0\.65\), got 0\.7"),
    ({"occupied_thresh": 1.5}, r"map\.ros_map\(warehouse\.yaml\)\.occupied_thresh: must be < 1, got 1\.5"),
    ({"negate": 2}, r"map\.ros_map\(warehouse\.yaml\)\.negate: must be 0 or 1, got 2"),
    ({"origin": [0, 0]}, r"map\.ros_map\(warehouse\.yaml\)\.origin: must be a list of 3 numbers"),
])
def test_bad_map_yaml(tmp_path: Path, change: dict, message: str) -> None:
    meta = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    with pytest.raises(ScenarioError, match=r"^ros\.yaml: " + message):
        load_scenario(_copy_scenario(tmp_path, meta))


def test_ascii_pgm_and_negate(tmp_path: Path) -> None:
    """A 4 x 3 P2 image with negate: 1 (dark = free): the blocked cells become obstacles."""
    from tmpgen.scenario.scenario import RosMap

    (tmp_path / "m.pgm").write_text("P2\n4 3\n255\n0 0 0 0\n0 255 255 0\n0 0 0 0\n", encoding="ascii")
    m = RosMap(yaml_path=tmp_path / "m.yaml", image_path=tmp_path / "m.pgm", resolution=1.0,
               origin=(0.0, 0.0, 0.0), occupied_thresh=0.65, free_thresh=0.196, negate=True)
    outer, obstacles = ros_map_geometry(m)
    assert outer.area == 12 and obstacles.area == pytest.approx(2.0)
    assert obstacles.bounds == (1.0, 1.0, 3.0, 2.0)
