"""Benchmark of the attachment layer: time to build every edge table of a roadmap.

Prints a table (scenario, nodes, edges, steps, delta_trans, trace fit, seconds); targets: the
corridor roadmap (40 poses) < 0.2 s, a 1000-node roadmap < 10 s.  Also prints the trace-mode
error against the exact EKF along random roadmap paths (the numbers quoted in
docs/attachments.md).  Run:  python benchmarks/bench_attachments.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from tmpgen.attachments import EdgeCache, propagate_path, trace_path
from tmpgen.belief.belief import belief_model, edge_beliefs
from tmpgen.scenario.geometry import build_world
from tmpgen.roadmap.roadmap import detour_paths
from tmpgen.roadmap.sampling import sample_roadmap
from tmpgen.scenario.scenario import load_scenario


random_paths = detour_paths  # shortest paths under randomly scaled edge lengths


def timing_rows(quick: bool) -> list[tuple]:
    rows = []
    cases = [("corridor", 40, None), ("corridor", 40, 2.0), ("office", 1000, None)]
    if quick:
        cases = cases[:2]
    for name, poses, delta in cases:
        sc = load_scenario(name).with_planning(poses=poses)
        world = build_world(sc.map, sc.robot.radius)
        rm = sample_roadmap(sc, world)
        d = sc.planning.delta_trans if delta is None else delta
        for fit in ("family", "paths"):
            t, c = time.perf_counter(), time.process_time()
            tabs = edge_beliefs(sc, rm, world, d, cache=EdgeCache(belief_model(sc, world)), trace_fit=fit)
            dt, dc = time.perf_counter() - t, time.process_time() - c
            t = time.perf_counter()
            steps = sum(len(eb.steps) for eb in tabs.values())  # materialise every StepBelief
            ds = time.perf_counter() - t
            rows.append((name, len(rm.nodes), len(rm.edges), steps, d, fit, dt, dc, ds))
    return rows


LOW_TRACE = 0.25  # paths whose exact goal trace is at most this (the paper's eta is 0.2)


def error_rows(seeds: range, n_paths: int) -> list[tuple]:
    rows = []
    base = load_scenario("corridor")
    for delta in (0.5, 1.0, 2.0, 3.0):
        for fit in ("family", "paths"):
            errs, best, low = [], [], []
            for seed in seeds:
                sc = base.with_planning(seed=seed, delta=delta)
                world = build_world(sc.map, sc.robot.radius)
                rm = sample_roadmap(sc, world)
                tabs = edge_beliefs(sc, rm, world, trace_fit=fit)
                S0 = sc.belief.Sigma0
                e_seed, ex_seed = [], []
                for p in random_paths(rm, n_paths, 1000 + seed):
                    ebs = [tabs[k] for k in zip(p, p[1:])]
                    ex = float(np.trace(propagate_path(S0, ebs)[-1]))
                    e_seed.append(abs(trace_path(float(np.trace(S0)), ebs)[-1] - ex) / ex)
                    ex_seed.append(ex)
                errs += e_seed
                order = np.argsort(ex_seed)[: max(1, n_paths // 10)]
                best += [e_seed[i] for i in order]
                low += [e for e, x in zip(e_seed, ex_seed) if x <= LOW_TRACE]
            rows.append((delta, fit, len(errs), float(np.max(errs)), float(np.mean(errs)),
                         float(np.quantile(errs, 0.9)), float(np.max(best)), float(np.mean(best)),
                         len(low), float(np.max(low)) if low else math.nan, float(np.mean(low)) if low else math.nan))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 1000-node roadmap, fewer error paths")
    args = ap.parse_args()
    print("edge tables: wall / CPU seconds of edge_beliefs (all tables incl. the trace fit; 'paths' adds the")
    print("arrival priors), then the wall seconds to materialise every StepBelief object (built lazily)")
    print(f"{'scenario':10} {'nodes':>6} {'edges':>7} {'steps':>7} {'delta':>6} {'fit':>7} {'wall':>8} {'cpu':>8} {'steps s':>8}")
    for r in timing_rows(args.quick):
        print(f"{r[0]:10} {r[1]:6d} {r[2]:7d} {r[3]:7d} {r[4]:6.2f} {r[5]:>7} {r[6]:8.3f} {r[7]:8.3f} {r[8]:8.3f}")
    seeds = range(1, 3) if args.quick else range(1, 6)
    n_paths = 60 if args.quick else 200
    print()
    print(f"trace mode vs exact EKF, goal trace relative error, corridor, seeds {seeds.start}..{seeds.stop - 1}, "
          f"{n_paths} random paths per roadmap; 'best10%' = the 10 % of paths with the lowest exact goal trace")
    print(f"{'delta':>6} {'fit':>7} {'paths':>6} {'max':>7} {'mean':>7} {'p90':>7} {'best10% max':>12} "
          f"{'best10% mean':>13} {'n(tr<=' + str(LOW_TRACE) + ')':>11} {'max':>7} {'mean':>7}")
    for r in error_rows(seeds, n_paths):
        print(f"{r[0]:6.2f} {r[1]:>7} {r[2]:6d} {r[3]:7.3f} {r[4]:7.3f} {r[5]:7.3f} {r[6]:12.3f} {r[7]:13.3f} "
              f"{r[8]:11d} {r[9]:7.3f} {r[10]:7.3f}")


if __name__ == "__main__":
    main()
