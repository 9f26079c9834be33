"""The build cache (tmpgen.cache): the chance rows by content hash, atomic writes, a corrupt entry
ignored and rebuilt, off by TMPGEN_CACHE=0 or --no-cache.  Every test points the cache at its own
tmp_path (the suite's conftest keeps the user's cache out of every test)."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import tmpgen.belief.chance as bchance
from tmpgen import cache
from tmpgen.belief.belief import edge_beliefs
from tmpgen.cli import cli
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.geometry import build_world
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path


@pytest.fixture
def on(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    monkeypatch.setenv("TMPGEN_CACHE", "1")
    monkeypatch.setenv("TMPGEN_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def task():  # type: ignore[no-untyped-def]
    sc = load_scenario(resolve_scenario_path("corridor")).with_planning(poses=14)
    world = build_world(sc.map, sc.robot.radius)
    roadmap = sample_roadmap(sc, world)
    return sc, roadmap, world, edge_beliefs(sc, roadmap, world, sc.planning.delta_trans)


def _same(a: bchance.ChanceTables, b: bchance.ChanceTables) -> None:
    assert sorted(a.edges) == sorted(b.edges) and a.dead == b.dead
    assert (a.k_sigma, a.near, a.margin, a.radius) == (b.k_sigma, b.near, b.margin, b.radius)
    for k, e in a.edges.items():
        f = b.edges[k]
        assert np.array_equal(e.rows, f.rows) and np.array_equal(e.reference, f.reference)  # bit for bit
        assert (e.blocked, e.trace_bound, e.clearance) == (f.blocked, f.trace_bound, f.clearance)
        assert not f.rows.flags.writeable


def _refuse(*a: object, **k: object) -> None:
    raise AssertionError("the chance rows were computed although the cache holds them")


def test_a_second_build_reads_the_rows_back(on: Path, task, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    first = bchance.roadmap_chance(*task)
    entries = list((on / "chance").glob("*.npz"))
    assert len(entries) == 1
    monkeypatch.setattr(bchance, "chance_tables", _refuse)
    _same(first, bchance.roadmap_chance(*task))


def test_another_k_is_another_entry(on: Path, task) -> None:  # type: ignore[no-untyped-def]
    a = bchance.roadmap_chance(*task)
    b = bchance.roadmap_chance(*task, k_sigma=2.0)
    assert len(list((on / "chance").glob("*.npz"))) == 2
    assert a.k_sigma == 3.0 and b.k_sigma == 2.0


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty"])
def test_a_corrupt_entry_is_ignored_and_rebuilt(on: Path, task, damage: str) -> None:  # type: ignore[no-untyped-def]
    first = bchance.roadmap_chance(*task)
    (entry,) = (on / "chance").glob("*.npz")
    data = entry.read_bytes()
    entry.write_bytes({"truncate": data[: len(data) // 2], "garbage": b"not an npz" * 10, "empty": b""}[damage])
    _same(first, bchance.roadmap_chance(*task))
    assert cache.load("chance", entry.stem, bchance._FIELDS) is not None  # rewritten whole


def test_off_writes_nothing(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, task) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("TMPGEN_CACHE_DIR", str(tmp_path / "cache"))
    for value in ("0", "off", "no", "false"):
        monkeypatch.setenv("TMPGEN_CACHE", value)
        assert cache.cache_dir() is None
    bchance.roadmap_chance(*task)
    monkeypatch.setenv("TMPGEN_CACHE", "1")
    with cache.disabled():
        assert cache.cache_dir() is None
        bchance.roadmap_chance(*task)
    assert not (tmp_path / "cache").exists()
    assert cache.cache_dir() == tmp_path / "cache"


def test_the_user_cache_dir_follows_xdg(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("TMPGEN_CACHE", "1")
    monkeypatch.delenv("TMPGEN_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "tmpgen"
    monkeypatch.setenv("XDG_CACHE_HOME", "")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.cache_dir() == tmp_path / "home" / ".cache" / "tmpgen"


def test_concurrent_writers_and_readers_see_whole_entries(on: Path) -> None:
    arrays = {"a": np.arange(200_000, dtype=float), "b": np.ones((50, 6))}
    seen: list[object] = []
    errors: list[BaseException] = []

    def write() -> None:
        try:
            for _ in range(20):
                cache.store("test", "k" * 64, arrays)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    def read() -> None:
        for _ in range(200):
            seen.append(cache.load("test", "k" * 64, ("a", "b")))

    threads = [threading.Thread(target=write) for _ in range(3)] + [threading.Thread(target=read)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    whole = [s for s in seen if s is not None]
    assert all(np.array_equal(s["a"], arrays["a"]) and np.array_equal(s["b"], arrays["b"]) for s in whole)  # type: ignore[index]
    assert [p.name for p in (on / "test").iterdir()] == ["k" * 64 + ".npz"]  # no temporary file left


def test_concurrent_processes_build_the_same_entry(on: Path, tmp_path: Path) -> None:
    """Two `tmpgen build` processes at once on an empty cache: both succeed, the same files, one entry."""
    import os

    env = dict(os.environ, TMPGEN_CACHE="1", TMPGEN_CACHE_DIR=str(on))
    exe = str(Path(sys.executable).with_name("tmpgen"))
    procs = [subprocess.Popen([exe, "build", "corridor", "--poses", "14", "-o", str(tmp_path / f"o{i}")], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for i in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    assert (tmp_path / "o0" / "problem.pddl").read_bytes() == (tmp_path / "o1" / "problem.pddl").read_bytes()
    assert len(list((on / "chance").glob("*"))) == 1


def test_no_cache_option(on: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    r = runner.invoke(cli, ["build", "corridor", "--poses", "14", "--no-cache", "-o", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    assert not on.exists()
    r = runner.invoke(cli, ["build", "corridor", "--poses", "14", "-o", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert len(list((on / "chance").glob("*.npz"))) == 1
    assert cache.cache_dir() == on  # --no-cache ended with its command
    r = runner.invoke(cli, ["build", "corridor", "--poses", "14", "-o", str(tmp_path / "c")])  # from the cache
    assert (tmp_path / "c" / "problem.pddl").read_bytes() == (tmp_path / "b" / "problem.pddl").read_bytes()
