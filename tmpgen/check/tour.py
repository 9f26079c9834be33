"""A tour's own checks (issue 27): every visit made at its pose below its eta, the tour ending
where ``end:`` says -- in the continuous model (the exact EKF along the plan's path), beside the
PDDL replay (which checks the visit actions' preconditions on the compiled numbers).

One home for "where does a tour end" (:func:`end_node`) and "which visit was made where, at which
trace" (:func:`visit_checks`): :mod:`tmpgen.check.validate` and :mod:`tmpgen.check.execution`
read them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..roadmap.roadmap import Roadmap
    from ..scenario.scenario import Scenario


def end_node(scenario: "Scenario", roadmap: "Roadmap") -> int | None:
    """The roadmap node a task must end at: the goal (single goal, ``end: goal``), the start, a
    visit's node, or None (``end: anywhere``)."""
    end = scenario.end
    if end == "goal":
        return roadmap.goal
    if end == "start":
        return roadmap.start
    if end == "anywhere":
        return None
    return visit_nodes(scenario, roadmap)[end]


def visit_nodes(scenario: "Scenario", roadmap: "Roadmap") -> dict[str, int]:
    """Each visit's roadmap node (named by the visit, case-insensitively), by visit name."""
    index = {str(nd.name).lower(): i for i, nd in enumerate(roadmap.nodes)}
    out: dict[str, int] = {}
    for v in scenario.visits:
        if v.name.lower() not in index:
            from ..errors import ValidationError

            raise ValidationError(f"roadmap: has no node for visit {v.name} (sampled for another task?)")
        out[v.name] = index[v.name.lower()]
    return out


@dataclass(frozen=True)
class VisitCheck:
    """One visit of a tour in a plan: the path index where it was made (None: never), the exact
    trace there, its eta (None: no bound), and what is wrong (None: nothing)."""

    name: str
    at: int | None
    trace: float | None
    eta: float | None
    problem: str | None


def visit_checks(scenario: "Scenario", roadmap: "Roadmap", nodes: Sequence[int],
                 made: Sequence[tuple[str, int]], node_traces: Sequence[float]) -> tuple[VisitCheck, ...]:
    """Each visit of ``scenario`` against a plan: ``nodes`` its path (node indices), ``made`` its
    visit steps ``(name, index into nodes)`` (:attr:`tmpgen.plan.PlanPath.visits`), ``node_traces``
    the exact trace at every path node.  A visit is wrong when no step makes it, when the step
    is made away from the visit's node, or when the trace there is not below the visit's eta
    (the first making step counts; a second one changes nothing in the PDDL either)."""
    at_node = visit_nodes(scenario, roadmap)
    first: dict[str, int] = {}
    for name, i in made:
        first.setdefault(name.lower(), i)
    out = []
    for v in scenario.visits:
        eta = scenario.visit_eta(v)
        got = first.get(v.name.lower())
        if got is None:
            out.append(VisitCheck(v.name, None, None, eta, f"visit {v.name} is never made (no visit_{v.name} step)"))
            continue
        i = got
        tr = float(node_traces[i])
        problem = None
        if nodes[i] != at_node[v.name]:
            problem = (f"visit {v.name} is made at {roadmap.nodes[nodes[i]].name}, not at its pose "
                       f"({v.x:g}, {v.y:g})")
        elif eta is not None and not tr < eta:
            problem = f"visit {v.name}: trace {tr:.6g} >= its eta {eta:g} (exact EKF of the planning model)"
        out.append(VisitCheck(v.name, i, tr, eta, problem))
    return tuple(out)
