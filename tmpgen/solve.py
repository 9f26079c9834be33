"""``tmpgen solve``'s library side: :func:`solve` runs ENHSP (or the exact planner) on a compiled
task and returns a frozen, keyword-built :class:`SolveResult`.

The parts live in :mod:`tmpgen.planners`: the child-process runner and Java lookup
(:mod:`~tmpgen.planners.runner`), ENHSP's output parser (:mod:`~tmpgen.planners.enhsp_output`),
the parameter table (:mod:`~tmpgen.compiler.params`), the ``tmpgen-enhsp`` engine
(:mod:`~tmpgen.planners.enhsp`), the one :class:`~tmpgen.planners.status.Status`, and the exact
planner (:mod:`~tmpgen.planners.exact`, :mod:`~tmpgen.planners.exact.engine`).  A build
directory's names.json is read through :class:`tmpgen.compiler.manifest.Manifest`.
"""

from __future__ import annotations

import contextlib
import json
import re
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union

from .arguments import check_memory_mb, check_positive, check_timeout, check_type, given
from .errors import ArgumentError, PlannerError
from .compiler.manifest import Manifest
from .plan import Plan, plan_waypoints
from .planners.enhsp import ENGINE_NAME, PddlText, TmpgenEnhspEngine, register_engines
from .planners.enhsp_output import PrintedHappening, final_state, is_timed, number
from .compiler.params import DEFAULT_PARAMS, enhsp_params
from .planners.runner import find_java
from .planners.up_plan import from_up_plan
from .planners.status import EXIT_CODES, Status, from_up_status
from .timing import Progress, StageTimes, silent

if TYPE_CHECKING:
    from .compiler.compiler import Compiled

#: What :func:`solve` accepts: a compiled task, a build directory, or (domain.pddl, problem.pddl).
SolveInput = Union["Compiled", str, Path, tuple[Union[str, Path], Union[str, Path]]]

__all__ = ["SolveResult", "Status", "solve", "pareto", "ParetoResult", "result_files", "summary", "path_of", "read_names",
           "DEFAULT_PARAMS", "EXIT_CODES", "ENGINE_NAME", "register_engines"]


@dataclass(frozen=True, kw_only=True)
class SolveResult:
    """The outcome of :func:`solve` (frozen, built by keyword; ``to_json`` is what ``result.json``
    holds).  ``params`` are the planner's flags as run, ``up_plan`` the plan on the UP problem
    (None for raw files), ``events``/``waits`` ENHSP's printed events and waiting intervals,
    ``final_state`` the numeric fluents at the end of ENHSP's ``-pt`` trajectory; ``anytime`` the
    guided anytime loop's record (:mod:`tmpgen.planners.anytime`: cost, proven lower bound, rounds),
    None for a single run; ``times`` the wall time of each stage that ran (:class:`tmpgen.timing.StageTimes`:
    :func:`solve` times the pre-checks and the planner, :func:`tmpgen.pipeline.run` adds the build,
    the validation and the total)."""

    status: Status
    message: str
    planner: str
    params: tuple[str, ...] = ()
    plan: Plan | None = None
    up_plan: Any = field(default=None, compare=False, repr=False)
    stats: Mapping[str, float] = field(default_factory=dict)
    events: tuple[PrintedHappening, ...] = ()
    waits: tuple[PrintedHappening, ...] = ()
    wall_time: float = 0.0
    final_state: Mapping[str, float] = field(default_factory=dict)
    trace_at_goal: float | None = None
    path: tuple[Mapping[str, Any], ...] = ()
    validation: Mapping[str, Any] | None = None
    anytime: Mapping[str, Any] | None = None
    java: str | None = None
    stdout: str = field(default="", repr=False, compare=False)
    stderr: str = field(default="", repr=False, compare=False)
    #: the short answer a user reads first (None: the message is short enough); the message keeps
    #: the whole reason
    headline: str | None = None
    times: StageTimes = field(default_factory=StageTimes, compare=False)
    #: which planner produced ``plan`` when not ``planner`` (``"exact pre-check"``: its plan had the
    #: lower J, :func:`_best_of`); result.json's ``plan_source`` says it either way
    plan_source: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.status, Status):
            raise PlannerError(f"status: must be a Status, got {self.status!r}")
        if self.status in (Status.SOLVED, Status.INVALID, Status.FRAGILE) and self.plan is None:
            raise PlannerError(f"status {self.status.value!r} needs a plan")

    @property
    def exit_code(self) -> int:
        return self.status.exit_code

    def with_validation(self, ok: bool, reasons: Sequence[str], *, details: Mapping[str, Any] | None = None,
                        skipped: bool = False, error: bool = False, fragile: bool = False) -> "SolveResult":
        """A copy with the validator's verdict: INVALID when it failed, FRAGILE when the plan is
        valid in the model but its execution check broke the promise (``fragile``), ERROR when the
        validator itself failed (``error``), unchanged with ``ok`` None when validation was
        ``skipped``.  ``details`` (the verdict's ``to_dict``) holds the ``execution`` block."""
        failed = not ok and not skipped
        status = self.status
        if failed and self.status is Status.SOLVED:
            status = Status.ERROR if error else Status.FRAGILE if fragile else Status.INVALID
        what = "the validator failed" if error else "the plan is fragile" if fragile else "validation failed"
        msg = f"{self.message}; {what}: {'; '.join(reasons)}" if failed else self.message
        verdict: dict[str, Any] = {"ok": None if skipped else bool(ok), "reasons": list(reasons)}
        if error:
            verdict["error"] = True
        if details is not None:
            verdict["details"] = dict(details)
            verdict["verdict"] = details.get("verdict")
        return replace(self, status=status, message=msg, validation=verdict)

    @property
    def execution(self) -> Mapping[str, Any] | None:
        """The validator's execution check (``validation.details.execution``: runs, seed, the
        executed ``eta_rate`` and ``collision_rate`` with their 95 % intervals, the planned and
        executed traces, its ``verdict``), None when it did not run."""
        return ((self.validation or {}).get("details") or {}).get("execution")

    def to_json(self) -> dict[str, Any]:
        plan = self.plan
        return {
            "status": self.status.value,
            "exit_code": self.exit_code,
            "message": self.message,
            **({"headline": self.headline} if self.headline is not None else {}),
            "planner": self.planner,
            "flags": list(self.params),
            "java": self.java,
            "wall_time": round(self.wall_time, 3),
            "stats": {k: self.stats[k] for k in sorted(self.stats)},
            "plan_length": len(plan.steps) if plan else 0,
            "makespan": plan.makespan if plan and plan.timed else None,
            "plan": [str(s) for s in plan.steps] if plan else [],
            "events": [h.to_json() for h in self.events],
            "waits": [h.to_json() for h in self.waits],
            "final_state": {k: self.final_state[k] for k in sorted(self.final_state)},
            "trace_at_goal": self.trace_at_goal,
            "path": [dict(p) for p in self.path],
            "validation": self.validation,
            "execution": self.execution,
            **({"anytime": dict(self.anytime)} if self.anytime is not None else {}),
            "times": self.times.to_json(),
            "plan_source": (self.plan_source or self.planner) if plan else None,
        }


