"""Issue 22, resources: the planner's processes, output, heap and plan length, through the CLI.

Fault handling is tested with fake planners: small shell scripts passed as ``--java`` (never in
the main path).  Each prints what ENHSP would (or garbage) and some start a ``setsid``
grandchild that writes its pid to a file, so the test can check that it does not survive the
run: after a normal end, a timeout, SIGINT, SIGTERM and SIGKILL of tmpgen.
"""

from __future__ import annotations

import re

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.errors import PlannerError, ValidationError
from tmpgen.limits import HEAP_BASE_MB, HEAP_PER_INPUT_BYTE, PLAN_STEPS, java_heap_mb
from tmpgen.plan import Plan, step_cap
from tmpgen.planners.enhsp_output import action_arities, interpret
from tmpgen.planners.status import Status
from tmpgen.text import printable

GOLDEN = Path(__file__).resolve().parent / "golden"
UNSOLVABLE = "printf 'Problem parsed\\nUnsolvable Problem\\n'"


def _build(root: Path, *extra: str) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    res = CliRunner().invoke(cli, ["build", str(root / "tiny.yaml"), "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                                   "-o", str(root / "D"), *extra])
    assert res.exit_code == 0, res.output
    return root / "D"


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A PDDL+ build of the tiny scenario (no chance constraint: its plans are FLAWED, one ENHSP run)."""
    return _build(tmp_path_factory.mktemp("pddlplus"), "--flavour", "pddl+", "--no-chance")


def fake_java(path: Path, body: str, pidfile: Path | None = None) -> Path:
    """A fake ``java``: a shell script running ``body``; with ``pidfile`` it first starts a
    ``setsid`` grandchild (its own session, outside the planner's group) that writes its pid."""
    lines = ["#!/bin/sh"]
    if pidfile is not None:
        lines.append(f"setsid sh -c 'echo $$ > {pidfile}.tmp; mv {pidfile}.tmp {pidfile}; exec sleep 1000' &")
        lines.append(f"while [ ! -s {pidfile} ]; do sleep 0.05; done")
    lines.append(body)
    path.write_text("\n".join(lines) + "\n")
    path.chmod(0o755)
    return path


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def gone_within(pid: int, seconds: float) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if not alive(pid):
            return True
        time.sleep(0.05)
    return not alive(pid)


def _grandchild(pidfile: Path, seconds: float = 30) -> int:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if pidfile.exists() and pidfile.read_text().strip():
            return int(pidfile.read_text())
        time.sleep(0.05)
    raise AssertionError("the fake planner's grandchild never started")


def _solve(args: list[str], cwd: Path, tmpdir: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "from tmpgen.cli import main; main()", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "TMPDIR": str(tmpdir)})


# --------------------------------------------------------------------------- setsid grandchildren


def test_setsid_grandchild_after_a_normal_end(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pidfile = tmp_path / "grandchild.pid"
    fake_java(tmp_path / "java.sh", UNSOLVABLE, pidfile)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", str(built / "domain.pddl"), str(built / "problem.pddl"), "-o", "OUT",
                                   "--java", "./java.sh"])  # a relative --java: from the current directory
    assert res.exit_code == 2, res.output
    assert res.output.startswith("unsolvable: ENHSP proved the problem unsolvable")
    assert not alive(_grandchild(pidfile))


def test_setsid_grandchild_after_a_timeout(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pidfile = tmp_path / "grandchild.pid"
    fake_java(tmp_path / "java.sh", "exec sleep 100", pidfile)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", str(built / "domain.pddl"), str(built / "problem.pddl"), "-o", "OUT",
                                   "--java", "./java.sh", "--timeout", "3"])
    # the exact pre-check's plan is the best tmpgen holds when ENHSP is stopped: it is returned and validated
    # (FLAWED, exit 4: this build has no chance constraint); the pre-checks' time comes out of the 3 s budget
    assert res.exit_code == 4, res.output
    assert re.match(r"invalid: ENHSP was stopped by the timeout of (3|2\.\d+) s .*returned the exact pre-check's plan",
                    res.output), res.output
    assert not alive(_grandchild(pidfile))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_setsid_grandchild_after_a_signal_to_tmpgen(tmp_path: Path, built: Path, sig: signal.Signals) -> None:
    pidfile = tmp_path / "grandchild.pid"
    fake_java(tmp_path / "java.sh", "exec sleep 100", pidfile)
    tmp = tmp_path / "tmp"  # tmpgen's TMPDIR: its own, so that other runs' directories do not count
    tmp.mkdir()
    proc = _solve(["solve", str(built / "domain.pddl"), str(built / "problem.pddl"), "-o", "OUT", "--java",
                   "./java.sh", "--timeout", "120"], tmp_path, tmp)
    try:
        pid = _grandchild(pidfile, 60)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 128 + sig, err
        assert err.strip() == f"Error: interrupted by {signal.Signals(sig).name}", err
    # SIGKILL: the keeper sees tmpgen's pipe close and cleans up on its own
    assert gone_within(pid, 20), f"the setsid grandchild {pid} survived {signal.Signals(sig).name}"
    end = time.monotonic() + 20
    while any(tmp.iterdir()) and time.monotonic() < end:
        time.sleep(0.1)
    assert not any(tmp.iterdir()), "temporary directories left behind"
    out = tmp_path / "OUT"  # nothing published (after SIGKILL the directory tmpgen created may stay, empty)
    assert not out.exists() or (sig == signal.SIGKILL and not any(out.iterdir()))


