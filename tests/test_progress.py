"""Time and progress where a user sees them (issue 26, point 4): the stage times in result.json's
``times`` and in ``tmpgen solve``'s summary line, and the stage display on a terminal's stderr
(silent on a pipe and with ``--quiet``; the Python API silent by default).

No assertion on how long a stage took (that depends on the machine's load): only which stages
are there, their order, and that the total covers the parts."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

import tmpgen
from tmpgen.cli import cli
from tmpgen.cli.progress import StageDisplay, is_terminal, stage_display
from tmpgen.timing import StageTimes

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "golden" / "tiny.yaml"
#: what the stage display draws: its title, rich's spinner frames, a terminal escape
DRAWN = re.compile(r"tmpgen solve:|[\u2800-\u28ff]|\x1b\[")
#: rounding to the millisecond per stage, in result.json
TOL = 0.01


# --------------------------------------------------------------------------------------------
# StageTimes


def test_stage_times_leave_out_what_did_not_run_and_sort_the_json():
    t = StageTimes(build=1.23456, planner=2.0, validate=0.8, execute=0.5, total=4.6)
    assert t.to_json() == {"build": 1.235, "execute": 0.5, "planner": 2.0, "total": 4.6, "validate": 0.8}
    assert list(t.to_json()) == sorted(t.to_json())
    assert [k for k, _ in t.items()] == ["build", "planner", "validate", "execute", "total"]  # the order they run
    assert t.text() == "times: build 1.2 s, planner 2.0 s, validate 0.80 s (execute 0.50 s), total 4.6 s"
    assert t.parts() == pytest.approx(1.23456 + 2.0 + 0.8)  # execute is inside validate
    assert StageTimes().to_json() == {} and StageTimes().text() == ""


def test_stage_times_merge_and_add():
    a = StageTimes(prechecks=0.5, planner=1.0)
    b = StageTimes(build=2.0).merged(a).plus(prechecks=0.25, validate=1.0)
    assert b == StageTimes(build=2.0, prechecks=0.75, planner=1.0, validate=1.0)
    with pytest.raises(ValueError, match="StageTimes.planner: must be None or seconds >= 0"):
        StageTimes(planner=-1.0)


# --------------------------------------------------------------------------------------------
# the stage display


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_display_is_none_off_a_terminal_and_with_quiet():
    for stream, quiet in ((io.StringIO(), False), (_Tty(), True)):
        with stage_display(quiet=quiet, stream=stream) as display:
            assert display is None
        assert stream.getvalue() == ""
    assert not is_terminal(io.StringIO()) and is_terminal(_Tty())
    closed = io.StringIO()
    closed.close()  # isatty() raises ValueError
    assert not is_terminal(closed) and not is_terminal(object())


def test_display_draws_the_stages_on_a_terminal_and_erases_its_line():
    tty = _Tty()
    with stage_display(stream=tty, title="tmpgen solve") as display:
        assert isinstance(display, StageDisplay)
        for label in ("building", "pre-checks", "ENHSP (anytime round 3)", "validating [x]\x1b]0;t\x07"):
            display(label)
            display._progress.refresh()
    text = tty.getvalue()
    shown = [m for m in ("building", "pre-checks", "ENHSP (anytime round 3)", "validating [x]\\x1b]0;t\\x07")
             if f"tmpgen solve: \x1b[1m{m}" in text]
    assert len(shown) == 4  # each stage named, a label's control characters escaped (never sent raw)
    assert "\x1b]0;t" not in text
    assert text.endswith("\x1b[?25h\r\x1b[1A\x1b[2K")  # the cursor back, the line erased (transient)
    assert display.stages[0] == "building" and not display._progress.live.is_started
    display("after the end")  # recorded, not drawn
    assert tty.getvalue() == text


def test_display_stops_on_ctrl_c_and_on_a_gone_terminal():
    from rich.console import Console

    tty = _Tty()
    with pytest.raises(KeyboardInterrupt):
        with stage_display(stream=tty) as display:
            assert display is not None
            display("planning")
            raise KeyboardInterrupt
    assert not display._progress.live.is_started and tty.getvalue().endswith("\x1b[2K")

    class Gone(_Tty):
        def write(self, s: str) -> int:
            raise OSError(5, "Input/output error")

    with StageDisplay(Console(file=Gone(), force_terminal=True)) as gone:
        gone("building")  # never raises: the run goes on, quietly
    assert not gone._progress.live.is_started


def test_rich_forced_terminal_renders_into_a_string():
    from rich.console import Console

    buf = io.StringIO()
    with StageDisplay(Console(force_terminal=True, file=buf, width=100), title="tmpgen solve") as display:
        display("executing 200 runs")
        display._progress.refresh()
    assert "tmpgen solve: \x1b[1mexecuting 200 runs" in buf.getvalue() and "total" in buf.getvalue()


# --------------------------------------------------------------------------------------------
# the library: times upward, progress downward, silent by default


@pytest.fixture(scope="module")
def tiny():
    """The tiny scenario without the chance constraint (its edges fail k = 3): a plan the exact planner finds."""
    from tmpgen.compiler.compiler import CompileOptions

    return tmpgen.compile(tmpgen.load_scenario(TINY), options=CompileOptions(flavour="pddl+", chance=False))


def test_run_reports_its_stages_in_order_and_their_times(tiny, capsys):
    heard: list[str] = []
    done = tmpgen.run(tiny, planner="exact", progress=heard.append)
    executed = done.verdict is not None and done.verdict.execution is not None
    assert heard == ["pre-checks", "exact planner", "validating"] + (["executing 200 runs"] if executed else [])
    t = done.times
    assert t == done.result.times and t.build is None  # a Compiled: nothing built here
    assert t.prechecks is not None and t.planner is not None and t.validate is not None and t.total is not None
    assert t.densify is None and t.relax is None and (t.execute is not None) == executed
    assert t.total >= t.parts() and t.total >= t.planner
    assert done.solve_s == pytest.approx(t.prechecks + t.planner) and done.validate_s == t.validate
    bare = tmpgen.run(tiny, planner="exact", precheck=False, validate=False)
    assert [k for k, _ in bare.times.items()] == ["planner", "total"]  # the stages that did not run are absent
    assert capsys.readouterr() == ("", "")  # the API says nothing without a progress callback
    with pytest.raises(tmpgen.ArgumentError, match="run: progress: expected a function"):
        tmpgen.run(tiny, planner="exact", progress="yes")  # type: ignore[arg-type]


def test_a_proof_of_no_plan_times_the_relaxation():
    """With the chance constraint the tiny task has no plan: no validation, the relaxed confidence timed."""
    heard: list[str] = []
    done = tmpgen.run(tmpgen.compile(tmpgen.load_scenario(TINY)), planner="exact", progress=heard.append)
    assert done.status is tmpgen.Status.UNSOLVABLE
    assert heard[-1] == "relaxing the confidence" and "validating" not in heard
    t = done.times
    assert t.validate is None and t.execute is None and t.relax is not None and t.total is not None
    assert t.total >= t.parts() >= t.relax


def test_solve_alone_times_its_pre_checks_and_planner(tiny):
    from tmpgen.solve import summary

    res = tmpgen.solve(tiny, planner="exact")
    assert [k for k, _ in res.times.items()] == ["prechecks", "planner"]
    assert res.to_json()["times"] == res.times.to_json()
    assert "times:" not in summary(res) and re.search(r" in [\d.]+ s$", summary(res))  # no total: the planner's time
    with pytest.raises(tmpgen.ArgumentError, match="solve: progress: expected a function"):
        tmpgen.solve(tiny, planner="exact", progress=3)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# tmpgen solve


def _solve(tmp_path: Path, *extra: str) -> tuple[object, dict]:
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["solve", "corridor", "--poses", "14", "--planner", "exact", "-o", str(out), *extra])
    assert r.exit_code in (0, 4, 5), r.output
    return r, json.loads((out / "result.json").read_text())


@pytest.mark.slow
def test_solve_writes_the_times_and_says_them(tmp_path):
    r, data = _solve(tmp_path)
    times = data["times"]
    assert list(times) == sorted(times)
    # the default densify's check (tmpgen.arguments.DENSIFY_POSES) runs on a scenario source: a stage too
    assert {"build", "densify", "prechecks", "planner", "validate", "total"} <= set(times)
    assert all(isinstance(v, float) and v >= 0 for v in times.values())
    parts = sum(v for k, v in times.items() if k not in ("execute", "total"))
    assert times["total"] >= parts - TOL and times["total"] >= times["planner"]
    if "execute" in times:
        assert times["validate"] >= times["execute"] - TOL
    line = r.stdout.strip().splitlines()[-1]  # the summary
    m = re.search(r"times: build [\d.]+ s, densify [\d.]+ s, pre-checks [\d.]+ s, planner [\d.]+ s, validate [\d.]+ s"
                  r"( \(execute [\d.]+ s\))?, total [\d.]+ s -> ", line)
    assert m is not None, line
    assert not DRAWN.search(r.stderr) and r.stderr == ""  # stderr is no terminal here: no display


@pytest.mark.slow
def test_solve_quiet_is_accepted_and_absent_stages_are_not_named(tmp_path):
    r, data = _solve(tmp_path, "--quiet", "--no-precheck", "--no-validate")
    assert set(data["times"]) == {"build", "densify", "planner", "total"}
    assert "pre-checks" not in r.stdout and "validate " not in r.stdout and r.stderr == ""
    assert "times: build" in r.stdout and "-q, --quiet" in CliRunner().invoke(cli, ["solve", "--help"]).output


@pytest.mark.java
@pytest.mark.slow
def test_enhsp_names_its_anytime_rounds():
    heard: list[str] = []
    done = tmpgen.run("corridor", poses=14, progress=heard.append, validate=False, timeout=120)
    assert heard[:3] == ["building", "densifying", "pre-checks"]
    enhsp = [h for h in heard if h.startswith("ENHSP")]
    assert enhsp, heard
    if done.result.anytime is not None:  # the guided loop: its rounds counted from 1
        rounds = [h for h in enhsp if "round" in h]
        assert rounds == [f"ENHSP (anytime round {i})" for i in range(1, len(rounds) + 1)]
        assert len(rounds) == len(done.result.anytime["rounds"])
    assert done.times.planner is not None and done.times.total is not None
    assert done.times.total >= done.times.planner
