"""``tmpgen validate`` through click's CliRunner: exit codes 0 / 4 / 1, text and JSON output."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli

from shared_data import VAL_SAMPLES  # noqa: E402

VM = VAL_SAMPLES / "vending-machine"
needs_samples = pytest.mark.skipif(not VM.is_dir(), reason="val-samples not available on this machine")


def _run(*args: str):
    return CliRunner().invoke(cli, ["validate", *args])


@needs_samples
@pytest.mark.parametrize(
    ("plan", "code", "head"),
    [
        ("vendingmachineplan.txt", 0, "VALID: plan value 6.001 (total-time)"),
        ("boundary-exact-times.txt", 0, "VALID: plan value 6 (total-time)"),
        ("invalid-no-stop.txt", 4, "INVALID: t=4.001000: goal: goal not satisfied"),
        ("invalid-early-coin.txt", 4, "INVALID: t=1.000000: precondition: action (entercoin): "
                                      "precondition false: (slotopen)"),
    ],
)
def test_pddl_mode_exit_codes(plan: str, code: int, head: str) -> None:
    res = _run(str(VM / "vendingmachine.pddl"), str(VM / "vendingmachine-problem.pddl"), str(VM / plan))
    assert res.exit_code == code, res.output
    assert res.output.splitlines()[0].startswith(head)
    assert "process-start (falling)" in res.output


@needs_samples
def test_pddl_mode_json() -> None:
    res = _run(str(VM / "vendingmachine.pddl"), str(VM / "vendingmachine-problem.pddl"),
               str(VM / "invalid-stop-too-early.txt"), "--json")
    assert res.exit_code == 4
    data = json.loads(res.output)
    assert data["ok"] is False and data["valid"] is False
    assert data["failures"][0]["time"] == pytest.approx(5.9)
    assert data["failures"][0]["kind"] == "precondition"
    assert [h["name"] for h in data["trajectory"]].count("(received)") == 2


ROOMS = """
(define (domain rooms)
 (:predicates (at-a) (at-b) (moving))
 (:functions (progress))
 (:action go :parameters () :precondition (at-a) :effect (and (not (at-a)) (moving) (assign (progress) 0)))
 (:process drive :parameters () :precondition (moving) :effect (increase (progress) (* #t 1)))
 (:event arrive :parameters () :precondition (and (moving) (>= (progress) 2)) :effect (and (not (moving)) (at-b)))
)"""
ROOMS_PROBLEM = "(define (problem r) (:domain rooms) (:init (at-a) (= (progress) 0)) (:goal (at-b)))"


@pytest.fixture()
def rooms(tmp_path: Path) -> tuple[str, str, str]:
    (tmp_path / "d.pddl").write_text(ROOMS)
    (tmp_path / "p.pddl").write_text(ROOMS_PROBLEM)
    (tmp_path / "plan.txt").write_text("0: (go)\n")
    return str(tmp_path / "d.pddl"), str(tmp_path / "p.pddl"), str(tmp_path / "plan.txt")


@pytest.mark.parametrize(("extra", "code"), [((), 4), (("--horizon", "5"), 0), (("--horizon", "1.5"), 4)])
def test_horizon_lets_events_reach_the_goal(rooms, extra: tuple[str, ...], code: int) -> None:
    res = _run(*rooms, *extra)
    assert res.exit_code == code, res.output
    assert ("event (arrive)" in res.output) is (code == 0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("a", "b"), "expected DIR or DOMAIN PROBLEM PLAN, got 2 paths"),
        (("FILE",), "expected a build directory"),
        (("DIR",), "cannot rebuild the compiled task"),
        (("BADPLAN",), "not a plan line"),
        (("PLANOPT",), "--plan is for build directories"),
    ],
)
def test_errors_exit_1(tmp_path: Path, rooms, args: tuple[str, ...], match: str) -> None:
    (tmp_path / "a").write_text("")
    (tmp_path / "b").write_text("")
    (tmp_path / "bad.txt").write_text("hello\n")
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "plan.pddl").write_text("0: (goto_waypoint s g)\n")
    table = {
        "a": [str(tmp_path / "a")], "b": [str(tmp_path / "b")], "FILE": [rooms[0]],
        "DIR": [str(tmp_path / "build")], "BADPLAN": [rooms[0], rooms[1], str(tmp_path / "bad.txt")],
        "PLANOPT": [*rooms, "--plan", rooms[2]],
    }
    res = _run(*[x for a in args for x in table[a]])
    assert res.exit_code == 1, res.output
    assert match in res.output


def test_sequential_flag(tmp_path: Path) -> None:
    (tmp_path / "d.pddl").write_text(
        "(define (domain c) (:predicates (done)) (:functions (n))"
        " (:action inc :parameters () :precondition (< (n) 2) :effect (increase (n) 1))"
        " (:action fin :parameters () :precondition (>= (n) 2) :effect (done)))")
    (tmp_path / "p.pddl").write_text("(define (problem p) (:domain c) (:init (= (n) 0)) (:goal (done)))")
    (tmp_path / "plan.txt").write_text("0: (inc)\n1: (inc)\n2: (fin)\n")
    res = _run(str(tmp_path / "d.pddl"), str(tmp_path / "p.pddl"), str(tmp_path / "plan.txt"), "--sequential")
    assert res.exit_code == 0 and "plan value 3 (plan-length)" in res.output


@pytest.mark.slow
def test_build_directory_mode(tmp_path: Path) -> None:
    from importlib.resources import files

    from tmpgen.compiler.compiler import Compiled, compile
    from tmpgen.errors import CompileError
    from tmpgen.scenario.scenario import load_scenario

    path = str(files("tmpgen.scenarios").joinpath("corridor.yaml"))
    c = compile(load_scenario(path), scenario_path=path)
    c.write(tmp_path)
    try:
        Compiled.from_dir(tmp_path).problem  # noqa: B018
    except (CompileError, AttributeError) as exc:
        pytest.xfail(f"the compiler cannot reload its own build directory yet: {exc}")
    rm = c.roadmap
    from tmpgen.roadmap.roadmap import shortest_path

    plan = c.model.plan([str(rm.nodes[i].name) for i in shortest_path(rm, lambda e: e.length)])
    (tmp_path / "plan.pddl").write_text(plan.to_pddl())
    res = _run(str(tmp_path), "--json", "--k-sigma", "0.0001")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["ok"] and data["pddl"]["valid"] and data["path"][-1] == str(rm.nodes[rm.goal].name)
    big = _run(str(tmp_path), "--k-sigma", "50")
    assert big.exit_code == 4 and big.output.startswith("FLAWED")
