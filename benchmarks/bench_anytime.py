"""ENHSP's guided anytime loop (the default ``tmpgen solve``) against the exact planner on the
belief-binding scenarios: status, time end to end, rounds, cost J = dist + w tr, gap.

    python benchmarks/bench_anytime.py [--poses 40 200] [--timeout 60] [--scenarios ...] [--once]

Each cell is :func:`tmpgen.pipeline.run` (build, pre-checks, solve, validate) from the scenario
with ``--poses m``, timed end to end.  ENHSP: the anytime loop (``result.anytime``: the best
cost, its proven lower bound, the rounds); ``--once`` adds the single WAStar+hadd run of the
flavour's default parameters.  exact: ``--planner exact`` (the optimum).  ``gap`` = J_enhsp /
J_exact - 1.  The verdict is the validator's (FLAWED: the ellipse check, while the collision chance
constraint is off by default).  Prints the machine load (``os.getloadavg``) before each cell.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

SCENARIOS = ("detour_hall", "detour_hall_battery", "detour_hall_battery_low", "two_rooms", "corridor_paper")


def cell(name: str, poses: int, planner: str, timeout: float, anytime: bool = True) -> dict:
    from tmpgen.pipeline import run

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        done = run(name, output=tmp, planner=planner, timeout=timeout, poses=poses, anytime=anytime)
        wall = time.perf_counter() - t0
    r = done.result
    a = r.anytime or {}
    cost = a.get("cost") if planner == "enhsp" else r.stats.get("cost")
    if cost is None and planner == "enhsp" and r.plan is not None:
        cost = None  # a single run: J from the plan's distance and trace
        if r.trace_at_goal is not None and "total-dist" in r.final_state:
            cost = r.final_state["total-dist"] + done.compiled.model.options.trace_weight * r.trace_at_goal
    v = r.validation or {}
    flawed = (v.get("details") or {}).get("flawed")
    verdict = "-" if not v else "valid" if v.get("ok") else "FLAWED" if flawed else "invalid"
    return {"status": r.status.value if r.plan is None or r.status.value != "invalid" else "solved",
            "wall": wall, "solve": done.solve_s, "cost": cost, "lower": a.get("lower_bound"),
            "rounds": len(a.get("rounds", [])) if a else None, "nodes": r.stats.get("expanded"), "verdict": verdict,
            "load": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, nargs="+", default=[40])
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--once", action="store_true", help="also the single WAStar+hadd run")
    a = ap.parse_args()

    import unified_planning.environment as upe

    upe.get_environment().credits_stream = None
    print(f"timeout {a.timeout:g} s per planner; load (1 min) before each cell in the last column")
    print("| scenario | m | planner | status | end to end [s] | solve [s] | rounds | nodes/labels | J | lower bound "
          "| gap to exact | verdict | load |")
    print("|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    for m in a.poses:
        for name in a.scenarios:
            runs = [("exact", "exact", True), ("enhsp anytime", "enhsp", True)]
            if a.once:
                runs.append(("enhsp once", "enhsp", False))
            out = {}
            for label, planner, anytime in runs:
                load = os.getloadavg()[0]
                c = cell(name, m, planner, a.timeout, anytime)
                c["load"] = load
                out[label] = c
                ref = out["exact"]["cost"]
                gap = (f"{100 * (c['cost'] / ref - 1):.2f} %" if c["cost"] is not None and ref else "-")

                def f(x, fmt):
                    return "-" if x is None else format(x, fmt)

                print(f"| {name} | {m} | {label} | {c['status']} | {c['wall']:.1f} | {c['solve']:.1f} "
                      f"| {f(c['rounds'], 'd')} | {f(c['nodes'], '.0f')} | {f(c['cost'], '.4f')} "
                      f"| {f(c['lower'], '.4f')} | {gap if label != 'exact' else '-'} | {c['verdict']} "
                      f"| {c['load']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
