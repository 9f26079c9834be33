"""The paper's evaluation on the bundled corridor (``tmpgen bench``), written as ``docs/results.md``.

Every run is one end-to-end pipeline in this process, timed stage by stage:

* **build**: ``compile(scenario, options)`` (sampling, EKF tables, templates), the unified-planning
  problem (``Compiled.problem``) and the files (``Compiled.write`` into a temporary directory),
  with the build cache off (a first build's time);
* **solve**: :func:`tmpgen.solve.solve` with the defaults of ``tmpgen solve`` (ENHSP, the
  flavour's default parameters, ``-delta`` = the compile Delta) or the exact planner;
* **validate**: :func:`tmpgen.check.validate.validate` (PDDL+ replay + continuous model + the execution
  check: :data:`EXECUTE_RUNS` seeded simulated runs, :data:`SMOKE_RUNS` with ``--smoke``; a plan
  whose execution breaks its promise is FRAGILE).

Numbers reported per run: ENHSP's expanded nodes and evaluated states, its own grounding /
heuristic-setup / search times (the profile of where the time goes), the ground sizes it prints
(``|A|`` actions, ``|P|`` processes, ``|E|`` events), the exact EKF trace at the goal along the
plan's path at the planning step (``tmpgen.belief.belief.path_belief``: the paper's ``trace(Sigma_g)``),
and the plan's cost ``J = path length + w tr(Sigma_g)`` (``w`` = ``CompileOptions.trace_weight``,
:func:`metric_weight`), the paper's cost, which the exact planner minimises: the optimality gap of a Table I cell
is ``J(ENHSP) - J(exact)`` on the same compiled task.

Repeated runs (``repeat``) report the median of every time; counts come from the first run (the
search is deterministic).  The battery pre-check (:func:`battery_precheck`) is the fastest roadmap
path (Dijkstra on ``length / dFactor``) against the time the battery takes to fall below its
threshold (the exact discharge law, :meth:`Battery.time_to_threshold`); the charge only falls while
moving and is constant while waiting, so no plan exists when the fastest path is too slow.
"""

from __future__ import annotations

import math
import os
import platform
import re
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from ..errors import TmpgenError
from ..check.precheck import Precheck
from ..compiler.encoding import DEFAULT_FLAVOUR
from ..planners.runner import JVM_OPTIONS
from ..arguments import EXECUTE_RUNS as _EXECUTE_RUNS

__all__ = ["Case", "Run", "Precheck", "Profile", "BenchResult", "enhsp_profile", "PAPER_TABLE1", "PAPER_BATTERY", "FLOORS", "cases",
           "run_case", "run_cases", "battery_precheck", "machine_info", "render", "run_bench", "ground_sizes"]

#: Paper Table I (Intel i7-6500U, DiNo with external EKF calls): (dFactor, Delta) -> (states, s, trace).
PAPER_TABLE1: Mapping[tuple[float, float], tuple[int, float, float]] = {
    (1.0, 0.5): (71751, 3065.00, 0.14), (1.0, 1.0): (19407, 549.96, 0.21),
    (1.0, 2.0): (2486, 46.48, 0.11), (1.0, 3.0): (218, 3.74, 3.55),
    (2.0, 0.5): (98659, 4373.26, 0.14), (2.0, 1.0): (6675, 144.38, 0.16),
    (2.0, 2.0): (546, 10.14, 0.87), (2.0, 3.0): (162, 2.90, 4.02),
}
#: Paper battery experiment: scenario -> what the paper reports.
PAPER_BATTERY: Mapping[str, str] = {
    "corridor_battery": "plan in about 90 s, 5143 states, trace 0.18",
    "corridor_battery_low": "no plan: out of memory after 140 000 states",
}
#: End-to-end floors [s] for tmpgen solve defaults on 2 cores (see the task's issue text).
FLOORS: Mapping[str, float] = {"cell": 10.0, "cell_delta1_dfactor2": 3.0, "battery_low": 5.0, "m400": 60.0,
                               "pddl+_delta_ge1": 10.0, "pddl+_delta05": 60.0}
DELTAS = (0.5, 1.0, 2.0, 3.0)
DFACTORS = (1.0, 2.0)
POSES = (40, 100, 200, 400)
MODES = (("pddl+", "covariance"), ("pddl+", "trace"), ("numeric", "covariance"), ("numeric", "trace"))
DEFAULT_BELIEF = "covariance"  # with tmpgen.solve.DEFAULT_FLAVOUR: what `tmpgen solve SCENARIO` runs
#: The belief-binding suite (docs/scenario.md, "Belief-binding scenarios"): (scenario, poses or
#: None for the scenario's own m), each solved by ENHSP in both flavours and by the exact planner.
BELIEF_SUITE: tuple[tuple[str, int | None], ...] = (
    ("corridor_paper", None), ("detour_lanes", None), ("detour_lanes", 200), ("detour_lanes_battery", None),
    ("detour_lanes_battery_low", None), ("detour_hall", None), ("detour_hall", 200), ("detour_hall_battery", None),
    ("detour_hall_battery_low", None), ("two_rooms", None), ("two_rooms", 200), ("office", None),
    ("ros_warehouse", None),
)
BELIEF_FLAVOURS = ("numeric", "pddl+")
#: Table I's grid on the paper's noise (the scenario the suite solves first, chance constraint off):
#: the paper's own task, whose traces 0.11-0.21 no safe plan reaches (docs/results.md says why).
PAPER_NOISE = "corridor_paper"
#: Runs of the validator's execution check per plan (``tmpgen solve``'s default), and with ``--smoke``.
EXECUTE_RUNS = _EXECUTE_RUNS
SMOKE_RUNS = 50


class BenchError(TmpgenError, ValueError):
    """Bad benchmark settings."""


