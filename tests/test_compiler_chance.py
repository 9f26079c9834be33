"""The chance constraint in the encodings: the PDDL preconditions are the library's rows."""

from __future__ import annotations

import re

import numpy as np
import pytest
from test_compiler import Interpreter, build, tiny, tiny_roadmap

from tmpgen.compiler.compiler import domain_schema, problem_schema
from tmpgen.compiler.encoding import COV_FLUENTS, Assign, Atom, Cmp, CompileOptions, Not
from tmpgen.scenario.geometry import build_world
from tmpgen.compiler.grounding import ground_schemas

COV = [CompileOptions(flavour="pddl+"), CompileOptions(flavour="pddl+", events="staged"), CompileOptions(flavour="numeric"),
       CompileOptions(flavour="pddl+", events="per-step")]


def _tables():
    from tmpgen.belief.belief import edge_beliefs
    from tmpgen.belief.chance import roadmap_chance

    sc, rm = tiny(eta=0.5), tiny_roadmap()
    world = build_world(sc.map, sc.robot.radius)
    tb = edge_beliefs(sc, rm, world)
    return sc, rm, roadmap_chance(sc, rm, world, tb)


def _chance_conds(t):
    return [c for c in t.conds if isinstance(c, Cmp) and ("Ref(name='ch" in repr(c) or "trmax" in repr(c))]


def _reads_covariance(c) -> bool:
    return isinstance(c, Cmp) and re.search(r"Ref\(name='s[123][123]'", repr(c)) is not None


@pytest.mark.parametrize("options", COV, ids=lambda o: f"{o.flavour}-{o.events}")
def test_goto_precondition_equals_the_rows(options):
    sc, rm, ch = _tables()
    c = build(options, eta=0.5, chance=True)
    m = c.model
    kept = {(e.source, e.target) for e in m.edges}
    usable = {(rm.nodes[i].name, rm.nodes[j].name) for (i, j) in ch.edges if ch.usable((i, j))}
    assert kept == usable and m.chance_dropped == len(ch.edges) - len(usable) > 0
    ds, ps = domain_schema(m), problem_schema(m)
    by = {t.name: t for t in ds.transitions}
    goto = by["goto_waypoint"]
    staged = options.flavour == "pddl+"  # the rows staged: goto assigns xchR, reached checks it
    if staged:
        assert not _chance_conds(goto)
        stage = [x for x in goto.effects if isinstance(x, Assign) and x.target.name.startswith("xch")]
        conds = [cc for cc in by["reached"].conds if isinstance(cc, Cmp) and "name='xch" in repr(cc)]
        assert len(stage) == len(conds) == m.chance_rows
    else:
        stage, conds = [], _chance_conds(goto)
        assert len(conds) == m.chance_rows
    rng = np.random.default_rng(3)
    it = Interpreter(ps)
    idx = {n.name: i for i, n in enumerate(rm.nodes)}
    for e in m.edges:
        b = {"?from": e.source, "?to": e.target}
        ec = ch[(idx[e.source], idx[e.target])]
        for _ in range(30):
            A = rng.normal(size=(3, 3)) * 0.2
            S = A @ A.T
            for name, i, j in COV_FLUENTS:
                it.values[(name, ())] = S[i, j]
            staged_values = {(x.target.name, ()): it.value(x.value, b) for x in stage}  # at the entry S
            it.values.update(staged_values)
            assert all(it.holds(cc, b) for cc in conds) == ec.allows(S)


@pytest.mark.parametrize("belief", ["covariance", "trace"])
def test_pddlplus_staged_rows_are_written_by_goto_only(belief):
    """The argument of :func:`tmpgen.compiler.schema._chance_staged` rests on it: only goto_waypoint writes
    the xchR, nothing but reached reads them, and no goto starts while (moving)."""
    c = build(CompileOptions(flavour="pddl+", belief=belief), eta=0.5, chance=True)
    ds = domain_schema(c.model)
    xs = {f"xch{r}" for r in range(1, (c.model.chance_rows if belief == "covariance" else 1) + 1)}
    assert {f.name for f in ds.functions} >= xs
    for t in ds.transitions:
        written = {x.target.name for x in t.effects if isinstance(x, Assign)} & xs
        read = {n for cc in t.conds for n in xs if f"name='{n}'" in repr(cc)}
        read |= {n for x in t.effects if isinstance(x, Assign) for n in xs if f"name='{n}'" in repr(x.value)}
        assert written == (xs if t.name == "goto_waypoint" else set()), t.name
        assert read == (xs if t.name == "reached" else set()), t.name
    assert Not(Atom("moving")) in {t.name: t for t in ds.transitions}["goto_waypoint"].conds


