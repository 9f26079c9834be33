"""tmpgen sweep's faults (issue 22): stop signals on a real LocalCluster, a --scheduler that is not
Dask's, cells keyed by the scenario's content, grid paths relative to the sweep file."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.scale.cluster import ClusterError, check_scheduler
from tmpgen.scenario.scenario import bundled_scenarios
from tmpgen.scale.sweep import SweepError, load_sweep, read_cells, run_sweep

GOLDEN = Path(__file__).resolve().parent / "golden"
TINY = (GOLDEN / "tiny.yaml").read_text()

# --------------------------------------------------------------------------- stop signals


#: Five cells on a real LocalCluster of two worker processes: seed 1 is refused by the roadmap
#: pre-check within seconds (a finished cell), the others keep ENHSP busy up to the timeout; at
#: most two run at a time, so when the signal comes two cells are running and two wait.
STOP_GRID = """\
runs: 5
timeout: 40
grid:
  scenario: sub/tiny.yaml
  poses: 15
  seed: [1, 0, 2, 3, 4]
  planner: enhsp
"""


def _marked(mark: str) -> list[int]:
    """The processes whose environment holds ``mark`` (the sweep, its workers, their planners)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if mark.encode() in (d / "environ").read_bytes():
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


def _cells_running(tmp: Path) -> set[str]:
    """The build directories of the cells running now (below the sweep's own temp directory)."""
    return {p.name for p in tmp.glob("tmpgen-sweep-*/tmpgen-sweep-*")}


def _wait(pred, seconds: float, what: str):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(0.05)
    raise AssertionError(f"waited {seconds} s for {what}")


@pytest.mark.slow
@pytest.mark.java
@pytest.mark.parametrize("sig, group", [(signal.SIGINT, True), (signal.SIGTERM, False), (signal.SIGHUP, False)],
                         ids=["SIGINT-to-the-group", "SIGTERM", "SIGHUP"])
def test_stop_signal_on_a_local_cluster(tmp_path: Path, sig: signal.Signals, group: bool) -> None:
    """A real ``tmpgen sweep --workers 2`` stopped while a cell runs in a worker (SIGINT to the whole
    process group, as a terminal's Ctrl-C; SIGTERM, SIGHUP to the process, as kill does): exit
    128 + n, one ``Error:`` line naming the kept cells' real folder, no traceback; no cell started
    after the signal; no temp directory and no process left."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "tiny.yaml").write_text(TINY)
    (tmp_path / "g.yaml").write_text(STOP_GRID)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    elsewhere = tmp_path / "cwd"  # grid paths are relative to the sweep file, not to the cwd
    elsewhere.mkdir()
    mark = f"TMPGEN_TEST_MARK={uuid.uuid4().hex}"
    env = {**os.environ, "TMPDIR": str(tmp), mark.split("=")[0]: mark.split("=")[1]}
    out = tmp_path / "out"
    # -P: the installed tmpgen, not the checkout folder
    cmd = [sys.executable, "-P", "-c", "from tmpgen.cli import main; main()", "sweep", str(tmp_path / "g.yaml"),
           "-o", str(out), "--workers", "2", "--no-plot"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=elsewhere,
                            start_new_session=True)
    try:
        _wait(lambda: list((out / "cells").glob("*.json")) and len(_cells_running(tmp)) == 2
              or proc.poll() is not None, 240, "a finished cell and two running ones")
        assert proc.poll() is None, proc.communicate()
        seen = _cells_running(tmp)  # the two running cells' build directories
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            seen |= _cells_running(tmp)
            time.sleep(0.02)
        _, err = proc.communicate(timeout=5)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert "Traceback" not in err and "Error" in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    kept = len(read_cells(out))
    assert kept >= 1 and (out / "sweep.csv").is_file()
    assert lines[0] == (f"Error: interrupted by {sig.name}: {kept} of 5 cells finished, kept in {out / 'cells'} "
                        f"(table {out / 'sweep.csv'}); rerun the same command to resume"), lines[0]
    # the folders the message names exist
    assert (out / "cells").is_dir() and list((out / "cells").glob("*.json"))
    # no waiting cell started after the signal: only the two that were running ever had a build directory
    assert len(seen) == 2, f"cells started after the signal: {seen}"
    # the planners' watchdogs clean up after the killed workers asynchronously: wait for them
    _wait(lambda: not _marked(mark), 30, "every process of the sweep to end")
    _wait(lambda: not list(tmp.iterdir()), 30, f"the temp directory to be empty: {list(tmp.iterdir())}")


# --------------------------------------------------------------------------- --scheduler on a service that is not Dask's


@pytest.fixture
def service(request: pytest.FixtureRequest) -> Iterator[str]:
    """A TCP service on 127.0.0.1 that writes ``request.param`` (bytes) to every connection and
    keeps it open until the test ends; its ``tcp://`` address."""
    payload: bytes = request.param
    srv = socket.create_server(("127.0.0.1", 0))
    srv.settimeout(0.1)
    done = threading.Event()
    conns: list[socket.socket] = []

    def serve() -> None:
        while not done.is_set():
            try:
                c, _ = srv.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conns.append(c)
            try:
                c.sendall(payload)
            except OSError:
                pass

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    finally:
        done.set()
        t.join(5)
        for c in conns:
            c.close()
        srv.close()


