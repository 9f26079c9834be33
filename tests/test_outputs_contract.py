"""The output-set contract for every command that writes (issue 22, outputs): ``plot`` of a build
without a plan, ``sample`` into a build, one roadmap per directory, all-or-nothing publish, a
missing ``-o`` refused before any work, ``bench --smoke`` never replacing the committed table,
and (with Java) a solve from a build's raw files carrying its names.json, no plan.pddl after an
error, ``simulate`` holding the directory it reads.  Real files, real processes."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli

GOLDEN = Path(__file__).resolve().parent / "golden"
TINY = (GOLDEN / "tiny.yaml").read_text()


def _build(w: Path, name: str = "D", *extra: str) -> Path:
    (w / "tiny.yaml").write_text(TINY)
    res = CliRunner().invoke(cli, ["build", str(w / "tiny.yaml"), "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                                   "-o", str(w / name), "--no-chance", *extra])
    assert res.exit_code == 0, res.output
    return w / name


def _tmpgen(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from tmpgen.cli import main; main()", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def _names(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file())


# --------------------------------------------------------------------------- without Java


def test_plot_of_a_build_without_a_plan_draws_the_map(tmp_path: Path) -> None:
    """Built, not solved: plan.png/.svg show the map, roadmap, start and goal; a note says why;
    exit 0; the trace plots of an earlier plan go (they would describe another plan)."""
    d = _build(tmp_path)
    (d / "trace.png").write_bytes(b"an old plan's trace\n")
    res = CliRunner().invoke(cli, ["plot", str(d)])
    assert res.exit_code == 0, res.output
    assert res.output.splitlines()[0] == f"note: no plan (solve first: tmpgen solve {d}); drew the map, the roadmap, " \
                                         "start and goal"
    assert (d / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (d / "plan.svg").stat().st_size > 1000
    assert not (d / "trace.png").exists()
    # the solver's reason when it ran and found none
    (d / "result.json").write_text(json.dumps({"status": "unsolvable", "message": "no plan exists"}))
    res = CliRunner().invoke(cli, ["plot", str(d), "-o", str(tmp_path / "P")])
    assert res.exit_code == 0, res.output
    assert "result.json says unsolvable: no plan exists" in res.output.splitlines()[0]
    assert _names(tmp_path / "P") == ["plan.png", "plan.svg"]


def test_sample_into_a_build_replaces_the_whole_set(tmp_path: Path) -> None:
    """One roadmap per directory: the build, its plan, results and plots came from the old roadmap."""
    d = _build(tmp_path)
    for stale in ("plan.pddl", "result.json", "enhsp.log", "plan.png", "simulate.json"):
        (d / stale).write_text("made from the old roadmap\n")
    (d / "notes.txt").write_text("mine\n")
    res = CliRunner().invoke(cli, ["sample", str(tmp_path / "tiny.yaml"), "-o", str(d), "--poses", "5"])
    assert res.exit_code == 0, res.output
    assert _names(d) == ["notes.txt", "roadmap.json", "roadmap.png"]
    assert "removed domain.pddl, problem.pddl, names.json" in res.output
    v = CliRunner().invoke(cli, ["validate", str(d)])
    assert v.exit_code == 1 and "VALID" not in v.stdout


def test_a_build_keeps_the_sample_picture_only_of_its_own_roadmap(tmp_path: Path) -> None:
    (tmp_path / "tiny.yaml").write_text(TINY)
    d = tmp_path / "S"
    assert CliRunner().invoke(cli, ["sample", str(tmp_path / "tiny.yaml"), "-o", str(d), "--poses", "6"]).exit_code == 0
    same = CliRunner().invoke(cli, ["build", str(tmp_path / "tiny.yaml"), "--roadmap", str(d / "roadmap.json"),
                                    "-o", str(d)])
    assert same.exit_code == 0, same.output
    assert (d / "roadmap.png").is_file()  # the picture of this build's roadmap
    other = CliRunner().invoke(cli, ["build", str(tmp_path / "tiny.yaml"), "--poses", "7", "-o", str(d)])
    assert other.exit_code == 0, other.output
    assert _names(d) == ["domain.pddl", "names.json", "problem.pddl", "roadmap.json"]


def test_a_roadmap_json_that_is_not_the_builds_is_refused(tmp_path: Path) -> None:
    """validate reads names.json's roadmap, plot and simulate read the same one, and each refuses
    a roadmap.json beside it that differs (the directory has one roadmap, or none)."""
    d = _build(tmp_path)
    other = json.loads((GOLDEN / "tiny_roadmap.json").read_text())
    other["nodes"][1]["theta"] = 0.5  # another roadmap of the same scenario
    (d / "roadmap.json").write_text(json.dumps(other))
    (d / "plan.pddl").write_text("0.000: (goto_waypoint s wp1) [1.5]\n")
    for args in (["plot", str(d)], ["simulate", str(d), "--runs", "5"], ["validate", str(d)]):
        res = CliRunner().invoke(cli, args)
        assert res.exit_code == 1, (args, res.output)
        assert "roadmap.json: not the roadmap this build was compiled from" in res.stderr, (args, res.stderr)


def test_a_failed_rename_puts_the_old_set_back(tmp_path: Path) -> None:
    """The renames of a set fail half way (a real OS error: the last target is a non-empty
    directory, past publish's own check): the file already replaced and the stale file already
    removed come back, nothing of the new set stays, no backup or temporary file is left."""
    from tmpgen.fileio import _commit

    d = tmp_path / "d"
    d.mkdir()
    (d / "result.json").write_text("old result\n")
    (d / "plot.png").write_text("old plot\n")
    (d / "plan.pddl").mkdir()
    (d / "plan.pddl" / "x").write_text("in the way\n")
    new_result, new_plan = d / ".result.json.1.tmp", d / ".plan.pddl.1.tmp"
    new_result.write_text("new result\n")
    new_plan.write_text("new plan\n")
    with pytest.raises(OSError):
        _commit([d / "plot.png"], [(new_result, d / "result.json"), (new_plan, d / "plan.pddl")])
    assert (d / "result.json").read_text() == "old result\n" and (d / "plot.png").read_text() == "old plot\n"
    assert sorted(p.name for p in d.iterdir()) == [".plan.pddl.1.tmp", "plan.pddl", "plot.png", "result.json"]


def test_a_missing_output_is_refused_before_any_work(tmp_path: Path) -> None:
    """``tmpgen solve SCENARIO`` without -o: refused before the planner stack (unified-planning,
    seconds to import) is even loaded."""
    (tmp_path / "tiny.yaml").write_text(TINY)
    code = ("import sys\nfrom click.testing import CliRunner\nfrom tmpgen.cli import cli\n"
            "r = CliRunner().invoke(cli, ['solve', 'tiny.yaml'])\n"
            "print(r.exit_code, 'unified_planning' in sys.modules, r.stderr.strip())\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "1 False Error: tiny.yaml: a scenario needs -o DIR for the build and the results", \
        out.stdout + out.stderr


# --------------------------------------------------------------------------- with Java


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tiny built and solved (a plan, valid or flawed)."""
    w = tmp_path_factory.mktemp("solved")
    d = _build(w)
    res = CliRunner().invoke(cli, ["solve", str(d)])
    assert res.exit_code in (0, 4), res.output
    assert (d / "plan.pddl").is_file()
    return d


def _copy(solved: Path, w: Path) -> Path:
    import shutil

    (w / "tiny.yaml").write_text(TINY)
    shutil.copytree(solved, w / "D")
    names = json.loads((w / "D" / "names.json").read_text())
    names["scenario"]["path"] = str(w / "tiny.yaml")  # this copy's own scenario file
    (w / "D" / "names.json").write_text(json.dumps(names, indent=1, sort_keys=True) + "\n")
    return w / "D"


@pytest.mark.java
def test_solving_a_builds_raw_files_carries_its_names_json(solved: Path, tmp_path: Path) -> None:
    """``tmpgen solve D/domain.pddl D/problem.pddl -o OUT`` (the files byte for byte D's): OUT
    gets D's build beside the results, so plot, validate and simulate read OUT alone."""
    res = CliRunner().invoke(cli, ["solve", str(solved / "domain.pddl"), str(solved / "problem.pddl"),
                                   "-o", str(tmp_path / "OUT")])
    assert res.exit_code in (0, 4), res.output
    out = tmp_path / "OUT"
    assert {"domain.pddl", "problem.pddl", "names.json", "roadmap.json", "plan.pddl", "result.json"} <= set(_names(out))
    for f in ("domain.pddl", "problem.pddl"):
        assert (out / f).read_bytes() == (solved / f).read_bytes()
    assert json.loads((out / "names.json").read_text()) == json.loads((solved / "names.json").read_text())
    assert "not validated" not in (out / "result.json").read_text()  # validated against the build
    p = CliRunner().invoke(cli, ["plot", str(out)])
    assert p.exit_code == 0, p.output
    assert {"plan.png", "trace.png"} <= set(_names(out))


@pytest.mark.java
def test_a_run_that_ends_in_an_error_publishes_no_plan(solved: Path, tmp_path: Path) -> None:
    """The scenario file is gone: ENHSP runs the files as given and finds a plan, the validator
    cannot rebuild the task (status error): result.json says so, no plan.pddl is published."""
    d = _copy(solved, tmp_path)
    (tmp_path / "tiny.yaml").unlink()
    res = CliRunner().invoke(cli, ["solve", str(d)])
    assert res.exit_code == 1, res.output
    data = json.loads((d / "result.json").read_text())
    assert data["status"] == "error" and data["validation"]["error"] is True, data
    assert data["plan"], data  # the planner's steps are on record
    assert not (d / "plan.pddl").exists()


def _locked(d: Path) -> bool:
    """Does another process hold a lock on ``d`` (an exclusive probe fails)?"""
    fd = os.open(d, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


@pytest.mark.java
def test_simulate_holds_the_directory_and_records_its_plan(solved: Path, tmp_path: Path) -> None:
    """A running ``tmpgen simulate D`` (a real process) holds D: a solve into D is refused until the
    simulation is published, and simulate.json names the plan it executed (its SHA-256)."""
    from tmpgen.errors import OutputError
    from tmpgen.fileio import output_directory

    d = _copy(solved, tmp_path)
    proc = subprocess.Popen([sys.executable, "-c", "from tmpgen.cli import main; main()", "simulate", str(d),
                             "--runs", "50000", "--no-plot"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # not the checkout's root: it would import the source tree, not the install
    try:
        end = time.monotonic() + 120
        while not _locked(d) and proc.poll() is None and time.monotonic() < end:
            time.sleep(0.01)
        assert proc.poll() is None, proc.communicate()
        with pytest.raises(OutputError, match="another tmpgen run is writing into this directory"):
            with output_directory(d):  # what tmpgen solve D does first
                pass
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    data = json.loads((d / "simulate.json").read_text())
    assert data["plan_sha256"] == hashlib.sha256((d / "plan.pddl").read_bytes()).hexdigest()
    assert not _locked(d)


@pytest.mark.java
def test_bench_smoke_never_replaces_the_committed_table(tmp_path: Path) -> None:
    """``tmpgen bench --smoke`` without -o: the row goes to stdout, docs/results.md stays."""
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text("# the committed table\n" + "| row |\n" * 300)
    before = (docs / "results.md").read_bytes()
    r = _tmpgen("bench", "--smoke", "--no-exact", "--timeout", "20", "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (docs / "results.md").read_bytes() == before
    assert "| 2 | 1 |" in r.stdout and "## Floors" in r.stdout
    assert r.stderr.strip().startswith("stdout: 1 runs") and "give -o FILE" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["docs"]
