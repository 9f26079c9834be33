"""Safe routes on the sampled roadmaps under the collision chance constraint (docs/scenario.md,
"When the roadmap holds no safe route"; docs/notes/2026-12-20-roadmaps.md).

Per scenario and m: the roadmap compiled with the chance constraint (numeric, covariance, the
scenario's ``safety``), the edges it drops, the poses the start reaches over the compiled edges
(outer bound: ``reach_precheck``), the poses a belief reaches meeting every chance row
(inner bound: ``precheck.safe_beliefs``), whether the goal is in each, and with a budget the same
after ``tmpgen.densify.densify_compiled``.  "validator-safe": the poses a one-label search
reaches taking an edge only when the validator's ellipse check holds along it (no rows,
:func:`validator_search`): the goal there means the roadmap holds a route the validator
accepts, whatever the rows say.  Then, for the edges out of the safe part nearest the
goal (at most 6), how many of them the validator's own ellipse check accepts from the belief the
safe routes bring (``precheck.exact_leaves``): those are refused by the rows' conservatism, not by
the geometry.  No planner runs.  Prints a markdown table.

Usage: python benchmarks/bench_roadmaps.py SCENARIO[,SCENARIO...] M[,M...] [BUDGET]
"""

from __future__ import annotations

import sys
import time

from tmpgen.compiler.compiler import CompileOptions, compile
from tmpgen.densify import densify_compiled, frontier_edges
from tmpgen.scenario.geometry import build_world
from tmpgen.check.precheck import Bottleneck, exact_leaves, reach_precheck, safe_beliefs
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path


def validator_search(c, world, tables=None) -> dict[int, object]:
    """Per node the smallest-trace belief found by a one-label search from Sigma0 that takes an
    edge only when the validator's ellipse check holds along it (``EdgeBelief.checkpoints`` every
    5 cm, k-sigma 32-gons in ``world.safe``): no chance rows.  Its goal means a plan exists on
    this roadmap that the validator accepts (horizon and battery ignored)."""
    import heapq

    import numpy as np

    from tmpgen.attachments.chance import DEFAULT_SPACING
    from tmpgen.belief.belief import belief_model, edge_beliefs
    from tmpgen.scenario.geometry import ellipse_polygon

    sc, rm = c.scenario, c.roadmap
    tables = tables if tables is not None else edge_beliefs(sc, rm, world, sc.planning.delta_trans)
    noise = belief_model(sc, world).noise
    k = float(sc.safety.k_sigma)
    out: dict[int, list[int]] = {}
    for i, j in sorted(tables):
        out.setdefault(i, []).append(j)
    S0 = np.asarray(sc.belief.Sigma0, dtype=float)
    best = {rm.start: S0}
    heap = [(float(np.trace(S0)), rm.start)]
    while heap:
        tr, v = heapq.heappop(heap)
        if tr > float(np.trace(best[v])) + 1e-15:
            continue
        for j in out.get(v, ()):
            poses, covs = tables[(v, j)].checkpoints(best[v], DEFAULT_SPACING, noise)
            if not all(world.safe.covers(ellipse_polygon(p[:2], P[:2, :2], k)) for p, P in zip(poses, covs)):
                continue
            T = tables[(v, j)].apply(best[v])
            if j not in best or float(np.trace(T)) < float(np.trace(best[j])) - 1e-15:
                best[j] = T
                heapq.heappush(heap, (float(np.trace(T)), j))
    return best


def _row(name: str, m: int, c, world, seconds: float, extra: str) -> str:
    r = reach_precheck(c.model, c.roadmap, world=world)
    safe = safe_beliefs(c.model, c.roadmap)
    k = float(c.scenario.safety.k_sigma)
    fits = 0
    front = frontier_edges(c, safe) if c.model.goal not in safe else []
    for i, j in front:
        a, b = c.roadmap.nodes[i].name, c.roadmap.nodes[j].name
        fits += exact_leaves(c.scenario, c.roadmap, world, Bottleneck(a, b, float("nan"), None), safe[a], k).leaves_at is None
    t0 = time.perf_counter()
    val = validator_search(c, world)
    tv = time.perf_counter() - t0
    return (f"| {name} | {m} | {extra} | {len(c.roadmap.nodes)} | {len(c.roadmap.edges)} | {c.model.chance_dropped} | "
            f"{r.reached} | {'yes' if r.feasible else 'no'} | {len(safe)} | {'yes' if c.model.goal in safe else 'no'} | "
            f"{fits} of {len(front)} | {len(val)} | {'yes' if c.roadmap.goal in val else 'no'} | {seconds:.1f} | {tv:.1f} |")


def main(names: list[str], poses: list[int], budget: int) -> None:
    print("| scenario | m | densify | poses | edges | dropped | reached | goal reached | safe | goal safe "
          "| frontier edges the validator accepts | validator-safe | goal validator-safe | build + densify [s] "
          "| validator search [s] |")
    print("|---|---:|---|---:|---:|---:|---:|---|---:|---|---|---:|---|---:|---:|")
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