HTTP = b"HTTP/1.1 200 OK\r\nContent-Type: text/html\r\nContent-Length: 5\r\n\r\nhello"
GARBAGE = bytes(range(256)) * 4
SERVICES = {"http": HTTP, "garbage": GARBAGE, "zero-length": b"\0" * 16,
            "many-frames": (64).to_bytes(8, "little") + (10 ** 9).to_bytes(8, "little") + b"\0" * 56}


@pytest.mark.parametrize("service", list(SERVICES.values()), ids=list(SERVICES), indirect=True)
@pytest.mark.parametrize("command", ["sweep", "simulate"])
def test_scheduler_that_is_not_dask(tmp_path: Path, service: str, command: str) -> None:
    """``--scheduler`` on a loopback service that answers, but not with Dask's handshake: one line
    naming the address, exit 1, nothing written (Dask's client would try to allocate exabytes)."""
    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "s.yaml").write_text("runs: 0\ngrid: {scenario: tiny.yaml, planner: exact}\n")
    args = ["sweep", str(tmp_path / "s.yaml"), "-o", str(tmp_path / "out")] if command == "sweep" else \
        ["simulate", str(tmp_path / "D"), "-o", str(tmp_path / "out")]
    res = CliRunner().invoke(cli, [*args, "--scheduler", service])
    assert res.exit_code == 1, res.output
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    assert lines[0].startswith(f"Error: --scheduler {service}: not a Dask scheduler ("), lines[0]
    assert "HTTP" not in lines[0] and "hello" not in lines[0]  # what the service sent is never quoted
    assert "no handshake within" not in lines[0]  # told by what it sent, not by waiting out the timeout
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("service", [b""], ids=["silent"], indirect=True)
def test_scheduler_that_says_nothing_times_out(service: str) -> None:
    with pytest.raises(ClusterError, match=rf"^--scheduler {service}: not a Dask scheduler \(no handshake within 0\.5 s\)$"):
        check_scheduler(service, timeout=0.5)


@pytest.mark.parametrize("address, match", [
    ("localhost", r"^--scheduler: must be an address like tcp://HOST:PORT \(PORT 1-65535\), got 'localhost'$"),
    ("tcp://127.0.0.1", r"got 'tcp://127\.0\.0\.1'$"),
    ("tcp://127.0.0.1:0", r"got 'tcp://127\.0\.0\.1:0'$"),
    ("tcp://127.0.0.1:65536", r"got 'tcp://127\.0\.0\.1:65536'$"),
    ("tcp://a b:1", r"got 'tcp://a b:1'$"),
    ("tcp://127.0.0.1:9", r"^--scheduler tcp://127\.0\.0\.1:9: cannot connect: Connection refused$"),
    ("tcp://no-such-host.invalid:8786", r"^--scheduler tcp://no-such-host\.invalid:8786: cannot connect: unknown host"),
])
def test_bad_scheduler_addresses(address: str, match: str) -> None:
    with pytest.raises(ClusterError, match=match):
        check_scheduler(address, timeout=2.0)


