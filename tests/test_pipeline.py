"""tmpgen.run: the pipeline behind `tmpgen solve` and `tmpgen bench`, called as a library."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tmpgen
from tmpgen.errors import PlannerError

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "golden" / "tiny.yaml"


pytestmark = [pytest.mark.java, pytest.mark.slow]  # conftest skips java tests, saying why, without Java


def test_run_builds_solves_validates_and_writes(tmp_path):
    done = tmpgen.run(TINY, output=tmp_path, timeout=120, chance=False)  # tiny's edges fail k = 3
    assert done.planned.status is tmpgen.Status.SOLVED and done.compiled is not None
    assert done.verdict is not None and done.result.validation["ok"] is done.verdict.ok
    assert done.exit_code == (0 if done.verdict.ok else 4) and done.build_s > 0 and done.solve_s > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["domain.pddl", "enhsp.log", "names.json", "plan.pddl",
                                                          "problem.pddl", "result.json", "roadmap.json"]
    assert json.loads((tmp_path / "result.json").read_text())["status"] == done.result.status.value
    again = tmpgen.run(tmp_path, timeout=120, validate=False)  # the build directory, recompiled
    assert again.compiled is not None and again.verdict is None and again.result.validation is None
    assert again.planned.plan == done.planned.plan


def test_run_refuses_overrides_of_a_build(tmp_path):
    compiled = tmpgen.compile(tmpgen.load_scenario(TINY))
    with pytest.raises(PlannerError, match="--delta 0.25 differs from the compiled delta"):
        tmpgen.run(compiled, delta=0.25)
    with pytest.raises(PlannerError, match="--poses 5: a compiled task has its roadmap"):
        tmpgen.run(compiled, poses=5)


@pytest.mark.parametrize("built, given, words", [
    (False, True, "--chance differs from the compiled task without the chance constraint"),
    (True, False, "--no-chance differs from the compiled task with the chance constraint"),
])
def test_a_flag_override_is_worded_as_the_flag(tmp_path, built, given, words):
    from tmpgen.pipeline import check_file_overrides
    from tmpgen.solve import read_names

    tmpgen.compile(tmpgen.load_scenario(TINY), options=tmpgen.CompileOptions(chance=built)).write(tmp_path)
    with pytest.raises(PlannerError, match=f"^{words} \\(rebuild from the scenario to change it\\)$"):
        check_file_overrides(read_names(tmp_path), chance=given)
    check_file_overrides(read_names(tmp_path), chance=built)  # equal: no complaint
