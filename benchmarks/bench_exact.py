"""Benchmark of the exact planner (``tmpgen.exact``): prints a table, asserts nothing.

    python benchmarks/bench_exact.py [--big-poses 400] [--weight 1.0] [--no-big]

Rows: the corridor (``scenarios/corridor.yaml``, m = 40) at every Table I setting (Delta 0.5, 1,
2, 3 x dFactor 1, 2), both timings (``steps``: the compiled PDDL model, ``continuous``: edges
take length / dFactor), then a ``--big-poses`` roadmap of the same corridor.  ``tables`` is the
time of ``tmpgen.belief.edge_beliefs`` (the EKF tables, shared with the compiler), ``search`` the
time of the search alone (what the speed floor is about), ``total`` that of ``exact_plan`` given the
tables (the search plus building the edge transitions).
"""

from __future__ import annotations

import argparse
import time

from tmpgen.belief import edge_beliefs
from tmpgen.planners.exact_search import exact_plan
from tmpgen.geometry import build_world
from tmpgen.sampling import sample_roadmap
from tmpgen.scenario import load_scenario

HEADER = (f"{'roadmap':>10} {'Delta':>5} {'dF':>3} {'timing':>10} {'edges':>6} {'tables s':>8} {'search s':>8} {'total s':>7} "
          f"{'expanded':>8} {'generated':>9} {'status':>10} {'cost':>9} {'dist':>8} {'trace':>8} {'time':>6} {'hops':>4}")


def row(name: str, sc, rm, world, timing: str, weight: float, tables: dict, t_tables: float) -> str:
    t0 = time.perf_counter()
    r = exact_plan(sc, rm, trace_weight=weight, tables=tables, timing=timing)
    total = time.perf_counter() - t0
    p = sc.planning
    if r.solved:
        tail = f"{'optimal':>10} {r.cost:9.4f} {r.distance:8.3f} {r.trace:8.4f} {r.time:6.2f} {len(r.path) - 1:4d}"
    else:
        tail = f"{'none':>10}  {r.reason}"
    return (f"{name:>10} {p.delta:5.1f} {p.dfactor:3.0f} {timing:>10} {len(rm.edges):6d} {t_tables:8.3f} "
            f"{r.seconds:8.3f} {total:7.3f} {r.expanded:8d} {r.generated:9d} {tail}")


def _rows(base, rm, world, settings, weight: float) -> None:
    """One row per (Delta, dFactor) in ``settings`` and timing, on roadmap ``rm``: EKF tables timed once per setting."""
    for delta, dfactor in settings:
        sc = base.with_planning(delta=delta, dfactor=dfactor)
        t0 = time.perf_counter()
        tables = edge_beliefs(sc, rm, world, sc.planning.delta_trans)
        t_tables = time.perf_counter() - t0
        for timing in ("steps", "continuous"):
            print(row(f"m={len(rm.nodes)}", sc, rm, world, timing, weight, tables, t_tables), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big-poses", type=int, default=400)
    ap.add_argument("--weight", type=float, default=1.0, help="trace_weight of the cost (default 1)")
    ap.add_argument("--no-big", action="store_true")
    a = ap.parse_args()
    base = load_scenario("corridor")
    world = build_world(base.map, base.robot.radius)
    rm = sample_roadmap(base, world)
    print(HEADER)
    _rows(base, rm, world, [(d, f) for f in (1.0, 2.0) for d in (0.5, 1.0, 2.0, 3.0)], a.weight)
    if not a.no_big:
        big = base.with_planning(poses=a.big_poses)
        _rows(big, sample_roadmap(big, world), world, [(1.0, 1.0), (1.0, 2.0)], a.weight)


if __name__ == "__main__":
    main()
