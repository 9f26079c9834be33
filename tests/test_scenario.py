"""Scenario loading: every bundled scenario, ``extends`` merging and provenance, the JSON Schema."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import shapely

from tmpgen.errors import ScenarioError
from tmpgen.scenario.geometry import build_world
from tmpgen.scenario.scenario import bundled_scenarios, load_scenario, resolve_scenario_path
from tmpgen.scenario.schema import json_schema

BUNDLED = sorted(bundled_scenarios())


def test_expected_scenarios_are_bundled() -> None:
    assert {"corridor", "corridor_battery", "corridor_battery_low", "office", "ros_warehouse"} <= set(BUNDLED)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenario_loads(name: str) -> None:
    s = load_scenario(name)
    assert s.name == name
    assert s.source == f"{name}.yaml"
    world = build_world(s.map, s.robot.radius)
    assert world.pose_free(*s.start[:2]) and world.pose_free(*s.goal[:2])
    assert all(world.free.covers(shapely.Point(lm.x, lm.y)) for lm in s.landmarks)
    assert s.planning.poses >= 2 and s.sensor.range > 0


@pytest.mark.parametrize("name", BUNDLED)
def test_bare_name_and_path_load_the_same(name: str) -> None:
    assert load_scenario(name) == load_scenario(bundled_scenarios()[name])
    assert resolve_scenario_path(name) == bundled_scenarios()[name]


def test_corridor_battery_extends_corridor() -> None:
    base, bat, low = (load_scenario(n) for n in ("corridor", "corridor_battery", "corridor_battery_low"))
    assert bat.map == base.map and bat.landmarks == base.landmarks and bat.sensor == base.sensor
    assert bat.belief == base.belief and bat.goal == base.goal
    assert base.battery is None
    b = bat.battery
    assert (b.charge, b.k, b.c0, b.threshold) == (80.0, 0.11, 101.0, 20.0)
    assert (bat.planning.dfactor, bat.planning.delta, bat.planning.eta) == (2.0, 1.0, 0.20)
    assert bat.planning.poses == base.planning.poses and bat.planning.seed == base.planning.seed
    assert low.battery.charge == 40.0 and low.battery.k == 0.11 and low.planning.eta == 0.20


def test_office_goal_is_in_another_room() -> None:
    s = load_scenario("office")
    world = build_world(s.map, s.robot.radius)
    # rooms are separated by walls: the straight line from start to goal is blocked
    assert not world.segment_free(s.start[:2], s.goal[:2])
    minx, miny, maxx, maxy = world.bounds
    assert (maxx - minx, maxy - miny) == (20.0, 15.0)


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


CHILD = """\
extends: corridor.yaml
name: child
sensor: {range: 3.0}
landmarks:
  - {name: only, x: 9.0, y: 3.0}