def _read(path: Path, what: str) -> str:
    from .errors import InputFileError
    from .fileio import read_text
    from .limits import PDDL_BYTES

    try:
        return read_text(path, PDDL_BYTES, what)
    except InputFileError as exc:
        raise PlannerError(f"{what} {str(path)!r}: {exc}") from None


@dataclass(frozen=True)
class _Inputs:
    domain: str
    problem: str
    manifest: Manifest | None
    compiled: Any  # a tmpgen.compiler.compiler.Compiled, or None for files
    directory: Path | None


def read_names(directory: str | Path) -> Manifest | None:
    """``DIR/names.json`` as a :class:`~tmpgen.compiler.manifest.Manifest`, or None when there is none (raw PDDL files)."""
    return Manifest.find(directory, error=PlannerError)


def _inputs(source: Any) -> _Inputs:  # duck-typed: a Compiled has domain_text and problem_text
    """Accept a Compiled, a build directory, or a (domain path, problem path) pair."""
    if hasattr(source, "domain_text") and hasattr(source, "problem_text"):
        names = getattr(source, "names", None)
        return _Inputs(source.domain_text, source.problem_text, Manifest.from_json(names) if names is not None else None,
                       source, None)
    if isinstance(source, (str, Path)):
        d = Path(source)
        if not d.is_dir():
            raise PlannerError(f"input {str(d)!r}: not a build directory (give domain and problem files)")
        source = (d / "domain.pddl", d / "problem.pddl")
    if not isinstance(source, (tuple, list)) or len(source) != 2 or not all(isinstance(x, (str, Path)) for x in source):
        raise ArgumentError(f"solve: compiled_or_paths: expected a Compiled, a build directory or (domain, problem) "
                            f"paths, got {given(source)}")
    dom, prob = Path(source[0]), Path(source[1])
    manifest = read_names(prob.parent)
    domain_text, problem_text = _read(dom, "domain file"), _read(prob, "problem file")
    _check_domain_name(domain_text, problem_text, dom, prob)
    return _Inputs(domain_text, problem_text, manifest, None, prob.parent)


_DOMAIN_NAME = re.compile(r"\(\s*define\s*\(\s*domain\s+([^\s()]+)", re.I)
_PROBLEM_DOMAIN = re.compile(r"\(\s*:domain\s+([^\s()]+)", re.I)


def _check_domain_name(domain_text: str, problem_text: str, dom: Path, prob: Path) -> None:
    """The problem must name the domain it is given with (PDDL names ignore case)."""
    d, p = _DOMAIN_NAME.search(domain_text[:4096]), _PROBLEM_DOMAIN.search(problem_text[:4096])
    if d is not None and p is not None and d.group(1).lower() != p.group(1).lower():
        raise PlannerError(f"{prob}: (:domain {p.group(1)[:60]}) does not name the domain of {dom} "
                           f"({d.group(1)[:60]})")


def _trace(state: Mapping[str, float], manifest: Manifest | None) -> float | None:
    """The covariance trace in ``state``: ``tr`` (trace mode) or ``s11 + s22 + s33`` (covariance)."""
    belief = manifest.belief if manifest is not None else None
    if belief in (None, "trace") and "tr" in state:
        return state["tr"]
    if belief in (None, "covariance") and all(k in state for k in ("s11", "s22", "s33")):
        return state["s11"] + state["s22"] + state["s33"]
    return None


def path_of(plan: Plan, manifest: Manifest | Mapping[str, Any] | None) -> tuple[dict[str, Any], ...]:
    """The waypoints a plan visits (:func:`tmpgen.plan.plan_waypoints`), with their node, pose and
    role from names.json."""
    if manifest is not None and not isinstance(manifest, Manifest):
        manifest = Manifest.from_json(manifest)
    wps = manifest.waypoints if manifest is not None else {}
    seq = plan_waypoints(plan)
    lower = {str(k).lower(): (k, v) for k, v in wps.items()}
    out = []
    for w in seq:
        entry: dict[str, Any] = {"name": w}
        if w in lower:
            info = lower[w][1]
            entry.update({k: info[k] for k in ("node", "pose", "role") if k in info})
        out.append(entry)
    return tuple(out)


def _compiled_problem(inputs: _Inputs) -> Any:
    """The compiled UP problem: the given Compiled's, or rebuilt from a build directory's names.json."""
    if inputs.compiled is not None:
        return inputs.compiled.up_problem
    if inputs.manifest is None or inputs.directory is None:
        raise PlannerError("planners other than 'enhsp' need a compiled problem: give a scenario or a build "
                           "directory with names.json")
    from .compiler.compiler import Compiled

    return Compiled.from_dir(inputs.directory).up_problem


#: ``solve(planner=...)`` names of tmpgen's own engines; any other name is a unified-planning
#: engine (``OneshotPlanner(name=...)``), e.g. ``lpg`` (up-lpg) or ``tamer`` (up-tamer).
TMPGEN_PLANNERS = {"enhsp": ENGINE_NAME, "exact": "tmpgen-exact"}


