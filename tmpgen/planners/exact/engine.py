"""``tmpgen-exact``: the exact belief-space search (:mod:`tmpgen.planners.exact.astar`) as a
unified-planning engine.

:func:`register_engine` (no import-time side effects) makes ``OneshotPlanner(name='tmpgen-exact')``
solve the problems that ``tmpgen.compile`` returns; a problem carrying only a build's names.json
is rebuilt through :class:`tmpgen.compiler.manifest.Manifest`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from unified_planning.engines import Engine, PlanGenerationResult
from unified_planning.engines.mixins import OneshotPlannerMixin
from unified_planning.engines.mixins.oneshot_planner import OptimalityGuarantee
from unified_planning.engines.results import LogLevel, LogMessage
from unified_planning.model import ProblemKind

from ...errors import PlannerError
from ...compiler.manifest import Manifest
from ..status import Status, to_up_status
from ..up_plan import to_up_plan
from .build import TIMINGS, exact_plan, tables_from_model
from .problem import EPSILON, EXACT_LABELS, ExactResult, SearchLimit

ENGINE_NAME = "tmpgen-exact"


class NotATmpgenProblem(PlannerError):
    """The exact planner was given a problem that ``tmpgen.compile`` did not build."""


def info_from_names(names: Mapping[str, Any]) -> dict[str, Any]:
    """``tmpgen_info`` rebuilt from a build directory's ``names.json`` (:class:`tmpgen.compiler.manifest.Manifest`:
    scenario file, planning values, options and the roadmap inline), for problems that carry only
    the names."""
    m = Manifest.from_json(names, error=NotATmpgenProblem)
    return {"scenario": m.scenario(error=NotATmpgenProblem), "roadmap": m.roadmap_of(error=NotATmpgenProblem),
            "options": m.compile_options(), "names": dict(names)}


def _info(problem: Any) -> dict:
    info = getattr(problem, "tmpgen_info", None)
    if isinstance(info, dict) and ("roadmap" not in info or "scenario" not in info) and "names" in info:
        return info_from_names(info["names"])
    if not isinstance(info, dict) or "roadmap" not in info or "scenario" not in info:
        name = getattr(problem, "name", "?")
        raise NotATmpgenProblem(
            f"tmpgen-exact solves only problems built by tmpgen.compile (a TmpgenProblem with tmpgen_info); "
            f"problem {name!r} ({type(problem).__name__}) is not one")
    return info


def solve_problem(problem: Any, *, trace_weight: float | None = None, timing: str = "steps",
                  timeout: float | None = None, max_labels: int | None = None, epsilon: float = 0.0,
                  exact_labels: int | None = None) -> ExactResult:
    """Solve a compiled tmpgen UP problem: tables from ``tmpgen_info['model']`` (the compiled
    numbers) or, without it, recomputed with ``tmpgen.belief.belief.edge_beliefs``; a ``tmpgen_info``
    holding only ``names`` (names.json) is rebuilt with :func:`info_from_names`.

    A tour (the model's ``visits``, issue 27) is solved by :func:`.tour.tour_search` (optimal on the
    roadmap x visited sets; ``epsilon`` does not apply).  The cost is the paper's ``distance + w tr(Sigma_goal)`` with ``w = options.trace_weight``
    (``CompileOptions.trace_weight``) unless ``trace_weight`` is given.  The files' own metric
    ``total-cost`` is the distance alone (ENHSP crashes on trace-dependent metrics, see
    ``tmpgen.compiler.schema._cost_effect``), i.e. ``trace_weight=0``.  The compiled numbers carry the
    task's edges and their collision chance rows, so the search answers the compiled task.
    ``epsilon``, ``exact_labels``: see :func:`~tmpgen.planners.exact.astar.search` (default: optimal).
    """
    info = _info(problem)
    scenario, roadmap, options = info["scenario"], info["roadmap"], info.get("options")
    w = float(getattr(options, "trace_weight", 1.0)) if trace_weight is None else float(trace_weight)
    model = info.get("model")
    tables = tables_from_model(model, roadmap) if model is not None else None
    timed = getattr(options, "flavour", "pddl+") == "pddl+"
    if model is not None and model.is_tour:  # issue 27: the search on roadmap x visited sets
        from .build import problem_from_tables
        from .tour import tour_of, tour_search

        assert tables is not None
        base = problem_from_tables(scenario, roadmap, tables, trace_weight=w, timing=timing, compiled=True)
        return tour_search(tour_of(replace(base, eta=model.eta), model), max_labels=max_labels, timeout=timeout)
    return exact_plan(scenario, roadmap, trace_weight=w, tables=tables, timing=timing, timed=timed,
                      timeout=timeout, max_labels=max_labels, compiled=model is not None, epsilon=epsilon,
                      exact_labels=exact_labels)


class ExactEngine(Engine, OneshotPlannerMixin):  # type: ignore[misc, valid-type]
    """``tmpgen-exact``: the exact belief-space planner on tmpgen's compiled problems.

    Options (``OneshotPlanner(name='tmpgen-exact', params={...})``): ``timing`` (``steps`` or
    ``continuous``), ``trace_weight`` (default: the problem's metric), ``max_labels``, ``epsilon``
    and ``exact_labels`` (default: the exact search within ``EXACT_LABELS`` = 1000 generated
    labels, then epsilon-dominance at ``EPSILON`` = 1e-2 with the bound of ``exact.astar.search``;
    ``epsilon=0``: the exact search alone, however long).  SOLVED_OPTIMALLY when the plan is
    optimal, SOLVED_SATISFICING with ``epsilon`` and ``gap_bound`` in the metrics otherwise.
    """

    def __init__(self, timing: str = "steps", trace_weight: float | None = None,
                 max_labels: int | None = None, epsilon: float = EPSILON, exact_labels: int | None = EXACT_LABELS,
                 **kwargs: Any):
        Engine.__init__(self)
        OneshotPlannerMixin.__init__(self)
        if timing not in TIMINGS:
            raise PlannerError(f"tmpgen-exact: timing must be one of {', '.join(TIMINGS)}, got {timing!r}")
        if kwargs:
            raise PlannerError(f"tmpgen-exact: unknown options {', '.join(sorted(kwargs))}")
        self.timing = timing
        self.trace_weight = trace_weight
        self.max_labels = max_labels
        if not (isinstance(epsilon, (int, float)) and math.isfinite(epsilon) and epsilon >= 0):
            raise PlannerError(f"tmpgen-exact: epsilon must be a number >= 0, got {epsilon!r}")
        self.epsilon = float(epsilon)
        if exact_labels is not None and not (isinstance(exact_labels, int) and exact_labels >= 1):
            raise PlannerError(f"tmpgen-exact: exact_labels must be an integer >= 1, got {exact_labels!r}")
        self.exact_labels = exact_labels

    @property
    def name(self) -> str:
        return ENGINE_NAME

    @staticmethod
    def supported_kind() -> ProblemKind:
        kind = ProblemKind(version=3)
        kind.set_problem_class("ACTION_BASED")
        for t in ("FLAT_TYPING", "HIERARCHICAL_TYPING"):
            kind.set_typing(t)
        for f in ("INT_FLUENTS", "REAL_FLUENTS"):
            kind.set_fluents_type(f)
        for c in ("NEGATIVE_CONDITIONS", "DISJUNCTIVE_CONDITIONS", "EQUALITIES"):
            kind.set_conditions_kind(c)
        for p in ("SIMPLE_NUMERIC_PLANNING", "GENERAL_NUMERIC_PLANNING"):
            kind.set_problem_type(p)
        for e in ("INCREASE_EFFECTS", "DECREASE_EFFECTS", "CONDITIONAL_EFFECTS",
                  "STATIC_FLUENTS_IN_NUMERIC_ASSIGNMENTS", "FLUENTS_IN_NUMERIC_ASSIGNMENTS",
                  "STATIC_FLUENTS_IN_BOOLEAN_ASSIGNMENTS", "FLUENTS_IN_BOOLEAN_ASSIGNMENTS",
                  "INCREASE_CONTINUOUS_EFFECTS", "DECREASE_CONTINUOUS_EFFECTS"):
            kind.set_effects_kind(e)
        for q in ("FINAL_VALUE", "PLAN_LENGTH", "ACTIONS_COST"):
            kind.set_quality_metrics(q)
        for t in ("PROCESSES", "EVENTS"):
            kind.set_time(t)
        kind.set_initial_state("UNDEFINED_INITIAL_NUMERIC")
        return kind

    @staticmethod
    def supports(problem_kind: ProblemKind) -> bool:
        return problem_kind <= ExactEngine.supported_kind()

    @staticmethod
    def satisfies(optimality_guarantee: Any) -> bool:
        return optimality_guarantee in (OptimalityGuarantee.SATISFICING, OptimalityGuarantee.SOLVED_OPTIMALLY)

    def _solve(self, problem: Any, heuristic: Any = None, timeout: float | None = None,
               output_stream: Any = None) -> PlanGenerationResult:
        try:
            r = solve_problem(problem, trace_weight=self.trace_weight, timing=self.timing, timeout=timeout,
                              max_labels=self.max_labels, epsilon=self.epsilon, exact_labels=self.exact_labels)
        except SearchLimit as exc:
            status = to_up_status(Status.TIMEOUT if exc.kind == "time" else Status.MEMORY)
            return PlanGenerationResult(status, None, self.name, log_messages=[LogMessage(LogLevel.ERROR, str(exc))])
        metrics = {"expanded": str(r.expanded), "generated": str(r.generated), "seconds": f"{r.seconds:.6f}"}
        if not r.solved:
            return PlanGenerationResult(to_up_status(r.status), None, self.name, metrics=metrics,
                                        log_messages=[LogMessage(LogLevel.INFO, f"tmpgen-exact: {r.reason}")])
        metrics.update({"cost": repr(r.cost), "trace": repr(r.trace), "distance": repr(r.distance),
                        "time": repr(r.time), "epsilon": repr(r.epsilon), "gap_bound": repr(r.gap_bound)})
        what = "optimal cost" if r.optimal else f"cost (epsilon {r.epsilon:g}, within {r.gap_bound:.3g} of the optimum)"
        msg = (f"tmpgen-exact: {what} {r.cost:.6g} (distance {r.distance:.6g}, trace {r.trace:.6g}), "
               f"{r.expanded} labels expanded")
        order = getattr(r, "order", ())
        if order:
            msg += f"; tour order {', '.join(order)}"
        plan = to_up_plan(problem, r.plan) if r.plan is not None else None
        return PlanGenerationResult(to_up_status(r.status, optimal=r.optimal), plan, self.name, metrics=metrics,
                                    log_messages=[LogMessage(LogLevel.INFO, msg)])


def register_engine(env: Any = None) -> None:
    """Register ``tmpgen-exact`` with unified-planning's factory (idempotent; nothing happens at
    import time).  Then ``OneshotPlanner(name='tmpgen-exact')`` solves ``tmpgen.compile`` problems."""
    import unified_planning.environment as upe

    factory = (env or upe.get_environment()).factory
    if ENGINE_NAME not in factory.engines:
        factory.add_engine(ENGINE_NAME, __name__, "ExactEngine")
