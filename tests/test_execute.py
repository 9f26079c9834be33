"""Execution in the verdict (issue 24, point 2): ``tmpgen solve`` and ``tmpgen validate`` execute a
plan valid in the model in tmpgen.check.execution's world, and a plan whose execution breaks its promise
is FRAGILE (exit 5), not VALID.

Measured (docs/validate.md, "Execution"): the default detour_lanes plan is valid in the model with a
planned goal trace of 0.094 (eta 0.20), but executed it arrives within eta in about half the runs;
the corridor's plan keeps both promises.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.plan import Plan
from tmpgen.planners.status import Status
from tmpgen.stats import Interval


def _invoke(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(cli, list(args))


@pytest.fixture(scope="module")
def lanes(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """``tmpgen solve detour_lanes -o D --no-robust-replan`` (the defaults otherwise: ENHSP, numeric,
    200 execution runs): the paper's sensing model's plan, FRAGILE."""
    d = tmp_path_factory.mktemp("lanes") / "D"
    res = _invoke("solve", "detour_lanes", "-o", str(d), "--no-robust-replan")
    return d, res


@pytest.fixture(scope="module")
def lanes_exact(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """detour_lanes solved by the exact planner (no Java) into a directory."""
    d = tmp_path_factory.mktemp("lanes_exact") / "D"
    res = _invoke("solve", "detour_lanes", "-o", str(d), "--planner", "exact", "--no-execute")
    assert res.exit_code == 0, res.output
    return d


@pytest.fixture(scope="module")
def compiled(lanes_exact: Path):  # type: ignore[no-untyped-def]
    """The exact planner's detour_lanes build as a Compiled (its UP problem built once)."""
    from tmpgen.compiler.compiler import Compiled

    c = Compiled.from_dir(lanes_exact)
    _ = c.up_problem
    return c


def _plan(d: Path) -> Plan:
    return Plan.read(d / "plan.pddl", timed=False)


# ----------------------------------------------------------------------------- tmpgen solve


@pytest.mark.java
@pytest.mark.slow
def test_detour_lanes_default_solve_is_fragile(lanes):
    d, res = lanes
    assert res.exit_code == 5, res.output
    data = json.loads((d / "result.json").read_text())
    assert data["status"] == "fragile" and data["exit_code"] == 5
    assert data["validation"]["ok"] is False and data["validation"]["verdict"] == "FRAGILE"
    ex = data["execution"]
    assert ex == data["validation"]["details"]["execution"]
    assert ex["runs"] == 200 and ex["seed"] == 0 and ex["promise"] == 0.95 and ex["verdict"] == "FRAGILE"
    assert ex["eta"] == 0.2 and ex["eta_rate"]["hi"] < 0.95  # the interval lies below the promise
    assert ex["eta_rate"]["lo"] <= ex["eta_rate"]["value"] <= ex["eta_rate"]["hi"]
    assert ex["planned_trace"] < 0.2 < ex["executed_trace"]["value"]  # 0.094 planned, ~0.23 executed
    assert set(ex["collision_rate"]) == {"value", "lo", "hi"} and 0 < ex["collision_bound"] <= 1
    assert any("below the promised 0.95" in r for r in ex["reasons"])
    line = res.output.strip().splitlines()[-1]
    assert line.startswith("fragile: ") and "[FRAGILE]" in line
    assert "[executed x200: within eta " in line and "(promise >= 0.95)" in line and "collisions " in line
    assert (d / "plan.pddl").is_file()  # a FRAGILE plan is published: simulate and validate read it


@pytest.mark.java
@pytest.mark.slow
def test_no_execute_keeps_todays_behaviour(lanes, tmp_path):
    d, _ = lanes
    res = _invoke("solve", str(d), "-o", str(tmp_path / "N"), "--no-execute")
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "N" / "result.json").read_text())
    assert data["status"] == "solved" and data["execution"] is None and data["validation"]["ok"] is True
    line = res.output.strip().splitlines()[-1]
    assert "[valid]" in line and "executed" not in line


@pytest.mark.java
@pytest.mark.slow
def test_corridor_stays_valid_with_execution(tmp_path):
    res = _invoke("solve", "corridor", "-o", str(tmp_path / "C"))
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "C" / "result.json").read_text())
    ex = data["execution"]
    assert data["status"] == "solved" and ex["verdict"] == "VALID" and ex["reasons"] == []
    assert ex["eta_rate"] is None  # the corridor has no eta: only the collision promise
    assert ex["collision_rate"]["lo"] <= ex["collision_bound"]
    assert "[valid] [executed x200: collisions " in res.output


