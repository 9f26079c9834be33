"""ENHSP output interpretation on recorded outputs (no Java needed).

The recordings are in tests/data/enhsp_outputs (``record.py`` there re-records the real ones; the
``bad-*`` and ``killed`` cases are hand-edited copies).
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from tmpgen.errors import PlannerError
from tmpgen.planners.enhsp_output import PrintedHappening, Interpretation, final_state, interpret, is_timed, transition_names
from tmpgen.compiler.params import DEFAULT_PARAMS, enhsp_params
from tmpgen.planners.status import EXIT_CODES, Status
from tmpgen.solve import SolveResult, path_of, result_files, summary

DATA = Path(__file__).parent / "data" / "enhsp_outputs"
CASES = sorted(p.stem for p in DATA.glob("*.json"))


def load(name: str) -> tuple[dict, Interpretation]:
    meta = json.loads((DATA / f"{name}.json").read_text())
    plan = DATA / f"{name}.plan"
    interp = interpret((DATA / f"{name}.stdout").read_text(), (DATA / f"{name}.stderr").read_text(), meta["retval"],
                       timed_out=meta["timed_out"], plan_file=plan.read_text() if plan.exists() else None,
                       domain_text=(DATA / "pddl" / f"{meta['domain']}.domain.pddl").read_text(),
                       timeout=meta["timeout"])
    return meta, interp


def test_catalogue_is_complete():
    expected = {json.loads((DATA / f"{c}.json").read_text())["expected"] for c in CASES}
    assert expected >= {"solved", "unsolvable", "crash", "grammar", "timeout", "memory", "killed", "bad-output"}


@pytest.mark.parametrize("name", CASES)
def test_recorded_status(name):
    meta, interp = load(name)
    assert interp.status.value == meta["expected"], interp.message
    assert interp.message
    if interp.status is not Status.SOLVED:
        assert interp.happenings == ()


@pytest.mark.parametrize("name", [c for c in CASES if json.loads((DATA / f"{c}.json").read_text())["expected"]
                                  in ("crash", "grammar")])
def test_crash_or_grammar_is_never_unsolvable(name):
    # ENHSP prints "Unsolvable Problem" next to these stack traces, and exits 0 for most of them
    meta, interp = load(name)
    assert interp.status is not Status.UNSOLVABLE
    assert interp.status.exit_code == 1


def test_crash_message_names_the_exception():
    _, interp = load("crash-extract-plan")
    assert "We can't have something different from actions or processes" in interp.message
    assert "plan extraction" in interp.message


@pytest.mark.parametrize("name, words", [
    ("grammar-exponent", "extraneous input 'e-3'"),
    ("grammar-unary-minus", "MinusUnary"),
    ("grammar-bad-predicate", "(atx ?w - waypoint ) is not valid"),
])
def test_grammar_messages(name, words):
    _, interp = load(name)
    assert words in interp.message


def test_solved_with_events_keeps_them_out_of_the_plan():
    _, interp = load("solved-pe")
    kinds = [h.kind for h in interp.happenings]
    assert kinds.count("action") == 2 and kinds.count("event") == 4 and kinds.count("wait") == 4
    plan = interp.plan()
    assert plan.to_pddl() == "0.000000: (goto_waypoint wp0 wp1)\n2.000000: (goto_waypoint wp1 wp2)\n"
    assert [(float(e.time), e.name, e.args) for e in interp.events] == [
        (1.0, "belief_update", ("wp1",)), (2.0, "belief_update", ("wp1",)),
        (3.0, "belief_update", ("wp2",)), (4.0, "belief_update", ("wp2",))]
    waits = [h for h in interp.happenings if h.kind == "wait"]
    assert [(h.time, h.until) for h in waits] == [(Fraction(i), Fraction(i + 1)) for i in range(4)]


def test_solved_stats_are_enhsps_numbers():
    _, interp = load("solved-pe")
    text = (DATA / "solved-pe.stdout").read_text()
    assert f"Expanded Nodes:{interp.stats['expanded']}" in text
    assert f"States Evaluated:{interp.stats['evaluated']}" in text
    assert interp.stats["plan_length_reported"] == 10  # counts waits and events: not the plan length
    assert len(interp.plan().steps) == 2


def test_numeric_plan_is_sequential():
    _, interp = load("solved-numeric")
    assert not interp.timed
    plan = interp.plan()
    assert not plan.timed
    assert [(s.time, s.action, s.args) for s in plan.steps] == [
        (0.0, "goto_waypoint", ("wp0", "wp1")), (1.0, "goto_waypoint", ("wp1", "wp2"))]


def test_timeout_keeps_the_progress_numbers():
    meta, interp = load("timeout")
    assert interp.stats["expanded"] > 1000 and interp.stats["progress_s"] >= 1
    assert f"{meta['timeout']:g} s" in interp.message
    assert interp.status.exit_code == 3


def test_oom_is_a_resource_limit():
    _, interp = load("oom")
    assert "out of memory" in interp.message and interp.status.exit_code == 3


@pytest.mark.parametrize("name, words", [
    ("bad-truncated", "truncated"),
    ("bad-plan-line", "not a plan line"),
    ("bad-unknown-action", "'teleport' is not an action or event"),
    ("bad-plan-file", "differ"),
    ("bad-empty", "no output"),
    ("bad-times", "decrease"),
])
def test_malformed_outputs(name, words):
    _, interp = load(name)
    assert interp.status is Status.BAD_OUTPUT
    assert words in interp.message


def test_killed_names_the_signal():
    _, interp = load("killed")
    assert "SIGKILL" in interp.message and "not by tmpgen's timeout" in interp.message


def test_exit_codes_table():
    assert {s: s.exit_code for s in Status} == dict(EXIT_CODES)
    assert (Status.SOLVED.exit_code, Status.UNSOLVABLE.exit_code, Status.TIMEOUT.exit_code,
            Status.MEMORY.exit_code, Status.INVALID.exit_code) == (0, 2, 3, 3, 4)
    assert {Status.CRASH.exit_code, Status.GRAMMAR.exit_code, Status.BAD_OUTPUT.exit_code,
            Status.KILLED.exit_code, Status.ERROR.exit_code} == {1}


def test_domain_scan():
    text = (DATA / "pddl" / "robot3.domain.pddl").read_text()
    assert transition_names(text) == {"goto_waypoint": "action", "odometry": "process", "belief_update": "event"}
    assert is_timed(text)
    assert not is_timed((DATA / "pddl" / "robot3n.domain.pddl").read_text())


@pytest.mark.parametrize("params, flavour, delta, expected", [
    (None, "pddl+", 1.0, ("-planner", "sat-hmrp", "-dap", "-pe", "-delta", "1")),
    (None, "pddl+", 0.5, ("-planner", "sat-hmrp", "-dap", "-pe", "-delta", "0.5")),
    (None, "numeric", 1.0, DEFAULT_PARAMS["numeric"]),
    ("-s gbfs -h hadd -delta 2", "pddl+", 2.0, ("-s", "gbfs", "-h", "hadd", "-delta", "2")),
    (["-planner", "sat-hmrp"], "pddl+", None, ("-planner", "sat-hmrp")),
])
def test_enhsp_params(params, flavour, delta, expected):
    assert enhsp_params(params, flavour=flavour, delta=delta) == expected


@pytest.mark.parametrize("params, match", [
    ("-planner sat-hmrp -delta 2", r"-delta 2 differs from the compile Delta 1"),
    ("-dp 1 -de 0.5", r"-de 0.5 differs from the compile Delta 1"),
    ("-delta", r"-delta needs a value"),
    ("-delta fast", r"-delta needs a number, got 'fast'"),
])
def test_enhsp_params_refused(params, match):
    with pytest.raises(PlannerError, match=match):
        enhsp_params(params, flavour="pddl+", delta=1.0)


def test_unknown_flavour_refused():
    with pytest.raises(PlannerError, match=r"no default ENHSP parameters for 'strips'"):
        enhsp_params(None, flavour="strips", delta=None)


def test_final_state_reads_the_last_state():
    npt = "(tr)=0.02 (time)=0 \n(at wp0)=true \n(tr)=0.029999999329447746 (remaining)=1.0 (togo a b)=2.0 (time)=3 \n"
    assert final_state(npt) == {"tr": 0.029999999329447746, "remaining": 1.0, "time": 3.0}
    assert final_state("") == {}
    assert final_state(npt, all_fluents=True)["togo a b"] == 2.0


def test_path_via_names():
    _, interp = load("solved-pe")
    names = {"waypoints": {"wp0": {"node": 0, "pose": [0, 0, 0], "role": "start"},
                           "wp2": {"node": 2, "pose": [4, 0, 0], "role": "goal"}}}
    path = path_of(interp.plan(), names)
    assert [p["name"] for p in path] == ["wp0", "wp1", "wp2"]
    assert path[0]["role"] == "start" and path[2]["pose"] == [4, 0, 0] and "node" not in path[1]


def test_result_json_and_plan_file():
    _, interp = load("solved-pe")
    res = SolveResult(status=Status.SOLVED, message=interp.message, planner="enhsp", params=("-planner", "sat-hmrp"),
                      plan=interp.plan(),
                      stats=interp.stats, events=interp.events, final_state={"tr": 0.04}, trace_at_goal=0.04)
    files = result_files(res)
    data = json.loads(files["result.json"])
    assert data["status"] == "solved" and data["exit_code"] == 0 and data["plan_length"] == 2
    assert data["makespan"] == 2.0 and len(data["events"]) == 4 and data["trace_at_goal"] == 0.04
    assert files["plan.pddl"] == interp.plan().to_pddl()
    bad = res.with_validation(False, ["trace 0.04 >= eta 0.03"])
    assert bad.status is Status.INVALID and bad.exit_code == 4 and "eta" in bad.message
    assert "plan.pddl" not in result_files(SolveResult(status=Status.UNSOLVABLE, message="no plan", planner="enhsp"))


def test_result_needs_a_plan_when_solved():
    with pytest.raises(PlannerError, match="status 'solved' needs a plan"):
        SolveResult(status=Status.SOLVED, message="x", planner="enhsp")


def test_happening_json():
    assert PrintedHappening(Fraction(1, 2), "wait", until=Fraction(1)).to_json() == {"time": 0.5, "kind": "wait", "until": 1.0}


def test_up_plans_become_tmpgen_plans():
    from fractions import Fraction as F

    import unified_planning.model as upm
    import unified_planning.plans as upp
    from unified_planning.shortcuts import UserType

    from tmpgen.planners.up_plan import from_up_plan

    wp = UserType("waypoint")
    go = upm.InstantaneousAction("goto_waypoint", a=wp, b=wp)
    s, g = upm.Object("S", wp), upm.Object("g", wp)
    timed = upp.TimeTriggeredPlan([(F(0), upp.ActionInstance(go, [s, g]), None),
                                   (F(5, 2), upp.ActionInstance(go, [g, s]), None)])
    plan = from_up_plan(timed, timed=True)
    assert plan.to_pddl() == "0.000000: (goto_waypoint s g)\n2.500000: (goto_waypoint g s)\n"
    seq = from_up_plan(upp.SequentialPlan([upp.ActionInstance(go, [s, g])]), timed=False)
    assert not seq.timed and seq.steps[0].args == ("s", "g")


def test_validator_failure_is_an_error_not_invalid():
    _, interp = load("solved")
    res = SolveResult(status=Status.SOLVED, message=interp.message, planner="enhsp", plan=interp.plan())
    broken = res.with_validation(False, ["cannot rebuild the compiled task"], error=True)
    assert broken.status is Status.ERROR and broken.exit_code == 1 and broken.plan is not None
    assert "the validator failed: cannot rebuild" in broken.message
    assert broken.validation["error"] is True and "[validator failed]" in summary(broken)
    skipped = res.with_validation(True, ["not a tmpgen build"], skipped=True)
    assert skipped.status is Status.SOLVED and skipped.validation["ok"] is None


@pytest.mark.parametrize("name, words", [
    ("unsolvable-aibr", "by AIBR during preprocessing"),
    ("unsolvable-search", "the heuristic is infinite in the initial state"),
    ("unsolvable", "ENHSP proved the problem unsolvable"),
])
def test_unsolvable_says_how(name, words):
    _, interp = load(name)
    assert interp.status is Status.UNSOLVABLE and words in interp.message


@pytest.mark.parametrize("flawed, tag", [(True, "[FLAWED]"), (False, "[INVALID]")])
def test_summary_tells_flawed_from_invalid(flawed, tag):
    """Both exit 4; FLAWED = valid in PDDL, a continuous-model check failed (the bench's word)."""
    _, interp = load("solved")
    res = SolveResult(status=Status.SOLVED, message=interp.message, planner="enhsp", plan=interp.plan())
    bad = res.with_validation(False, ["3-sigma position ellipse leaves the safe space"],
                              details={"ok": False, "pddl_valid": flawed, "flawed": flawed})
    assert bad.status is Status.INVALID and bad.exit_code == 4
    assert tag in summary(bad) and ("[INVALID]" in summary(bad)) == (not flawed)


def test_a_headline_is_the_first_line_and_the_whole_message_the_second() -> None:
    """issue 25, point 3: the short answer first; result.json keeps both."""
    long = "no safe plan on this roadmap (roadmap pre-check): " + "where the safe part ends; " * 20
    res = SolveResult(status=Status.UNSOLVABLE, message=long, planner="pre-check",
                      headline="no safe plan on this roadmap at k = 3: the bottleneck is at (1.00, 2.00)")
    first, second = summary(res, "OUT").split("\n")
    assert first.startswith("unsolvable: no safe plan on this roadmap at k = 3: the bottleneck") and first.endswith("-> OUT")
    assert second == f"  why: {long}"
    assert json.loads(result_files(res)["result.json"])["headline"] == res.headline
    plain = SolveResult(status=Status.UNSOLVABLE, message="short", planner="pre-check")
    assert "\n" not in summary(plain) and "headline" not in json.loads(result_files(plain)["result.json"])
