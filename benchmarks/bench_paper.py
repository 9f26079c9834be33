"""The paper's evaluation (Table I, battery, scaling, modes, optimality gap) -> docs/results.md.

Run: ``python benchmarks/bench_paper.py [--smoke] [--repeat N] [--timeout S] [-o FILE]`` -- the same
options as ``tmpgen bench`` (this script only calls it; the work is in :mod:`tmpgen.report.bench`).
"""

from __future__ import annotations

from tmpgen.cli.bench import bench

if __name__ == "__main__":
    bench(prog_name="bench_paper.py")
