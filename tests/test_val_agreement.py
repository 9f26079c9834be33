"""tmpgen's own files against VAL's rules: a catalogue of plans per flavour, checked by the replay
always and by VAL (``Validate -t 0.001``, the files exactly as written) when it is on PATH.

VAL's rules (shared/val-samples/VAL-RULES.md, measured): the goal is checked at the plan's last
happening; an event may not trigger twice at one instant without its condition becoming false in
between (VAL's point comparisons are lenient by 1e-4, so ``(< 1 1)`` holds); reading an undefined
value is reported; waiting between actions is legal.
"""

from __future__ import annotations

import csv
import dataclasses
import filecmp
import shutil
import subprocess
from pathlib import Path

import pytest

from tmpgen.compiler.compiler import Compiled, compile
from tmpgen.compiler.encoding import FINISH, CompileOptions
from tmpgen.plan import Plan
from tmpgen.check.replay import load_pddl_text, replay
from tmpgen.roadmap.roadmap import Roadmap
from tmpgen.scenario.scenario import load_scenario

from shared_data import BUNDLED_VAL_SAMPLES, SHARED

GOLDEN = Path(__file__).parent / "golden"
TINY, TINY_BATTERY = GOLDEN / "tiny.yaml", GOLDEN / "tiny_battery.yaml"
TINY_CHANCE = GOLDEN / "tiny_chance.yaml"
PATH = ("s", "wp1", "wp2", "g")
#: The path of a key's ``valid`` plan where it is not PATH; ``unsafe``: a path breaking a chance row.
PATHS = {"cov-chance": ("s", "wp1", "g"), "trace-chance": ("s", "wp1", "g")}
UNSAFE = ("s", "wp1", "wp2", "g")  # its (wp2, g) rows refuse the covariance the detour brings
VALIDATE = shutil.which("Validate")
needs_val = pytest.mark.skipif(VALIDATE is None, reason="VAL's Validate is not on PATH (build KCL-Planning/VAL "
                                                        "with cmake and `make Validate`): VAL's verdicts not checked")

# tiny without the chance constraint (it drops tiny's edges 0.3 m from a wall; this catalogue pins
# VAL's semantics on every edge); tiny_chance with it
OPTIONS = {
    "cov": (TINY, CompileOptions(flavour="pddl+", chance=False)),
    "trace": (TINY, CompileOptions(flavour="pddl+", belief="trace", chance=False)),
    "staged": (TINY, CompileOptions(flavour="pddl+", events="staged", chance=False)),
    "perstep-trace": (TINY, CompileOptions(flavour="pddl+", events="per-step", belief="trace", chance=False)),
    "perstep-cov": (TINY, CompileOptions(flavour="pddl+", events="per-step", chance=False)),
    "battery-edge": (TINY_BATTERY, CompileOptions(flavour="pddl+", belief="trace", chance=False)),
    "battery-process": (TINY_BATTERY, CompileOptions(flavour="pddl+", belief="trace", battery="process", chance=False)),
    "cov-chance": (TINY_CHANCE, CompileOptions(flavour="pddl+", chance=True)),
    "trace-chance": (TINY_CHANCE, CompileOptions(flavour="pddl+", belief="trace", chance=True)),
    "numeric-cov": (TINY, CompileOptions(flavour="numeric", chance=False)),
    "numeric-trace": (TINY, CompileOptions(flavour="numeric", belief="trace", chance=False)),
}
_CACHE: dict[str, Compiled] = {}


def compiled(key: str) -> Compiled:
    if key not in _CACHE:
        path, options = OPTIONS[key]
        sc = load_scenario(path).with_planning(eta=0.5)
        _CACHE[key] = compile(sc, roadmap=Roadmap.read(GOLDEN / "tiny_roadmap.json"), options=options,
                              scenario_path=str(path))
    return _CACHE[key]


def _shifted(plan: Plan, shift: dict[int, float]) -> Plan:
    return Plan(tuple(dataclasses.replace(s, time=round(s.time + shift.get(i, 0.0), 6))
                      for i, s in enumerate(plan.steps)), timed=plan.timed)


def make_plan(c: Compiled, kind: str, path: tuple[str, ...] = PATH) -> Plan:
    """``valid``: the model's plan of ``path``; ``waiting``: 1.25 time units of waiting before every
    step after the first (VAL's rule 4); ``goal-late``: the PDDL+ plan without its final action
    (rule 1; numeric: without its last move); ``early``: the second move 0.1 before the first
    edge is driven; ``unsafe``: the plan of :data:`UNSAFE` (a chance row broken)."""
    if kind == "unsafe":
        return c.model.plan(UNSAFE)
    plan = c.model.plan(path)
    if kind == "valid":
        return plan
    if kind == "waiting":
        return _shifted(plan, {i: 1.25 * i for i in range(len(plan.steps))})
    if kind == "goal-late":
        return Plan(plan.steps[:-1], timed=plan.timed)
    if kind == "early":
        return _shifted(plan, {1: -0.1})
    raise AssertionError(kind)


