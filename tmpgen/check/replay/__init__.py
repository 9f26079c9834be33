"""PDDL+ plan replay in continuous time over a unified-planning ``Problem``.

unified-planning's own validators refuse processes, events and continuous effects, so this package
replays a plan itself, with the semantics of VAL (``Validate -t 0.001``): happenings and events in
:mod:`.simulation`, processes in :mod:`.flows`, comparisons at a time point in :mod:`.expr`,
lazy grounding in :mod:`.grounding`, and here:

* **Goal** is checked right after the last happening (after its event cascade), as VAL does.
* **Plan value** is VAL's: the time of the last happening for ``minimize total-time``, the
  metric expression at the final state for another metric, the number of plan steps without one.

Its modules, one concept each, each importing only those listed before it: :mod:`.expr` (ground
expressions and their evaluation), :mod:`.results` (:class:`ReplayResult`, :class:`Failure`,
:class:`Happening`), :mod:`.loading` (PDDL text through unified-planning: :func:`load_pddl`,
:func:`load_pddl_text`), :mod:`.grounding` (the problem grounded lazily), :mod:`.flows`
(continuous change), :mod:`.simulation` (the simulator); this ``__init__`` holds the public entry
point :func:`replay`, the plan value and :func:`undefined_reads`.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

from ...errors import ValidationError
from ...plan import Plan
from .expr import _ev, _holds, _key_str, _Undefined
from .grounding import _Model, _node_conjuncts, _node_params
from .loading import load_pddl, load_pddl_text
from .results import Failure, Happening, ReplayResult
from .simulation import _explain, _Sim, _Stop

__all__ = [
    "Failure",
    "Happening",
    "ReplayResult",
    "replay",
    "load_pddl",
    "load_pddl_text",
]


def replay(problem: Any, plan: Plan, *, tolerance: float = 0.001, rk4_step: float | None = None,
           renames: dict[str, str] | None = None, cascade: str = "val",
           horizon: float | None = None) -> ReplayResult:
    """Replay ``plan`` on the unified-planning ``problem`` in continuous time.

    ``tolerance`` is VAL's ``-t``: the RK4 step for non-polynomial flows defaults to it
    (``rk4_step`` overrides; RK4's local error is O(h^5), 1e-15 s-scale at h = 1e-3 for rates
    of order 1, and event instants are bisected to 1e-10 s within the step regardless).  ``renames`` maps process/event names back to the originals
    (from :func:`load_pddl`).  ``cascade`` is ``"val"`` (VAL's discrete event triggering, the
    reference) or ``"full"`` (every round's changes trigger further events, as ENHSP does); see
    :meth:`_Sim.cascade`.  VAL checks the goal right after the last happening; with ``horizon``
    the replay instead lets time run on after the last action (processes, events) until the goal
    first holds, failing if it does not by ``horizon`` -- the reading of a PDDL+ plan whose goal
    is reached by an event after its last action (ENHSP's ``@PlanEND``).  A sequential plan (``plan.timed`` false) is applied in order
    without time.  Raises :class:`ValidationError` for plans that cannot be replayed at all
    (unknown action, wrong arity, durative action); an *invalid* plan is a result, not an error.
    """
    if tolerance <= 0:
        raise ValidationError(f"replay: tolerance must be > 0, got {tolerance}")
    h = rk4_step if rk4_step is not None else tolerance
    if h <= 0:
        raise ValidationError(f"replay: rk4_step must be > 0, got {h}")
    if cascade not in ("val", "full"):
        raise ValidationError(f"replay: cascade must be 'val' or 'full', got {cascade!r}")
    if getattr(problem, "timed_effects", None):
        raise ValidationError("replay: timed initial literals are not supported")
    model = _Model(problem, renames)
    ops = [model.action(s) for s in plan.steps]  # raises early on unknown actions
    sim = _Sim(model, h, state=dict(model.init), mode=cascade)
    if not plan.timed and (model.events or model.processes):
        raise ValidationError("replay: a sequential plan on a problem with processes or events needs times")
    failures: list[Failure] = []
    try:
        if plan.timed:
            sim.check_initial_events()
        groups = itertools.groupby(zip(plan.steps, ops), key=lambda so: so[0].time)
        for i, (t, group) in enumerate(groups):
            if plan.timed:
                sim.advance_to(float(t))
            else:
                sim.set_time(float(i))
            changed: set = set()
            for step, op in group:
                sim.action_cost += model.action_cost(step, sim.state)
                changed |= sim.apply_action(op)
            if plan.timed:
                sim.cascade(changed)
        if horizon is not None and plan.timed:
            if horizon < sim.now:
                raise ValidationError(f"replay: horizon {horizon} is before the last plan step at {sim.now}")
            sim.advance_to(float(horizon), stop=model.goal)
        if not _holds(model.goal, sim.state):
            sim.fail("goal", f"goal not satisfied: {_explain(model.goal, sim.state)}")
    except _Stop as stop:
        failures.append(stop.failure)
    value, metric = _plan_value(model, plan, sim)
    final = tuple(
        sorted((_key_str(k), v) for k, v in sim.state.items() if k[0] not in model.static)
    )
    return ReplayResult(
        valid=not failures,
        failures=tuple(failures),
        final_state=final,
        trajectory=tuple(sim.trajectory),
        value=value if not failures else None,
        metric=metric,
        end_time=sim.now,
        warnings=undefined_reads(model) if cascade == "val" else (),
    )


def undefined_reads(model: _Model, limit: int = 200_000) -> tuple[str, ...]:
    """The undefined values VAL's discrete event triggering reads ("Attempt to access undefined
    expression: (nsteps g g)"): when a fluent an event's comparison reads changes, VAL evaluates
    that comparison for every binding of the event parameters that fluent does not fix (it does not
    prune by the event's static atoms first).  So, per event and comparison reading a changing
    fluent with parameters left free: every binding of the free parameters over their objects
    (bound ones over the changing fluent's defined arguments), and every static value it reads that
    the problem leaves undefined.  Sorted, one line per undefined value (up to ``limit`` bindings
    per comparison)."""
    g, out = model.g, set()
    for ev in model.problem.events:
        params = list(ev.parameters)
        for c in (c for pre in ev.preconditions for c in _node_conjuncts(pre)):
            if not (c.is_le() or c.is_lt() or c.is_equals()):
                continue
            fl = [n for n in _fluent_nodes(c)]
            dynamic = [n for n in fl if n.fluent().name.lower() not in model.static]
            static = [n for n in fl if n.fluent().name.lower() in model.static]
            if not dynamic or not static:
                continue
            fixed = {a.parameter().name for n in dynamic for a in n.args if a.is_parameter_exp()}
            free = [q for q in params if q.name not in fixed and q.name in _node_params(c)]
            if not free:
                continue
            domains = [g.objects(q.type) for q in free]
            if math.prod(len(d) for d in domains) > limit:
                continue
            for combo in itertools.product(*domains):
                b = {q.name: o for q, o in zip(free, combo)}
                for n in static:
                    if any(a.is_parameter_exp() and a.parameter().name not in b for a in n.args):
                        continue
                    ir = g.expr(n, b)
                    if ir[0] == "f":
                        out.add(f"VAL reads undefined {_key_str(ir[1])} in event {ev.name} (its discrete triggering "
                                f"tries every binding of {', '.join('?' + q.name for q in free)})")
    return tuple(sorted(out))


def _fluent_nodes(node: Any) -> list[Any]:
    out, stack = [], [node]
    while stack:
        n = stack.pop()
        if n.is_fluent_exp():
            out.append(n)
        stack.extend(n.args)
    return out


def _plan_value(model: _Model, plan: Plan, sim: _Sim) -> tuple[float | None, str]:
    metrics = list(model.problem.quality_metrics)
    if not metrics:
        return float(len(plan.steps)), "plan-length"
    m = metrics[0]
    if m.is_minimize_sequential_plan_length():
        return float(len(plan.steps)), "plan-length"
    if m.is_minimize_makespan():
        return (sim.now if plan.timed else float(len(plan.steps))), "total-time"
    if m.is_minimize_expression_on_final_state() or m.is_maximize_expression_on_final_state():
        try:
            return float(_ev(model.g.expr(m.expression, {}), sim.state)), "expression"
        except (_Undefined, ValidationError):
            return None, "expression"
    if m.is_minimize_action_costs():
        return sim.action_cost, "action-costs"
    return None, type(m).__name__
