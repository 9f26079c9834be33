"""The numbers model of a compile: a scenario's roadmap and belief tables as a
:class:`~tmpgen.compiler.encoding.Model` (:func:`build_model`), with a tour's visits and end
(issue 27)."""

from __future__ import annotations

from typing import Any

from .encoding import CompileOptions, Model, battery_edge_effect, battery_steps, edge_data_from_belief, horizon_steps
from ..errors import CompileError
from ..roadmap.roadmap import Roadmap
from ..scenario.scenario import Scenario


def build_model(scenario: Scenario, roadmap: Roadmap, beliefs: dict, options: CompileOptions,
                chance: Any = None) -> Model:
    """The numbers model from the belief layer's ``{(source, target): EdgeBelief}`` tables.

    ``chance``: the ``attachments.chance.ChanceTables`` of the same tables (``options.chance``);
    its blocked and dead edges (no reachable belief meets their constraint) are left out and counted
    (``Model.chance_dropped``), every other edge carries its rows."""
    from ..belief.belief import sensing_note, tables_in_edge_order

    p = scenario.planning
    bat = scenario.battery
    if roadmap.scenario != scenario.name:
        raise CompileError(f"roadmap: was sampled for scenario {roadmap.scenario!r}, not {scenario.name!r}")
    if options.chance and chance is None:
        raise CompileError("options.chance: build_model needs the chance tables (tmpgen.belief.chance.roadmap_chance)")
    edges = []
    blocked = 0
    for e, eb in tables_in_edge_order(roadmap, beliefs, CompileError):
        # process form: no per-edge charge map
        battery = (battery_edge_effect(bat.k, bat.c0, int(eb.n_steps) * p.delta)
                   if bat is not None and options.battery == "edge" else None)
        ec = chance[(e.source, e.target)] if options.chance else None
        if ec is not None and not chance.usable((e.source, e.target)):
            blocked += 1
            continue
        edges.append(edge_data_from_belief(roadmap.nodes[e.source].name, roadmap.nodes[e.target].name, eb, battery,
                                           with_steps=options.events == "per-step", chance=ec))
    if not edges and not blocked:  # all dropped by the chance constraint: a task without a plan, said by
        raise CompileError(f"roadmap of {scenario.name!r} has no edges")  # tmpgen.check.precheck.reach_precheck
    return Model(
        domain_name=str(scenario.name), waypoints=tuple(nd.name for nd in roadmap.nodes),
        start=roadmap.nodes[roadmap.start].name, goal=roadmap.nodes[roadmap.goal].name,
        edges=tuple(edges), sigma0=scenario.belief.sigma0, delta=p.delta,
        horizon_steps=horizon_steps(p.horizon, p.delta), eta=p.eta,
        battery=None if bat is None else (bat.charge, bat.threshold), options=options,
        battery_steps=None if bat is None else battery_steps(bat.time_to_threshold(), p.delta),
        battery_law=None if bat is None else (bat.k, bat.c0),
        k_sigma=float(scenario.safety.k_sigma) if options.chance else None, chance_dropped=blocked,
        sensing_note=sensing_note(scenario, roadmap, beliefs) if scenario.sensor.robust else "",
        **_tour(scenario, roadmap),
    )


def _tour(scenario: Scenario, roadmap: Roadmap) -> dict[str, Any]:
    """A tour's ``visits`` and ``end`` for the numbers model (issue 27); nothing for the single goal."""
    if not scenario.is_tour:
        return {}
    names = {str(nd.name).lower(): str(nd.name) for nd in roadmap.nodes}
    missing = [v.name for v in scenario.visits if v.name.lower() not in names]
    if missing:
        raise CompileError(f"roadmap: has no node for visit {missing[0]} (sampled for another task?)")
    end = {"goal": roadmap.nodes[roadmap.goal].name, "start": roadmap.nodes[roadmap.start].name,
           "anywhere": None}.get(scenario.end, scenario.end)
    return {"visits": tuple((names[v.name.lower()], scenario.visit_eta(v)) for v in scenario.visits),
            "end": None if end is None else str(end)}