def up_engine_problem(name: str, problem: Any) -> tuple[Any, str]:
    """``problem`` as the unified-planning engine ``name`` can take it, and a note on what changed.

    An engine that supports the problem kind gets it as is; one that supports it only without the
    quality metric (LPG and TAMER do not take ``FINAL_VALUE``, the files' ``minimize total-cost``)
    gets a copy without it (note: "metric dropped"); otherwise :class:`PlannerError` naming the
    kind's features the engine lacks (e.g. the PDDL+ flavour's processes and events)."""
    from unified_planning.shortcuts import get_environment

    register_engines()
    factory = get_environment().factory
    if name not in factory.engines:
        planners = sorted(n for n in factory.engines if "[" not in n and not n.startswith(("up_", "sequential_"))
                          and n not in TMPGEN_PLANNERS.values())
        raise PlannerError(f"planner: unknown engine {name!r}; tmpgen's: {', '.join(TMPGEN_PLANNERS)}; "
                           f"unified-planning's here: {', '.join(planners)}")
    engine = factory.engine(name)
    if not hasattr(engine, "supports") or not hasattr(engine, "supported_kind"):
        raise PlannerError(f"planner: {name!r} is not a planning engine")
    kind = problem.kind
    if engine.supports(kind):
        return problem, ""
    bare = problem.clone()
    bare.clear_quality_metrics()
    if problem.quality_metrics and engine.supports(bare.kind):
        return bare, f"metric dropped: {name} does not take {problem.quality_metrics[0]}"
    missing = sorted(str(f) for f in kind.features if f not in engine.supported_kind().features)
    raise PlannerError(f"planner {name!r} does not support this problem kind (lacks {', '.join(missing)}); "
                       "the numeric flavour (--flavour numeric) has no processes or events")


def oneshot_planner(**kwargs: Any) -> Any:
    """``OneshotPlanner(**kwargs)``, with unified-planning's credits banner printed at most once per
    process.

    UP prints the engine's credits (ENHSP's developers, in colour) to its environment's
    ``credits_stream`` (stdout unless set) each time a ``OneshotPlanner`` is built: a script that
    follows the README's API example (``tmpgen.run``, then ``tmpgen.solve``) printed it twice, and a
    loop of solves once per solve.  tmpgen keeps UP's convention of crediting the engine, once:
    after the first planner is built, the stream is turned off if it is still UP's default (this
    process's stdout); a stream the caller set, or None, is left as it is.  The CLI turns it off
    before anything (its stdout is the command's report), and so do sweep workers."""
    import sys

    from unified_planning.shortcuts import OneshotPlanner, get_environment

    env = get_environment()
    engine = OneshotPlanner(**kwargs)
    if env.credits_stream is not None and env.credits_stream in (sys.stdout, sys.__stdout__):
        env.credits_stream = None  # printed once (just now); not again
    return engine


def plain_decimal(value: Any, precision: int = 10) -> str:
    """A unified-planning real constant (a ``Fraction``) as a plain decimal, never an exponent: the
    decimal unified-planning's PDDL writer computes (``precision`` significant digits, its
    ``DECIMAL_PRECISION``; exact for the portable profile's short decimals), in positional notation
    (``0.0000759822``, not UP's ``7.59822e-05``, which LPG's parser refuses)."""
    from decimal import Decimal, localcontext
    from fractions import Fraction

    frac = Fraction(value)
    with localcontext() as ctx:
        ctx.prec = precision
        dec = frac.numerator / Decimal(frac.denominator)
    text = format(dec.normalize() if dec != 0 else Decimal(0), "f")
    return "0" if text in ("0", "-0") else text


_PLAIN_LOCK = threading.Lock()
_PLAIN_DEPTH = [0]


@contextlib.contextmanager
def plain_pddl_numbers() -> Iterator[None]:
    """While a unified-planning engine writes its PDDL files (up-lpg goes through UP's
    ``PDDLWriter``), every real constant is written by :func:`plain_decimal`: the same value as UP
    1.3's ``ConverterToPDDLString.walk_real_constant`` (``str(float(decimal))``), without its
    exponent notation for ``|x| < 1e-4``.  Re-entrant and thread-safe (a depth count); UP's own
    method is put back when the last user leaves; a UP without that method is left alone."""
    try:
        from unified_planning.io import pddl_writer
    except ImportError:  # pragma: no cover - unified-planning is a dependency
        yield
        return
    cls: Any = getattr(pddl_writer, "ConverterToPDDLString", None)
    original = None if cls is None else cls.__dict__.get("walk_real_constant")
    if cls is None or original is None:
        yield
        return

    def walk_real_constant(self: Any, expression: Any, args: Any) -> str:
        return plain_decimal(expression.constant_value(), getattr(self, "DECIMAL_PRECISION", 10))

    with _PLAIN_LOCK:
        if _PLAIN_DEPTH[0] == 0:
            cls.walk_real_constant = walk_real_constant
        _PLAIN_DEPTH[0] += 1
    try:
        yield
    finally:
        with _PLAIN_LOCK:
            _PLAIN_DEPTH[0] -= 1
            if _PLAIN_DEPTH[0] == 0:
                cls.walk_real_constant = original


def _up_planner(inputs: _Inputs, planner: str, timeout: float | None) -> SolveResult:
    """Run a unified-planning engine (``tmpgen-exact``, or any UP engine name) on the compiled
    problem through ``OneshotPlanner`` and read its result."""
    import warnings

    register_engines()
    name = TMPGEN_PLANNERS.get(planner, planner)
    if planner in TMPGEN_PLANNERS:  # tmpgen's own engine knows every compiled problem (the battery process too)
        problem, note = _compiled_problem(inputs), ""
    else:
        problem, note = up_engine_problem(name, _compiled_problem(inputs))
    start = time.monotonic()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # UP's "cannot establish ...", up-tamer's "does not support timeout"
        try:
            with oneshot_planner(name=name) as engine, plain_pddl_numbers():
                res = engine.solve(problem, timeout=timeout)
        except PlannerError:
            raise
        except Exception as exc:  # a third-party engine's own failure: a status, worded, not a traceback
            return SolveResult(status=Status.CRASH, message=f"{name} failed: {type(exc).__name__}: "
                               f"{str(exc).splitlines()[0] if str(exc) else ''}", planner=planner,
                               wall_time=time.monotonic() - start)
    wall = time.monotonic() - start
    status = from_up_status(res.status)
    plan = from_up_plan(res.plan, timed=is_timed(inputs.domain)) if res.plan is not None else None
    if status is Status.SOLVED and plan is None:
        status = Status.BAD_OUTPUT
    msg = "; ".join(m.message for m in res.log_messages or [] if m.message) or f"{name}: {res.status.name}"
    if note:
        msg = f"{msg} ({note})"
    stats: dict[str, float] = {}
    for k, v in sorted((res.metrics or {}).items()):
        try:
            stats[k] = number(v)
        except ValueError:
            continue
    return SolveResult(status=status, message=msg, planner=planner, plan=plan, up_plan=res.plan, stats=stats,
                       wall_time=wall, trace_at_goal=stats.get("trace"),
                       path=path_of(plan, inputs.manifest) if plan else ())


