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

from .. import cache
from ..attachments.chance import ChanceTables, EdgeChance, chance_tables, live_edges
from ..attachments.edges import EdgeBelief
from ..attachments.errors import AttachmentError
from ..attachments.priors import arrival_priors
from ..errors import ScenarioError
from ..scenario.geometry import WorldMap, wall_segments
from ..roadmap.roadmap import Roadmap
from ..scenario.scenario import Scenario
from .belief import sensing_k

__all__ = ["edge_floors", "reference_covariances", "roadmap_chance"]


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


def edge_floors(tables: Mapping[tuple[int, int], EdgeBelief]) -> dict[tuple[int, int], np.ndarray]:
    """Per edge its map applied to the zero covariance, ``(A 0 + B)(C 0 + D)^-1 = B D^-1``
    symmetrised (:meth:`EdgeBelief.apply` at zero, one batched solve for all edges: the same
    LAPACK solve per edge, so the same numbers)."""
    keys = sorted(tables)
    if not keys:
        return {}
    B = np.stack([tables[k].B for k in keys])
    D = np.stack([tables[k].D for k in keys])
    S = np.swapaxes(np.linalg.solve(np.swapaxes(D, 1, 2), np.swapaxes(B, 1, 2)), 1, 2)
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    return dict(zip(keys, S))


def roadmap_chance(scenario: Scenario, roadmap: Roadmap, world: WorldMap,
                   tables: Mapping[tuple[int, int], EdgeBelief], *, k_sigma: float | None = None) -> ChanceTables:
    """The chance constraint of every edge of ``tables`` (the planning step model, the one the
    compiler encodes), at ``k_sigma`` (default: the scenario's ``safety.k_sigma``), with the dead
    edges (no reachable belief meets their constraint, :func:`~tmpgen.attachments.chance.live_edges`).

    Cached by content (:mod:`tmpgen.cache`, kind ``chance``): the key hashes the tables
    (:func:`~tmpgen.attachments.edges.tables_digest`), every scenario number used here, the walls,
    the roadmap's start and size and the source of the modules that compute the result, so a
    re-solve of the same task (another planner, ``tmpgen solve`` twice) reads the rows back instead
    of computing them; the numbers read back are the ones stored, bit for bit."""
    k = float(scenario.safety.k_sigma if k_sigma is None else k_sigma)
    S0 = np.asarray(scenario.belief.Sigma0, dtype=float)
    nz = scenario.robot.noise
    noise = (float(nz.trans), float(nz.drift), float(nz.turn))
    segments = wall_segments(world)
    ks = sensing_k(scenario)
    key = _cache_key(scenario, roadmap, tables, k, noise, segments, ks)
    hit = cache.load("chance", key, _FIELDS)
    if hit is not None:
        return _from_arrays(hit)
    try:
        ct = chance_tables(tables, reference_covariances(scenario, roadmap, tables), segments,
                           radius=float(scenario.robot.radius), k_sigma=k, noise=noise, sensing_k=ks)
        floors = edge_floors(tables)
        live, _ = live_edges(ct, floors, roadmap.start, S0)
    except AttachmentError as exc:
        raise ScenarioError(scenario.source, "", str(exc)) from None
    out = replace(ct, dead=frozenset(k for k in ct.edges if k not in live))
    cache.store("chance", key, _to_arrays(out))
    return out


#: The arrays of a cached :class:`ChanceTables` (:func:`_to_arrays`).
_FIELDS = ("keys", "nrows", "rows", "trace_bound", "blocked", "reference", "clearance", "dead", "params")


def _cache_key(scenario: Scenario, roadmap: Roadmap, tables: Mapping[tuple[int, int], EdgeBelief], k: float,
               noise: tuple[float, float, float], segments: np.ndarray, ks: float | None = None) -> str:
    """The content hash :func:`roadmap_chance` caches under (its docstring)."""
    from ..attachments import batch, chance as lib, edges, priors

    code = cache.source_digest([__file__, lib.__file__, priors.__file__, edges.__file__, batch.__file__])
    numbers = repr((k, ks, noise, float(scenario.robot.radius), int(scenario.planning.seed), int(roadmap.start),
                    len(roadmap.nodes), np.__version__))
    return cache.digest("chance-1", code, numbers, np.asarray(scenario.belief.Sigma0, dtype=float).tobytes(),
                        np.ascontiguousarray(segments, dtype=float).tobytes(), edges.tables_digest(tables))


def _to_arrays(ct: ChanceTables) -> dict[str, np.ndarray]:
    keys = sorted(ct.edges)
    es = [ct.edges[k] for k in keys]
    return {
        "keys": np.array(keys, dtype=np.int64).reshape(-1, 2),
        "nrows": np.array([len(e.rows) for e in es], dtype=np.int64),
        "rows": np.concatenate([np.asarray(e.rows, dtype=float).reshape(-1, 6) for e in es] or [np.zeros((0, 6))]),
        "trace_bound": np.array([e.trace_bound for e in es], dtype=float),
        "blocked": np.array([e.blocked for e in es], dtype=bool),
        "reference": np.array([e.reference for e in es], dtype=float).reshape(-1, 3, 3),
        "clearance": np.array([e.clearance for e in es], dtype=float),
        "dead": np.array(sorted(ct.dead), dtype=np.int64).reshape(-1, 2),
        "params": np.array([ct.k_sigma, ct.near, ct.margin, ct.radius], dtype=float),
    }


def _from_arrays(a: Mapping[str, np.ndarray]) -> ChanceTables:
    """The :class:`ChanceTables` :func:`_to_arrays` wrote (arrays read-only, as computed ones)."""
    start = np.concatenate([[0], np.cumsum(a["nrows"])])
    edges = {}
    for i, (s, t) in enumerate(a["keys"].tolist()):
        rows = np.array(a["rows"][start[i]:start[i + 1]], dtype=float)
        ref = np.array(a["reference"][i], dtype=float)
        rows.setflags(write=False)
        ref.setflags(write=False)
        edges[(s, t)] = EdgeChance(rows=rows, trace_bound=float(a["trace_bound"][i]), blocked=bool(a["blocked"][i]),
                                   reference=ref, clearance=float(a["clearance"][i]))
    k, near, margin, radius = (float(x) for x in a["params"])
    return ChanceTables(edges, k, near, margin, radius, dead=frozenset((int(s), int(t)) for s, t in a["dead"].tolist()))
