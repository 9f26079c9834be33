"""Tours (issue 27): the exact tour search and ENHSP side by side, end to end.

    python benchmarks/bench_tours.py [--timeout 60]

Prints one row per task: planner, status, J (the compiled numbers' dist + w tr), the gap to the
exact optimum, the wall times (build, planner, total) and the verdict with the executed visit-wise
eta rates (200 runs).  The infeasible row: office_tour with a visit whose eta no route meets.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from tmpgen.pipeline import run
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path


def _tasks(tmp: Path) -> list[tuple[str, Any]]:
    import yaml

    office = load_scenario("office_tour")
    raw = yaml.safe_load(resolve_scenario_path("office_tour").read_text(encoding="utf-8"))
    raw["visits"][2]["eta"] = 0.001  # hall_c: far below any reachable trace
    bad = tmp / "office_tour_infeasible.yaml"
    bad.write_text(yaml.safe_dump(raw), encoding="utf-8")
    return [("office_tour (4 visits, m=60)", office), ("office_tour, hall_c eta 0.001", load_scenario(bad))]


def _row(name: str, planner: str, done: Any, j_exact: float | None) -> str:
    r = done.result
    j = (r.stats or {}).get("cost")
    gap = "" if j is None or j_exact is None else f"{100 * (j / j_exact - 1):+.2f} %"
    ex = r.execution or {}
    rates = ", ".join(f"{v['visit']} {v['rate']['value']:.3f}" for v in ex.get("visit_rates", []))
    t = done.times
    return (f"| {name} | {planner} | {r.status.value} | {'' if j is None else f'{j:.4f}'} | {gap} | "
            f"{t.build or 0:.2f} | {t.planner or 0:.2f} | {t.total or 0:.2f} | "
            f"{(r.validation or {}).get('verdict') or ''} | {rates} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args()
    print(f"# bench_tours, {time.strftime('%Y-%m-%d %H:%M')} (timeout {args.timeout:g} s)")
    print("| task | planner | status | J | gap to exact | build s | planner s | total s | verdict | visit eta rates |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        tasks = _tasks(Path(tmp))
    for name, sc in tasks:
        exact = run(sc, planner="exact", flavour="numeric", timeout=args.timeout)
        j_exact = (exact.result.stats or {}).get("cost")
        print(_row(name, "exact", exact, j_exact), flush=True)
        enhsp = run(sc, planner="enhsp", flavour="numeric", timeout=args.timeout)
        print(_row(name, "enhsp", enhsp, j_exact), flush=True)


if __name__ == "__main__":
    main()