@pytest.mark.slow
def test_a_fragile_plan_is_replanned_with_robust_sensing(tmp_path):
    """By default a scenario's FRAGILE plan is planned again with robust sensing on the same roadmap
    (issue 24, point 1): detour_lanes' spur plan (within eta in about half the runs) gives way to the
    north loop, VALID and within eta in every one of the 200 runs; the build written is the robust
    one (names.json's ``sensing``), so ``tmpgen validate D`` checks the same model and agrees."""
    d = tmp_path / "D"
    res = _invoke("solve", "detour_lanes", "-o", str(d), "--planner", "exact")
    assert res.exit_code == 0, res.output
    data = json.loads((d / "result.json").read_text())
    assert data["status"] == "solved" and data["validation"]["ok"] is True
    assert "re-planned with robust sensing" in data["message"] and "was FRAGILE" in data["message"]
    ex = data["execution"]
    assert ex["verdict"] == "VALID" and ex["eta_rate"]["lo"] >= 0.95
    assert ex["executed_trace"]["value"] <= ex["planned_trace"] < 0.2
    assert "replan" in data["times"]
    names = json.loads((d / "names.json").read_text())
    assert names["sensing"]["robust"] is True and names["sensing"]["robust_k"] == pytest.approx(2.4477, abs=1e-4)
    again = _invoke("validate", str(d))
    assert again.exit_code == 0, again.output
    off = _invoke("solve", "detour_lanes", "-o", str(tmp_path / "N"), "--planner", "exact", "--no-robust-replan")
    assert off.exit_code == 5 and "re-planned" not in off.output


# ----------------------------------------------------------------------------- tmpgen validate


def test_validate_cli_says_fragile_and_exits_5(lanes_exact):
    res = _invoke("validate", str(lanes_exact))
    assert res.exit_code == 5, res.output
    out = res.output
    assert out.startswith("FRAGILE (valid in PDDL and in the continuous model, its execution breaks the plan's promise)")
    assert "  - execution: the robot arrives with tr(Sigma) < eta 0.2 in " in out
    assert "  execution (200 runs, seed 0, " in out and "): FRAGILE" in out
    assert "(promise >= 0.95)" in out and "Boole bound per run" in out


@pytest.mark.slow
def test_validate_cli_no_execute_json_and_promise(lanes_exact):
    res = _invoke("validate", str(lanes_exact), "--no-execute")
    assert res.exit_code == 0 and res.output.startswith("VALID: "), res.output
    assert "execution (" not in res.output
    res = _invoke("validate", str(lanes_exact), "--json", "--runs", "100", "--seed", "3")
    assert res.exit_code == 5, res.output
    data = json.loads(res.output)
    assert data["verdict"] == "FRAGILE" and data["fragile"] is True and data["ok"] is False and not data["flawed"]
    assert data["execution"]["runs"] == 100 and data["execution"]["seed"] == 3
    # a weaker promise the executed rate meets (its upper bound is above 0.3): VALID
    res = _invoke("validate", str(lanes_exact), "--promise", "0.3")
    assert res.exit_code == 0 and res.output.startswith("VALID: "), res.output
    assert "execution (200 runs, seed 0, " in res.output and "): VALID" in res.output


# ----------------------------------------------------------------------------- the API


def test_validate_api_defaults_to_the_cli_and_is_deterministic(lanes_exact, compiled):
    from tmpgen.check.validate import validate

    plan = _plan(lanes_exact)
    v = validate(compiled, plan)
    assert v.fragile and not v.ok and not v.flawed and v.pddl_valid and v.label == "FRAGILE"
    assert v.execution.runs == 200 and v.execution.seed == 0 and v.execution.promise == 0.95
    again = validate(compiled, plan)
    assert again.execution.to_json() | {"seconds": 0} == v.execution.to_json() | {"seconds": 0}  # seeded
    off = validate(compiled, plan, execute=False)
    assert off.ok and off.label == "VALID" and off.execution is None and off.to_dict()["execution"] is None


def test_run_api_folds_fragile_into_the_status(compiled):
    from tmpgen.pipeline import run

    c = compiled
    done = run(c, planner="exact", runs=100)
    assert done.status is Status.FRAGILE and done.exit_code == 5 and done.verdict is not None
    assert done.result.execution is not None and done.result.execution["runs"] == 100
    assert done.result.to_json()["execution"]["verdict"] == "FRAGILE"
    off = run(c, planner="exact", execute=False)
    assert off.status is Status.SOLVED and off.result.execution is None


def test_a_flawed_plan_is_not_executed(lanes_exact, compiled):
    from tmpgen.check.validate import validate

    v = validate(compiled, _plan(lanes_exact), k_sigma=50.0)  # ellipses far too big: FLAWED
    assert v.label == "FLAWED" and v.execution is None and not v.fragile


# ----------------------------------------------------------------------------- the rule


def test_execution_check_rule(lanes_exact):
    from tmpgen.check.execution import execution_check, load_execution, simulate_plan

    s = simulate_plan(load_execution(lanes_exact), runs=100, seed=0)
    assert execution_check(s).fragile  # the eta rate's upper bound is below 0.95
    kept = replace(s, eta_rate=Interval(0.97, 0.93, 0.99))
    assert not execution_check(kept).fragile and execution_check(kept).verdict == "VALID"
    # the collision promise: the rate's lower bound above the Boole bound per run
    bound = s.chance.run_bound
    crash = replace(kept, collision_rate=Interval(min(1.0, bound + 0.2), min(1.0, bound + 0.1), 1.0))
    check = execution_check(crash)
    assert check.fragile and check.collision_bound == bound
    assert any("collides in" in r and "bound per run" in r for r in check.reasons)
    assert not execution_check(replace(kept, collision_rate=Interval(bound, bound * 0.9, 1.0))).fragile
