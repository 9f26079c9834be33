"""Stage 3 adapter for the collision chance constraint (:mod:`tmpgen.attachments.chance`).

Reads the confidence ``k`` off the scenario, the walls off the map (the free space's boundary as
segments), the reference entry covariances off the roadmap (arrival priors of the exact EKF), and
returns the library's :class:`~tmpgen.attachments.chance.ChanceTables` for the belief tables the
compiler encodes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from ..attachments.chance import ChanceTables, chance_tables, live_edges
from ..attachments.edges import EdgeBelief
from ..attachments.errors import AttachmentError
from ..attachments.priors import arrival_priors
from ..errors import ScenarioError
from ..scenario.geometry import WorldMap, wall_segments
from ..roadmap.roadmap import Roadmap
from ..scenario.scenario import Scenario

__all__ = ["reference_covariances", "roadmap_chance"]


def reference_covariances(scenario: Scenario, roadmap: Roadmap,
                          tables: Mapping[tuple[int, int], EdgeBelief]) -> dict[int, np.ndarray]:
    """Per node the entry covariance the tangents are taken at: the mean of the node's arrival
    priors (minimum-trace and randomised shortest-path trees of the exact EKF, seeded with the
    scenario's planning seed); Sigma0 where no tree arrives."""
    S0 = np.asarray(scenario.belief.Sigma0, dtype=float)
    pri = arrival_priors(tables, roadmap.start, S0, np.random.default_rng(scenario.planning.seed))
    out = {i: S0 for i in range(len(roadmap.nodes))}
    for i, ps in pri.items():
        out[i] = np.mean(np.asarray(ps), axis=0)
    return out


def roadmap_chance(scenario: Scenario, roadmap: Roadmap, world: WorldMap,
                   tables: Mapping[tuple[int, int], EdgeBelief], *, k_sigma: float | None = None) -> ChanceTables:
    """The chance constraint of every edge of ``tables`` (the planning step model, the one the
    compiler encodes), at ``k_sigma`` (default: the scenario's ``safety.k_sigma``), with the dead
    edges (no reachable belief meets their constraint, :func:`~tmpgen.attachments.chance.live_edges`)."""
    k = float(scenario.safety.k_sigma if k_sigma is None else k_sigma)
    S0 = np.asarray(scenario.belief.Sigma0, dtype=float)
    try:
        nz = scenario.robot.noise
        ct = chance_tables(tables, reference_covariances(scenario, roadmap, tables), wall_segments(world),
                           radius=float(scenario.robot.radius), k_sigma=k,
                           noise=(float(nz.trans), float(nz.drift), float(nz.turn)))
        floors = {key: tables[key].apply(np.zeros((3, 3))) for key in sorted(tables)}
        live, _ = live_edges(ct, floors, roadmap.start, S0)
    except AttachmentError as exc:
        raise ScenarioError(scenario.source, "", str(exc)) from None
    return replace(ct, dead=frozenset(k for k in ct.edges if k not in live))
