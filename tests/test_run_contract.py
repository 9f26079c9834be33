"""The signal contract and the output-directory contract, with real processes (issue 13).

``tmpgen`` runs as a child process with a private TMPDIR; the tests send signals to *it* (not to
Java) and then check that no Java process whose command line names that TMPDIR survives, that no
``tmpgen-enhsp-*`` directory is left, and that the output directory holds exactly what it held
before (or one complete new set).  Skipped only when no Java can be found.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


from test_faults import snapshot  # noqa: E402 -- the helper beside this file

DATA = Path(__file__).parent / "data" / "enhsp_outputs" / "pddl"
GOLDEN = Path(__file__).resolve().parent / "golden"
PE = "-planner sat-hmrp -delta 1 -pe"


pytestmark = pytest.mark.java  # conftest skips these, saying why, when no Java can be found


def tmpgen(*args: str, tmpdir: Path, cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    return subprocess.Popen([sys.executable, "-c", "from tmpgen.cli import main; main()", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def javas(tmpdir: Path) -> list[int]:
    """Pids of live processes whose command line names ``tmpdir`` (the planner's files are there)."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = next((ln for ln in (p / "status").read_text().splitlines() if ln.startswith("State:")), "")
        except OSError:
            continue
        if str(tmpdir) in cmd and "java" in cmd and "zombie" not in state:
            out.append(int(p.name))
    return out


def wait_for(pred, seconds: float, what: str) -> None:  # type: ignore[no-untyped-def]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def endless(tmp_path: Path) -> tuple[Path, Path, Path]:
    """(work dir with domain.pddl + problem.pddl of a problem ENHSP never finishes, TMPDIR, output dir
    holding a previous run's complete set)."""
    w, tmpdir, out = tmp_path / "w", tmp_path / "tmp", tmp_path / "w" / "out"
    w.mkdir()
    tmpdir.mkdir()
    shutil.copy(DATA / "robot3.domain.pddl", w / "domain.pddl")
    shutil.copy(DATA / "robot3-endless.problem.pddl", w / "problem.pddl")
    out.mkdir()
    (out / "result.json").write_text('{"status": "solved"}\n')
    (out / "plan.pddl").write_text("0.000000: (goto_waypoint wp0 wp1)\n")
    return w, tmpdir, out


def _start_endless(w: Path, tmpdir: Path, *extra: str) -> subprocess.Popen:
    proc = tmpgen("solve", "domain.pddl", "problem.pddl", "-o", "out", "--params", PE, "--timeout", "120", *extra,
                  tmpdir=tmpdir, cwd=w)
    wait_for(lambda: javas(tmpdir) or proc.poll() is not None, 60, "ENHSP to start")
    assert proc.poll() is None, proc.communicate()
    return proc


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_signal_to_tmpgen_stops_java_and_cleans_up(endless, sig: signal.Signals) -> None:
    w, tmpdir, out = endless
    before = snapshot(out)
    proc = _start_endless(w, tmpdir)
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + sig, err
    assert err.strip() == f"Error: interrupted by {sig.name}" and "Traceback" not in err
    assert javas(tmpdir) == []
    assert list(tmpdir.iterdir()) == []  # no tmpgen-enhsp-* directory survives
    assert snapshot(out) == before  # the previous run's set, untouched


def test_timeout_command_stops_java_and_cleans_up(endless) -> None:  # type: ignore[no-untyped-def]
    """``timeout 8 tmpgen solve ...`` (coreutils: SIGTERM to tmpgen after 8 s)."""
    w, tmpdir, out = endless
    if shutil.which("timeout") is None:
        pytest.skip("coreutils timeout(1) not installed")
    before = snapshot(out)
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    r = subprocess.run(["timeout", "8", sys.executable, "-c", "from tmpgen.cli import main; main()", "solve",
                        "domain.pddl", "problem.pddl", "-o", "out", "--params", PE, "--timeout", "120"],
                       cwd=w, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 124, r.stderr
    assert "Traceback" not in r.stderr
    wait_for(lambda: not javas(tmpdir), 60, "Java to exit")
    assert list(tmpdir.iterdir()) == []
    assert snapshot(out) == before


def test_sigkill_of_tmpgen_still_stops_java(endless) -> None:  # type: ignore[no-untyped-def]
    """No handler runs on SIGKILL: the kernel (PR_SET_PDEATHSIG) and the watchdog stop Java, the
    watchdog removes the temporary directory."""
    w, tmpdir, out = endless
    before = snapshot(out)
    proc = _start_endless(w, tmpdir)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    wait_for(lambda: not javas(tmpdir), 60, "Java to die with tmpgen")
    wait_for(lambda: not list(tmpdir.iterdir()), 60, "the watchdog to remove the temporary directory")
    assert snapshot(out) == before


def _refused_while_held(endless, *second_args: str, timeout: float = 60) -> None:  # type: ignore[no-untyped-def]
    """A real ``tmpgen solve`` runs into out; ``tmpgen *second_args``, another real process, is
    refused at once with the one-line message, and out is left as it was."""
    w, tmpdir, out = endless
    before = snapshot(out)
    first = _start_endless(w, tmpdir)
    try:
        second = tmpgen(*second_args, tmpdir=tmpdir, cwd=w)
        _, err = second.communicate(timeout=timeout)
        assert second.returncode == 1, err
        assert err.strip() == ("Error: out: another tmpgen run is writing into this directory (wait for it, "
                               "or choose another -o)")
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=30)
    assert snapshot(out) == before


def test_concurrent_run_into_one_directory_is_refused(endless) -> None:  # type: ignore[no-untyped-def]
    _refused_while_held(endless, "solve", "domain.pddl", "problem.pddl", "-o", "out", "--params", PE,
                        "--timeout", "5")
    _, tmpdir, _ = endless
    assert javas(tmpdir) == [] and list(tmpdir.iterdir()) == []


@pytest.mark.parametrize("reader", [("simulate", "out", "--runs", "5"), ("plot", "out"),
                                    ("simulate", "out", "--runs", "5", "-o", "elsewhere")],
                         ids=["simulate", "plot", "simulate-o"])
def test_a_reader_is_refused_while_a_solve_holds_the_directory(endless, reader) -> None:  # type: ignore[no-untyped-def]
    """``tmpgen solve`` runs (a real process) into out: ``simulate out`` / ``plot out``, another real
    process, is refused at once instead of reading the plan the solve is about to replace; nothing
    is written anywhere."""
    _refused_while_held(endless, *reader, timeout=120)
    assert not (endless[0] / "elsewhere").exists()


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from tmpgen.cli import main; main()", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("flavour", ["pddl+", "numeric"])  # numeric: the guided loop keeps the 50 ms ceiling too
def test_second_failing_solve_leaves_no_stale_plan(tmp_path: Path, flavour: str) -> None:
    """Solve into D (a plan), then solve D again and time out: the old plan.pddl and enhsp.log go
    with the old result, so ``tmpgen validate D`` cannot call a stale plan VALID."""
    (tmp_path / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    assert _run("build", "tiny.yaml", "--flavour", flavour, "--no-chance", "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                "-o", "D", cwd=tmp_path).returncode == 0
    first = _run("solve", "D", cwd=tmp_path)
    assert first.returncode in (0, 4), first.stderr + first.stdout
    assert (tmp_path / "D" / "plan.pddl").exists() and (tmp_path / "D" / "enhsp.log").exists()
    v = _run("validate", "D", cwd=tmp_path)
    assert v.returncode in (0, 4)
    (tmp_path / "D" / "plan.png").write_text("an old plot\n")

    # Java cannot even start in 50 ms; without the pre-checks tmpgen holds no plan of its own to return
    second = _run("solve", "D", "--timeout", "0.05", "--no-precheck", cwd=tmp_path)
    assert second.returncode == 3, second.stderr + second.stdout
    files = sorted(p.name for p in (tmp_path / "D").iterdir())
    assert files == ["domain.pddl", "names.json", "problem.pddl", "result.json", "roadmap.json"], files
    assert json.loads((tmp_path / "D" / "result.json").read_text())["status"] == "timeout"
    v = _run("validate", "D", cwd=tmp_path)
    assert v.returncode == 1 and "VALID" not in v.stdout, v.stdout + v.stderr
    assert v.stderr.count("\n") == 1 and "plan.pddl" in v.stderr


def test_solve_from_a_scenario_replaces_the_build_and_results_as_one_set(tmp_path: Path) -> None:
    """A failed solve from a scenario (bad option after a good run) leaves the good run whole; a
    successful one replaces build and results together."""
    (tmp_path / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    assert _run("build", "tiny.yaml", "--no-chance", "--roadmap", str(GOLDEN / "tiny_roadmap.json"), "-o", "D",
                cwd=tmp_path).returncode == 0
    assert _run("solve", "D", cwd=tmp_path).returncode in (0, 4)
    before = snapshot(tmp_path / "D")
    bad = _run("solve", "tiny.yaml", "-o", "D", "--delta", "-2", cwd=tmp_path)
    assert bad.returncode == 1 and bad.stderr.count("\n") == 1 and "planning.delta: must be > 0" in bad.stderr
    assert snapshot(tmp_path / "D") == before
    assert not list((tmp_path / "D").glob(".*.tmp"))


def test_edited_problem_is_flagged(tmp_path: Path) -> None:
    """An edited problem.pddl runs as given, and the result says the files no longer match."""
    (tmp_path / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    assert _run("build", "tiny.yaml", "--no-chance", "--roadmap", str(GOLDEN / "tiny_roadmap.json"), "-o", "D",
                cwd=tmp_path).returncode == 0
    prob = tmp_path / "D" / "problem.pddl"
    time.sleep(1.1)
    prob.write_text(prob.read_text().replace("(robot_at s)", "(robot_at g)", 1))
    r = _run("solve", "D", "--no-validate", cwd=tmp_path)
    data = json.loads((tmp_path / "D" / "result.json").read_text())
    assert "do not match their build" in data["message"] and "problem.pddl was edited after the build" in data["message"]
    assert "do not match their build" in r.stdout


def test_edited_scenario_is_named(tmp_path: Path) -> None:
    (tmp_path / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    assert _run("build", "tiny.yaml", "--no-chance", "--roadmap", str(GOLDEN / "tiny_roadmap.json"), "-o", "D",
                cwd=tmp_path).returncode == 0
    time.sleep(1.1)
    (tmp_path / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text().replace("range: 2.0", "range: 2.5"))
    r = _run("solve", "D", "--no-validate", cwd=tmp_path)
    data = json.loads((tmp_path / "D" / "result.json").read_text())
    assert "tiny.yaml was modified after this build: rebuild it" in data["message"], data["message"]
    assert r.returncode in (0, 2, 3, 4)


def test_build_dir_usable_from_elsewhere(tmp_path: Path) -> None:
    """``cd cases; tmpgen build tiny.yaml -o D; cd /; tmpgen validate cases/D``: the scenario path is absolute."""
    cases = tmp_path / "cases"
    cases.mkdir()
    (cases / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    assert _run("solve", "tiny.yaml", "--no-chance", "-o", "D", cwd=cases).returncode in (0, 4)
    names = json.loads((cases / "D" / "names.json").read_text())
    assert names["scenario"]["path"] == str(cases / "tiny.yaml")
    v = _run("validate", str(cases / "D"), cwd=Path("/"))
    assert v.returncode in (0, 4), v.stderr


def test_planner_flood_is_not_copied(tmp_path: Path) -> None:
    """A planner printing a 300 MB line: the terminal and result.json get a short excerpt."""
    from tmpgen.planners.enhsp_output import interpret
    from tmpgen.planners.runner import run_planner

    script = tmp_path / "flood.py"
    script.write_text("import sys\nsys.stdout.write('x' * 300_000_000)\nsys.stdout.flush()\nsys.exit(3)\n")
    run = run_planner([sys.executable, str(script)], timeout=120)
    assert not run.timed_out and run.retval == 3
    assert len(run.stdout) <= 64 * 1024 * 1024 + 200 and "tmpgen dropped" in run.stdout
    interp = interpret(run.stdout, run.stderr, run.retval)
    assert len(interp.message) < 1000, interp.message[:200]


def test_exited_planner_with_a_grandchild_holding_stdout_is_not_a_timeout(tmp_path: Path) -> None:
    from tmpgen.planners.runner import run_planner

    cmd = ["/bin/sh", "-c", "echo 'Problem Solved'; (sleep 30 &); exit 0"]
    t0 = time.monotonic()
    run = run_planner(cmd, timeout=20)
    assert not run.timed_out and run.retval == 0 and "Problem Solved" in run.stdout
    assert time.monotonic() - t0 < 10
