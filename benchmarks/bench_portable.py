"""Readers of the numeric flavour's files, default against portable profile, with the chance constraint
on (the safe default): size of problem.pddl, parse time, and whether each planner's plan is valid.

    python benchmarks/bench_portable.py [--poses 14] [--timeout 60] [--readers up,enhsp,lpg,lpg-files,tamer]
                                        [--beliefs covariance,trace] [--profiles default,portable]

Readers: ``up`` unified-planning's ``PDDLReader`` on domain.pddl + problem.pddl (parse time only);
``enhsp`` ``tmpgen.solve`` (ENHSP on the ground form tmpgen hands it); ``lpg`` and ``tamer``
``tmpgen.solve(planner=...)`` through unified-planning's engines (up-lpg writes the UP problem with UP's
PDDL writer, up-tamer converts it in memory); ``lpg-files`` the LPG binary up-lpg ships, on the files as
written.  Every plan is checked by :func:`tmpgen.validate.validate` ("valid": PDDL-valid and every check
the continuous model makes, the 3-sigma ellipses included; "flawed": PDDL-valid, some check failed).
The parse time of a planner is inside its solve time; only ``up`` reports it apart.
"""

from __future__ import annotations

import argparse
import importlib.util
import multiprocessing
import subprocess
import tempfile
import time
from pathlib import Path

from tmpgen.compiler.compiler import Compiled, compile
from tmpgen.compiler.encoding import CompileOptions
from tmpgen.plan import Plan
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path
from tmpgen.solve import solve
from tmpgen.check.validate import validate


def build(poses: int, belief: str, portable: bool) -> Compiled:
    path = resolve_scenario_path("corridor")
    return compile(load_scenario(path).with_planning(poses=poses),
                   options=CompileOptions(belief=belief, flavour="numeric", portable=portable),
                   scenario_path=str(path))


def verdict(c: Compiled, plan: Plan | None) -> str:
    if plan is None:
        return "-"
    v = validate(c, plan)
    if not v.pddl_valid:
        return "INVALID"
    return "valid" if v.ok else "flawed: " + "; ".join(v.reasons)[:60]


def up_read(d: Path) -> tuple[float, str]:
    from unified_planning.io import PDDLReader

    t = time.perf_counter()
    try:
        PDDLReader().parse_problem(str(d / "domain.pddl"), str(d / "problem.pddl"))
    except Exception as exc:  # noqa: BLE001 - a reader's failure is a row of the table
        return time.perf_counter() - t, f"error: {type(exc).__name__}: {str(exc)[:60]}"
    return time.perf_counter() - t, "read"


def lpg_files(c: Compiled, d: Path, timeout: float) -> tuple[float, str]:
    import up_lpg

    exe = Path(up_lpg.__file__).parent / "lpg"
    t = time.perf_counter()
    try:
        out = subprocess.run([str(exe), "-o", "domain.pddl", "-f", "problem.pddl", "-n", "1", "-out", "plan.txt"],
                             cwd=d, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return time.perf_counter() - t, f"timeout {timeout:g} s"
    dt = time.perf_counter() - t
    if not (d / "plan.txt").is_file():
        last = [ln for ln in out.stdout.splitlines() if ln.strip()][-1:] or ["(no output)"]
        return dt, f"no plan: {last[0][:70]}"
    plan = Plan.parse((d / "plan.txt").read_text(), source="LPG plan", timed=False)
    return dt, "solved; " + verdict(c, plan)


def _last(message: str) -> str:
    """The line of an engine's message that says why (LPG prints its whole log)."""
    lines = [ln.strip() for ln in (message or "").splitlines() if ln.strip()]
    why = [ln for ln in lines if "too many" in ln or "rror" in ln or "TIMEOUT" in ln or "UNSOLVABLE" in ln]
    return (why or lines[-1:] or [""])[0][:80]


def planner(c: Compiled, name: str, timeout: float) -> tuple[float, str]:
    t = time.perf_counter()
    try:
        res = solve(c, planner=name, timeout=timeout)
    except Exception as exc:  # noqa: BLE001
        return time.perf_counter() - t, f"error: {type(exc).__name__}: {str(exc)[:70]}"
    dt = time.perf_counter() - t
    if res.status.value != "solved":
        return dt, f"{res.status.value}: {_last(res.message)}"
    return dt, "solved; " + verdict(c, res.plan)


def hard_timeout(fn, timeout: float, *args) -> tuple[float, str]:
    """``fn(*args)`` in a forked child, killed ``timeout + 15`` s on: up-tamer ignores UP's timeout."""
    ctx = multiprocessing.get_context("fork")
    q = ctx.Queue()
    proc = ctx.Process(target=lambda: q.put(fn(*args)), daemon=True)
    t = time.perf_counter()
    proc.start()
    proc.join(timeout + 15)
    if proc.is_alive():
        proc.kill()
        proc.join()
        return time.perf_counter() - t, f"killed after {timeout + 15:g} s (the engine ignores the timeout)"
    return q.get() if not q.empty() else (time.perf_counter() - t, f"child died (exit {proc.exitcode})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=14)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--readers", default="up,enhsp,lpg,lpg-files,tamer")
    ap.add_argument("--beliefs", default="covariance,trace")
    ap.add_argument("--profiles", default="default,portable")
    a = ap.parse_args()
    from unified_planning.shortcuts import get_environment

    get_environment().credits_stream = None
    have = {n: importlib.util.find_spec(m) is not None for n, m in (("lpg", "up_lpg"), ("tamer", "up_tamer"))}
    have["lpg-files"] = have["lpg"]
    print(f"corridor --poses {a.poses}, numeric flavour, chance constraint on, timeout {a.timeout:g} s")
    print("| reader | belief | profile | problem.pddl bytes | time s | result |")
    print("|---|---|---|---|---|---|")
    for belief in a.beliefs.split(","):
        for profile in a.profiles.split(","):
            c = build(a.poses, belief, profile == "portable")
            with tempfile.TemporaryDirectory() as tmp:
                d = Path(tmp)
                c.write(d)
                size = (d / "problem.pddl").stat().st_size
                for reader in a.readers.split(","):
                    if not have.get(reader, True):
                        dt, res = 0.0, f"not installed (up-{reader.split('-')[0]})"
                    elif reader == "up":
                        dt, res = up_read(d)
                    elif reader == "lpg-files":
                        dt, res = lpg_files(c, d, a.timeout)
                    else:
                        dt, res = hard_timeout(planner, a.timeout, c, reader, a.timeout)
                    print(f"| {reader} | {belief} | {profile} | {size} | {dt:.2f} | {res} |", flush=True)


if __name__ == "__main__":
    main()