def test_ground_form_stages_the_row_values_and_checks_them_in_belief_apply():
    """The ground numeric form (tmpgen.compiler.grounding): no goto precondition reads the covariance; each
    goto assigns xch<r> = row r . sym_vec(Sigma) on the entry covariance (0 past the edge's rows),
    and belief_apply needs every xch<r> <= 1: exactly the lifted rows, at random PSD entries."""
    from tmpgen.compiler.encoding import Assign, Ref, evaluate

    c = build(CompileOptions(flavour="numeric"), eta=0.5, chance=True)
    m = c.model
    gds, gps, back = ground_schemas(m)
    (apply,) = [t for t in gds.transitions if t.name == "belief_apply"]
    staged = [f"xch{r}" for r in range(1, m.chance_rows + 1)]
    assert m.chance_rows >= 1
    assert [(cc.op, cc.a, cc.b.value) for cc in apply.conds if isinstance(cc, Cmp)] == \
        [("<=", Ref(n), 1.0) for n in staged]
    rng = np.random.default_rng(4)
    for t in gds.transitions:
        if t.name == "belief_apply":
            continue
        assert not any(_reads_covariance(cc) for cc in t.conds)
        e = next(e for e in m.edges if back[t.name.lower()][1] == (e.source, e.target))
        got = {x.target.name: x.value for x in t.effects if isinstance(x, Assign) and x.target.name in staged}
        assert sorted(got) == sorted(staged)
        for _ in range(5):
            A = rng.normal(size=(3, 3)) * 0.05
            S = A @ A.T
            env = {n: S[i, j] for n, i, j in COV_FLUENTS}
            vals = [evaluate(got[n], lambda ref: env[ref.name]) for n in staged]
            want = [float(np.dot(row, [env[n] for n, _, _ in COV_FLUENTS])) for row in e.chance]
            want += [0.0] * (m.chance_rows - len(e.chance))
            assert np.allclose(vals, want, rtol=1e-12, atol=1e-15)


def test_trace_mode_bound():
    sc, rm, ch = _tables()
    c = build(CompileOptions(flavour="pddl+", belief="trace"), eta=0.5, chance=True)  # PDDL+: staged (compiler._chance_staged)
    assert "(assign (xch1) (- (tr) (trmax ?from ?to)))" in c.domain and "(<= (xch1) 0)" in c.domain
    assert "(<= (tr) (trmax ?from ?to))" in build(CompileOptions(flavour="numeric", belief="trace"), eta=0.5,
                                                  chance=True).domain
    idx = {n.name: i for i, n in enumerate(rm.nodes)}
    for e in c.model.edges:
        ec = ch[(idx[e.source], idx[e.target])]
        assert e.chance_trace == ec.trace_bound
        # the bound implies the rows: the isotropic covariance at the bound passes them
        assert ec.allows(np.eye(3) * ec.trace_bound / 3.0)


def test_chance_off_and_names():
    off = build(CompileOptions(flavour="pddl+"), eta=0.5)
    on = build(CompileOptions(flavour="pddl+"), eta=0.5, chance=True)
    assert "ch1s11" not in off.domain and off.names["chance"] is None
    assert on.names["chance"] == {"k_sigma": 3.0, "rows": on.model.chance_rows,
                                  "dropped_edges": on.model.chance_dropped}
    assert len(off.model.edges) == 8 and len(on.model.edges) == 8 - on.model.chance_dropped


def test_k_sigma_from_the_scenario(tmp_path):
    from tmpgen.compiler.compiler import compile
    from tmpgen.scenario.scenario import load_scenario

    from test_compiler import TINY

    text = TINY.read_text() + "safety: {k_sigma: 1.0}\n"
    p = tmp_path / "tiny1.yaml"
    p.write_text(text)
    sc = load_scenario(p).with_planning(eta=0.5)
    assert sc.safety.k_sigma == 1.0
    c = compile(sc, roadmap=tiny_roadmap(), options=CompileOptions(flavour="pddl+", chance=True), scenario_path=str(p))
    assert c.model.k_sigma == 1.0 and c.model.chance_dropped < build(CompileOptions(flavour="pddl+"), eta=0.5, chance=True).model.chance_dropped


def test_reach_precheck_proves_no_safe_plan(tmp_path):
    from tmpgen.compiler.compiler import compile
    from tmpgen.check.precheck import reach_precheck
    from tmpgen.scenario.scenario import load_scenario

    from test_compiler import TINY

    ok = build(CompileOptions(flavour="numeric"), eta=0.5)
    r = reach_precheck(ok.model, ok.roadmap)
    assert r.feasible and r.steps_needed == ok.model.to_goal["s"] and "belief steps away" in r.reason
    p = tmp_path / "tiny10.yaml"
    p.write_text(TINY.read_text() + "safety: {k_sigma: 10}\n")
    c = compile(load_scenario(p), roadmap=tiny_roadmap(), options=CompileOptions(flavour="numeric", chance=True),
                scenario_path=str(p))
    r = reach_precheck(c.model, c.roadmap)
    assert not r.feasible and r.steps_needed is None and r.dropped == c.model.chance_dropped > 0
    assert "no compiled roadmap path reaches the goal g" in r.reason
    assert "the chance constraint (k = 10) left out" in r.reason
    tight = build(CompileOptions(flavour="numeric"), horizon=3)
    r = reach_precheck(tight.model, tight.roadmap)
    assert not r.feasible and "more than the bound of 3" in r.reason
