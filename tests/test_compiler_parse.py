"""Every bundled scenario's files parse with UP's PDDLReader and round-trip through PDDLWriter.

Kept cheap: small roadmaps (the first of 12, 16, 24 poses that connects start and goal) in trace
mode (PDDLReader takes ~1 s on those; covariance files take 4-7 s each, so covariance is parsed
on the tiny scenario only).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from unified_planning.io import PDDLReader, PDDLWriter

from tmpgen.compiler.compiler import compile
from tmpgen.compiler.encoding import CompileOptions
from tmpgen.errors import SamplingError
from tmpgen.roadmap.roadmap import Roadmap
from tmpgen.scenario.scenario import bundled_scenarios, load_scenario

GOLDEN = Path(__file__).parent / "golden"


def _small(name: str, flavour: str = "pddl+"):
    last = None
    for poses in (12, 16, 24):
        try:
            return compile(load_scenario(name).with_planning(poses=poses),
                           options=CompileOptions(belief="trace", flavour=flavour))
        except SamplingError as exc:
            last = exc
    pytest.skip(f"{name}: no small roadmap connects start and goal ({last})")


def _conjuncts(problem) -> list:
    return [a for g in problem.goals for a in (g.args if g.is_and() else [g])]


def _parse_and_round_trip(domain: str, problem: str, round_trip: bool = True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # PDDLWriter: "cannot exactly represent the real constant"
        p = PDDLReader().parse_problem_string(domain, problem)
        if not round_trip:
            return p, p
        w = PDDLWriter(p)
        again = PDDLReader().parse_problem_string(w.get_domain(), w.get_problem())
    return p, again


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(bundled_scenarios()))
def test_bundled_scenario_files_parse_and_round_trip(name):
    if load_scenario(name).is_tour:  # a tour compiles in the numeric flavour only (issue 27): no time, no events
        c = _small(name, "numeric")
        p, again = _parse_and_round_trip(c.domain, c.problem_text)
        for q in (p, again):
            assert "goto_waypoint" in [a.name for a in q.actions] and not q.processes and not q.events
        assert len(again.all_objects) == len(p.all_objects) == len(c.roadmap.nodes)
        return
    c = _small(name)
    p, again = _parse_and_round_trip(c.domain, c.problem_text)
    for q in (p, again):
        assert [a.name for a in q.actions] == ["goto_waypoint", "finish"]
        assert sorted(pr.name for pr in q.processes) == ["odometry"]
        assert {e.name for e in q.events} >= {"reached"}
        assert len(q.goals) >= 1
    assert len(again.all_objects) == len(p.all_objects) == len(c.roadmap.nodes)
    assert ("battery_status" in {e.name for e in p.events}) == (c.scenario.battery is not None)


@pytest.mark.slow
@pytest.mark.parametrize("options, round_trip", [(CompileOptions(flavour="pddl+"), True), (CompileOptions(flavour="numeric"), False)])
def test_tiny_covariance_files_parse_and_match_the_direct_up_problem(options, round_trip):
    """(UP's reader turns the ``total-cost`` fluent into an action-costs metric, so it is not a fluent
    there; the numeric flavour's 2 000-node expressions make the round trip slow, so it is parsed only.)"""
    sc = load_scenario(GOLDEN / "tiny_battery.yaml").with_planning(eta=0.5)
    c = compile(sc, roadmap=Roadmap.read(GOLDEN / "tiny_roadmap.json"), options=options)
    p, again = _parse_and_round_trip(c.domain, c.problem_text, round_trip)
    direct = c.problem
    for q in (p, again):
        assert sorted(f.name for f in q.fluents) == sorted(f.name for f in direct.fluents if f.name != "total-cost")
        assert sorted(e.name for e in q.events) == sorted(e.name for e in direct.events)
        assert len(_conjuncts(q)) == len(_conjuncts(direct))
    s11 = p.fluent("s11")
    assert float(p.initial_values[s11()].constant_value()) == 0.01