@dataclass(frozen=True)
class Case:
    """One pipeline configuration: scenario (bundled name or path), planning overrides, options."""

    group: str
    scenario: str = "corridor"
    delta: float | None = None
    dfactor: float | None = None
    poses: int | None = None
    flavour: str = DEFAULT_FLAVOUR
    belief: str = DEFAULT_BELIEF
    planner: str = "enhsp"
    precheck: bool = False  # run tmpgen solve's pre-checks (battery, eta) first, as `tmpgen solve` does
    chance: bool = True  # the collision chance constraint (False: the paper's task, as `--no-chance`)

    def __post_init__(self) -> None:
        if self.planner not in ("enhsp", "exact"):
            raise BenchError(f"case {self.group}: planner must be 'enhsp' or 'exact', got {self.planner!r}")
        for name in ("delta", "dfactor"):
            v = getattr(self, name)
            if v is not None and not (v > 0 and math.isfinite(v)):
                raise BenchError(f"case {self.group}: {name} must be > 0, got {v!r}")
        if self.poses is not None and self.poses < 2:
            raise BenchError(f"case {self.group}: poses must be >= 2, got {self.poses!r}")

    @property
    def label(self) -> str:
        parts = [self.scenario]
        parts += [f"{k}={v:g}" for k, v in (("Delta", self.delta), ("dFactor", self.dfactor)) if v is not None]
        if self.poses is not None:
            parts.append(f"m={self.poses}")
        parts += [self.flavour, self.belief, self.planner] + ([] if self.chance else ["no-chance"])
        return " ".join(parts)

    @property
    def build_key(self) -> tuple:
        """Runs with equal keys compile the same task (the exact planner reuses ENHSP's build)."""
        return (self.scenario, self.delta, self.dfactor, self.poses, self.flavour, self.belief, self.chance)


@dataclass(frozen=True)
class Run:
    """One measured run (or the median of repeated runs) of a :class:`Case`."""

    case: Case
    status: str
    message: str
    build_s: float = 0.0
    solve_s: float = 0.0
    validate_s: float = 0.0
    stats: Mapping[str, float] = field(default_factory=dict)
    ground: Mapping[str, int] = field(default_factory=dict)
    verdict: str = "-"
    reasons: tuple[str, ...] = ()
    trace: float | None = None
    length: float | None = None
    cost: float | None = None
    path: tuple[str, ...] = ()
    weight: float | None = None
    params: tuple[str, ...] = ()
    repeats: int = 1
    eta: float | None = None  # the goal bound the task was compiled at (Compiled.planned_at; None: none or no build)
    #: the validator's execution check (result.json's ``execution``: runs, eta_rate, collision_rate, ...; None: not run)
    execution: Mapping[str, Any] | None = None

    @property
    def total_s(self) -> float:
        return self.build_s + self.solve_s + self.validate_s

    @property
    def solved(self) -> bool:
        return self.status in ("solved", "invalid", "fragile")


@dataclass(frozen=True)
class Profile:
    """Where a solve's time goes outside ENHSP's own counters, for one case.

    ``solve_s``: :func:`tmpgen.solve.solve` (UP engine, files, JVM, ENHSP, reading the output);
    ``process_s``: the bare ENHSP process on the written files with the same parameters;
    ``process_no_pt_s``: the same without ``-pt`` (no trajectory printing / plan simulation);
    ``jvm_s``: ``java -version`` (JVM start); ``enhsp_ms``: ENHSP's grounding, heuristic setup and
    search counters of the bare run; ``problem_bytes``: size of problem.pddl.
    """

    case: Case
    solve_s: float
    process_s: float
    process_no_pt_s: float
    jvm_s: float
    enhsp_ms: Mapping[str, float]
    problem_bytes: int


@dataclass(frozen=True)
class BenchResult:
    runs: tuple[Run, ...]
    prechecks: Mapping[str, Precheck]
    machine: Mapping[str, str]
    smoke: bool
    repeat: int
    timeout: float
    profiles: tuple[Profile, ...] = ()


# --------------------------------------------------------------------------------------------
# The cases


def belief_cases(*, exact: bool = True) -> list[Case]:
    """The belief-binding suite: every :data:`BELIEF_SUITE` task with ENHSP in both flavours
    (``tmpgen solve`` defaults otherwise, its pre-checks included: an infeasible task is proved so
    end to end) and, when ``exact``, the exact planner (on the numeric build, its reference optimum
    for the gap); then Table I's grid on :data:`PAPER_NOISE` without the chance constraint
    (``tmpgen solve --no-chance`` defaults)."""
    out = []
    for name, m in BELIEF_SUITE:
        out += [Case("belief", scenario=name, poses=m, flavour=fl, precheck=True) for fl in BELIEF_FLAVOURS]
        if exact:
            out.append(Case("belief-exact", scenario=name, poses=m, flavour="numeric", planner="exact", precheck=True))
    out += [Case("belief-papernoise", scenario=PAPER_NOISE, delta=d, dfactor=f, precheck=True, chance=False)
            for f in DFACTORS for d in DELTAS]
    return out


def cases(*, smoke: bool = False, exact: bool = True, suite: str = "all") -> list[Case]:
    """The runs of the bench, in order: Table I (+ exact), modes, battery, scaling, then the
    belief-binding suite (:func:`belief_cases`).

    ``smoke``: the Delta 1, dFactor 2 cell only (with its exact run when ``exact``).  ``suite``:
    ``"all"``, ``"paper"`` (no belief-binding suite) or ``"belief"`` (only it).
    """
    if suite not in ("all", "paper", "belief"):
        raise BenchError(f"suite: must be 'all', 'paper' or 'belief', got {suite!r}")
    if suite == "belief":
        return belief_cases(exact=exact)
    table = [Case("table1", delta=d, dfactor=f) for f in DFACTORS for d in DELTAS]
    if smoke:
        table = [Case("table1", delta=1.0, dfactor=2.0)]
    out = list(table)
    if exact:
        out += [replace(c, group="exact", planner="exact") for c in table]
    if smoke:
        return out
    out += [Case("modes", delta=c.delta, dfactor=c.dfactor, flavour=fl, belief=be)
            for c in table for fl, be in MODES if (fl, be) != (DEFAULT_FLAVOUR, DEFAULT_BELIEF)]
    out += [Case("battery", scenario="corridor_battery"), Case("battery", scenario="corridor_battery_low")]
    if exact:
        out += [Case("battery-exact", scenario=s, planner="exact") for s in ("corridor_battery", "corridor_battery_low")]
    out += [Case("scaling", poses=m) for m in POSES]
    if suite == "all":
        out += belief_cases(exact=exact)
    return out


