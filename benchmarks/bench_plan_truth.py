"""Planned against executed (issue 24, point 4): solve each scenario with tmpgen's default
pipeline, execute the plan ``--runs`` times in the simulated world (``tmpgen.check.execution``) and print
one Markdown row per task: the verdict, the planned goal trace, the executed mean arrival trace
and its ratio to the plan, the executed rate of arriving within eta (Wilson 95 % interval), the
collision rate and the measurements the robust EKF drops on the plan.

    python benchmarks/bench_plan_truth.py                       # bundled suite, paper's sensing
    python benchmarks/bench_plan_truth.py --robust              # the same with sensor.robust: true
    python benchmarks/bench_plan_truth.py --random 8 --runs 500 # plus 8 random maps (random_maps.py)
    python benchmarks/bench_plan_truth.py --planner exact       # the exact planner instead of ENHSP
    python benchmarks/bench_plan_truth.py --replan              # tmpgen solve's default (FRAGILE -> robust)

Each task is solved in a temporary directory (``--keep DIR`` keeps them).  A scenario copy that
only switches ``sensor.robust`` is written beside it as ``extends:`` of the bundled one.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: The bundled tasks with a goal certainty (eta) whose plans the floors speak of.
SUITE = ("corridor", "corridor_paper", "detour_lanes", "detour_lanes_battery", "detour_hall", "two_rooms")


def _scenario_file(name: str, folder: Path, robust: bool) -> Path:
    p = folder / f"{name}-{'robust' if robust else 'nominal'}.yaml"
    p.write_text(f"extends: {name}\nname: {name}\nsensor: {{robust: {'true' if robust else 'false'}}}\n")
    return p


def _row(label: str, path: Path, out: Path, runs: int, timeout: float, planner: str = "enhsp",
         replan: bool = False) -> str:
    from tmpgen.errors import TmpgenError
    from tmpgen.pipeline import run
    from tmpgen.check.execution import load_execution, simulate_plan

    t0 = time.monotonic()
    try:
        done = run(str(path), output=out, timeout=timeout, planner=planner, robust_replan=replan)
    except TmpgenError as exc:
        return f"| {label} | error: {str(exc)[:80]} | | | | | | | |"
    took = time.monotonic() - t0
    verdict = done.result.status.value
    if done.verdict is not None:
        verdict = done.verdict.label  # VALID, FRAGILE, FLAWED or INVALID
    if done.exit_code not in (0, 4):
        return f"| {label} | {verdict} (exit {done.exit_code}) | {took:.1f} | | | | | | |"
    ex = load_execution(out)
    s = simulate_plan(ex, runs=runs, seed=0)
    dropped = int(done.verdict.numbers.get("measurements_dropped", 0)) if done.verdict is not None else 0
    eta = "" if s.eta_rate is None else f"{s.eta_rate.value:.3f} [{s.eta_rate.lo:.3f}, {s.eta_rate.hi:.3f}]"
    ratio = s.final_trace.value / s.planned_trace if s.planned_trace > 0 else float("nan")
    return (f"| {label} | {verdict} | {took:.1f} | {s.planned_trace:.4f} | {s.final_trace.value:.4f} | "
            f"{ratio:.2f} | {eta} | {s.collision_rate.value:.3f} | {dropped} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robust", action="store_true", help="plan with sensor.robust: true")
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--random", type=int, default=0, help="also this many random maps (seeds 0..N-1)")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--only", nargs="*", default=None, help="bundled scenarios to run (default: the suite)")
    ap.add_argument("--keep", type=Path, default=None)
    ap.add_argument("--planner", default="enhsp", help="enhsp (default) or exact")
    ap.add_argument("--replan", action="store_true",
                    help="tmpgen solve's default: a FRAGILE plan is planned again with robust sensing")
    a = ap.parse_args(argv)
    from unified_planning.environment import get_environment

    import yaml
    from random_maps import random_scenario

    get_environment().credits_stream = None

    work = a.keep if a.keep is not None else Path(tempfile.mkdtemp(prefix="plan-truth-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"sensing: {'robust' if a.robust else 'nominal (the paper)'}; planner {a.planner}{'; FRAGILE re-planned robust' if a.replan else ''}; {a.runs} executions per plan\n")
    print("| task | verdict | solve [s] | planned trace | executed trace | ratio | within eta | collisions | dropped |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in (a.only if a.only is not None else SUITE):
        print(_row(name, _scenario_file(name, work, a.robust), work / "out" / name, a.runs, a.timeout, a.planner, a.replan), flush=True)
    for seed in range(a.random):
        doc = random_scenario(seed)
        doc["sensor"]["robust"] = bool(a.robust)
        p = work / f"random-{seed}.yaml"
        p.write_text(yaml.safe_dump(doc, sort_keys=False))
        print(_row(f"random-{seed}", p, work / "out" / f"random-{seed}", a.runs, a.timeout, a.planner, a.replan), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
