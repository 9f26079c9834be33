"""``tmpgen sample``: outputs, overrides, bundled names, determinism and the error edge."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.roadmap.roadmap import Roadmap
from tmpgen.scenario.scenario import bundled_scenarios, load_scenario

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(*args: str):
    return CliRunner().invoke(cli, ["sample", *args])


@pytest.mark.slow
def test_bundled_name_writes_json_and_png(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = run("corridor", "-o", str(out))
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["roadmap.json", "roadmap.png"]
    rm = Roadmap.read(out / "roadmap.json")
    assert rm.scenario == "corridor" and len(rm.nodes) == 40 and rm.seed == load_scenario("corridor").planning.seed
    assert (out / "roadmap.png").read_bytes().startswith(PNG_MAGIC)
    assert "corridor: 40 poses" in result.output


@pytest.mark.slow
@pytest.mark.parametrize(("poses", "seed"), [(12, 3), (25, 0)])
def test_poses_and_seed_override(tmp_path: Path, poses: int, seed: int) -> None:
    result = run(str(bundled_scenarios()["corridor"]), "-o", str(tmp_path), "--poses", str(poses), "--seed", str(seed))
    assert result.exit_code == 0, result.output
    data = json.loads((tmp_path / "roadmap.json").read_text(encoding="utf-8"))
    assert len(data["nodes"]) == poses and data["seed"] == seed


@pytest.mark.slow
def test_output_is_byte_identical_for_the_same_seed(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    assert run("office", "-o", str(a)).exit_code == 0
    assert run("office", "-o", str(b)).exit_code == 0
    for name in ("roadmap.json", "roadmap.png"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_sampling_error_is_a_click_error_without_outputs(tmp_path: Path) -> None:
    """A start closed in by walls: the sampler refuses, nothing is written."""
    data = yaml.safe_load(bundled_scenarios()["corridor"].read_text(encoding="utf-8"))
    data["map"]["obstacles"].append({"name": "cage", "polygon": [[2.5, 0], [2.7, 0], [2.7, 5], [2.5, 5]]})
    f = tmp_path / "caged.yaml"
    f.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    result = run(str(f), "-o", str(out))
    assert result.exit_code == 1
    assert "Error: caged.yaml: start and goal are not connected" in result.output
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(("args", "message"), [
    (["no_such_scenario", "-o", "OUT"], r"no_such_scenario: no such file and no bundled scenario of that "
                                       r"name \(bundled: corridor, corridor_battery, "),
    (["missing.yaml", "-o", "OUT"], r"missing\.yaml: cannot read file: No such file or directory"),
    (["corridor", "-o", "OUT", "--poses", "1"], r"corridor\.yaml: planning\.poses: must be >= 2, got 1"),
    (["corridor", "-o", "OUT", "--seed", "-4"], r"corridor\.yaml: planning\.seed: must be >= 0, got -4"),
    (["corridor", "-o", "OUT", "--poses", "3"], r"corridor\.yaml: start and goal are not connected in the roadmap"),
])
def test_bad_invocations(tmp_path: Path, args: list[str], message: str) -> None:
    out = tmp_path / "out"
    result = run(*[str(out) if a == "OUT" else a for a in args])
    assert result.exit_code == 1
    assert re.search(message, result.output), result.output
    assert not out.exists() or not any(out.iterdir())


def test_output_option_is_required() -> None:
    result = run("corridor")
    assert result.exit_code == 1 and "Missing option '-o'" in result.output  # 1, never 2 ("no plan exists")


def test_plotting_layers_and_save_figure(tmp_path: Path) -> None:
    from tmpgen.scenario.geometry import build_world
    from tmpgen.report.plotting import draw_roadmap, draw_scenario, new_figure, save_figure
    from tmpgen.roadmap.sampling import sample_roadmap
    from tmpgen.scenario.scenario import load_scenario

    s = load_scenario("corridor").with_planning(poses=20)
    world = build_world(s.map, s.robot.radius)
    fig, ax = new_figure(world=world)
    draw_scenario(ax, s, world)
    draw_roadmap(ax, sample_roadmap(s, world))
    assert len(ax.collections) >= 2 and len(ax.patches) >= len(s.landmarks)
    path = save_figure(fig, tmp_path / "fig.png")
    assert path.read_bytes().startswith(PNG_MAGIC)
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]  # no temporary files left
