""":func:`run`: build (or take a build), solve, validate -- the pipeline ``tmpgen solve`` and
``tmpgen bench`` both call.

``source`` is a scenario (a ``.yaml`` path, a bundled name such as ``"corridor"``, or a
:class:`~tmpgen.scenario.scenario.Scenario`), a :class:`~tmpgen.compiler.compiler.Compiled`, a build directory, or a
``(domain.pddl, problem.pddl)`` pair.  A scenario is compiled (with the ``delta``/``dfactor``/
``poses``/``eta``/``k_sigma`` overrides and the ``flavour``/``belief``/``battery`` options, as
``tmpgen build`` compiles it: names.json records the ``eta`` and ``k_sigma`` every later stage
reads, :class:`~tmpgen.compiler.manifest.PlannedAt`); built files keep their
settings, and an override that differs from them is refused.  A build directory with names.json
is recompiled (:meth:`Compiled.from_dir`, its files verified equal), so the ground form, the
pre-check and the UP plan work as from a scenario; files that cannot be rebuilt run as given.
The plan is validated (:func:`tmpgen.check.validate.validate`) when ``validate`` and there is a task to
validate against; the verdict is folded into the result (INVALID, or ERROR when the validator
itself failed).  With ``output`` the run's files -- the build (from a scenario), ``result.json``,
``plan.pddl``, ``enhsp.log`` -- are published there as one set once planner and validator are done
(:func:`tmpgen.fileio.publish`: the previous run's plan, log, plots and simulation results that the
new set does not replace are removed; ``plan.pddl`` last); the directory is locked for the run
(:func:`tmpgen.fileio.output_directory`); any error before the end leaves it as it was
(docs/solve.md, "Output directories").  A build solved into another directory (``tmpgen solve D
-o OUT``, or D's own domain and problem files byte for byte) carries its build files along, so
OUT is a complete set that ``plot``, ``validate`` and ``simulate`` read alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union

from .compiler.encoding import DEFAULT_FLAVOUR
from .errors import ArgumentError, CompileError, PlannerError, ScenarioError, TmpgenError
from .compiler.manifest import Manifest
from .arguments import DENSIFY_POSES, DENSIFY_SECONDS, EXECUTE_RUNS, EXECUTE_SEED, PROMISE
from .timing import Progress, StageTimes, silent

if TYPE_CHECKING:  # tmpgen.solve loads unified-planning (seconds): imported where a run needs it
    from .compiler.compiler import Compiled
    from .planners.status import Status
    from .scenario.scenario import Scenario
    from .solve import SolveResult
    from .check.validate import Verdict

#: What :func:`run` accepts.
Source = Union[str, Path, "Scenario", "Compiled", tuple[Union[str, Path], Union[str, Path]]]


@dataclass(frozen=True, kw_only=True)
class RunResult:
    """What :func:`run` did: ``planned`` is the planner's own result, ``result`` the same with the
    validator's verdict folded in (what ``result.json`` holds), ``verdict`` the validator's
    :class:`~tmpgen.check.validate.Verdict` (None when not validated), ``compiled`` the task (None for
    raw files), ``output`` where the files went, and ``times`` the seconds each stage took
    (:class:`~tmpgen.timing.StageTimes`, also ``result.times`` and result.json's ``times``)."""

    planned: SolveResult
    result: SolveResult
    verdict: "Verdict | None" = None
    compiled: "Compiled | None" = None
    output: Path | None = None
    times: StageTimes = field(default_factory=StageTimes)
    #: what the run tried before this result (``safety.risk``: each confidence and its outcome)
    notes: tuple[str, ...] = ()

    @property
    def build_s(self) -> float:
        """Seconds of the build and densify (0 when neither ran)."""
        return (self.times.build or 0.0) + (self.times.densify or 0.0)

    @property
    def solve_s(self) -> float:
        """Seconds of :func:`tmpgen.solve.solve`: the pre-checks and the planner."""
        return (self.times.prechecks or 0.0) + (self.times.planner or 0.0)

    @property
    def validate_s(self) -> float:
        """Seconds of the validation, its execution check included (0 when it did not run)."""
        return self.times.validate or 0.0

    @property
    def status(self) -> "Status":
        return self.result.status

    @property
    def exit_code(self) -> int:
        return self.result.exit_code


def is_scenario_path(path: str | Path) -> bool:
    """A ``.yaml``/``.yml`` file, or a bare name without a suffix that is not a path (a bundled scenario)."""
    p = Path(path)
    return p.suffix.lower() in (".yaml", ".yml") or (not p.exists() and not p.suffix)


def _compile_scenario(scenario: "Scenario | str | Path", *, delta: float | None, dfactor: float | None,
                      poses: int | None, flavour: str | None, belief: str | None,
                      battery: str | None, chance: bool | None = None, eta: float | None = None,
                      k_sigma: float | None = None) -> "Compiled":
    from .compiler.compiler import CompileOptions, compile
    from .scenario.resolve import resolve_scenario_path
    from .scenario.scenario import Scenario, load_scenario

    path = None
    if not isinstance(scenario, Scenario):
        path = resolve_scenario_path(scenario)
        scenario = load_scenario(path)
    changes = {k: v for k, v in (("delta", delta), ("dfactor", dfactor), ("poses", poses), ("eta", eta))
               if v is not None}
    if changes:
        scenario = scenario.with_planning(**changes)
    scenario = scenario.with_safety(k_sigma=k_sigma)
    opts = {k: v for k, v in (("flavour", flavour or DEFAULT_FLAVOUR), ("belief", belief),
                              ("battery", battery), ("chance", chance)) if v is not None}
    return compile(scenario, options=CompileOptions(**opts),  # type: ignore[arg-type]
                   scenario_path=str(path) if path is not None else None)


def check_file_overrides(manifest: Manifest | None, *, delta: float | None = None, dfactor: float | None = None,
                         flavour: str | None = None, belief: str | None = None, battery: str | None = None,
                         chance: bool | None = None, eta: float | None = None,
                         k_sigma: float | None = None) -> None:
    """With built files the compile settings are fixed: an override must equal them (``eta`` and
    ``k_sigma`` the ones the task was planned at)."""
    planning = manifest.planning if manifest is not None else {}
    for name, number, recorded in (("eta", eta, planning.get("eta")),
                                   ("k-sigma", k_sigma, manifest.k_sigma if manifest else None)):
        if number is None:
            continue
        if manifest is None:
            raise PlannerError(f"--{name} {number}: the files have no names.json to check it against "
                               "(give a scenario to build with it)")
        if recorded is None or float(number) != float(recorded):
            raise PlannerError(f"--{name} {number} differs from the compiled task's {name} {recorded} "
                               "(rebuild from the scenario to change it)")
    for key, value, have in (("delta", delta, planning.get("delta")), ("dfactor", dfactor, planning.get("dfactor")),
                             ("flavour", flavour, manifest.flavour if manifest else None),
                             ("belief", belief, manifest.belief if manifest else None),
                             ("battery", battery, manifest.battery if manifest else None),
                             ("chance", chance, manifest.compile_options().chance if manifest else None)):
        if value is None:
            continue
        # a flag is worded as the user typed it (--chance / --no-chance), a value as --key value
        given = (f"--{key}" if value else f"--no-{key}") if isinstance(value, bool) else f"--{key} {value}"
        if have is None:
            raise PlannerError(f"{given}: the files have no names.json to check it against "
                               "(give a scenario to build with it)")
        if (float(value) != float(have)) if key in ("delta", "dfactor") else (value != have):
            built = (f"task {'with' if have else 'without'} the {key} constraint" if isinstance(have, bool)
                     else f"{key} {have}")
            raise PlannerError(f"{given} differs from the compiled {built} "
                               "(rebuild from the scenario to change it)")


def _rebuilt(directory: Path) -> "tuple[Compiled | None, str | None]":
    """The build directory recompiled from names.json and None, or None and the reason it cannot
    be: the files then run as given, the result says why, and the validator reports it too."""
    from .compiler.compiler import Compiled

    try:
        return Compiled.from_dir(directory), None
    except (CompileError, ScenarioError) as exc:
        return None, str(exc)


def _is_build(pair: tuple[Path, Path], compiled: "Compiled") -> bool:
    """Are ``(domain, problem)`` byte for byte the files of the build ``compiled`` was rebuilt
    from (``tmpgen solve D/domain.pddl D/problem.pddl``), so that its names.json describes them?"""
    from .errors import InputFileError
    from .fileio import read_text
    from .limits import PDDL_BYTES

    try:
        return (read_text(pair[0], PDDL_BYTES) == compiled.domain_text
                and read_text(pair[1], PDDL_BYTES) == compiled.problem_text)
    except InputFileError:
        return False  # solve reads them again and says why


def _same_dir(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except OSError:
        return False


#: Seconds :func:`tmpgen.relax.largest_confidence` may take after a "no safe plan" (at most a third of the timeout).
RELAX_BUDGET: float = 10.0


def _relaxed(result: SolveResult, compiled: "Compiled", held: Path | None,
             timeout: float | None) -> tuple[SolveResult, dict[str, str]]:
    """A "no plan" under the chance constraint, with the largest confidence that has a plan on the
    roadmap (:func:`tmpgen.relax.largest_confidence`) said in the message and its plan written
    apart as ``relaxed/plan.pddl`` (with ``relaxed/relaxed.json``): never as the result's plan."""
    import json
    from dataclasses import replace

    from .relax import largest_confidence

    if compiled.model.is_tour:  # the relaxation searches single-goal plans: it says nothing of a tour
        return result, {}
    budget = RELAX_BUDGET if timeout is None else min(RELAX_BUDGET, timeout / 3)
    found = largest_confidence(compiled, timeout=budget)
    if found is None:
        return result, {}
    where = str(held / "relaxed" / "plan.pddl") if held is not None else "(not written: no output directory)"
    files = {"relaxed/plan.pddl": found.plan.to_pddl(), "relaxed/relaxed.json": json.dumps(found.to_json(), indent=2)}
    shown = "relaxed/plan.pddl" if held is not None else "not written"
    head = (f"no safe plan on this roadmap at k = {found.k_requested:g}: {found.bottleneck.text(found.k_requested)}; "
            f"the best confidence with a plan is k = {found.k_sigma:.3g} ({shown}: NOT safe)")
    return (replace(result, message=f"{result.message}; {found.note(where)}", headline=head),
            files if held is not None else {})


#: The head of ``suggested/landmarks.yaml``: how to use it (the proof is about this roadmap; a
#: scenario with more landmarks samples another one).
LANDMARKS_HOWTO = ("# Landmarks that make a safe plan exist on this build's roadmap (tmpgen solve --suggest-landmarks).\n"
                   "# Add them to the scenario's landmarks: list and keep the roadmap the proof is about:\n"
                   "#   tmpgen build SCENARIO --roadmap DIR/roadmap.json -o NEW && tmpgen solve NEW\n"
                   "# (sampled again, a roadmap of the new scenario may differ.)\n")
#: Seconds :func:`tmpgen.suggest.suggest_landmarks` may take (the timeout when that is shorter).
SUGGEST_BUDGET: float = 60.0


def _suggested(result: SolveResult, compiled: "Compiled", held: Path | None, count: int,
               timeout: float | None) -> tuple[SolveResult, dict[str, str]]:
    """A "no safe plan" with the landmarks that would make one (:func:`tmpgen.suggest.suggest_landmarks`,
    at most ``count``): said in the headline and the message, written as ``suggested/suggestion.json``
    (and ``suggested/landmarks.yaml``, the list to paste under ``landmarks:``; ``suggested/plan.pddl``,
    the verified plan on the scenario with them): never as the result's plan."""
    import json
    from dataclasses import replace

    from .suggest import suggest_landmarks

    if compiled.model.is_tour:  # the placement follows the safe part towards one goal
        return result, {}
    found = suggest_landmarks(compiled, max_landmarks=count,
                              timeout=SUGGEST_BUDGET if timeout is None else min(SUGGEST_BUDGET, timeout))
    if found is None:
        return result, {}
    files = {"suggested/suggestion.json": json.dumps(found.to_json(), indent=2) + "\n",
             "suggested/landmarks.yaml": LANDMARKS_HOWTO + "landmarks:  # after the scenario's own\n" + found.yaml()}
    if found.plan is not None:
        files["suggested/plan.pddl"] = found.plan.to_pddl()
    where = " (suggested/)" if held is not None else ""
    head = f"{result.headline or result.message}; {found.text()}{where}"
    return (replace(result, message=f"{result.message}; {found.text()}", headline=head),
            files if held is not None else {})


def _validated(result: SolveResult, target: "Compiled | Path", **execution: Any) -> tuple[SolveResult, "Verdict | None"]:
    """The validator's verdict folded into ``result``; ``execution``: :func:`tmpgen.check.validate.validate`'s
    ``execute``, ``runs``, ``seed``, ``promise``, ``progress``."""
    from .check.validate import validate

    assert result.plan is not None
    try:
        verdict = validate(target, result.plan, **execution)
    except TmpgenError as exc:
        return result.with_validation(False, [str(exc)], error=True), None
    return result.with_validation(bool(verdict.ok), list(verdict.reasons), details=verdict.to_dict(),
                                  fragile=verdict.fragile), verdict


def _robust_replan(compiled: "Compiled", nominal: SolveResult, verdict: "Verdict", solve_kw: dict[str, Any],
                   check_kw: dict[str, Any]) -> "tuple[Compiled, SolveResult, SolveResult, Verdict | None] | str":
    """The task again with robust sensing (docs/attachments.md, "Robust sensing") on the same roadmap,
    after the paper's sensing model gave a plan FRAGILE in execution: ``(compiled, planned, result,
    verdict)`` of the robust task when its plan is VALID (the result's message says what replaced
    what), else a note of what the robust task gave (the nominal FRAGILE result stands)."""
    from .belief.belief import sensing_k
    from .compiler.compiler import compile
    from dataclasses import replace

    from .solve import solve

    sc = compiled.scenario.with_sensing(robust=True)
    path = (compiled.names.get("scenario") or {}).get("path")
    robust = compile(sc, roadmap=compiled.roadmap, options=compiled.options, world=compiled.world,
                     scenario_path=path)
    k = sensing_k(sc)
    planned = solve(robust, **solve_kw)
    why = next((r for r in verdict.reasons if "execution" in r), verdict.reasons[0] if verdict.reasons else "")
    if planned.plan is None:
        return f"robust sensing (k = {k:.3g}) on the same roadmap: {planned.status.value}"
    result, rv = _validated(planned, robust, **check_kw)
    if rv is None or not rv.ok:
        label = rv.label if rv is not None else "not validated"
        return f"robust sensing (k = {k:.3g}) on the same roadmap: a plan, {label}"
    cost = nominal.stats.get("cost")
    was = f" (J {float(cost):.6g})" if isinstance(cost, (int, float)) else ""
    return robust, planned, replace(result, message=(
        f"{result.message}; re-planned with robust sensing (sensor.robust, k = {k:.3g}; docs/attachments.md): "
        f"the paper's sensing model's plan{was} was FRAGILE: {why}")), rv


#: How ``safety.risk`` raises the per-pose confidence: ``k_sigma`` in steps of RISK_STEP, at most RISK_K_MAX.
RISK_STEP: float = 0.5
RISK_K_MAX: float = 6.0


def _risk_ladder(source: object) -> list[float]:
    """The confidences a scenario with ``safety.risk`` is tried at (empty: no risk, or not a scenario)."""
    from .scenario.resolve import resolve_scenario_path
    from .scenario.scenario import Scenario, load_scenario

    if isinstance(source, Scenario):
        sc = source
    elif isinstance(source, (str, Path)) and is_scenario_path(source):
        sc = load_scenario(resolve_scenario_path(source))
    else:
        return []
    if sc.safety.risk is None:
        return []
    k0 = float(sc.safety.k_sigma)
    return [k0 + i * RISK_STEP for i in range(int((RISK_K_MAX - k0) / RISK_STEP) + 1)] or [k0]


def _risk_of(source: object) -> float | None:
    from .scenario.resolve import resolve_scenario_path
    from .scenario.scenario import Scenario, load_scenario

    sc = source if isinstance(source, Scenario) else load_scenario(resolve_scenario_path(source))  # type: ignore[arg-type]
    return sc.safety.risk


def _fails_risk_only(done: RunResult) -> bool:
    """The plan's only failures are its path-level collision bound (a larger k may fix it)."""
    v = done.verdict
    return v is not None and not v.ok and bool(v.reasons) and all(
        r.startswith("path-level collision bound") for r in v.reasons)


def run(source: Source, *, output: str | Path | None = None, planner: str = "enhsp",
        timeout: float | None = 60.0, params: str | None = None, java: str | None = None,
        memory_mb: int | None = None, precheck: bool = True, ground: bool = True, validate: bool = True,
        delta: float | None = None, dfactor: float | None = None, poses: int | None = None,
        flavour: str | None = None, belief: str | None = None, battery: str | None = None,
        densify: int | None = None, anytime: bool = True, chance: bool | None = None, eta: float | None = None,
        k_sigma: float | None = None, execute: bool = True, runs: int = EXECUTE_RUNS, seed: int = EXECUTE_SEED,
        promise: float = PROMISE, progress: Progress | None = None, suggest: int = 0,
        densify_time: float | None = DENSIFY_SECONDS, robust_replan: bool = True) -> RunResult:
    """Build (from a scenario), solve and validate ``source``; see the module docstring.

    ``densify``: a pose budget; when the roadmap holds no safe route (the chance constraint's
    reach check, :mod:`tmpgen.densify`), up to that many poses are added where the safe search
    stops before the planner runs, in rounds while they have taken less than ``densify_time``
    seconds (None: no time budget).  Default (None): :data:`tmpgen.arguments.DENSIFY_POSES` for a
    scenario (the roadmap tmpgen samples grows where the belief needs it), 0 for a Compiled task
    or a build directory (their roadmap as given; an explicit budget densifies them too); 0: never.
    ``eta``, ``k_sigma``: the goal bound and the chance constraint's confidence to plan at (a
    scenario is compiled with them; built files must already have them).
    ``execute``, ``runs``, ``seed``, ``promise``: the validator's execution check (``tmpgen solve
    --runs N --seed S --promise P``, ``--no-execute``; :func:`tmpgen.check.validate.validate`): a plan valid
    in the model whose ``runs`` simulated executions break its promise is FRAGILE (exit 5).
    ``robust_replan`` (``tmpgen solve --no-robust-replan`` turns it off): a scenario's FRAGILE
    plan under the paper's sensing model is planned again with robust sensing on the same roadmap
    (:func:`_robust_replan`); its plan, when VALID, is the result (the build written is the robust
    one, names.json's ``sensing`` says so), else the FRAGILE plan stands and the message says what
    the robust task gave.

    A scenario with ``safety.risk`` (and no ``k_sigma`` given here) is solved at its
    ``safety.k_sigma``, then at larger ones (:data:`RISK_STEP` up to :data:`RISK_K_MAX`) while
    the validator's path-level collision bound is the only reason the plan fails
    (:func:`_risk_ladder`; docs/validate.md, "Path-level risk").

    ``suggest``: after a "no safe plan" under the chance constraint, place up to that many
    landmarks where the safe part of the roadmap stops and verify them with the exact planner and
    the validator (:mod:`tmpgen.suggest`; ``tmpgen solve --suggest-landmarks N``; 0, the default: not tried).

    ``progress``: called with the name of each stage as it starts (``"building"``, ``"pre-checks"``,
    ``"ENHSP (anytime round 2)"``, ``"validating"``, ``"executing 200 runs"``; :data:`tmpgen.timing.Progress`,
    what ``tmpgen solve`` draws on a terminal); default: the run says nothing.  Each stage's wall
    time is in ``times`` (:class:`~tmpgen.timing.StageTimes`; result.json's ``times``).

    Planner failures are statuses (``result.status``, ``exit_code``); bad inputs raise
    :class:`~tmpgen.errors.TmpgenError` subclasses naming the file and the field.
    """
    import contextlib
    from dataclasses import replace

    started = time.perf_counter()

    if k_sigma is None and validate:
        ladder = _risk_ladder(source)
        if ladder:
            args = dict(output=output, planner=planner, timeout=timeout, params=params, java=java,
                        memory_mb=memory_mb, precheck=precheck, ground=ground, validate=validate, delta=delta,
                        dfactor=dfactor, poses=poses, flavour=flavour, belief=belief, battery=battery,
                        densify=densify, densify_time=densify_time, anytime=anytime, chance=chance, eta=eta, execute=execute, runs=runs,
                        seed=seed, promise=promise, progress=progress, suggest=suggest,
                        robust_replan=robust_replan)
            done, tried = None, []
            for k in ladder:
                done = run(source, **args, k_sigma=k)  # type: ignore[arg-type]
                bound = None if done.verdict is None else done.verdict.numbers.get("collision_bound")
                tried.append(f"k {k:g}: " + (f"collision bound {bound:.3g}" if bound is not None
                                             else done.result.status.value))
                if not _fails_risk_only(done):
                    break
            assert done is not None
            risk = _risk_of(source)
            return replace(done, notes=(f"safety.risk {risk:g}: tried " + "; ".join(tried),))

    from .arguments import check_memory_mb, check_promise, check_runs, check_seed, check_timeout, check_type, given
    from .compiler.compiler import Compiled
    from .fileio import BUILD_FILES, DERIVED_FILES, RESULT_FILES, check_replaceable, output_directory, publish
    from .compiler.params import check_params
    from .planners.status import Status
    from .scenario.scenario import Scenario
    from .solve import read_names, result_files, solve

    # every option and input is checked before anything is built, run or written
    check_type("run", "output", output, (str, Path), "a directory path", optional=True)
    check_timeout(timeout, "run")
    check_memory_mb(memory_mb, "run")
    check_type("run", "params", params, str, "ENHSP options (a str)", optional=True)
    check_type("run", "java", java, (str, Path), "the path of a Java executable", optional=True)
    if params is not None:
        check_params(params.split())
    check_type("run", "execute", execute, bool, "True or False")
    if progress is not None and not callable(progress):
        raise ArgumentError(f"run: progress: expected a function of the stage's name or None, got {given(progress)}")
    note = progress or silent
    if execute and validate:
        check_runs(runs, "run")
        check_seed(seed, "run")
        check_promise(promise, "run")
    if densify is not None and (isinstance(densify, bool) or not isinstance(densify, int) or densify < 0):
        raise PlannerError(f"--densify: must be an integer >= 0 of poses, got {densify!r}")
    if densify_time is not None and (isinstance(densify_time, bool) or not isinstance(densify_time, (int, float))
                                     or not densify_time >= 0):
        raise PlannerError(f"--densify-time: must be seconds >= 0, got {densify_time!r}")
    if isinstance(suggest, bool) or not isinstance(suggest, int) or suggest < 0:
        raise PlannerError(f"--suggest-landmarks: must be an integer >= 0 of landmarks, got {suggest!r}")
    out = Path(output) if output is not None else None
    from_scenario = isinstance(source, Scenario) or (isinstance(source, (str, Path)) and is_scenario_path(source))
    pair: tuple[Path, Path] | None = None
    directory: Path | None = None
    if isinstance(source, Compiled) or from_scenario:
        if isinstance(source, Compiled) and poses is not None:
            raise PlannerError(f"--poses {poses}: a compiled task has its roadmap; give the scenario to resample")
    else:
        if isinstance(source, (str, Path)):
            directory = Path(source)
            if not directory.is_dir():
                raise PlannerError(f"{source}: not a scenario (.yaml) nor a build directory")
            pair = (directory / "domain.pddl", directory / "problem.pddl")
        elif isinstance(source, tuple) and len(source) == 2 and all(isinstance(x, (str, Path)) for x in source):
            pair = (Path(source[0]), Path(source[1]))
        else:
            raise ArgumentError(f"run: source: expected a scenario, a Compiled, a build directory or (domain, problem) "
                                f"paths, got {given(source)}")
        if poses is not None:
            raise PlannerError(f"--poses {poses}: built files have their roadmap; give the scenario to resample")
        out = out or pair[1].parent
    with output_directory(out) if out is not None else contextlib.nullcontext(None) as held:
        if held is not None:  # a target that cannot be replaced is refused before the work
            check_replaceable(held, BUILD_FILES + RESULT_FILES)
        compiled: Compiled | None = None
        target: Compiled | Path | None = None
        solve_source: object
        build_files: dict[str, str] = {}
        mismatch: str | None = None
        times = StageTimes()
        if isinstance(source, Compiled):
            check_file_overrides(Manifest.from_json(source.names), delta=delta, dfactor=dfactor, flavour=flavour,
                                 belief=belief, battery=battery, chance=chance, eta=eta, k_sigma=k_sigma)
            compiled = target = source
            solve_source = source
        elif from_scenario:
            note("building")
            t0 = time.perf_counter()
            compiled = _compile_scenario(source, delta=delta, dfactor=dfactor, poses=poses,  # type: ignore[arg-type]
                                         flavour=flavour, belief=belief, battery=battery, chance=chance,
                                         eta=eta, k_sigma=k_sigma)
            times = StageTimes(build=time.perf_counter() - t0)
            build_files = compiled.files()
            target = solve_source = compiled
        else:
            assert pair is not None
            manifest = read_names(pair[1].parent)
            check_file_overrides(manifest, delta=delta, dfactor=dfactor, flavour=flavour, belief=belief,
                                 battery=battery, chance=chance, eta=eta, k_sigma=k_sigma)
            solve_source = pair
            target = pair[1].parent if manifest is not None else None
            if manifest is not None:
                note("building (from names.json)")
                t0 = time.perf_counter()
                rebuilt, mismatch = _rebuilt(pair[1].parent)
                times = StageTimes(build=time.perf_counter() - t0)
                if rebuilt is not None and (directory is not None or _is_build(pair, rebuilt)):
                    compiled = target = solve_source = rebuilt  # the same texts, with its model
                    if held is not None and not _same_dir(held, pair[1].parent):
                        build_files = rebuilt.files()  # OUT gets the build it was solved from
        densified = None
        asked = densify is not None
        if densify is None:  # a tour's safe part is not about one goal: its roadmap stays as sampled
            densify = DENSIFY_POSES if from_scenario and compiled is not None and not compiled.model.is_tour else 0
        if densify:
            if compiled is None or mismatch is not None:
                raise PlannerError(f"--densify {densify}: needs a scenario or a tmpgen build directory that matches "
                                   "its names.json (the roadmap is resampled around its own poses)")
            if compiled.model.chance:  # without the chance constraint every roadmap route is safe
                from .densify import densify_compiled

                note("densifying")
                t0 = time.perf_counter()
                densified = densify_compiled(compiled, densify, seconds=densify_time)
                times = times.plus(densify=time.perf_counter() - t0)
                # by default the grown roadmap is kept only when it holds a safe route: else the
                # sampled one is solved, whose pre-check proves "no plan" at once (a grown roadmap
                # that the safe search does not cross leaves the planner to search until its timeout)
                if densified.added and (asked or densified.goal_safe):
                    compiled = target = solve_source = densified.compiled
                    build_files = compiled.files()
        planned = solve(solve_source, planner=planner, timeout=timeout, params=params, java=java,  # type: ignore[arg-type]
                        memory_mb=memory_mb, precheck=precheck, ground=ground, anytime=anytime, progress=note)
        times = times.merged(planned.times)
        if planned.status == Status.UNSOLVABLE and compiled is not None and compiled.model.sensing_note:
            planned = replace(planned, message=f"{planned.message}; {compiled.model.sensing_note}")
        result, verdict = planned, None
        if planned.plan is not None and validate:
            if target is not None:
                t2 = time.perf_counter()
                result, verdict = _validated(planned, target, execute=execute, runs=runs, seed=seed, promise=promise,
                                             progress=note)
                times = times.plus(validate=time.perf_counter() - t2)
                if verdict is not None and verdict.execution is not None:
                    times = times.plus(execute=float(verdict.execution.seconds))
            else:
                result = planned.with_validation(True, ["no names.json beside the problem: not a tmpgen build, "
                                                        "not validated"], skipped=True)
        if (robust_replan and from_scenario and verdict is not None and verdict.fragile and compiled is not None
                and not compiled.scenario.sensor.robust and not compiled.model.is_tour):
            note("re-planning with robust sensing")
            t5 = time.perf_counter()
            again = _robust_replan(compiled, result, verdict,
                                   dict(planner=planner, timeout=timeout, params=params, java=java, memory_mb=memory_mb,
                                        precheck=precheck, ground=ground, anytime=anytime, progress=note),
                                   dict(execute=execute, runs=runs, seed=seed, promise=promise, progress=note))
            times = times.plus(replan=time.perf_counter() - t5)
            if isinstance(again, str):
                result = replace(result, message=f"{result.message}; {again}")
            else:
                compiled, planned, result, verdict = again
                target = compiled
                build_files = compiled.files()
        if densified is not None and (densified.added or not densified.goal_safe):  # silent when it had nothing to do
            kept = "" if asked or densified.goal_safe or not densified.added else \
                " (not kept: solved on the sampled roadmap; --densify N keeps the poses added)"
            result = replace(result, message=f"{result.message}; {densified.summary()}{kept}")
        if mismatch is not None:  # say so: "no plan exists" may be about files that no longer match
            result = replace(result, message=f"{result.message}; note: the files ran as given, they do not "
                                             f"match their build: {mismatch}")
        extra: dict[str, str] = {}
        if result.status == Status.UNSOLVABLE and compiled is not None and compiled.model.chance:
            note("relaxing the confidence")
            t3 = time.perf_counter()
            result, extra = _relaxed(result, compiled, held, timeout)
            times = times.plus(relax=time.perf_counter() - t3)
            if suggest:
                note("placing landmarks")
                t4 = time.perf_counter()
                result, more = _suggested(result, compiled, held, suggest, timeout)
                extra = {**extra, **more}
                times = times.plus(suggest=time.perf_counter() - t4)
        times = times.plus(total=time.perf_counter() - started)
        result = replace(result, times=times)
        if held is not None:  # one set: no plan, log, plot or simulation of an earlier run stays
            publish(held, {**build_files, **result_files(result), **extra},
                    replaces=(BUILD_FILES if build_files else ()) + RESULT_FILES + DERIVED_FILES)
    return RunResult(planned=planned, result=result, verdict=verdict, compiled=compiled, output=out, times=times)
