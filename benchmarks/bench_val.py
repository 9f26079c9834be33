"""Planner x flavour table: every plan tmpgen returns, checked by VAL on the files as written, by the
replay and by the validator.

    python benchmarks/bench_val.py [--cases small|default|all] [--planners enhsp,exact,lpg,tamer] [--timeout 60]

For each case (scenario, --poses, options) it builds the files, runs each planner (``tmpgen.solve``:
ENHSP, the exact planner, or a unified-planning engine by name; LPG and TAMER get the portable
numeric files, ``lpg`` on the files themselves), then ``Validate -t 0.001 domain problem plan``
(when on PATH), :func:`tmpgen.check.replay.replay` and :func:`tmpgen.check.validate.validate`, and prints one
row per run: status, wall time, VAL's verdict, the replay's, the validator's.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from tmpgen.compiler.compiler import compile
from tmpgen.compiler.encoding import CompileOptions
from tmpgen.plan import Plan
from tmpgen.check.replay import replay
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path
from tmpgen.solve import solve
from tmpgen.check.validate import validate

FLAVOURS = {
    "pddl+ cov": dict(),
    "pddl+ trace": dict(belief="trace"),
    "pddl+ cov staged": dict(events="staged"),
    "pddl+ trace per-step": dict(events="per-step", belief="trace"),
    "numeric cov": dict(flavour="numeric"),
    "numeric trace": dict(flavour="numeric", belief="trace"),
}
BATTERY = {"pddl+ trace, battery edge": dict(belief="trace"),
           "pddl+ trace, battery process": dict(belief="trace", battery="process")}


def cases(which: str) -> list[tuple[str, int | None, str, dict]]:
    small = [("corridor", 14, k, v) for k, v in FLAVOURS.items()]
    small += [("corridor_battery", 14, k, v) for k, v in BATTERY.items()]
    default = [("corridor", None, "numeric cov", FLAVOURS["numeric cov"]),
               ("corridor", None, "pddl+ cov", FLAVOURS["pddl+ cov"]),
               ("office", None, "numeric cov", FLAVOURS["numeric cov"]),
               ("office", None, "pddl+ cov", FLAVOURS["pddl+ cov"])]
    return {"small": small, "default": default, "all": small + default}[which]


def val(directory: Path) -> str:
    exe = shutil.which("Validate")
    if exe is None:
        return "n/a"
    out = subprocess.run([exe, "-t", "0.001", "domain.pddl", "problem.pddl", "plan.pddl"], cwd=directory,
                         capture_output=True, text=True, timeout=600).stdout
    verdict = "valid" if "Plan valid" in out else "INVALID"
    return verdict + (" (undefined reads)" if "undefined" in out else "")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="small", choices=("small", "default", "all"))
    ap.add_argument("--planners", default="enhsp,exact,lpg,tamer")
    ap.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args()
    planners = args.planners.split(",")
    print("| scenario | poses | flavour | planner | status | wall s | VAL | replay | validate |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, poses, label, opts in cases(args.cases):
        for planner in planners:
            numeric = opts.get("flavour") == "numeric"
            if planner in ("lpg", "tamer") and not numeric:
                continue
            options = CompileOptions(**{"flavour": "pddl+", **opts}, portable=planner in ("lpg", "tamer"))
            path = resolve_scenario_path(name)
            sc = load_scenario(path).with_planning(poses=poses) if poses else load_scenario(path)
            c = compile(sc, options=options, scenario_path=str(path))
            with tempfile.TemporaryDirectory() as tmp:
                d = Path(tmp)
                c.write(d)
                t0 = time.monotonic()
                res = solve(c, planner=planner, timeout=args.timeout)
                wall = time.monotonic() - t0
                row = [name, str(poses or sc.planning.poses), label + (" (portable)" if options.portable else ""),
                       planner, res.status.value, f"{wall:.1f}"]
                if res.plan is None:
                    print("| " + " | ".join(row + ["-", "-", "-"]) + " |  " + res.message[:120].replace("|", "/"))
                    continue
                plan = Plan(res.plan.steps, timed=not numeric)
                (d / "plan.pddl").write_text(plan.to_pddl(), encoding="utf-8")
                rep = replay(c.problem, plan)
                v = validate(c, plan)
                row += [val(d), "valid" if rep.valid else f"INVALID {rep.failure}",
                        "ok" if v.ok else ("flawed (continuous model)" if v.flawed else "INVALID")]
                print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
