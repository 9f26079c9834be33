"""Stage 3 adapter: tmpgen's Scenario / Roadmap / WorldMap -> the attachment library.

The library (:mod:`tmpgen.attachments`) takes plain numbers; this module reads them off the
scenario (noise, sensor, landmarks, initial belief), the map (line of sight) and the roadmap
(node poses), and returns the library's objects:

* :func:`belief_model` -> :class:`~tmpgen.attachments.models.BeliefModel`;
* :func:`edge_beliefs` -> ``{(source, target): EdgeBelief}`` for every roadmap edge, keyed by node
  indices, in sorted key order;
* :func:`path_belief` -> :class:`PathBelief`, the exact and trace-mode beliefs along a node path.

The heading model (``tmpgen.attachments.edges``): every edge turns from its source node's heading
to its direction and drives; only the edges into the goal end by turning to the goal's heading
(the goal pose is part of the task).  Node headings are the roadmap's (``tmpgen.roadmap.sampling``: the
arrival heading of each node's shortest path from the start).

The trace-mode fit uses the initial covariance's shape as the reference and traces from
``TRACE_FIT_RANGE[0] * tr(Sigma0)`` to ``TRACE_FIT_RANGE[1] * tr(Sigma0)`` (see
``docs/attachments.md`` for the choice and the measured error).
"""

from __future__ import annotations

import math

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from ..attachments.edges import EdgeBelief, EdgeCache, propagate_path, roadmap_tables, trace_path
from ..attachments.errors import AttachmentError
from ..attachments.models import BeliefModel, MotionNoise
from ..errors import ScenarioError
from ..scenario.geometry import WorldMap
from ..roadmap.roadmap import Roadmap
from ..scenario.scenario import Scenario

#: Trace interval of the trace-mode fit, as multiples of tr(Sigma0).
TRACE_FIT_RANGE: tuple[float, float] = (0.5, 20.0)

#: Randomised spanning trees used to collect the typical priors of the trace-mode fit.
PRIOR_TREES: int = 8


def _reference(Sigma0: np.ndarray) -> tuple[tuple[float, float, float], ...]:
    """Sigma0 made positive definite (a zero or singular Sigma0 gets a small ridge)."""
    S = 0.5 * (Sigma0 + Sigma0.T)
    scale = max(float(np.trace(S)), 1e-6)
    lam = np.linalg.eigvalsh(S)
    if lam.min() <= 1e-9 * scale:
        S = S + np.diag([1e-3, 1e-3, 1e-4]) * scale
    return tuple((float(r[0]), float(r[1]), float(r[2])) for r in S)


