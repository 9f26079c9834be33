"""The paper's noise against the collision chance constraint on the corridor: prints tables, asserts nothing.

    python benchmarks/bench_paper_noise.py [--poses 40] [--scales 1,1.5,2,3,4] [--k 1,1.5,2,2.5,3]
                                           [--timeout 120]

Issue 15 asks for Table I "at the paper's noise level" (goal traces 0.1-0.2, eta 0.20 binding)
with every plan safe at the validator's k = 3.  This script measures whether such plans exist on
the bundled corridor, with the exact planner's distance / goal-trace front (eta lifted, so the
front shows every trace a safe plan can end with; ``pareto_front``) on the chance-constrained task:

1. ``corridor.yaml`` with its odometry noise (trans, drift, turn) scaled by each ``--scales``
   factor, same map, sensor and seed, at k = 3;
2. ``corridor_paper.yaml`` (the paper's noise and sensor) at each ``--k`` (k-sigma ellipses).

Columns: *left out*: roadmap edges the constraint removes (no reachable belief meets their rows); *front*: its points (plans no other safe plan beats on both
distance and trace), *trace* the range of their goal traces, *shortest*: the shortest safe plan
(distance, trace); *safe below 0.20*: the shortest safe plan with goal trace < 0.20, as Table I
asks.  A front cut by ``--timeout`` is marked ``(cut)``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from tmpgen.belief.belief import edge_beliefs
from tmpgen.belief.chance import roadmap_chance
from tmpgen.scenario.geometry import build_world
from tmpgen.planners.exact import pareto_front, scenario_problem
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import Safety, Scenario, load_scenario

HEADER = (f"{'case':>26} {'left out':>8} {'front':>5} {'trace range':>17} {'shortest (dist, trace)':>24} "
          f"{'safe below 0.20':>18} {'s':>6}")


def row(label: str, sc: Scenario, timeout: float) -> str:
    """One line: the front of the chance-constrained task of ``sc`` (its own roadmap, eta lifted)."""
    t0 = time.perf_counter()
    world = build_world(sc.map, sc.robot.radius)
    rm = sample_roadmap(sc, world)
    tables = edge_beliefs(sc, rm, world, sc.planning.delta_trans)
    ch = roadmap_chance(sc, rm, world, tables)
    p = scenario_problem(sc, rm, trace_weight=0.0, world=world, tables=tables, chance=ch)
    p = dataclasses.replace(p, eta=None)
    left = p.dropped_edges
    front = pareto_front(p, timeout=timeout)
    pts = front.points
    cut = "" if front.complete else " (cut)"
    if not pts:
        return (f"{label:>26} {left:>8} {0:>5} {'no safe plan' + cut:>17} {'-':>24} {'-':>18} "
                f"{time.perf_counter() - t0:6.1f}")
    lo, hi = min(q.trace for q in pts), max(q.trace for q in pts)
    first = pts[0]
    below = next((q for q in pts if q.trace < 0.20), None)
    b = "-" if below is None else f"{below.distance:.2f}, {below.trace:.4f}"
    return (f"{label:>26} {left:>8} {len(pts):>5} {f'{lo:.4f}-{hi:.4f}' + cut:>17} "
            f"{f'{first.distance:.2f}, {first.trace:.4f}':>24} {b:>18} {time.perf_counter() - t0:6.1f}")


def scaled_noise(sc: Scenario, a: float) -> Scenario:
    n = sc.robot.noise
    noise = dataclasses.replace(n, trans=n.trans * a, drift=n.drift * a, turn=n.turn * a)
    return dataclasses.replace(sc, robot=dataclasses.replace(sc.robot, noise=noise))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=40)
    ap.add_argument("--scales", default="1,1.5,2,3,4")
    ap.add_argument("--k", default="1,1.5,2,2.5,3")
    ap.add_argument("--timeout", type=float, default=120.0, help="per front [s]")
    a = ap.parse_args()
    base = load_scenario("corridor").with_planning(poses=a.poses)
    print(f"1. corridor.yaml, odometry noise scaled, k = 3 (m = {a.poses}, seed {base.planning.seed})")
    print(HEADER)
    for s in (float(x) for x in a.scales.split(",")):
        print(row(f"noise x{s:g}", scaled_noise(base, s), a.timeout), flush=True)
    paper = load_scenario("corridor_paper").with_planning(poses=a.poses)
    print(f"\n2. corridor_paper.yaml (the paper's noise and sensor), k-sigma varied (m = {a.poses}, "
          f"seed {paper.planning.seed})")
    print(HEADER)
    for k in (float(x) for x in a.k.split(",")):
        print(row(f"k = {k:g}", dataclasses.replace(paper, safety=Safety(k_sigma=k)), a.timeout), flush=True)


if __name__ == "__main__":
    main()
