"""When the chance constraint leaves no plan (issue 25, point 3): the best confidence the roadmap
has a plan for, that plan written apart and marked unsafe, never the result's plan; oracle: the
validator passes the plan's ellipses at that k (and the requested k refuses them)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # two builds and solves of a fresh map (about a minute on 2 cores)

from tmpgen.pipeline import run
from tmpgen.plan import Plan
from tmpgen.check.validate import validate

#: A 12 x 8 m room split by a wall with a 1 m door, written from the schema (a user's first map):
#: no 3-sigma plan passes the door by default.
DOOR_ROOM = """\
name: door_room
map:
  boundary: [[0, 0], [12, 0], [12, 8], [0, 8]]
  obstacles:
    - {name: wall_s, polygon: [[5.9, 0], [6.1, 0], [6.1, 3.5], [5.9, 3.5]]}
    - {name: wall_n, polygon: [[5.9, 4.5], [6.1, 4.5], [6.1, 8], [5.9, 8]]}
robot: {radius: 0.2, speed: 0.5, noise: {trans: 0.004, drift: 0.0015, turn: 0.002}}
sensor: {range: 3.0, fov_deg: 360, range_std: 0.05, bearing_std_deg: 2.0}
landmarks:
  - {name: west, x: 2.0, y: 6.0}
  - {name: east, x: 10.0, y: 2.0}
