"""Injected turn variance along roadmap paths (docs/attachments.md, "The move").

For each bundled scenario: the sum over the planning tables' steps of rot1^2 + rot2^2 along the
shortest s -> g path and along 50 random detours (``roadmap.detour_paths``, seed 1), against the
paths' own turns (from mu0's heading onto the first edge, one turn per node, onto the goal's
heading).  Prints a markdown table.  Usage: python benchmarks/bench_turns.py [scenario ...]
"""

from __future__ import annotations

import math
import sys

from tmpgen.attachments.sensing import wrap_angle
from tmpgen.belief.belief import edge_beliefs
from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import detour_paths, shortest_path
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import load_scenario


def main(names: list[str]) -> None:
    print("| scenario | path | real rad^2 | injected rad^2 | ratio |")
    print("|---|---|---|---|---|")
    for name in names:
        sc = load_scenario(name)
        world = build_world(sc.map, sc.robot.radius)
        rm = sample_roadmap(sc, world)
        tabs = edge_beliefs(sc, rm, world)
        paths = [shortest_path(rm, lambda e: e.length)] + detour_paths(rm, 50, 1)
        for label, ps in (("shortest", paths[:1]), ("detours", paths[1:])):
            injected = real = 0.0
            for p in ps:
                th = float(sc.start[2])
                for a, b in zip(p, p[1:]):
                    injected += sum(st.u[0] ** 2 + st.u[2] ** 2 for st in tabs[(a, b)].steps)
                    h = math.atan2(rm.nodes[b].y - rm.nodes[a].y, rm.nodes[b].x - rm.nodes[a].x)
                    real += wrap_angle(h - th) ** 2
                    th = h
                real += wrap_angle(float(sc.goal[2]) - th) ** 2
            print(f"| {name} | {label} | {real / len(ps):.3f} | {injected / len(ps):.3f} | {injected / real:.2f} |")


if __name__ == "__main__":
    main(sys.argv[1:] or ["corridor", "office", "ros_warehouse"])