planning: {seed: 7, sampler: {step: 1.0}}
"""


def test_extends_deep_merges_mappings_and_replaces_lists(tmp_path: Path) -> None:
    base = bundled_scenarios()["corridor"]
    _write(tmp_path / "corridor.yaml", base.read_text(encoding="utf-8"))
    s = load_scenario(_write(tmp_path / "child.yaml", CHILD))
    parent = load_scenario(base)
    assert s.name == "child" and s.source == "child.yaml"
    assert s.sensor.range == 3.0 and s.sensor.fov_deg == parent.sensor.fov_deg  # merged
    assert [lm.name for lm in s.landmarks] == ["only"]  # replaced
    assert s.planning.seed == 7 and s.planning.poses == parent.planning.poses
    assert s.planning.sampler.step == 1.0
    assert s.planning.sampler.connect_radius == parent.planning.sampler.connect_radius


def test_extends_chain_and_relative_paths(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    _write(tmp_path / "corridor.yaml", bundled_scenarios()["corridor"].read_text(encoding="utf-8"))
    _write(tmp_path / "sub" / "mid.yaml", "extends: ../corridor.yaml\nname: mid\nbattery: {charge: 50}\n")
    s = load_scenario(_write(tmp_path / "leaf.yaml", "extends: sub/mid.yaml\nname: leaf\nbattery: {k: 0.2}\n"))
    assert s.name == "leaf" and s.battery.charge == 50 and s.battery.k == 0.2


def test_error_names_the_file_the_bad_value_came_from(tmp_path: Path) -> None:
    base = bundled_scenarios()["corridor"].read_text(encoding="utf-8").replace("range: 3.0", "range: -3")
    _write(tmp_path / "base.yaml", base)
    child = _write(tmp_path / "child.yaml", "extends: base.yaml\nname: child\n")
    with pytest.raises(ScenarioError, match=r"^base\.yaml: sensor\.range: must be > 0, got -3$"):
        load_scenario(child)
    # overriding the bad value in the child fixes it; a new bad value is blamed on the child
    _write(child, "extends: base.yaml\nname: child\nsensor: {range: 2.0}\n")
    assert load_scenario(child).sensor.range == 2.0
    _write(child, "extends: base.yaml\nname: child\nsensor: {range: 2.0, fov_deg: 0}\n")
    with pytest.raises(ScenarioError, match=r"^child\.yaml: sensor\.fov_deg: must be > 0, got 0$"):
        load_scenario(child)


def test_extends_cycle_is_refused(tmp_path: Path) -> None:
    _write(tmp_path / "a.yaml", "extends: b.yaml\nname: a\n")
    _write(tmp_path / "b.yaml", "extends: a.yaml\nname: b\n")
    with pytest.raises(ScenarioError, match=r"^b\.yaml: extends: cycle of extends: a\.yaml -> b\.yaml -> a\.yaml"):
        load_scenario(tmp_path / "a.yaml")


def test_extends_base_error_in_parent_file_is_reported_against_it(tmp_path: Path) -> None:
    _write(tmp_path / "base.yaml", "- not a mapping\n")
    with pytest.raises(ScenarioError, match=r"^base\.yaml: the top level must be a mapping"):
        load_scenario(_write(tmp_path / "child.yaml", "extends: base.yaml\n"))


def test_with_planning_overrides_and_validates() -> None:
    s = load_scenario("corridor")
    t = s.with_planning(poses=12, seed=5, delta=None)
    assert (t.planning.poses, t.planning.seed, t.planning.delta) == (12, 5, s.planning.delta)
    assert t.planning.sampler == s.planning.sampler
    assert s.with_planning() is s
    with pytest.raises(ScenarioError, match=r"^corridor\.yaml: planning\.poses: must be >= 2, got 1$"):
        s.with_planning(poses=1)


def test_sensor_and_battery_derived_values() -> None:
    s = load_scenario("corridor_battery")
    assert s.sensor.fov == pytest.approx(math.radians(270))
    assert s.sensor.Q[1, 1] == pytest.approx(math.radians(s.sensor.bearing_std_deg) ** 2)
    assert s.sensor.Q[0, 0] == pytest.approx(s.sensor.range_std**2)
    b = s.battery
    t = b.time_to_threshold()
    assert b.charge_after(b.charge, t) == pytest.approx(b.threshold)


def _schema_fields(schema: dict, prefix: str = "") -> set[str]:
    out = set()
    for k, v in schema.get("properties", {}).items():
        out.add(prefix + k)
        out |= _schema_fields(v, f"{prefix}{k}.")
        if "items" in v:
            out |= _schema_fields(v["items"], f"{prefix}{k}[].")
    return out


def test_schema_documents_every_field_the_loader_reads() -> None:
    fields = _schema_fields(json_schema())
    expected = {
        "extends", "name", "map.boundary", "map.obstacles", "map.obstacles[].name", "map.obstacles[].polygon",
        "map.ros_map", "robot.radius", "robot.speed", "robot.noise.trans", "robot.noise.drift",
        "robot.noise.turn", "sensor.range", "sensor.fov_deg", "sensor.range_std", "sensor.bearing_std_deg",
        "landmarks[].name", "landmarks[].x", "landmarks[].y", "belief.mu0", "belief.sigma0", "goal",
        "battery.charge", "battery.k", "battery.c0", "battery.threshold", "planning.poses",
        "planning.delta", "planning.dfactor", "planning.horizon", "planning.eta", "planning.seed",
        "planning.sampler.step", "planning.sampler.landmark_poses", "planning.sampler.pull",
        "planning.sampler.push", "planning.sampler.field_radius", "planning.sampler.connect_radius",
        "planning.sampler.max_iterations", "planning.sampler.goal_bias", "planning.sampler.clearance",
        "planning.sampler.max_neighbours",
    }
    assert expected <= fields


def test_docs_mention_every_field() -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text(encoding="utf-8")
    for leaf in sorted({f.rsplit(".", 1)[-1].replace("[]", "") for f in _schema_fields(json_schema())}):
        assert f"`{leaf}`" in doc, leaf


def test_extends_keeps_map_paths_relative_to_the_base_file(tmp_path: Path) -> None:
    base = bundled_scenarios()["ros_warehouse"]  # a bundled name: its map is read inside the bundled folder
    child = _write(tmp_path / "child.yaml", "extends: ros_warehouse\nname: child\nplanning: {poses: 30}\n")
    s = load_scenario(child)
    assert s.map == load_scenario(base).map and s.planning.poses == 30


def test_scenario_from_dict_refuses_unresolved_extends() -> None:
    from tmpgen.scenario.scenario import scenario_from_dict

    with pytest.raises(ScenarioError, match=r"^x\.yaml: extends: is resolved by load_scenario"):
        scenario_from_dict({"extends": "corridor.yaml"}, source="x.yaml")


def test_null_in_child_removes_an_optional_value(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path / "nobat.yaml", "extends: corridor_battery\nname: nobat\nbattery: null\n"))
    assert s.battery is None and s.planning.eta == 0.20


@pytest.mark.parametrize(("sampler", "expected"), [
    ("{}", 20),  # the default
    ("{max_neighbours: 5}", 5),
    ("{max_neighbours: 1}", 1),
    ("{max_neighbours: null}", None),  # no cap
])
def test_max_neighbours_is_read(tmp_path: Path, sampler: str, expected: int | None) -> None:
    base = bundled_scenarios()["corridor"]
    child = _write(tmp_path / "child.yaml", f"extends: corridor\nname: child\nplanning: {{sampler: {sampler}}}\n")
    s = load_scenario(child)
    assert s.planning.sampler.max_neighbours == expected
    assert s.planning.sampler.connect_radius == load_scenario(base).planning.sampler.connect_radius


def test_bundled_scenarios_use_the_default_cap() -> None:
    assert {load_scenario(n).planning.sampler.max_neighbours for n in BUNDLED} == {20}


def test_max_neighbours_schema_allows_null_and_positive_integers() -> None:
    spec = json_schema()["properties"]["planning"]["properties"]["sampler"]["properties"]["max_neighbours"]
    assert spec["type"] == ["integer", "null"] and spec["minimum"] == 1 and spec["description"]


def test_office_frames_is_the_office_with_door_frame_landmarks() -> None:
    """office_frames: office's map, robot, noise, sensor, start and goal; office's six landmarks
    plus door-frame landmarks, each within 0.1 m of a wall surface at a door's jamb."""
    office, frames = load_scenario("office"), load_scenario("office_frames")
    assert frames.map == office.map and frames.robot == office.robot and frames.sensor == office.sensor
    assert frames.belief == office.belief and frames.goal == office.goal
    assert set(office.landmarks) < set(frames.landmarks)
    jambs = [(x, y) for x in (2.5, 3.5, 10, 11, 16.5, 17.5) for y in (5.9, 6.1)] + \
            [(x, y) for x in (4, 5, 14, 15) for y in (8.9, 9.1)]
    added = [lm for lm in frames.landmarks if lm not in office.landmarks]
    assert len(added) == 14
    for lm in added:
        assert min(math.hypot(lm.x - x, lm.y - y) for x, y in jambs) < 0.1, lm


def test_office_frames_builds_with_the_chance_constraint(tmp_path: Path) -> None:
    from tmpgen.compiler.compiler import compile

    compiled = compile(load_scenario("office_frames"), scenario_path=str(resolve_scenario_path("office_frames")))
    compiled.write(tmp_path)
    assert (tmp_path / "problem.pddl").is_file() and (tmp_path / "domain.pddl").is_file()


@pytest.mark.slow
def test_office_frames_solves_valid_with_the_exact_planner(tmp_path: Path) -> None:
    """The office with frame landmarks has a safe plan at k = 3 by default (office has none):
    J 23.30, tr(Sigma_g) 0.317 below eta 0.35 (docs/notes/2026-12-22-new-scenarios.md)."""
    from tmpgen.pipeline import run

    done = run("office_frames", output=tmp_path / "D", planner="exact")
    assert done.exit_code == 0, done.result.message
    assert done.verdict is not None and done.verdict.ok
    assert "trace 0.31" in done.result.message