belief: {mu0: [1.5, 1.5, 0.0], sigma0: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.001]]}
goal: [10.5, 6.5, 0.0]
planning: {poses: 40, delta: 1.0, dfactor: 1, horizon: 60, seed: 3}
"""


@pytest.fixture(scope="module")
def unsolved(tmp_path_factory):
    d = tmp_path_factory.mktemp("door")
    (d / "door_room.yaml").write_text(DOOR_ROOM)
    done = run(d / "door_room.yaml", output=d / "OUT", planner="exact", suggest=3)
    return d / "OUT", done


def test_no_safe_plan_says_the_best_confidence_and_writes_its_plan_apart(unsolved) -> None:
    out, done = unsolved
    if done.exit_code == 0:
        pytest.skip("this roadmap has a safe plan (the sampler changed): nothing to relax")
    assert done.exit_code == 2
    msg = done.result.message
    assert "the best confidence found on this roadmap is k = " in msg and "NOT safe at 3 sigma" in msg
    assert not (out / "plan.pddl").exists()  # never the result's plan
    info = json.loads((out / "relaxed" / "relaxed.json").read_text())
    assert info["safe"] is False and 0 < info["k_sigma"] < info["k_requested"] == 3.0
    neck = info["bottleneck"]  # where the margin is smallest: k_sigma is its clearance over its sigma
    assert neck["sigma_needed"] == pytest.approx(neck["clearance"] / 3.0, rel=1e-9)
    assert neck["clearance"] / neck["sigma_reached"] == pytest.approx(info["k_sigma"], rel=1e-9)
    assert neck["sigma_reached"] > neck["sigma_needed"] and "the bottleneck is at (" in done.result.headline
    plan = Plan.parse((out / "relaxed" / "plan.pddl").read_text(), timed=False)
    at_k = validate(out, plan, k_sigma=info["k_sigma"])
    assert at_k.numbers["ellipse_violations"] == 0  # the validator's own ellipses fit at that k
    at_3 = validate(out, plan)
    assert at_3.numbers["ellipse_violations"] > 0 and not at_3.ok


def test_a_new_run_removes_the_old_relaxed_plan(unsolved, tmp_path: Path) -> None:
    """relaxed/ is part of the result set: a run that finds a safe plan leaves no stale one."""
    import shutil

    src, done = unsolved
    if not (src / "relaxed").exists():
        pytest.skip("no relaxed plan was written")
    out = tmp_path / "OUT"  # a copy: the module's other tests read the unsolved directory
    shutil.copytree(src, out)
    (tmp_path / "open.yaml").write_text(DOOR_ROOM.replace("wall_n, polygon: [[5.9, 4.5]", "wall_n, polygon: [[5.9, 6.5]"))
    again = run(tmp_path / "open.yaml", output=out, planner="exact")
    if again.exit_code == 0:
        assert not (out / "relaxed" / "plan.pddl").exists()
        assert not (out / "suggested").exists()


def test_plot_of_the_unsolved_directory_draws_the_relaxed_route_and_its_bottleneck(unsolved, tmp_path) -> None:
    """issue 25, point 3: `tmpgen plot` on the unsolved directory draws the map with the relaxed
    route and the bottleneck; a broken relaxed.json is an error naming the file, not a traceback."""
    import shutil

    from click.testing import CliRunner

    from tmpgen.cli import cli

    out, done = unsolved
    if done.exit_code == 0:
        pytest.skip("this roadmap has a safe plan (the sampler changed): nothing to relax")
    res = CliRunner().invoke(cli, ["plot", str(out), "-o", str(tmp_path / "pics")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "pics" / "plan.png").stat().st_size > 0
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    (broken / "relaxed" / "relaxed.json").write_text('{"path": ["nowhere"], "k_sigma": 1}')
    res = CliRunner().invoke(cli, ["plot", str(broken), "-o", str(tmp_path / "pics2")])
    assert res.exit_code == 1 and "relaxed.json: not a relaxed answer of this roadmap" in res.output
    assert "Traceback" not in res.output


def test_suggested_landmarks_make_the_task_feasible_on_its_roadmap(unsolved, tmp_path: Path) -> None:
    """issue 25, point 3 (what would make it feasible): the suggested landmarks, added to the
    scenario and built on the same roadmap as a user would (``tmpgen build --roadmap``), give a
    safe plan: the exact planner solves it and the validator passes it (oracle: an independent
    build and solve, not the suggestion's own run).  Each landmark lies in the free space."""
    import yaml
    from click.testing import CliRunner

    from tmpgen.cli import cli
    from tmpgen.scenario.geometry import build_world
    from tmpgen.scenario.scenario import load_scenario

    out, done = unsolved
    if done.exit_code == 0:
        pytest.skip("this roadmap has a safe plan (the sampler changed): nothing to suggest")
    info = json.loads((out / "suggested" / "suggestion.json").read_text())
    assert info["verified"] is True and info["reaches"] is True and 1 <= len(info["landmarks"]) <= 3
    assert "would make it feasible on this roadmap" in done.result.headline
    assert (out / "suggested" / "plan.pddl").is_file() and not (out / "plan.pddl").exists()
    added = yaml.safe_load((out / "suggested" / "landmarks.yaml").read_text())["landmarks"]
    assert [a["name"] for a in added] == [m["name"] for m in info["landmarks"]]
    doc = yaml.safe_load(DOOR_ROOM)
    doc["landmarks"] += added
    (tmp_path / "door_room.yaml").write_text(yaml.safe_dump(doc))
    world = build_world(load_scenario(tmp_path / "door_room.yaml").map, 0.0)
    assert all(world.free.covers(__import__("shapely").Point(a["x"], a["y"])) for a in added)
    res = CliRunner().invoke(cli, ["build", str(tmp_path / "door_room.yaml"), "--roadmap", str(out / "roadmap.json"),
                                   "-o", str(tmp_path / "B")])
    assert res.exit_code == 0, res.output
    again = run(tmp_path / "B", planner="exact")
    assert again.exit_code == 0 and again.verdict is not None and again.verdict.label == "VALID"
    assert again.result.stats["cost"] == pytest.approx(info["cost"], rel=1e-6)


def test_suggest_landmarks_is_refused_below_zero_and_absent_without_the_chance_constraint() -> None:
    from tmpgen.errors import PlannerError
    from tmpgen.suggest import suggest_landmarks
    import tmpgen

    with pytest.raises(PlannerError, match=r"^--suggest-landmarks: must be an integer >= 0 of landmarks, got -1$"):
        run("corridor", suggest=-1)
    c = tmpgen.compile(tmpgen.load_scenario("corridor"), options=tmpgen.CompileOptions(flavour="numeric", chance=False))
    assert suggest_landmarks(c) is None  # no chance constraint: every roadmap route is safe


def test_the_cli_prints_the_headline_and_its_why_as_two_lines(unsolved, tmp_path: Path) -> None:
    """The no-plan answer is a headline and an indented ``why:`` line: real lines, not an escaped
    ``\\x0a`` inside one (the control-character filter runs per line)."""
    import shutil

    from click.testing import CliRunner

    from tmpgen.cli import cli

    src, done = unsolved
    if done.exit_code == 0:
        pytest.skip("this roadmap has a safe plan (the sampler changed): no headline")
    out = tmp_path / "OUT"
    shutil.copytree(src, out)
    res = CliRunner().invoke(cli, ["solve", str(out), "--planner", "exact", "--quiet"])
    assert res.exit_code == 2, res.output
    lines = res.output.splitlines()
    assert "\\x0a" not in res.output and lines[-2].startswith("unsolvable: no safe plan on this roadmap")
    assert lines[-1].startswith("  why: no safe plan on this roadmap"), lines
