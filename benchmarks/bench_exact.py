"""Benchmark of the exact planner (``tmpgen.planners.exact``): prints tables, asserts nothing.

    python benchmarks/bench_exact.py [--big-poses 400] [--weight 1.0] [--no-big] [--no-corridor]
                                     [--hall-poses 40,60,200,400] [--no-hall] [--scenarios A,B]
                                     [--chance] [--no-exact0] [--timeout 300]

Tables:

1. the corridor (``scenarios/corridor.yaml``, m = 40) at every Table I setting (Delta 0.5, 1, 2, 3
   x dFactor 1, 2), both timings (``steps``: the compiled PDDL model, ``continuous``: edges take
   length / dFactor), then a ``--big-poses`` roadmap of the same corridor;
2. eta binding: the 16 x 8 m hall (a block splits it in two lanes; the short south lane sees no
   landmark, the long north lane passes three; eta between the two lanes' goal traces), on a
   seeded *uniform* roadmap of m poses (every region gets poses, whatever the RRT sampler does),
   at each ``--hall-poses``; the search with epsilon 0 (optimal) and 1e-3; then the eta pre-check
   on the infeasible variants (eta below every route; a battery that allows the short lane but
   not the detour), and the distance / trace front at m = 40;
3. ``--scenarios``: bundled scenarios by name (e.g. the belief-binding suite), with their own
   sampler, at each ``--hall-poses``: pre-check and exact search.

``tables`` is the time of ``tmpgen.belief.belief.edge_beliefs`` (the EKF tables, shared with the
compiler), ``search`` the time of the search alone, including its finish bounds (what the speed
floors are about), ``total`` that of ``exact_plan`` given the tables (the search plus building the
edge transitions).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np
import shapely
import yaml

from tmpgen.attachments.sensing import visible_landmarks
from tmpgen.belief.belief import edge_beliefs
from tmpgen.scenario.geometry import build_world, with_clearance
from tmpgen.names import Name
from tmpgen.belief.chance import roadmap_chance
from tmpgen.planners.exact import EPSILON, EXACT_LABELS, SearchLimit, exact_front, exact_plan
from tmpgen.check.precheck import eta_precheck
from tmpgen.roadmap.roadmap import Node, Roadmap
from tmpgen.roadmap.sampling import roadmap_edges, sample_roadmap
from tmpgen.scenario.scenario import Battery, load_scenario, scenario_from_dict

HEADER = (f"{'roadmap':>10} {'Delta':>5} {'dF':>3} {'timing':>10} {'edges':>6} {'tables s':>8} {'search s':>8} {'total s':>7} "
          f"{'expanded':>8} {'generated':>9} {'status':>10} {'cost':>9} {'dist':>8} {'trace':>8} {'time':>6} {'hops':>4} "
          f"{'gap<=':>7}")
#: Per-run time limit [s] (``--timeout``).
TIMEOUT = [300.0]

#: The eta-binding hall of issue 15: 16 x 8 m, short lane without landmarks, long lane past three.
HALL = """
name: hall
map:
  boundary: [[0, 0], [16, 0], [16, 8], [0, 8]]
  obstacles:
    - {name: block, polygon: [[3, 2.6], [13, 2.6], [13, 5.2], [3, 5.2]]}
robot: {radius: 0.2, speed: 0.5, noise: {trans: 0.004, drift: 0.00015, turn: 0.001}}
sensor: {range: 2.5, fov_deg: 270, range_std: 0.05, bearing_std_deg: 1.5}
landmarks:
  - {name: lm1, x: 4.5, y: 7.6}
  - {name: lm2, x: 8.0, y: 7.6}
  - {name: lm3, x: 11.5, y: 7.6}
belief: {mu0: [1.0, 1.3, 0.0], sigma0: [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]}
goal: [15.0, 1.3, 0.0]
planning: {poses: 40, delta: 1.0, dfactor: 1, horizon: 40, eta: 0.25, seed: 0,
           sampler: {clearance: 0.3, connect_radius: 4.0}}
