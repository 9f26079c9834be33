"""The roadmap: sampled poses (nodes) joined by collision-free straight edges.

Plain frozen dataclasses, written by ``tmpgen.roadmap.sampling`` and read by every later stage, with a
JSON form (``tmpgen sample -o DIR`` writes ``DIR/roadmap.json``).  Nodes are *poses*: each has a
heading, so an edge i -> j is driven as the paper's odometry control u = (rot1, trans, rot2):
turn from theta_i to the edge's heading, drive the edge's length, turn to theta_j.  This keeps
every edge's belief effect independent of the path that led to it.

Node names are PDDL identifiers: ``s`` (start), ``g`` (goal), ``wp1`` ... ``wpN``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from ..errors import SamplingError, ScenarioError, excerpt
from ..inputs import describe
from ..graph import dijkstra
from ..names import Name

ROADMAP_FORMAT = 1


@dataclass(frozen=True)
class Node:
    name: Name
    x: float
    y: float
    theta: float
    sees: tuple[Name, ...] = ()  # landmarks measurable from this pose (range, fov, line of sight)

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)

    @property
    def pose(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.theta)


@dataclass(frozen=True)
class Edge:
    """A directed straight edge between nodes ``source`` and ``target`` (indices)."""

    source: int
    target: int
    length: float
    heading: float  # atan2 of the segment, radians


@dataclass(frozen=True)
class Roadmap:
    scenario: Name
    seed: int
    nodes: tuple[Node, ...]
    edges: tuple[Edge, ...]  # directed, both directions of every segment, sorted by (source, target)
    start: int
    goal: int

    def __post_init__(self) -> None:
        n = len(self.nodes)
        if not (0 <= self.start < n and 0 <= self.goal < n):
            raise ValueError(f"roadmap start/goal index out of range: {self.start}, {self.goal}")
        for e in self.edges:
            if not (0 <= e.source < n and 0 <= e.target < n) or e.source == e.target:
                raise ValueError(f"roadmap edge {e.source}->{e.target} is invalid")

    @cached_property
    def index(self) -> dict[str, int]:
        return {nd.name: i for i, nd in enumerate(self.nodes)}

    @cached_property
    def out_edges(self) -> tuple[tuple[Edge, ...], ...]:
        out: list[list[Edge]] = [[] for _ in self.nodes]
        for e in self.edges:
            out[e.source].append(e)
        return tuple(tuple(es) for es in out)

    def edge(self, source: int, target: int) -> Edge:
        for e in self.out_edges[source]:
            if e.target == target:
                return e
        raise KeyError(f"no roadmap edge {self.nodes[source].name} -> {self.nodes[target].name}")

    # ------------------------------------------------------------------ JSON

    def to_json(self) -> dict[str, Any]:
        return {
            "format": ROADMAP_FORMAT,
            "scenario": self.scenario,
            "seed": self.seed,
            "start": self.nodes[self.start].name,
            "goal": self.nodes[self.goal].name,
            "nodes": [
                {"name": nd.name, "x": _r(nd.x), "y": _r(nd.y), "theta": _r(nd.theta), "sees": list(nd.sees)}
                for nd in self.nodes
            ],
            "edges": [
                {"from": self.nodes[e.source].name, "to": self.nodes[e.target].name,
                 "length": _r(e.length), "heading": _r(e.heading)}
                for e in self.edges
            ],
        }

    @classmethod
    def from_json(cls, data: Any, *, source: str = "roadmap.json") -> "Roadmap":
        """The roadmap of :meth:`to_json`'s form; every field checked (names are identifiers,
        node names unique, coordinates finite and within ``limits.COORDINATE``, edges between
        known nodes), each failure a :class:`~tmpgen.errors.ScenarioError` naming the field."""
        from ..limits import COORDINATE
        from ..names import check_unique
        from ..errors import NameError_

        def fail(field: str, msg: str) -> ScenarioError:
            return ScenarioError(source, field, msg)

        def get(d: Any, key: str, path: str) -> Any:
            if not isinstance(d, dict):
                raise fail(path, f"must be a mapping, got {excerpt(d)}")
            if key not in d:
                raise fail(f"{path}.{key}" if path else key, "is required")
            return d[key]

        def num(v: Any, path: str, bound: float = COORDINATE) -> float:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise fail(path, f"must be a number, got {excerpt(v)}")
            try:
                x = float(v)
            except OverflowError:
                x = math.inf
            if not (math.isfinite(x) and abs(x) <= bound):
                raise fail(path, f"must be a finite number of magnitude at most {bound:g}, got {excerpt(v)}")
            return x

        def name(v: Any, path: str) -> Name:
            try:
                return Name(v, what=path)
            except NameError_ as exc:
                raise fail("", str(exc)) from None

        def items(v: Any, path: str) -> list:
            if not isinstance(v, list):
                raise fail(path, f"must be a list, got {excerpt(v)}")
            return v

        if not isinstance(data, dict):  # the whole file: described, never quoted (tmpgen.inputs)
            raise fail("", f"the top level must be a JSON object, got {describe(data)}")
        if data.get("format") != ROADMAP_FORMAT:
            raise fail("format", f"must be {ROADMAP_FORMAT}, got {excerpt(data.get('format'))}")
        nodes = []
        for i, nd in enumerate(items(get(data, "nodes", ""), "nodes")):
            p = f"nodes[{i}]"
            sees = items(nd.get("sees", []) if isinstance(nd, dict) else [], f"{p}.sees")
            nodes.append(Node(name(get(nd, "name", p), f"{p}.name"), num(get(nd, "x", p), f"{p}.x"),
                              num(get(nd, "y", p), f"{p}.y"), num(get(nd, "theta", p), f"{p}.theta"),
                              tuple(name(x, f"{p}.sees[{k}]") for k, x in enumerate(sees))))
        try:
            check_unique([nd.name for nd in nodes], what="node names")
        except NameError_ as exc:
            raise fail("nodes", str(exc)) from None
        index: dict[str, int] = {nd.name: i for i, nd in enumerate(nodes)}
        edges = []
        for i, e in enumerate(items(get(data, "edges", ""), "edges")):
            p = f"edges[{i}]"
            a, b = get(e, "from", p), get(e, "to", p)
            if not isinstance(a, str) or not isinstance(b, str) or a not in index or b not in index:
                raise fail(p, f"unknown node in edge {excerpt(a)} -> {excerpt(b)}")
            if a == b:
                raise fail(p, f"edge from {excerpt(a)} to itself")
            edges.append(Edge(index[a], index[b], num(get(e, "length", p), f"{p}.length"),
                              num(get(e, "heading", p), f"{p}.heading")))
        start, goal = get(data, "start", ""), get(data, "goal", "")
        for key, v in (("start", start), ("goal", goal)):
            if not isinstance(v, str) or v not in index:
                raise fail(key, f"unknown {key} node {excerpt(v)}")
        seed = get(data, "seed", "")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise fail("seed", f"must be an integer >= 0, got {excerpt(seed)}")
        return cls(name(get(data, "scenario", ""), "scenario"), seed, tuple(nodes), tuple(edges),
                   index[start], index[goal])

    @classmethod
    def read(cls, path: str | Path) -> "Roadmap":
        from ..errors import InputFileError
        from ..fileio import read_json
        from ..limits import JSON_BYTES

        p = Path(path)
        try:
            data = read_json(p, JSON_BYTES, "roadmap file")
        except InputFileError as exc:
            raise ScenarioError(p.name, "", str(exc)) from None
        return cls.from_json(data, source=p.name)


def _r(v: float) -> float:
    """Numbers go to JSON unrounded: Python's float repr round-trips exactly, so a roadmap read
    back from JSON recompiles to byte-identical PDDL (``Compiled.from_dir`` relies on it)."""
    return float(v)


def shortest_from_start(roadmap: Roadmap, weight: Callable[[Edge], float]) -> tuple[dict[int, float], dict[int, int]]:
    """Dijkstra (:func:`tmpgen.graph.dijkstra`) from ``roadmap.start`` under a non-negative edge ``weight``.

    Returns (distance of every reached node, predecessor of every reached node but the start).
    """
    return dijkstra(roadmap.start, lambda u: ((e.target, weight(e)) for e in roadmap.out_edges[u]))


def shortest_path(roadmap: Roadmap, weight: Callable[[Edge], float]) -> list[int]:
    """The start -> goal node path of :func:`shortest_from_start` under ``weight``; raises
    :class:`~tmpgen.errors.SamplingError` when the goal is not reachable."""
    _, prev = shortest_from_start(roadmap, weight)
    path = [roadmap.goal]
    while path[-1] != roadmap.start:
        if path[-1] not in prev:
            raise SamplingError(f"roadmap of {excerpt(roadmap.scenario)}: the goal "
                                f"{roadmap.nodes[roadmap.goal].name} is not reachable from the start")
        path.append(prev[path[-1]])
    return path[::-1]


def detour_paths(roadmap: Roadmap, k: int, seed: int) -> list[list[int]]:
    """``k`` start -> goal node paths: shortest paths under edge lengths scaled by U(0.3, 3).

    Random but reproducible detours (``numpy.random.default_rng(seed)``), used to measure the
    belief approximations along many different paths.  The goal must be reachable.
    """
    import numpy as np

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        w = {(e.source, e.target): e.length * rng.uniform(0.3, 3.0) for e in roadmap.edges}
        out.append(shortest_path(roadmap, lambda e: w[(e.source, e.target)]))
    return out


def heading(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])
