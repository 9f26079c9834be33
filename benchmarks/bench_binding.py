"""Safety-binding tasks (issue 25, point 2): prints tables, asserts nothing.

    python benchmarks/bench_binding.py [--timeout 60] [--seeds 0-7] [--no-ring] [--no-random] [--no-hall]
                                       [--runs 200] [-o DIR]

Rows: the ring hall (``tests/data/ring_hall.yaml``: only the chance constraint forces the loop)
at m = 45 and 200, the random maps of ``benchmarks/random_maps.py`` (m = 40, eta 0.15) for each
seed, and ``detour_hall`` at m = 200.  For each, ``tmpgen solve`` end to end with the exact
planner and with the default (ENHSP) planner (time, J, verdict, labels / nodes, result.json's
numbers), then the exact search alone on the compiled task with and without the safe-finish
bound (``search(..., safe=True)``, tmpgen.planners.exact.safe), and ``tmpgen simulate`` on every
plan produced (executed eta and collision rates against the plan's own numbers).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).resolve().parent
RING = HERE.parent / "tests" / "data" / "ring_hall.yaml"
sys.path.insert(0, str(HERE))


def solve(scenario: str, out: Path, planner: str, poses: int | None, timeout: float) -> dict:
    cmd = ["tmpgen", "solve", scenario, "-o", str(out), "--timeout", str(timeout), "--no-execute", "--quiet"]
    if planner != "enhsp":
        cmd += ["--planner", planner]
    if poses is not None:
        cmd += ["--poses", str(poses)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    try:
        d = json.loads((out / "result.json").read_text())
    except (OSError, ValueError):
        d = {}
    st = d.get("stats", {}) or {}
    ver = ((d.get("validation") or {}).get("verdict")) or "-"
    return {"rc": p.returncode, "wall": wall, "status": d.get("status", "?"), "verdict": ver,
            "J": st.get("cost"), "work": st.get("expanded"), "dir": out}


def simulate(out: Path, runs: int) -> str:
    p = subprocess.run(["tmpgen", "simulate", str(out), "--runs", str(runs), "--json", "--no-plot"],
                       capture_output=True, text=True)
    try:
        d = json.loads(p.stdout)
    except ValueError:
        return "-"
    def v(key: str) -> float:
        x = d.get(key)
        return float(x["value"] if isinstance(x, dict) else x)

    return (f"planned tr {v('planned_trace'):.4f}, executed tr {v('final_trace'):.4f}, eta rate {v('eta_rate'):.2f}, "
            f"collisions {v('collision_rate'):.3f}")


def exact_alone(scenario: str, poses: int | None, timeout: float) -> list[str]:
    from tmpgen import load_scenario
    from tmpgen.compiler.compiler import compile
    from tmpgen.compiler.encoding import CompileOptions
    from tmpgen.planners.exact import SearchLimit, compiled_problem, search

    sc = load_scenario(scenario)
    if poses is not None:
        sc = replace(sc, planning=replace(sc.planning, poses=poses))
    p = compiled_problem(compile(sc, options=CompileOptions(flavour="numeric")))
    cells = []
    for safe in (False, True):
        t0 = time.perf_counter()
        try:
            r = search(p, timeout=timeout, epsilon=0.0, safe=safe)
            cells.append(f"{time.perf_counter() - t0:.2f} s, {r.expanded} labels, "
                         f"{'J %.4f' % r.cost if r.cost is not None else 'unsolvable'}")
        except SearchLimit:
            cells.append(f"timeout {timeout:g} s")
    return cells


def fmt(x: object) -> str:
    return "-" if x is None else (f"{x:.4f}" if isinstance(x, float) else str(x))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--seeds", default="0-7")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--no-ring", action="store_true")
    ap.add_argument("--no-random", action="store_true")
    ap.add_argument("--no-hall", action="store_true")
    ap.add_argument("--no-alone", action="store_true", help="skip the exact search alone (safe on / off)")
    ap.add_argument("-o", "--output", default="/tmp/bench_binding")
    a = ap.parse_args()
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    tasks: list[tuple[str, str, int | None]] = []
    if not a.no_ring:
        tasks += [("ring_hall", str(RING), 45), ("ring_hall", str(RING), 200)]
    if not a.no_random:
        from random_maps import write_scenario

        lo, hi = (int(x) for x in a.seeds.split("-"))
        tasks += [(f"random_{s}", str(write_scenario(s, out / "maps")), None) for s in range(lo, hi + 1)]
    if not a.no_hall:
        tasks += [("detour_hall", "detour_hall", 200)]
    print("| task | m | planner | status | verdict | end to end [s] | J | labels / nodes | simulate |")
    print("|---|---:|---|---|---|---:|---:|---:|---|")
    alone = []
    for name, path, m in tasks:
        for planner in ("exact", "enhsp"):
            d = out / f"{name}_{m}_{planner}"
            r = solve(path, d, planner, m, a.timeout)
            sim = simulate(d, a.runs) if r["status"] == "solved" else "-"
            print(f"| {name} | {m or 40} | {planner} | {r['status']} | {r['verdict']} | {r['wall']:.1f} | {fmt(r['J'])} "
                  f"| {fmt(r['work'])} | {sim} |", flush=True)
        if not a.no_alone:
            alone.append((name, m, exact_alone(path, m, a.timeout)))
    if alone:
        print("\n| task | m | exact search, epsilon 0 | with the safe-finish bound |")
        print("|---|---:|---|---|")
        for name, m, cells in alone:
            print(f"| {name} | {m or 40} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