def solve(compiled_or_paths: SolveInput, *, planner: str = "enhsp", timeout: float | None = 60.0,
          params: str | Sequence[str] | None = None, java: str | None = None, memory_mb: int | None = None,
          grace: float = 2.0, through_up: bool = True, precheck: bool = True, ground: bool = True,
          anytime: bool = True, progress: Progress | None = None) -> SolveResult:
    """Solve a compiled task with ENHSP (or the exact planner, or any unified-planning engine) and
    read the outcome.

    ``compiled_or_paths``: a :class:`tmpgen.compiler.compiler.Compiled`, a build directory, or a
    ``(domain.pddl, problem.pddl)`` pair (names.json beside the problem gives the compile Delta,
    the flavour and the waypoints).  ``params``: ENHSP options (default: the flavour's row of
    :data:`tmpgen.compiler.params.DEFAULT_PARAMS`); ``-delta`` is added from the compile Delta and
    must equal it.  ``through_up``: run through ``OneshotPlanner(name='tmpgen-enhsp')`` (default)
    or call the engine directly.  ``precheck``: for a Compiled task, the sound battery, eta and
    roadmap pre-checks (:mod:`tmpgen.check.precheck`) answer "no plan exists" before any planner runs
    when they can, and before ENHSP a budgeted exact search (:func:`_exact_precheck`).
    ``ground``: ENHSP solves a numeric-flavour Compiled task in its ground, staged form
    (:func:`tmpgen.compiler.grounding.enhsp_task`; the plan is lifted back; files and raw PDDL run as
    given).  ``planner``: ``enhsp``, ``exact`` (``tmpgen-exact``) or the name of any installed
    unified-planning engine that supports the problem kind (:func:`up_engine_problem`: ``lpg``,
    ``tamer`` take the numeric flavour, without its metric); it needs a compiled task.
    ``anytime``: ENHSP on a numeric, covariance-mode Compiled task without ``params`` runs the
    guided anytime loop (:func:`tmpgen.planners.anytime.anytime_solve`: greedy search on the
    guided ground task under a bisected cost bound ``dist + w tr < J_b``; the result is the best
    plan found, ``result.anytime`` its record); False, or ``params`` given: one ENHSP run.  Planner
    failures are statuses, not exceptions; bad inputs raise :class:`PlannerError`, an argument of
    the wrong type :class:`~tmpgen.errors.ArgumentError`, a number out of its range (``timeout``,
    ``memory_mb``, ``grace``) :class:`~tmpgen.errors.OptionError` (:mod:`tmpgen.arguments`, the
    checks the CLI's options use too).  ``progress``: called with the name of each stage as it
    starts (``"pre-checks"``, ``"ENHSP (anytime round 2)"``; :data:`tmpgen.timing.Progress`; default:
    nothing is said); ``result.times`` holds the pre-checks' and the planner's wall times.
    """
    if not isinstance(planner, str) or not planner:
        raise ArgumentError(f"solve: planner: expected an engine name, got {given(planner)}")
    check_timeout(timeout)
    check_memory_mb(memory_mb)
    check_positive("solve", "grace", grace, unit=" of seconds")
    check_type("solve", "params", params, (str, list, tuple), "ENHSP options (a str or a list of str)", optional=True)
    check_type("solve", "java", java, (str, Path), "the path of a Java executable", optional=True)
    if progress is not None and not callable(progress):
        raise ArgumentError(f"solve: progress: expected a function of the stage's name or None, got {given(progress)}")
    note = progress or silent
    inputs = _inputs(compiled_or_paths)
    times, found = StageTimes(), None
    if precheck and inputs.compiled is not None:  # every pre-check needs the compiled task
        note("pre-checks")
        t0 = time.perf_counter()
        # the roadmap pre-check before eta's: where no walk reaches the goal it says where the safe part ends
        if _is_tour(inputs.compiled):  # the single goal's pre-checks are about g: a tour has its own
            early = _tour_precheck(inputs.compiled)
        else:
            early = (_battery_precheck(inputs.compiled) or _reach_precheck(inputs.compiled)
                     or _eta_precheck(inputs.compiled))
        if early is not None:  # these say themselves why (and where the safe part ends)
            return replace(early, times=StageTimes(prechecks=time.perf_counter() - t0))
        if planner == "enhsp":
            early, found, timeout = _exact_first(inputs.compiled, timeout)
        times = StageTimes(prechecks=time.perf_counter() - t0)
        if early is not None:
            return replace(_said_where(early, inputs.compiled), times=times)
    t1 = time.perf_counter()
    res = _planned(inputs, planner, timeout, params, java, memory_mb, grace, through_up, found, ground, anytime, note)
    times = times.merged(StageTimes(planner=time.perf_counter() - t1))
    return replace(_said_where(res, inputs.compiled), times=times)


def _exact_first(compiled: Any, timeout: float | None) -> tuple[SolveResult | None, Any, float | None]:
    """The exact pre-check (:func:`_exact_precheck`) within the user's budget: its "no plan" (or
    TIMEOUT when it spent all of ``timeout``) or None, the plan it found (or None), and the
    timeout left for ENHSP (the user's budget covers the pre-check too)."""
    t0 = time.monotonic()
    early, found = _exact_precheck(compiled, timeout)
    if early is not None or timeout is None:
        return early, found, timeout
    spent = time.monotonic() - t0
    if spent >= timeout:
        return SolveResult(status=Status.TIMEOUT, planner="enhsp", wall_time=spent,
                           message=f"the time limit of {timeout:g} s was spent in the exact pre-check "
                                   f"({spent:.3g} s) before ENHSP could start"), None, timeout
    return None, found, timeout - spent


def _said_where(result: SolveResult, compiled: Any) -> SolveResult:
    """A planner's (or the exact pre-check's) "no plan" on a task with the chance constraint, with
    where the safe search stops (:func:`tmpgen.check.precheck.safe_part`) appended."""
    if (result.status is not Status.UNSOLVABLE or compiled is None or not compiled.model.chance
            or _is_tour(compiled)):  # safe_part is about reaching g; a tour's reasons name the visit
        return result
    from .check.precheck import safe_part

    where = safe_part(compiled.model, compiled.roadmap, compiled.scenario, compiled.world)
    return replace(result, message=f"{result.message}; {where}") if where else result