# --------------------------------------------------------------------------------------------
# One run

_GROUND = re.compile(r"^\|([AEFPX])\|:\s*(\d+)\s*$", re.M)
_H1 = re.compile(r"^H1 Setup Time \(msec\):\s*(\d+)\s*$", re.M)


def ground_sizes(stdout: str) -> dict[str, int]:
    """ENHSP's printed ground sizes: ``|A|`` actions, ``|P|`` processes, ``|E|`` events, ``|F|``, ``|X|``
    (the last value printed of each; ENHSP prints them after grounding and its AIBR pruning)."""
    out: dict[str, int] = {}
    for key, value in _GROUND.findall(stdout):
        out[key] = int(value)
    return {k: out[k] for k in sorted(out)}


def _scenario(case: Case) -> Any:
    from ..scenario.resolve import resolve_scenario_path
    from ..scenario.scenario import load_scenario

    sc = load_scenario(resolve_scenario_path(case.scenario))
    return sc.with_planning(delta=case.delta, dfactor=case.dfactor, poses=case.poses)


def _build(case: Case, workdir: str) -> Any:
    """The case's build, cold: the build cache (:mod:`tmpgen.cache`) is off, so the bench's build
    time is a first build's, whatever ran before."""
    from ..cache import disabled
    from ..compiler.compiler import CompileOptions, compile
    from ..scenario.resolve import resolve_scenario_path

    with disabled():
        compiled = compile(_scenario(case), options=CompileOptions(flavour=case.flavour, belief=case.belief,
                                                                   chance=case.chance),
                           scenario_path=str(resolve_scenario_path(case.scenario)))
    _ = compiled.problem  # the UP problem is part of the build
    compiled.write(workdir)
    return compiled


def _path_numbers(compiled: Any, plan: Any) -> tuple[tuple[str, ...], float | None, float | None, float | None]:
    """Path names, length, exact EKF trace at the goal (planning step) and J of a plan."""
    from ..belief.belief import path_belief
    from ..scenario.geometry import build_world
    from ..check.planned import ReportError, path_nodes

    try:
        nodes = path_nodes(plan, compiled.roadmap)
    except ReportError:
        return (), None, None, None
    sc = compiled.scenario
    pb = path_belief(sc, compiled.roadmap, build_world(sc.map, sc.robot.radius), nodes)
    names = tuple(str(compiled.roadmap.nodes[i].name) for i in nodes)
    w = metric_weight(compiled)
    return names, float(pb.length), pb.goal_trace, float(pb.length) + w * pb.goal_trace


def metric_weight(compiled: Any) -> float:
    """The trace weight ``w`` of the paper's cost ``distance + w tr(Sigma_g)``: the compile option
    ``CompileOptions.trace_weight``, which the exact planner minimises with
    (:func:`tmpgen.planners.exact.engine.solve_problem`; the PDDL metric may hold the distance alone)."""
    return float(compiled.options.trace_weight)


def _exc(exc: BaseException) -> str:
    """A stage's exception as the run's message: tmpgen's own errors by text, others with their type."""
    return str(exc) if isinstance(exc, TmpgenError) else f"{type(exc).__name__}: {exc}"


def _verdict(v: Any) -> str:
    return str(v.label)  # tmpgen.check.validate.verdict_label: VALID, FRAGILE, FLAWED or INVALID


def run_case(case: Case, *, timeout: float, built: Any = None, build_s: float = 0.0,
             do_validate: bool = True, runs: int = EXECUTE_RUNS) -> tuple[Run, Any, float]:
    """Run ``case`` end to end; returns the run, the compiled task and its build time (for reuse).
    ``runs``: the validator's execution check's runs.

    ``built``/``build_s``: a compiled task of the same :attr:`Case.build_key` to reuse (the build
    time is then reported as ``build_s``).  Errors of any stage become the run's status.
    """
    from ..pipeline import run

    compiled = built
    with tempfile.TemporaryDirectory(prefix="tmpgen-bench-") as work:
        t0 = time.perf_counter()
        if compiled is None:
            try:
                compiled = _build(case, work)
            except Exception as exc:  # recorded, not swallowed: the run's status names it
                return Run(case, "build-error", _exc(exc), build_s=time.perf_counter() - t0), None, 0.0
            build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        try:
            # paper rows: the planners' own answers (the pre-check has a row of its own); the belief suite runs
            # the pre-checks as tmpgen solve does (Case.precheck)
            done = run(compiled, planner=case.planner, timeout=timeout, precheck=case.precheck, validate=do_validate,
                       runs=runs)
        except Exception as exc:  # recorded, not swallowed: the run's status names it
            return (Run(case, "error", _exc(exc), build_s=build_s, solve_s=time.perf_counter() - t1,
                        eta=compiled.planned_at.eta), compiled, build_s)
    res = done.planned
    stats = dict(res.stats)
    m = _H1.findall(res.stdout or "")
    if m:
        stats["h1_setup_ms"] = int(m[-1])
    run_ = Run(case, res.status.value, res.message, build_s=build_s, solve_s=done.solve_s, stats=stats,
               ground=ground_sizes(res.stdout or ""), params=tuple(res.params), eta=compiled.planned_at.eta)
    if res.plan is None:
        return run_, compiled, build_s
    names, length, trace, cost = _path_numbers(compiled, res.plan)
    run_ = replace(run_, path=names, length=length, trace=trace, cost=cost, weight=metric_weight(compiled))
    if do_validate:
        v = done.verdict
        if v is not None:
            run_ = replace(run_, verdict=_verdict(v), reasons=tuple(v.reasons), execution=done.result.execution)
        else:  # the validator failed: its error is the verdict's reason
            run_ = replace(run_, verdict="ERROR", reasons=tuple((done.result.validation or {}).get("reasons", ())))
        run_ = replace(run_, validate_s=done.validate_s)
    return run_, compiled, build_s


