"""Closed-loop plan-infer-plan: execute a plan, replan when the belief drifts (``tmpgen simulate --replan``).

Each run executes the plan edge by edge in the world of :mod:`tmpgen.check.execution` (same noise,
sensor, EKF and go-to-pose controller).  On arriving at a waypoint (the end of an edge; not the
goal) the robot checks its filter's belief N(mu, S) against what its current plan predicted
there -- the nominal pose m and the planned covariance P (the exact EKF map of the plan's edges
from the belief the plan was made from):

* **drift**: the Mahalanobis distance of the estimate's position from the predicted one,
  d^2 = (mu - m)_xy^T P_xy^-1 (mu - m)_xy, exceeds the chi2(2) quantile ``drift_quantile``
  (default 0.99: d^2 > 9.21, i.e. P(d^2 > 9.21) = 1 % if the plan's prediction were right);
* **covariance**: S is not below (1 + ``cov_tol``) P in the PSD order, i.e. the largest
  generalised eigenvalue of (S, P) exceeds 1 + ``cov_tol`` (default 0.5);
* **unsafe**: the current S propagated along the rest of the plan (the same exact edge maps) puts a
  ``k_sigma`` position ellipse outside the safe space at a step where the plan's prediction kept it
  inside, or its goal trace reaches eta where the plan's stayed below.

When any test fires the robot replans from that waypoint with its current covariance S (the mean
taken at the waypoint's pose, where the controller brought the estimate), its current battery
charge and the remaining horizon, on the same roadmap and belief tables, with the chosen planner
(``exact`` or ``enhsp``); a failed replan (no plan, timeout) keeps the old plan.  At most
``max_replans`` per run.

Runs are sequential here (each run's plan can change), one generator per run,
``default_rng([seed, 2, r])``: reproducible, and independent of the open-loop streams of
:func:`tmpgen.check.execution.simulate_plan`, which gives the "without replanning" figures on the same
number of runs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely

from ..stats import Interval, mean_interval, wilson

__all__ = ["ReplanOptions", "ReplanSummary", "simulate_replan"]


@dataclass(frozen=True)
class ReplanOptions:
    """The replanning triggers and the planner (see the module docstring)."""

    planner: str = "exact"
    timeout: float = 30.0
    drift_quantile: float = 0.99
    cov_tol: float = 0.5
    max_replans: int = 5

    def __post_init__(self) -> None:
        from ..check.execution import SimulationError

        if self.planner not in ("exact", "enhsp"):
            raise SimulationError(f"simulate --replan: planner must be exact or enhsp, got {self.planner!r}")
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise SimulationError(f"simulate --replan-timeout: must be a number > 0 [s], got {self.timeout!r}")
        if not 0.0 < self.drift_quantile < 1.0:
            raise SimulationError(f"simulate --replan: drift_quantile must be in (0, 1), got {self.drift_quantile!r}")
        if not (math.isfinite(self.cov_tol) and self.cov_tol >= 0):
            raise SimulationError(f"simulate --replan: cov_tol must be a number >= 0, got {self.cov_tol!r}")
        if self.max_replans < 0:
            raise SimulationError(f"simulate --replan: max_replans must be >= 0, got {self.max_replans!r}")

    @property
    def drift_threshold(self) -> float:
        """chi2(2) quantile: -2 ln(1 - q)."""
        return -2.0 * math.log(1.0 - self.drift_quantile)


@dataclass(frozen=True)
class ReplanSummary:
    """Success with and without replanning (Wilson), replans per run, planning time per replan."""

    runs: int
    seed: int
    planner: str
    options: ReplanOptions
    success_with: Interval
    success_without: Interval
    collision_with: Interval
    collision_without: Interval
    eta_with: Interval | None
    eta_without: Interval | None
    replans_per_run: Interval
    replans: int
    replans_failed: int
    plan_time: Interval
    plan_time_max: float
    triggers: dict[str, int] = field(default_factory=dict)
    k_sigma: float | None = None  # the ellipse size of the "unsafe" trigger and of the new plans' chance constraint

    def to_json(self) -> dict[str, Any]:
        iv = lambda v: None if v is None else v.to_json()  # noqa: E731
        return {"runs": self.runs, "seed": self.seed, "planner": self.planner,
                "options": {"timeout": self.options.timeout, "drift_quantile": self.options.drift_quantile,
                            "drift_threshold": self.options.drift_threshold, "cov_tol": self.options.cov_tol,
                            "max_replans": self.options.max_replans},
                "success_with": iv(self.success_with), "success_without": iv(self.success_without),
                "collision_with": iv(self.collision_with), "collision_without": iv(self.collision_without),
                "eta_with": iv(self.eta_with), "eta_without": iv(self.eta_without),
                "replans_per_run": iv(self.replans_per_run), "replans": self.replans,
                "replans_failed": self.replans_failed, "plan_time": iv(self.plan_time),
                "plan_time_max": self.plan_time_max, "triggers": dict(sorted(self.triggers.items())),
                "k_sigma": self.k_sigma}

    @property
    def _k_text(self) -> str:
        return "" if self.k_sigma is None else f" at {self.k_sigma:g} sigma"

    def text(self) -> str:
        o = self.options
        lines = [
            f"replanning ({self.planner}; triggers: drift d^2 > {o.drift_threshold:.2f}, covariance > "
            f"{1 + o.cov_tol:g} x planned, unsafe ahead{self._k_text}) on {self.runs} runs, seed {self.seed}:",
            f"  success with replanning {self.success_with}, without {self.success_without}",
            f"  collision rate with {self.collision_with}, without {self.collision_without}",
        ]
        if self.eta_with is not None:
            lines.append(f"  within eta with {self.eta_with}, without {self.eta_without}")
        lines += [
            f"  replans per run {self.replans_per_run} ({self.replans} in all, {self.replans_failed} without a new plan); "
            f"triggers {', '.join(f'{k} {v}' for k, v in sorted(self.triggers.items())) or 'none'}",
            f"  planning time per replan [s] {self.plan_time} (max {self.plan_time_max:.3g})",
        ]
        return "\n".join(lines)


class _Planner:
    """Replans on the execution's roadmap and belief tables from a waypoint and a covariance."""

    def __init__(self, execution: Any, options: ReplanOptions):
        from ..belief.belief import edge_beliefs
        from ..compiler.manifest import Manifest
        from ..check.execution import SimulationError

        rep = execution.report
        # the chance constraint a new plan meets is the one the run is checked against (the "unsafe"
        # trigger): the task's k_sigma, or the one simulate was given
        self.scenario = rep.scenario.with_safety(k_sigma=execution.k_sigma)
        self.roadmap = rep.roadmap
        self.world = rep.world
        self.options = options
        self.compile_options = Manifest.load(rep.directory, error=SimulationError).compile_options()
        self.tables = edge_beliefs(rep.scenario, rep.roadmap, rep.world, rep.scenario.planning.delta_trans)

    def plan(self, node: int, Sigma: np.ndarray, charge: float | None, elapsed: float) -> tuple[list[int] | None, float]:
        """(new node path or None, wall time)."""
        from ..compiler.compiler import compile
        from ..errors import TmpgenError
        from ..planners.exact import exact_plan
        from ..check.planned import path_nodes
        from ..scenario.types import Belief
        from ..solve import solve

        t0 = time.monotonic()
        sc = self.scenario
        left = float(sc.planning.horizon) - elapsed
        if left <= 0:
            return None, 0.0
        S = 0.5 * (Sigma + Sigma.T)
        rows = [(float(r[0]), float(r[1]), float(r[2])) for r in S]
        sc2 = replace(sc, belief=Belief(mu0=tuple(self.roadmap.nodes[node].pose), sigma0=(rows[0], rows[1], rows[2])))
        if sc.battery is not None and charge is not None:
            sc2 = replace(sc2, battery=replace(sc.battery, charge=float(charge)))
        sc2 = sc2.with_planning(horizon=left)
        rm2 = replace(self.roadmap, start=node)
        try:
            if self.options.planner == "exact":  # the search itself, on the same tables (no PDDL, no UP)
                res = exact_plan(sc2, rm2, trace_weight=float(self.compile_options.trace_weight), tables=self.tables,
                                 timeout=self.options.timeout)
                nodes = [rm2.index[n] for n in res.path] if res.solved else None
            else:  # ENHSP on the compiled task, as tmpgen solve runs it
                compiled = compile(sc2, roadmap=rm2, options=self.compile_options, world=self.world,
                                   beliefs=self.tables)
                result = solve(compiled, planner="enhsp", timeout=self.options.timeout)
                nodes = None if result.plan is None else list(path_nodes(result.plan, compiled.roadmap))
        except TmpgenError:
            nodes = None
        return nodes, time.monotonic() - t0


