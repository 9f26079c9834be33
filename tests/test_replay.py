"""PDDL+ replay: VAL's verdicts on the reference cases, and hand-made domains with known answers."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from tmpgen.errors import ValidationError
from tmpgen.plan import Plan
from tmpgen.check.replay import load_pddl, load_pddl_text, replay

from shared_data import VAL_SAMPLES as SAMPLES  # tests/ is on sys.path (conftest.py)


def _rows() -> list[dict[str, str]]:
    tsv = SAMPLES / "expected.tsv"
    if not tsv.is_file():
        return []
    with tsv.open() as fh:
        return list(csv.DictReader(fh, delimiter="\t"))


ROWS = _rows()


@pytest.mark.skipif(not ROWS, reason="val-samples not available on this machine")
@pytest.mark.parametrize("row", ROWS, ids=[f"{r['dir']}-{r['problem']}-{r['plan']}" for r in ROWS])
def test_val_verdicts(row: dict[str, str]) -> None:
    d = SAMPLES / row["dir"]
    try:
        problem, renames = load_pddl(d / row["domain"], d / row["problem"])
    except ValidationError as exc:
        pytest.skip(f"unified-planning cannot read {row['dir']}: {exc}")
    plan = Plan.parse((d / row["plan"]).read_text(), source=row["plan"])
    res = replay(problem, plan, renames=renames)
    assert res.valid == (row["verdict"] == "valid"), (res.failure, res.trajectory)
    if row["value"] != "-":
        assert res.value == pytest.approx(float(row["value"]), abs=1e-9)
    else:
        assert res.failure is not None and res.failure.reason


def _vending():
    d = SAMPLES / "vending-machine"
    return load_pddl(d / "vendingmachine.pddl", d / "vendingmachine-problem.pddl")


@pytest.mark.skipif(not ROWS, reason="val-samples not available on this machine")
def test_quadratic_flow_event_times_are_exact() -> None:
    problem, renames = _vending()
    plan = Plan.parse((SAMPLES / "vending-machine" / "vendingmachineplan.txt").read_text())
    res = replay(problem, plan, renames=renames)
    times = {h.name: h.time for h in res.events_fired() if h.time < 2.0001}
    # dist = t^2 / 2 after the first coin: sensor at dist 1, tray at dist 2.
    assert times["(lightsensoroff)"] == pytest.approx(math.sqrt(2.0), abs=1e-12)
    assert times["(lightsensoron)"] == pytest.approx(math.sqrt(2.0), abs=1e-12)  # strict '>' at the same instant
    assert times["(received)"] == pytest.approx(2.0, abs=1e-12)
    assert res.state("counted") == 3.0
    assert res.state("finished") is True


@pytest.mark.skipif(not ROWS, reason="val-samples not available on this machine")
def test_full_cascade_mode_accepts_what_val_rejects() -> None:
    d = SAMPLES / "sleeping-beauty-alarm"
    problem, renames = load_pddl(d / "sleepingbeauty.pddl", d / "sleepingbeauty-problem.pddl")
    plan = Plan.parse((d / "sleepingbeautyplan.txt").read_text())
    assert not replay(problem, plan, renames=renames).valid
    full = replay(problem, plan, renames=renames, cascade="full")
    assert full.valid and full.value == pytest.approx(0.002)
    assert [h.name for h in full.events_fired()] == ["(makecircuit)", "(alarmtriggered)", "(rouseprincess)"]


# ----------------------------------------------------------------------------------------------
# Hand-made domains

TANK = """
(define (domain tank)
 (:requirements :fluents :time)
 (:predicates (filling) (full) (draining))
 (:functions (level) (rate) (k))
 (:action open :parameters () :precondition (and (not (filling)) (not (full))) :effect (filling))
 (:action close :parameters () :precondition (filling) :effect (not (filling)))
 (:action drain :parameters () :precondition (full) :effect (draining))
 (:process fill :parameters () :precondition (filling) :effect (increase (level) (* #t (rate))))
 (:process leak :parameters () :precondition (and (draining) (> (level) 0.5))
   :effect (decrease (level) (* #t (* (k) (level)))))
 (:event overflow :parameters () :precondition (and (filling) (>= (level) 10))
   :effect (and (not (filling)) (full)))
 (:event low :parameters () :precondition (and (draining) (<= (level) 2))
   :effect (not (draining)))
)
"""

TANK_PROBLEM = """
(define (problem t1) (:domain tank)
 (:init (= (level) 1) (= (rate) 0.75) (= (k) 0.5))
 (:goal (and (full) (<= (level) {goal})))
 (:metric minimize (total-time)))
"""


def _tank(goal: float = 10.0):
    return load_pddl_text(TANK, TANK_PROBLEM.format(goal=goal), source="tank")


def test_linear_process_event_at_closed_form_time() -> None:
    problem, _ = _tank()
    res = replay(problem, Plan.parse("0: (open)\n13: (drain)\n"))
    assert res.valid, res.failure
    (overflow,) = [h for h in res.events_fired() if h.name == "(overflow)"]
    assert overflow.time == pytest.approx(9.0 / 0.75, abs=1e-12)  # level 1 -> 10 at 0.75 / s
    assert res.state("level") == pytest.approx(10.0)
    assert res.value == 13.0 and res.metric == "total-time"


def test_nonlinear_process_uses_rk4_and_bisection() -> None:
    problem, _ = _tank(goal=2.0)
    plan = Plan.parse("0: (open)\n13: (drain)\n20: (close)\n")
    res = replay(problem, plan)
    # close is not applicable (not filling): the plan fails at t = 20 ...
    assert not res.valid and res.failure.time == 20.0 and res.failure.kind == "precondition"
    # ... but by then the leak ran: level = 10 exp(-k (t - 13)) reaches 2 at 13 + ln(5) / 0.5.
    (low,) = [h for h in res.trajectory if h.name == "(low)"]
    assert low.time == pytest.approx(13.0 + math.log(5.0) / 0.5, abs=1e-6)
    assert res.state("level") == pytest.approx(2.0, abs=1e-6)


def test_process_start_and_stop_are_in_the_trajectory() -> None:
    problem, _ = _tank(goal=2.0)
    res = replay(problem, Plan.parse("0: (open)\n13: (drain)\n"))
    kinds = [(h.kind, h.name) for h in res.trajectory]
    assert ("process-start", "(fill)") in kinds and ("process-stop", "(fill)") in kinds
    assert [h.time for h in res.trajectory] == sorted(h.time for h in res.trajectory)


@pytest.mark.parametrize(
    ("plan", "kind", "time", "match"),
    [
        ("0: (open)\n11: (drain)\n", "precondition", 11.0, r"\(full\)"),  # too early: not full yet
        ("0: (open)\n0: (open)\n", "precondition", 0.0, r"not \(filling\)"),  # twice
        ("0: (drain)\n", "precondition", 0.0, r"\(full\)"),  # wrong order
        ("0: (open)\n", "goal", 0.0, r"goal not satisfied"),  # missing step
        ("5: (open)\n16: (drain)\n", "precondition", 16.0, r"\(full\)"),  # shifted: full only at 17
    ],
)
def test_invalid_plans_report_the_first_failure(plan: str, kind: str, time: float, match: str) -> None:
    problem, _ = _tank()
    res = replay(problem, Plan.parse(plan))
    assert not res.valid and res.value is None
    assert res.failure.kind == kind
    assert res.failure.time == pytest.approx(time)
    assert res.failure.reason and __import__("re").search(match, res.failure.reason)


LOOP = """
(define (domain loop)
 (:predicates (on) (p))
 (:functions (x))
 (:action go :parameters () :precondition (not (on)) :effect (on))
 (:process grow :parameters () :precondition (on) :effect (increase (x) (* #t 1)))
 (:event stuck :parameters () :precondition (and (on) (>= (x) 2)) :effect (p))
)
"""


@pytest.mark.slow
def test_event_that_keeps_its_precondition_true_is_an_error() -> None:
    problem, _ = load_pddl_text(LOOP, "(define (problem l) (:domain loop) (:init (= (x) 0)) (:goal (p)))")
    res = replay(problem, Plan.parse("0: (go)\n5: (go)\n"))
    assert not res.valid
    assert res.failure.kind == "event" and res.failure.time == pytest.approx(2.0)
    assert "does not falsify" in res.failure.reason and "(stuck)" in res.failure.reason


def test_event_true_in_initial_state_is_an_error() -> None:
    problem, _ = load_pddl_text(
        LOOP, "(define (problem l) (:domain loop) (:init (on) (= (x) 3)) (:goal (p)))"
    )
    res = replay(problem, Plan.parse("1: (go)\n"))
    assert not res.valid and res.failure.time == 0.0 and "initial state" in res.failure.reason


SEQ = """
(define (domain counter)
 (:requirements :numeric-fluents)
 (:predicates (done))
 (:functions (n) (cap))
 (:action inc :parameters () :precondition (< (n) (cap)) :effect (increase (n) 1))
 (:action finish :parameters () :precondition (>= (n) 2) :effect (done))
)
"""
SEQ_PROBLEM = "(define (problem c) (:domain counter) (:init (= (n) 0) (= (cap) 3)) (:goal (done)))"


@pytest.mark.parametrize(
    ("steps", "valid", "fail_at"),
    [
        (["inc", "inc", "finish"], True, None),
        (["inc", "finish"], False, 1.0),
        (["inc", "inc", "inc", "inc"], False, 3.0),
        (["inc", "inc"], False, 1.0),  # goal checked after the last step (index 1)
    ],
)
def test_sequential_plans(steps: list[str], valid: bool, fail_at: float | None) -> None:
    problem, _ = load_pddl_text(SEQ, SEQ_PROBLEM)
    text = "".join(f"{i}: ({s})\n" for i, s in enumerate(steps))
    res = replay(problem, Plan.parse(text, timed=False))
    assert res.valid is valid
    if valid:
        assert res.value == len(steps) and res.metric == "plan-length"
        assert res.state("n") == 2.0
    else:
        assert res.failure.time == fail_at


@pytest.mark.parametrize(
    ("plan", "match"),
    [
        ("0: (fly)\n", r"no action 'fly'"),
        ("0: (inc extra)\n", r"takes 0 arguments, got 1"),
    ],
)
def test_unreplayable_plans_raise(plan: str, match: str) -> None:
    problem, _ = load_pddl_text(SEQ, SEQ_PROBLEM)
    with pytest.raises(ValidationError, match=match):
        replay(problem, Plan.parse(plan))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"tolerance": 0}, "tolerance must be > 0"), ({"cascade": "some"}, "cascade must be")],
)
def test_bad_options_raise(kwargs: dict, match: str) -> None:
    problem, _ = load_pddl_text(SEQ, SEQ_PROBLEM)
    with pytest.raises(ValidationError, match=match):
        replay(problem, Plan.parse("0: (inc)\n"), **kwargs)


@pytest.mark.parametrize(
    ("domain", "match"),
    [
        ("(define (domain x) (:action a :parameters ( :effect))", "unbalanced parentheses"),
        ("(define (domain x) (:durative-action a :parameters () :duration (<= ?duration 2)"
         " :condition () :effect ()))", "cannot read it: .*duration"),
        ("", r"no '\(define"),
    ],
)
def test_unreadable_pddl_raises_validation_error(domain: str, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        load_pddl_text(domain, SEQ_PROBLEM)


def test_parametrised_events_are_grounded_with_static_pruning() -> None:
    domain = """
    (define (domain rooms)
     (:types room)
     (:predicates (at ?r - room) (link ?a ?b - room) (moving ?a ?b - room))
     (:functions (progress) (len ?a ?b - room))
     (:action go :parameters (?a ?b - room) :precondition (and (at ?a) (link ?a ?b))
       :effect (and (not (at ?a)) (moving ?a ?b) (assign (progress) 0)))
     (:process drive :parameters (?a ?b - room) :precondition (moving ?a ?b)
       :effect (increase (progress) (* #t 1)))
     (:event arrive :parameters (?a ?b - room)
       :precondition (and (link ?a ?b) (moving ?a ?b) (>= (progress) (len ?a ?b)))
       :effect (and (not (moving ?a ?b)) (at ?b)))
    )"""
    problem_text = """
    (define (problem r) (:domain rooms) (:objects r1 r2 r3 - room)
     (:init (at r1) (link r1 r2) (link r2 r3) (= (progress) 0) (= (len r1 r2) 2.5) (= (len r2 r3) 1))
     (:goal (at r3)) (:metric minimize (total-time)))"""
    problem, _ = load_pddl_text(domain, problem_text)
    plan = Plan.parse("0: (go r1 r2)\n2.5: (go r2 r3)\n")
    # VAL's reading: the goal is checked right after the last action, before the arrival ...
    at_last = replay(problem, plan)
    assert not at_last.valid and at_last.failure.kind == "goal" and at_last.failure.time == 2.5
    # ... with a horizon, time runs on until the arrival event reaches the goal.
    res = replay(problem, plan, horizon=10.0)
    assert res.valid, res.failure
    arrivals = [(h.time, h.name) for h in res.events_fired()]
    assert arrivals == [(2.5, "(arrive r1 r2)"), (3.5, "(arrive r2 r3)")]
    assert res.end_time == 3.5 and res.value == 3.5
    short = replay(problem, plan, horizon=3.0)
    assert not short.valid and short.failure.time == 3.0 and "(at r3)" in short.failure.reason
    early = replay(problem, Plan.parse("0: (go r1 r2)\n2.4: (go r2 r3)\n"))
    assert not early.valid and "(at r2)" in early.failure.reason


def test_total_cost_metric_is_the_sum_of_action_costs() -> None:
    domain = """
    (define (domain hops)
     (:types node)
     (:predicates (at ?n - node) (link ?a ?b - node))
     (:functions (w ?a ?b - node) (total-cost))
     (:action hop :parameters (?a ?b - node) :precondition (and (at ?a) (link ?a ?b))
       :effect (and (not (at ?a)) (at ?b) (increase (total-cost) (w ?a ?b)))))"""
    problem_text = """
    (define (problem h) (:domain hops) (:objects n1 n2 n3 - node)
     (:init (at n1) (link n1 n2) (link n2 n3) (= (w n1 n2) 1.5) (= (w n2 n3) 2.25) (= (total-cost) 0))
     (:goal (at n3)) (:metric minimize (total-cost)))"""
    problem, _ = load_pddl_text(domain, problem_text)
    res = replay(problem, Plan.parse("0: (hop n1 n2)\n1: (hop n2 n3)\n", timed=False))
    assert res.valid and res.metric == "action-costs" and res.value == pytest.approx(3.75)


def test_result_is_deterministic_and_sorted() -> None:
    problem, _ = _tank()
    plan = Plan.parse("0: (open)\n13: (drain)\n")
    a, b = replay(problem, plan).to_dict(), replay(_tank()[0], plan).to_dict()
    assert a == b
    keys = list(a["final_state"])
    assert keys == sorted(keys) and "(level)" in keys and "(rate)" not in keys  # static fluents are folded
    assert a["trajectory"][0] == {"time": 0.0, "kind": "action", "name": "(open)"}


GEN_DOMAIN = """
(define (domain gen)
 (:types node)
 (:constants n2 - node)
 (:predicates (on ?a - node) (link ?a ?b - node) (tag ?a ?b - node))
 (:functions (x) (w ?a ?b - node))
 (:process flow :parameters (?a ?b - node) :precondition (and (link ?a ?b) (on ?a))
   :effect (increase (x) (* #t (w ?a ?b))))
 (:event hop :parameters (?a ?b ?c - node)
   :precondition (and (on ?a) (link ?a ?b) (tag ?c ?c) (link ?b n2) (not (link ?b ?a)) (>= (x) (w ?a ?b)))
   :effect (and (not (on ?a)) (on ?c)))
 (:event stay :parameters (?a - node) :precondition (and (link ?a ?a) (on ?a) (>= (x) 5)) :effect (not (on ?a)))
)"""
GEN_PROBLEM = """
(define (problem gen1) (:domain gen) (:objects n1 n3 n4 - node)
 (:init (on n1) (= (x) 0) (link n1 n2) (link n2 n2) (link n3 n2) (link n2 n1) (link n4 n4) (link n4 n2)
        (tag n3 n3) (tag n4 n1) (tag n1 n1) (= (w n1 n2) 2) (= (w n3 n2) 1) (= (w n4 n2) 3))
 (:goal (on n3)))"""


def _ground(problem):
    from tmpgen.check.replay.grounding import _Model
    m = _Model(problem)
    return [[(o.name, o.pre, o.rates, o.reads, o.effects) for o in group] for group in (m.events, m.processes)]


def _gen_problems():
    from tmpgen.compiler.compiler import compile
    from tmpgen.compiler.encoding import CompileOptions
    from tmpgen.roadmap.roadmap import Roadmap
    from tmpgen.scenario.scenario import load_scenario
    golden = Path(__file__).parent / "golden"
    yield load_pddl_text(GEN_DOMAIN, GEN_PROBLEM)[0]
    for options in (CompileOptions(flavour="pddl+"), CompileOptions(flavour="pddl+", events="per-step", belief="trace")):
        sc = load_scenario(golden / "tiny_battery.yaml").with_planning(eta=0.5)
        yield compile(sc, roadmap=Roadmap.read(golden / "tiny_roadmap.json"), options=options).problem


@pytest.mark.slow
@pytest.mark.parametrize("i", range(3))
def test_static_generators_ground_what_plain_enumeration_grounds(i, monkeypatch) -> None:
    """Trying only the objects that make a static atom (``(link ?a ?b)``, ``(step_of ?f ?t ?k)``)
    true grounds the same events and processes, in the same order, as trying every object."""
    import tmpgen.check.replay.grounding as R
    problem = list(_gen_problems())[i]
    calls: list[int] = []
    enumerate_ = R._Grounder._enumerate

    def counting(self, *args):
        calls.append(1)
        return enumerate_(self, *args)

    monkeypatch.setattr(R._Grounder, "_enumerate", counting)
    fast = _ground(problem)
    n_fast = len(calls)
    monkeypatch.setattr(R._Grounder, "_generators", lambda self, params, conj: {})
    calls.clear()
    assert _ground(problem) == fast
    assert 0 < n_fast < len(calls)
    if i == 0:
        # (link n1 n2), (link n2 n1), (link n2 n2), (link n4 n4) fail (not (link ?b ?a)); tag ?c ?c: n1, n3
        assert [o[0] for o in fast[0]] == ["(hop n3 n2 n1)", "(hop n3 n2 n3)", "(hop n4 n2 n1)", "(hop n4 n2 n3)",
                                           "(stay n2)", "(stay n4)"]
        assert [o[0] for o in fast[1]] == ["(flow n1 n2)", "(flow n2 n1)", "(flow n2 n2)", "(flow n3 n2)",
                                           "(flow n4 n2)", "(flow n4 n4)"]
