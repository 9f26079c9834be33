"""The roadmap: sampled poses (nodes) joined by collision-free straight edges.

Plain frozen dataclasses, written by ``tmpgen.sampling`` and read by every later stage, with a
JSON form (``tmpgen sample -o DIR`` writes ``DIR/roadmap.json``).  Nodes are *poses*: each has a
heading, so an edge i -> j is driven as the paper's odometry control u = (rot1, trans, rot2):
turn from theta_i to the edge's heading, drive the edge's length, turn to theta_j.  This keeps
every edge's belief effect independent of the path that led to it.

Node names are PDDL identifiers: ``s`` (start), ``g`` (goal), ``wp1`` ... ``wpN``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from .errors import SamplingError, ScenarioError
from .names import Name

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
        def fail(field: str, msg: str) -> ScenarioError:
            return ScenarioError(source, field, msg)

        if not isinstance(data, dict) or data.get("format") != ROADMAP_FORMAT:
            raise fail("format", f"must be {ROADMAP_FORMAT}, got {data.get('format') if isinstance(data, dict) else data!r}")
        try:
            nodes = tuple(
                Node(Name(nd["name"], what=f"nodes[{i}].name"), float(nd["x"]), float(nd["y"]),
                     float(nd["theta"]), tuple(Name(s, what="sees") for s in nd.get("sees", [])))
                for i, nd in enumerate(data["nodes"])
            )
            index = {nd.name: i for i, nd in enumerate(nodes)}
            edges = []
            for i, e in enumerate(data["edges"]):
                if e["from"] not in index or e["to"] not in index:
                    raise fail(f"edges[{i}]", f"unknown node in edge {e['from']!r} -> {e['to']!r}")
                edges.append(Edge(index[e["from"]], index[e["to"]], float(e["length"]), float(e["heading"])))
            if data["start"] not in index or data["goal"] not in index:
                raise fail("start", f"unknown start or goal node: {data['start']!r}, {data['goal']!r}")
            return cls(Name(data["scenario"]), int(data["seed"]), nodes, tuple(edges),
                       index[data["start"]], index[data["goal"]])
        except KeyError as exc:
            raise fail(str(exc.args[0]), "is required") from None
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ScenarioError):
                raise
            raise fail("", str(exc)) from None

    @classmethod
    def read(cls, path: str | Path) -> "Roadmap":
        p = Path(path)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except OSError as exc:
            raise ScenarioError(p.name, "", f"cannot read file: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise ScenarioError(p.name, "", f"not valid JSON: {exc}") from None
        return cls.from_json(data, source=p.name)


def _r(v: float) -> float:
    """Numbers go to JSON unrounded: Python's float repr round-trips exactly, so a roadmap read
    back from JSON recompiles to byte-identical PDDL (``Compiled.from_dir`` relies on it)."""
    return float(v)


def shortest_from_start(roadmap: Roadmap, weight: Callable[[Edge], float]) -> tuple[dict[int, float], dict[int, int]]:
    """Dijkstra from ``roadmap.start`` under a non-negative edge ``weight``.

    Returns (distance of every reached node, predecessor of every reached node but the start).
    """
    import heapq

    dist, prev, pq = {roadmap.start: 0.0}, {}, [(0.0, roadmap.start)]
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist[u]:
            continue
        for e in roadmap.out_edges[u]:
            nd = d + weight(e)
            if nd < dist.get(e.target, math.inf):
                dist[e.target], prev[e.target] = nd, u
                heapq.heappush(pq, (nd, e.target))
    return dist, prev


def shortest_path(roadmap: Roadmap, weight: Callable[[Edge], float]) -> list[int]:
    """The start -> goal node path of :func:`shortest_from_start` under ``weight``; raises
    :class:`~tmpgen.errors.SamplingError` when the goal is not reachable."""
    _, prev = shortest_from_start(roadmap, weight)
    path = [roadmap.goal]
    while path[-1] != roadmap.start:
        if path[-1] not in prev:
            raise SamplingError(f"roadmap of {roadmap.scenario!r}: the goal "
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
