"""Time the ways of running ENHSP on a compiled corridor: tmpgen's direct path vs UP's paths.

    python benchmarks/bench_solve.py [--scenario corridor] [--delta 1] [--timeout 120]

Rows (each timed end to end, seconds):
  compile             tmpgen.compile (files in memory)
  up-problem          Compiled.problem (UP problem built directly with UP's API)
  direct              TmpgenEnhspEngine on the compiler's text, no UP call
  tmpgen-enhsp        OneshotPlanner(name='tmpgen-enhsp') on the compiler's text
  pddlreader          UP's PDDLReader on domain.pddl/problem.pddl
  enhsp (PDDLWriter)  OneshotPlanner(name='enhsp') on the PDDLReader problem (UP writes the PDDL)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def timed(fn):
    t = time.monotonic()
    try:
        out = fn()
        return time.monotonic() - t, out, ""
    except Exception as exc:  # a benchmark row reports the failure and goes on
        return time.monotonic() - t, None, f"{type(exc).__name__}: {str(exc)[:80]}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="corridor")
    ap.add_argument("--delta", type=float, default=1.0)
    ap.add_argument("--flavour", default="pddl+")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--dir", default=None, help="an existing build directory (skips compile and up-problem)")
    a = ap.parse_args()

    import unified_planning.environment as upe
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import OneshotPlanner

    from tmpgen.compiler.compiler import CompileOptions, compile
    from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path
    from tmpgen.solve import solve

    upe.get_environment().credits_stream = None
    rows = []
    compiled = None
    if a.dir is None:
        path = resolve_scenario_path(a.scenario)
        sc = load_scenario(path).with_planning(delta=a.delta)
        t, compiled, err = timed(lambda: compile(sc, options=CompileOptions(flavour=a.flavour),
                                                 scenario_path=str(path)))
        rows.append(("compile", t, err or "ok"))
        if compiled is None:
            raise SystemExit(f"compile failed: {err}")
        t, _, err = timed(lambda: compiled.problem)
        rows.append(("up-problem", t, err or "ok"))
    with tempfile.TemporaryDirectory() as tmp:
        if compiled is not None:
            compiled.write(tmp)
        else:
            tmp = a.dir
        pair = (Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl")
        t, res, err = timed(lambda: solve(pair, timeout=a.timeout, through_up=False))
        direct = res
        rows.append(("direct", t, err or f"{res.status.value}: {res.message[:60]}"))
        t, res, err = timed(lambda: solve(pair, timeout=a.timeout))
        rows.append(("tmpgen-enhsp", t, err or f"{res.status.value}: {res.message[:60]}"))
        res = None
        if compiled is not None and rows[1][2] == "ok":
            t, res, err = timed(lambda: solve(compiled, timeout=a.timeout))
            rows.append(("tmpgen-enhsp (Compiled)", t, err or f"{res.status.value}, up_plan "
                         f"{'mapped' if res.up_plan is not None else 'none'}"))
        t, problem, err = timed(lambda: PDDLReader().parse_problem(str(pair[0]), str(pair[1])))
        rows.append(("pddlreader", t, err or "ok"))
        if problem is not None:
            params = " ".join(direct.params) if direct is not None else "-planner sat-hmrp"

            def plain():
                with OneshotPlanner(name="enhsp", params={"params": params}) as p:
                    r = p.solve(problem, timeout=a.timeout)
                text = "".join(m.message for m in r.log_messages or [])
                hint = "Syntax Error" if "Syntax Error" in text else "Exception" if "Exception" in text else ""
                return f"{r.status.name} {hint}".strip()

            t, out, err = timed(plain)
            rows.append(("enhsp (PDDLWriter)", t, err or out))
    print(f"{a.dir or a.scenario} flavour {a.flavour} Delta {a.delta:g}")
    print(f"{'path':26s} {'seconds':>8s}  outcome")
    for name, t, what in rows:
        print(f"{name:26s} {t:8.2f}  {what}")


if __name__ == "__main__":
    main()