def _planned(inputs: _Inputs, planner: str, timeout: float | None, params: str | Sequence[str] | None,
             java: str | None, memory_mb: int | None, grace: float, through_up: bool, found: Any,
             ground: bool, anytime: bool, note: Progress) -> SolveResult:
    """:func:`solve` after the pre-checks: the planner's answer; ``found`` the plan the exact
    pre-check found (or None; for ENHSP its cost bounds the anytime loop), ``note`` the progress."""
    if planner != "enhsp":
        note("exact planner" if planner == "exact" else planner)
        return _up_planner(inputs, planner, timeout)
    known = None if found is None else found.cost
    m = inputs.manifest
    flavour = (m.flavour if m is not None else None) or ("pddl+" if is_timed(inputs.domain) else "numeric")
    plist = enhsp_params(params, flavour=flavour, delta=m.delta if m is not None else None)
    java_path = find_java(java)
    engine_params: dict[str, Any] = {"params": " ".join(plist), "java": java_path, "memory_mb": memory_mb, "grace": grace,
                     "ground": ground}
    model = getattr(inputs.compiled, "model", None)
    if anytime and params is None and ground and _guidable(inputs):
        return _best_of(_enhsp_anytime(inputs, engine_params, timeout, through_up, m, java_path, known, note), found,
                        inputs)
    # PDDL+ carries the rows staged (tmpgen.compiler.schema._chance_staged) and so does the numeric ground
    # form (tmpgen.compiler.grounding): ENHSP grounds them about as fast as none, one run on the full task;
    # lifted numeric files (ground=False) get them lazily
    if (model is not None and model.chance and model.options.belief == "covariance"
            and model.options.flavour == "numeric" and not ground):
        return _best_of(_enhsp_chance_rows(inputs, model, engine_params, timeout, through_up, m, java_path, note),
                        found, inputs)
    # the text rides on the problem (per call): a Compiled's TmpgenProblem brings its own
    problem = inputs.compiled.up_problem if inputs.compiled is not None else PddlText(inputs.domain, inputs.problem)
    note("ENHSP")
    return _best_of(_enhsp_once(problem, engine_params, timeout, through_up, m, java_path), found, inputs)


def _enhsp_chance_rows(inputs: Any, model: Any, engine_params: dict[str, Any], timeout: float | None,
                       through_up: bool, m: Manifest | None, java_path: str, say: Progress = silent) -> SolveResult:
    """ENHSP on lifted numeric-flavour files (``ground=False``) with the chance constraint, its rows
    added where a plan needs them (the PDDL+ flavour and the numeric ground form stage their rows
    and are solved in one run: see :func:`solve`).

    ENHSP's grounder compares every distinct ground condition with every transition, so edges
    with their own covariance rows ground slowly (~0.2 s per edge on the corridor; docs/encoding.md
    "Chance constraint"; the numeric ground form stages the rows instead,
    :mod:`tmpgen.compiler.grounding`), so ENHSP first solves the task with no rows, tmpgen checks the plan's
    edges against their rows at the covariance the encoding brings to them
    (:func:`tmpgen.compiler.encoding.chance_violations`), adds the rows of the violated edges and solves
    again, until a plan meets every row on its path.  Sound and complete for the full task: each
    round's task is a relaxation of it (fewer preconditions), so "unsolvable" in a round proves
    the full task unsolvable, and a plan meeting every row of its own edges meets every
    precondition of the full task (rows of edges it does not take do not matter).
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    active: set[tuple[str, str]] = set()
    base = inputs.compiled.up_problem
    total = 0.0
    rounds = 0
    while True:
        rounds += 1
        sub = replace(model, edges=tuple(e if (e.source, e.target) in active else replace(e, chance=())
                                         for e in model.edges))
        problem = _with_info(base, model=sub)  # the same UP problem; only the numbers model the engine grounds differs
        left = None if deadline is None else max(1.0, deadline - time.monotonic())
        say(f"ENHSP (chance rows, round {rounds})")
        res = _enhsp_once(problem, engine_params, left, through_up, m, java_path)
        total += res.wall_time
        if res.status is not Status.SOLVED or res.plan is None:
            note = f" (chance rows on {len(active)} edges, round {rounds})" if active else ""
            return replace(res, message=res.message + note, wall_time=total)
        path = [tuple(s.args) for s in res.plan.steps if s.action == "goto_waypoint"]
        bad = [k for k in _violations(model, path) if k not in active]
        if not bad:
            return replace(res, wall_time=total, message=res.message + (
                f" (chance rows on {len(active)} edges, {rounds} rounds)" if active else ""))
        active.update(bad)
        if deadline is not None and time.monotonic() >= deadline:
            return replace(res, status=Status.TIMEOUT, plan=None, up_plan=None, wall_time=total,
                           message=f"timeout: the plan of round {rounds} breaks the chance rows of {len(bad)} edges")


def _guidable(inputs: _Inputs) -> bool:
    from .planners.guide import guidable

    c = inputs.compiled
    return c is not None and hasattr(c, "roadmap") and hasattr(c, "scenario") and guidable(getattr(c, "model", None))


def _ground_runner(inputs: _Inputs, engine_params: dict[str, Any], through_up: bool, m: Manifest | None,
                   java_path: str) -> Any:
    """``run(task, params, timeout)``: one ENHSP run on a ground task's texts (the plan mapped
    back onto the compiled problem), as :mod:`tmpgen.planners.anytime` calls it."""
    from .compiler.params import with_trajectory

    problem = inputs.compiled.up_problem

    def run(task: Any, plist: Sequence[str], left: float | None) -> SolveResult:
        ep = {**engine_params, "params": " ".join(with_trajectory(plist))}
        return _enhsp_once(_with_info(problem, ground_task=task), ep, left, through_up, m, java_path)

    return run


def _enhsp_anytime(inputs: _Inputs, engine_params: dict[str, Any], timeout: float | None, through_up: bool,
                   m: Manifest | None, java_path: str, known: float | None = None,
                   say: Progress = silent) -> SolveResult:
    """:func:`tmpgen.planners.anytime.anytime_solve` with ENHSP runs through :func:`_enhsp_once`
    on the guided ground texts; the best plan's result with the loop's record.  ``say`` hears
    of each round as it starts."""
    from .planners.anytime import anytime_solve

    start = time.monotonic()
    say("ENHSP (anytime: the guide)")
    run = _ground_runner(inputs, engine_params, through_up, m, java_path)
    started = [0]  # ENHSP runs so far

    def counted(task: Any, plist: Sequence[str], left: float | None) -> SolveResult:
        started[0] += 1
        say(f"ENHSP (anytime round {started[0]})")
        return run(task, plist, left)

    out = anytime_solve(inputs.compiled, counted, timeout=timeout, known=known)
    wall = time.monotonic() - start
    if out.result is None:  # the guide's own proof, before any ENHSP run
        return SolveResult(status=Status.UNSOLVABLE, message=no_plan_message(inputs.compiled, "guide bounds", out.reason),
                           planner="enhsp", wall_time=wall, java=java_path)
    res = out.result
    record = {"cost": out.cost, "lower_bound": out.lower, "gap_bound": out.gap, "closed": out.closed,
              "reason": out.reason, "guide_seconds": round(out.guide_seconds, 3),
              "rounds": [r.to_json() for r in out.rounds]}
    stats = {**res.stats, "rounds": float(len(out.rounds))}
    if out.cost is None:
        return replace(res, wall_time=wall, anytime=record, stats=stats,
                       message=f"{res.message} (guided task, {len(out.rounds)} ENHSP runs)")
    gap = (f"at most {100 * out.gap:.2f} % above the optimum" if out.gap is not None else "no lower bound")
    rounds = f"{len(out.rounds)} round{'s' if len(out.rounds) != 1 else ''}"
    note = (f"guided anytime: cost {out.cost:.6g} after {rounds}, proven lower bound {out.lower:.6g}: "
            f"{gap}; stopped: {out.reason}")
    return replace(res, wall_time=wall, anytime=record, stats={**stats, "cost": out.cost, "cost_lower": out.lower},
                   message=f"{res.message}; {note}")


@dataclass(frozen=True, kw_only=True)
class ParetoResult:
    """``tmpgen solve --pareto``: ENHSP's distance / trace points
    (:func:`tmpgen.planners.anytime.anytime_front`) beside the exact front
    (:func:`tmpgen.planners.exact.exact_front`, the reference), the cost weight ``w`` and
    ENHSP's gap to the exact optimum of ``dist + w tr``."""

    enhsp: Any
    exact: Any
    trace_weight: float

    @property
    def gap(self) -> float | None:
        """``J_enhsp / J_exact - 1`` of the best points (None when either front is empty)."""
        a, b = self.enhsp.best(self.trace_weight), self.exact.best(self.trace_weight)
        if a is None or b is None:
            return None
        jb = b.cost(self.trace_weight)
        return a.cost(self.trace_weight) / jb - 1.0 if jb > 0 else None


