"""Sampling speed: median wall time of ``sample_roadmap`` over 5 runs per (scenario, m).

Run: ``python benchmarks/bench_sampling.py`` (optionally ``--runs N``).  The world geometry is
built once per scenario and timed separately; each run uses the scenario's seed, so every run
samples the same roadmap.  Prints two Markdown tables: the speed table (scenario defaults,
``edges`` counts undirected pairs) and the corridor's directed edge counts with the default
``sampler.max_neighbours`` cap and without it (``max_neighbours: null``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import Roadmap
from tmpgen.roadmap.sampling import landmark_share, sample_roadmap
from tmpgen.scenario.scenario import Scenario, load_scenario

CASES = [("corridor", 40), ("corridor", 200), ("office", 60), ("office", 1000),
         ("ros_warehouse", 60), ("ros_warehouse", 1000)]
CAP_POSES = [40, 100, 200, 400]


def _timed(s: Scenario, world, runs: int) -> tuple[float, Roadmap]:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        rm = sample_roadmap(s, world)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), rm


def _without_cap(s: Scenario) -> Scenario:
    sampler = replace(s.planning.sampler, max_neighbours=None)
    return replace(s, planning=replace(s.planning, sampler=sampler))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    print("| scenario | m | world build [s] | sample_roadmap median [s] | edges | landmark-seeing share |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for name, m in CASES:
        s = load_scenario(name).with_planning(poses=m)
        t0 = time.perf_counter()
        world = build_world(s.map, s.robot.radius)
        t_world = time.perf_counter() - t0
        t, rm = _timed(s, world, args.runs)
        print(f"| {name} | {m} | {t_world:.3f} | {t:.3f} | {len(rm.edges) // 2} | {landmark_share(rm):.2f} |")

    base = load_scenario("corridor")
    world = build_world(base.map, base.robot.radius)
    k = base.planning.sampler.max_neighbours
    print()
    print(f"| corridor, m | directed edges, max_neighbours {k} | median [s] | "
          "directed edges, max_neighbours null | median [s] |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for m in CAP_POSES:
        s = base.with_planning(poses=m)
        t_cap, capped = _timed(s, world, args.runs)
        t_all, full = _timed(_without_cap(s), world, args.runs)
        print(f"| {m} | {len(capped.edges)} | {t_cap:.3f} | {len(full.edges)} | {t_all:.3f} |")


if __name__ == "__main__":
    main()
