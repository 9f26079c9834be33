"""Sampling speed: median wall time of ``sample_roadmap`` over 5 runs per (scenario, m).

Run: ``python benchmarks/bench_sampling.py`` (optionally ``--runs N``).  The world geometry is
built once per scenario and timed separately; each run uses the scenario's seed, so every run
samples the same roadmap.  Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import time

from tmpgen.geometry import build_world
from tmpgen.sampling import landmark_share, sample_roadmap
from tmpgen.scenario import load_scenario

CASES = [("corridor", 40), ("corridor", 200), ("office", 60), ("office", 1000),
         ("ros_warehouse", 60), ("ros_warehouse", 1000)]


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
        times = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            rm = sample_roadmap(s, world)
            times.append(time.perf_counter() - t0)
        print(f"| {name} | {m} | {t_world:.3f} | {statistics.median(times):.3f} | "
              f"{len(rm.edges) // 2} | {landmark_share(rm):.2f} |")


if __name__ == "__main__":
    main()