def test_a_real_scheduler_passes_the_probe() -> None:
    """The probe reads a real Dask scheduler's handshake (TCP on 127.0.0.1), and a client connects after it."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1", scheduler_port=0,
                      dashboard_address="127.0.0.1:0") as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        assert check_scheduler(address, timeout=5.0) == address
        with Client(address, timeout=10):
            pass


# --------------------------------------------------------------------------- cells keyed by content, grid paths


QUICK = "runs: 0\ngrid: {scenario: sub/tiny.yaml, planner: exact}\n"  # tiny's 4 poses: refused by the pre-check


def _quick(tmp_path: Path, scenario: str = TINY) -> Path:
    (tmp_path / "sub").mkdir(parents=True, exist_ok=True)
    (tmp_path / "sub" / "tiny.yaml").write_text(scenario)
    (tmp_path / "s.yaml").write_text(QUICK)
    return tmp_path / "s.yaml"


def test_grid_paths_are_relative_to_the_sweep_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    f = _quick(tmp_path / "a")
    monkeypatch.chdir(tmp_path)  # not the sweep file's directory
    outcome = run_sweep(load_sweep(f), tmp_path / "out", serial=True)
    assert outcome.rows[0]["status"] == "unsolvable", outcome.rows[0]
    assert outcome.rows[0]["scenario"] == "sub/tiny.yaml"  # the table keeps the grid's value


def test_an_edited_scenario_runs_its_cells_again(tmp_path: Path) -> None:
    f = _quick(tmp_path)
    out = tmp_path / "out"
    first = run_sweep(load_sweep(f), out, serial=True)
    assert (first.reused, first.ran) == (0, 1)
    assert run_sweep(load_sweep(f), out, serial=True).reused == 1  # unchanged: reused
    # any edit of the file itself: a new cell, and the table holds the new row only
    for text in ("# a comment\n" + TINY, TINY.replace("horizon: 20", "horizon: 21")):
        (tmp_path / "sub" / "tiny.yaml").write_text(text)
        again = run_sweep(load_sweep(f), out, serial=True)
        assert (again.reused, again.ran) == (0, 1) and len(again.rows) == 1
        assert (out / "sweep.csv").read_text().count("\n") == 2
    assert len(list((out / "cells").glob("*.json"))) == 3  # the old cells' files stay, unused


def test_an_edited_base_scenario_runs_its_cells_again(tmp_path: Path) -> None:
    """A file the scenario ``extends`` counts by the values it gives."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "base.yaml").write_text(TINY)
    (tmp_path / "sub" / "tiny.yaml").write_text("extends: base.yaml\nname: child\n")
    (tmp_path / "s.yaml").write_text(QUICK)
    f, out = tmp_path / "s.yaml", tmp_path / "out"
    assert run_sweep(load_sweep(f), out, serial=True).ran == 1
    assert run_sweep(load_sweep(f), out, serial=True).reused == 1
    (tmp_path / "sub" / "base.yaml").write_text(TINY.replace("horizon: 20", "horizon: 21"))
    again = run_sweep(load_sweep(f), out, serial=True)
    assert (again.reused, again.ran) == (0, 1) and len(again.rows) == 1


def test_a_ros_map_counts_by_its_bytes(tmp_path: Path) -> None:
    from tmpgen.scale.sweep import scenario_digest

    ros = next(p for n, p in bundled_scenarios().items() if n == "ros_warehouse")
    data = ros.read_text()
    import yaml

    doc = yaml.safe_load(data)
    map_yaml = ros.parent / doc["map"]["ros_map"]
    meta = yaml.safe_load(map_yaml.read_text())
    image = map_yaml.parent / meta["image"]
    (tmp_path / doc["map"]["ros_map"]).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / doc["map"]["ros_map"]).write_text(map_yaml.read_text())
    (tmp_path / doc["map"]["ros_map"]).parent.joinpath(meta["image"]).write_bytes(image.read_bytes())
    (tmp_path / "w.yaml").write_text(data)
    before = scenario_digest(tmp_path / "w.yaml")
    moved = tmp_path / "elsewhere"
    shutil.copytree(tmp_path, moved, ignore=shutil.ignore_patterns("elsewhere"))
    assert scenario_digest(moved / "w.yaml") == before  # where the files are does not count
    img = (tmp_path / doc["map"]["ros_map"]).parent / meta["image"]
    raw = bytearray(img.read_bytes())
    raw[-1] ^= 1  # one pixel's value
    img.write_bytes(bytes(raw))
    assert scenario_digest(tmp_path / "w.yaml") != before


def test_an_error_row_is_run_again_on_resume(tmp_path: Path) -> None:
    f = _quick(tmp_path, TINY.replace("radius: 0.2", "radius: -1"))
    out = tmp_path / "out"
    first = run_sweep(load_sweep(f), out, serial=True)
    assert first.rows[0]["status"] == "error" and "robot.radius" in first.rows[0]["message"]
    again = run_sweep(load_sweep(f), out, serial=True)
    assert (again.reused, again.ran) == (0, 1)  # an error is no verdict: tried again
    (tmp_path / "sub" / "tiny.yaml").write_text(TINY)  # fixed: a verdict row, kept from then on
    fixed = run_sweep(load_sweep(f), out, serial=True)
    assert fixed.rows[0]["status"] == "unsolvable" and fixed.ran == 1
    assert (run_sweep(load_sweep(f), out, serial=True).reused, 1) == (1, 1)


def test_a_stop_before_the_first_cell_starts_nothing_and_writes_nothing(tmp_path: Path) -> None:
    stop = threading.Event()
    stop.set()
    outcome = run_sweep(load_sweep(_quick(tmp_path)), tmp_path / "out", serial=True, stop=stop)
    assert outcome.stopped and (outcome.ran, outcome.rows, outcome.table) == (0, (), None)
    assert not (tmp_path / "out").exists()