def _median(runs: Sequence[Run]) -> Run:
    first = runs[0]
    if len(runs) == 1:
        return first
    med = {k: statistics.median(getattr(r, k) for r in runs) for k in ("build_s", "solve_s", "validate_s")}
    return replace(first, repeats=len(runs), **med)


def run_cases(todo: Sequence[Case], *, repeat: int = 1, timeout: float = 60.0,
              progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None, runs: int = EXECUTE_RUNS) -> list[Run]:
    """Run every case ``repeat`` times (median times); ``progress`` wraps the iteration (a bar).

    The exact planner reuses the compiled task of the ENHSP run with the same build key (its
    build time is that run's); every ENHSP run builds afresh so its build time is measured.
    """
    if repeat < 1:
        raise BenchError(f"repeat: must be >= 1, got {repeat}")
    if not (timeout > 0):
        raise BenchError(f"timeout: must be > 0 s, got {timeout}")
    jobs = [(i, r) for i, _ in enumerate(todo) for r in range(repeat)]
    results: dict[int, list[Run]] = {}
    builds: dict[tuple, tuple[Any, float]] = {}
    for i, _r in (progress(jobs) if progress is not None else jobs):
        case = todo[i]
        reuse = builds.get(case.build_key) if case.planner == "exact" else None
        run, compiled, bs = run_case(case, timeout=timeout, built=reuse[0] if reuse else None,
                                     build_s=reuse[1] if reuse else 0.0, runs=runs)
        if compiled is not None and reuse is None:
            builds[case.build_key] = (compiled, bs)
        results.setdefault(i, []).append(run)
    return [_median(results[i]) for i in range(len(todo))]


# --------------------------------------------------------------------------------------------
# Battery pre-check


def battery_precheck(scenario_name: str) -> Precheck:
    """:func:`tmpgen.check.precheck.battery_precheck` on a scenario (by name or path), timed end to end."""
    from ..scenario.geometry import build_world
    from ..check.precheck import battery_precheck as precheck
    from ..roadmap.sampling import sample_roadmap
    from ..scenario.resolve import resolve_scenario_path
    from ..scenario.scenario import load_scenario

    t0 = time.perf_counter()
    sc = load_scenario(resolve_scenario_path(scenario_name))
    if sc.battery is None:
        raise BenchError(f"{scenario_name}: the scenario has no battery")
    result = precheck(sc, sample_roadmap(sc, build_world(sc.map, sc.robot.radius)))
    assert result is not None
    return replace(result, seconds=time.perf_counter() - t0)


# --------------------------------------------------------------------------------------------
# Profile of a solve outside ENHSP's counters


def _timed_process(cmd: Sequence[str], timeout: float) -> tuple[float, Any]:
    from ..planners.runner import run_planner

    t0 = time.perf_counter()
    run = run_planner(cmd, timeout=timeout)
    return time.perf_counter() - t0, run


def enhsp_profile(case: Case, *, timeout: float) -> Profile:
    """Solve ``case`` with :func:`tmpgen.solve.solve`, then run the bare ENHSP process on the same
    files with the same parameters (with and without ``-pt``) and time ``java -version``."""
    from up_enhsp.enhsp_planner import ENHSP_JAR

    from ..planners.enhsp_output import interpret
    from ..planners.runner import find_java
    from ..solve import solve

    with tempfile.TemporaryDirectory(prefix="tmpgen-profile-") as work:
        compiled = _build(case, work)
        t0 = time.perf_counter()
        res = solve(compiled, planner="enhsp", timeout=timeout)
        solve_s = time.perf_counter() - t0
        java = find_java()
        params = list(res.params)
        base = [java, *JVM_OPTIONS, "-jar", ENHSP_JAR, "-o", f"{work}/domain.pddl", "-f", f"{work}/problem.pddl",
                "-sp", f"{work}/plan.out", "-npm"]
        process_s, run = _timed_process(base + params, timeout)
        no_pt_s, _ = _timed_process(base + [p for p in params if p != "-pt"], timeout)
        jvm_s, _ = _timed_process([java, "-version"], timeout)
        size = os.path.getsize(f"{work}/problem.pddl")
    stats = interpret(run.stdout, run.stderr, run.retval).stats
    keep = {k: float(stats[k]) for k in ("grounding_ms", "search_ms", "planning_ms") if k in stats}
    h1 = _H1.findall(run.stdout)
    if h1:
        keep["h1_setup_ms"] = float(h1[-1])
    return Profile(case, solve_s, process_s, no_pt_s, jvm_s, keep, size)


# --------------------------------------------------------------------------------------------
# The machine


def _java_version() -> str:
    from ..planners.runner import find_java

    try:
        java = find_java()
        out = subprocess.run([java, "-version"], capture_output=True, text=True, timeout=30)
    except (TmpgenError, OSError, subprocess.TimeoutExpired) as exc:
        return f"unknown ({exc})"
    lines = (out.stderr or out.stdout).strip().splitlines()
    return lines[0] if lines else "unknown"


def machine_info() -> dict[str, str]:
    """CPU model (/proc/cpuinfo), cores, Python, Java, OS: the header of the results."""
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": str(os.cpu_count()), "python": platform.python_version(),
            "java": _java_version(), "os": f"{platform.system()} {platform.release()}"}


# --------------------------------------------------------------------------------------------
# The whole bench


def run_bench(*, smoke: bool = False, repeat: int = 1, timeout: float = 60.0, exact: bool = True,
              progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None, suite: str = "all") -> BenchResult:
    """Run :func:`cases` and the battery pre-checks; :func:`render` turns the result into Markdown."""
    runs = run_cases(cases(smoke=smoke, exact=exact, suite=suite), repeat=repeat, timeout=timeout, progress=progress,
                     runs=SMOKE_RUNS if smoke else EXECUTE_RUNS)
    paper = not smoke and suite != "belief"
    pre = {s: battery_precheck(s) for s in ("corridor_battery", "corridor_battery_low")} if paper else {}
    profiles = tuple(enhsp_profile(Case("profile", delta=1.0, dfactor=2.0, belief=b), timeout=timeout)
                     for b in ("covariance", "trace")) if paper else ()
    return BenchResult(tuple(runs), pre, machine_info(), smoke, repeat, timeout, profiles)


