"""tmpgen sweep: the grid file, the tidy table, Dask (a real LocalCluster) against the serial run, resume."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.scale.cluster import ClusterError
from tmpgen.scale.sweep import GRID_KEYS, Cell, SweepError, load_sweep, parse_sweep, read_cells, run_sweep

pytestmark = [pytest.mark.java, pytest.mark.slow]

SMALL = """\
runs: 30
grid:
  scenario: corridor
  delta: 0.5
  dfactor: [1, 2]
  seed: [0, 1]
  planner: exact
  flavour: numeric
"""


def _rows(path: Path) -> list[dict[str, str]]:
    """The table without its wall-time columns (``*_s``: they differ from run to run)."""
    with path.open(newline="") as fh:
        return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    f = tmp_path_factory.mktemp("spec") / "small.yaml"
    f.write_text(SMALL)
    return load_sweep(f)


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    outcome = run_sweep(spec, out, serial=True)
    assert (outcome.cells, outcome.reused, outcome.ran) == (4, 0, 4)
    return out


def test_grid_is_the_cartesian_product_in_order(spec):
    assert len(spec.cells) == 4 and spec.runs == 30 and spec.timeout == 60.0
    assert [(c.dfactor, c.seed) for c in spec.cells] == [(1.0, 0), (1.0, 1), (2.0, 0), (2.0, 1)]
    assert spec.cells[0] == Cell(scenario="corridor", delta=0.5, dfactor=1.0, seed=0, planner="exact", flavour="numeric")
    keys = {c.key(30, 60.0) for c in spec.cells}
    assert len(keys) == 4 and spec.cells[0].key(30, 60.0) != spec.cells[0].key(31, 60.0)


def test_table_has_every_input_and_measure(serial):
    rows = _rows(serial / "sweep.csv")
    assert len(rows) == 4
    header = list(rows[0])
    assert header[: len(GRID_KEYS)] == list(GRID_KEYS)
    for col in ("status", "path_length", "goal_trace", "valid", "sim_collision_rate", "sim_collision_rate_lo",
                "sim_nees_mean", "sim_chance_p_value"):
        assert col in header
    assert all(r["status"] in ("solved", "invalid") for r in rows)
    assert all(0.0 <= float(r["sim_collision_rate"]) <= 1.0 for r in rows)


def test_local_cluster_gives_the_serial_table(spec, serial, tmp_path):
    """A real LocalCluster (two worker processes on 127.0.0.1): the same table as the serial run."""
    outcome = run_sweep(spec, tmp_path, workers=2)
    assert outcome.ran == 4
    assert _rows(tmp_path / "sweep.csv") == _rows(serial / "sweep.csv")


def test_interrupted_sweep_resumes_without_redoing_cells(spec, serial, tmp_path):
    """SIGINT a real `tmpgen sweep` once a cell has finished; the rerun (on a two-thread LocalCluster)
    keeps that cell's file untouched, runs only the rest, and ends with the serial table."""
    f = tmp_path / "small.yaml"
    f.write_text(SMALL)
    out = tmp_path / "out"
    # -P: the installed tmpgen, not the checkout folder (which lacks tmpgen.scenarios without an install)
    cmd = [sys.executable, "-P", "-c", "from tmpgen.cli import main; main()", "sweep", str(f), "-o", str(out), "--serial"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not list((out / "cells").glob("*.json")) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    first = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / "cells").glob("*.json")}
    assert 1 <= len(first) < 4, err
    assert proc.returncode == 130 and "rerun the same command to resume" in err
    res = CliRunner().invoke(cli, ["sweep", str(f), "-o", str(out), "--workers", "2", "--threads", "--no-plot"])
    assert res.exit_code == 0, res.output
    assert f"4 cells: {len(first)} finished before, {4 - len(first)} run now" in res.output
    for name, (mtime, data) in first.items():
        p = out / "cells" / name
        assert (p.stat().st_mtime_ns, p.read_bytes()) == (mtime, data)
    assert _rows(out / "sweep.csv") == _rows(serial / "sweep.csv")
    assert len(read_cells(out)) == 4


def test_rerun_of_a_finished_sweep_runs_nothing(spec, serial):
    outcome = run_sweep(spec, serial, serial=True)
    assert (outcome.reused, outcome.ran) == (4, 0)


@pytest.mark.parametrize("text, match", [
    ("grid: {scenario: corridor}\nfoo: 1\n", r"s\.yaml: foo: unknown key"),
    ("runs: 5\n", r"s\.yaml: grid: must be a mapping"),
    ("grid: {delta: 1}\n", r"s\.yaml: grid\.scenario: is required"),
    ("grid: {scenario: corridor, colour: red}\n", r"s\.yaml: grid\.colour: unknown grid key"),
    ("grid: {scenario: corridor, delta: [1, -2]}\n", r"s\.yaml: grid\.delta\[1\]: must be a finite number > 0, got -2"),
    ("grid: {scenario: corridor, poses: [40.5]}\n", r"s\.yaml: grid\.poses\[0\]: must be an integer >= 2, got 40\.5"),
    ("grid: {scenario: corridor, planner: lpg}\n", r"s\.yaml: grid\.planner: must be one of enhsp, exact, got 'lpg'"),
    ("grid: {scenario: corridor, seed: []}\n", r"s\.yaml: grid\.seed: must list at least one value"),
    ("grid: {scenario: corridor, seed: [1, 1]}\n", r"s\.yaml: grid\.seed: repeats a value"),
    ("grid: {scenario: corridor}\nruns: -1\n", r"s\.yaml: runs: must be an integer >= 0, got -1"),
    ("grid: {scenario: corridor}\ntimeout: 0\n", r"s\.yaml: timeout: must be a number > 0 \[s\], got 0"),
    ("grid: [\n", r"s\.yaml: not valid YAML"),
])
def test_bad_sweep_files(tmp_path, text, match):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(SweepError, match=match):
        load_sweep(f)
    res = CliRunner().invoke(cli, ["sweep", str(f), "-o", str(tmp_path / "o")])
    assert res.exit_code == 1 and "Traceback" not in res.output and not (tmp_path / "o").exists()


def test_bad_scenario_is_a_finished_error_row(tmp_path):
    spec = parse_sweep({"runs": 0, "grid": {"scenario": "no_such_scenario", "planner": "exact"}}, source="t.yaml")
    outcome = run_sweep(spec, tmp_path, serial=True)
    assert outcome.rows[0]["status"] == "error" and "no_such_scenario" in outcome.rows[0]["message"]


def test_bad_scheduler_address(spec, tmp_path):
    with pytest.raises(ClusterError, match=r"--scheduler: must be an address like tcp://HOST:PORT \(PORT 1-65535\), got 'localhost'"):
        run_sweep(spec, tmp_path, scheduler="localhost")


def test_sweep_on_a_scheduler_address(spec, serial, tmp_path):
    """--scheduler: the client connects to a running cluster's scheduler (here an in-process one)."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0") as cluster:
        outcome = run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address)
    assert outcome.ran == 4 and _rows(tmp_path / "sweep.csv") == _rows(serial / "sweep.csv")


def test_unreachable_scheduler_is_a_one_line_error():
    from tmpgen.scale.cluster import dask_client

    with pytest.raises(ClusterError, match=r"--scheduler tcp://127\.0\.0\.1:9: cannot connect: Connection refused$"):
        with dask_client("tcp://127.0.0.1:9", connect_timeout=1.0):
            pass