def pareto(compiled: Any, *, timeout: float | None = 60.0, java: str | None = None, memory_mb: int | None = None,
           max_points: int = 16, weights: Sequence[float] | None = None) -> ParetoResult:
    """ENHSP's trade-off points (weighted sums, :data:`tmpgen.compiler.params.ANYTIME`
    ``front_weights``) and the exact front (at most ``max_points``) for a numeric, covariance-mode
    Compiled task, each within ``timeout`` seconds; ``weights`` overrides ``front_weights``."""
    from .planners.anytime import anytime_front
    from .planners.exact import compiled_problem, pareto_front
    inputs = _inputs(compiled)
    if not _guidable(inputs):
        raise PlannerError("--pareto: needs a numeric-flavour task in covariance mode built from a scenario")
    java_path = find_java(java)
    engine_params: dict[str, Any] = {"params": "", "java": java_path, "memory_mb": memory_mb, "grace": 2.0,
                                     "ground": True}
    run = _ground_runner(inputs, engine_params, True, inputs.manifest, java_path)
    mine = anytime_front(compiled, run, timeout=timeout, weights=weights)
    ref = pareto_front(compiled_problem(compiled), timed=False, timeout=timeout, max_points=max_points)
    return ParetoResult(enhsp=mine, exact=ref, trace_weight=float(compiled.model.options.trace_weight))


def _violations(model: Any, path: Sequence[tuple[str, ...]]) -> list[tuple[str, str]]:
    from .compiler.encoding import chance_violations

    names = {w.lower(): w for w in model.waypoints}  # ENHSP prints lower case
    return chance_violations(model, [(names.get(a.lower(), a), names.get(b.lower(), b)) for a, b in path])


def _with_info(problem: Any, **info: Any) -> Any:
    """A shallow copy of a compiled UP problem whose ``tmpgen_info`` carries ``info`` for one call
    (a numbers ``model`` or a ``ground_task`` the engine runs instead of the problem's own; its
    rendered texts are dropped): the per-call data rides on the problem, not on the engine."""
    import copy

    out = copy.copy(problem)
    out.tmpgen_info = {**{k: v for k, v in problem.tmpgen_info.items() if k not in ("domain_text", "problem_text")},
                       **info}
    return out


def _enhsp_once(problem: Any, engine_params: dict[str, Any], timeout: float | None, through_up: bool,
                m: Manifest | None, java_path: str) -> SolveResult:
    """One ENHSP run on ``problem`` (its texts, numbers model or ground task: ``tmpgen_info``)."""
    start = time.monotonic()
    if through_up:
        register_engines()
        with oneshot_planner(name=ENGINE_NAME, params=engine_params) as eng:
            res = eng.solve(problem, timeout=timeout)
            outcome = eng.last_outcome
    else:
        direct = TmpgenEnhspEngine(**engine_params)
        res = direct._solve(problem, timeout=timeout)
        outcome = direct.last_outcome
    wall = time.monotonic() - start
    assert outcome is not None
    interp = outcome.interpretation
    state = final_state(outcome.trajectory) if outcome.trajectory and interp.status is Status.SOLVED else {}
    plan = interp.plan() if interp.status is Status.SOLVED else None
    return SolveResult(
        status=interp.status, message=interp.message, planner="enhsp", params=outcome.params, plan=plan,
        up_plan=res.plan, stats=dict(interp.stats), events=interp.events,
        waits=tuple(h for h in interp.happenings if h.kind == "wait"), wall_time=wall, final_state=state,
        trace_at_goal=_trace(state, m), path=path_of(plan, m) if plan else (), java=java_path,
        stdout=outcome.run.stdout if outcome.run else "", stderr=outcome.run.stderr if outcome.run else "")


