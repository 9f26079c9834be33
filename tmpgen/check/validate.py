"""Stage 6: validate a plan of a compiled tmpgen task, in PDDL+ and in the continuous model.

:func:`validate` combines two checks into one :class:`Verdict`:

1. **PDDL replay** (:mod:`tmpgen.check.replay`): the plan on the compiled unified-planning problem in
   continuous time, with VAL's semantics (the goal checked at the plan's last happening: a PDDL+
   plan ends with the final action ``finish``, whose precondition is the task's goal).
2. **Continuous model** (the scenario itself, independent of the encoding's ``Delta``):

   * the path: the plan's ``goto_waypoint`` edges, mapped back to roadmap nodes via names.json;
     it must start at the start, chain, and end at the goal;
   * one motion and measurement model, the planner's: the exact EKF of the attachments with a
     measurement at the end of every planning step of ``delta_trans = Delta * dFactor`` metres
     (:func:`tmpgen.belief.belief.path_belief`); its trace at the goal against eta, and the difference
     between the PDDL's final trace fluent and it (``pddl_minus_ekf``).  Between measurements the
     belief is the prediction (:meth:`~tmpgen.attachments.edges.EdgeBelief.checkpoints`), so the
     ellipses are checked every ``step`` metres (default 0.05) on the same model: no check is
     looser than the planner's own belief;
   * the nominal path and the ``k``-sigma position ellipse at every checkpoint inside the safe
     space (free space shrunk by the robot radius), with shapely; the ellipse of the 2x2 position
     block ``P`` is ``{x : (x - mu)^T P^-1 (x - mu) <= k^2}``, semi-axes ``k sqrt(lambda_i)`` along
     the eigenvectors of ``P``, drawn as a 32-gon (inscribed: the polygon lies inside the true
     ellipse, the radial error is ``1 - cos(pi / 32)`` = 0.5 %);
   * the timeline: edge ``i`` of ``n_i`` belief steps starts at its plan time and is driven for
     ``n_i Delta`` (the encoding's time model, which the scenario's speed meets:
     ``length / dFactor <= n_i Delta``); an edge starting before the previous one ends is a flaw;
     waiting between edges is allowed (as in VAL);
   * the battery: ``charge(t) = c0 - (c0 - charge) e^{k t}`` over the moving time (exact solution
     of ``d(charge)/dt = -k (c0 - charge)``, :meth:`Battery.charge_after`), constant while waiting;
     the charge only falls, so its minimum is at the goal and the crossing time of the threshold
     is :meth:`Battery.time_to_threshold`;
   * the horizon ``T``: a budget of driving time, ``sum n_i Delta <= T``, i.e. at most
     ``floor(T / Delta)`` belief steps -- exactly the PDDL's ``steps_used`` bound, so VAL, the
     replay and this check state the same task (waits do not count).

3. **Execution** (``execute``, on by default): a plan valid in both is executed ``runs`` times in
   the simulated world of :mod:`tmpgen.check.execution` (true motion noise, real measurements, the EKF
   in the loop; seeded), and its executed rates are held to what the verdict promises
   (:class:`tmpgen.check.execution.ExecutionCheck`): arrival within eta in at least ``promise`` of the
   runs, and collisions within the chance constraint's Boole bound per run.  A plan that breaks
   either is **FRAGILE**.

``ok`` is true when the PDDL replay is valid, the continuous model has no flaw and (when it ran)
the execution kept the promise; ``flawed`` marks plans that are valid in PDDL but flawed in the
continuous model, ``fragile`` plans valid in both whose execution breaks the promise;
:func:`verdict_label` names the four outcomes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from ..compiler.encoding import horizon_steps
from ..attachments.chance import DEFAULT_SPACING  # the chance constraint holds at this spacing
from ..arguments import EXECUTE_RUNS, EXECUTE_SEED, PROMISE
from ..errors import CompileError, ValidationError
from ..scenario.geometry import ellipse_polygon
from ..plan import GOTO, Plan, plan_path
from ..timing import Progress, silent
from .replay import ReplayResult, replay
from .tour import end_node, visit_checks

if TYPE_CHECKING:
    from ..compiler.compiler import Compiled

__all__ = ["Verdict", "validate", "GOTO", "verdict_label", "VERDICT_HEADS"]

#: The plan action that drives an edge (``goto_waypoint ?from ?to``).
#: Time tolerance of the timeline checks (VAL's ``-t``).
TIME_TOL = 1e-3


#: What each verdict label means, as ``tmpgen validate`` prints it after the label.
VERDICT_HEADS = {
    "VALID": "",
    "FRAGILE": " (valid in PDDL and in the continuous model, its execution breaks the plan's promise)",
    "FLAWED": " (valid in PDDL, not in the continuous model)",
    "INVALID": "",
}


def verdict_label(ok: bool, flawed: bool = False, fragile: bool = False) -> str:
    """The one name of a verdict: ``VALID``, ``FRAGILE`` (valid in the model, its simulated
    execution breaks the promise), ``FLAWED`` (valid in PDDL, not in the continuous model) or
    ``INVALID`` (the PDDL replay fails); what validate, solve's summary and bench print."""
    return "VALID" if ok else "FRAGILE" if fragile else "FLAWED" if flawed else "INVALID"


