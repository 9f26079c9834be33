"""tmpgen's :class:`~tmpgen.plan.Plan` to and from unified-planning plans, for every engine.

:func:`to_up_plan` maps a plan onto a UP problem by name (case-insensitive: PDDL ignores case,
ENHSP prints lower case); a timed plan becomes a ``TimeTriggeredPlan`` whose start times are the
exact ``Fraction`` of each printed decimal (``Fraction(repr(t))``: ENHSP and Python both print
the shortest repr of a double, so this is the planner's own number), a numeric one a
``SequentialPlan``.  :func:`from_up_plan` reads a UP plan back.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import unified_planning.plans as upp

from ..errors import PlannerError
from ..plan import Plan, PlanStep


def to_up_plan(problem: Any, plan: Plan) -> Any:
    """``plan`` as a UP plan of ``problem``, or None when the problem lacks one of its actions or
    objects (raw PDDL files pass a problem without actions)."""
    try:
        actions = {a.name.lower(): a for a in problem.actions}
        objects = {o.name.lower(): o for o in problem.all_objects}
    except AttributeError:
        return None
    instances = []
    for s in plan.steps:
        act = actions.get(s.action.lower())
        objs = [objects.get(a.lower()) for a in s.args]
        if act is None or any(o is None for o in objs) or len(objs) != len(act.parameters):
            return None
        instances.append((Fraction(repr(float(s.time))), upp.ActionInstance(act, objs)))
    if plan.timed:
        return upp.TimeTriggeredPlan([(t, ai, None) for t, ai in instances])
    return upp.SequentialPlan([ai for _, ai in instances])


def from_up_plan(up_plan: Any, *, timed: bool) -> Plan:
    """A UP plan (time-triggered or sequential) as a :class:`tmpgen.plan.Plan` (lower-case names)."""

    def words(ai: Any) -> tuple[str, tuple[str, ...]]:
        return ai.action.name.lower(), tuple(str(p).lower() for p in ai.actual_parameters)

    if isinstance(up_plan, upp.TimeTriggeredPlan):
        return Plan(tuple(PlanStep(float(t), *words(ai)) for t, ai, _ in up_plan.timed_actions), timed=True)
    if isinstance(up_plan, upp.SequentialPlan):
        return Plan(tuple(PlanStep(float(i), *words(ai)) for i, ai in enumerate(up_plan.actions)), timed=False)
    raise PlannerError(f"cannot read a {type(up_plan).__name__} as a tmpgen plan")
