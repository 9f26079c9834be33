"""The compiler: options, numbers, golden files, determinism, atomic writes, exact EKF semantics, CLI.

Golden files (tests/golden/tiny_*.pddl) were checked by hand once; regenerate them after an
intended encoding change with ``TMPGEN_REGEN_GOLDEN=1 pytest tests/test_compiler.py`` and review
the diff.  They are compared word for word and number by number within a stated tolerance
(tests/golden_text.py): the numbers' last bits depend on the CPU's BLAS kernel.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from unified_planning.environment import Environment, get_environment
from unified_planning.exceptions import UPTypeError

from golden_text import difference
from tmpgen.belief.belief import path_belief
from tmpgen.cli import cli
from tmpgen.compiler.compiler import Compiled, TmpgenProblem, build_up_problem, compile, domain_schema, problem_schema
from tmpgen.compiler.encoding import (
    ARRIVAL_SLACK_TIME, FINISH, Add, Assign, Atom, Cmp, CompileOptions, Del, Not, Rate, Ref, Transition,
    arrival_threshold, evaluate, format_number,
)
from tmpgen.compiler.schema import task_goal
from tmpgen.compiler.up_problem import _build_up_problem_reference
from tmpgen.errors import CompileError
from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import Roadmap
from tmpgen.scenario.scenario import load_scenario

GOLDEN = Path(__file__).parent / "golden"
TINY = GOLDEN / "tiny.yaml"
TINY_BATTERY = GOLDEN / "tiny_battery.yaml"
PATH = ("s", "wp1", "wp2", "g")


def tiny(path: Path = TINY, **planning):
    return load_scenario(path).with_planning(**planning)


def tiny_roadmap() -> Roadmap:
    return Roadmap.read(GOLDEN / "tiny_roadmap.json")


def build(options: CompileOptions = CompileOptions(flavour="pddl+"), path: Path = TINY, *, chance: bool = False,
          **planning) -> Compiled:
    """The tiny task.  ``chance`` off by default: the 3-sigma chance constraint drops tiny's edges
    that end 0.3 m from a wall (s <- wp1, wp1 -> g, g -> wp1), and these tests pin the belief,
    timing, battery and horizon encodings on every edge; the chance tests and the goldens turn it on."""
    return compile(tiny(path, **planning), roadmap=tiny_roadmap(), options=replace(options, chance=chance),
                   scenario_path=str(path))


# --------------------------------------------------------------------------- options


@pytest.mark.parametrize("kwargs, match", [
    ({"belief": "mean"}, r"belief: must be one of covariance, trace, got 'mean'"),
    ({"flavour": "strips"}, r"flavour: must be one of pddl\+, numeric, got 'strips'"),
    ({"events": "eager"}, r"events: must be one of lifted, staged, per-step, got 'eager'"),
    ({"events": "per-step", "flavour": "numeric"}, r"events: 'per-step' needs flavour 'pddl\+'"),
    ({"events": "staged", "flavour": "numeric"}, r"events: 'staged' needs flavour 'pddl\+'"),
    ({"events": "staged", "belief": "trace", "flavour": "pddl+"}, r"events: 'staged' .* needs belief 'covariance', got belief 'trace'"),
    ({"trace_weight": -1.0}, r"trace_weight: must be a finite number >= 0, got -1.0"),
    ({"trace_weight": float("nan")}, r"trace_weight: .* got nan"),
    ({"trace_weight": "1"}, r"trace_weight: .* got '1'"),
    ({"trace_weight": True}, r"trace_weight: .* got True"),
])
def test_bad_options_are_rejected(kwargs, match):
    with pytest.raises(CompileError, match=match):
        CompileOptions(**kwargs)


def test_options_round_trip_through_json():
    o = CompileOptions(belief="trace", flavour="pddl+", events="per-step", trace_weight=2.5)
    assert CompileOptions.from_json(o.to_json()) == o


def test_compile_refuses_a_roadmap_of_another_scenario():
    sc = load_scenario("corridor")
    with pytest.raises(CompileError, match=r"roadmap: was sampled for scenario 'tiny', not 'corridor'"):
        compile(sc, roadmap=tiny_roadmap())


# --------------------------------------------------------------------------- numbers


@pytest.mark.parametrize("x, text", [
    (0.0, "0"), (-0.0, "0"), (3.0, "3"), (-2.5, "-2.5"), (1e-05, "0.00001"), (0.1 + 0.2, "0.30000000000000004"),
    (1e20, "100000000000000000000"), (6.544395e-05, "0.00006544395"), (-1.25e-7, "-0.000000125"),
])
def test_format_number_catalogue(x, text):
    assert format_number(x) == text


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12))
def test_format_number_is_exact_and_plain(x):
    s = format_number(x)
    assert "e" not in s.lower() and "/" not in s
    assert float(s) == x


@pytest.mark.parametrize("x", [float("nan"), float("inf"), -float("inf")])
def test_format_number_refuses_non_finite(x):
    with pytest.raises(CompileError, match="non-finite"):
        format_number(x)


# --------------------------------------------------------------------------- golden files

GOLDEN_CASES = {
    "pddlplus_cov": CompileOptions(flavour="pddl+", chance=False),
    "pddlplus_cov_staged": CompileOptions(flavour="pddl+", events="staged", chance=False),
    "numeric_cov": CompileOptions(flavour="numeric", chance=False),
    "pddlplus_trace_perstep": CompileOptions(flavour="pddl+", belief="trace", events="per-step", chance=False),
    "numeric_cov_chance": CompileOptions(flavour="numeric", chance=True),
    "pddlplus_cov_chance": CompileOptions(flavour="pddl+", chance=True),
}


@pytest.mark.machine
@pytest.mark.parametrize("case", sorted(GOLDEN_CASES))
def test_golden_files(case):
    c = build(GOLDEN_CASES[case], eta=0.5, chance=GOLDEN_CASES[case].chance)
    for kind, text in (("domain", c.domain), ("problem", c.problem_text)):
        f = GOLDEN / f"tiny_{case}_{kind}.pddl"
        if os.environ.get("TMPGEN_REGEN_GOLDEN"):
            f.write_text(text, encoding="utf-8")
        diff = difference(text, f.read_text(encoding="utf-8"))
        assert diff is None, f"{f.name}: {diff} (TMPGEN_REGEN_GOLDEN=1 to regenerate)"


@pytest.mark.parametrize("case", sorted(GOLDEN_CASES))
def test_files_follow_the_tool_rules(case):
    c = build(GOLDEN_CASES[case], eta=0.5, chance=GOLDEN_CASES[case].chance)
    import re

    for text in (c.domain, c.problem_text):
        body = "\n".join(line.split(";", 1)[0] for line in text.splitlines())
        assert not re.search(r"\d[eE][+-]?\d", body), "exponent number"
        assert not re.search(r"\(- [^\s()]+\)|\(- \([^()]*\)\)", body), "unary minus"
        assert not re.search(r"\d/\d", body), "fraction"
    d = c.domain
    # actions, then processes, then events (UP's reader needs that order)
    pos = [d.find(k) for k in ("(:action", "(:process", "(:event")]
    present = [p for p in pos if p >= 0]
    assert present == sorted(present)
    # every object the domain names is a constant
    for wp in ("s", "wp1", "wp2", "g"):
        assert f" {wp} " in d.split("(:constants", 1)[1].split(")", 1)[0] + " "


def test_no_nary_plus_anywhere():
    c = build(CompileOptions(flavour="pddl+"), eta=0.5)
    import re

    for text in (c.domain, c.problem_text):
        for m in re.finditer(r"\(\+ ", text):
            depth, args, i = 0, 0, m.end()
            while True:
                ch = text[i]
                if ch == "(":
                    if depth == 0:
                        args += 1
                    depth += 1
                elif ch == ")":
                    if depth == 0:
                        break
                    depth -= 1
                elif depth == 0 and not ch.isspace() and (text[i - 1].isspace()):
                    args += 1
                i += 1
            assert args == 2, text[m.start():i + 1]


# --------------------------------------------------------------------------- determinism and writing


@pytest.mark.parametrize("options", [CompileOptions(flavour="pddl+"), CompileOptions(flavour="numeric", belief="trace")])
def test_output_is_byte_identical(options, tmp_path):
    sc = load_scenario("corridor").with_planning(poses=16)
    a = compile(sc, options=options).files()
    b = compile(sc, options=options).files()
    assert a == b
    assert json.loads(a["names.json"])["roadmap"] == json.loads(a["roadmap.json"])


def test_write_and_from_dir(tmp_path):
    c = build(CompileOptions(flavour="pddl+", belief="trace"), eta=0.4)
    paths = c.write(tmp_path)
    assert sorted(p.name for p in paths) == ["domain.pddl", "names.json", "problem.pddl", "roadmap.json"]
    back = Compiled.from_dir(tmp_path)
    assert back.domain == c.domain and back.problem_text == c.problem_text and back.options == c.options
    assert back.scenario.planning.eta == 0.4
    (tmp_path / "problem.pddl").write_text(c.problem_text.replace("(robot_at s)", "(robot_at g)"), encoding="utf-8")
    with pytest.raises(CompileError, match="differs from the problem.pddl recompiled from names.json"):
        Compiled.from_dir(tmp_path)


def test_from_dir_errors(tmp_path):
    with pytest.raises(CompileError, match="names.json: no names file"):
        Compiled.from_dir(tmp_path)
    (tmp_path / "names.json").write_text('{"format": 99}', encoding="utf-8")
    with pytest.raises(CompileError, match="format must be 1, got 99"):
        Compiled.from_dir(tmp_path)


def test_names_map_back_to_the_scenario():
    c = build(CompileOptions(flavour="pddl+", events="per-step"), eta=0.5)
    n = c.names
    assert n["waypoints"]["wp2"] == {"node": 2, "pose": [3.5, 1.5, 0.3], "sees": [], "role": "waypoint"}
    assert n["waypoints"]["s"]["role"] == "start" and n["waypoints"]["g"]["role"] == "goal"
    assert n["landmarks"] == {"lm1": [3.0, 2.5]}
    assert n["options"]["events"] == "per-step" and n["steps"] == {"k1": 1, "k2": 2, "k3": 3, "k4": 4}
    assert n["edges"]["wp1 wp2"] == {"length": pytest.approx(1.5811388300841898), "steps": 2}
    assert n["scenario"]["path"] == str(TINY)


# --------------------------------------------------------------------------- semantics


class Interpreter:
    """Fluent/predicate state; applies a transition's effects as PDDL does (all read the pre-state)."""

    def __init__(self, ps):
        self.facts = {(a.pred, a.args) for a in ps.init_atoms}
        self.values = {(r.name, r.args): v for r, v in ps.init_values}

    def _key(self, name, args, b):
        return name, tuple(b.get(a, a) for a in args)

    def value(self, e, b):
        return evaluate(e, lambda r: self.values[self._key(r.name, r.args, b)])

    def holds(self, c, b):
        if isinstance(c, Atom):
            return self._key(c.pred, c.args, b) in self.facts
        if isinstance(c, Not):
            return not self.holds(c.atom, b)
        x, y = self.value(c.a, b), self.value(c.b, b)
        return {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y, "=": x == y}[c.op]

    def enabled(self, t: Transition, b) -> bool:
        return all(self.holds(c, b) for c in t.conds)

    def apply(self, t: Transition, b) -> None:
        assert self.enabled(t, b), f"{t.name} {b} not applicable"
        vals, adds, dels = {}, set(), set()
        for e in t.effects:
            if isinstance(e, Add):
                adds.add(self._key(e.atom.pred, e.atom.args, b))
            elif isinstance(e, Del):
                dels.add(self._key(e.atom.pred, e.atom.args, b))
            elif isinstance(e, Assign):
                k = self._key(e.target.name, e.target.args, b)
                v = self.value(e.value, b)
                vals[k] = v if e.kind == "assign" else self.values[k] + v
            else:
                assert isinstance(e, Rate)
        self.facts = (self.facts - dels) | adds
        self.values.update(vals)

    def flow(self, t: Transition, b, dt: float) -> None:
        for e in t.effects:
            k = self._key(e.target.name, e.target.args, b)
            sign = 1.0 if e.kind == "increase" else -1.0
            self.values[k] += sign * self.value(e.rate, b) * dt

    def cov(self):
        v = {n: self.values[(n, ())] for n in ("s11", "s12", "s13", "s22", "s23", "s33")}
        return np.array([[v["s11"], v["s12"], v["s13"]], [v["s12"], v["s22"], v["s23"]], [v["s13"], v["s23"], v["s33"]]])