# --------------------------------------------------------------------------- planner output


def test_terminal_escapes_from_a_planner_are_escaped(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake_java(tmp_path / "java.sh", "printf 'Some Syntax Error \\033[31mRED\\033]0;title\\007 \\000nul \\342\\200\\256bidi\\n'; "
                                    "exit 255")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", str(built / "domain.pddl"), str(built / "problem.pddl"), "-o", "OUT",
                                   "--java", "./java.sh"])
    assert res.exit_code == 1, res.output
    assert res.output.isprintable() or all(c.isprintable() or c == "\n" for c in res.output), repr(res.output)
    assert "\x1b" not in res.output and "\x00" not in res.output and "\x07" not in res.output
    assert r"\x1b[31mRED\x1b]0;title\x07 \x00nul \u202ebidi" in res.output, res.output
    message = json.loads((tmp_path / "OUT" / "result.json").read_text())["message"]
    assert message.isprintable() and r"\x1b[31m" in message


def test_error_line_is_escaped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", "./bad\x1b]0;x\x07.yaml"])
    assert res.exit_code == 1
    line = res.stderr.strip()
    assert line.startswith("Error: ") and "\x1b" not in line and "\x07" not in line and r"\x1b]0;x\x07" in line


def test_printable() -> None:
    assert printable("a\x1b[2Jb\x00\x7f\x9b\u202e\u200b\tc") == r"a\x1b[2Jb\x00\x7f\x9b\u202e\u200b\x09c"
    assert printable("é ü ✓ 日本") == "é ü ✓ 日本"
    assert printable("a\nb") == r"a\x0ab" and printable("a\nb", newlines=True) == "a\nb"
    assert printable("x" * 50, 10) == "x" * 10 + "..."


def test_wrong_arity_on_the_lifted_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the numeric flavour with the chance constraint, --lifted: the chance rows' loop read the
    # plan's goto steps as (from, to) pairs and raised a bare ValueError on three arguments
    d = _build(tmp_path / "numeric", "--flavour", "numeric")
    fake_java(tmp_path / "java.sh", "printf 'Problem parsed\\nProblem Solved\\nFound Plan:\\n"
                                    "0.0: (goto_waypoint s wp1 wp2)\\n\\nPlan-Length: 1\\n'")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", str(d), "--lifted", "--no-precheck", "-o", "OUT", "--java", "./java.sh"])
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert res.output.startswith("bad-output: cannot read ENHSP's plan: action goto_waypoint takes 2 arguments in the "
                                 "domain, the plan gives it 3: '0.0: (goto_waypoint s wp1 wp2)'"), res.output
    assert len(res.output.splitlines()) == 1


def test_action_arities() -> None:
    dom = "(define (domain d) (:action a :parameters (?x - t ?y - t)) (:action B :parameters ()) (:action c :effect ()))"
    assert action_arities(dom) == {"a": 2, "b": 0, "c": 0}
    out = "Problem parsed\nProblem Solved\nFound Plan:\n0.0: (a x)\n\nPlan-Length: 1\n"
    interp = interpret(out, domain_text=dom)
    assert interp.status is Status.BAD_OUTPUT and "action a takes 2 arguments in the domain, the plan gives it 1" \
        in interp.message