#: The exact pre-check's share of an ENHSP solve's timeout, and its cap [s] (:func:`_exact_precheck`).
EXACT_PRECHECK_SHARE = 0.2
EXACT_PRECHECK_CAP = 10.0
#: Its dominance tolerance: a feasible task is answered by the first plan of a coarse search
#: (detour_lanes at m = 200: 0.8 s at 0.1, 59 s exact); "no plan" is proved exactly (epsilon 0).
EXACT_PRECHECK_EPSILON = 0.1


def _best_of(res: SolveResult, found: Any, inputs: _Inputs) -> SolveResult:
    """The better of ENHSP's result (the anytime loop's, one run's, the chance-rows rounds') and the
    exact pre-check's plan ``found`` (an :class:`~tmpgen.planners.exact.ExactResult`, or None) on
    the task's own cost ``J = distance + w trace``, the one both minimise: the plan returned is the
    best tmpgen holds (issue 26, point 5).  ENHSP's J is the anytime loop's record, else its walk
    costed on the compiled numbers (:func:`tmpgen.planners.guide.walk_cost`, the exact search's
    own).  The exact plan replaces ENHSP's only when its J is lower by more than rounding (1e-9
    relative); ``plan_source`` (result.json) then says ``exact pre-check``.  The caller validates
    whichever plan is returned like any other (:func:`tmpgen.pipeline.run`).  When ENHSP ran out of
    time without a plan, the pre-check's plan is the best tmpgen holds: the result is SOLVED with it,
    and the message keeps ENHSP's timeout."""
    if found is None or found.plan is None:
        return res
    if res.status is Status.TIMEOUT:
        return _with_exact_plan(res, found, inputs, f"{res.message}; returned the exact pre-check's plan "
                                                    f"(J {found.cost:.6g})")
    if res.status is not Status.SOLVED or res.plan is None:
        return res
    mine = (res.anytime or {}).get("cost")
    if mine is None:
        mine = _enhsp_cost(res, found, inputs)
        if mine is None:
            return res
    if not found.cost < mine * (1 - 1e-9):
        return res
    if res.anytime is not None:
        res = replace(res, anytime={**res.anytime, "returned": "exact pre-check", "enhsp_cost": mine})
    return _with_exact_plan(res, found, inputs, f"{res.message}; returned the exact pre-check's plan instead: "
                                                f"J {found.cost:.6g} < ENHSP's {mine:.6g}")


def _with_exact_plan(res: SolveResult, found: Any, inputs: _Inputs, message: str) -> SolveResult:
    """``res`` SOLVED with the exact pre-check's plan ``found`` in place of ENHSP's (its path, trace,
    cost; ENHSP's events, waits and final state belong to ENHSP's plan and go)."""
    from .planners.up_plan import to_up_plan

    c = inputs.compiled
    up_plan = to_up_plan(c.up_problem, found.plan) if c is not None else None
    return replace(res, status=Status.SOLVED, plan=found.plan, up_plan=up_plan, trace_at_goal=found.trace, final_state={},
                   path=path_of(found.plan, inputs.manifest), stats={**res.stats, "cost": found.cost},
                   plan_source="exact pre-check", events=(), waits=(), message=message)


def _enhsp_cost(res: SolveResult, found: Any, inputs: _Inputs) -> float | None:
    """J of ENHSP's plan on the compiled task (None: no compiled task, or a plan that is not a
    walk of its edges: then it is not compared)."""
    c = inputs.compiled
    if c is None or res.plan is None:
        return None
    from .planners.exact import compiled_problem
    from .planners.guide import walk_cost

    problem = compiled_problem(c)
    path = [(str(s.args[0]), str(s.args[1])) for s in res.plan.steps if s.action == "goto_waypoint" and len(s.args) == 2]
    try:
        dist, trace = walk_cost(problem, path)
    except PlannerError:
        return None
    return dist + problem.trace_weight * trace


def _exact_precheck(compiled: Any, timeout: float | None) -> tuple[SolveResult | None, Any]:
    """``(UNSOLVABLE, None)`` when tmpgen's exact search, run before ENHSP within a small budget
    (:data:`EXACT_PRECHECK_SHARE` of ``timeout``, at most :data:`EXACT_PRECHECK_CAP` s), exhausts the
    compiled task without a plan; ``(None, result)`` when it found a plan (its
    :class:`~tmpgen.planners.exact.ExactResult`: ENHSP still solves, from the plan's cost as the
    anytime loop's first bound, :func:`tmpgen.planners.anytime.anytime_solve` ``known``, and the
    better of the two plans is returned, :func:`_best_of`); ``(None, None)`` when the budget ran
    out or the check does not apply.

    Sound: the search runs on the compiled numbers (the edge maps, chance rows, horizon and
    battery the PDDL holds, ``tables_from_model``), and an epsilon search that finds no plan is
    repeated with exact dominance, so "no plan" is a proof for the compiled task
    (:func:`tmpgen.planners.exact.astar.search`); a plan found only says "feasible".  Only for
    covariance mode: trace-mode files hold a fitted trace map, a different task.  Why: where no safe plan
    exists ENHSP often searches until its timeout (a detour hall whose informative routes the
    chance constraint cuts: the exact search proves it in 0.5 s, ENHSP ran out after 57 s)."""
    model = getattr(compiled, "model", None)
    if model is None or model.options.belief != "covariance" or not hasattr(compiled, "roadmap"):
        return None, None
    from .planners.exact import SearchLimit, compiled_problem, search

    budget = EXACT_PRECHECK_CAP if timeout is None else min(EXACT_PRECHECK_CAP, EXACT_PRECHECK_SHARE * timeout)
    t0 = time.monotonic()
    if model.is_tour:  # the tour search (exact dominance: its "no plan" is a proof, its plan optimal)
        from .planners.exact.tour import compiled_tour, tour_search
        try:
            tr = tour_search(compiled_tour(compiled), timeout=budget)
        except SearchLimit:
            return None, None
        if tr.solved:
            return None, tr
        return SolveResult(status=Status.UNSOLVABLE, planner="pre-check", wall_time=time.monotonic() - t0,
                           message=no_plan_message(compiled, f"exact tour search, {tr.expanded} labels expanded",
                                                   tr.reason or "no tour")), None
    try:
        r = search(compiled_problem(compiled), timed=model.options.flavour == "pddl+", timeout=budget, epsilon=EXACT_PRECHECK_EPSILON)
    except SearchLimit:
        return None, None
    if r.solved:
        return None, r
    return SolveResult(status=Status.UNSOLVABLE, planner="pre-check", wall_time=time.monotonic() - t0,
                       message=no_plan_message(compiled, f"exact pre-check, {r.expanded} labels expanded",
                                               r.reason or "the search ended without a plan")), None


