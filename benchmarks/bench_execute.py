"""What the execution check costs a solve (issue 24, point 2: under 5 s on the corridor at m = 40).

    python benchmarks/bench_execute.py [--tasks corridor detour_lanes] [--planner enhsp] [--runs 200]
                                       [--repeat 3] [--poses 40]

Per task: ``tmpgen.run(SCENARIO, output=TMP, ...)`` -- build, solve, validate, write, what ``tmpgen
solve SCENARIO -o TMP`` runs -- without the execution check (``execute=False``, i.e.
``--no-execute``) and with it (``runs`` seeded runs, the default 200), ``--repeat`` times each,
alternating (median wall times; one warm-up solve first, so imports and the JVM's first start are
not charged to either side).  Printed: the end-to-end times, their difference, the check's own
time (``result.json``'s ``execution.seconds``: the plan's execution built from the compiled task
and the Monte Carlo runs), the verdict and the executed rates.  A table, not a timed test: the
machine is shared (its load average is printed).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=["corridor", "detour_lanes"])
    ap.add_argument("--planner", default="enhsp", choices=["enhsp", "exact"])
    ap.add_argument("--runs", type=int, default=None, help="execution runs (default: tmpgen solve's)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--poses", type=int, default=40)
    a = ap.parse_args()

    from unified_planning.environment import get_environment

    from tmpgen.arguments import EXECUTE_RUNS
    from tmpgen.pipeline import run

    get_environment().credits_stream = None
    runs = a.runs or EXECUTE_RUNS
    with tempfile.TemporaryDirectory() as tmp:
        run(a.tasks[0], output=Path(tmp) / "warm", planner=a.planner, poses=a.poses)  # imports, first JVM
        print(f"planner {a.planner}, m = {a.poses}, {runs} execution runs, median of {a.repeat}; load average "
              f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (other jobs share the machine)")
        print("| task | solve without execution [s] | solve with execution [s] | added [s] | check [s] | runs | "
              "verdict | executed within eta | executed collisions |")
        print("|---|---:|---:|---:|---:|---:|---|---:|---:|")
        for task in a.tasks:
            off, on, check = [], [], []
            last = None
            for i in range(a.repeat):
                for execute in (False, True):
                    t0 = time.perf_counter()
                    done = run(task, output=Path(tmp) / f"{task}-{i}-{execute}", planner=a.planner, poses=a.poses,
                               execute=execute, runs=runs)
                    (on if execute else off).append(time.perf_counter() - t0)
                    if execute:
                        last = done
                        ex = done.result.execution
                        check.append(ex["seconds"] if ex else 0.0)
            assert last is not None
            ex = last.result.execution
            iv = lambda d: "-" if not d else f"{d['value']:.3f} [{d['lo']:.3f}, {d['hi']:.3f}]"  # noqa: E731
            label = last.verdict.label if last.verdict is not None else last.status.value
            m_off, m_on = statistics.median(off), statistics.median(on)
            print(f"| {task} | {m_off:.2f} | {m_on:.2f} | {m_on - m_off:+.2f} | {statistics.median(check):.2f} | "
                  f"{runs if ex else '-'} | {label} | {iv(ex and ex['eta_rate'])} | "
                  f"{iv(ex and ex['collision_rate'])} |")


if __name__ == "__main__":
    main()
