"""tmpgen bench: the case catalogue, ENHSP's ground sizes, the battery pre-check, the Markdown,
and the smoke run through the CLI (one cell, ENHSP + the exact planner, small timeout)."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.report import bench as B
from tmpgen.cli import cli

pytestmark = [pytest.mark.java, pytest.mark.slow]

DATA = Path(__file__).resolve().parent / "data" / "enhsp_outputs"


# ----------------------------------------------------------------------------- cases


def test_full_catalogue():
    todo = B.cases()
    groups = [c.group for c in todo]
    assert groups.count("table1") == 8 and groups.count("exact") == 8
    assert {(c.dfactor, c.delta) for c in todo if c.group == "table1"} == set(B.PAPER_TABLE1)
    assert groups.count("modes") == 8 * 3  # the three non-default (flavour, belief) pairs per cell
    assert {(c.flavour, c.belief) for c in todo if c.group == "modes"} | {(B.DEFAULT_FLAVOUR, B.DEFAULT_BELIEF)} == set(B.MODES)
    assert sorted(c.poses for c in todo if c.group == "scaling") == [40, 100, 200, 400]
    assert [c.scenario for c in todo if c.group == "battery"] == ["corridor_battery", "corridor_battery_low"]
    assert all(c.planner == "exact" for c in todo if c.group in ("exact", "battery-exact"))
    assert len({c.label for c in todo}) == len(todo)  # every run is named apart


def test_smoke_and_no_exact_catalogues():
    smoke = B.cases(smoke=True)
    assert [(c.group, c.delta, c.dfactor, c.planner) for c in smoke] == [
        ("table1", 1.0, 2.0, "enhsp"), ("exact", 1.0, 2.0, "exact")]
    assert smoke[0].build_key == smoke[1].build_key  # the exact run reuses ENHSP's build
    assert not any(c.planner == "exact" for c in B.cases(exact=False))


@pytest.mark.parametrize("kwargs, match", [
    ({"planner": "dino"}, r"planner must be 'enhsp' or 'exact', got 'dino'"),
    ({"delta": 0.0}, r"delta must be > 0, got 0.0"),
    ({"dfactor": -1.0}, r"dfactor must be > 0, got -1.0"),
    ({"delta": math.inf}, r"delta must be > 0, got inf"),
    ({"poses": 1}, r"poses must be >= 2, got 1"),
])
def test_bad_cases(kwargs, match):
    with pytest.raises(B.BenchError, match=match):
        B.Case("table1", **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    ({"repeat": 0}, r"repeat: must be >= 1, got 0"),
    ({"timeout": 0.0}, r"timeout: must be > 0 s, got 0.0"),
])
def test_bad_run_settings(kwargs, match):
    with pytest.raises(B.BenchError, match=match):
        B.run_cases([B.Case("table1")], **kwargs)


# ----------------------------------------------------------------------------- ENHSP output


@pytest.mark.parametrize("name, expected", [
    ("solved", {"A": 5, "E": 3, "F": 3, "P": 1, "X": 3}),
    ("grammar-exponent", {}),
])
def test_ground_sizes(name, expected):
    assert B.ground_sizes((DATA / f"{name}.stdout").read_text()) == expected


def test_ground_sizes_keeps_the_last_value():
    assert B.ground_sizes("|A|:10\n|E|:4\n|A|:7\n") == {"A": 7, "E": 4}


# ----------------------------------------------------------------------------- battery


@pytest.mark.parametrize("name, charge, feasible", [("corridor_battery", 80.0, True),
                                                    ("corridor_battery_low", 40.0, False)])
def test_battery_precheck(name, charge, feasible):
    from tmpgen.scenario.scenario import load_scenario

    sc = load_scenario(name)
    pre = B.battery_precheck(name)
    bat = sc.battery
    # time to the threshold in closed form: c0 - (c0 - c) e^{k t} = threshold
    assert pre.battery_time == pytest.approx(math.log((bat.c0 - bat.threshold) / (bat.c0 - charge)) / bat.k, rel=1e-12)
    assert bat.charge_after(charge, pre.battery_time) == pytest.approx(bat.threshold, abs=1e-9)
    # no path is faster than the straight line from start to goal
    straight = math.dist(sc.start[:2], sc.goal[:2]) / sc.planning.dfactor
    assert straight <= pre.fastest_time < 2.0 * straight
    assert pre.feasible is feasible
    assert ("every path arrives with the battery down" in pre.reason) is (not feasible)


def test_battery_precheck_needs_a_battery():
    with pytest.raises(B.BenchError, match=r"corridor: the scenario has no battery"):
        B.battery_precheck("corridor")


# ----------------------------------------------------------------------------- Markdown


def _run(case, **kw):
    base = dict(status="solved", message="ok", build_s=1.0, solve_s=2.0, validate_s=0.5,
                stats={"expanded": 12, "evaluated": 30, "grounding_ms": 800, "search_ms": 100},
                ground={"A": 446, "E": 3, "P": 1}, verdict="VALID", trace=0.1234, length=16.5, cost=16.6234, weight=1.0,
                path=("s", "wp1", "g"))
    base.update(kw)
    return B.Run(case, **base)


@pytest.fixture()
def synthetic():
    t = [B.Case("table1", delta=d, dfactor=f) for f in B.DFACTORS for d in B.DELTAS]
    runs = [_run(c) for c in t]
    runs[0] = _run(t[0], status="timeout", message="ENHSP was stopped | by the timeout", verdict="-",
                   trace=None, cost=None, path=(), solve_s=60.0)
    runs += [_run(B.Case("exact", delta=c.delta, dfactor=c.dfactor, planner="exact"), cost=16.5, stats={})
             for c in t]
    runs += [_run(B.Case("modes", delta=1.0, dfactor=1.0, flavour="numeric", belief="trace"), verdict="FLAWED",
                  reasons=("trace at the goal 0.3 >= eta 0.2",))]
    runs += [_run(B.Case("battery", scenario="corridor_battery")),
             _run(B.Case("battery", scenario="corridor_battery_low"), status="unsolvable", verdict="-", trace=None,
                  build_s=1.0, solve_s=3.5, validate_s=0.0),
             _run(B.Case("battery-exact", scenario="corridor_battery_low", planner="exact"), status="unsolvable",
                  verdict="-", message="no path reaches g with the battery up")]
    runs += [_run(B.Case("scaling", poses=m), solve_s=70.0 if m == 400 else 2.0) for m in B.POSES]
    pre = {"corridor_battery_low": B.Precheck(False, 8.26, 2.58, 0.08, "every path arrives with the battery down")}
    prof = (B.Profile(B.Case("profile", delta=1.0, dfactor=2.0), 6.4, 6.0, 5.9, 0.1,
                      {"grounding_ms": 800.0, "h1_setup_ms": 200.0, "search_ms": 500.0}, 953362),)
    return B.BenchResult(tuple(runs), pre, {"cpu": "Test CPU", "cores": "2", "python": "3.11", "java": "java 17",
                                            "os": "Linux"}, False, 3, 60.0, prof)


def _row(text: str, prefix: str) -> list[str]:
    line = next(ln for ln in text.splitlines() if ln.startswith(prefix))
    return [c.strip() for c in line.strip("|").split("|")]


def test_render_tables(synthetic):
    md = B.render(synthetic)
    assert md == B.render(synthetic) and md.endswith("\n")
    assert "Machine: Test CPU, 2 cores; Python 3.11; java 17" in md and "`--repeat 3`" in md
    for title in ("## Table I", "## Optimality gap", "## Belief modes", "## Battery", "## Scaling", "## Floors"):
        assert title in md
    cell = _row(md, "| 2 | 1 | 6675 |")  # paper's numbers beside ours
    assert cell[3:5] == ["144.38", "0.16"] and cell[5] == "solved" and cell[11] == "3.50" and cell[13] == "VALID"
    assert _row(md, "| 1 | 0.5 | 71751 |")[5] == "**timeout**"
    gap = _row(md, "| 2 | 3 | 1 | 16.623 |")
    assert gap[3:7] == ["16.623", "16.500", "0.123", "0.7"]
    assert "ENHSP was stopped / by the timeout" in md  # table pipes escaped in the notes
    assert "trace at the goal 0.3 >= eta 0.2" in md
    assert _row(md, "| 400 |")[2:5] == ["446", "1", "3"]


def test_render_floors(synthetic):
    md = B.render(synthetic)
    assert _row(md, "| Table I dFactor 2 Delta 1:") == ["Table I dFactor 2 Delta 1: solved, valid, end to end", "3",
                                                         "3.50", "**no**"]
    assert _row(md, "| Table I dFactor 2 Delta 2:")[-1] == "yes"
    assert _row(md, "| Table I dFactor 1 Delta 0.5:")[2:] == ["-", "**no**"]
    assert _row(md, "| m = 400 end to end")[1:] == ["60", "71.50", "**no**"]
    assert _row(md, "| 40 % battery: infeasibility said by ENHSP")[1:] == ["5", "4.50", "yes"]
    assert _row(md, "| 40 % battery: infeasibility said by the exact planner")[1:] == ["5", "3.50", "yes"]
    assert _row(md, "| 40 % battery: infeasibility said by the pre-check")[1:] == ["5", "0.08", "yes"]
    # rest = process - JVM - grounding - heuristic setup - search = 6.0 - 0.1 - 0.8 - 0.2 - 0.5
    assert _row(md, "| covariance | 953 |") == ["covariance", "953", "6.40", "6.00", "5.90", "0.10", "0.80", "0.20",
                                                "0.50", "4.40"]
    prof = next(ln for ln in md.splitlines() if ln.startswith("- m = 400 end to end"))
    assert "build 1.00, ground 0.80, search 0.10, other solve (JVM, parse, AIBR, tmpgen I/O) 69.10, validate 0.50" in prof
    assert "| corridor_battery_low | no plan: out of memory after 140 000 states | pre-check | **infeasible** |" in md


def test_median_of_repeats():
    c = B.Case("table1")
    runs = [_run(c, solve_s=s, build_s=b) for s, b in ((3.0, 1.0), (1.0, 5.0), (2.0, 2.0))]
    med = B._median(runs)
    assert (med.solve_s, med.build_s, med.repeats) == (2.0, 2.0, 3)
    assert med.stats == runs[0].stats


def test_machine_info():
    import os

    info = B.machine_info()
    assert sorted(info) == ["cores", "cpu", "java", "os", "python"]
    assert info["cores"] == str(os.cpu_count())
    assert re.search(r"\d", info["java"])


# ----------------------------------------------------------------------------- the CLI


def test_cli_rejects_bad_options(tmp_path):
    res = CliRunner().invoke(cli, ["bench", "--repeat", "0", "-o", str(tmp_path / "r.md")])
    assert res.exit_code == 1 and "--repeat" in res.output  # usage errors exit 1 (2 means "no plan exists")
    assert not (tmp_path / "r.md").exists()


def test_smoke_run(tmp_path):
    out = tmp_path / "results.md"
    res = CliRunner().invoke(cli, ["bench", "--smoke", "--timeout", "20", "--no-progress", "-o", str(out)])
    assert res.exit_code == 0, res.output
    md = out.read_text()
    row = _row(md, "| 2 | 1 | 6675 | 144.38 | 0.16 |")
    status, verdict = row[5].strip("*"), row[13]
    assert verdict in ("VALID", "FRAGILE", "FLAWED", "INVALID", "ERROR", "-")
    assert status in ("solved", "invalid", "fragile", "timeout", "unsolvable", "memory", "error", "build-error", "crash")
    if status == "solved":
        assert verdict != "-" and float(row[12]) > 0  # a plan gets a verdict and an exact-EKF trace
    assert "## Optimality gap" in md and "## Floors" in md
    assert f"{out}: 2 runs" in res.output


@pytest.mark.parametrize("verdict, measured, met", [("FLAWED", "30.00", "yes"), ("VALID", "30.00", "yes"),
                                                     ("FRAGILE", "30.00", "yes"), ("INVALID", "-", "**no**")])
def test_m400_floor_is_on_time_with_the_verdict_beside_it(synthetic, verdict, measured, met):
    runs = tuple(replace(r, verdict=verdict, solve_s=28.5) if r.case.group == "scaling" and r.case.poses == 400
                 else r for r in synthetic.runs)
    md = B.render(replace(synthetic, runs=runs))
    assert _row(md, "| m = 400 end to end") == [f"m = 400 end to end (solved and validated: {verdict})", "60",
                                                 measured, met]


# ----------------------------------------------------------------------------- the belief-binding suite


def test_belief_suite_catalogue():
    todo = B.cases(suite="belief")
    assert {c.group for c in todo} == {"belief", "belief-exact", "belief-papernoise"}
    grid = [c for c in todo if c.group == "belief-papernoise"]  # Table I's grid on the paper's noise, unsafe task
    assert {(c.dfactor, c.delta) for c in grid} == set(B.PAPER_TABLE1) and len(grid) == len(B.PAPER_TABLE1)
    assert all(c.scenario == B.PAPER_NOISE and not c.chance and c.planner == "enhsp" for c in grid)
    assert all(c.chance for c in todo if c not in grid)
    assert len({c.label for c in todo}) == len(todo) and len({c.build_key for c in grid}) == len(grid)
    todo = [c for c in todo if c not in grid]
    for name, m in B.BELIEF_SUITE:  # both flavours and the exact planner on every task
        mine = [c for c in todo if (c.scenario, c.poses) == (name, m)]
        assert sorted((c.planner, c.flavour) for c in mine) == [("enhsp", "numeric"), ("enhsp", "pddl+"),
                                                               ("exact", "numeric")]
        exact = next(c for c in mine if c.planner == "exact")
        assert exact.build_key == next(c for c in mine if c.flavour == "numeric" and c.planner == "enhsp").build_key
    assert all(c.precheck for c in todo)  # tmpgen solve defaults: the pre-checks prove infeasibility
    assert [c for c in B.cases() if c.group.startswith("belief")] == todo + grid  # part of the full run
    assert not any(c.group.startswith("belief") for c in B.cases(suite="paper"))
    assert not any(c.group.startswith("belief") for c in B.cases(smoke=True))  # --smoke stays one cell
    assert not any(c.planner == "exact" for c in B.cases(suite="belief", exact=False))
    with pytest.raises(B.BenchError, match=r"suite: must be 'all', 'paper' or 'belief', got 'x'"):
        B.cases(suite="x")


def test_belief_suite_scenarios_load():
    from tmpgen.scenario.scenario import load_scenario

    for name, _ in B.BELIEF_SUITE:
        load_scenario(name)


def test_render_belief_suite(synthetic):
    execution = {"runs": 200, "eta_rate": {"value": 0.51, "lo": 0.4412, "hi": 0.5784},
                 "collision_rate": {"value": 0.0, "lo": 0.0, "hi": 0.01885}}
    runs = [_run(B.Case("belief", scenario="detour_hall", flavour="numeric"), cost=21.0, length=20.8, trace=0.2,
                 eta=0.4, verdict="FRAGILE", execution=execution,
                 reasons=("execution: the robot arrives with tr(Sigma) < eta 0.4 in 0.51 [0.4412, 0.5784] of 200 "
                          "executed runs, below the promised 0.95",)),
            _run(B.Case("belief", scenario="detour_hall", flavour="pddl+"), status="timeout", verdict="-",
                 cost=None, trace=None, message="ENHSP was stopped by the timeout"),
            _run(B.Case("belief-exact", scenario="detour_hall", flavour="numeric", planner="exact"), cost=20.7,
                 build_s=0.2, solve_s=0.3, validate_s=0.2, stats={"expanded": 321}),
            _run(B.Case("belief", scenario="two_rooms", flavour="numeric"), status="unsolvable", verdict="-",
                 cost=None, trace=None, build_s=1.0, solve_s=2.0, validate_s=0.0),
            # no safe plan at k = 3: the exact planner's proof holds ENHSP to the proof floor
            _run(B.Case("belief", scenario="office", flavour="numeric"), status="unsolvable", verdict="-",
                 cost=None, trace=None, build_s=4.0, solve_s=1.0, validate_s=0.0),
            _run(B.Case("belief-exact", scenario="office", flavour="numeric", planner="exact"), status="unsolvable",
                 verdict="-", cost=None, trace=None, build_s=4.0, solve_s=0.5, validate_s=0.0)]
    runs += [_run(B.Case("belief-papernoise", scenario=B.PAPER_NOISE, delta=1.0, dfactor=1.0, chance=False),
                  verdict="FLAWED", trace=0.172, cost=15.35, stats={"expanded": 9},
                  reasons=("3-sigma position ellipse leaves the safe space at 166 of 306 poses",))]
    md = B.render(replace(synthetic, runs=synthetic.runs + tuple(runs)))
    assert "## The belief-binding suite" in md
    assert "### Table I at the paper's noise (corridor_paper, chance constraint off)" in md
    assert _row(md, "| 1 | 1 | 549.96 | 0.21 |") == ["1", "1", "549.96", "0.21", "solved", "9", "3.50", "0.1720",
                                                      "15.350", "FLAWED"]
    assert "- dFactor 1, Delta 1: solved: 3-sigma position ellipse leaves the safe space at 166 of 306 poses" in md
    assert _row(md, "| Table I at the paper's noise (corridor_paper, chance constraint off), dFactor 1 Delta 1:"
                )[1:] == ["10", "-", "**no**"]
    row = _row(md, "| detour_hall | 40 | ENHSP numeric |")
    assert row[3:] == ["solved", "3.50", "12", "20.80", "0.2000", "0.4", "21.000", "1.4", "FRAGILE",
                       "0.51 [0.44, 0.58]", "0.00 [0.00, 0.02]"]  # the executed columns (issue 24)
    assert "- detour_hall (m = 40), ENHSP numeric: solved: execution: the robot arrives with" in md
    assert _row(md, "| detour_hall | 40 | exact |")[-2:] == ["-", "-"]  # no execution check: no executed numbers
    assert _row(md, "| detour_hall | 40 | exact |")[3:6] == ["solved", "0.70", "321"]
    assert _row(md, "| detour_hall | 40 | ENHSP pddl+ |")[3] == "**timeout**"
    assert "- detour_hall (m = 40), ENHSP pddl+: timeout: ENHSP was stopped by the timeout" in md
    assert _row(md, "| belief suite detour_hall, ENHSP numeric:")[1:] == ["10", "-", "**no**"]  # FRAGILE: not VALID
    assert _row(md, "| belief suite detour_hall, exact: solved, valid (solve time) |")[1:] == ["1", "0.30", "yes"]
    assert _row(md, "| belief suite two_rooms, ENHSP numeric: no plan, proved")[1:] == ["10", "3.00", "yes"]
    assert _row(md, "| belief suite office, ENHSP numeric: no plan, proved")[1:] == ["10", "5.00", "yes"]
    assert _row(md, "| belief suite office, exact: no plan, proved")[1:] == ["10", "4.50", "yes"]
    # --suite belief keeps the paper's tables of the last full run
    paper = B.render(synthetic)
    merged = B.splice_belief(paper, md)
    assert merged.count(B.BELIEF_TITLE) == 1 and merged.index(B.BELIEF_TITLE) < merged.index("## Floors")
    assert "## Table I" in merged and _row(merged, "| detour_hall | 40 | exact |")[3] == "solved"
    assert B.splice_belief(merged, md) == merged  # replaced, not appended again
    assert B.splice_belief(paper, merged) == merged  # --suite paper keeps the belief section of the last run
    assert B.splice_belief(paper, paper) == paper