def no_plan_message(compiled: Any, kind: str, reason: str, *, rows: bool = True) -> str:
    """The message of a proof that the compiled task has no plan: ``no plan on this roadmap`` (a
    proof on the compiled roadmap, not on the map: more poses may find one), ``no safe plan on
    this roadmap`` where the proof ran under the chance constraint's rows (``rows`` and the task
    has them), then ``(kind): reason``."""
    model = getattr(compiled, "model", None)
    safe = "safe " if rows and model is not None and bool(model.chance) else ""
    return f"no {safe}plan on this roadmap ({kind}): {reason}"


def _is_tour(compiled: Any) -> bool:
    return bool(getattr(getattr(compiled, "model", None), "is_tour", False))


def _tour_precheck(compiled: Any) -> SolveResult | None:
    """UNSOLVABLE when a visit of the tour is proved out of reach below its eta in time
    (:func:`tmpgen.check.precheck.tour_precheck`, on the compiled numbers), else None."""
    if not hasattr(compiled, "roadmap") or not hasattr(compiled, "scenario"):
        return None
    from .check.precheck import tour_precheck
    from .planners.exact.tour import compiled_tour

    tp = compiled_tour(compiled)
    check = tour_precheck(compiled.scenario, compiled.roadmap, tp.base, tp.visits)
    if check.feasible:
        return None
    return SolveResult(status=Status.UNSOLVABLE, message=no_plan_message(compiled, "tour pre-check", check.reason),
                       planner="pre-check", wall_time=check.seconds)


def _reach_precheck(compiled: Any) -> SolveResult | None:
    """UNSOLVABLE when no compiled edge path (after the chance constraint's drops) reaches the goal
    within the step bound (:func:`tmpgen.check.precheck.reach_precheck`), else None."""
    if compiled is None or getattr(compiled, "model", None) is None or not hasattr(compiled, "roadmap"):
        return None
    from .check.precheck import reach_precheck

    check = reach_precheck(compiled.model, compiled.roadmap, world=compiled.world, scenario=compiled.scenario)
    if check.feasible:
        return None
    return SolveResult(status=Status.UNSOLVABLE, message=no_plan_message(compiled, "roadmap pre-check", check.reason),
                       planner="pre-check", wall_time=check.seconds)


def _battery_precheck(compiled: Any) -> SolveResult | None:
    """UNSOLVABLE with the pre-check's reason when it proves that no plan exists, else None."""
    if compiled is None or not hasattr(compiled, "scenario") or not hasattr(compiled, "roadmap"):
        return None
    from .check.precheck import battery_precheck

    check = battery_precheck(compiled.scenario, compiled.roadmap)
    if check is None or check.feasible:
        return None
    return SolveResult(status=Status.UNSOLVABLE, message=no_plan_message(compiled, "battery pre-check", check.reason, rows=False),
                       planner="pre-check", wall_time=check.seconds)


def _eta_precheck(compiled: Any) -> SolveResult | None:
    """UNSOLVABLE when the eta pre-check (:func:`tmpgen.check.precheck.eta_precheck`, on the compiled
    numbers) proves that no route can end below eta in time, else None."""
    if compiled is None or getattr(compiled, "model", None) is None or not hasattr(compiled, "roadmap"):
        return None
    from .planners.exact import compiled_problem
    from .check.precheck import eta_precheck

    check = eta_precheck(compiled.scenario, compiled.roadmap, problem=compiled_problem(compiled),
                         eta=compiled.planned_at.eta)
    if check is None or check.feasible:
        return None
    return SolveResult(status=Status.UNSOLVABLE, message=no_plan_message(compiled, "eta pre-check", check.reason, rows=False),
                       planner="pre-check", wall_time=check.seconds)


def result_files(result: SolveResult) -> dict[str, str]:
    """``{file name: text}`` of a result: ``result.json`` always, ``plan.pddl`` when there is a plan
    and the run did not end in an error (the validator failed on it: result.json lists its steps,
    but no plan.pddl invites ``validate``/``simulate`` to use it), ``enhsp.log`` (ENHSP's stdout,
    then its stderr) when ENHSP ran."""
    files = {"result.json": json.dumps(result.to_json(), indent=1, sort_keys=True) + "\n"}
    if result.plan is not None and result.status is not Status.ERROR:
        files["plan.pddl"] = result.plan.to_pddl()
    if result.stdout or result.stderr:
        files["enhsp.log"] = result.stdout + ("\n--- stderr ---\n" + result.stderr if result.stderr else "")
    return files


def summary(result: SolveResult, output: str | Path | None = None) -> str:
    """One line for the terminal: status, message, the plan's numbers, the stage times (a run's,
    :meth:`tmpgen.timing.StageTimes.text`; else the planner's ``in X s``) and where it went; with a
    ``headline``, the headline is that line and the whole message follows on a second one."""
    parts = [f"{result.status.value}: {result.headline or result.message}"]
    if result.plan is not None:
        nums = [f"{len(result.plan.steps)} actions"]
        if result.plan.timed:
            nums.append(f"makespan {result.plan.makespan:g}")
        if result.trace_at_goal is not None:
            nums.append(f"trace at goal {result.trace_at_goal:.6g}")
        parts.append("(" + ", ".join(nums) + ")")
    from .check.execution import execution_brief
    from .check.validate import verdict_label

    v = result.validation
    if v is not None:
        details = v.get("details") or {}
        label = details.get("verdict") or verdict_label(bool(v["ok"]), bool(details.get("flawed")))
        parts.append("[not validated]" if v["ok"] is None else "[validator failed]" if v.get("error")
                     else "[valid]" if label == "VALID" else f"[{label}]")
    ex = result.execution
    if ex is not None:
        parts.append(f"[{execution_brief(ex)}]")
    times = result.times.text() if result.times.total is not None else ""
    parts.append(times or f"in {result.wall_time:.1f} s")
    if output is not None:
        parts.append(f"-> {output}")
    line = " ".join(parts)
    return line if result.headline is None else f"{line}\n  why: {result.message}"