def test_the_stop_message_names_only_folders_that_exist(tmp_path: Path) -> None:
    from tmpgen.cli.sweep import stopped_message

    line = stopped_message(signal.SIGTERM, 0, 4, tmp_path / "out")
    assert line == ("interrupted by SIGTERM before any cell finished: nothing kept; rerun the same command to "
                    "start again") and str(tmp_path) not in line
    assert f"kept in {tmp_path / 'out' / 'cells'} " in stopped_message(signal.SIGHUP, 2, 4, tmp_path / "out")


# --------------------------------------------------------------------------- the figure's x labels


def test_x_labels_show_what_varies() -> None:
    from tmpgen.scale.sweep import cell_labels

    rows = [{"scenario": "benchmarks/scenarios/corridor.yaml", "delta": d, "dfactor": 1.0, "poses": 40, "seed": s,
             "planner": p, "flavour": "numeric", "belief": None}
            for d in (0.5, 1.0) for s in (0, 1) for p in ("exact", "enhsp")]
    labels, constant = cell_labels(rows)
    assert labels[:3] == ["\u03940.5 s0 exact", "\u03940.5 s0 ENHSP", "\u03940.5 s1 exact"]
    assert len(set(labels)) == len(rows)
    assert constant == "scenario corridor, dfactor 1.0, poses 40, flavour numeric"


def test_sweep_figure_labels_fit(tmp_path: Path) -> None:
    """200 cells: at most 80 x labels, none overlapping its neighbour (their boxes in the rendered figure)."""
    from tmpgen.scale.sweep import sweep_figure

    rows = [{"scenario": "corridor", "delta": 0.5, "seed": s, "planner": "exact", "sim_collision_rate": 0.01,
             "sim_collision_rate_lo": 0.0, "sim_collision_rate_hi": 0.02, "solve_s": 1.0, "cell_s": 2.0}
            for s in range(200)]
    fig = sweep_figure(rows, title="t")
    fig.canvas.draw()
    ticks = [t for t in fig.axes[1].get_xticklabels() if t.get_text()]
    assert 2 <= len(ticks) <= 80
    boxes = sorted((t.get_window_extent() for t in ticks), key=lambda b: b.x0)
    assert all(a.x1 <= b.x0 + 0.5 for a, b in zip(boxes, boxes[1:]))


# --------------------------------------------------------------------------- the grid's path policy


@pytest.mark.parametrize("grid, where, reason", [
    ("/etc/passwd", "grid.scenario", r"'/etc/passwd' is an absolute path; paths must be relative and stay inside "
                                     r"the sweep file's folder"),
    ("../outside.yaml", "grid.scenario", r"'\.\./outside\.yaml' is outside the sweep file's folder; "),
    ("[sub/tiny.yaml, sub/../../outside.yaml]", r"grid.scenario\[1\]", r"'sub/\.\./\.\./outside\.yaml' is outside"),
    ("sub/link.yaml", "grid.scenario", r"'sub/link\.yaml' is outside the sweep file's folder \(through a symbolic link\)"),
])
def test_grid_paths_stay_inside_the_sweep_files_folder(tmp_path: Path, grid: str, where: str, reason: str) -> None:
    (tmp_path / "outside.yaml").write_text("SECRET: the contents of a file outside\n")
    d = tmp_path / "sweeps"
    (d / "sub").mkdir(parents=True)
    (d / "sub" / "tiny.yaml").write_text(TINY)
    os.symlink(tmp_path / "outside.yaml", d / "sub" / "link.yaml")
    (d / "s.yaml").write_text(f"runs: 0\ngrid: {{scenario: {grid}, planner: exact}}\n")
    with pytest.raises(SweepError, match=rf"^s\.yaml: {where}: {reason}") as exc:
        load_sweep(d / "s.yaml")
    assert "SECRET" not in str(exc.value)
    res = CliRunner().invoke(cli, ["sweep", str(d / "s.yaml"), "-o", str(tmp_path / "out")])
    assert res.exit_code == 1 and len(res.stderr.splitlines()) == 1, res.output
    assert res.stderr.startswith("Error: s.yaml: grid.scenario") and "SECRET" not in res.output
    assert not (tmp_path / "out").exists()


def test_a_bundled_name_and_a_folder_inside_are_allowed(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "tiny.yaml").write_text(TINY)
    (tmp_path / "s.yaml").write_text("grid: {scenario: [corridor, sub/tiny.yaml, ./sub/../sub/tiny.yaml]}\n")
    spec = load_sweep(tmp_path / "s.yaml")
    assert spec.scenarios["corridor"] == bundled_scenarios()["corridor"].resolve()
    assert spec.scenarios["sub/tiny.yaml"] == spec.scenarios["./sub/../sub/tiny.yaml"] == (tmp_path / "sub" / "tiny.yaml").resolve()
    # a file of that name in the folder wins over the bundled one
    (tmp_path / "corridor").write_text(TINY)
    assert load_sweep(tmp_path / "s.yaml").scenarios["corridor"] == (tmp_path / "corridor").resolve()
