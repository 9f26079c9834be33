"""The execution check: a solved plan executed in a simulated world, many times (Monte Carlo).

The validator's last check (a plan valid in the model is FRAGILE when its executions break its
promise, :func:`check_execution`) and ``tmpgen simulate``'s engine (its figure is
:mod:`tmpgen.report.simulation`).  :func:`load_execution` reads a build-and-solve directory
(:func:`tmpgen.check.planned.load_report`: names.json,
roadmap, plan.pddl) and discretises the plan's path at the execution step (default the planning
step ``Delta * dFactor``, the model the plan was made with); :func:`simulate_plan` runs it.

The simulated world, per run (all runs at once, :func:`tmpgen.attachments.simulate.simulate`):

* the true start is drawn from the start belief N(mu0, Sigma0);
* **controller** -- a step-wise go-to-pose (deadbeat) law on the *estimate*: at step k the robot
  commands the odometry control (rot1, trans, rot2) that would take its EKF estimate exactly to the
  plan's nominal pose after step k (turn toward it, drive the distance, turn to its heading;
  :func:`tmpgen.attachments.simulate.control_to_many`).  The plan's waypoints are the nominal poses
  at the edge ends, so the robot follows the waypoints through the same intermediate poses the
  planner's belief tables were computed at;
* the commanded control is executed with noise e ~ N(0, M(u)) (the scenario's odometry model,
  ``robot.noise``), so the true pose follows f(x, u + e);
* the sensor returns z = h(x_true, lm) + v, v ~ N(0, Q), for every landmark visible from the *true*
  pose (the scenario's range, field of view and line of sight through the map's walls);
* the EKF predicts with the commanded control and updates on those readings.

Measured per run: collision of the true robot disc with the map (the disc sweeps exactly the
segment between consecutive true positions -- the odometry model turns in place and drives
straight -- so a run collides iff a segment is not covered by the safe space ``free`` eroded by the
radius), the EKF trace at arrival against eta, the final position error, NEES, the battery at
arrival (its exact law over the moving time ``sum |trans| / dFactor``).  :func:`summarise` turns
them into rates with Wilson intervals and means with normal intervals (:mod:`tmpgen.stats`) and
tests the collision rate against the chance constraint's promise (see :class:`ChanceTest`).

Reproducible: runs are simulated in chunks of :data:`CHUNK` runs, chunk ``c`` with the generator
``numpy.random.default_rng([seed, c])``, so the result depends on (seed, runs) only -- not on the
progress bar, nor on which worker (``tmpgen sweep`` on Dask) ran which chunk.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from ..arguments import EXECUTE_RUNS, EXECUTE_SEED, PROMISE
from ..arguments import MAX_RUNS as _MAX_RUNS
from ..errors import TmpgenError
from ..stats import Interval, binom_sf, chi2_quantile, mean_interval, wilson

if TYPE_CHECKING:
    from ..attachments.models import BeliefModel
    from .planned import PlanReport

__all__ = ["SimulationError", "Execution", "ChunkResult", "ChanceTest", "SimulationSummary", "CHUNK",
           "load_execution", "execution_from_report", "run_chunk", "simulate_plan", "summarise",
           "chance_bound", "ExecutionCheck", "check_execution", "execution_check",
           "execution_brief", "EXECUTE_RUNS", "EXECUTE_SEED", "PROMISE"]

#: Runs per chunk (the unit of the random streams, of the progress bar and of Dask tasks).
CHUNK = 250
#: The largest batch one summary holds (one home: :data:`tmpgen.arguments.MAX_RUNS`).
MAX_RUNS = _MAX_RUNS
#: Sampled true trajectories kept for the figure: the first runs ...
KEEP_TRAJECTORIES = 60
#: ... and besides them up to this many collided runs, so that rare collisions are seen.
KEEP_COLLIDED = 30


class SimulationError(TmpgenError, ValueError):
    """A plan cannot be simulated (bad directory, bad option value)."""


@dataclass(frozen=True, eq=False)
class Execution:
    """The plan as the robot executes it: nominal poses at the execution step and the planned belief.

    ``nominal`` (K+1, 3): the start and the nominal pose after each step (the controller's
    targets); ``controls`` (K, 3) the nominal controls; ``planned`` (K+1, 3, 3) the planner's exact
    EKF covariance along the path (maximum-likelihood observations); ``edge_of_step`` (K,) the
    index of the path edge each step belongs to; ``k_sigma`` the ellipse size the plan is checked
    with (the task's, ``report.k_sigma``, unless overridden); ``ellipses_inside`` (K+1,) whether
    each planned ``k_sigma`` ellipse lies in the safe space.
    """

    report: "PlanReport"
    model: "BeliefModel"
    step: float
    nominal: np.ndarray
    controls: np.ndarray
    planned: np.ndarray
    edge_of_step: np.ndarray
    k_sigma: float
    ellipses_inside: np.ndarray
    #: a tour's visits with an eta (issue 27): (name, step index into ``nominal`` where the plan
    #: makes it, its eta), in the plan's order
    visits: tuple[tuple[str, int, float], ...] = ()

    @property
    def n_steps(self) -> int:
        return len(self.controls)

    @property
    def eta(self) -> float | None:
        """The goal bound the task was planned at (``report.planned_at``; None: none)."""
        return self.report.planned_at.eta


def _check_positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise SimulationError(f"simulate: {name} must be a finite number > 0, got {value!r}")
    return float(value)


def execution_from_report(report: "PlanReport", *, step: float | None = None, k_sigma: float | None = None,
                          Sigma0: np.ndarray | None = None) -> Execution:
    """The execution of ``report``'s path at ``step`` metres (default: the planning step), its
    ellipses at ``k_sigma`` (default: the task's, ``report.planned_at``)."""
    from ..belief.belief import belief_model, path_belief
    from ..scenario.geometry import ellipse_polygon

    sc = report.scenario
    k = _check_positive("k_sigma", report.planned_at.k(k_sigma))
    d = sc.planning.delta_trans if step is None else _check_positive("step", step)
    pb = path_belief(sc, report.roadmap, report.world, report.nodes, d, Sigma0=Sigma0)
    steps = [st for eb in pb.edges for st in eb.steps]
    nominal = np.array([report.roadmap.nodes[report.nodes[0]].pose] + [st.pose_after for st in steps], dtype=float)
    planned = np.asarray(pb.step_covariances, dtype=float)
    polys = [ellipse_polygon(p[:2], C[:2, :2], k) for p, C in zip(nominal, planned)]
    node_step = np.concatenate([[0], np.cumsum([len(eb.steps) for eb in pb.edges])]).astype(int)
    inside = np.asarray(shapely.covers(report.world.safe, np.array(polys, dtype=object)), dtype=bool)
    return Execution(
        report=report, model=belief_model(sc, report.world), step=d, nominal=nominal,
        controls=np.array([st.u for st in steps], dtype=float).reshape(-1, 3), planned=planned,
        edge_of_step=np.repeat(np.arange(len(pb.edges)), [len(eb.steps) for eb in pb.edges]),
        k_sigma=k, ellipses_inside=inside, visits=_visit_steps(report, node_step))


def _visit_steps(report: "PlanReport", node_step: np.ndarray) -> tuple[tuple[str, int, float], ...]:
    """A tour's visits with an eta as (name, execution step, eta): where the plan's ``visit_<name>``
    step is made (:attr:`tmpgen.plan.PlanPath.visits`, the first one per visit)."""
    from ..plan import plan_path

    sc = report.scenario
    if not sc.is_tour:
        return ()
    eta = {v.name.lower(): sc.visit_eta(v) for v in sc.visits}
    out: list[tuple[str, int, float]] = []
    seen = set()
    for name, j in plan_path(report.plan, report.roadmap, error=SimulationError).visits:
        e = eta.get(name.lower())
        if e is None or name.lower() in seen:
            continue
        seen.add(name.lower())
        out.append((name, int(node_step[j]), float(e)))
    return tuple(out)


def load_execution(directory: str | Path, *, step: float | None = None, k_sigma: float | None = None,
                   plan_path: str | Path | None = None) -> Execution:
    """Read a solved build directory (names.json, roadmap, plan.pddl) into an :class:`Execution`
    (``k_sigma``: default the one the task was planned at, names.json's ``safety.k_sigma``)."""
    from .planned import ReportError, load_report

    try:
        report = load_report(directory, plan_path=plan_path)
    except ReportError as exc:
        raise SimulationError(str(exc)) from None
    return execution_from_report(report, step=step, k_sigma=k_sigma)


# --------------------------------------------------------------------------------------------
# Running


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """Per-run measurements of one chunk (arrays over its runs) and per-step sums.

    ``collided`` whether the true disc left the free space; ``first_collision`` the step index of
    the first colliding segment (-1: none); ``step_collisions`` (K+1,) how many runs have their true
    position outside the safe space after each step (0 = the start); ``final_trace`` tr(Sigma) of
    the EKF at arrival; ``final_error`` |true position - goal| [m]; ``estimate_error`` |true -
    estimate| at arrival [m]; ``nees_final`` and ``nees_mean`` (over the run's steps); ``nees_sum``
    (K+1,) the per-step NEES summed over the chunk's runs; ``moving_time`` sum |trans| / dFactor;
    ``battery`` the charge at arrival (NaN without a battery); ``trajectories`` the true (x, y) of
    the runs ``shown`` (indices into the chunk, :func:`shown_runs`: for the figure).
    """

    runs: int
    collided: np.ndarray
    first_collision: np.ndarray
    step_collisions: np.ndarray
    final_trace: np.ndarray
    final_error: np.ndarray
    estimate_error: np.ndarray
    nees_final: np.ndarray
    nees_mean: np.ndarray
    nees_sum: np.ndarray
    moving_time: np.ndarray
    battery: np.ndarray
    trajectories: np.ndarray
    shown: np.ndarray
    #: (runs, visits): tr(Sigma) of the EKF where each of ``Execution.visits`` is made
    visit_traces: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


def shown_runs(collided: np.ndarray) -> np.ndarray:
    """Indices of the runs the figure shows, in order: the first :data:`KEEP_TRAJECTORIES` and up
    to :data:`KEEP_COLLIDED` collided runs after them."""
    collided = np.asarray(collided, dtype=bool)
    extra = np.flatnonzero(collided[KEEP_TRAJECTORIES:])[:KEEP_COLLIDED] + KEEP_TRAJECTORIES
    return np.concatenate([np.arange(min(len(collided), KEEP_TRAJECTORIES)), extra]).astype(np.intp)


def _collisions(world: Any, true_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first colliding segment per run or -1, (R, K+1) positions outside the safe space)."""
    R, n, _ = true_xy.shape
    outside = ~np.asarray(shapely.covers(world.safe, shapely.points(true_xy.reshape(-1, 2))), dtype=bool).reshape(R, n)
    seg = np.stack([true_xy[:, :-1], true_xy[:, 1:]], axis=2).reshape(-1, 2, 2)
    moved = np.any(seg[:, 0] != seg[:, 1], axis=1)
    bad = np.zeros(len(seg), dtype=bool)
    if np.any(moved):
        bad[moved] = ~np.asarray(shapely.covers(world.safe, shapely.linestrings(seg[moved])), dtype=bool)
    bad = bad.reshape(R, n - 1) | outside[:, 1:] | outside[:, :1]
    first = np.where(bad.any(axis=1), np.argmax(bad, axis=1), -1)
    return first, outside


def run_chunk(execution: Execution, seed: int, index: int, runs: int, *, Sigma0: np.ndarray | None = None,
              mu0: Sequence[float] | None = None) -> ChunkResult:
    """Simulate ``runs`` executions with the generator ``default_rng([seed, index])``."""
    from ..attachments.simulate import simulate

    ex = execution
    sc = ex.report.scenario
    S0 = np.asarray(sc.belief.Sigma0 if Sigma0 is None else Sigma0, dtype=float)
    m0 = ex.nominal[0] if mu0 is None else np.asarray(mu0, dtype=float)
    rng = np.random.default_rng([int(seed), int(index)])
    res = simulate(ex.model, ex.controls, m0, S0, rng, runs, targets=ex.nominal[1:])
    first, outside = _collisions(ex.report.world, res.true_poses[:, :, :2])
    nees = res.nees()
    goal = np.asarray(ex.report.roadmap.nodes[ex.report.nodes[-1]].xy, dtype=float)
    moving = np.abs(res.controls[:, :, 1]).sum(axis=1) / float(sc.planning.dfactor)
    bat = sc.battery
    shown = shown_runs(first >= 0)
    battery = np.full(runs, math.nan) if bat is None else np.array([bat.charge_after(bat.charge, t) for t in moving])
    return ChunkResult(
        runs=runs, collided=first >= 0, first_collision=first, step_collisions=outside.sum(axis=0),
        final_trace=np.trace(res.covariances[:, -1], axis1=1, axis2=2),
        final_error=np.hypot(*(res.true_poses[:, -1, :2] - goal).T),
        estimate_error=np.hypot(*(res.true_poses[:, -1, :2] - res.estimates[:, -1, :2]).T),
        nees_final=nees[:, -1], nees_mean=nees[:, 1:].mean(axis=1) if nees.shape[1] > 1 else nees[:, 0],
        nees_sum=nees.sum(axis=0), moving_time=moving, battery=battery,
        trajectories=res.true_poses[shown, :, :2].copy(), shown=shown,
        visit_traces=np.stack([np.trace(res.covariances[:, k], axis1=1, axis2=2) for _, k, _ in ex.visits], axis=1)
        if ex.visits else np.zeros((runs, 0)))


def chunk_sizes(runs: int) -> list[int]:
    """Runs per chunk: :data:`CHUNK` each, the last one the rest (at most :data:`MAX_RUNS` runs:
    the summary keeps ~100 bytes per run)."""
    if not (isinstance(runs, (int, np.integer)) and 1 <= runs <= MAX_RUNS):
        raise SimulationError(f"simulate: runs must be an integer in [1, {MAX_RUNS}], got {runs!r}")
    return [min(CHUNK, runs - c) for c in range(0, runs, CHUNK)]


def simulate_plan(execution: Execution, *, runs: int = 1000, seed: int = 0,
                  progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
                  client: Any = None) -> "SimulationSummary":
    """Run ``runs`` executions chunk by chunk and summarise them.

    Serially by default; with a ``dask.distributed.Client`` (:func:`tmpgen.scale.cluster.dask_client`)
    every chunk is a Dask task (the execution scattered once to every worker).  Either way chunk c
    draws from ``default_rng([seed, c])``, so the summary is the same.  ``progress`` wraps the
    iterable of chunks (e.g. a click progress bar; serial runs only)."""
    sizes = chunk_sizes(runs)
    todo: Iterable[tuple[int, int]] = list(enumerate(sizes))
    if client is not None:
        ex = client.scatter(execution, broadcast=True)
        chunks = client.gather([client.submit(run_chunk, ex, seed, i, n, pure=False) for i, n in todo])
    else:
        if progress is not None:
            todo = progress(todo)
        chunks = [run_chunk(execution, seed, i, n) for i, n in todo]
    return summarise(execution, chunks, seed=seed)


# --------------------------------------------------------------------------------------------
# Summary


def chance_bound(k_sigma: float) -> float:
    """Per-pose collision probability a ``k``-sigma ellipse inside the safe space promises.

    If the true position is N(mu, P) and the ellipse {x : (x - mu)^T P^-1 (x - mu) <= k^2} lies in
    the safe space, the robot can only collide when its Mahalanobis distance exceeds k, and for a
    2-D Gaussian d^2 ~ chi2(2): P(d^2 > k^2) = exp(-k^2 / 2) (0.0111 at k = 3).
    """
    return math.exp(-0.5 * k_sigma * k_sigma)


@dataclass(frozen=True)
class ChanceTest:
    """The measured collisions against the chance constraint's promise.

    Per pose: at every step whose planned ``k_sigma`` ellipse lies in the safe space the plan
    promises P(true position outside the safe space) <= ``bound`` = exp(-k^2/2).  H0: every such
    step meets the bound; the test is one-sided and binomial at each step, p_k = P(X >= c_k) for
    X ~ Binomial(runs, bound) and c_k the runs outside at step k, with Bonferroni over the
    ``steps_tested`` steps: H0 is rejected at level ``alpha`` when min p_k < alpha / steps_tested.
    ``consistent`` = not rejected.  ``worst_step`` and ``worst_rate`` locate the highest per-pose
    rate (Wilson interval ``worst_interval``).  Per run, Boole's inequality bounds the probability
    of any collision by ``run_bound`` = min(1, steps * bound): a weak bound, reported beside the
    measured run-level rate.
    """

    k_sigma: float
    bound: float
    steps_tested: int
    worst_step: int
    worst_rate: Interval
    p_value: float
    alpha: float
    consistent: bool
    run_bound: float

    def to_json(self) -> dict[str, Any]:
        return {"k_sigma": self.k_sigma, "bound": self.bound, "steps_tested": self.steps_tested,
                "worst_step": self.worst_step, "worst_rate": self.worst_rate.to_json(), "p_value": self.p_value,
                "alpha": self.alpha, "consistent": self.consistent, "run_bound": self.run_bound}


def chance_test(step_collisions: np.ndarray, runs: int, inside: np.ndarray, k_sigma: float,
                alpha: float = 0.05) -> ChanceTest:
    """:class:`ChanceTest` of the per-step counts of runs outside the safe space."""
    bound = chance_bound(k_sigma)
    steps = np.flatnonzero(inside)
    if len(steps) == 0:
        return ChanceTest(k_sigma, bound, 0, -1, Interval(math.nan, math.nan, math.nan), math.nan, alpha, False, 1.0)
    counts = np.asarray(step_collisions)[steps]
    j = int(np.argmax(counts))
    p = binom_sf(int(counts[j]), runs, bound)
    return ChanceTest(k_sigma=k_sigma, bound=bound, steps_tested=len(steps), worst_step=int(steps[j]),
                      worst_rate=wilson(int(counts[j]), runs), p_value=p, alpha=alpha,
                      consistent=bool(p * len(steps) >= alpha), run_bound=min(1.0, len(steps) * bound))


@dataclass(frozen=True)
class SimulationSummary:
    """What :func:`simulate_plan` reports (keyword-built; 95 % intervals, Wilson for rates).

    ``eta_rate`` is None without eta; ``battery``/``battery_low`` are None without a battery.
    ``eta`` and ``planned_k_sigma`` are what the task was planned at; ``chance.k_sigma`` the
    ellipse size tested (the planned one unless the caller gave another).
    NEES: ``nees_mean`` over every run and step; ``nees_final`` at arrival; ``nees_band`` the 95 %
    band of a per-step mean over the runs of a consistent filter, chi2(3 N) / N; ``nees_steps_inside``
    the fraction of steps whose mean NEES is inside it.
    """

    directory: str
    runs: int
    seed: int
    step: float
    steps: int
    controller: str
    collision_rate: Interval
    eta: float | None
    eta_rate: Interval | None
    success_rate: Interval
    final_error: Interval
    final_error_p95: float
    estimate_error: Interval
    final_trace: Interval
    planned_trace: float
    nees_mean: Interval
    nees_final: Interval
    nees_band: tuple[float, float]
    nees_steps_inside: float
    battery: Interval | None
    battery_low: Interval | None
    chance: ChanceTest
    per_step_nees: tuple[float, ...] = field(repr=False)
    trajectories: np.ndarray = field(repr=False, compare=False, default_factory=lambda: np.zeros((0, 0, 2)))
    shown_collision: np.ndarray = field(repr=False, compare=False, default_factory=lambda: np.zeros(0, dtype=np.intp))
    planned_k_sigma: float | None = None
    #: a tour's visits with an eta: (name, eta, share of runs with tr(Sigma) < eta there)
    visit_rates: tuple[tuple[str, float, Interval], ...] = ()

    @property
    def k_note(self) -> str:
        """Whose ``k_sigma`` the chance test used: the task's, or a given one beside the task's."""
        k, planned = self.chance.k_sigma, self.planned_k_sigma
        if planned is None:
            return ""
        return " as planned" if k == planned else f" given, planned at {planned:g}"

    @property
    def collided_shown(self) -> np.ndarray:
        """Per trajectory shown: did the run collide (``shown_collision`` is its first colliding
        segment, -1 for none)?"""
        return np.asarray(self.shown_collision) >= 0

    def to_json(self) -> dict[str, Any]:
        iv = lambda v: None if v is None else v.to_json()  # noqa: E731
        return {
            "directory": self.directory, "runs": self.runs, "seed": self.seed, "step": self.step,
            "steps": self.steps, "controller": self.controller, "collision_rate": iv(self.collision_rate),
            "eta": self.eta, "eta_rate": iv(self.eta_rate), "success_rate": iv(self.success_rate),
            "final_error": iv(self.final_error), "final_error_p95": self.final_error_p95,
            "estimate_error": iv(self.estimate_error), "final_trace": iv(self.final_trace),
            "planned_trace": self.planned_trace, "nees_mean": iv(self.nees_mean), "nees_final": iv(self.nees_final),
            "nees_band": list(self.nees_band), "nees_steps_inside": self.nees_steps_inside,
            "battery": iv(self.battery), "battery_low": iv(self.battery_low), "chance": self.chance.to_json(),
            "per_step_nees": list(self.per_step_nees), "k_sigma": self.chance.k_sigma,
            "planned_k_sigma": self.planned_k_sigma, "visit_rates": visit_rates_json(self.visit_rates),
        }

    def row(self) -> dict[str, Any]:
        """Flat measured figures (the columns ``tmpgen sweep`` writes)."""
        out: dict[str, Any] = {"runs": self.runs}
        for name, v in (("collision_rate", self.collision_rate), ("eta_rate", self.eta_rate),
                        ("success_rate", self.success_rate), ("final_error", self.final_error),
                        ("final_trace", self.final_trace), ("nees_mean", self.nees_mean),
                        ("battery", self.battery)):
            for part in ("value", "lo", "hi"):
                out[f"{name}{'' if part == 'value' else '_' + part}"] = None if v is None else getattr(v, part)
        out.update(planned_trace=self.planned_trace, nees_steps_inside=self.nees_steps_inside,
                   chance_bound=self.chance.bound, chance_worst_rate=self.chance.worst_rate.value,
                   chance_p_value=self.chance.p_value, chance_consistent=self.chance.consistent)
        return out

    def text(self) -> str:
        """A human summary (what ``tmpgen simulate`` prints)."""
        c = self.chance
        lines = [
            f"{self.runs} runs (seed {self.seed}) of {self.directory}: {self.steps} steps of {self.step:g} m, "
            f"controller: {self.controller}",
            f"  collision rate (true disc vs map) {self.collision_rate}",
            f"  per-pose chance constraint ({c.k_sigma:g}-sigma{self.k_note}, promise <= {c.bound:.4g} at {c.steps_tested} steps): "
            f"worst step {c.worst_step} at {c.worst_rate}; one-sided binomial p = {c.p_value:.3g}, Bonferroni "
            f"x{c.steps_tested} = {min(1.0, c.p_value * c.steps_tested):.3g} vs alpha {c.alpha:g}: "
            f"{'consistent' if c.consistent else 'REJECTED'}; "
            f"Boole bound per run {c.run_bound:.3g}",
        ]
        if self.eta is not None and self.eta_rate is not None:
            lines.append(f"  arrived with tr(Sigma) < eta {self.eta:g}: {self.eta_rate}")
        for name, eta, rate in self.visit_rates:
            lines.append(f"  visit {name}: tr(Sigma) < its eta {eta:g} in {rate}")
        lines += [
            f"  success (no collision{', within eta' if self.eta is not None else ''}"
            f"{', battery ok' if self.battery is not None else ''}): {self.success_rate}",
            f"  final position error [m] {self.final_error} (p95 {self.final_error_p95:.4g}); "
            f"estimate error {self.estimate_error}",
            f"  tr(Sigma) at arrival {self.final_trace} (planned {self.planned_trace:.4g})",
            f"  NEES mean {self.nees_mean}, at arrival {self.nees_final}; consistent filter: 3, per-step "
            f"band [{self.nees_band[0]:.3f}, {self.nees_band[1]:.3f}], {100 * self.nees_steps_inside:.0f} % of steps inside",
        ]
        if self.battery is not None and self.battery_low is not None:
            lines.append(f"  battery at arrival {self.battery}; below threshold {self.battery_low}")
        return "\n".join(lines)


CONTROLLER = "step-wise go-to-pose on the EKF estimate (deadbeat: command the odometry that takes the estimate to the next nominal pose)"


def summarise(execution: Execution, chunks: Sequence[ChunkResult], *, seed: int) -> SimulationSummary:
    """Combine chunk results into a :class:`SimulationSummary`."""
    if not chunks:
        raise SimulationError("simulate: no runs to summarise")
    cat = lambda name: np.concatenate([getattr(c, name) for c in chunks])  # noqa: E731
    n = sum(c.runs for c in chunks)
    sc = execution.report.scenario
    collided = cat("collided")
    final_trace = cat("final_trace")
    eta = execution.eta
    ok = ~collided
    eta_rate = None
    if eta is not None:
        within = final_trace < eta
        eta_rate = wilson(int(within.sum()), n)
        ok &= within
    visit_rates = []
    if execution.visits:
        vt = np.concatenate([c.visit_traces for c in chunks])
        for k, (name, _, veta) in enumerate(execution.visits):
            inside_eta = vt[:, k] < veta
            visit_rates.append((name, veta, wilson(int(inside_eta.sum()), n)))
            ok &= inside_eta
    battery = battery_low = None
    if sc.battery is not None:
        charge = cat("battery")
        low = charge < sc.battery.threshold
        battery, battery_low = mean_interval(charge), wilson(int(low.sum()), n)
        ok &= ~low
    step_coll = np.sum([c.step_collisions for c in chunks], axis=0)
    per_step = np.sum([c.nees_sum for c in chunks], axis=0) / n
    band = (chi2_quantile(3 * n, 0.025) / n, chi2_quantile(3 * n, 0.975) / n)
    inner = per_step[1:] if len(per_step) > 1 else per_step
    err = cat("final_error")
    shown_first = np.concatenate([c.first_collision[c.shown] for c in chunks])
    keep = shown_runs(shown_first >= 0)  # of the chunks' shown runs: the first runs and collided ones
    return SimulationSummary(
        directory=str(execution.report.directory), runs=n, seed=int(seed), step=execution.step,
        steps=execution.n_steps, controller=CONTROLLER, collision_rate=wilson(int(collided.sum()), n), eta=eta,
        eta_rate=eta_rate, success_rate=wilson(int(ok.sum()), n), final_error=mean_interval(err),
        final_error_p95=float(np.percentile(err, 95)), estimate_error=mean_interval(cat("estimate_error")),
        final_trace=mean_interval(final_trace), planned_trace=float(np.trace(execution.planned[-1])),
        nees_mean=mean_interval(cat("nees_mean")), nees_final=mean_interval(cat("nees_final")), nees_band=band,
        nees_steps_inside=float(np.mean((inner >= band[0]) & (inner <= band[1]))), battery=battery,
        battery_low=battery_low,
        chance=chance_test(step_coll, n, execution.ellipses_inside, execution.k_sigma),
        per_step_nees=tuple(float(v) for v in per_step),
        trajectories=np.concatenate([c.trajectories for c in chunks])[keep], shown_collision=shown_first[keep],
        planned_k_sigma=execution.report.k_sigma, visit_rates=tuple(visit_rates),
    )


def visit_rates_json(rates: Sequence[tuple[str, float, Interval]]) -> list[dict[str, Any]]:
    return [{"visit": name, "eta": eta, "rate": rate.to_json()} for name, eta, rate in rates]


# --------------------------------------------------------------------------------------------
# The execution check (tmpgen solve / validate): does the executed plan keep the plan's promise?


@dataclass(frozen=True)
class ExecutionCheck:
    """The plan executed ``runs`` times (:func:`simulate_plan`) against what a VALID plan promises.

    Two promises, each tested by its 95 % Wilson interval (so that a few hundred runs decide
    only where the evidence is clear):

    * **eta**: arrival with ``tr(Sigma) < eta`` in at least ``promise`` of the runs; broken when
      the executed ``eta_rate``'s upper bound is below ``promise``;
    * **collisions**: the chance constraint keeps the ``k``-sigma ellipse of every planned pose in
      the safe space, so each pose collides with probability at most :func:`chance_bound` ``(k)``
      and a run, by Boole's inequality over the ``steps`` poses tested, at most
      ``collision_bound`` = ``ChanceTest.run_bound`` (what ``tmpgen simulate`` prints as the
      "Boole bound per run"); broken when the ``collision_rate``'s lower bound exceeds it.

    ``reasons`` says which promise broke (empty: kept); ``verdict`` is ``"VALID"`` or
    ``"FRAGILE"``.  ``planned_trace`` is the planner's EKF trace at the goal, ``executed_trace`` the
    executed mean (normal 95 % interval); ``seconds`` the check's time.
    """

    runs: int
    seed: int
    promise: float
    eta: float | None
    eta_rate: Interval | None
    collision_rate: Interval
    collision_bound: float
    k_sigma: float
    steps: int
    planned_trace: float
    executed_trace: Interval
    reasons: tuple[str, ...]
    seconds: float = 0.0
    #: a tour's visit-wise eta rates (:attr:`SimulationSummary.visit_rates`), each one a promise too
    visit_rates: tuple[tuple[str, float, Interval], ...] = ()

    @property
    def fragile(self) -> bool:
        return bool(self.reasons)

    @property
    def verdict(self) -> str:
        return "FRAGILE" if self.fragile else "VALID"

    def to_json(self) -> dict[str, Any]:
        return {"runs": self.runs, "seed": self.seed, "promise": self.promise, "eta": self.eta,
                "eta_rate": None if self.eta_rate is None else self.eta_rate.to_json(),
                "collision_rate": self.collision_rate.to_json(), "collision_bound": self.collision_bound,
                "k_sigma": self.k_sigma, "steps": self.steps, "planned_trace": self.planned_trace,
                "executed_trace": self.executed_trace.to_json(), "reasons": list(self.reasons),
                "verdict": self.verdict, "seconds": round(self.seconds, 3),
                **({"visit_rates": visit_rates_json(self.visit_rates)} if self.visit_rates else {})}

    def brief(self) -> str:
        """The executed numbers beside the promised ones, one phrase (:func:`execution_brief`)."""
        return execution_brief(self.to_json())

    def text(self) -> str:
        """The check as ``tmpgen validate`` prints it (two lines)."""
        eta = ("" if self.eta_rate is None or self.eta is None else
               f"arrived with tr(Sigma) < eta {self.eta:g}: {self.eta_rate} (promise >= {self.promise:g}); ")
        return (f"execution ({self.runs} runs, seed {self.seed}, {self.seconds:.2f} s): {self.verdict}\n"
                f"  {eta}collision rate {self.collision_rate} (Boole bound per run {self.collision_bound:.3g}: "
                f"{self.steps} poses x {chance_bound(self.k_sigma):.3g} at {self.k_sigma:g}-sigma); "
                f"tr(Sigma) at arrival {self.executed_trace} (planned {self.planned_trace:.4g})")


def execution_brief(ex: Mapping[str, Any]) -> str:
    """An execution check's JSON (``result.json``'s ``execution``) as one phrase, what ``tmpgen
    solve``'s summary line prints: the executed rates (95 % intervals) beside the promised ones,
    the executed and planned traces at arrival."""
    iv = lambda d: f"{d['value']:.3g} [{d['lo']:.3g}, {d['hi']:.3g}]"  # noqa: E731
    eta = "" if ex.get("eta_rate") is None else f"within eta {iv(ex['eta_rate'])} (promise >= {ex['promise']:g}), "
    visits = ex.get("visit_rates") or []
    if visits:
        worst = min(visits, key=lambda v: v["rate"]["value"])
        eta += f"visits within their eta: worst {worst['visit']} {iv(worst['rate'])}, "
    return (f"executed x{ex['runs']}: {eta}collisions {iv(ex['collision_rate'])} "
            f"(bound <= {ex['collision_bound']:.3g}), tr {ex['executed_trace']['value']:.3g} "
            f"(planned {ex['planned_trace']:.3g})")


def execution_check(summary: SimulationSummary, *, promise: float = PROMISE, seconds: float = 0.0) -> ExecutionCheck:
    """The :class:`ExecutionCheck` of a simulation summary: the one rule of FRAGILE."""
    from ..arguments import check_promise

    check_promise(promise)
    c = summary.chance
    reasons = []
    if summary.eta is not None and summary.eta_rate is not None and summary.eta_rate.hi < promise:
        reasons.append(f"the robot arrives with tr(Sigma) < eta {summary.eta:g} in {summary.eta_rate} of "
                       f"{summary.runs} executed runs, below the promised {promise:g} (mean tr(Sigma) at arrival "
                       f"{summary.final_trace.value:.4g}, planned {summary.planned_trace:.4g})")
    for name, veta, rate in summary.visit_rates:
        if rate.hi < promise:
            reasons.append(f"visit {name}: the robot is there with tr(Sigma) < its eta {veta:g} in {rate} of "
                           f"{summary.runs} executed runs, below the promised {promise:g}")
    if summary.collision_rate.lo > c.run_bound:
        reasons.append(f"the robot collides in {summary.collision_rate} of {summary.runs} executed runs, above the "
                       f"chance constraint's bound per run {c.run_bound:.3g} ({c.steps_tested} poses x "
                       f"{c.bound:.3g} at {c.k_sigma:g}-sigma)")
    return ExecutionCheck(runs=summary.runs, seed=summary.seed, promise=float(promise), eta=summary.eta,
                          eta_rate=summary.eta_rate, collision_rate=summary.collision_rate,
                          collision_bound=c.run_bound, k_sigma=c.k_sigma, steps=c.steps_tested,
                          planned_trace=summary.planned_trace, executed_trace=summary.final_trace,
                          reasons=tuple(reasons), seconds=seconds, visit_rates=summary.visit_rates)


def check_execution(execution: Execution, *, runs: int = EXECUTE_RUNS, seed: int = EXECUTE_SEED,
                    promise: float = PROMISE) -> ExecutionCheck:
    """Execute the plan ``runs`` times (:func:`simulate_plan`, serially, seeded) and judge it
    (:func:`execution_check`)."""
    import time

    from ..arguments import check_promise, check_runs, check_seed

    check_runs(runs)
    check_seed(seed)
    check_promise(promise)
    t0 = time.perf_counter()
    summary = simulate_plan(execution, runs=runs, seed=seed)
    return execution_check(summary, promise=promise, seconds=time.perf_counter() - t0)
