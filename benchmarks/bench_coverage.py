"""Roadmap coverage of the sampler (docs/scenario.md, planning.sampler): per bundled scenario and
seed, the poses in every landmark's visible region (sensor range and line of sight, any heading),
and for the detour hall whether a route through the landmark lane exists (the roadmap without
the short lane's poses still joins s and g).  Prints a markdown table.

Usage: python benchmarks/bench_coverage.py [poses|-] [seeds]   (-: the scenarios' own poses)
"""

from __future__ import annotations

import dataclasses
import math
import sys

from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import shortest_from_start
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import load_scenario


def main(poses: int | None, seeds: int) -> None:
    print("| scenario | m | seed | poses per landmark region (fewest: landmark) | landmark-lane route |")
    print("|---|---:|---:|---|---|")
    for name in ("corridor", "office", "ros_warehouse", "detour_hall"):
        for seed in range(seeds):
            sc = load_scenario(name).with_planning(seed=seed, poses=poses)
            world = build_world(sc.map, sc.robot.radius)
            rm = sample_roadmap(sc, world)
            count = {lm.name: sum(1 for nd in rm.nodes if math.hypot(nd.x - lm.x, nd.y - lm.y) <= sc.sensor.range
                                  and world.line_of_sight(nd.xy, (lm.x, lm.y))) for lm in sc.landmarks}
            low = min(count, key=lambda k: (count[k], k))
            lane = "-"
            if name == "detour_hall":
                south = {i for i, nd in enumerate(rm.nodes) if nd.y < 2.5 and 3 < nd.x < 13}
                rm2 = dataclasses.replace(rm, edges=tuple(e for e in rm.edges if e.source not in south
                                                          and e.target not in south))
                lane = "yes" if rm.goal in shortest_from_start(rm2, lambda e: e.length)[0] else "no"
            print(f"| {name} | {len(rm.nodes)} | {seed} | {count[low]} ({low}) | {lane} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1] != "-" else None, int(sys.argv[2]) if len(sys.argv) > 2 else 5)
