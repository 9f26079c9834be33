"""Safe routes on the sampled roadmaps under the collision chance constraint (docs/scenario.md,
"When the roadmap holds no safe route"; docs/notes/2026-12-20-roadmaps.md).

Per scenario and m: the roadmap compiled with the chance constraint (numeric, covariance, the
scenario's ``safety``), the edges it drops, the poses the start reaches over the compiled edges
(outer bound: ``reach_precheck``), the poses a belief reaches meeting every chance row
(inner bound: ``precheck.safe_beliefs``), whether the goal is in each, and with a budget the same
after ``tmpgen.densify.densify_compiled``.  Then, for the edges out of the safe part nearest the
goal (at most 6), how many of them the validator's own ellipse check accepts from the belief the
safe routes bring (``precheck.exact_leaves``): those are refused by the rows' conservatism, not by
the geometry.  No planner runs.  Prints a markdown table.

Usage: python benchmarks/bench_roadmaps.py SCENARIO[,SCENARIO...] M[,M...] [BUDGET]
"""

from __future__ import annotations

import sys
import time

from tmpgen.compiler import CompileOptions, compile
from tmpgen.densify import densify_compiled, frontier_edges
from tmpgen.geometry import build_world
from tmpgen.precheck import Bottleneck, exact_leaves, reach_precheck, safe_beliefs
from tmpgen.scenario import load_scenario, resolve_scenario_path


def _row(name: str, m: int, c, world, seconds: float, extra: str) -> str:
    r = reach_precheck(c.model, c.roadmap, world=world)
    safe = safe_beliefs(c.model, c.roadmap)
    k = float(c.scenario.safety.k_sigma)
    fits = 0
    front = frontier_edges(c, safe) if c.model.goal not in safe else []
    for i, j in front:
        a, b = c.roadmap.nodes[i].name, c.roadmap.nodes[j].name
        fits += exact_leaves(c.scenario, c.roadmap, world, Bottleneck(a, b, float("nan"), None), safe[a], k).leaves_at is None
    return (f"| {name} | {m} | {extra} | {len(c.roadmap.nodes)} | {len(c.roadmap.edges)} | {c.model.chance_dropped} | "
            f"{r.reached} | {'yes' if r.feasible else 'no'} | {len(safe)} | {'yes' if c.model.goal in safe else 'no'} | "
            f"{fits} of {len(front)} | {seconds:.1f} |")


def main(names: list[str], poses: list[int], budget: int) -> None:
    print("| scenario | m | densify | poses | edges | dropped | reached | goal reached | safe | goal safe "
          "| frontier edges the validator accepts | build + densify [s] |")
    print("|---|---:|---|---:|---:|---:|---:|---|---:|---|---|---:|")
    for name in names:
        for m in poses:
            sc = load_scenario(name).with_planning(poses=m)
            world = build_world(sc.map, sc.robot.radius)
            t0 = time.perf_counter()
            c = compile(sc, options=CompileOptions(flavour="numeric", chance=True), world=world,
                        scenario_path=str(resolve_scenario_path(name)))
            print(_row(name, m, c, world, time.perf_counter() - t0, "-"), flush=True)
            if budget:
                d = densify_compiled(c, budget, world=world)
                print(_row(name, m, d.compiled, world, time.perf_counter() - t0,
                           f"+{d.added} in {len(d.rounds) - 1} rounds"), flush=True)


if __name__ == "__main__":
    main(sys.argv[1].split(","), [int(x) for x in sys.argv[2].split(",")], int(sys.argv[3]) if len(sys.argv) > 3 else 0)