# --------------------------------------------------------------------------- the Java heap


def test_default_heap_from_the_task_size(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    args = tmp_path / "args.txt"
    fake_java(tmp_path / "java.sh", f'printf "%s\\n" "$@" > {args}; {UNSOLVABLE}')
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", str(built / "domain.pddl"), str(built / "problem.pddl"), "-o", "OUT",
                                   "--java", "./java.sh"])
    assert res.exit_code == 2, res.output
    size = (built / "domain.pddl").stat().st_size + (built / "problem.pddl").stat().st_size
    assert f"-Xmx{java_heap_mb(size)}m" in args.read_text().split("\n")
    res = CliRunner().invoke(cli, ["solve", str(built / "domain.pddl"), str(built / "problem.pddl"), "-o", "OUT",
                                   "--java", "./java.sh", "--memory-mb", "9000"])
    assert res.exit_code == 2, res.output
    assert "-Xmx9000m" in args.read_text().split("\n")  # --memory-mb raises it above the default


def test_heap_formula() -> None:
    gib = 1 << 30
    assert java_heap_mb(0, 16 * gib) == HEAP_BASE_MB
    assert java_heap_mb(338_000, 16 * gib) == HEAP_BASE_MB + 338_000 * HEAP_PER_INPUT_BYTE // (1 << 20)
    assert java_heap_mb(10**9, 16 * gib) == 4096  # a quarter of the memory
    assert java_heap_mb(10**9, gib // 2) == HEAP_BASE_MB  # never below the base


def test_out_of_memory_is_the_memory_status(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # what the JVM prints with -XX:+ExitOnOutOfMemoryError (a real one: test_solve.test_out_of_memory)
    fake_java(tmp_path / "java.sh", "echo 'Terminating due to java.lang.OutOfMemoryError: Java heap space' >&2; exit 3")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", str(built / "domain.pddl"), str(built / "problem.pddl"), "-o", "OUT",
                                   "--java", "./java.sh", "--memory-mb", "64"])
    assert res.exit_code == 3, res.output
    assert res.output.startswith("memory: ENHSP ran out of memory (java.lang.OutOfMemoryError); Java heap limit "
                                 "-Xmx64m (the default grows with the task's size; raise it with --memory-mb)")


# --------------------------------------------------------------------------- plan length


def test_plan_cap_before_parsing(tmp_path: Path) -> None:
    p = tmp_path / "p.pddl"
    p.write_bytes(b"garbage that would not parse\n" * (PLAN_STEPS + 1))
    t0 = time.process_time()
    with pytest.raises(ValidationError, match=rf"p\.pddl: the plan has {PLAN_STEPS + 1} steps, more than the limit of "
                                              rf"{PLAN_STEPS}$"):
        Plan.read(p)
    assert time.process_time() - t0 < 5.0  # CPU seconds, not wall: counted, not parsed
    p.write_text("; a comment\n\n0.0: (goto_waypoint s wp1)\n1.0: (goto_waypoint wp1 wp2)\n")
    assert len(Plan.read(p, max_steps=2).steps) == 2  # comments and blank lines are not steps
    with pytest.raises(ValidationError, match=r"2 steps, more than this task's limit of 1$"):
        Plan.read(p, max_steps=1)
    assert step_cap(20) == 21 and step_cap(None) == PLAN_STEPS and step_cap(10**9) == PLAN_STEPS


def test_printed_plan_cap() -> None:
    out = "Problem Solved\nFound Plan:\n" + "0.0: (a)\n" * (4 * PLAN_STEPS + 1) + "Plan-Length: 1\n"
    interp = interpret(out, domain_text="(define (domain d) (:action a))")
    assert interp.status is Status.BAD_OUTPUT and "more than" in interp.message


def test_find_java_resolves_a_relative_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from tmpgen.planners.runner import find_java

    fake_java(tmp_path / "java.sh", "exit 0")
    monkeypatch.chdir(tmp_path)
    assert find_java("./java.sh") == str(tmp_path / "java.sh")
    assert find_java("sh") == os.path.abspath(str(__import__("shutil").which("sh")))
    with pytest.raises(PlannerError, match=r"not an executable file \(no such file\)"):
        find_java("./nope")