@dataclass(frozen=True)
class Verdict:
    """The combined verdict: ``ok``, the reasons against it, and the numbers behind them.

    ``numbers`` keys (absent when not applicable): ``pddl_trace``, ``ekf_trace`` (exact EKF of
    the planning model at the goal), ``eta``, ``pddl_minus_ekf``, ``path_length``, ``arrival_time``, ``horizon``, ``pddl_end_time``,
    ``sigma_margin_min`` (smallest ``(clearance - radius) / sqrt(lambda_max)`` along the path, a
    lower bound of the ``k`` the ellipses tolerate), ``ellipse_violations``, ``poses_checked``,
    ``battery_min``, ``battery_threshold``, ``battery_pddl``, ``k_sigma``, ``step`` (checkpoint spacing).
    ``execution`` is the execution check (:class:`tmpgen.check.execution.ExecutionCheck`; None when it
    did not run: ``execute=False``, or the plan failed an earlier check), ``fragile`` whether it
    broke the promise.
    """

    ok: bool
    pddl_valid: bool
    flawed: bool
    reasons: tuple[str, ...]
    numbers: Mapping[str, float] = field(default_factory=dict)
    #: the reasons (a subset of ``reasons``) from checks beyond what the PDDL states: the k-sigma
    #: position ellipses inside the safe space and the nominal path's clearance (docs/validate.md)
    beyond_pddl: tuple[str, ...] = ()
    path: tuple[str, ...] = ()
    replay: ReplayResult | None = field(default=None, repr=False, compare=False)
    fragile: bool = False
    execution: Any = field(default=None, compare=False)

    @property
    def label(self) -> str:
        """``VALID``, ``FRAGILE``, ``FLAWED`` or ``INVALID`` (:func:`verdict_label`)."""
        return verdict_label(self.ok, self.flawed, self.fragile)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "verdict": self.label,
            "pddl_valid": self.pddl_valid,
            "flawed": self.flawed,
            "fragile": self.fragile,
            "execution": None if self.execution is None else self.execution.to_json(),
            "reasons": list(self.reasons),
            "beyond_pddl": list(self.beyond_pddl),
            "numbers": {k: self.numbers[k] for k in sorted(self.numbers)},
            "path": list(self.path),
            "pddl": None if self.replay is None else {
                "valid": self.replay.valid,
                "failure": None if self.replay.failure is None else str(self.replay.failure),
                "value": self.replay.value,
                "end_time": self.replay.end_time,
                "events": len(self.replay.events_fired()),
            },
        }

    def summary(self) -> str:
        head = self.label + VERDICT_HEADS[self.label]
        lines = [f"{head}: path {' -> '.join(self.path) if self.path else '(none)'}"]
        lines += [f"  - {r}" for r in self.reasons]
        for k in sorted(self.numbers):
            v = self.numbers[k]
            lines.append(f"  {k} = {v:.6g}" if isinstance(v, float) else f"  {k} = {v}")
        if self.execution is not None:
            lines += [f"  {line}" for line in self.execution.text().splitlines()]
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Inputs


def _load(compiled_or_dir: "Compiled | str | Path") -> "Compiled":
    if isinstance(compiled_or_dir, (str, Path)):
        from ..compiler.compiler import Compiled

        d = Path(compiled_or_dir)
        if not d.is_dir():
            raise ValidationError(f"{d}: not a build directory")
        try:
            return Compiled.from_dir(d)
        except CompileError as exc:
            raise ValidationError(f"{d}: cannot rebuild the compiled task: {exc}") from exc
    for attr in ("problem", "names", "scenario", "roadmap", "options"):
        if not hasattr(compiled_or_dir, attr):
            raise ValidationError(f"validate: expected a Compiled or a build directory, got "
                                  f"{type(compiled_or_dir).__name__} (no .{attr})")
    return compiled_or_dir


