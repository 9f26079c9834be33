"""Build time with and without the collision chance constraint, per stage (issue 26, point 3).

    python benchmarks/bench_build.py [--cli] [--solve] [case ...]

A case is a bundled scenario name, optionally with a pose count: ``corridor:400``.  Default cases:
corridor at m = 40 / 200 / 400, office, two_rooms, ros_warehouse.

In-process rows (one process, imports excluded; each stage timed on its own, in CPU seconds of
this process, ``time.process_time``: the stages are single-threaded, and CPU time is what the
other jobs on a shared machine disturb least):
  sample     world and roadmap (tmpgen.roadmap.sampling.sample_roadmap)
  tables     the per-edge EKF tables (tmpgen.belief.belief.edge_beliefs)
  chance     the chance rows and their merge (tmpgen.belief.chance.roadmap_chance, cache off), 0 with --no-chance
  cached     the same read back from the build cache (tmpgen.cache; a re-solve of the same task)
  model      build_model + problem_schema + render (the files in memory)
  build      the sum; ratio = build with the chance constraint / build without it

``--cli``: also the wall time of ``tmpgen build CASE -o DIR`` and ``--no-chance`` (a user's figure,
imports included; TMPGEN_CACHE=0, so the belief cache does not answer).  ``--solve``: the stage times
of ``tmpgen solve CASE`` (result.json's ``times``; slow at large m).  Prints markdown tables.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: the command line of the tmpgen this interpreter imports (PYTHONPATH respected)
_TMPGEN = [sys.executable, "-c", "from tmpgen.cli import main; main()"]
DEFAULT = ("corridor:40", "corridor:200", "corridor:400", "office", "two_rooms", "ros_warehouse")


def _scenario(case: str):  # type: ignore[no-untyped-def]
    from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path

    name, _, poses = case.partition(":")
    sc = load_scenario(resolve_scenario_path(name))
    return sc.with_planning(poses=int(poses)) if poses else sc


def _stages(case: str, chance: bool) -> dict[str, float]:
    from tmpgen.belief.belief import edge_beliefs
    from tmpgen.belief.chance import roadmap_chance
    from tmpgen.compiler.compiler import CompileOptions, build_model, domain_schema, problem_schema, render
    from tmpgen.roadmap.sampling import sample_roadmap
    from tmpgen.scenario.geometry import build_world

    sc = _scenario(case)
    out: dict[str, float] = {}
    t = time.process_time()
    world = build_world(sc.map, sc.robot.radius)
    roadmap = sample_roadmap(sc, world)
    out["sample"] = time.process_time() - t
    t = time.process_time()
    beliefs = edge_beliefs(sc, roadmap, world, sc.planning.delta_trans)
    out["tables"] = time.process_time() - t
    try:
        from tmpgen import cache
    except ImportError:  # a tmpgen before the cache (the "before" figures: PYTHONPATH=an older tree)
        cache = None  # type: ignore[assignment]
    t = time.process_time()
    with cache.disabled() if cache is not None else contextlib.nullcontext():
        ct = roadmap_chance(sc, roadmap, world, beliefs, k_sigma=sc.safety.k_sigma) if chance else None
    out["chance"] = time.process_time() - t
    out["cached"] = math.nan
    if chance and cache is not None:  # a re-solve of the same task: the rows from the cache (a fresh one, filled first)
        with tempfile.TemporaryDirectory() as d:
            old = os.environ.get("TMPGEN_CACHE_DIR"), os.environ.get("TMPGEN_CACHE")
            os.environ.update(TMPGEN_CACHE_DIR=d, TMPGEN_CACHE="1")
            try:
                roadmap_chance(sc, roadmap, world, beliefs, k_sigma=sc.safety.k_sigma)
                t = time.process_time()
                roadmap_chance(sc, roadmap, world, beliefs, k_sigma=sc.safety.k_sigma)
                out["cached"] = time.process_time() - t
            finally:
                for k, v in zip(("TMPGEN_CACHE_DIR", "TMPGEN_CACHE"), old):
                    os.environ.pop(k, None) if v is None else os.environ.__setitem__(k, v)
    t = time.process_time()
    opts = CompileOptions(flavour="pddl+", chance=chance)
    model = build_model(sc, roadmap, beliefs, opts, ct)
    render(domain_schema(model), problem_schema(model), model)
    out["model"] = time.process_time() - t
    out["build"] = out["sample"] + out["tables"] + out["chance"] + out["model"]
    out["edges"] = float(len(beliefs))
    return out


def _cli(case: str, extra: list[str]) -> float:
    name, _, poses = case.partition(":")
    args = [*_TMPGEN, "build", name] + (["--poses", poses] if poses else []) + extra
    env = dict(os.environ, TMPGEN_CACHE="0")
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        subprocess.run(args + ["-o", d], check=True, stdout=subprocess.DEVNULL, env=env)
        return time.perf_counter() - t


def _solve_times(case: str) -> dict[str, float]:
    name, _, poses = case.partition(":")
    args = [*_TMPGEN, "solve", name, "--quiet"] + (["--poses", poses] if poses else [])
    with tempfile.TemporaryDirectory() as d:
        subprocess.run(args + ["-o", d], stdout=subprocess.DEVNULL, env=dict(os.environ, TMPGEN_CACHE="0"))
        return json.loads((Path(d) / "result.json").read_text()).get("times", {})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*", default=list(DEFAULT))
    ap.add_argument("--cli", action="store_true")
    ap.add_argument("--solve", action="store_true")
    a = ap.parse_args()
    print("| case | edges | sample [s] | tables [s] | chance [s] | chance, cached [s] | model [s] | build, chance [s] "
          "| build, --no-chance [s] | ratio |" + (" tmpgen build, wall [s] | --no-chance, wall [s] |" if a.cli else ""))
    print("|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if a.cli else ""))
    for case in a.cases:
        on, off = _stages(case, True), _stages(case, False)
        row = (f"| {case} | {int(on['edges'])} | {on['sample']:.2f} | {on['tables']:.2f} | {on['chance']:.2f} "
               f"| {on['cached']:.2f} "
               f"| {on['model']:.2f} | {on['build']:.2f} | {off['build']:.2f} | {on['build'] / off['build']:.1f} |")
        if a.cli:
            row += f" {_cli(case, []):.2f} | {_cli(case, ['--no-chance']):.2f} |"
        print(row, flush=True)
    if a.solve:
        print("\n| case | build | prechecks | densify | planner | validate | total |\n|---|---|---|---|---|---|---|")
        for case in a.cases:
            t = _solve_times(case)
            cells = " | ".join("-" if t.get(k) is None else f"{t[k]:.2f}"
                               for k in ("build", "prechecks", "densify", "planner", "validate", "total"))
            print(f"| {case} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