#: (options key, plan kind) -> expected (valid, failure kind); the verdicts VAL's rules give.
PDDLPLUS = [k for k in OPTIONS if not k.startswith("numeric")]
CATALOGUE = {(k, "valid"): (True, None) for k in OPTIONS}
CATALOGUE |= {(k, "waiting"): (True, None) for k in PDDLPLUS}
CATALOGUE |= {(k, "goal-late"): (False, "goal") for k in OPTIONS}
CATALOGUE |= {(k, "early"): (False, "precondition") for k in PDDLPLUS}
# the staged rows (tmpgen.compiler.schema._chance_staged): reached never fires, finish finds no (robot_at g)
CATALOGUE |= {(k, "unsafe"): (False, "precondition") for k in ("cov-chance", "trace-chance")}


def catalogue_plan(key: str, kind: str) -> Plan:
    return make_plan(compiled(key), kind, PATHS.get(key, PATH))


def run_val(tmp_path: Path, domain: str, problem: str, plan: Plan) -> tuple[bool, str]:
    for name, text in (("domain.pddl", domain), ("problem.pddl", problem), ("plan.pddl", plan.to_pddl())):
        (tmp_path / name).write_text(text, encoding="utf-8")
    out = subprocess.run([VALIDATE, "-t", "0.001", "-v", "domain.pddl", "problem.pddl", "plan.pddl"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    return "Plan valid" in text and "Plan invalid" not in text, text


@pytest.mark.parametrize("key, kind", sorted(CATALOGUE), ids=[f"{k}-{p}" for k, p in sorted(CATALOGUE)])
def test_catalogue_replay_follows_vals_rules(key: str, kind: str) -> None:
    c = compiled(key)
    valid, failure = CATALOGUE[(key, kind)]
    res = replay(c.problem, catalogue_plan(key, kind))
    assert res.valid is valid, res.failure
    if failure is not None:
        assert res.failure.kind == failure, res.failure
    if kind == "goal-late" and c.options.flavour == "pddl+":
        assert "(finished)" in res.failure.reason


@needs_val
@pytest.mark.parametrize("key, kind", sorted(CATALOGUE), ids=[f"{k}-{p}" for k, p in sorted(CATALOGUE)])
def test_catalogue_val_agrees(tmp_path: Path, key: str, kind: str) -> None:
    c = compiled(key)
    plan = catalogue_plan(key, kind)
    ok, out = run_val(tmp_path, c.domain, c.problem_text, plan)
    assert ok is CATALOGUE[(key, kind)][0], out[-2000:]
    assert ok is replay(c.problem, plan).valid
    assert "undefined" not in out and "twice" not in out, out[-2000:]
    if kind == "goal-late":
        assert "Goal not satisfied" in out


# ---------------------------------------------------------------------------------------------
# The per-step encoding as the paper writes it: VAL's rule 2 and 3 (why tmpgen's differs)

PAPER_GUARD = ("(<= (+ (stepno ?from ?to) 1) (kidx ?k))", "(< (stepno ?from ?to) (kidx ?k))")


def _paper_guard() -> tuple[str, str]:
    c = compiled("perstep-trace")
    assert PAPER_GUARD[0] in c.domain
    return c.domain.replace(*PAPER_GUARD), c.problem_text


def test_event_twice_with_a_strict_guard() -> None:
    """``stepno < k`` still holds after ``stepno := k`` under VAL's lenient point comparison:
    ``belief_update`` triggers twice at its instant (VAL-RULES.md rule 2)."""
    domain, problem = _paper_guard()
    prob, renames = load_pddl_text(domain, problem)
    res = replay(prob, compiled("perstep-trace").model.plan(PATH), renames=renames)
    assert not res.valid and res.failure.kind == "event"
    assert "(belief_update s wp1 k1)" in res.failure.reason and "twice" in res.failure.reason
    assert res.failure.time == pytest.approx(0.5)


@needs_val
def test_event_twice_with_a_strict_guard_val(tmp_path: Path) -> None:
    domain, problem = _paper_guard()
    ok, out = run_val(tmp_path, domain, problem, compiled("perstep-trace").model.plan(PATH))
    assert not ok and "Attempt to trigger event (belief_update s wp1 k1) twice" in out


def _0ary_step_counter() -> tuple[str, str]:
    c = compiled("perstep-trace")
    domain = c.domain.replace("(stepno ?from ?to)", "(stepno)").replace(
        "(stepno ?from - waypoint ?to - waypoint)", "(stepno)")
    problem = c.problem_text
    for e in c.model.edges:
        problem = problem.replace(f"(= (stepno {e.source} {e.target}) 0)", "", 1)
    return domain, problem.replace("(:init", "(:init (= (stepno) 0)", 1)


def test_undefined_reads_of_vals_discrete_triggering() -> None:
    """VAL-RULES.md rule 3 in the replay: the reads VAL's event triggering makes are reported as
    warnings (VAL does not fail the plan for them; tmpgen's validator does), on the files as read."""
    domain, problem = _0ary_step_counter()
    prob, renames = load_pddl_text(domain, problem)
    res = replay(prob, compiled("perstep-trace").model.plan(PATH), renames=renames)
    assert any("VAL reads undefined (nsteps g g) in event reached" in w for w in res.warnings), res.warnings
    c = compiled("perstep-trace")
    ours, renames = load_pddl_text(c.domain, c.problem_text)
    assert replay(ours, c.model.plan(PATH), renames=renames).warnings == ()


@needs_val
def test_a_0ary_step_counter_makes_val_read_undefined_values(tmp_path: Path) -> None:
    """VAL-RULES.md rule 3: with one shared ``(stepno)``, VAL's discrete triggering evaluates
    ``reached``'s ``(>= (stepno) (nsteps ?from ?to))`` for pairs that are not edges."""
    c = compiled("perstep-trace")
    domain, problem = _0ary_step_counter()
    _, out = run_val(tmp_path, domain, problem, c.model.plan(PATH))
    assert "Attempt to access undefined expression: (nsteps" in out
    _, ours = run_val(tmp_path, c.domain, c.problem_text, c.model.plan(PATH))
    assert "undefined" not in ours


# ---------------------------------------------------------------------------------------------
# The bundled subset of VAL's samples


def test_bundled_val_samples_are_the_shared_ones() -> None:
    rows = list(csv.DictReader((BUNDLED_VAL_SAMPLES / "expected.tsv").open(), delimiter="\t"))
    assert rows and (BUNDLED_VAL_SAMPLES / "LICENSE-VAL").is_file()
    for r in rows:
        for f in (r["domain"], r["problem"], r["plan"]):
            assert (BUNDLED_VAL_SAMPLES / r["dir"] / f).is_file()
    full = SHARED / "val-samples"
    if not (full / "expected.tsv").is_file():
        pytest.skip("shared/val-samples not on this machine: the bundled subset is not compared with it")
    shared_rows = list(csv.DictReader((full / "expected.tsv").open(), delimiter="\t"))
    assert all(r in shared_rows for r in rows)
    assert filecmp.cmp(BUNDLED_VAL_SAMPLES / "LICENSE-VAL", full / "LICENSE-VAL", shallow=False)
    for r in rows:
        for f in (r["domain"], r["problem"], r["plan"]):
            assert filecmp.cmp(BUNDLED_VAL_SAMPLES / r["dir"] / f, full / r["dir"] / f, shallow=False)


@needs_val
@pytest.mark.parametrize("row", list(csv.DictReader((BUNDLED_VAL_SAMPLES / "expected.tsv").open(), delimiter="\t")),
                         ids=lambda r: f"{r['dir']}-{r['plan']}")
def test_val_itself_gives_the_recorded_verdicts(row: dict[str, str]) -> None:
    d = BUNDLED_VAL_SAMPLES / row["dir"]
    out = subprocess.run([VALIDATE, "-t", "0.001", row["domain"], row["problem"], row["plan"]], cwd=d,
                         capture_output=True, text=True, timeout=60).stdout
    assert ("Plan valid" in out) is (row["verdict"] == "valid"), out


def test_finish_is_the_last_step_of_every_pddl_plus_plan() -> None:
    for key in PDDLPLUS:
        steps = compiled(key).model.plan(PATHS.get(key, PATH)).steps
        assert steps[-1].action == FINISH and all(s.action == "goto_waypoint" for s in steps[:-1])


# ---------------------------------------------------------------------------------------------
# The plans tmpgen returns: the exact planner in every flavour, ENHSP where it solves

ENHSP_SOLVES = ["cov", "cov-chance", "trace", "trace-chance", "battery-edge", "numeric-cov", "numeric-trace"]  # docs/encoding.md section 9


def _returned_plan_checks(tmp_path: Path, c: Compiled, plan: Plan) -> None:
    res = replay(c.problem, plan)
    assert res.valid, res.failure
    if c.options.flavour == "pddl+":
        assert plan.steps[-1].action == FINISH
    if VALIDATE is not None:
        ok, out = run_val(tmp_path, c.domain, c.problem_text, plan)
        assert ok, out[-2000:]


@pytest.mark.parametrize("key", sorted(OPTIONS))
def test_exact_planner_plans_are_val_valid(tmp_path: Path, key: str) -> None:
    from tmpgen.solve import solve

    c = compiled(key)
    res = solve(c, planner="exact", timeout=60)
    assert res.status.value == "solved", res.message
    _returned_plan_checks(tmp_path, c, Plan(res.plan.steps, timed=c.options.flavour == "pddl+"))


@pytest.mark.parametrize("key", ENHSP_SOLVES)
def test_enhsp_plans_are_val_valid(tmp_path: Path, key: str) -> None:
    from tmpgen.solve import solve

    c = compiled(key)
    res = solve(c, timeout=120)
    assert res.status.value == "solved", res.message
    _returned_plan_checks(tmp_path, c, Plan(res.plan.steps, timed=c.options.flavour == "pddl+"))


# ---------------------------------------------------------------------------------------------
# The staged chance rows against the rows as goto_waypoint preconditions (the unstaged task)


def _unstaged(c: Compiled) -> tuple[str, str]:
    """``c``'s PDDL+ files with each staged row ``(assign (xchR) <row>)`` moved back into
    goto_waypoint's precondition as ``(<= <row> 1)`` and the ``xchR`` gone: the task
    :func:`tmpgen.compiler.schema._chance_staged` argues it equals."""
    from tmpgen.compiler.compiler import domain_schema, problem_schema, render
    from tmpgen.compiler.encoding import Assign, Cmp, Num, Op

    m = c.model
    ds, ps = domain_schema(m), problem_schema(m)
    xs = {f.name for f in ds.functions if f.name.startswith("xch")}
    assert xs

    def row(value):  # trace mode stages tr <= trmax as tr - trmax <= 0
        if m.options.belief == "trace":
            assert isinstance(value, Op) and value.op == "-"
            return Cmp("<=", value.a, value.b)
        return Cmp("<=", value, Num(1.0))

    trans = []
    for t in ds.transitions:
        staged = [e for e in t.effects if isinstance(e, Assign) and e.target.name in xs]
        rows = tuple(row(e.value) for e in staged)
        conds = tuple(x for x in t.conds if not (isinstance(x, Cmp) and getattr(x.a, "name", "") in xs)) + rows
        trans.append(dataclasses.replace(t, conds=conds, effects=tuple(e for e in t.effects if e not in staged)))
    ds = dataclasses.replace(ds, transitions=tuple(trans), functions=tuple(f for f in ds.functions if f.name not in xs))
    ps = dataclasses.replace(ps, init_values=tuple((r, v) for r, v in ps.init_values if r.name not in xs))
    return render(ds, ps, m)


def _walks(c: Compiled, most: int) -> list[tuple[str, ...]]:
    """Every walk from the start to the goal over compiled edges with at most ``most`` edges."""
    m = c.model
    out, front = [], [(m.start,)]
    for _ in range(most):
        front = [w + (e.target,) for w in front for e in m.edges if e.source == w[-1]]
        out += [w for w in front if w[-1] == m.goal]
    return sorted(out)


def _oracle_plans(c: Compiled) -> list[Plan]:
    plans = []
    for walk in _walks(c, 4):
        plan = c.model.plan(walk)
        plans += [plan, _shifted(plan, {len(plan.steps) - 1: 0.5}), _shifted(plan, {1: -0.1}),
                  Plan(plan.steps[:-1], timed=True)]
    return plans


@pytest.mark.parametrize("key", ["cov-chance", "trace-chance"])
def test_staged_rows_give_the_plans_of_the_unstaged_task(key: str) -> None:
    """Brute force over every walk of up to 4 edges (and late, early, unfinished variants): the
    replay's verdict on the staged files equals its verdict on the unstaged ones, and both kinds
    occur (safe and unsafe walks)."""
    c = compiled(key)
    prob, renames = load_pddl_text(*_unstaged(c))
    staged, unstaged = [], []
    for plan in _oracle_plans(c):
        staged.append(replay(c.problem, plan).valid)
        unstaged.append(replay(prob, plan, renames=renames).valid)
    assert staged == unstaged
    assert any(staged) and not all(staged)
    walks = _walks(c, 4)
    assert UNSAFE in walks and PATHS[key] in walks


@needs_val
@pytest.mark.parametrize("key", ["cov-chance", "trace-chance"])
def test_staged_rows_val_gives_the_verdicts_of_the_unstaged_task(tmp_path: Path, key: str) -> None:
    c = compiled(key)
    domain, problem = _unstaged(c)
    for i, plan in enumerate(_oracle_plans(c)):
        ok_staged, out = run_val(tmp_path, c.domain, c.problem_text, plan)
        ok_unstaged, out_u = run_val(tmp_path, domain, problem, plan)
        assert ok_staged is ok_unstaged is replay(c.problem, plan).valid, (i, out[-800:], out_u[-800:])
        assert "undefined" not in out and "twice" not in out, out[-2000:]