# --------------------------------------------------------------------------------------------
# Markdown


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _i(stats: Mapping[str, float], key: str) -> str:
    v = stats.get(key)
    return "-" if v is None else f"{int(v)}"


def _find(runs: Sequence[Run], group: str, **attrs: Any) -> Run | None:
    for r in runs:
        if r.case.group == group and all(getattr(r.case, k) == v for k, v in attrs.items()):
            return r
    return None


def _status(r: Run | None) -> str:
    if r is None:
        return "not run"
    return r.status if r.solved else f"**{r.status}**"


def _v(r: Run) -> str:
    return "" if r.verdict == "-" else f" ({r.verdict})"


def _why(r: Run) -> str:
    text = "; ".join(r.reasons) if r.reasons else r.message
    text = text.replace("|", "/").replace("\n", " ")
    return text if len(text) <= 240 else text[:237] + "..."


def _header(res: BenchResult) -> list[str]:
    m = res.machine
    what = "smoke run (one cell)" if res.smoke else "full run"
    return [
        "# tmpgen results: the paper's evaluation on the bundled corridor",
        "",
        f"Generated by `tmpgen bench{' --smoke' if res.smoke else ''}` ({what}; `--repeat {res.repeat}`, "
        f"median times; planner timeout {res.timeout:g} s; `tmpgen solve` defaults: flavour "
        f"{DEFAULT_FLAVOUR}, belief {DEFAULT_BELIEF}, ENHSP's default parameters of the flavour).",
        "",
        f"Machine: {m.get('cpu')}, {m.get('cores')} cores; Python {m.get('python')}; {m.get('java')}; {m.get('os')}.",
        "",
        "Times in seconds: *build* = compile (sampling, EKF tables, PDDL, UP problem, files), *solve* = the "
        "planner (ENHSP wall time including the JVM; for the numeric flavour also tmpgen's ground, staged form "
        "of the task, which ENHSP solves: docs/encoding.md section 3, so its node counts include one "
        "`belief_apply` per edge in covariance mode), *validate* = PDDL+ replay + continuous model; *total* = "
        "their sum (end to end).  *trace* = tr(Sigma_g) of the exact EKF along the plan's path at the planning "
        "step.  *expanded* / *evaluated*: ENHSP's expanded nodes and evaluated states (the paper's 'states').  "
        "The paper ran DiNo with external EKF calls on an Intel i7-6500U.",
        "",
    ]