def _edge_steps(cache: Any, roadmap: Any, a: int, b: int, step: float, dfactor: float) -> Any:
    return cache.get(roadmap.nodes[a].pose, roadmap.nodes[b].pose, step, dfactor)


def _ahead(execution: Any, cache: Any, nodes: Sequence[int], S: np.ndarray) -> tuple[np.ndarray, float]:
    """S propagated along ``nodes``: per step whether its ``k_sigma`` ellipse is inside the safe
    space, and the trace at the end."""
    from ..scenario.geometry import ellipse_polygon

    rep = execution.report
    polys = []
    cur = S
    for a, b in zip(nodes, nodes[1:]):
        eb = _edge_steps(cache, rep.roadmap, a, b, execution.step, float(rep.scenario.planning.dfactor))
        for st, Sk in zip(eb.steps, eb.propagate(cur)):
            polys.append(ellipse_polygon(st.pose_after[:2], Sk[:2, :2], execution.k_sigma))
            cur = Sk
    inside = np.asarray(shapely.covers(rep.world.safe, np.array(polys, dtype=object)), dtype=bool) if polys \
        else np.zeros(0, dtype=bool)
    return inside, float(np.trace(cur))


def _becomes_unsafe(execution: Any, cache: Any, nodes: Sequence[int], S: np.ndarray, P: np.ndarray) -> bool:
    """From the belief S (filter) rather than P (the plan's prediction) at the first of ``nodes``:
    does an ellipse the plan kept inside the safe space leave it, or the goal trace reach eta
    where the plan's stayed below?"""
    inside_s, tr_s = _ahead(execution, cache, nodes, S)
    inside_p, tr_p = _ahead(execution, cache, nodes, P)
    eta = execution.eta
    return bool(np.any(inside_p & ~inside_s)) or (eta is not None and tr_p < float(eta) <= tr_s)