"""
#: A battery that allows the short lane (about 15 time units) but not the detour (25 or more) at 40 %.
HALL_BATTERY = Battery(charge=40.0, k=0.0135, c0=101.0, threshold=20.0)


def uniform_roadmap(sc, world, m: int, seed: int, k: int = 12) -> Roadmap:
    """m poses (s, g and m - 2 uniform samples of the clearance-shrunk free space, >= 0.3 m apart,
    heading 0), joined like the sampler joins its poses (``roadmap_edges``, k nearest)."""
    safe = with_clearance(world, sc.planning.sampler.clearance, (sc.start[:2], sc.goal[:2]))
    rng = np.random.default_rng(seed)
    minx, miny, maxx, maxy = safe.safe.bounds
    pts = [tuple(sc.start[:2]), tuple(sc.goal[:2])]
    while len(pts) < m:
        q = (float(rng.uniform(minx, maxx)), float(rng.uniform(miny, maxy)))
        if shapely.covers(safe.safe, shapely.Point(q)) and min(math.dist(q, p) for p in pts) > 0.3:
            pts.append(q)
    lms = [(lm.x, lm.y) for lm in sc.landmarks]
    nodes = []
    for i, (x, y) in enumerate(pts):
        seen = visible_landmarks((x, y, 0.0), lms, sc.sensor.range, sc.sensor.fov, world.line_of_sight)
        nodes.append(Node(Name("s" if i == 0 else "g" if i == 1 else f"wp{i - 1}"), x, y, 0.0,
                          tuple(sorted(sc.landmarks[j].name for j in seen))))
    edges = roadmap_edges(safe, np.array(pts), sc.planning.sampler.connect_radius, max_neighbours=k)
    return Roadmap(scenario=sc.name, seed=seed, nodes=tuple(nodes), edges=edges, start=0, goal=1)


def row(name: str, sc, rm, world, timing: str, weight: float, tables: dict, t_tables: float,
        epsilon: float = 0.0, exact_labels: int | None = None, chance=None) -> str:
    """One run of ``exact_plan``; ``epsilon``/``exact_labels`` as in ``exact.astar.search`` (the
    engine's default schedule: ``EPSILON``, ``EXACT_LABELS``); status ``optimal``, or ``eps`` with
    the a-posteriori gap bound."""
    t0 = time.perf_counter()
    try:
        r = exact_plan(sc, rm, trace_weight=weight, tables=tables, timing=timing, epsilon=epsilon,
                       exact_labels=exact_labels, timeout=TIMEOUT[0], chance=chance)
    except SearchLimit as exc:
        return f"{name:>10} {'':>5} {'':>3} {timing:>10} {len(rm.edges):6d}  eps {epsilon:g}: {exc}"
    total = time.perf_counter() - t0
    p = sc.planning
    if r.solved:
        tail = (f"{'optimal' if r.optimal else f'eps {r.epsilon:g}':>10} {r.cost:9.4f} {r.distance:8.3f} {r.trace:8.4f} "
                f"{r.time:6.2f} {len(r.path) - 2:4d} {r.gap_bound:7.4f}")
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


def _timed_tables(sc, rm, world) -> tuple[dict, float]:
    t0 = time.perf_counter()
    tables = edge_beliefs(sc, rm, world, sc.planning.delta_trans)
    return tables, time.perf_counter() - t0


def _precheck_row(name: str, sc, rm, tables: dict, t_tables: float, chance=None) -> str:
    c = eta_precheck(sc, rm, tables, chance=chance)
    if c is None:
        return f"{name:>22} m={len(rm.nodes):<4} no eta"
    verdict = "feasible?" if c.feasible else "PROVED"
    return (f"{name:>22} m={len(rm.nodes):<4} tables {t_tables:6.2f} s  pre-check {c.seconds:6.2f} s  "
            f"{verdict:>9}  {c.reason}")


def hall(poses: list[int], weight: float) -> None:
    base = scenario_from_dict(yaml.safe_load(HALL), source="bench-hall.yaml")
    world = build_world(base.map, base.robot.radius)
    print(f"\neta-binding hall (eta {base.planning.eta}, weight {weight}, uniform roadmaps, seed 0)")
    print(HEADER)
    for m in poses:
        rm = uniform_roadmap(base, world, m, seed=0)
        tables, t_tables = _timed_tables(base, rm, world)
        for eps, first in ((0.0, None), (1e-3, None), (EPSILON, EXACT_LABELS)):
            print(row(f"m={m}", base, rm, world, "steps", weight, tables, t_tables, eps, first), flush=True)
    print("\ninfeasible variants: eta pre-check (sound bound), then the exact search's proof")
    for m in poses:
        rm = uniform_roadmap(base, world, m, seed=0)
        for label, sc in (("eta 0.10", base.with_planning(eta=0.10)),
                          ("battery 40 %, eta 0.25", dataclasses.replace(base, battery=HALL_BATTERY))):
            tables, t_tables = _timed_tables(sc, rm, world)
            print(_precheck_row(label, sc, rm, tables, t_tables), flush=True)
            if m <= 200:
                print(row(f"m={m}", sc, rm, world, "steps", weight, tables, t_tables), flush=True)
    rm = uniform_roadmap(base, world, 40, seed=0)
    free = dataclasses.replace(base, planning=dataclasses.replace(base.planning, eta=None))
    front = exact_front(free, rm, timeout=120.0)
    print(f"\ndistance / trace front without eta, m = 40 ({len(front.points)} points, {front.searches} searches, "
          f"{front.seconds:.2f} s, complete {front.complete}; the last search proves nothing lies below):")
    for q in front.points:
        print(f"  distance {q.distance:8.3f}  trace {q.trace:.4f}  hops {len(q.path) - 2}")


def scenarios(names: list[str], poses: list[int], weight: float, chance: bool = False, exact0: bool = True) -> None:
    """Bundled scenarios with their own sampler: the eta pre-check, the exact search (epsilon 0)
    and the engine's default schedule (exact within EXACT_LABELS labels, then EPSILON); with
    ``chance`` the collision chance constraint (``tmpgen.belief.chance.roadmap_chance``) on every edge;
    ``exact0`` False: the schedule's row alone."""
    for name in names:
        base = load_scenario(name)
        world = build_world(base.map, base.robot.radius)
        print(f"\n{name} (eta {base.planning.eta}, its own sampler, chance constraint {'on' if chance else 'off'})")
        print(HEADER)
        for m in poses:
            sc = base.with_planning(poses=m)
            rm = sample_roadmap(sc, world)
            tables, t_tables = _timed_tables(sc, rm, world)
            ch = None
            if chance:
                t0 = time.perf_counter()
                ch = roadmap_chance(sc, rm, world, tables)
                print(f"{'':>10} chance tables {time.perf_counter() - t0:.2f} s", flush=True)
            print(_precheck_row(name, sc, rm, tables, t_tables, ch), flush=True)
            if exact0:
                print(row(f"m={m}", sc, rm, world, "steps", weight, tables, t_tables, chance=ch), flush=True)
            print(row(f"m={m}", sc, rm, world, "steps", weight, tables, t_tables, EPSILON, EXACT_LABELS, ch), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big-poses", type=int, default=400)
    ap.add_argument("--weight", type=float, default=1.0, help="trace_weight of the cost (default 1)")
    ap.add_argument("--no-big", action="store_true")
    ap.add_argument("--no-corridor", action="store_true")
    ap.add_argument("--no-hall", action="store_true")
    ap.add_argument("--hall-poses", default="40,60,200,400")
    ap.add_argument("--scenarios", default="", help="comma-separated bundled scenarios (default none)")
    ap.add_argument("--chance", action="store_true", help="--scenarios with the collision chance constraint")
    ap.add_argument("--no-exact0", action="store_true", help="--scenarios: skip the epsilon-0 rows")
    ap.add_argument("--timeout", type=float, default=300.0, help="per-run time limit [s] (default 300)")
    a = ap.parse_args()
    TIMEOUT[0] = a.timeout
    poses = [int(x) for x in a.hall_poses.split(",") if x]
    if not a.no_corridor:
        base = load_scenario("corridor")
        world = build_world(base.map, base.robot.radius)
        rm = sample_roadmap(base, world)
        print(HEADER)
        _rows(base, rm, world, [(d, f) for f in (1.0, 2.0) for d in (0.5, 1.0, 2.0, 3.0)], a.weight)
        if not a.no_big:
            big = base.with_planning(poses=a.big_poses)
            _rows(big, sample_roadmap(big, world), world, [(1.0, 1.0), (1.0, 2.0)], a.weight)
    if not a.no_hall:
        hall(poses, a.weight)
    if a.scenarios:
        scenarios([s for s in a.scenarios.split(",") if s], poses, a.weight, a.chance, not a.no_exact0)


if __name__ == "__main__":
    main()
