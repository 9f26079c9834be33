"""ENHSP on the PDDL+ flavour with the collision chance constraint (its rows staged,
``tmpgen.compiler.schema._chance_staged``): the corridor's Table I grid, end to end.

    python benchmarks/bench_pddlplus_chance.py [--scenario corridor] [--cells all | DxF,DxF...]
        [--belief covariance] [--poses N] [--timeout 300] [--exact] [--no-chance]

One row per cell (Delta, dFactor): build [s] (compile with ``CompileOptions(flavour='pddl+',
chance=True)``), solve [s] (``tmpgen solve``'s path, :func:`tmpgen.report.bench.run_case`: pre-checks
off as in the paper rows, ENHSP with the flavour's defaults, then the validator), status, the
validator's verdict, ENHSP's grounding and planning time [ms], expanded nodes, the plan's length,
exact-EKF goal trace and J; ``--exact`` adds the exact planner on the same build (its J, or its
status when it has no plan, and ENHSP's gap to it); ``--no-chance``: the same cells without the constraint (what the rows
cost).  Prints the load (``uptime``) before and after: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="corridor")
    ap.add_argument("--cells", default="all",
                    help="all: Delta 0.5 1 2 3 x dFactor 1 2 (Table I), or a list such as 1x1,0.5x2 (Delta x dFactor)")
    ap.add_argument("--belief", default="covariance", choices=("covariance", "trace"))
    ap.add_argument("--poses", type=int, default=None)
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--exact", action="store_true")
    ap.add_argument("--no-chance", dest="chance", action="store_false")
    a = ap.parse_args()

    import unified_planning.environment as upe

    upe.get_environment().credits_stream = None

    from tmpgen.report.bench import DELTAS, DFACTORS, Case, run_case
    from tmpgen.compiler.compiler import CompileOptions, compile
    from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path

    if a.cells == "all":
        cells = [(d, f) for f in DFACTORS for d in DELTAS]
    else:
        try:
            cells = [(float(d), float(f)) for d, f in (c.split("x") for c in a.cells.split(","))]
        except ValueError:
            raise SystemExit(f"--cells: expected all or DxF,DxF..., got {a.cells!r}") from None
    path = resolve_scenario_path(a.scenario)
    print("load before:", os.getloadavg())
    head = ("cell", "edges", "rows", "build s", "solve s", "status", "verdict", "ground ms", "plan ms",
            "expanded", "length", "trace", "J", "exact J", "gap %")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for delta, dfactor in cells:
        t0 = time.perf_counter()
        sc = load_scenario(path).with_planning(delta=delta, dfactor=dfactor, poses=a.poses)
        compiled = compile(sc, options=CompileOptions(flavour="pddl+", belief=a.belief, chance=a.chance),
                           scenario_path=str(path))
        _ = compiled.problem
        build_s = time.perf_counter() - t0
        case = Case("pddl+-chance" if a.chance else "pddl+", scenario=a.scenario, delta=delta, dfactor=dfactor, poses=a.poses,
                    flavour="pddl+", belief=a.belief)
        run, _, _ = run_case(case, timeout=a.timeout, built=compiled, build_s=build_s)
        exact_j = gap = None
        exact_status = "-"
        if a.exact:
            ex, _, _ = run_case(Case("exact", scenario=a.scenario, delta=delta, dfactor=dfactor, poses=a.poses,
                                     flavour="pddl+", belief=a.belief, planner="exact"),
                                timeout=a.timeout, built=compiled, build_s=build_s, do_validate=False)
            exact_j = ex.cost
            exact_status = ex.status
            if exact_j and run.cost is not None:
                gap = 100.0 * (run.cost - exact_j) / exact_j
        st = run.stats

        def f(x: float | None, fmt: str) -> str:
            return "-" if x is None else format(x, fmt)

        print("| " + " | ".join((
            f"Delta {delta:g} dFactor {dfactor:g}", str(len(compiled.model.edges)), str(compiled.model.chance_rows if a.chance else 0),
            f"{run.build_s:.1f}", f"{run.solve_s:.1f}", run.status, run.verdict,
            f(st.get("grounding_ms"), ".0f"), f(st.get("planning_ms"), ".0f"), f(st.get("expanded"), ".0f"),
            f(run.length, ".3f"), f(run.trace, ".4f"), f(run.cost, ".4f"),
            f(exact_j, ".4f") if exact_j is not None else exact_status, f(gap, ".2f"))) + " |",
            flush=True)
    print("load after:", os.getloadavg())


if __name__ == "__main__":
    main()