def _table1(res: BenchResult) -> list[str]:
    out = ["## Table I: dFactor x Delta (m = 40, T = 20)", "",
           "| dFactor | Delta | paper states | paper time | paper trace | status | expanded | evaluated | build | "
           "solve | validate | total | trace | verdict |",
           "| ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for (f, d), (ps, pt, ptr) in sorted(PAPER_TABLE1.items()):
        r = _find(res.runs, "table1", delta=d, dfactor=f)
        if r is None:
            continue
        out.append(f"| {f:g} | {d:g} | {ps} | {pt:.2f} | {ptr:.2f} | {_status(r)} | {_i(r.stats, 'expanded')} | "
                   f"{_i(r.stats, 'evaluated')} | {r.build_s:.2f} | {r.solve_s:.2f} | {r.validate_s:.2f} | "
                   f"{r.total_s:.2f} | {_f(r.trace, '.4f')} | {r.verdict} |")
    notes = [f"- dFactor {r.case.dfactor:g}, Delta {r.case.delta:g}: {r.status}: {_why(r)}"
             for r in res.runs if r.case.group == "table1" and (r.verdict != "VALID")]
    return out + ([""] + notes if notes else []) + [""]


def _gap(res: BenchResult) -> list[str]:
    out = ["## Optimality gap per Table I cell (ENHSP against the exact planner)", "",
           "J = path length + w tr(Sigma_g), the paper's cost, which the exact planner minimises (w = the "
           "compile option trace_weight; the PDDL metric ENHSP sees may hold the distance alone; tr(Sigma_g) by "
           "the exact EKF at the planning step), for both plans on the same compiled task; gap = J(ENHSP) - "
           "J(exact) (>= 0: the exact planner is optimal).", "",
           "| dFactor | Delta | w | J ENHSP | J exact | gap | gap % | ENHSP solve | exact solve | exact status (verdict) | "
           "exact path |",
           "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |"]
    for f, d in sorted(PAPER_TABLE1):
        a, b = _find(res.runs, "table1", delta=d, dfactor=f), _find(res.runs, "exact", delta=d, dfactor=f)
        if a is None or b is None:
            continue
        gap = None if a.cost is None or b.cost is None else a.cost - b.cost
        pct = None if gap is None or not b.cost else 100.0 * gap / b.cost
        w = a.weight if a.weight is not None else b.weight
        out.append(f"| {f:g} | {d:g} | {_f(w, 'g')} | {_f(a.cost, '.3f')} | {_f(b.cost, '.3f')} | {_f(gap, '.3f')} | "
                   f"{_f(pct, '.1f')} | {a.solve_s:.2f} | {b.solve_s:.2f} | {_status(b)}{_v(b)} | "
                   f"{' '.join(b.path) if b.path else _why(b)} |")
    return out + [""]


def _modes(res: BenchResult) -> list[str]:
    out = ["## Belief modes and flavours side by side (Table I cells)", "",
           "| dFactor | Delta | flavour | belief | status | expanded | |A| | |P| | |E| | build | solve | "
           "validate | total | trace | verdict |",
           "| ---: | ---: | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    rows = [r for r in res.runs if r.case.group in ("table1", "modes")]
    for r in sorted(rows, key=lambda r: (r.case.dfactor or 0, r.case.delta or 0, r.case.flavour, r.case.belief)):
        g = r.ground
        out.append(f"| {r.case.dfactor:g} | {r.case.delta:g} | {r.case.flavour} | {r.case.belief} | {_status(r)} | "
                   f"{_i(r.stats, 'expanded')} | {g.get('A', '-')} | {g.get('P', '-')} | {g.get('E', '-')} | "
                   f"{r.build_s:.2f} | {r.solve_s:.2f} | {r.validate_s:.2f} | {r.total_s:.2f} | "
                   f"{_f(r.trace, '.4f')} | {r.verdict} |")
    notes = [f"- {r.case.label}: {r.status}: {_why(r)}" for r in rows
             if r.case.group == "modes" and r.verdict != "VALID"]
    return out + ([""] + notes if notes else []) + [""]


def _battery(res: BenchResult) -> list[str]:
    out = ["## Battery experiment (corridor, dFactor 2, Delta 1, eta 0.20)", "",
           "| scenario | paper | planner | status | expanded | time (end to end) | trace | verdict | reason |",
           "| --- | --- | --- | --- | ---: | ---: | ---: | --- | --- |"]
    for name in ("corridor_battery", "corridor_battery_low"):
        pre = res.prechecks.get(name)
        if pre is not None:
            out.append(f"| {name} | {PAPER_BATTERY[name]} | pre-check | "
                       f"{'path may exist' if pre.feasible else '**infeasible**'} | - | {pre.seconds:.2f} | - | - | "
                       f"{pre.reason} |")
        for group in ("battery", "battery-exact"):
            r = _find(res.runs, group, scenario=name)
            if r is None:
                continue
            out.append(f"| {name} | {PAPER_BATTERY[name]} | {r.case.planner} | {_status(r)} | "
                       f"{_i(r.stats, 'expanded')} | {r.total_s:.2f} | {_f(r.trace, '.4f')} | {r.verdict} | "
                       f"{'' if r.verdict == 'VALID' else _why(r)} |")
    return out + [""]


def _scaling(res: BenchResult) -> list[str]:
    out = ["## Scaling: m poses (corridor, Delta 1, dFactor 1)", "",
           "| m | status | |A| actions | |P| processes | |E| events | expanded | build | solve | validate | total | "
           "trace | verdict |",
           "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for r in sorted((r for r in res.runs if r.case.group == "scaling"), key=lambda r: r.case.poses or 0):
        g = r.ground
        out.append(f"| {r.case.poses} | {_status(r)} | {g.get('A', '-')} | {g.get('P', '-')} | {g.get('E', '-')} | "
                   f"{_i(r.stats, 'expanded')} | {r.build_s:.2f} | {r.solve_s:.2f} | {r.validate_s:.2f} | "
                   f"{r.total_s:.2f} | {_f(r.trace, '.4f')} | {r.verdict} |")
    notes = [f"- m = {r.case.poses}: {r.status}, {r.verdict}: {_why(r)}" for r in res.runs
             if r.case.group == "scaling" and r.verdict != "VALID"]
    if any(r.verdict == "FLAWED" for r in res.runs if r.case.group == "scaling"):
        notes.append("- FLAWED = the plan is PDDL-valid (the replay agrees with the planner) but a continuous-model "
                     "check failed, as listed above: the encoding carries no clearance (chance) "
                     "constraint, so the distance-shortest path of a dense roadmap runs closer to the walls than "
                     "its 3-sigma position ellipse.")
    return out + ([""] + notes if notes else []) + [""]


def _profiles(res: BenchResult) -> list[str]:
    out = ["## Where a solve's time goes (corridor, Delta 1, dFactor 2, PDDL+)", "",
           "*solve*: tmpgen.solve.solve (UP engine, files, JVM, ENHSP, reading the output); *ENHSP process*: the "
           "bare `java -jar enhsp.jar` on the same files and parameters; *without -pt*: the same without the "
           "trajectory (plan simulation); ENHSP's own counters of the bare run; *rest* = process - JVM start - "
           "ENHSP's counters (parsing the PDDL, building the task, printing).", "",
           "| belief | problem.pddl [kB] | solve | ENHSP process | without -pt | JVM start | grounding | "
           "heuristic setup | search | rest |",
           "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for p in res.profiles:
        e = p.enhsp_ms
        known = sum(e.get(k, 0.0) for k in ("grounding_ms", "h1_setup_ms", "search_ms")) / 1000
        out.append(f"| {p.case.belief} | {p.problem_bytes / 1000:.0f} | {p.solve_s:.2f} | {p.process_s:.2f} | "
                   f"{p.process_no_pt_s:.2f} | {p.jvm_s:.2f} | {e.get('grounding_ms', 0) / 1000:.2f} | "
                   f"{e.get('h1_setup_ms', 0) / 1000:.2f} | {e.get('search_ms', 0) / 1000:.2f} | "
                   f"{max(p.process_s - p.jvm_s - known, 0.0):.2f} |")
    return out + [""]


def _floor_checks(res: BenchResult) -> list[tuple[str, Run | None, float, float | None]]:
    """(what, run, floor, measured seconds or None when not run) for every floor."""
    checks: list[tuple[str, Run | None, float, float | None]] = []
    for r in res.runs:
        c = r.case
        if c.group == "table1":
            lim = FLOORS["cell_delta1_dfactor2"] if (c.delta, c.dfactor) == (1.0, 2.0) else FLOORS["cell"]
            checks.append((f"Table I dFactor {c.dfactor:g} Delta {c.delta:g}: solved, valid, end to end", r, lim,
                           r.total_s if r.verdict == "VALID" else None))
        elif c.group == "modes" and c.flavour == "pddl+":
            lim = FLOORS["pddl+_delta05"] if c.delta == 0.5 else FLOORS["pddl+_delta_ge1"]
            checks.append((f"PDDL+ {c.belief} dFactor {c.dfactor:g} Delta {c.delta:g}", r, lim,
                           r.total_s if r.verdict == "VALID" else None))
        elif c.group == "scaling" and c.poses == 400:
            # the floor is on time: a plan found and validated; the verdict is reported beside it (a
            # FLAWED plan is PDDL-valid and its continuous-model findings are listed under Scaling)
            checks.append((f"m = 400 end to end (solved and validated: {r.verdict})", r, FLOORS["m400"],
                           r.total_s if r.verdict in ("VALID", "FRAGILE", "FLAWED") else None))
        elif c.group in ("battery", "battery-exact") and c.scenario == "corridor_battery_low":
            said = r.status == "unsolvable"
            who = "ENHSP" if c.planner == "enhsp" else "the exact planner"
            checks.append((f"40 % battery: infeasibility said by {who}, end to end", r, FLOORS["battery_low"],
                           r.total_s if said else None))
    pre = res.prechecks.get("corridor_battery_low")
    if pre is not None:
        checks.append(("40 % battery: infeasibility said by the pre-check", None, FLOORS["battery_low"],
                       pre.seconds if not pre.feasible else None))
    return checks


#: Tasks of the belief-binding suite built to have no plan (the floors ask for a proof, not a plan);
#: a task the exact planner proves infeasible (no safe plan at k = 3) is held to the same floor.
BELIEF_INFEASIBLE = ("detour_hall_battery_low", "detour_lanes_battery_low", "two_rooms")


def _belief_floor(res: BenchResult, r: Run) -> list[tuple[str, Run | None, float, float | None]]:
    """The issue's floors on one belief-suite run: a feasible task solved and VALID in 10 s end to
    end by ENHSP's default flavour (60 s at m = 200) with J within 2 % of the exact optimum, in 1 s
    of solve time by the exact planner (10 s at m = 200); an infeasible one proved so in 5 s
    (battery) or 10 s (60 s) end to end."""
    c = r.case
    if c.group == "belief-papernoise":  # the issue's "Table I at the paper's noise level"
        return [(f"Table I at the paper's noise ({c.scenario}, chance constraint off), dFactor {c.dfactor:g} "
                 f"Delta {c.delta:g}: solved, valid, end to end", r, FLOORS["cell"],
                 r.total_s if r.verdict == "VALID" else None)]
    big = c.poses is not None and c.poses > 100
    who = "exact" if c.planner == "exact" else f"ENHSP {c.flavour}"
    what = f"belief suite {c.scenario}{f' m = {c.poses}' if c.poses else ''}, {who}"
    ref = _find(res.runs, "belief-exact", scenario=c.scenario, poses=c.poses)
    if c.scenario in BELIEF_INFEASIBLE or (ref is not None and ref.status == "unsolvable"):
        lim = 5.0 if "battery" in c.scenario else (60.0 if big else 10.0)
        return [(f"{what}: no plan, proved", r, lim, r.total_s if r.status == "unsolvable" else None)]
    if c.planner == "exact":  # the planner's time (the build's EKF and chance tables are the same for all three rows)
        return [(f"{what}: solved, valid (solve time)", r, 10.0 if big else 1.0,
                 r.solve_s if r.verdict == "VALID" else None)]
    if c.flavour != DEFAULT_FLAVOUR:
        return []
    close = ref is not None and ref.cost and r.cost is not None and r.cost <= 1.02 * ref.cost
    return [(f"{what}: solved, valid, J within 2 % of exact", r, 60.0 if big else 10.0,
             r.total_s if r.verdict == "VALID" and close else None)]


def _profile(r: Run) -> str:
    st = r.stats
    parts = [f"build {r.build_s:.2f}"]
    known = 0.0
    for key, name in (("grounding_ms", "ground"), ("h1_setup_ms", "heuristic setup"), ("search_ms", "search")):
        if key in st:
            parts.append(f"{name} {st[key] / 1000:.2f}")
            known += st[key] / 1000
    parts.append(f"other solve (JVM, parse, AIBR, tmpgen I/O) {max(r.solve_s - known, 0.0):.2f}")
    parts.append(f"validate {r.validate_s:.2f}")
    return ", ".join(parts)


def _floors(res: BenchResult) -> list[str]:
    out = ["## Floors (tmpgen solve defaults, 2 cores)", "",
           "| check | floor [s] | measured [s] | met |", "| --- | ---: | ---: | --- |"]
    misses = []
    for what, r, lim, secs in _floor_checks(res):
        met = secs is not None and secs <= lim
        out.append(f"| {what} | {lim:g} | {_f(secs)} | {'yes' if met else '**no**'} |")
        if not met and r is not None:
            misses.append(f"- {what}: {r.status}, verdict {r.verdict}, total {r.total_s:.2f} s; profile: "
                          f"{_profile(r)}{'' if r.verdict == 'VALID' else '; ' + _why(r)}")
    if misses:
        out += ["", "Missed floors, with where the time goes (ENHSP's own grounding / heuristic setup / search "
                "times; the rest of the solve time is the JVM, parsing, AIBR preprocessing and tmpgen reading the output):", ""] + misses
    return out + [""]


def _belief_suite(res: BenchResult) -> list[str]:
    out = [BELIEF_TITLE, "",
           "Bundled tasks where the belief binds (docs/scenario.md, \"Belief-binding scenarios\"): eta between "
           "the goal traces of the routes, a battery that allows the detour at 80 % and not at 40 %, a task "
           "no route solves within eta, and the office and the ROS warehouse.  Each task is solved by ENHSP "
           "(`tmpgen solve` defaults, numeric and pddl+ flavours) and by the exact planner on the same roadmap.  "
           "*total* = build + solve + validate [s]; *nodes / labels* = ENHSP's expanded nodes or the exact "
           "planner's expanded labels; J = path length + w tr(Sigma_g) (tr by the exact EKF of the planning "
           "model); gap = J - J(exact) in % of J(exact).  *executed*: the validator's execution check, the plan "
           "run in tmpgen simulate's world (seeded; 95 % Wilson intervals): *within eta* the share of runs that "
           "arrive with tr(Sigma) < eta (promise >= 0.95), *collisions* the share of runs whose true disc leaves "
           "the free space (promise <= the chance constraint's Boole bound per run); FRAGILE = valid in the model, "
           "its execution breaks a promise.", "",
           "| scenario | m | planner | status | total | nodes / labels | length | trace | eta | J | gap % | verdict | "
           "executed within eta | executed collisions |",
           "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: |"]
    notes = []
    for name, m in BELIEF_SUITE:
        ref = _find(res.runs, "belief-exact", scenario=name, poses=m)
        rows = [_find(res.runs, "belief", scenario=name, poses=m, flavour=fl) for fl in BELIEF_FLAVOURS] + [ref]
        for r in rows:
            if r is None:
                continue
            try:
                sc = _scenario(r.case)
                # the eta the task was compiled at; a row that never compiled shows the scenario's
                eta, poses = (r.eta if r.status != "build-error" else sc.planning.eta), sc.planning.poses
            except Exception:  # the row's status already says why (build-error)
                eta, poses = None, m
            who = "exact" if r.case.planner == "exact" else f"ENHSP {r.case.flavour}"
            gap = None
            if ref is not None and ref.cost and r.cost is not None and r is not ref:
                gap = 100.0 * (r.cost - ref.cost) / ref.cost
            out.append(f"| {name} | {poses} | {who} | {_status(r)} | {r.total_s:.2f} | {_i(r.stats, 'expanded')} | "
                       f"{_f(r.length)} | {_f(r.trace, '.4f')} | {_f(eta, 'g')} | {_f(r.cost, '.3f')} | "
                       f"{_f(gap, '.1f')} | {r.verdict} | {_rate(r, 'eta_rate')} | {_rate(r, 'collision_rate')} |")
            if r.verdict not in ("VALID", "-") or not r.solved:
                notes.append(f"- {name} (m = {poses}), {who}: {r.status}: {_why(r)}")
    out += [""] + notes if notes else []
    out += _paper_noise(res)
    out += ["", "### Floors of the suite (issue 15)", "", "| check | floor [s] | measured [s] | met |",
            "| --- | ---: | ---: | --- |"]
    for r in res.runs:
        if r.case.group.startswith("belief"):
            for what, _, lim, secs in _belief_floor(res, r):
                met = secs is not None and secs <= lim
                out.append(f"| {what} | {lim:g} | {_f(secs)} | {'yes' if met else '**no**'} |")
    return out + [""]


def _rate(r: Run, key: str) -> str:
    """An executed rate of the run's execution check as ``value [lo, hi]`` ("-": not run, or no eta)."""
    iv = (r.execution or {}).get(key)
    return "-" if not iv else f"{iv['value']:.2f} [{iv['lo']:.2f}, {iv['hi']:.2f}]"


def _paper_noise(res: BenchResult) -> list[str]:
    """Table I's grid on :data:`PAPER_NOISE` without the chance constraint (empty when not run)."""
    runs = [r for r in res.runs if r.case.group == "belief-papernoise"]
    if not runs:
        return []
    out = ["", f"### Table I at the paper's noise ({PAPER_NOISE}, chance constraint off)", "",
           f"The paper's own task: `{PAPER_NOISE}` (the paper's odometry and sensor noise, eta 0.20) at Table I's "
           "settings, solved by `tmpgen solve --no-chance` defaults.  With the constraint on it has no safe plan "
           "(the first rows of the suite), not even at k = 1 (`python benchmarks/bench_paper_noise.py`): the "
           "verdict column shows what the validator's 3-sigma ellipse check says of the paper's plans.", "",
           "| dFactor | Delta | paper time | paper trace | status | nodes | total | trace | J | verdict |",
           "| ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | --- |"]
    for r in sorted(runs, key=lambda r: (r.case.dfactor or 0.0, r.case.delta or 0.0)):
        f, d = r.case.dfactor or 0.0, r.case.delta or 0.0
        _, pt, ptr = PAPER_TABLE1.get((f, d), (0, math.nan, math.nan))
        out.append(f"| {f:g} | {d:g} | {pt:.2f} | {ptr:.2f} | {_status(r)} | {_i(r.stats, 'expanded')} | "
                   f"{r.total_s:.2f} | {_f(r.trace, '.4f')} | {_f(r.cost, '.3f')} | {r.verdict} |")
    notes = [f"- dFactor {r.case.dfactor:g}, Delta {r.case.delta:g}: {r.status}: {_why(r)}"
             for r in runs if r.verdict != "VALID"]
    return out + ([""] + notes if notes else [])


BELIEF_TITLE = "## The belief-binding suite"


def splice_belief(old: str, new: str) -> str:
    """``old`` (a results file) with its belief-binding section replaced by the one in ``new``
    (``tmpgen bench --suite belief`` keeps the paper's tables of the last full run); appended
    before the floors when ``old`` has none."""
    def section(text: str) -> tuple[int, int] | None:
        i = text.find(BELIEF_TITLE)
        if i < 0:
            return None
        j = text.find("\n## ", i + len(BELIEF_TITLE))
        return i, len(text) if j < 0 else j + 1

    got = section(new)
    if got is None:
        return old
    part = new[got[0]:got[1]].rstrip("\n") + "\n\n"
    where = section(old)
    if where is None:
        k = old.find("## Floors")
        where = (k, k) if k >= 0 else (len(old), len(old))
    return (old[:where[0]] + part + old[where[1]:]).rstrip("\n") + "\n"


def render(res: BenchResult) -> str:
    """``docs/results.md``: header, Table I, optimality gap, modes, battery, scaling, the
    belief-binding suite, floors."""
    lines = _header(res) + (_table1(res) if any(r.case.group == "table1" for r in res.runs) else [])
    if any(r.case.group == "exact" for r in res.runs):
        lines += _gap(res)
    if any(r.case.group == "modes" for r in res.runs):
        lines += _modes(res)
    if any(r.case.group.startswith("battery") for r in res.runs):
        lines += _battery(res)
    if any(r.case.group == "scaling" for r in res.runs):
        lines += _scaling(res)
    if res.profiles:
        lines += _profiles(res)
    if any(r.case.group.startswith("belief") for r in res.runs):
        lines += _belief_suite(res)
    lines += _floors(res)
    return "\n".join(lines).rstrip() + "\n"
