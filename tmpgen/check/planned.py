"""The plan's exact belief: a solved plan read from a build-and-solve directory (or a compiled task
in memory) and the exact EKF run along its path, what the figures draw and the execution check
simulates.

:func:`load_report` reads a build-and-solve directory without recompiling anything:

* ``names.json`` (the compiler's): the scenario file, the planning values it was built with and
  the compile options (belief mode, flavour);
* ``roadmap.json`` (else the roadmap inside names.json);
* ``plan.pddl`` (VAL's format): the ``goto_waypoint ?from ?to`` steps give the node path;
* ``result.json`` when present (the solver's): the planner's own final trace.

The exact EKF along the path is :func:`tmpgen.belief.belief.path_belief` at the planning step
``Delta * dFactor``: ``step_covariances[i]`` is the covariance after ``i`` belief updates (the
paper's ``belief_update`` event, one per step).  Where the plan came from trace mode the
planner's approximation is recomputed from the same per-step coefficients the compiler encodes
(``edge_beliefs`` with the arrival-prior fit, ``approx_step_traces``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..compiler.manifest import Manifest, PlannedAt
from ..errors import TmpgenError
from ..plan import Plan, plan_path, step_cap

if TYPE_CHECKING:
    from ..belief.belief import PathBelief
    from ..roadmap.roadmap import Roadmap
    from ..scenario.geometry import WorldMap
    from ..scenario.scenario import Scenario

__all__ = ["ReportError", "PlanReport", "load_report", "compiled_report", "plan_report", "path_nodes",
           "no_plan_reason"]


class ReportError(TmpgenError, ValueError):
    """A directory cannot be plotted (missing or unreadable file, plan not on the roadmap)."""


@dataclass(frozen=True, eq=False)
class PlanReport:
    """Everything the figures show and the execution check simulates, read from one directory (see
    :func:`load_report`) or a compiled task (:func:`compiled_report`).

    ``poses[i]``, ``covariances[i]``, ``distance[i]``: nominal pose, exact covariance and distance
    driven after ``i`` belief steps (``i = 0`` is the start); ``observed[i]`` whether step ``i``
    measured a landmark (``observed[0]`` is False); ``node_steps[j]`` the step index at which the
    ``j``-th path node is reached; ``approx_traces`` the trace-mode approximation per step (the
    per-step maps ``tr' = (a tr + b) / (c tr + 1)``) and ``approx_node_traces`` at every path node
    (one per-edge map: what the lifted encoding computes); both None unless the plan was made in
    trace mode; ``planner_trace`` the planner's final trace
    (result.json); ``planned_at`` the ``k_sigma`` and ``eta`` the task was planned at (names.json,
    :class:`~tmpgen.compiler.manifest.PlannedAt`): the ellipses are drawn, and the run simulated, at that
    ``k_sigma`` unless a caller overrides it.
    """

    directory: Path
    scenario: "Scenario"
    world: "WorldMap"
    roadmap: "Roadmap"
    plan: Plan
    nodes: tuple[int, ...]
    belief: "PathBelief"
    poses: np.ndarray
    covariances: tuple[np.ndarray, ...]
    distance: np.ndarray
    observed: tuple[bool, ...]
    node_steps: tuple[int, ...]
    belief_mode: str
    flavour: str
    approx_traces: tuple[float, ...] | None
    approx_node_traces: tuple[float, ...] | None
    planner_trace: float | None
    planned_at: PlannedAt

    def __post_init__(self) -> None:
        n = len(self.covariances)
        if not (self.poses.shape == (n, 3) and self.distance.shape == (n,) and len(self.observed) == n):
            raise ReportError(f"{self.directory}: inconsistent belief steps: {self.poses.shape[0]} poses, "
                              f"{n} covariances, {self.distance.shape[0]} distances, {len(self.observed)} flags")
        if self.approx_traces is not None and len(self.approx_traces) != n:
            raise ReportError(f"{self.directory}: {len(self.approx_traces)} approximate traces for {n} steps")
        if self.approx_node_traces is not None and len(self.approx_node_traces) != len(self.node_steps):
            raise ReportError(f"{self.directory}: {len(self.approx_node_traces)} approximate node traces for "
                              f"{len(self.node_steps)} path nodes")

    @property
    def eta(self) -> float | None:
        """The goal bound on ``tr(Sigma)`` the task was planned at (None: none)."""
        return self.planned_at.eta

    @property
    def k_sigma(self) -> float:
        """The chance constraint's ``k_sigma`` the task was planned at."""
        return self.planned_at.k_sigma

    @property
    def traces(self) -> np.ndarray:
        """``tr(Sigma)`` after every belief step (exact EKF)."""
        return np.array([float(np.trace(S)) for S in self.covariances])

    @property
    def goal_trace(self) -> float:
        return float(np.trace(self.covariances[-1]))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(str(self.roadmap.nodes[i].name) for i in self.nodes)


# --------------------------------------------------------------------------------------------
# Reading a directory


def _read_json(path: Path, what: str) -> Any:
    from ..errors import InputFileError
    from ..fileio import read_json
    from ..limits import JSON_BYTES

    if not path.exists():
        raise ReportError(f"{path}: no {what} (build the directory first: tmpgen solve SCENARIO -o DIR)")
    try:
        return read_json(path, JSON_BYTES, what)
    except InputFileError as exc:
        why = str(exc)
        raise ReportError(f"{path}: the {what} {why}" if why.startswith("is ") else f"{path}: {why}") from None


def _roadmap(directory: Path, manifest: Manifest) -> "Roadmap":
    return manifest.build_roadmap(directory, error=ReportError)


def path_nodes(plan: Plan, roadmap: "Roadmap", *, source: str = "plan") -> tuple[int, ...]:
    """Roadmap node indices visited by ``plan``'s ``goto_waypoint ?from ?to`` steps, from the start
    (:func:`tmpgen.plan.plan_path`).

    The PDDL+ flavour's final ``finish`` step (no motion) is skipped.  Raises :class:`ReportError`
    on another action, an unknown waypoint, a step that does not continue the path or a pair that
    is not a roadmap edge.
    """
    pp = plan_path(plan, roadmap, source=source, error=ReportError)
    if pp.broken is not None:
        raise ReportError(f"{source}: {pp.broken}")
    return pp.nodes


def _planner_trace(directory: Path) -> float | None:
    f = directory / "result.json"
    if not f.is_file():
        return None
    value = _read_json(f, "solver result").get("trace_at_goal")
    return None if value is None else float(value)


def no_plan_reason(d: Path) -> str:
    """Why there is no plan: the solver's status from result.json, else a hint to solve first."""
    f = d / "result.json"
    try:
        res = json.loads(f.read_text(encoding="utf-8"))
        return f"{f} says {res['status']}: {res.get('headline') or res.get('message', '')}".rstrip(": ")
    except (OSError, ValueError, KeyError, TypeError):
        return f"solve first: tmpgen solve {d}"


def load_report(directory: str | Path, *, plan_path: str | Path | None = None) -> PlanReport:
    """Read ``directory`` (names.json, roadmap.json, plan.pddl, result.json) and run the exact EKF.

    ``plan_path`` overrides ``directory/plan.pddl``.  Raises :class:`ReportError` naming the file
    that is missing or wrong.
    """
    d = Path(directory)
    if not d.is_dir():
        raise ReportError(f"{d}: not a directory")
    pf = Path(plan_path) if plan_path is not None else d / "plan.pddl"
    if not pf.exists():
        raise ReportError(f"{pf}: no plan ({no_plan_reason(d)})")
    manifest = Manifest.load(d, error=ReportError)
    flavour = manifest.flavour or "pddl+"
    mode = manifest.belief or "covariance"
    try:
        plan = Plan.read(pf, timed=flavour == "pddl+", max_steps=step_cap(manifest.step_bound))
    except TmpgenError as exc:
        raise ReportError(str(exc)) from None
    if not plan.steps:
        raise ReportError(f"{pf}: the plan has no steps")
    scenario = manifest.scenario(error=ReportError)
    roadmap = _roadmap(d, manifest)
    return plan_report(d, scenario, roadmap, plan, belief_mode=mode, flavour=flavour, planner_trace=_planner_trace(d),
                       source=str(pf))


def compiled_report(compiled: Any, plan: Plan, *, directory: str | Path | None = None) -> PlanReport:
    """The :class:`PlanReport` of ``plan`` on a compiled task in memory (before its files are
    written: the execution check of ``tmpgen solve``), without the trace mode's approximate
    traces (``approx_traces`` None: they need the whole roadmap's fit); ``directory`` labels it
    (default: the scenario's name)."""
    return plan_report(Path(directory) if directory is not None else Path(str(compiled.scenario.name)),
                       compiled.scenario, compiled.roadmap, plan, belief_mode=compiled.options.belief,
                       flavour=compiled.options.flavour, world=compiled.world, approximations=False)


def plan_report(d: Path, scenario: "Scenario", roadmap: "Roadmap", plan: Plan, *, belief_mode: str, flavour: str,
                planner_trace: float | None = None, source: str = "plan", world: "WorldMap | None" = None,
                approximations: bool = True) -> PlanReport:
    """The exact EKF along ``plan``'s path on ``roadmap`` as a :class:`PlanReport` (what
    :func:`load_report` reads a directory into; ``approximations``: the trace mode's approximate
    traces too)."""
    from ..belief.belief import edge_beliefs, path_belief
    from ..scenario.geometry import build_world

    mode = belief_mode
    nodes = path_nodes(plan, roadmap, source=source)
    world = build_world(scenario.map, scenario.robot.radius) if world is None else world
    approx = approximations and mode == "trace"
    tables = None
    if approx:
        tables = edge_beliefs(scenario, roadmap, world)  # the compiler's coefficients (arrival-prior fit)
    pb = path_belief(scenario, roadmap, world, nodes, tables=tables)
    steps = [st for eb in pb.edges for st in eb.steps]
    poses = np.array([roadmap.nodes[nodes[0]].pose] + [st.pose_after for st in steps], dtype=float)
    distance = np.concatenate([[0.0], np.cumsum([float(st.length) for st in steps])])
    node_steps = tuple(int(v) for v in np.concatenate([[0], np.cumsum([len(eb.steps) for eb in pb.edges])]))
    return PlanReport(
        directory=d, scenario=scenario, world=world, roadmap=roadmap, plan=plan, nodes=nodes, belief=pb,
        poses=poses, covariances=tuple(pb.step_covariances), distance=distance,
        observed=(False, *(st.observed for st in steps)), node_steps=node_steps, belief_mode=mode,
        flavour=flavour, approx_traces=tuple(pb.approx_step_traces) if approx else None,
        approx_node_traces=tuple(pb.approx_traces) if approx else None,
        planner_trace=planner_trace, planned_at=PlannedAt.of(scenario),
    )
