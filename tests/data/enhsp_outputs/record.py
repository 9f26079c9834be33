"""Re-record the ENHSP outputs in this directory (run by hand, not by pytest).

    python tests/data/enhsp_outputs/record.py [CASE ...]

Each case ``NAME`` gives ``NAME.stdout``, ``NAME.stderr``, ``NAME.plan`` (the ``-sp`` file, when
ENHSP wrote one) and ``NAME.json`` (exit code, timeout flag, the expected tmpgen status, the
domain used).  The hand-made malformed cases (``bad-*``) are not recorded here; they are edited
copies of ``solved-pe`` and stay as they are.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from up_enhsp.enhsp_planner import ENHSP_JAR

from tmpgen.planners.runner import find_java, run_planner

HERE = Path(__file__).parent
PDDL = HERE / "pddl"

#: name -> (domain, problem, ENHSP params, timeout, java options, expected status)
CASES = {
    "solved-pe": ("robot3", "robot3", "-planner sat-hmrp -delta 1 -pe", 60, [], "solved"),
    "solved": ("robot3", "robot3", "-planner sat-hmrp -delta 1", 60, [], "solved"),
    "solved-numeric": ("robot3n", "robot3n", "-s WAStar -h hadd", 60, [], "solved"),
    "unsolvable": ("robot3", "robot3-noedge", "-planner sat-hmrp -delta 1", 60, [], "unsolvable"),
    "crash-extract-plan": ("robot3-arrive-event", "robot3-arrive-event", "-planner sat-hmrp -delta 1", 60, [],
                           "crash"),
    "grammar-exponent": ("robot3-exponent", "robot3", "-planner sat-hmrp -delta 1", 60, [], "grammar"),
    "grammar-unary-minus": ("robot3-unary-minus", "robot3", "-planner sat-hmrp -delta 1", 60, [], "grammar"),
    "grammar-bad-predicate": ("robot3-bad-predicate", "robot3", "-planner sat-hmrp -delta 1", 60, [], "grammar"),
    "timeout": ("robot3", "robot3-endless", "-planner sat-hmrp -delta 1", 12, [], "timeout"),
    "oom": ("robot3", "robot3-endless", "-planner sat-hmrp -delta 1", 60, ["-Xmx24m"], "memory"),
    # an undeclared object in :init: AIBR "proves" unsolvability, the -dap search finds h(I) infinite
    "unsolvable-aibr": ("robot3", "robot3-undeclared", "-planner sat-hmrp -delta 1", 60, [], "unsolvable"),
    "unsolvable-search": ("robot3", "robot3-undeclared", "-planner sat-hmrp -delta 1 -dap", 60, [], "unsolvable"),
    # the same with -pt: the trajectory simulation throws a NullPointerException after the verdict
    "unsolvable-search-pt": ("robot3", "robot3-undeclared", "-planner sat-hmrp -delta 1 -dap -pt", 60, [],
                             "unsolvable"),
    "solved-pt": ("robot3", "robot3", "-planner sat-hmrp -delta 1 -pe -pt", 60, [], "solved"),
}


def record(name: str) -> None:
    dom, prob, params, timeout, jopts, expected = CASES[name]
    with tempfile.TemporaryDirectory() as tmp:
        d, p, plan = Path(tmp, "domain.pddl"), Path(tmp, "problem.pddl"), Path(tmp, "plan.txt")
        shutil.copy(PDDL / f"{dom}.domain.pddl", d)
        shutil.copy(PDDL / f"{prob}.problem.pddl", p)
        cmd = [find_java(), *jopts, "-jar", ENHSP_JAR, "-o", str(d), "-f", str(p), "-sp", str(plan), "-npm",
               *params.split()]
        run = run_planner(cmd, timeout=timeout, cwd=tmp)
        (HERE / f"{name}.stdout").write_text(run.stdout.replace(tmp, "TMP"), encoding="utf-8")
        (HERE / f"{name}.stderr").write_text(run.stderr.replace(tmp, "TMP"), encoding="utf-8")
        if plan.exists():
            shutil.copy(plan, HERE / f"{name}.plan")
    meta = {"retval": run.retval, "timed_out": run.timed_out, "expected": expected, "domain": dom,
            "params": params, "java_options": jopts, "timeout": timeout}
    (HERE / f"{name}.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    print(f"{name}: exit {run.retval}, timed out {run.timed_out}, {run.wall_time:.1f} s")


if __name__ == "__main__":
    import sys

    for case in sys.argv[1:] or CASES:
        record(case)
