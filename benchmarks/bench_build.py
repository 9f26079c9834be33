"""Build time with and without the collision chance constraint, per stage (issue 26, point 3).

    python benchmarks/bench_build.py [--cli] [--solve] [case ...]

A case is a bundled scenario name, optionally with a pose count: ``corridor:400``.  Default cases:
corridor at m = 40 / 200 / 400, office, two_rooms, ros_warehouse.

In-process rows (one process, imports excluded; each stage timed on its own):
  sample     world and roadmap (tmpgen.roadmap.sampling.sample_roadmap)
  tables     the per-edge EKF tables (tmpgen.belief.belief.edge_beliefs)
  chance     the chance rows and their merge (tmpgen.belief.chance.roadmap_chance), 0 with --no-chance
  model      build_model + problem_schema + render (the files in memory)
  build      the sum; ratio = build with the chance constraint / build without it

``--cli``: also the wall time of ``tmpgen build CASE -o DIR`` and ``--no-chance`` (a user's figure,
imports included; TMPGEN_CACHE=0, so the belief cache does not answer).  ``--solve``: the stage times
of ``tmpgen solve CASE`` (result.json's ``times``; slow at large m).  Prints markdown tables.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_TMPGEN = str(Path(sys.executable).with_name("tmpgen"))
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
    t = time.perf_counter()
    world = build_world(sc.map, sc.robot.radius)
    roadmap = sample_roadmap(sc, world)
    out["sample"] = time.perf_counter() - t
    t = time.perf_counter()
    beliefs = edge_beliefs(sc, roadmap, world, sc.planning.delta_trans)
    out["tables"] = time.perf_counter() - t
    t = time.perf_counter()
    ct = roadmap_chance(sc, roadmap, world, beliefs, k_sigma=sc.safety.k_sigma) if chance else None
    out["chance"] = time.perf_counter() - t
    t = time.perf_counter()
    opts = CompileOptions(chance=chance)
    model = build_model(sc, roadmap, beliefs, opts, ct)
    render(domain_schema(model), problem_schema(model), model)
    out["model"] = time.perf_counter() - t
    out["build"] = sum(out.values())
    out["edges"] = float(len(beliefs))
    return out


def _cli(case: str, extra: list[str]) -> float:
    name, _, poses = case.partition(":")
    args = [_TMPGEN, "build", name] + (["--poses", poses] if poses else []) + extra
    env = dict(os.environ, TMPGEN_CACHE="0")
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        subprocess.run(args + ["-o", d], check=True, stdout=subprocess.DEVNULL, env=env)
        return time.perf_counter() - t


def _solve_times(case: str) -> dict[str, float]:
    name, _, poses = case.partition(":")
    args = [_TMPGEN, "solve", name, "--quiet"] + (["--poses", poses] if poses else [])
    with tempfile.TemporaryDirectory() as d:
        subprocess.run(args + ["-o", d], stdout=subprocess.DEVNULL, env=dict(os.environ, TMPGEN_CACHE="0"))
        return json.loads((Path(d) / "result.json").read_text()).get("times", {})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*", default=list(DEFAULT))
    ap.add_argument("--cli", action="store_true")
    ap.add_argument("--solve", action="store_true")
    a = ap.parse_args()
    print("| case | edges | sample [s] | tables [s] | chance [s] | model [s] | build, chance [s] "
          "| build, --no-chance [s] | ratio |" + (" tmpgen build [s] | --no-chance [s] |" if a.cli else ""))
    print("|---|---|---|---|---|---|---|---|---|" + ("---|---|" if a.cli else ""))
    for case in a.cases:
        on, off = _stages(case, True), _stages(case, False)
        row = (f"| {case} | {int(on['edges'])} | {on['sample']:.2f} | {on['tables']:.2f} | {on['chance']:.2f} "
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