def _predicted(execution: Any, cache: Any, nodes: Sequence[int], S: np.ndarray) -> list[np.ndarray]:
    """The planned covariance at every node of ``nodes`` from S at the first."""
    rep = execution.report
    out = [S]
    for a, b in zip(nodes, nodes[1:]):
        out.append(_edge_steps(cache, rep.roadmap, a, b, execution.step, float(rep.scenario.planning.dfactor)).apply(out[-1]))
    return out


def _triggers(mu: np.ndarray, S: np.ndarray, m: Sequence[float], P: np.ndarray, options: ReplanOptions) -> list[str]:
    out = []
    dxy = np.asarray(mu[:2], dtype=float) - np.asarray(m[:2], dtype=float)
    if float(dxy @ np.linalg.solve(P[:2, :2], dxy)) > options.drift_threshold:
        out.append("drift")
    L = np.linalg.cholesky(0.5 * (P + P.T))
    Li = np.linalg.inv(L)
    if float(np.linalg.eigvalsh(Li @ S @ Li.T).max()) > 1.0 + options.cov_tol:
        out.append("covariance")
    return out


def simulate_replan(execution: Any, *, runs: int = 100, seed: int = 0, options: ReplanOptions = ReplanOptions(),
                    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
                    baseline: Any = None) -> ReplanSummary:
    """``runs`` executions with replanning, against the plan executed without replanning
    (``baseline``: a :class:`~tmpgen.check.execution.SimulationSummary`; default
    ``simulate_plan(execution, runs=runs, seed=seed)``)."""
    from ..attachments.edges import EdgeCache
    from ..attachments.simulate import simulate
    from ..check.execution import _collisions, chunk_sizes, simulate_plan

    chunk_sizes(runs)  # checks runs
    ex = execution
    rep = ex.report
    sc = rep.scenario
    rm = rep.roadmap
    dfactor = float(sc.planning.dfactor)
    cache = EdgeCache(ex.model)
    planner = _Planner(ex, options)
    bat = sc.battery
    eta = ex.eta
    S0 = np.asarray(sc.belief.Sigma0, dtype=float)
    collided = np.zeros(runs, dtype=bool)
    ok_eta = np.ones(runs, dtype=bool)
    low = np.zeros(runs, dtype=bool)
    replans = np.zeros(runs, dtype=int)
    failed = 0
    times: list[float] = []
    triggers: dict[str, int] = {}
    items: Iterable[int] = range(runs)
    if progress is not None:
        items = progress(items)
    for r in items:
        rng = np.random.default_rng([int(seed), 2, int(r)])
        x = rng.multivariate_normal(ex.nominal[0], S0)
        mu, S = ex.nominal[0].copy(), S0.copy()
        nodes = list(rep.nodes)
        pred = _predicted(ex, cache, nodes, S0)
        i, moving = 0, 0.0
        while i + 1 < len(nodes):
            a, b = nodes[i], nodes[i + 1]
            eb = _edge_steps(cache, rm, a, b, ex.step, dfactor)
            res = simulate(ex.model, [st.u for st in eb.steps], mu[None], S[None], rng, 1,
                           targets=[st.pose_after for st in eb.steps], true_start=x[None])
            first, _ = _collisions(rep.world, res.true_poses[:, :, :2])
            collided[r] |= bool(first[0] >= 0)
            x, mu, S = res.true_poses[0, -1], res.estimates[0, -1], res.covariances[0, -1]
            moving += float(np.abs(res.controls[0, :, 1]).sum()) / dfactor
            i += 1
            if b == rm.goal or replans[r] >= options.max_replans:
                continue
            fired = _triggers(mu, S, rm.nodes[b].pose, pred[i], options)
            if not fired and _becomes_unsafe(ex, cache, nodes[i:], S, pred[i]):
                fired = ["unsafe"]
            if not fired:
                continue
            for k in fired:
                triggers[k] = triggers.get(k, 0) + 1
            charge = None if bat is None else bat.charge_after(bat.charge, moving)
            new, dt = planner.plan(b, S, charge, moving)
            replans[r] += 1
            times.append(dt)
            if new is None:
                failed += 1
                continue
            nodes, i = new, 0
            pred = _predicted(ex, cache, nodes, S)
        if eta is not None:
            ok_eta[r] = float(np.trace(S)) < float(eta)
        if bat is not None:
            low[r] = bat.charge_after(bat.charge, moving) < bat.threshold
    base = baseline if baseline is not None else simulate_plan(ex, runs=runs, seed=seed)
    success = ~collided & ok_eta & ~low
    return ReplanSummary(
        runs=runs, seed=int(seed), planner=options.planner, options=options,
        success_with=wilson(int(success.sum()), runs), success_without=base.success_rate,
        collision_with=wilson(int(collided.sum()), runs), collision_without=base.collision_rate,
        eta_with=None if eta is None else wilson(int(ok_eta.sum()), runs), eta_without=base.eta_rate,
        replans_per_run=mean_interval(replans), replans=int(replans.sum()), replans_failed=failed,
        plan_time=mean_interval(times) if times else Interval(math.nan, math.nan, math.nan),
        plan_time_max=max(times) if times else math.nan, triggers=triggers, k_sigma=ex.k_sigma)
