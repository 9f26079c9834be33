"""A catalogue of bad scenario files: each is refused with a message naming file, field and value.

Every case is written to ``tmp_path/bad.yaml`` and checked twice: ``load_scenario`` raises
``ScenarioError`` matching the expected message, and ``tmpgen sample bad.yaml -o out`` exits
non-zero with that message and writes no output file.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.errors import ScenarioError
from tmpgen.scenario.scenario import load_scenario

BASE: dict[str, Any] = {
    "name": "tiny",
    "map": {
        "boundary": [[0, 0], [10, 0], [10, 4], [0, 4]],
        "obstacles": [{"name": "wall1", "polygon": [[4, 1.5], [6, 1.5], [6, 2.5], [4, 2.5]]}],
    },
    "robot": {"radius": 0.2, "speed": 0.5, "noise": {"trans": 0.004, "drift": 0.0015, "turn": 0.01}},
    "sensor": {"range": 2.5, "fov_deg": 270, "range_std": 0.05, "bearing_std_deg": 2.0},
    "landmarks": [{"name": "lm1", "x": 2.0, "y": 3.5}, {"name": "lm2", "x": 8.0, "y": 0.5}],
    "belief": {"mu0": [1.0, 2.0, 0.0], "sigma0": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.002]]},
    "goal": [9.0, 2.0, 0.0],
    "planning": {"poses": 20, "seed": 3},
}


def with_value(path: str, value: Any) -> dict[str, Any]:
    """BASE with the value at a dotted path (``a.b[1].c``) replaced (``...`` deletes it)."""
    data = copy.deepcopy(BASE)
    keys = [int(k) if k.isdigit() else k for k in re.findall(r"[^.\[\]]+", path)]
    node: Any = data
    for k in keys[:-1]:
        node = node[k]
    if value is ...:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


def text(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False)


BOWTIE = [[0, 0], [10, 4], [10, 0], [0, 4]]

# id -> (file text, expected message regex).  ``bad.yaml`` is the file under test.
CASES: dict[str, tuple[str, str]] = {
    "negative range": (text(with_value("sensor.range", -3)),
                       r"^bad\.yaml: sensor\.range: must be > 0, got -3$"),
    "landmark name injection": (text(with_value("landmarks[0].name", "a) (robot_at g")),
                                r"^bad\.yaml: landmarks\[0\]\.name: 'a\) \(robot_at g' is not a valid PDDL identifier"),
    "landmark named like a pose": (text(with_value("landmarks[1].name", "wp3")),
                                   r"landmarks\[1\]\.name: 'wp3' is reserved for roadmap poses"),
    "landmark named a keyword": (text(with_value("landmarks[0].name", "and")),
                                 r"landmarks\[0\]\.name: 'and' is a PDDL keyword"),
    "landmark names clash by case": (text(with_value("landmarks[1].name", "LM1")),
                                     r"landmarks: landmark names: 'LM1' clashes with 'lm1'"),
    "bad scenario name": (text(with_value("name", "my scenario")),
                          r"^bad\.yaml: name: 'my scenario' is not a valid PDDL identifier"),
    "top level is a list": ("- 1\n- 2\n", r"^bad\.yaml: the top level must be a mapping of fields, got a list of 2 items$"),
    "empty file": ("", r"^bad\.yaml: the top level must be a mapping of fields, got an empty document$"),
    "unknown top field": (text({**BASE, "sensors": {}}),
                          r"^bad\.yaml: sensors: unknown field \(did you mean 'sensor'\?"),
    "unknown nested field": (text(with_value("robot.radious", 0.3)),
                             r"robot\.radious: unknown field \(did you mean 'radius'\?"),
    "NaN radius": (text(with_value("robot.radius", math.nan)), r"robot\.radius: must be finite, got nan"),
    "infinite range": (text(with_value("sensor.range", math.inf)), r"sensor\.range: must be finite, got inf"),
    "bool where number": (text(with_value("sensor.range", True)), r"sensor\.range: must be a number, got True"),
    "string where number": (text(with_value("landmarks[0].x", "3")),
                            r"landmarks\[0\]\.x: must be a number, got '3'"),
    "float poses": (text(with_value("planning.poses", 40.5)), r"planning\.poses: must be an integer, got 40\.5"),
    "too few poses": (text(with_value("planning.poses", 1)), r"planning\.poses: must be >= 2, got 1"),
    "fov above 360": (text(with_value("sensor.fov_deg", 400)), r"sensor\.fov_deg: must be <= 360, got 400"),
    "pull above 1": (text(with_value("planning.sampler", {"pull": 1.5})),
                     r"planning\.sampler\.pull: must be <= 1, got 1\.5"),
    "max_neighbours zero": (text(with_value("planning.sampler", {"max_neighbours": 0})),
                            r"^bad\.yaml: planning\.sampler\.max_neighbours: must be >= 1, got 0$"),
    "max_neighbours negative": (text(with_value("planning.sampler", {"max_neighbours": -3})),
                                r"^bad\.yaml: planning\.sampler\.max_neighbours: must be >= 1, got -3$"),
    "max_neighbours float": (text(with_value("planning.sampler", {"max_neighbours": 2.5})),
                             r"^bad\.yaml: planning\.sampler\.max_neighbours: must be an integer, got 2\.5$"),
    "max_neighbours string": (text(with_value("planning.sampler", {"max_neighbours": "many"})),
                              r"^bad\.yaml: planning\.sampler\.max_neighbours: must be an integer, got 'many'$"),
    "max_neighbours bool": (text(with_value("planning.sampler", {"max_neighbours": True})),
                            r"^bad\.yaml: planning\.sampler\.max_neighbours: must be an integer, got True$"),
    "max_neighbours misspelt": (text(with_value("planning.sampler", {"max_neighbors": 5})),
                                r"planning\.sampler\.max_neighbors: unknown field \(did you mean 'max_neighbours'\?"),
    "missing sensor": (text(with_value("sensor", ...)), r"^bad\.yaml: sensor: is required$"),
    "missing range": (text(with_value("sensor.range", ...)), r"sensor\.range: is required$"),
    "landmark outside the map": (text(with_value("landmarks[1]", {"name": "lm2", "x": 30, "y": 1})),
                                 r"landmarks\[1\]: landmark lm2 at \(30, 1\) is outside the map"),
    "landmark inside an obstacle": (text(with_value("landmarks[1]", {"name": "lm2", "x": 5, "y": 2})),
                                    r"landmarks\[1\]: landmark lm2 at \(5, 2\) is not in the map's free space"),
    "self-intersecting boundary": (text(with_value("map.boundary", BOWTIE)),
                                   r"map\.boundary: the boundary is not a valid simple polygon \(Self-intersection"),
    "self-intersecting obstacle": (text(with_value("map.obstacles[0].polygon", [[4, 1], [6, 3], [6, 1], [4, 3]])),
                                   r"map\.obstacles\[0\]\.polygon: obstacle wall1 is not a valid simple polygon"),
    "zero-area obstacle": (text(with_value("map.obstacles[0].polygon", [[4, 1], [5, 1], [6, 1]])),
                           r"map\.obstacles\[0\]\.polygon: obstacle wall1 is not a valid simple polygon|has zero area"),
    "obstacle outside boundary": (text(with_value("map.obstacles[0].polygon", [[20, 1], [21, 1], [21, 2], [20, 2]])),
                                  r"map\.obstacles\[0\]\.polygon: obstacle wall1 is outside map\.boundary"),
    "obstacle partly outside": (text(with_value("map.obstacles[0].polygon", [[9, 1], [11, 1], [11, 2], [9, 2]])),
                                r"obstacle wall1 is partly outside map\.boundary, got \[\[9, 1\], \[11, 1\]"),
    "obstacles not a list": (text(with_value("map.obstacles", {"a": 1})), r"map\.obstacles: must be a list"),
    "ros_map and boundary": (text(with_value("map.ros_map", "maps/x.yaml")),
                             r"map\.ros_map: cannot be combined with map\.boundary"),
    "ros_map file missing": (text(with_value("map", {"ros_map": "nowhere.yaml"})),
                             r"map\.ros_map: cannot read 'nowhere\.yaml'"),
    "start in an obstacle": (text(with_value("belief.mu0", [5.0, 2.0, 0.0])),
                             r"belief\.mu0: start \(5\.0, 2\.0\) is not collision-free for a robot of radius 0\.2"),
    "goal outside": (text(with_value("goal", [12.0, 2.0, 0.0])), r"goal: goal \(12\.0, 2\.0\) is not collision-free"),
    "goal is the start": (text(with_value("goal", [1.0, 2.0, 1.0])), r"goal: goal \(1\.0, 2\.0\) is the start pose"),
    "mu0 of two numbers": (text(with_value("belief.mu0", [1, 2])), r"belief\.mu0: must be a list of 3 numbers, got \[1, 2\]"),
    "sigma0 not positive definite": (text(with_value("belief.sigma0", [[1, 0, 0], [0, -1, 0], [0, 0, 1]])),
                                     r"belief\.sigma0: must be positive definite"),
    "sigma0 not symmetric": (text(with_value("belief.sigma0", [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]])),
                             r"belief\.sigma0: must be symmetric"),
    "robot too big": (text(with_value("robot.radius", 3.0)), r"robot\.radius: the robot does not fit anywhere in the map, got 3"),
    "no noise": (text(with_value("robot.noise", {"trans": 0, "drift": 0})),
                 r"robot\.noise: trans and drift cannot both be 0"),
    "battery below threshold": (text(with_value("battery", {"charge": 10, "threshold": 20})),
                                r"battery\.charge: must be above battery\.threshold \(20\), got 10"),
    "safety k and probability": (text({**BASE, "safety": {"k_sigma": 3, "probability": 0.9}}),
                                 r"^bad\.yaml: safety: give k_sigma or probability, not both"),
    "safety probability 1": (text({**BASE, "safety": {"probability": 1}}),
                             r"^bad\.yaml: safety\.probability: must be < 1, got 1$"),
    "safety k negative": (text({**BASE, "safety": {"k_sigma": -1}}), r"^bad\.yaml: safety\.k_sigma: must be > 0, got -1$"),
    "duplicate yaml key": ("name: tiny\nname: other\n", r"^bad\.yaml: not valid YAML at line 2, column 1: duplicate field 'name'"),
    "invalid yaml": ("name: [tiny\n", r"^bad\.yaml: not valid YAML at line \d+, column \d+"),
    "extends a missing file": ("extends: nowhere.yaml\n", r"^bad\.yaml: extends: cannot read 'nowhere\.yaml': No such file or directory$"),
    "extends itself": ("extends: bad.yaml\n", r"^bad\.yaml: extends: cycle of extends: bad\.yaml -> bad\.yaml"),
    "extends not a string": ("extends: [a.yaml]\n", r"^bad\.yaml: extends: must be the path of a scenario file"),
}


def test_safety_probability_converts_to_k(tmp_path) -> None:
    from tmpgen.scenario.scenario import load_scenario

    p = tmp_path / "ok.yaml"
    p.write_text(text({**BASE, "safety": {"probability": 0.9}}))
    s = load_scenario(p)
    assert s.safety.k_sigma == pytest.approx(math.sqrt(-2 * math.log(0.1)))
    assert s.safety.probability == pytest.approx(0.9)
    p.write_text(text(BASE))
    assert load_scenario(p).safety.k_sigma == 3.0


def test_catalogue_is_large_enough() -> None:
    assert len(CASES) >= 20


@pytest.mark.parametrize(("content", "message"), list(CASES.values()), ids=list(CASES))
def test_load_refuses(tmp_path: Path, content: str, message: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(content, encoding="utf-8")
    with pytest.raises(ScenarioError, match=message):
        load_scenario(f)


@pytest.mark.parametrize(("content", "message"), list(CASES.values()), ids=list(CASES))
def test_cli_sample_refuses(tmp_path: Path, content: str, message: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(content, encoding="utf-8")
    out = tmp_path / "out"
    result = CliRunner().invoke(cli, ["sample", str(f), "-o", str(out)])
    assert result.exit_code != 0
    assert re.search(message.lstrip("^").rstrip("$"), result.output), result.output
    assert not out.exists() or not any(out.iterdir())


def test_base_of_the_catalogue_is_valid(tmp_path: Path) -> None:
    f = tmp_path / "good.yaml"
    f.write_text(text(BASE), encoding="utf-8")
    s = load_scenario(f)
    assert s.name == "tiny" and [lm.name for lm in s.landmarks] == ["lm1", "lm2"]