def line_of_sight_many(world: WorldMap) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Vectorised ``world.line_of_sight`` for (n, 2) arrays: one prepared shapely ``intersects``
    over all segments; the few that meet a wall are re-checked with ``world.line_of_sight``
    (which allows merely touching a wall's surface), so the result is the same predicate."""

    def many(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        out = np.ones(len(a), dtype=bool)
        seg = np.nonzero(np.any(a != b, axis=1))[0]
        if len(seg):
            hit = shapely.intersects(world.walls, shapely.linestrings(np.stack([a[seg], b[seg]], axis=1)))
            for i in seg[hit].tolist():
                out[i] = world.line_of_sight((a[i, 0], a[i, 1]), (b[i, 0], b[i, 1]))
        return out

    return many


def _segments(world: WorldMap) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
    """The free space's boundary (:func:`tmpgen.scenario.geometry.wall_segments`) as the model's occluders."""
    from ..scenario.geometry import wall_segments

    return tuple(((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))) for a, b in wall_segments(world).tolist())


def sensing_k(scenario: Scenario) -> float | None:
    """The robust sensing model's ``k`` (docs/attachments.md, "Robust sensing"; None: the paper's
    model): ``sensor.robust_k``, by default the 95 % position ellipse (``k = sqrt(-2 ln 0.05)``,
    2.45), the confidence of arrival within eta that the execution check tests by default
    (:data:`tmpgen.arguments.PROMISE`): each counted measurement arrives with at least that
    probability.  The collision constraint's ``safety.k_sigma`` is another promise."""
    from ..arguments import PROMISE
    from ..attachments.chance import k_from_probability

    s = scenario.sensor
    if not s.robust:
        return None
    return float(s.robust_k) if s.robust_k is not None else k_from_probability(PROMISE)


def belief_model(scenario: Scenario, world: WorldMap) -> BeliefModel:
    """The library's model of this scenario, line of sight from ``world`` (scalar and vectorised)."""
    n = scenario.robot.noise
    s = scenario.sensor
    ref = _reference(scenario.belief.Sigma0)
    tr = float(np.trace(np.asarray(ref)))
    try:
        return BeliefModel(
            landmarks=tuple((float(lm.x), float(lm.y)) for lm in scenario.landmarks),
            noise=MotionNoise(trans_var=n.trans, drift=n.drift, turn=n.turn),
            max_range=float(s.range), fov=float(s.fov), range_std=float(s.range_std),
            bearing_std=float(np.sqrt(s.Q[1, 1])), line_of_sight=world.line_of_sight,
            line_of_sight_many=line_of_sight_many(world),
            sigma_ref=ref, trace_range=(TRACE_FIT_RANGE[0] * tr, TRACE_FIT_RANGE[1] * tr),
            robust_k=sensing_k(scenario),
            occluders=_segments(world) if s.robust else (),
        )
    except AttachmentError as exc:
        raise ScenarioError(scenario.source, "", str(exc)) from None


def _delta(scenario: Scenario, delta_trans: float | None) -> float:
    d = scenario.planning.delta_trans if delta_trans is None else float(delta_trans)
    if not d > 0:
        raise ScenarioError(scenario.source, "planning.delta", f"delta_trans must be > 0, got {d}")
    return d


def _check_steps(scenario: Scenario, roadmap: Roadmap, delta_trans: float) -> None:
    """Refuse a roadmap whose belief steps, ceil(length / delta_trans) per edge, pass
    ``limits.STEPS_PER_EDGE`` on one edge or ``limits.TOTAL_STEPS`` in all (before the belief layer
    allocates ~0.5 kB per step)."""
    from .. import limits

    steps = [max(1.0, math.ceil(e.length / delta_trans - 1e-9)) for e in roadmap.edges]
    if steps and max(steps) > limits.STEPS_PER_EDGE:
        e = roadmap.edges[steps.index(max(steps))]
        raise ScenarioError(scenario.source, "planning.delta",
                            f"the roadmap edge {roadmap.nodes[e.source].name} -> {roadmap.nodes[e.target].name} "
                            f"({e.length:g} m) needs {max(steps):.3g} belief steps of {delta_trans:g} m; at most "
                            f"{limits.STEPS_PER_EDGE} are allowed (raise Delta or dFactor)")
    if sum(steps) > limits.TOTAL_STEPS:
        raise ScenarioError(scenario.source, "planning.delta",
                            f"the roadmap's {len(steps)} edges need {sum(steps):.3g} belief steps of {delta_trans:g} m "
                            f"in all; at most {limits.TOTAL_STEPS} are allowed (raise Delta or dFactor, or sample "
                            "fewer poses)")


def tables_in_edge_order(roadmap: Roadmap, tables: dict, error: type[Exception],
                         *, complete: bool = True) -> list[tuple[Any, Any]]:
    """``(edge, tables[(source, target)])`` for every roadmap edge sorted by (source, target), the
    order every downstream stage encodes edges in; a missing table raises ``error`` naming the edge
    (``complete=False``: is skipped -- the compiled model's tables, without the edges the chance
    constraint dropped)."""
    out = []
    for e in sorted(roadmap.edges, key=lambda e: (e.source, e.target)):
        tb = tables.get((e.source, e.target))
        if tb is None and not complete:
            continue
        if tb is None:
            raise error(f"no belief tables for roadmap edge {roadmap.nodes[e.source].name} -> "
                        f"{roadmap.nodes[e.target].name}")
        out.append((e, tb))
    return out


def edge_beliefs(scenario: Scenario, roadmap: Roadmap, world: WorldMap, delta_trans: float | None = None,
                 *, cache: EdgeCache | None = None, trace_fit: str = "paths",
                 trees: int = PRIOR_TREES) -> dict[tuple[int, int], EdgeBelief]:
    """Belief tables of every roadmap edge, keyed (source, target) node indices, sorted.

    ``delta_trans`` defaults to the scenario's Delta * dFactor.  ``trace_fit``: ``"paths"``
    (default) fits the trace-mode coefficients of each edge on the covariances that ``trees`` + 1
    spanning trees from the start bring to its source node (one vectorised pass,
    :func:`tmpgen.attachments.edges.roadmap_tables`, rng seeded with the scenario's planning
    seed; the tables depend on the whole roadmap, so they are not cached); ``"family"`` fits on
    the scaled initial covariance and reuses ``cache`` (an :class:`EdgeCache` of
    :func:`belief_model`) when given.
    """
    if trace_fit not in ("paths", "family"):
        raise ScenarioError(scenario.source, "trace_fit", f"must be 'paths' or 'family', got {trace_fit!r}")
    d = _delta(scenario, delta_trans)
    _check_steps(scenario, roadmap, d)
    dfactor = scenario.planning.dfactor
    keys = sorted((e.source, e.target) for e in roadmap.edges)
    if trace_fit == "paths":
        model = cache.model if cache is not None else belief_model(scenario, world)
        try:
            return roadmap_tables(model, [nd.pose for nd in roadmap.nodes], keys, d, dfactor, start=roadmap.start,
                                  Sigma0=scenario.belief.Sigma0, rng=np.random.default_rng(scenario.planning.seed),
                                  trees=trees, align_to=(roadmap.goal,))
        except AttachmentError as exc:
            raise ScenarioError(scenario.source, "", str(exc)) from None
    cache = cache if cache is not None else EdgeCache(belief_model(scenario, world))
    try:
        tables = cache.get_many([(roadmap.nodes[i].pose, roadmap.nodes[j].pose) for i, j in keys], d, dfactor,
                                align_end=[j == roadmap.goal for _, j in keys])
    except AttachmentError as exc:
        raise ScenarioError(scenario.source, "", str(exc)) from None
    return dict(zip(keys, tables))


@dataclass(frozen=True, eq=False)
class PathBelief:
    """Beliefs along a node path: exact covariances at every node and after every step, the
    trace-mode approximation at every node (per-edge coefficients) and after every step
    (per-step coefficients)."""

    nodes: tuple[int, ...]
    edges: tuple[EdgeBelief, ...]
    covariances: tuple[np.ndarray, ...]  # at every node of the path
    step_covariances: tuple[np.ndarray, ...]  # Sigma0, then after every step
    approx_traces: tuple[float, ...]  # at every node, per-edge (a, b, c)
    approx_step_traces: tuple[float, ...]  # tr0, then after every step, per-step (a, b, c)
    #: robust sensing: candidate measurements the rule dropped at the path's actual beliefs
    dropped: int = 0

    @property
    def traces(self) -> tuple[float, ...]:
        return tuple(float(np.trace(S)) for S in self.covariances)

    @property
    def goal_trace(self) -> float:
        return float(np.trace(self.covariances[-1]))

    @property
    def length(self) -> float:
        return sum(e.length for e in self.edges)


def path_belief(scenario: Scenario, roadmap: Roadmap, world: WorldMap, path: Sequence[int | str],
                delta_trans: float | None = None, *, Sigma0: np.ndarray | None = None,
                cache: EdgeCache | None = None,
                tables: dict[tuple[int, int], EdgeBelief] | None = None) -> PathBelief:
    """Beliefs along ``path`` (node indices or names) from ``Sigma0`` (default: the scenario's).

    ``tables`` (from :func:`edge_beliefs`) supplies the edges, so the trace-mode values use the
    same coefficients the compiler gets; without it the edges come from ``cache`` (family fit).
    """
    d = _delta(scenario, delta_trans)
    idx: list[int] = []
    for p in path:
        if isinstance(p, str):
            if p not in roadmap.index:
                raise ScenarioError(scenario.source, "path", f"unknown roadmap node {p!r}")
            idx.append(roadmap.index[p])
        else:
            idx.append(int(p))
    if not idx:
        raise ScenarioError(scenario.source, "path", "must name at least one node, got []")
    cache = cache if cache is not None else EdgeCache(belief_model(scenario, world))
    ebs = []
    for a, b in zip(idx, idx[1:]):
        try:
            roadmap.edge(a, b)
        except (KeyError, IndexError):
            raise ScenarioError(scenario.source, "path", f"no roadmap edge {a} -> {b}") from None
        if tables is not None:
            if (a, b) not in tables:
                raise ScenarioError(scenario.source, "path", f"edge {a} -> {b} is not in the given tables")
            ebs.append(tables[(a, b)])
        else:
            ebs.append(cache.get(roadmap.nodes[a].pose, roadmap.nodes[b].pose, d, scenario.planning.dfactor,
                                 align_end=b == roadmap.goal))
    S0 = scenario.belief.Sigma0 if Sigma0 is None else np.asarray(Sigma0, dtype=float)
    tr0 = float(np.trace(S0))
    if cache.model.robust_k is not None:
        nodes_c, steps_c, dropped = _robust_path(S0, ebs, cache.model)
    else:
        nodes_c, steps_c, dropped = propagate_path(S0, ebs), propagate_path(S0, ebs, steps=True), 0
    return PathBelief(
        nodes=tuple(idx), edges=tuple(ebs), covariances=tuple(nodes_c), step_covariances=tuple(steps_c),
        approx_traces=tuple(trace_path(tr0, ebs)), approx_step_traces=tuple(trace_path(tr0, ebs, steps=True)),
        dropped=dropped,
    )


def _robust_path(S0: np.ndarray, edges: Sequence[EdgeBelief],
                 model: BeliefModel) -> tuple[list[np.ndarray], list[np.ndarray], int]:
    """The exact EKF of the robust sensing model along ``edges`` (at every node, after every step,
    and the measurements dropped): each candidate measurement counts where its margins hold at
    the actual predicted covariance (:meth:`~tmpgen.attachments.edges.EdgeBelief.propagate_robust`).
    Never larger than the planning tables' covariance where the chance rows held (docs/attachments.md)."""
    k = float(model.robust_k if model.robust_k is not None else 0.0)
    nodes, steps, dropped = [np.asarray(S0, dtype=float)], [np.asarray(S0, dtype=float)], 0
    for eb in edges:
        covs, d = eb.propagate_robust(nodes[-1], k, model.Q)
        dropped += d
        steps.extend(covs)
        nodes.append(covs[-1] if covs else nodes[-1])
    return nodes, steps, dropped


def sensing_note(scenario: Scenario, roadmap: Roadmap, tables: dict[tuple[int, int], EdgeBelief],
                 limit: int = 3) -> str:
    """What the robust sensing model left out of the tables, in a user's terms (empty when nothing
    was dropped): how many candidate measurements, and per landmark the dropped one nearest to
    counting (the largest position margin) -- the landmark, the edge and the pose, its margins and
    the sigma each margin admits at ``k`` (the rule counts it where ``k sigma <= margin``).
    ``limit`` landmarks are named, those with the largest margins first."""
    best: dict[int, tuple[float, float, str, tuple[float, float]]] = {}
    total = dropped = 0
    for key in sorted(tables):
        for st in tables[key].steps:
            total += len(st.candidates)
            for lm, (m_pos, m_fov) in zip(st.candidates, st.margins):
                if lm in st.visible:
                    continue
                dropped += 1
                if lm not in best or m_pos > best[lm][0]:
                    edge = f"{roadmap.nodes[key[0]].name}->{roadmap.nodes[key[1]].name}"
                    best[lm] = (m_pos, m_fov, edge, (st.pose_after[0], st.pose_after[1]))
    if not dropped:
        return ""
    names = [lm.name for lm in scenario.landmarks]
    top = sorted(best.items(), key=lambda kv: -kv[1][0])[:limit]
    ks = sensing_k(scenario)  # something was dropped: robust sensing is on
    assert ks is not None
    k = float(ks)
    # what the rule asks of the belief there: k sqrt(lambda_max) <= m_pos (and k sigma_bearing <= m_fov)
    parts = [f"{names[i]} from {edge} at ({x:.2f}, {y:.2f}), position margin {m:.3f} m (counts at position "
             f"sigma <= {max(m, 0.0) / k:.3f} m)"
             + (f", bearing margin {math.degrees(f):.1f} deg (bearing sigma <= {math.degrees(max(f, 0.0)) / k:.1f} deg)"
                if math.isfinite(f) else "")
             for i, (m, f, edge, (x, y)) in top]
    return (f"robust sensing dropped {dropped} of {total} candidate measurements on the roadmap (a measurement "
            f"counts only where the whole {k:.3g}-sigma region sees it); nearest to counting: "
            + "; ".join(parts))

