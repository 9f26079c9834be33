"""Time `tmpgen simulate` on a solved plan: load, Monte Carlo, figure.

    python benchmarks/bench_simulate.py [--scenario corridor] [--planner exact] [--runs 100 1000 10000]

Solves the scenario once (``tmpgen solve SCENARIO -o TMP --planner ...``), then times, per row:
  load       tmpgen.check.execution.load_execution (names.json, roadmap, plan, the planned EKF)
  simulate   tmpgen.check.execution.simulate_plan (RUNS runs, seed 0, chunks of CHUNK runs)
  figure     simulation_figure + PNG bytes
and prints the collision rate and mean NEES of each row (same seed: a row is reproducible).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="corridor")
    ap.add_argument("--planner", default="exact", choices=["exact", "enhsp"])
    ap.add_argument("--runs", type=int, nargs="+", default=[100, 1000, 10000])
    ap.add_argument("--dir", default=None, help="an existing solved directory (skips the solve)")
    a = ap.parse_args()

    from click.testing import CliRunner

    from tmpgen.cli import cli
    from tmpgen.report.plotting import figure_bytes
    from tmpgen.check.execution import CHUNK, load_execution, simulate_plan
    from tmpgen.report.simulation import simulation_figure

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(a.dir) if a.dir else Path(tmp) / "solved"
        if not a.dir:
            res = CliRunner().invoke(cli, ["solve", a.scenario, "-o", str(d), "--planner", a.planner])
            if res.exit_code != 0:
                raise SystemExit(f"solve failed: {res.output}")
        load1 = os.getloadavg()[0]
        print(f"{a.scenario}, planner {a.planner}, chunks of {CHUNK} runs; load average {load1:.1f} "
              f"on {os.cpu_count()} cores (other jobs share the machine)")
        print("| runs | steps | load s | simulate s | runs/s | figure s | collision rate | mean NEES |")
        print("|---|---|---|---|---|---|---|---|")
        for runs in a.runs:
            t0 = time.perf_counter()
            ex = load_execution(d)
            t1 = time.perf_counter()
            s = simulate_plan(ex, runs=runs, seed=0)
            t2 = time.perf_counter()
            figure_bytes(simulation_figure(ex, s), "png")
            t3 = time.perf_counter()
            print(f"| {runs} | {ex.n_steps} | {t1 - t0:.3f} | {t2 - t1:.3f} | {runs / (t2 - t1):.0f} | {t3 - t2:.3f} | "
                  f"{s.collision_rate} | {s.nees_mean.value:.2f} |")


if __name__ == "__main__":
    main()