def run_path(c: Compiled, path=PATH, tick: float | None = None):
    """Drive ``path`` through the schema: goto, then time in ticks of Delta with event cascades.

    Returns the interpreter and the covariance (or trace) after every edge (and every step)."""
    ds, ps = domain_schema(c.model), problem_schema(c.model)
    by = {t.name: t for t in ds.transitions}
    it = Interpreter(ps)
    pddl_plus = c.options.flavour == "pddl+"
    per_step = c.options.events == "per-step"
    events = [t for t in ds.transitions if t.kind == "event"]
    edge_names = [(a, b) for a, b in zip(path, path[1:])]
    after_edges, after_steps = [], []

    def cascade(binding):
        fired = True
        while fired:
            fired = False
            for ev in events:
                if ev.name == "belief_update":
                    bindings = [dict(binding, **{"?k": f"k{k}"}) for k in range(1, c.model.max_steps + 1)]
                elif ev.params:
                    bindings = [binding]
                else:
                    bindings = [{}]
                for b in bindings:
                    if it.enabled(ev, b):
                        it.apply(ev, b)
                        fired = True
                        staged = any(t.name == "belief_apply" for t in events)
                        if ev.name == ("belief_apply" if staged else "belief_update") and per_step:
                            after_steps.append(snapshot())

    def snapshot():
        return float(it.values[("tr", ())]) if c.options.belief == "trace" else it.cov()

    for a, b in edge_names:
        binding = {"?from": a, "?to": b}
        it.apply(by["goto_waypoint"], binding)
        if pddl_plus:
            cascade(binding)
            while ("robot_at", (b,)) not in it.facts:
                it.flow(by["odometry"], binding, c.model.delta if tick is None else tick)
                cascade(binding)
        after_edges.append(snapshot())
    return it, after_edges, after_steps