def _path(compiled: Any, plan: Plan) -> tuple[list[int], list[str], list[float], str | None,
                                             tuple[tuple[str, int], ...]]:
    """Roadmap node indices, names and start times of the plan's path, why it breaks (if so), and
    a tour's visit steps (name, path index):
    :func:`tmpgen.plan.plan_path` (unknown actions, waypoints or arities raise
    :class:`ValidationError`: such a plan is not a plan of this task)."""
    pp = plan_path(plan, compiled.roadmap, source="plan", error=ValidationError)
    return list(pp.nodes), list(pp.names), list(pp.times), pp.broken, pp.visits


# --------------------------------------------------------------------------------------------
# The continuous model


def _checkpoints(compiled: Any, world: Any, coarse: Any, step: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """Poses and covariances at the start and every ``step`` metres along the path, in the
    planning model (:meth:`tmpgen.attachments.edges.EdgeBelief.checkpoints`: measurements only
    at the ends of the planning steps, the prediction in between)."""
    from ..belief.belief import belief_model

    rm = compiled.roadmap
    noise = belief_model(compiled.scenario, world).noise
    poses = [np.asarray(rm.nodes[coarse.nodes[0]].pose, dtype=float)[None]]
    covs = [np.asarray(coarse.covariances[0], dtype=float)[None]]
    at = 1  # coarse.step_covariances: Sigma0, then after every step (the robust rule's, where it is on)
    for eb, S in zip(coarse.edges, coarse.covariances):
        p, c = eb.checkpoints(S, step, noise, after_steps=coarse.step_covariances[at:at + eb.n_steps])
        at += eb.n_steps
        poses.append(p)
        covs.append(c)
    return np.concatenate(poses), list(np.concatenate(covs))


def _geometry(world: Any, poses: np.ndarray, covs: Sequence[np.ndarray], k: float,
              rm: Any, nodes: Sequence[int]) -> tuple[dict[str, float], list[str]]:
    reasons: list[str] = []
    for a, b in zip(nodes, nodes[1:]):
        if not world.segment_free(rm.nodes[a].xy, rm.nodes[b].xy):
            reasons.append(f"edge {rm.nodes[a].name} -> {rm.nodes[b].name}: the nominal path leaves the safe space")
    polys = [ellipse_polygon(p[:2], C[:2, :2], k) for p, C in zip(poses, covs)]
    inside = shapely.covers(world.safe, np.array(polys, dtype=object))
    bad = np.flatnonzero(~inside)
    pts = shapely.points(poses[:, :2])
    clear = shapely.distance(world.free.boundary, pts) - world.radius
    lam_max = np.array([max(float(np.linalg.eigvalsh(C[:2, :2])[-1]), 1e-300) for C in covs])
    margin = clear / np.sqrt(lam_max)
    if bad.size:
        i = int(bad[0])
        reasons.append(
            f"{k:g}-sigma position ellipse leaves the safe space at {bad.size} of {len(polys)} poses, first at "
            f"({poses[i, 0]:.3f}, {poses[i, 1]:.3f}) (pose {i}, sqrt(lambda_max) {math.sqrt(lam_max[i]):.4f} m, "
            f"clearance {clear[i]:.4f} m)")
    return {"ellipse_violations": float(bad.size), "poses_checked": float(len(polys)),
            "sigma_margin_min": float(np.min(margin)), "collision_bound": collision_bound(margin)}, reasons


@dataclass(frozen=True, kw_only=True)
class MarginProfile:
    """The validator's margins along a path, one entry per checkpoint (every ``step`` metres):
    ``xy`` the mean position, ``clearance`` ``c_j`` (the mean's distance to the unsafe set: walls
    minus the robot's radius; 0 where the mean itself is unsafe), ``sigma`` ``sqrt(lambda_max(P_j))``
    of the position block, ``margin`` ``c_j / sigma_j``.  Every ``k`` up to ``margin.min()`` keeps
    the path's ``k``-sigma ellipses in the safe space (the ellipse lies in the disc of radius
    ``k sigma_j``); the checkpoint where it is smallest is the path's bottleneck."""

    xy: np.ndarray
    clearance: np.ndarray
    sigma: np.ndarray
    margin: np.ndarray

    @property
    def worst(self) -> int:
        """The index of the bottleneck checkpoint (smallest margin; the first of equals)."""
        return int(np.argmin(self.margin))


def margin_profile(scenario: Any, roadmap: Any, world: Any, nodes: Sequence[int],
                   step: float = DEFAULT_SPACING) -> MarginProfile:
    """The :class:`MarginProfile` of the path ``nodes`` (node indices) at the validator's
    checkpoints every ``step`` metres (the exact EKF of the planning model)."""
    from ..belief.belief import path_belief

    coarse = path_belief(scenario, roadmap, world, nodes)
    poses, covs = _checkpoints(_PathOnly(roadmap, scenario), world, coarse, step)
    pts = shapely.points(poses[:, :2])
    clear = np.where(shapely.contains(world.safe, pts), shapely.distance(world.free.boundary, pts) - world.radius, 0.0)
    sigma = np.sqrt([max(float(np.linalg.eigvalsh(C[:2, :2])[-1]), 1e-300) for C in covs])
    return MarginProfile(xy=np.asarray(poses[:, :2], dtype=float), clearance=np.asarray(clear, dtype=float),
                         sigma=sigma, margin=clear / sigma)


def sigma_margin(scenario: Any, roadmap: Any, world: Any, nodes: Sequence[int], step: float = DEFAULT_SPACING) -> float:
    """The smallest ``c_j / sqrt(lambda_max(P_j))`` along the path ``nodes`` (node indices) at the
    validator's checkpoints every ``step`` metres (:func:`margin_profile`): every ``k`` up to it
    keeps the path's ``k``-sigma ellipses in the safe space."""
    return float(np.min(margin_profile(scenario, roadmap, world, nodes, step).margin))


@dataclass(frozen=True)
class _PathOnly:
    """What :func:`_checkpoints` reads of a compiled task, for a bare scenario and roadmap."""

    roadmap: Any
    scenario: Any


def collision_bound(margin: np.ndarray) -> float:
    """The path-level collision bound of a plan (docs/validate.md, "Path-level risk"): with
    ``margin_j = c_j / sqrt(lambda_max(P_j))`` at checkpoint ``j`` (``c_j`` the mean's distance to
    the unsafe set), ``P(collision at j) <= P(|x - mu| >= c_j) <= P(chi^2_2 >= margin_j^2) =
    exp(-margin_j^2 / 2)`` (``P <= lambda_max I``), and by Boole over the checkpoints
    ``P(any) <= sum_j exp(-margin_j^2 / 2)`` (a mean in collision counts 1); at most 1."""
    m = np.maximum(np.asarray(margin, dtype=float), 0.0)
    return float(min(1.0, float(np.sum(np.exp(-0.5 * m * m)))))


def _timeline(compiled: Any, nodes: Sequence[int], times: Sequence[float], timed: bool) -> tuple[dict, list[str]]:
    """Edge intervals (``n Delta`` per edge of ``n`` steps); battery by its exact law over the
    moving time; the horizon as a driving-time budget of ``floor(T / Delta)`` steps."""
    sc = compiled.scenario
    rm = compiled.roadmap
    steps_of = {(e.source, e.target): e.steps for e in compiled.model.edges}
    names = [str(nd.name) for nd in rm.nodes]
    delta = float(sc.planning.delta)
    bat = sc.battery
    reasons: list[str] = []
    charge = None if bat is None else float(bat.charge)
    t_end = moving = 0.0
    steps = 0
    crossed: float | None = None
    for i, (a, b) in enumerate(zip(nodes, nodes[1:])):
        n = steps_of.get((names[a], names[b]))
        if n is None:  # a roadmap edge the compiled task left out (the chance constraint's drop)
            reasons.append(f"edge {names[a]} -> {names[b]} is not in the compiled task (the chance constraint left "
                           "it out: no belief meets its rows)")
            n = max(1, math.ceil(rm.edge(a, b).length / sc.planning.delta_trans - 1e-9))
        dur = n * delta
        start = float(times[i]) if timed else t_end
        if start < t_end - TIME_TOL:
            reasons.append(f"edge {names[a]} -> {names[b]} starts at t={start:.4f}, before the previous edge "
                           f"ends at t={t_end:.4f} ({steps_of[(names[nodes[i - 1]], names[a])]} steps of Delta)")
        start = max(start, t_end)
        if bat is not None and charge is not None:
            if crossed is None and charge >= bat.threshold:
                ttt = bat.time_to_threshold(charge)
                if ttt < dur:
                    crossed = start + ttt
            charge = bat.charge_after(charge, dur)
        t_end = start + dur
        moving += dur
        steps += n
    h_steps = horizon_steps(float(sc.planning.horizon), delta)
    nums: dict[str, float] = {"arrival_time": t_end, "moving_time": moving, "horizon": float(sc.planning.horizon),
                              "steps": float(steps), "horizon_steps": float(h_steps)}
    if steps > h_steps:
        reasons.append(f"the plan drives {steps} belief steps ({moving:g} time units), more than the horizon's "
                       f"{h_steps} steps (T={sc.planning.horizon:g}, Delta={delta:g})")
    if bat is not None and charge is not None:
        nums.update(battery_min=charge, battery_threshold=float(bat.threshold))
        if charge < bat.threshold:
            when = f" at t={crossed:.4f}" if crossed is not None else ""
            reasons.append(f"battery falls below its threshold {bat.threshold:g}{when} (charge {charge:.4f} "
                           "at the goal, exact discharge law)")
    return nums, reasons


def _pddl_trace(compiled: Any, res: ReplayResult) -> float | None:
    try:
        if compiled.options.belief == "trace":
            return float(res.state("tr"))
        return float(res.state("s11") + res.state("s22") + res.state("s33"))
    except (KeyError, TypeError):
        return None


# --------------------------------------------------------------------------------------------
# Entry point


def validate(compiled_or_dir: "Compiled | str | Path", plan: Plan, *, k_sigma: float | None = None,
             step: float = DEFAULT_SPACING,
             tolerance: float = 0.001, cascade: str = "val", execute: bool = True, runs: int = EXECUTE_RUNS,
             seed: int = EXECUTE_SEED, promise: float = PROMISE, progress: Progress | None = None) -> Verdict:
    """Validate ``plan`` on a compiled task (a ``Compiled`` or its build directory).

    ``k_sigma`` (> 0) sizes the position ellipses (default: the one the task was planned at,
    ``compiled.planned_at``: the scenario's ``safety.k_sigma`` or the build's ``--k-sigma``, the
    confidence the compiler's chance constraint uses, 3 unless they say); the goal bound is the
    task's ``eta`` (``planned_at`` too); ``step`` (> 0,
    metres) is the spacing of the ellipse checks along the path (the belief model is the planner's,
    whatever ``step``),
    ``tolerance`` and ``cascade`` go to :func:`tmpgen.check.replay.replay`.  ``execute``: a plan valid
    in PDDL and in the continuous model is then executed ``runs`` times (seed ``seed``) in
    :mod:`tmpgen.check.execution`'s world and is FRAGILE (``ok`` False, ``fragile`` True) when its
    executed eta rate's 95 % upper bound is below ``promise`` or its collision rate's lower bound
    above the chance constraint's bound per run (:func:`_execution`; the defaults are the CLI's:
    200 runs, seed 0, promise 0.95; the check's wall time is ``execution.seconds``).  ``progress``:
    called with ``"validating"`` and ``"executing N runs"`` as they start (:data:`tmpgen.timing.Progress`;
    default: nothing is said).  Raises
    :class:`ValidationError` when the plan cannot be read as a path of this task at all (unknown
    waypoint, broken chain, non-roadmap edge); every other problem is a reason in the verdict.
    """
    from ..arguments import check_positive, check_promise, check_runs, check_seed, check_type, given
    from ..errors import ArgumentError

    check_type("validate", "plan", plan, Plan, "a Plan (tmpgen.Plan.parse, or a SolveResult's .plan)")
    check_positive("validate", "k_sigma", k_sigma, optional=True)
    check_positive("validate", "step", step, unit=" of metres")
    check_positive("validate", "tolerance", tolerance)
    check_type("validate", "execute", execute, bool, "True or False")
    if execute:
        check_runs(runs)
        check_seed(seed)
        check_promise(promise)
    if progress is not None and not callable(progress):
        raise ArgumentError(f"validate: progress: expected a function of the stage's name or None, got {given(progress)}")
    note = progress or silent
    note("validating")
    compiled = _load(compiled_or_dir)
    sc = compiled.scenario
    planned = compiled.planned_at
    k_sigma = planned.k(k_sigma)
    timed = compiled.options.flavour == "pddl+"
    if plan.timed != timed:
        plan = Plan(plan.steps, timed=timed)
    nodes, names, times, broken, made = _path(compiled, plan)
    reasons: list[str] = []

    # 1. the PDDL replay, with VAL's semantics (goal at the last happening)
    res = replay(compiled.problem, plan, tolerance=tolerance, cascade=cascade)
    if not res.valid:
        reasons.append(f"PDDL: {res.failure}")
    reasons += [f"PDDL: {w}" for w in res.warnings[:5]]  # an undefined read is an error in tmpgen's own files
    numbers: dict[str, float] = {"k_sigma": float(k_sigma), "step": float(step), "pddl_end_time": res.end_time}

    # 2. the continuous model
    continuous: list[str] = [] if broken is None else [f"path: {broken}"]
    end = end_node(sc, compiled.roadmap)
    if end is not None and nodes[-1] != end:
        what = "the goal" if sc.end == "goal" else f"the end ({sc.end})"
        continuous.append(f"path ends at {names[-1]!r}, not at {what} {compiled.roadmap.nodes[end].name!r}")
    from ..belief.belief import path_belief
    from ..scenario.geometry import build_world

    world = build_world(sc.map, sc.robot.radius)
    coarse = path_belief(sc, compiled.roadmap, world, nodes)
    if sc.is_tour:  # each visit made at its pose, below its own eta (issue 27)
        for vc in visit_checks(sc, compiled.roadmap, nodes, made, coarse.traces):
            if vc.trace is not None:
                numbers[f"visit_trace_{vc.name}"] = vc.trace
            if vc.problem is not None:
                continuous.append(vc.problem)
    poses, covs = _checkpoints(compiled, world, coarse, step)
    ekf_tr = coarse.goal_trace
    numbers.update(ekf_trace=ekf_tr, path_length=float(coarse.length), measurements_dropped=float(coarse.dropped))
    pddl_tr = _pddl_trace(compiled, res)
    if pddl_tr is not None:
        numbers.update(pddl_trace=pddl_tr, pddl_minus_ekf=pddl_tr - ekf_tr)
    eta = planned.eta
    if eta is not None:
        numbers["eta"] = float(eta)
        if not ekf_tr < eta:
            continuous.append(f"trace at the goal {ekf_tr:.6g} >= eta {eta:g} (exact EKF of the planning model, "
                              f"a measurement every {sc.planning.delta_trans:g} m)")
    geo, geo_reasons = _geometry(world, poses, covs, k_sigma, compiled.roadmap, nodes)
    risk = sc.safety.risk
    if risk is not None:
        numbers["risk"] = float(risk)
        if not geo["collision_bound"] <= risk:
            geo_reasons.append(f"path-level collision bound {geo['collision_bound']:.3g} > safety.risk {risk:g} "
                               f"(Boole over {int(geo['poses_checked'])} checkpoints of the {k_sigma:g}-sigma plan; "
                               "a larger safety.k_sigma keeps the ellipses further from the walls)")
    numbers.update(geo)
    continuous += geo_reasons
    tl, tl_reasons = _timeline(compiled, nodes, times, timed)
    numbers.update(tl)
    continuous += tl_reasons
    if sc.battery is not None:
        try:
            numbers["battery_pddl"] = float(res.state("charge"))
        except KeyError:
            pass
    reasons += continuous
    ok = res.valid and not res.warnings and not continuous
    check = None
    if ok and execute:
        note(f"executing {runs} runs")
        check = _execution(compiled, plan, k_sigma, runs=runs, seed=seed, promise=promise)
    fragile = check is not None and check.fragile
    if check is not None:
        reasons += [f"execution: {r}" for r in check.reasons]
    return Verdict(ok=ok and not fragile, pddl_valid=res.valid, flawed=res.valid and bool(continuous),
                   reasons=tuple(reasons), numbers=numbers, path=tuple(names), replay=res,
                   beyond_pddl=tuple(geo_reasons), fragile=fragile, execution=check)


def _execution(compiled: Any, plan: Plan, k_sigma: float, *, runs: int, seed: int, promise: float) -> Any:
    """The execution check of a plan valid in the model: :func:`tmpgen.check.execution.check_execution`
    on the plan at the planning step, its ellipses at ``k_sigma`` (the one the verdict checked)."""
    import dataclasses
    import time

    from .planned import compiled_report
    from .execution import check_execution, execution_from_report

    t0 = time.perf_counter()
    execution = execution_from_report(compiled_report(compiled, plan), k_sigma=k_sigma)
    check = check_execution(execution, runs=runs, seed=seed, promise=promise)
    return dataclasses.replace(check, seconds=time.perf_counter() - t0)
