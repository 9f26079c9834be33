"""The exact planner's problem built from a scenario, its roadmap and per-edge belief tables (or a
compiled model), and the one-call entry points :func:`exact_plan` and :func:`exact_front`."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ...compiler.encoding import horizon_steps
from ...errors import PlannerError
from .astar import _fmt, search
from .front import Front, pareto_front
from .problem import EdgeTransition, ExactProblem, ExactResult

if TYPE_CHECKING:
    from ...roadmap.roadmap import Roadmap
    from ...scenario.scenario import Scenario

TIMINGS = ("steps", "continuous")


def problem_from_tables(scenario: "Scenario", roadmap: "Roadmap", tables: dict, *, trace_weight: float,
                        timing: str = "steps", chance: Any = None, compiled: bool = False) -> ExactProblem:
    """The :class:`ExactProblem` of a scenario, its roadmap and per-edge belief tables.

    ``tables`` maps ``(source, target)`` node indices to objects with ``length``, ``n_steps`` and
    the blocks ``A, B, C, D`` (``tmpgen.belief.belief.edge_beliefs``' ``EdgeBelief``; the compiler's
    ``EdgeData`` is adapted by :func:`tables_from_model`).  ``timing``:

    * ``"steps"`` (default) -- the compiled PDDL model: an edge of ``n`` belief steps takes
      ``n * Delta`` time units, the horizon is ``floor(T / Delta)`` steps (``steps_used``) and the
      battery drains over ``n * Delta`` per edge.  Plans then replay in the compiled problem
      (the next ``goto_waypoint`` starts once ``reached`` fired);
    * ``"continuous"`` -- the idealised model: an edge takes ``length / dFactor``, the horizon is
      ``T``.  It relaxes ``"steps"`` (``n Delta >= length / dFactor``), so its optimum is a lower
      bound of the compiled model's.

    The collision chance constraint, the one the encodings carry: ``chance`` (a
    ``tmpgen.attachments.chance.ChanceTables`` of the same tables: per edge ``rows`` on the entry
    covariance, ``blocked`` edges left out, and with ``usable(key)`` the edges no reachable belief
    can take left out too), or rows already on the tables (``tb.chance``, from
    :func:`tables_from_model`).  ``compiled``: ``tables`` are a compiled task's (every edge it
    compiled; a roadmap edge without tables was left out of the task, so it is no transition).
    """
    if timing not in TIMINGS:
        raise PlannerError(f"timing: must be one of {', '.join(TIMINGS)}, got {timing!r}")
    from ...belief.belief import tables_in_edge_order

    p = scenario.planning
    trans = []
    edges = roadmap.edges
    if compiled:
        edges = tuple(e for e in edges if (e.source, e.target) in tables)
    for e, tb in tables_in_edge_order(replace(roadmap, edges=edges), tables, PlannerError):
        key = (e.source, e.target)
        rows = getattr(tb, "chance", None)
        if chance is not None:
            ec = chance[key]
            if ec.blocked or (hasattr(chance, "usable") and not chance.usable(key)):
                continue
            rows = ec.rows
        length = float(tb.length)
        dur = tb.n_steps * p.delta if timing == "steps" else length / p.dfactor
        trans.append(EdgeTransition(e.source, e.target, length, dur, tb.A, tb.B, tb.C, tb.D,
                                    None if rows is None else np.asarray(rows, dtype=float).reshape(-1, 6)))
    horizon = horizon_steps(p.horizon, p.delta) * p.delta if timing == "steps" else p.horizon
    if horizon <= 0:
        raise PlannerError(f"horizon T = {p.horizon} holds no whole step of Delta = {p.delta}")
    return ExactProblem(
        node_names=tuple(str(nd.name) for nd in roadmap.nodes), start=roadmap.start, goal=roadmap.goal,
        sigma0=scenario.belief.Sigma0, transitions=tuple(trans), trace_weight=float(trace_weight),
        horizon=horizon, battery=scenario.battery, eta=p.eta, dropped_edges=len(roadmap.edges) - len(trans),
        horizon_text=(f"T = {_fmt(p.horizon)} ({horizon_steps(p.horizon, p.delta)} steps of Delta = {_fmt(p.delta)})"
                      if timing == "steps" else None))


@dataclass(frozen=True, eq=False)
class _Table:
    length: float
    n_steps: int
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    chance: np.ndarray | None = None


def tables_from_model(model: Any, roadmap: "Roadmap") -> dict[tuple[int, int], _Table]:
    """Per-edge tables from the compiler's numbers model (``Compiled.model``): the very numbers the
    PDDL files hold (36 LFT entries, length, steps per edge, and the chance rows when the task has
    the collision chance constraint: ``EdgeData.chance``).  Edges the compiler left out are absent
    (use ``problem_from_tables(..., compiled=True)``)."""
    idx = roadmap.index
    out = {}
    for e in model.edges:
        H = np.asarray(e.lft, dtype=float).reshape(6, 6)
        rows = getattr(e, "chance", None)
        chance = np.asarray(rows, dtype=float).reshape(-1, 6) if rows is not None else None
        out[(idx[e.source], idx[e.target])] = _Table(float(e.length), int(e.steps), H[:3, :3], H[:3, 3:],
                                                     H[3:, :3], H[3:, 3:], chance)
    return out


def compiled_problem(compiled: Any) -> ExactProblem:
    """A compiled task's numbers as an :class:`ExactProblem` (the edges, chance rows, horizon and
    battery the PDDL holds; ``trace_weight`` the options', ``eta`` ``compiled.planned_at``'s), built
    once per :class:`tmpgen.compiler.compiler.Compiled` for the exact pre-check and the guide (kept in its
    ``__dict__``, as a ``functools.cached_property`` keeps its value; ``dataclasses.replace`` for
    another weight or eta).  A function of the exact planner, not a property of ``Compiled``: the
    compile stage imports no planner."""
    cached = compiled.__dict__.get("_exact_problem")
    if cached is not None:
        return cached
    problem = problem_from_tables(compiled.scenario, compiled.roadmap, tables_from_model(compiled.model, compiled.roadmap),
                                  trace_weight=float(compiled.options.trace_weight), compiled=True)
    problem = replace(problem, eta=compiled.planned_at.eta)
    compiled.__dict__["_exact_problem"] = problem
    return problem


def scenario_problem(scenario: "Scenario", roadmap: "Roadmap", *, trace_weight: float, world: Any = None,
                     tables: dict | None = None, timing: str = "steps", chance: Any = None,
                     compiled: bool = False) -> ExactProblem:
    """:func:`problem_from_tables` with the tables computed when not given
    (``tmpgen.belief.belief.edge_beliefs`` at the scenario's ``Delta * dFactor``, the compiler's)."""
    if tables is None:
        from ...belief.belief import edge_beliefs
        from ...scenario.geometry import build_world

        world = world if world is not None else build_world(scenario.map, scenario.robot.radius)
        tables = edge_beliefs(scenario, roadmap, world, scenario.planning.delta_trans)
    return problem_from_tables(scenario, roadmap, tables, trace_weight=trace_weight, timing=timing,
                               chance=chance, compiled=compiled)


def exact_plan(scenario: "Scenario", roadmap: "Roadmap", *, trace_weight: float, world: Any = None,
               tables: dict | None = None, timing: str = "steps", timed: bool = True,
               timeout: float | None = None, max_labels: int | None = None, chance: Any = None,
               compiled: bool = False, epsilon: float = 0.0, exact_labels: int | None = None) -> ExactResult:
    """The optimal plan of ``scenario`` on ``roadmap`` for cost ``distance + trace_weight * tr``.

    ``tables``: per-edge belief tables (default: ``tmpgen.belief.belief.edge_beliefs`` at the scenario's
    ``Delta * dFactor``, the tables the compiler uses); ``timing``, ``chance`` and ``compiled`` see
    :func:`problem_from_tables`; ``timed``: a timed (PDDL+) or sequential (numeric) plan;
    ``epsilon``, ``exact_labels``: see :func:`search` (default: optimal).
    """
    problem = scenario_problem(scenario, roadmap, trace_weight=trace_weight, world=world, tables=tables,
                               timing=timing, chance=chance, compiled=compiled)
    return search(problem, timed=timed, max_labels=max_labels, timeout=timeout, epsilon=epsilon,
                  exact_labels=exact_labels)


def exact_front(scenario: "Scenario", roadmap: "Roadmap", *, world: Any = None, tables: dict | None = None,
                timing: str = "steps", timed: bool = True, chance: Any = None, compiled: bool = False,
                max_points: int = 64, timeout: float | None = None, epsilon: float = 0.0) -> Front:
    """The distance / goal-trace Pareto front of ``scenario`` on ``roadmap`` (:func:`pareto_front`;
    arguments as in :func:`exact_plan`): ``front.best(w)`` is the exact optimum of
    ``distance + w * trace`` for every ``w``, the reference for another planner's gap."""
    problem = scenario_problem(scenario, roadmap, trace_weight=0.0, world=world, tables=tables, timing=timing,
                               chance=chance, compiled=compiled)
    return pareto_front(problem, timed=timed, max_points=max_points, timeout=timeout, epsilon=epsilon)