@pytest.mark.parametrize("flavour, events", [("pddl+", "lifted"), ("pddl+", "staged"), ("numeric", "lifted")])
def test_covariance_effects_reproduce_the_exact_ekf(flavour, events):
    c = build(CompileOptions(flavour=flavour, events=events), eta=0.5)
    it, covs, _ = run_path(c)
    world = build_world(c.scenario.map, c.scenario.robot.radius)
    exact = path_belief(c.scenario, c.roadmap, world, PATH)
    assert len(covs) == len(exact.covariances) - 1
    for got, want in zip(covs, exact.covariances[1:]):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert it.values[("total-dist", ())] == pytest.approx(exact.length, abs=1e-12)
    assert ("robot_at", ("g",)) in it.facts
    assert all(it.holds(g, {}) for g in task_goal(c.model)) == (np.trace(covs[-1]) < 0.5)


def test_per_step_events_reproduce_the_exact_ekf_step_by_step():
    c = build(CompileOptions(flavour="pddl+", events="per-step"), eta=0.5)
    _, covs, steps = run_path(c)
    world = build_world(c.scenario.map, c.scenario.robot.radius)
    exact = path_belief(c.scenario, c.roadmap, world, PATH)
    assert len(steps) == len(exact.step_covariances) - 1 == sum(e.n_steps for e in exact.edges)
    for got, want in zip(steps, exact.step_covariances[1:]):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(covs[-1], exact.covariances[-1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("events", ["lifted", "per-step"])
def test_trace_mode_matches_the_attachments_approximation(events):
    c = build(CompileOptions(flavour="pddl+", belief="trace", events=events), eta=0.5)
    _, traces, steps = run_path(c)
    world = build_world(c.scenario.map, c.scenario.robot.radius)
    from tmpgen.belief.belief import edge_beliefs

    tables = edge_beliefs(c.scenario, c.roadmap, world)
    approx = path_belief(c.scenario, c.roadmap, world, PATH, tables=tables)
    if events == "lifted":
        np.testing.assert_allclose(traces, approx.approx_traces[1:], rtol=1e-12)
    else:
        np.testing.assert_allclose(steps, approx.approx_step_traces[1:], rtol=1e-12)


@pytest.mark.parametrize("tick", [1.0, 0.999999, 1.000001, 0.25, 0.0625])
def test_arrival_fires_at_the_nth_tick_and_before_the_next_decision_point(tick):
    """With ticks of Delta (+- float32-like error) arrival comes exactly at the edge's n-th tick;
    in continuous time at n Delta - ARRIVAL_SLACK_TIME, strictly before the next decision point
    n Delta (finer ticks: at n Delta, the first tick past it)."""
    c = build(CompileOptions(flavour="pddl+"), eta=0.5)
    ds, ps = domain_schema(c.model), problem_schema(c.model)
    by = {t.name: t for t in ds.transitions}
    it = Interpreter(ps)
    b = {"?from": "wp1", "?to": "g"}  # 3.5 m: 4 steps
    it.facts = (it.facts - {("robot_at", ("s",))}) | {("robot_at", ("wp1",))}
    it.apply(by["goto_waypoint"], b)
    n = 0
    while not it.enabled(by["reached"], b):
        it.flow(by["odometry"], b, tick)
        n += 1
    elapsed = n * tick
    if tick >= 0.99:
        assert n == 4
    else:
        assert elapsed == pytest.approx(4.0)
    assert f"(<= (togo ?from ?to) {arrival_threshold(c.model.delta)})" in c.domain
    assert 0 < arrival_threshold(c.model.delta) * c.model.delta == ARRIVAL_SLACK_TIME < 0.001


def test_battery_is_an_exact_per_edge_linear_map():
    sc = load_scenario(TINY_BATTERY)
    for flavour in ("pddl+", "numeric"):
        c = compile(sc, roadmap=tiny_roadmap(), options=CompileOptions(flavour=flavour, belief="trace", chance=False))
        it, _, _ = run_path(c)
        steps = sum(e.steps for e in c.model.edges if (e.source, e.target) in set(zip(PATH, PATH[1:])))
        charge = sc.battery.charge_after(sc.battery.charge, steps * sc.planning.delta)
        assert it.values[("charge", ())] == pytest.approx(charge, rel=1e-12)
    # the charge depends on the moving time only: t_thr = ln((c0 - thr) / (c0 - charge0)) / k
    t_thr = math.log((101 - 20) / (101 - 80)) / 0.11
    assert c.model.battery_steps == math.floor(t_thr) == 12 and c.model.step_bound == 12
    assert "(<= (+ (steps_used) (need ?from ?to)) 12)" in c.domain
    pp = compile(sc, roadmap=tiny_roadmap(), options=CompileOptions(flavour="pddl+"))
    assert "(:event battery_status" in pp.domain and "(not (battery_down))" in pp.domain
    low = compile(sc.with_planning(horizon=40), roadmap=tiny_roadmap(), options=CompileOptions(flavour="numeric"))
    assert low.model.step_bound == 12 and low.names["battery_steps"] == 12 and low.names["horizon_steps"] == 40


@pytest.mark.parametrize("flavour", ["numeric", "pddl+"])
def test_horizon_bounds_the_steps_with_a_sound_look_ahead(flavour):
    """steps_used + need <= H, need = the edge's steps + fewest steps from its target to the goal."""
    c = build(CompileOptions(flavour=flavour), horizon=7)
    assert c.model.to_goal == {"g": 0, "s": 6, "wp1": 4, "wp2": 3}
    ds, ps = domain_schema(c.model), problem_schema(c.model)
    goto = ds.transitions[0]
    it = Interpreter(ps)
    it.apply(goto, {"?from": "s", "?to": "wp1"})  # 2 steps, need 6 <= 7
    it.facts |= {("robot_at", ("wp1",))}
    it.facts -= {("moving", ())}
    assert not it.enabled(goto, {"?from": "wp1", "?to": "s"})  # 2 + 2 + 6 > 7: cannot finish in time
    assert it.enabled(goto, {"?from": "wp1", "?to": "wp2"})  # 2 + 2 + 3 = 7
    assert it.enabled(goto, {"?from": "wp1", "?to": "g"})  # 2 + 4 = 6
    tight = build(CompileOptions(flavour=flavour), horizon=5)  # the fewest-steps path needs 6
    assert not Interpreter(problem_schema(tight.model)).enabled(domain_schema(tight.model).transitions[0],
                                                                 {"?from": "s", "?to": "wp1"})


# --------------------------------------------------------------------------- UP problem


@pytest.mark.parametrize("options", [CompileOptions(flavour="pddl+"), CompileOptions(flavour="numeric", belief="trace"),
                                     CompileOptions(flavour="pddl+", events="per-step"), CompileOptions(flavour="pddl+", events="staged")])
def test_up_problem_is_built_directly(options):
    c = build(options, path=TINY_BATTERY, eta=0.5)
    p = c.problem
    assert isinstance(p, TmpgenProblem) and p.tmpgen_info["options"] == replace(options, chance=False)
    assert p.tmpgen_info["domain_text"] == c.domain and p.tmpgen_info["names"] is c.names
    assert [a.name for a in p.actions] == (["goto_waypoint"] if options.flavour == "numeric" else ["goto_waypoint", FINISH])
    ds = domain_schema(c.model)
    assert sorted(e.name for e in p.events) == sorted(t.name for t in ds.transitions if t.kind == "event")
    assert sorted(pr.name for pr in p.processes) == sorted(t.name for t in ds.transitions if t.kind == "process")
    assert len(p.goals) == len(problem_schema(c.model).goal)
    assert p.clone().tmpgen_info is p.tmpgen_info
    init = p.initial_values
    s11 = p.fluent("s11") if options.belief == "covariance" else p.fluent("tr")
    assert float(init[s11()].constant_value()) == pytest.approx(0.01 if options.belief == "covariance" else 0.022)


def _fast_and_reference(c: Compiled):
    """The fast-built UP problem and the reference one (public ``set_initial_value`` per value), in
    one fresh environment, fast first: so the fast path creates every initial-state node itself,
    and the reference build, going through UP's public constructors, must find them all."""
    env = Environment()
    ds, ps = domain_schema(c.model), problem_schema(c.model)
    fast = build_up_problem(ds, ps, c.tmpgen_info, env)
    em = env.expression_manager
    for fe, ve in fast.explicit_initial_values.items():  # UP's type checker on every new node
        assert fe.type == fe.fluent().type and fe.type.is_compatible(ve.type)
    n_nodes = len(em.expressions)
    ref = _build_up_problem_reference(ds, ps, c.tmpgen_info, env)
    assert len(em.expressions) == n_nodes  # the public path created no node the fast one had not
    return fast, ref


def _assert_same_up_problem(fast, ref, ps) -> None:
    assert fast is not ref and fast.environment is ref.environment
    assert fast.fluents == ref.fluents and fast.fluents_defaults == ref.fluents_defaults
    assert fast.all_objects == ref.all_objects
    assert fast.actions == ref.actions and fast.processes == ref.processes and fast.events == ref.events
    assert fast.goals == ref.goals and fast.quality_metrics == ref.quality_metrics
    explicit = dict(fast.explicit_initial_values)
    assert list(explicit.items()) == list(ref.explicit_initial_values.items())  # same nodes, same order
    assert len(explicit) == len(ps.init_atoms) + sum(v != 0 for _, v in ps.init_values)
    want = {(r.name, r.args): Fraction(v) for r, v in ps.init_values if v != 0}
    got = {(fe.fluent().name, tuple(a.object().name for a in fe.args)): ve.constant_value()
           for fe, ve in explicit.items() if not ve.is_bool_constant()}
    assert got == want and all(type(x) is Fraction for x in got.values())
    assert fast == ref  # UP's own equality (every fluent's initial value; fills both value dicts)


@pytest.mark.parametrize("options", [CompileOptions(flavour="pddl+"), CompileOptions(flavour="numeric"),
                                     CompileOptions(flavour="pddl+", events="per-step", belief="trace"), CompileOptions(flavour="pddl+", events="staged")])
def test_fast_up_problem_equals_the_reference_build_on_tiny(options):
    c = build(options, path=TINY_BATTERY, eta=0.5)
    fast, ref = _fast_and_reference(c)
    _assert_same_up_problem(fast, ref, problem_schema(c.model))


@pytest.mark.slow
def test_fast_up_problem_equals_the_reference_build_on_the_corridor():
    c = compile(load_scenario("corridor").with_planning(delta=1.0, dfactor=2.0),
                options=CompileOptions(flavour="numeric", chance=False))
    assert len(c.model.edges) > 400  # 498 directed edges at the bundled seed
    fast, ref = _fast_and_reference(c)
    _assert_same_up_problem(fast, ref, problem_schema(c.model))
    # Compiled.problem: the fast build, in UP's global environment
    p, ref_global = c.problem, _build_up_problem_reference(domain_schema(c.model), problem_schema(c.model), {})
    assert p.environment is ref_global.environment is get_environment()
    assert list(p.explicit_initial_values.items()) == list(ref_global.explicit_initial_values.items())


@pytest.mark.parametrize("bad", [Ref("len", ("k1", "s")), Ref("kidx", ("s",))])  # k1 is a step, s a waypoint
def test_fast_up_problem_leaves_ill_typed_values_to_up(bad):
    """A value the fast path cannot type-check goes UP's public way, which raises as before."""
    c = build(CompileOptions(flavour="pddl+", events="per-step", belief="trace"), path=TINY)
    ds, ps = domain_schema(c.model), problem_schema(c.model)
    bad = replace(ps, init_values=ps.init_values + ((bad, 1.0),))
    for builder in (build_up_problem, _build_up_problem_reference):
        with pytest.raises(UPTypeError):
            builder(ds, bad, c.tmpgen_info, Environment())


def test_fast_up_problem_falls_back_to_the_public_path_when_up_differs(monkeypatch):
    """Another unified-planning whose nodes the fast path does not reproduce: a warning, and the
    public path's problem (the same as the reference build)."""
    import tmpgen.compiler.up_problem as up_problem_mod

    def mismatch(self, *args):
        raise up_problem_mod._FastPathMismatch("tmpgen.compiler.up_problem: the fast UP initial-state path does not match")

    monkeypatch.setattr(up_problem_mod._UpBuilder, "_check_fast", mismatch)
    c = build(CompileOptions(flavour="numeric"), path=TINY_BATTERY, eta=0.5)
    ds, ps = domain_schema(c.model), problem_schema(c.model)
    env = Environment()
    with pytest.warns(RuntimeWarning, match="does not match"):
        fast = build_up_problem(ds, ps, c.tmpgen_info, env)
    ref = _build_up_problem_reference(ds, ps, c.tmpgen_info, env)
    _assert_same_up_problem(fast, ref, ps)


# --------------------------------------------------------------------------- CLI


def test_cli_build_writes_the_four_files(tmp_path):
    runner = CliRunner()
    out = tmp_path / "b"
    res = runner.invoke(cli, ["build", str(TINY), "-o", str(out), "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                              "--eta", "0.5", "--flavour", "numeric", "--belief", "trace", "--no-chance"])
    assert res.exit_code == 0, res.output
    assert "tiny: 4 waypoints, 8 directed edges" in res.output and "chance" not in res.output
    res = runner.invoke(cli, ["build", str(TINY), "-o", str(tmp_path / "c"), "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                              "--eta", "0.5", "--flavour", "numeric", "--chance"])
    assert res.exit_code == 0, res.output
    assert "chance constraint k = 3," in res.output and "edges dropped" in res.output
    assert sorted(p.name for p in out.iterdir()) == ["domain.pddl", "names.json", "problem.pddl", "roadmap.json"]
    names = json.loads((out / "names.json").read_text())
    assert names["options"]["flavour"] == "numeric" and names["planning"]["eta"] == 0.5
    assert Compiled.from_dir(out).problem_text == (out / "problem.pddl").read_text()


@pytest.mark.parametrize("args, match", [
    (["--belief", "mean"], "Invalid value for '--belief'"),
    (["--flavour", "numeric", "--events", "per-step"], "events: 'per-step' needs flavour 'pddl+'"),
    (["--trace-weight", "-1"], "trace_weight: must be a finite number >= 0, got -1.0"),
    (["--delta", "-1"], "planning.delta: must be > 0, got -1"),
    (["--roadmap", "nonexistent.json"], "nonexistent.json: cannot read file"),
])
def test_cli_build_errors_write_nothing(tmp_path, args, match):
    out = tmp_path / "b"
    res = CliRunner().invoke(cli, ["build", str(TINY), "-o", str(out), *args])
    assert res.exit_code != 0
    assert match in res.output
    assert not out.exists() or list(out.iterdir()) == []


def test_cli_build_wrong_roadmap_writes_nothing(tmp_path):
    out = tmp_path / "b"
    res = CliRunner().invoke(cli, ["build", "corridor", "-o", str(out), "--roadmap", str(GOLDEN / "tiny_roadmap.json")])
    assert res.exit_code == 1 and "was sampled for scenario 'tiny', not 'corridor'" in res.output
    assert not out.exists() or list(out.iterdir()) == []


def test_lft_expression_size_is_bounded():
    """The staged update keeps every ground goto small (the split is what makes PDDL+ fast)."""
    from tmpgen.compiler.encoding import size

    c = build(CompileOptions(flavour="pddl+", events="staged"), eta=0.5)
    goto = domain_schema(c.model).transitions[0]
    assert sum(size(e.value) for e in goto.effects if isinstance(e, Assign)) < 400
    n = build(CompileOptions(flavour="numeric"), eta=0.5)
    goto_n = domain_schema(n.model).transitions[0]
    assert sum(size(e.value) for e in goto_n.effects if isinstance(e, Assign)) > 1000
    assert math.isfinite(float(c.model.edges[0].lft[0]))
    assert isinstance(Cmp("<", Ref("x"), Ref("y")).pddl(), str) and Del(Atom("p")).pddl() == "(not (p))"
