"""The battery option: ``CompileOptions.battery = "edge" | "process"`` (docs/encoding.md "Battery").

``process`` renders the paper's non-linear process ``discharge`` and the event ``battery_status``
(no per-edge charge map, no battery step bound); it round-trips through UP's PDDLReader, and
tmpgen's continuous-time replay (RK4) of a plan on it gives the exact ODE charge.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from fractions import Fraction
from pathlib import Path

import pytest
from click.testing import CliRunner
from unified_planning.io import PDDLReader, PDDLWriter

from tmpgen.cli import cli
from tmpgen.compiler.compiler import Compiled, compile
from tmpgen.compiler.encoding import ARRIVAL_SLACK_TIME, CompileOptions
from tmpgen.errors import CompileError, SamplingError
from tmpgen.plan import Plan
from tmpgen.check.replay import replay
from tmpgen.roadmap.roadmap import Roadmap
from tmpgen.scenario.scenario import load_scenario

GOLDEN = Path(__file__).parent / "golden"
TINY = GOLDEN / "tiny.yaml"
TINY_BATTERY = GOLDEN / "tiny_battery.yaml"
PATH = ("s", "wp1", "wp2", "g")
DISCHARGE = """  (:process discharge
    :parameters ()
    :precondition (moving)
    :effect (and
      (decrease (charge) (* #t (* 0.11 (- 101 (charge)))))
    )
  )
"""


def tiny_battery(charge: float | None = None, **planning):
    sc = load_scenario(TINY_BATTERY).with_planning(**planning)
    if charge is not None:
        sc = dataclasses.replace(sc, battery=dataclasses.replace(sc.battery, charge=charge))
    return sc


def build(options: CompileOptions, charge: float | None = None, path: Path = TINY_BATTERY) -> Compiled:
    """The tiny battery task, without the chance constraint (it drops tiny's edges 0.3 m from a
    wall; these tests pin the battery encodings on every edge, as tests/test_compiler.py's build)."""
    sc = tiny_battery(charge, eta=0.5) if path == TINY_BATTERY else load_scenario(path).with_planning(eta=0.5)
    return compile(sc, roadmap=Roadmap.read(GOLDEN / "tiny_roadmap.json"),
                   options=dataclasses.replace(options, chance=False), scenario_path=str(path))


def path_plan(c: Compiled, path=PATH) -> tuple[Plan, float, float]:
    """The task's plan of ``path`` (``Model.plan``: goto_waypoint as each edge is driven, n Delta per
    edge, then ``finish``); returns the plan, the arrival n Delta summed, and the continuous-time
    moving time (``reached`` fires ARRIVAL_SLACK_TIME before n Delta)."""
    plan = c.model.plan(path)
    steps = {(e.source, e.target): e.steps for e in c.model.edges}
    end = sum(steps[(a, b)] for a, b in zip(path, path[1:])) * c.model.delta
    return plan, end, end - (len(path) - 1) * ARRIVAL_SLACK_TIME


# --------------------------------------------------------------------------- options


@pytest.mark.parametrize("kwargs, match", [
    ({"battery": "ode"}, r"battery: must be one of edge, process, got 'ode'"),
    ({"battery": None}, r"battery: must be one of edge, process, got None"),
    ({"battery": "process", "flavour": "numeric"},
     r"battery: 'process' is a PDDL\+ process and needs flavour 'pddl\+' .*no time.*got flavour 'numeric'"),
])
def test_bad_battery_options_are_rejected(kwargs, match):
    with pytest.raises(CompileError, match=match):
        CompileOptions(**kwargs)


@pytest.mark.parametrize("options", [CompileOptions(flavour="pddl+", battery="process"), CompileOptions(flavour="pddl+"),
                                     CompileOptions(flavour="pddl+", battery="process", events="per-step", belief="trace")])
def test_battery_option_round_trips_through_json(options):
    data = options.to_json()
    assert data["battery"] == options.battery
    assert CompileOptions.from_json(data) == options
    old = {k: v for k, v in data.items() if k != "battery"}  # names.json written before the option
    assert CompileOptions.from_json(old).battery == "edge"


# --------------------------------------------------------------------------- rendering


def test_process_form_renders_the_papers_discharge_process_and_event():
    c = build(CompileOptions(flavour="pddl+", battery="process"))
    assert DISCHARGE in c.domain
    # actions, then processes (odometry, discharge), then events (UP's reader needs the order)
    order = [c.domain.index(s) for s in ("(:action goto_waypoint", "(:process odometry", "(:process discharge",
                                         "(:event reached", "(:event battery_status")]
    assert order == sorted(order)
    assert "(< (charge) 20)" in c.domain and "(battery_down)" in c.domain
    # no per-edge charge map and no battery step bound: H = 20, not B = 12
    assert "(bm " not in c.domain and "(bq " not in c.problem_text and "(assign (charge)" not in c.domain
    assert "(<= (+ (steps_used) (need ?from ?to)) 20)" in c.domain
    assert c.model.step_bound == 20 and c.names["step_bound"] == 20 and c.names["battery_steps"] == 12
    assert "(= (charge) 80)" in c.problem_text and "(:goal (finished))" in c.problem_text
    assert ":precondition (and (goal_at ?w) (robot_at ?w) (not (battery_down))" in c.domain
    assert c.names["options"]["battery"] == "process"
    up = c.problem
    assert sorted(p.name for p in up.processes) == ["discharge", "odometry"]
    (eff,) = up.process("discharge").effects
    assert eff.fluent.fluent().name == "charge" and eff.is_continuous_decrease()
    assert str(eff.value) == f"({Fraction(0.11)} * (101 - charge))"  # the float 0.11, exactly


def test_edge_form_is_the_default_and_unchanged():
    edge = build(CompileOptions(flavour="pddl+"))
    assert edge.options.battery == "edge" and "discharge" not in edge.domain
    assert "(assign (charge) (+ (* (bm ?from ?to) (charge)) (bq ?from ?to)))" in edge.domain
    assert "(<= (+ (steps_used) (need ?from ?to)) 12)" in edge.domain


def test_process_option_is_inert_without_a_battery():
    a, b = build(CompileOptions(flavour="pddl+", battery="process"), path=TINY), build(CompileOptions(flavour="pddl+"), path=TINY)
    assert a.domain == b.domain and a.problem_text == b.problem_text


@pytest.mark.slow
def test_process_form_round_trips_through_pddlreader():
    sc = load_scenario("corridor_battery")
    for poses in (12, 16, 24):
        try:
            c = compile(sc.with_planning(poses=poses), options=CompileOptions(flavour="pddl+", belief="trace", battery="process"))
            break
        except SamplingError:
            continue
    else:
        pytest.skip("corridor_battery: no small roadmap connects start and goal")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = PDDLReader().parse_problem_string(c.domain, c.problem_text)
        w = PDDLWriter(p)
        again = PDDLReader().parse_problem_string(w.get_domain(), w.get_problem())
    for q in (p, again):
        assert sorted(pr.name for pr in q.processes) == ["discharge", "odometry"]
        proc = q.process("discharge")
        (eff,) = proc.effects
        assert eff.is_continuous_decrease() and eff.fluent.fluent().name == "charge"
        assert str(eff.value) == "(11/100 * (101 - charge))"
        assert [str(x) for x in proc.preconditions] == ["moving"]
        assert "battery_status" in {e.name for e in q.events}
    assert "discharge" in w.get_domain()


# --------------------------------------------------------------------------- continuous-time replay


@pytest.mark.parametrize("belief", ["trace", "covariance"])
def test_replay_on_the_process_form_gives_the_exact_ode_charge(belief):
    """RK4 replay of the process vs charge(t) = c0 - (c0 - charge0) e^{k t}, t the moving time:
    n Delta per edge, less ARRIVAL_SLACK_TIME (reached fires then), in continuous time."""
    c = build(CompileOptions(flavour="pddl+", belief=belief, battery="process"))
    plan, end, moving = path_plan(c)
    res = replay(c.problem, plan)
    bat = c.scenario.battery
    assert res.valid, res.failure
    assert end == 7.0 and moving == pytest.approx(7.0 - 3 * ARRIVAL_SLACK_TIME) and res.end_time == end
    assert res.state("charge") == pytest.approx(bat.charge_after(bat.charge, moving), abs=1e-3)
    assert not any(h.name == "(battery_status)" for h in res.events_fired())


def test_replay_on_the_process_form_fires_battery_status_at_the_threshold():
    c = build(CompileOptions(flavour="pddl+", belief="trace", battery="process"), charge=30.0)
    plan, end, _ = path_plan(c)
    res = replay(c.problem, plan)
    t_thr = math.log((101 - 20) / (101 - 30)) / 0.11  # 1.198: during the first edge (driven until 2)
    (fired,) = [h for h in res.events_fired() if h.name == "(battery_status)"]
    assert fired.time == pytest.approx(t_thr, abs=1e-3)
    assert not res.valid and "(not (battery_down))" in res.failure.reason and res.failure.time == 2.0


def test_edge_form_and_process_form_discharge_for_n_delta_per_edge():
    """The same plan: the edge form's bm/bq map discharges for n Delta per edge (ENHSP's time),
    the process for n Delta less ARRIVAL_SLACK_TIME (continuous time): the same charge to 1e-3."""
    edge, proc = build(CompileOptions(flavour="pddl+", belief="trace")), build(CompileOptions(flavour="pddl+", belief="trace", battery="process"))
    plan, end, moving = path_plan(edge)
    bat = edge.scenario.battery
    e = replay(edge.problem, plan)
    p = replay(proc.problem, plan)
    assert e.valid and p.valid
    assert e.state("charge") == pytest.approx(bat.charge_after(bat.charge, end), rel=1e-12)
    assert p.state("charge") == pytest.approx(bat.charge_after(bat.charge, moving), abs=1e-3)
    assert p.state("charge") == pytest.approx(e.state("charge"), abs=1e-2)


# --------------------------------------------------------------------------- CLI


def test_cli_build_battery_process(tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["build", str(TINY_BATTERY), "-o", str(out), "--battery", "process"])
    assert res.exit_code == 0, res.output
    assert DISCHARGE in (out / "domain.pddl").read_text(encoding="utf-8")
    assert json.loads((out / "names.json").read_text(encoding="utf-8"))["options"]["battery"] == "process"
    assert Compiled.from_dir(out).options.battery == "process"


def test_cli_build_refuses_numeric_process_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["build", str(TINY_BATTERY), "-o", str(out), "--battery", "process",
                                   "--flavour", "numeric"])
    assert res.exit_code != 0 and "battery: 'process'" in res.output and "flavour 'numeric'" in res.output
    assert not out.exists()


def test_cli_solve_refuses_a_battery_override_of_built_files(tmp_path):
    out = tmp_path / "out"
    assert CliRunner().invoke(cli, ["build", str(TINY_BATTERY), "-o", str(out)]).exit_code == 0
    res = CliRunner().invoke(cli, ["solve", str(out), "--battery", "process"])
    assert res.exit_code == 1 and "--battery process differs from the compiled battery edge" in res.output
