"""The path policy for what a file may name (tmpgen.inputs.resolve_inside, docs/scenario.md,
"Paths"): relative, inside the root folder after ``..`` and symbolic links, bundled names allowed."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tmpgen.errors import InputFileError, ScenarioError
from tmpgen.inputs import describe, resolve_inside
from tmpgen.scenario.scenario import bundled_scenarios, load_scenario

GOLDEN = Path(__file__).resolve().parent / "golden"


def test_relative_paths_inside_the_folder_resolve(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    root = tmp_path.resolve()
    assert resolve_inside("a.yaml", tmp_path) == root / "a.yaml"
    assert resolve_inside("sub/../a.yaml", tmp_path) == root / "a.yaml"
    assert resolve_inside("../a.yaml", tmp_path / "sub", root=tmp_path) == root / "a.yaml"
    os.symlink("sub", tmp_path / "inside")  # a link that stays inside is fine
    assert resolve_inside("inside/x.pgm", tmp_path) == root / "sub" / "x.pgm"


@pytest.mark.parametrize("value, message", [
    ("/etc/passwd", r"^'/etc/passwd' is an absolute path; paths must be relative and stay inside the scenario's folder"),
    ("../x.yaml", r"^'\.\./x\.yaml' is outside the scenario's folder; paths must be relative and stay inside it"),
    ("sub/../../x.yaml", r"^'sub/\.\./\.\./x\.yaml' is outside the scenario's folder;"),
    ("out/passwd", r"^'out/passwd' is outside the scenario's folder \(through a symbolic link\);"),
    ("", r"^must be a relative path inside the scenario's folder, got ''"),
    ("a\x00b", r"^must be a relative path"),
])
def test_escapes_are_refused(tmp_path: Path, value: str, message: str) -> None:
    (tmp_path / "sub").mkdir()
    os.symlink("/etc", tmp_path / "out")
    with pytest.raises(InputFileError, match=message):
        resolve_inside(value, tmp_path)


def test_a_subfolder_may_not_leave_the_root(tmp_path: Path) -> None:
    (tmp_path / "s" / "t").mkdir(parents=True)
    with pytest.raises(InputFileError, match="is outside the sweep's folder"):
        resolve_inside("../../x.yaml", tmp_path / "s" / "t", root=tmp_path / "s", what="the sweep's folder")


def test_bundled_names(tmp_path: Path) -> None:
    bundled = bundled_scenarios()
    assert resolve_inside("office", tmp_path, bundled=bundled) == Path(os.path.realpath(bundled["office"]))
    (tmp_path / "office").write_text("name: mine\n")  # a file of that name in the folder wins
    assert resolve_inside("office", tmp_path, bundled=bundled) == tmp_path.resolve() / "office"


def test_extends_a_bundled_name_loads_it(tmp_path: Path) -> None:
    p = tmp_path / "mine.yaml"
    p.write_text("extends: office\nname: mine\nplanning: {poses: 25}\n")
    s, office = load_scenario(p), load_scenario("office")
    assert s.name == "mine" and s.planning.poses == 25 and s.map == office.map and s.landmarks == office.landmarks


def test_extends_a_bundled_name_beside_a_folder_of_that_name(tmp_path: Path) -> None:
    """A folder named like the bundled scenario (``tmpgen solve office -o office``) is not a
    scenario file: ``extends: office`` still means the bundled one."""
    (tmp_path / "office").mkdir()
    p = tmp_path / "mine.yaml"
    p.write_text("extends: office\nname: mine\n")
    assert load_scenario(p).landmarks == load_scenario("office").landmarks


def test_a_chain_in_a_subfolder_stays_inside_the_root(tmp_path: Path) -> None:
    """``variants/mid.yaml`` may extend ``../base.yaml`` (inside the root: the folder of the file
    given), but not a file above the root."""
    (tmp_path / "proj" / "variants").mkdir(parents=True)
    (tmp_path / "proj" / "base.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    (tmp_path / "proj" / "variants" / "mid.yaml").write_text("extends: ../base.yaml\nname: mid\n")
    leaf = tmp_path / "proj" / "leaf.yaml"
    leaf.write_text("extends: variants/mid.yaml\nname: leaf\n")
    assert load_scenario(leaf).name == "leaf"
    # run from inside variants/, the root is variants/: ../base.yaml leaves it
    with pytest.raises(ScenarioError, match=r"^mid\.yaml: extends: '\.\./base\.yaml' is outside the scenario's folder"):
        load_scenario(tmp_path / "proj" / "variants" / "mid.yaml")


def test_ros_map_image_may_sit_beside_the_map_yaml_or_above_inside_the_root(tmp_path: Path) -> None:
    maps = bundled_scenarios()["ros_warehouse"].parent / "maps"
    (tmp_path / "maps").mkdir()
    (tmp_path / "warehouse.pgm").write_bytes((maps / "warehouse.pgm").read_bytes())
    meta = (maps / "warehouse.yaml").read_text().replace("image: warehouse.pgm", "image: ../warehouse.pgm")
    (tmp_path / "maps" / "w.yaml").write_text(meta)
    text = bundled_scenarios()["ros_warehouse"].read_text().replace("ros_map: maps/warehouse.yaml", "ros_map: maps/w.yaml")
    (tmp_path / "s.yaml").write_text(text)
    s = load_scenario(tmp_path / "s.yaml")
    assert s.map.ros_map is not None and s.map.ros_map.image_path == tmp_path.resolve() / "warehouse.pgm"


@pytest.mark.parametrize("value, expected", [
    (None, "an empty document"), ("abc", "a string of 3 characters"), ("x", "a string of 1 character"),
    ([1, 2], "a list of 2 items"), ({"a": 1}, "a mapping of 1 field"), (3.5, "a number"), (True, "a boolean"),
])
def test_describe_never_quotes(value: object, expected: str) -> None:
    assert describe(value) == expected
