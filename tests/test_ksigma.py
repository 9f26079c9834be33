"""Issue 23: the k_sigma and eta a task is planned at have one home (names.json, ``PlannedAt``).

A tiny task at ``safety: {k_sigma: 2.3}`` is built and solved (the exact planner: no Java); plot,
simulate and --replan then use 2.3, an explicit ``--k-sigma 3`` wins; ``solve --eta`` and
``--k-sigma`` go through the build's code path into names.json, result.json and validate.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.compiler.compiler import Compiled
from tmpgen.compiler.manifest import Manifest, PlannedAt
from tmpgen.pipeline import run

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
TINY = GOLDEN / "tiny.yaml"
ROADMAP = GOLDEN / "tiny_roadmap.json"
K = 2.3


def _invoke(*args: str, code: int = 0) -> str:
    res = CliRunner().invoke(cli, list(args))
    assert res.exit_code == code, res.output
    return res.output


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Path:
    """tiny.yaml with the chance constraint at k = 2.3 (tests/golden/tiny_chance.yaml's task)."""
    p = tmp_path_factory.mktemp("sc") / "k23.yaml"
    p.write_text(TINY.read_text() + f"safety: {{k_sigma: {K}}}\n")
    return p


@pytest.fixture(scope="module")
def solved(tmp_path_factory, scenario) -> Path:
    d = tmp_path_factory.mktemp("k23") / "D"
    _invoke("build", str(scenario), "-o", str(d), "--roadmap", str(ROADMAP))
    _invoke("solve", str(d), "--planner", "exact")
    return d


def test_names_json_records_what_the_task_was_planned_at(solved):
    names = json.loads((solved / "names.json").read_text())
    assert names["safety"] == {"k_sigma": K} and names["planning"]["eta"] is None
    m = Manifest.load(solved)
    assert m.k_sigma == K and m.to_json() == names
    c = Compiled.from_dir(solved)
    assert c.planned_at == PlannedAt(k_sigma=K, eta=None) and c.model.chance and c.model.k_sigma == K


def test_an_old_names_json_falls_back_to_chance_then_the_scenario(solved):
    names = json.loads((solved / "names.json").read_text())
    del names["safety"]
    assert Manifest.from_json(names).k_sigma == K  # chance.k_sigma, written before safety was
    assert Manifest.from_json({**names, "chance": None}).k_sigma is None  # the scenario's then applies


def test_validate_reads_the_tasks_k(solved):
    out = json.loads(_invoke("validate", str(solved), "--json"))
    assert out["numbers"]["k_sigma"] == K


def test_plot_draws_the_tasks_k_unless_given(solved, tmp_path):
    from tmpgen.check.planned import load_report
    from tmpgen.report.report import plan_figure

    rep = load_report(solved)
    assert rep.k_sigma == K and rep.planned_at == PlannedAt(K, None)

    def texts(fig):
        legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
        return legend, fig.axes[0].get_title()

    legend, title = texts(plan_figure(rep))
    assert f"planned {K:g}-sigma position ellipses" in legend and "given" not in title
    legend, title = texts(plan_figure(rep, k_sigma=3.0))
    assert "planned 3-sigma position ellipses" in legend
    assert f"3-sigma ellipses (given; the task was planned at {K:g})" in title
    _invoke("plot", str(solved), "-o", str(tmp_path / "P"))
    assert (tmp_path / "P" / "plan.png").is_file()


def test_simulate_uses_the_tasks_k_and_an_explicit_k_wins(solved, tmp_path):
    out = _invoke("simulate", str(solved), "--runs", "50", "--no-plot", "-o", str(tmp_path / "a"))
    data = json.loads((tmp_path / "a" / "simulate.json").read_text())
    assert data["k_sigma"] == data["chance"]["k_sigma"] == data["planned_k_sigma"] == K
    assert f"per-pose chance constraint ({K:g}-sigma as planned, promise <= " in out
    from tmpgen.check.execution import chance_bound

    assert data["chance"]["bound"] == pytest.approx(chance_bound(K))

    out = _invoke("simulate", str(solved), "--runs", "50", "--no-plot", "--k-sigma", "3", "-o", str(tmp_path / "b"))
    data = json.loads((tmp_path / "b" / "simulate.json").read_text())
    assert data["k_sigma"] == data["chance"]["k_sigma"] == 3.0 and data["planned_k_sigma"] == K
    assert data["chance"]["bound"] == pytest.approx(chance_bound(3.0))
    assert f"(3-sigma given, planned at {K:g}, promise <= " in out


def test_replan_uses_the_tasks_k_and_an_explicit_k_wins(solved):
    from tmpgen.execute.replan import ReplanOptions, _Planner, simulate_replan
    from tmpgen.check.execution import load_execution

    ex = load_execution(solved)
    assert ex.k_sigma == K and ex.eta is None
    assert _Planner(ex, ReplanOptions()).scenario.safety.k_sigma == K  # the new plans' chance constraint
    summary = simulate_replan(ex, runs=5)
    assert summary.k_sigma == K and summary.to_json()["k_sigma"] == K and f"unsafe ahead at {K:g} sigma" in summary.text()
    given = load_execution(solved, k_sigma=3.0)
    assert given.k_sigma == 3.0 and _Planner(given, ReplanOptions()).scenario.safety.k_sigma == 3.0
    out = _invoke("simulate", str(solved), "--runs", "5", "--no-plot", "--replan", "--k-sigma", "3")
    assert "unsafe ahead at 3 sigma" in out


def test_solve_eta_reaches_result_json_and_validate(tmp_path, scenario):
    # the exact planner answers a scenario (the sampler places tiny's poses); --eta is the build's
    d = tmp_path / "E"
    _invoke("build", str(scenario), "-o", str(d), "--roadmap", str(ROADMAP), "--eta", "0.5")
    _invoke("solve", str(d), "--planner", "exact")
    res = json.loads((d / "result.json").read_text())
    assert res["validation"]["details"]["numbers"]["eta"] == 0.5
    assert Compiled.from_dir(d).planned_at == PlannedAt(k_sigma=K, eta=0.5)


def test_solve_takes_eta_and_k_sigma_like_build(tmp_path, scenario):
    """``solve SCENARIO --eta X --k-sigma K`` compiles as ``build --eta X --k-sigma K`` does."""
    from tmpgen.scenario.scenario import load_scenario

    done = run(load_scenario(scenario), output=tmp_path / "S", planner="exact", eta=0.4, k_sigma=2.0)
    names = json.loads((tmp_path / "S" / "names.json").read_text())
    assert names["planning"]["eta"] == 0.4 and names["safety"] == {"k_sigma": 2.0}
    assert done.compiled is not None and done.compiled.planned_at == PlannedAt(k_sigma=2.0, eta=0.4)
    assert done.compiled.model.eta == 0.4 and done.compiled.model.k_sigma == 2.0
    from tmpgen.planners.exact import compiled_problem

    assert compiled_problem(done.compiled).eta == 0.4
    b = tmp_path / "B"
    from tmpgen.compiler.encoding import DEFAULT_FLAVOUR  # solve's flavour for a scenario

    _invoke("build", str(scenario), "-o", str(b), "--eta", "0.4", "--k-sigma", "2", "--flavour", DEFAULT_FLAVOUR)
    built = json.loads((b / "names.json").read_text())
    assert {k: v for k, v in built.items() if k != "scenario"} == {k: v for k, v in names.items() if k != "scenario"}


def test_solve_cli_eta_changes_the_result(tmp_path, scenario):
    out = _invoke("solve", str(scenario), "-o", str(tmp_path / "S"), "--planner", "exact", "--eta", "0.001", code=2)
    assert "eta" in out
    res = json.loads((tmp_path / "S" / "result.json").read_text())
    assert res["status"] == "unsolvable" and "eta 0.001" in res["message"]
    assert json.loads((tmp_path / "S" / "names.json").read_text())["planning"]["eta"] == 0.001


def test_a_built_task_keeps_its_eta_and_k(solved):
    with pytest.raises(Exception, match=r"--eta 0\.3 differs from the compiled task's eta None"):
        run(solved, planner="exact", eta=0.3)
    with pytest.raises(Exception, match=r"--k-sigma 3\.0 differs from the compiled task's k-sigma 2\.3"):
        run(solved, planner="exact", k_sigma=3.0)
    out = _invoke("solve", str(solved), "--planner", "exact", "--k-sigma", "3", code=1)
    assert "--k-sigma 3.0 differs from the compiled task's k-sigma 2.3 (rebuild from the scenario" in out


@pytest.mark.parametrize("args, match", [
    (("--k-sigma", "0"), r"safety\.k_sigma: must be > 0, got 0"),
    (("--k-sigma", "1000"), r"safety\.k_sigma: must be <= 100"),
    (("--eta", "-1"), r"planning\.eta: must be > 0, got -1"),
])
def test_bad_overrides_are_refused_as_the_scenario_would(tmp_path, scenario, args, match):
    from tmpgen.errors import ScenarioError
    from tmpgen.scenario.scenario import load_scenario

    key, value = args[0].lstrip("-").replace("-", "_"), float(args[1])
    with pytest.raises(ScenarioError, match=match):
        run(load_scenario(scenario), output=tmp_path / "X", planner="exact", **{key: value})
    out = _invoke("build", str(scenario), "-o", str(tmp_path / "Y"), *args, code=1)
    assert "Error:" in out


def test_plot_and_simulate_refuse_a_bad_explicit_k(solved):
    out = _invoke("plot", str(solved), "--k-sigma", "-1", code=1)
    assert "must be a finite number > 0" in out
    from tmpgen.check.execution import SimulationError, load_execution

    with pytest.raises(SimulationError, match=r"simulate: k_sigma must be a finite number > 0, got nan"):
        load_execution(solved, k_sigma=float("nan"))


def test_planned_at_of_a_scenario_and_its_override():
    from tmpgen.scenario.scenario import load_scenario

    sc = load_scenario(TINY)
    assert PlannedAt.of(sc) == PlannedAt(3.0, None)
    assert PlannedAt.of(sc.with_safety(k_sigma=K).with_planning(eta=0.2)) == PlannedAt(K, 0.2)
    p = PlannedAt(K, None)
    assert p.k() == K and p.k(3.0) == 3.0 and replace(p, eta=0.1).eta == 0.1
