"""Stage 4: compile a scenario + roadmap + belief tables into PDDL+ (or numeric PDDL) and a UP problem.

``compile(scenario, roadmap=..., options=CompileOptions())`` returns a :class:`Compiled` with the
domain and problem texts (rendered from ``templates/*.j2``), ``names`` (every PDDL name mapped back
to the scenario, plus what is needed to rebuild everything from an output directory) and
``problem``: a :class:`TmpgenProblem` built directly with unified-planning's API from the same
schema objects (no PDDLReader).  The encoding is described in ``docs/encoding.md``.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import json
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from importlib.resources import files
from pathlib import Path
from typing import Any

import jinja2
import unified_planning.model as upm
from unified_planning.model.fnode import FNode, FNodeContent
from unified_planning.model.operators import OperatorKind

from .encoding import (
    COV_FLUENTS, LFT_NAMES, TRACE_CHANCE, TRACE_NAMES, chance_names, chance_stage_name, chance_value, Add, Assign, Atom, Cmp, CompileOptions, Del, DomainSchema, EdgeData,
    Expr, Model, Not, Num, Op, ProblemSchema, Rate, Ref, Signature, Transition, add, battery_edge_effect,
    FINISH, STAGE_FLUENTS, arrival_threshold, portable_chance_row, significant, significant_down, _lft_entry, battery_steps, edge_data_from_belief, horizon_steps, lft_affine_exprs, lft_effect_exprs, mul,
    staged_quotient_exprs, sub, trace_effect_expr, trace_expr,
)
from ..errors import CompileError
from ..plan import visit_action
from .manifest import NAMES_FORMAT, Manifest, PlannedAt
from .params import default_params
from ..roadmap.roadmap import Roadmap
from ..scenario.scenario import Scenario

WP, STEP = "waypoint", "step"
FROM_TO = (("?from", WP), ("?to", WP))

__all__ = ["CompileOptions", "Compiled", "TmpgenProblem", "compile", "build_model", "build_up_problem",
           "domain_schema", "problem_schema", "render", "NAMES_FORMAT"]


# --------------------------------------------------------------------------- numbers model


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


def portable_model(model: Model) -> Model:
    """The numbers model with every belief, length and battery number rounded to
    :data:`PORTABLE_DIGITS` significant digits (the portable profile): the files and the UP problem
    carry the same rounded numbers; :func:`portable_belief_error` measures what it costs.  The
    bounds are rounded in the sound direction: the chance rows by
    :func:`tmpgen.encoding.portable_chance_row` (a rounded row implies the exact one on every
    covariance), the trace-mode chance bound ``trmax`` and the goal's ``eta`` down."""
    def r(v: Any) -> Any:
        return tuple(significant(x) for x in v) if isinstance(v, tuple) else significant(v)

    edges = tuple(dataclasses.replace(
        e, length=r(e.length), lft=r(e.lft), trace=r(e.trace),
        battery=None if e.battery is None else r(e.battery),
        step_data=tuple(dataclasses.replace(st, lft=r(st.lft), trace=r(st.trace)) for st in e.step_data),
        # the chance constraint, rounded in the sound direction: never weaker than the exact rows
        chance=tuple(portable_chance_row(row) for row in e.chance), chance_trace=significant_down(e.chance_trace))
        for e in model.edges)
    sigma0 = tuple((significant(a), significant(b), significant(c)) for a, b, c in model.sigma0)
    eta = None if model.eta is None else significant_down(model.eta)  # tr < eta: the goal bound, down
    visits = tuple((w, None if e is None else significant_down(e)) for w, e in model.visits)  # and each visit's
    return dataclasses.replace(model, edges=edges, sigma0=sigma0, eta=eta, visits=visits)


def portable_belief_error(compiled: "Compiled", world: Any = None) -> dict[str, float]:
    """Goal-trace error of the compiled (rounded) numbers along the shortest roadmap path, against the
    exact EKF at the planning step: ``{"trace_exact", "trace_files", "abs_error", "rel_error"}``."""
    import numpy as np

    from ..attachments.edges import apply_lft_matrix, apply_trace
    from ..belief.belief import path_belief
    from ..roadmap.roadmap import shortest_path

    world = compiled.world if world is None else world
    rm, m = compiled.roadmap, compiled.model
    nodes = shortest_path(rm, lambda e: e.length)
    names = [str(rm.nodes[i].name) for i in nodes]
    by = {(e.source, e.target): e for e in m.edges}
    S = np.asarray(m.sigma0, dtype=float)
    for a, b in zip(names, names[1:]):
        S = apply_lft_matrix(np.asarray(by[(a, b)].lft, dtype=float), S)
    exact = float(np.trace(path_belief(compiled.scenario, rm, world, nodes).covariances[-1]))
    files = float(np.trace(S)) if m.options.belief == "covariance" else float("nan")
    if m.options.belief == "trace":  # the trace mode's own map (approximate by design)
        tr = m.trace0
        for a, b in zip(names, names[1:]):
            tr = apply_trace(by[(a, b)].trace, tr)
        files = tr
    return {"trace_exact": exact, "trace_files": files, "abs_error": abs(files - exact),
            "rel_error": abs(files - exact) / exact if exact else float("nan")}


# --------------------------------------------------------------------------- schema


def _edge_fn(name: str) -> Expr:
    return Ref(name, ("?from", "?to"))


def _step_fn(name: str) -> Expr:
    return Ref(name, ("?from", "?to", "?k"))


def _staged(options: CompileOptions) -> bool:
    """``events='staged'`` (PDDL+, covariance) stages the update: see :func:`_belief_effects`."""
    return options.events == "staged"


def _belief_effects(options: CompileOptions, per_step: bool) -> list:
    """Belief effects from per-edge (or per-edge-and-step) static functions.

    Trace mode: ``tr' = (a tr + b)/(c tr + 1)``.  Covariance, numeric flavour: the six rational
    expressions of the edge's LFT (about 2 000 nodes per ground action).  ``events='staged'``:
    two stages -- these effects assign the 18 staging fluents ``N = A Sigma + B``,
    ``M = C Sigma + D`` (linear, ~230 nodes) and set ``(pending)``; the parameterless event
    ``belief_apply`` then computes ``Sigma' = N M^-1`` (grounded once), in the same instant.
    """
    fn = _step_fn if per_step else _edge_fn
    prefix = "s" if per_step else ""
    if options.belief == "trace":
        return [Assign(Ref("tr"), trace_effect_expr(lambda n: fn(prefix + n)))]
    coef = lambda blk, i, j: fn(f"{prefix}c{blk}{i + 1}{j + 1}")  # noqa: E731
    if _staged(options):
        N, M = lft_affine_exprs(coef)
        out: list = [Add(Atom("pending"))]
        for x, mat in (("n", N), ("m", M)):
            out += [Assign(Ref(f"{x}{i + 1}{k + 1}"), mat[i][k]) for i in range(3) for k in range(3)]
        return out
    exprs = lft_effect_exprs(coef)
    return [Assign(Ref(name), exprs[name]) for name, _, _ in COV_FLUENTS]


def _belief_apply() -> Transition:
    exprs = staged_quotient_exprs()
    return Transition("event", "belief_apply", (), (Atom("pending"),),
                      (Del(Atom("pending")), *(Assign(Ref(n), exprs[n]) for n, _, _ in COV_FLUENTS)))


def _trace_now(options: CompileOptions) -> Expr:
    return Ref("tr") if options.belief == "trace" else trace_expr()


def _cost_effect(model: Model) -> Assign:
    """total-cost += length.

    ENHSP crashes (NullPointerException "a.n is null") on every metric whose value depends on a
    belief fluent, also through an accumulated cost fluent increased by a trace-dependent
    expression (measured, docs/encoding.md), so the metric the files carry is the distance; the
    trace enters through the goal bound eta, and the paper's cost dist + w tr(Sigma_goal)
    (``options.trace_weight``) is evaluated by tmpgen's own planner and validator.
    """
    return Assign(Ref("total-cost"), _edge_fn("len"), "increase")


def _goto(model: Model) -> Transition:
    o = model.options
    pddl_plus = o.flavour == "pddl+"
    per_step = o.events == "per-step"
    conds: list = [Atom("robot_at", ("?from",)), Atom("edge", ("?from", "?to"))]
    if pddl_plus:
        conds += [Not(Atom("moving")), Not(Atom("finished"))]
    if model.battery is not None and pddl_plus:
        conds.append(Not(Atom("battery_down")))
    # horizon, with a sound look-ahead: need = nsteps + fewest steps from ?to to the goal, so a goto
    # after which the goal cannot be reached in time is never applicable (relaxed heuristics cannot
    # see an upper bound on the increasing steps_used; without this, tight horizons time out)
    # the battery is a step bound too (charge depends on the moving time only: Model.battery_steps);
    # a precondition reading (charge) made ENHSP's grounder run out of heap (docs/encoding.md)
    conds.append(Cmp("<=", add(Ref("steps_used"), _edge_fn("need")), Num(float(model.step_bound))))
    if not _chance_staged(model):
        conds += _chance_conds(model)
    eff: list = [Del(Atom("robot_at", ("?from",)))]
    if pddl_plus:
        eff += [Add(Atom("moving")), Add(Atom("on_edge", ("?from", "?to"))),
                Assign(Ref("togo", ("?from", "?to")), _edge_fn("nsteps"))]
        if per_step:
            eff.append(Assign(Ref("stepno", ("?from", "?to")), Num(0.0)))
    else:
        eff.append(Add(Atom("robot_at", ("?to",))))
    eff += [Assign(Ref("steps_used"), _edge_fn("nsteps"), "increase"),
            Assign(Ref("total-dist"), _edge_fn("len"), "increase"), _cost_effect(model)]
    # each row's value at the entry belief (effects read the pre-state)
    eff += [Assign(x, value) for x, value, _ in _chance_stage(model)]
    if not per_step:
        eff += _belief_effects(o, per_step=False)
    if model.battery is not None and not model.battery_process:
        eff.append(Assign(Ref("charge"), add(mul(_edge_fn("bm"), Ref("charge")), _edge_fn("bq"))))
    return Transition("action", "goto_waypoint", FROM_TO, tuple(conds), tuple(eff))


def _chance_conds(model: Model) -> list[Cmp]:
    """The collision chance constraint on the entry belief (``attachments.chance``).

    Covariance mode: per row ``r`` ``(<= (+ (* (chRs11 ?from ?to) (s11)) ... (* (chRs33 ?from ?to) (s33))) 1)``,
    a linear condition on the six fluents that implies every step's ``k``-sigma ellipse inside the
    safe space for the exact belief.  Trace mode: ``(<= (tr) (trmax ?from ?to))`` with
    ``trmax = 1 / max_r lambda_max(row r)``, which implies the rows when the trace fluent bounds the
    true trace (docs/encoding.md, "Chance constraint")."""
    if not model.chance:
        return []
    if model.options.belief == "trace":
        return [Cmp("<=", Ref("tr"), _edge_fn(TRACE_CHANCE))]
    return [Cmp("<=", chance_value([_edge_fn(c) for c in chance_names(r)]), Num(1.0))
            for r in range(1, model.chance_rows + 1)]


def _chance_staged(model: Model) -> bool:
    """The PDDL+ flavour carries the chance rows *staged*.

    ``goto_waypoint ?from ?to`` assigns each row's value at the entry covariance to a 0-ary
    fluent, ``(assign (xchR) (+ (* (chRs11 ?from ?to) (s11)) ...))`` (PDDL effects read the
    pre-state: the entry belief, not the one the same action's belief effects write), and the
    ``reached ?from ?to`` event needs ``(<= (xchR) 1)`` for every ``R`` instead of ``goto_waypoint``
    needing the row itself.  Trace mode, its one bound ``tr <= trmax``: ``(assign (xch1) (- (tr)
    (trmax ?from ?to)))`` and ``(<= (xch1) 0)`` (the same comparison: in IEEE arithmetic
    ``a - b <= 0`` iff ``a <= b``, the difference of two finite doubles rounds to 0 only when they
    are equal; VAL's lenient point tolerance compares the same difference).  Why: ENHSP's grounder does not finish grounding the unstaged task on
    the corridor (40 poses, 428 edges, 12 rows: no end of grounding in 200 s; with the staged rows
    9 s, as without any row; docs/notes/2026-12-20-pddlplus-chance.md): it grounds each row per edge
    as a distinct condition over static functions, while here every ground ``reached`` shares the
    same ``R`` ground conditions ``(<= (xchR) 1)``.

    The staged task has exactly the plans of the unstaged one (the same happenings at the same
    times, VAL's semantics and ENHSP's alike; the ``xchR`` are extra fluents nothing else reads):

    * only ``goto_waypoint`` writes ``xchR``, and no ``goto_waypoint`` starts while ``(moving)``
      holds, so between a ``goto_waypoint`` and its ``reached`` the ``xchR`` are constants: that
      goto's rows at its entry covariance;
    * unstaged-valid => staged-valid: every goto's rows held at its entry, so the added conditions
      of its ``reached`` hold throughout the edge and it fires at the same instant as in the
      unstaged task; every other happening sees the same state;
    * staged-valid => unstaged-valid: ``robot_at`` holds for no waypoint between a goto and its
      ``reached`` (the goto deletes ``?from``; only ``reached`` adds one), and the next goto needs
      ``(robot_at ?from) (not (moving))``, ``finish`` needs ``(robot_at ?w)``, and the plan ends with
      ``finish`` (the problem's goal ``(finished)``; no goto after it).  So every goto of a valid
      staged plan is followed by its ``reached``, whose conditions are that goto's rows at its
      entry: each goto was applicable in the unstaged task, and the trajectories coincide.

    A plan whose goto breaks a row is refused either way: unstaged at the goto ("unsatisfied
    precondition"), staged at the next happening (``reached`` never fires, the robot never
    arrives).  Rows an edge does not have are zero-padded (``0 <= 1``).  The numeric flavour keeps
    the rows in ``goto_waypoint`` (ENHSP solves its ground form, :mod:`tmpgen.compiler.grounding`)."""
    return model.chance and model.options.flavour == "pddl+"


def _chance_stage(model: Model) -> list[tuple[Ref, Expr, Cmp]]:
    """The staged chance rows (:func:`_chance_staged`): per row the 0-ary fluent ``xchR``, the
    value ``goto_waypoint`` assigns it and the condition ``reached`` needs; empty when not staged."""
    if not _chance_staged(model):
        return []
    out = []
    for r, row in enumerate(_chance_conds(model), start=1):
        x = Ref(chance_stage_name(r))
        if model.options.belief == "trace":  # tr <= trmax as tr - trmax <= 0
            out.append((x, sub(row.a, row.b), Cmp("<=", x, Num(0.0))))
        else:
            out.append((x, row.a, Cmp("<=", x, row.b)))
    return out


def _chance_values(model: Model, e: EdgeData) -> list[tuple[Ref, float]]:
    a = (e.source, e.target)
    if not model.chance:
        return []
    if model.options.belief == "trace":
        # inf (no wall within reach) is written as a bound no trace reaches
        return [(Ref(TRACE_CHANCE, a), e.chance_trace if math.isfinite(e.chance_trace) else _NO_BOUND)]
    out = []
    for r in range(model.chance_rows):
        row = e.chance[r] if r < len(e.chance) else (0.0,) * 6
        out += [(Ref(c, a), v) for c, v in zip(chance_names(r + 1), row)]
    return out


#: The trace-mode chance bound of an edge that no wall constrains (no finite ``trmax``).
_NO_BOUND = 1e9


def _timing(model: Model) -> list[Transition]:
    """odometry, reached (and per-step belief_update), battery_status.

    Progress is per edge: ``goto_waypoint`` sets ``(togo ?from ?to)`` to the edge's step count,
    ``odometry ?from ?to`` decreases it by 1 per Delta, ``reached ?from ?to`` fires at
    ``togo <= eps`` with ``eps = ARRIVAL_SLACK_TIME / Delta`` (:func:`arrival_threshold`): at the
    n-th tick in ENHSP's discretised time (togo ~ 0 there up to float32 error ~1e-6 << eps, ~1 one
    tick earlier) and at ``n Delta - ARRIVAL_SLACK_TIME`` in continuous time (VAL, the replay):
    an edge of ``n`` belief steps takes ``n Delta`` everywhere (within VAL's tolerance), strictly
    before the next decision point ``n Delta``.  A per-edge fluent (not one shared progress fluent)
    keeps the relaxed heuristics counting every edge's waiting time.

    Per-step events count their steps in a per-edge ``(stepno ?from ?to)`` and guard with
    ``stepno + 1 <= k``: VAL reads a point comparison with an absolute tolerance of 1e-4 in the
    lenient direction (``a < b`` iff ``a - b < 1e-4``), so the paper-style ``stepno < k`` still
    holds after ``stepno := k`` and VAL reports the event triggered twice; a 0-ary ``stepno``
    makes VAL's discrete triggering evaluate ``reached`` for every waypoint pair and read the
    undefined ``(nsteps a b)`` of non-edges (both measured with VAL, docs/validate.md).
    """
    per_step = model.options.events == "per-step"
    togo = Ref("togo", ("?from", "?to"))
    on = (Atom("edge", ("?from", "?to")), Atom("on_edge", ("?from", "?to")))  # static edge: grounds per edge only
    # staged: odometry also reads (pending), which belief_apply clears at the goto's instant -- VAL
    # starts a process only on a change of the *last* happening (here belief_apply's), so without
    # it VAL never starts odometry on any edge but the first (measured; docs/encoding.md)
    odo_pre = (*on, Not(Atom("pending"))) if _staged(model.options) else on
    out = [Transition("process", "odometry", FROM_TO, odo_pre,
                      (Rate(togo, Num(_number(model, 1.0 / model.delta)), "decrease"),))]
    if model.battery_process:
        out.append(_discharge(model))
    conds: list = [*on, Cmp("<=", togo, Num(_number(model, arrival_threshold(model.delta))))]
    if _staged(model.options):
        conds.append(Not(Atom("pending")))
    conds += [check for _, _, check in _chance_stage(model)]  # the goto's rows, staged
    stepno = Ref("stepno", ("?from", "?to"))
    if per_step:
        conds.append(Cmp(">=", stepno, _edge_fn("nsteps")))
    out.append(Transition(
        "event", "reached", FROM_TO, tuple(conds),
        (Del(Atom("moving")), Del(Atom("on_edge", ("?from", "?to"))), Add(Atom("robot_at", ("?to",))))))
    if per_step:
        kidx = Ref("kidx", ("?k",))
        # step k is due once togo <= n - k + 0.5, i.e. at tick k (continuous: (k - 0.5) Delta)
        due = add(sub(_edge_fn("nsteps"), kidx), Num(0.5))
        out.append(Transition(
            "event", "belief_update", FROM_TO + (("?k", STEP),),
            (*on, Atom("step_of", ("?from", "?to", "?k")),
             Cmp("<=", add(stepno, Num(1.0)), kidx), Cmp("<=", togo, due)),
            (Assign(stepno, kidx), *_belief_effects(model.options, per_step=True))))
    if _staged(model.options):
        out.append(_belief_apply())
    if model.battery is not None:
        out.append(Transition(
            "event", "battery_status", (),
            (Not(Atom("battery_down")), Cmp("<", Ref("charge"), Num(model.battery[1]))),
            (Add(Atom("battery_down")),)))
    return out


def _finish(model: Model) -> Transition:
    """The final action (PDDL+ flavour) ``finish ?w``: its precondition is the task's goal with the
    goal waypoint as the parameter (``(goal_at ?w)`` static, so the domain names no waypoint), its
    effect ``(finished)``, and the problem's goal is ``(finished)``.  VAL checks the goal right after
    the plan's last happening, and tmpgen's goal is reached by the ``reached`` event after the last
    ``goto_waypoint``; a final action makes the goal hold at the last happening (the paper's domain
    ends its plans with an action too).  ``goto_waypoint`` needs ``(not (finished))``."""
    goal = (Atom("goal_at", ("?w",)), Atom("robot_at", ("?w",))) + task_goal(model)[1:]
    return Transition("action", FINISH, (("?w", WP),), goal, (Add(Atom("finished")),))


def _visits(model: Model) -> list[Transition]:
    """A tour's visit actions (numeric flavour): ``visit_<name>`` per visit, applicable at the
    visit's node with the trace below the visit's eta (no bound when it has none; the covariance
    mode's trace is the sum of the diagonal fluents, as the goal's), effect ``(visited <name>)``."""
    out = []
    for w, eta in model.visits:
        conds: list = [Atom("robot_at", (w,))]
        if eta is not None:
            conds.append(Cmp("<", _trace_now(model.options), Num(float(eta))))  # portable: rounded down
        out.append(Transition("action", visit_action(w), (), tuple(conds), (Add(Atom("visited", (w,))),)))
    return out


def _discharge(model: Model) -> Transition:
    """The paper's battery process (``options.battery == 'process'``):
    ``(:process discharge :precondition (moving)
    :effect (decrease (charge) (* #t (* k (- c0 (charge))))))``, i.e.
    ``d(charge)/dt = -k (c0 - charge)``, whose solution ``charge(t) = c0 - (c0 - charge0) e^{k t}``
    is the edge form's ``bm``/``bq`` map.  Active while the robot drives (the scenario's law
    discharges while it moves; an always-active process was measured to make sat-hmrp time out,
    docs/encoding.md).  In continuous time an edge of ``n`` steps is driven for ``(n - 1/2) Delta``
    (``reached`` fires at ``togo = 1/2``), in ENHSP's discretised time for ``n Delta``.
    """
    assert model.battery_law is not None
    k, c0 = model.battery_law
    rate = mul(Num(float(k)), sub(Num(float(c0)), Ref("charge")))
    return Transition("process", "discharge", (), (Atom("moving"),), (Rate(Ref("charge"), rate, "decrease"),))


def domain_schema(model: Model) -> DomainSchema:
    o = model.options
    pddl_plus = o.flavour == "pddl+"
    per_step = o.events == "per-step"
    preds = [Signature("robot_at", (("?w", WP),)), Signature("edge", FROM_TO)]
    if pddl_plus:
        preds += [Signature("moving"), Signature("on_edge", FROM_TO), Signature("finished"),
                  Signature("goal_at", (("?w", WP),))]
        if per_step:
            preds.append(Signature("step_of", FROM_TO + (("?k", STEP),)))
        if _staged(o):
            preds.append(Signature("pending"))
    if model.battery is not None and pddl_plus:
        preds.append(Signature("battery_down"))
    if model.is_tour:
        preds.append(Signature("visited", (("?w", WP),)))
    belief = ["tr"] if o.belief == "trace" else [n for n, _, _ in COV_FLUENTS]
    fns = [Signature(n) for n in belief]
    if _staged(o):
        fns += [Signature(n) for n in STAGE_FLUENTS]
    fns += [Signature(x.name) for x, _, _ in _chance_stage(model)]
    fns += [Signature(n) for n in ("steps_used", "total-dist", "total-cost")]
    if pddl_plus:
        fns.append(Signature("togo", FROM_TO))
        if per_step:
            fns += [Signature("stepno", FROM_TO), Signature("kidx", (("?k", STEP),))]
    if model.battery is not None:
        fns.append(Signature("charge"))
    fns += [Signature(n, FROM_TO) for n in ("len", "nsteps", "need")]
    coef = TRACE_NAMES if o.belief == "trace" else LFT_NAMES
    if per_step:
        fns += [Signature("s" + n, FROM_TO + (("?k", STEP),)) for n in coef]
    else:
        fns += [Signature(n, FROM_TO) for n in coef]
    if model.battery is not None and not model.battery_process:
        fns += [Signature(n, FROM_TO) for n in ("bm", "bq")]
    if model.chance:
        if o.belief == "trace":
            fns.append(Signature(TRACE_CHANCE, FROM_TO))
        else:
            fns += [Signature(c, FROM_TO) for r in range(1, model.chance_rows + 1) for c in chance_names(r)]
    consts = _objects(model)
    trans = [_goto(model)] + _visits(model) + ([_finish(model)] + _timing(model) if pddl_plus else [])
    # :action-costs: the metric's total-cost (VAL warns "Undeclared requirement :action-costs" otherwise)
    reqs = (":typing", ":fluents") + ((":time", ":negative-preconditions") if pddl_plus else ()) + (":action-costs",)
    return DomainSchema(model.domain_name, reqs, tuple(c[0] for c in consts),
                        () if o.portable else tuple(consts), tuple(preds), tuple(fns), tuple(trans))


def _objects(model: Model) -> list[tuple[str, tuple[str, ...]]]:
    """Every object: the waypoints (and the step objects ``k1..`` in per-step mode).  Domain
    ``:constants`` by default (UP's reader and ENHSP take them), problem ``:objects`` in the
    portable profile (DiNo never declares the type of domain constants; the domain names none)."""
    out = [(WP, model.waypoints)]
    if model.options.events == "per-step":
        out.append((STEP, model.step_objects))
    return out


def _number(model: Model, x: float) -> float:
    """A number the compiler writes itself (rates, thresholds): rounded in the portable profile."""
    return significant(x) if model.options.portable else float(x)


def _edge_values(model: Model, e: EdgeData) -> list[tuple[Ref, float]]:
    o = model.options
    a = (e.source, e.target)
    vals = [(Ref("len", a), e.length), (Ref("nsteps", a), float(e.steps)), (Ref("need", a), float(model.need(e)))]
    if o.events == "per-step":
        for k, st in enumerate(e.step_data, start=1):
            ak = a + (f"k{k}",)
            if o.belief == "trace":
                vals += [(Ref("s" + n, ak), v) for n, v in zip(TRACE_NAMES, st.trace)]
            else:
                vals += [(Ref("s" + n, ak), _lft_value(st.lft, n)) for n in LFT_NAMES]
    elif o.belief == "trace":
        vals += [(Ref(n, a), v) for n, v in zip(TRACE_NAMES, e.trace)]
    else:
        vals += [(Ref(n, a), e.lft_value(n)) for n in LFT_NAMES]
    if e.battery is not None:
        vals += [(Ref("bm", a), e.battery[0]), (Ref("bq", a), e.battery[1])]
    return vals + _chance_values(model, e)


def _lft_value(lft: tuple[float, ...], name: str) -> float:
    return _lft_entry(lft, name)


def problem_schema(model: Model) -> ProblemSchema:
    """The problem's atoms, initial values, goal and metric for ``model``.  Built once per model
    (kept in the frozen model's ``__dict__``, as ``functools.cached_property`` keeps its values):
    the render, the UP problem and the ground task each ask, and at m = 400 one build is 2.6 s."""
    cached = model.__dict__.get("_problem_schema")
    if cached is None:
        cached = model.__dict__["_problem_schema"] = _problem_schema(model)
    return cached


def _problem_schema(model: Model) -> ProblemSchema:
    o = model.options
    pddl_plus = o.flavour == "pddl+"
    atoms = [Atom("robot_at", (model.start,))] + [Atom("edge", (e.source, e.target)) for e in model.edges]
    if pddl_plus:
        atoms.append(Atom("goal_at", (model.goal,)))
    if o.events == "per-step":
        atoms += [Atom("step_of", (e.source, e.target, f"k{k}")) for e in model.edges for k in range(1, e.steps + 1)]
    vals: list[tuple[Ref, float]] = []
    if o.belief == "trace":
        vals.append((Ref("tr"), model.trace0))
    else:
        vals += [(Ref(n), float(model.sigma0[i][j])) for n, i, j in COV_FLUENTS]
        if _staged(o):
            vals += [(Ref(n), 0.0) for n in STAGE_FLUENTS]
    vals += [(x, 0.0) for x, _, _ in _chance_stage(model)]
    vals += [(Ref(n), 0.0) for n in ("steps_used", "total-dist", "total-cost")]
    if pddl_plus:
        vals += [(Ref("togo", (e.source, e.target)), 0.0) for e in model.edges]
        if o.events == "per-step":
            vals += [(Ref("stepno", (e.source, e.target)), 0.0) for e in model.edges]
            vals += [(Ref("kidx", (k,)), float(i)) for i, k in enumerate(model.step_objects, start=1)]
    if model.battery is not None:
        vals.append((Ref("charge"), model.battery[0]))
    for e in model.edges:
        vals += _edge_values(model, e)
    goal = (Atom("finished"),) if pddl_plus else task_goal(model)
    metric: Ref | None = Ref("total-cost")
    if o.portable:  # DiNo takes minimize total-time only; the numeric flavour has no time: no metric
        metric = Ref("total-time") if pddl_plus else None
    return ProblemSchema(f"{model.domain_name}-problem", model.domain_name, tuple(atoms), tuple(vals),
                         goal, metric, tuple(_objects(model)) if o.portable else ())


def task_goal(model: Model) -> tuple:
    """The task's goal conditions: ``(robot_at g)``, ``(not (battery_down))`` (PDDL+ with a battery)
    and ``trace < eta``; a tour's: ``(robot_at <end>)`` (none for ``end: anywhere``), ``(visited v)``
    for every visit, and ``trace < eta`` at the end.  The numeric flavour's problem goal; in PDDL+ the precondition of the final
    action :func:`_finish` (whose ``(finished)`` is the problem's goal)."""
    o = model.options
    goal: list = [] if model.end is None else [Atom("robot_at", (model.end,))]
    goal += [Atom("visited", (w,)) for w, _ in model.visits]  # a tour: every visit done (issue 27)
    if model.battery is not None and o.flavour == "pddl+":
        goal.append(Not(Atom("battery_down")))
    if model.eta is not None:
        goal.append(Cmp("<", _trace_now(o), Num(model.eta)))
    elif not o.portable:  # the portable profile has no always-true goal (DiNo: goals on fluents only)
        # keeps the belief fluents alive: ENHSP prunes fluents no condition reads, and its AIBR
        # preprocessing then declares the problem unsolvable (measured, docs/encoding.md)
        goal.append(Cmp(">", _trace_now(o), Num(0.0)))
    return tuple(goal)


# --------------------------------------------------------------------------- rendering


def _templates() -> jinja2.Environment:
    loader = jinja2.FunctionLoader(lambda name: files("tmpgen.templates").joinpath(name).read_text(encoding="utf-8"))
    return jinja2.Environment(loader=loader, undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                              trim_blocks=True, lstrip_blocks=True, autoescape=False)


def render(domain: DomainSchema, problem: ProblemSchema, model: Model, form: str | None = None) -> tuple[str, str]:
    """The domain and problem texts of the schemas; ``form`` names a derived form in the header
    (``tmpgen.compiler.grounding``'s ground task for ENHSP), None for the lifted files."""
    env = _templates()
    header = {"delta": model.delta, "belief": model.options.belief, "flavour": model.options.flavour,
              "events": model.options.events, "horizon_steps": model.horizon_steps, "form": form}
    d = env.get_template("domain.pddl.j2").render(d=domain, info=header)
    p = env.get_template("problem.pddl.j2").render(p=problem, info=header)
    return d, p


# --------------------------------------------------------------------------- names.json


def build_names(scenario: Scenario, roadmap: Roadmap, model: Model, scenario_path: str | None) -> dict[str, Any]:
    """names.json: the :class:`~tmpgen.compiler.manifest.Manifest` of this build, as JSON.  The scenario
    path is recorded absolute; ``enhsp_params`` is what ``tmpgen solve`` runs without ``--params``
    (:func:`tmpgen.compiler.params.default_params`)."""
    from ..belief.belief import sensing_k

    p = scenario.planning
    visit_names = {w for w, _ in model.visits}
    return Manifest(
        scenario_name=str(scenario.name), scenario_path=str(Path(scenario_path).resolve()) if scenario_path else None,
        scenario_source=scenario.source,
        planning={"poses": p.poses, "delta": p.delta, "dfactor": p.dfactor, "horizon": p.horizon,
                  "eta": p.eta, "seed": p.seed, "delta_trans": p.delta_trans},
        safety={"k_sigma": float(scenario.safety.k_sigma)},
        sensing={"robust": True, "robust_k": sensing_k(scenario)} if scenario.sensor.robust else {},
        options=model.options.to_json(), domain=model.domain_name, problem=f"{model.domain_name}-problem",
        horizon_steps=model.horizon_steps, battery_steps=model.battery_steps, step_bound=model.step_bound,
        enhsp_params=" ".join(default_params(model.options.flavour, p.delta)),
        waypoints={nd.name: {"node": i, "pose": [nd.x, nd.y, nd.theta], "sees": list(nd.sees),
                             "role": "start" if i == roadmap.start else "goal" if i == roadmap.goal
                             else "visit" if nd.name in visit_names else "waypoint"}
                   for i, nd in enumerate(roadmap.nodes)},
        steps={k: i for i, k in enumerate(model.step_objects, start=1)} if model.options.events == "per-step" else {},
        landmarks={str(lm.name): [lm.x, lm.y] for lm in scenario.landmarks},
        edges={f"{e.source} {e.target}": {"length": e.length, "steps": e.steps} for e in model.edges},
        chance=None if model.k_sigma is None else {
            "k_sigma": model.k_sigma, "rows": model.chance_rows, "dropped_edges": model.chance_dropped},
        roadmap=roadmap.to_json(),
    ).to_json()


# --------------------------------------------------------------------------- unified-planning


class TmpgenProblem(upm.Problem):
    """A UP problem carrying ``tmpgen_info`` (scenario, roadmap, options, names, model), so tmpgen's
    exact planner and validator recognise it and read the numbers without re-parsing."""

    def __init__(self, name: str, tmpgen_info: dict[str, Any], environment: Any = None):
        super().__init__(name, environment)
        self.tmpgen_info = tmpgen_info

    def clone(self) -> "TmpgenProblem":
        new = super().clone()
        new.__class__ = TmpgenProblem
        new.tmpgen_info = self.tmpgen_info
        return new


class _FastPathMismatch(Exception):
    """The fast initial-state path's nodes differ from UP's own (another UP version)."""


class _UpBuilder:
    """Translate the schema objects of :mod:`tmpgen.compiler.encoding` into UP objects (in ``problem``'s
    environment).

    The initial state goes through :meth:`set_initial_values`: tens of thousands of ground static
    values ``(= (ca11 wp3 wp7) 0.123)``, 36 per edge.  UP's public path (``set_initial_value`` on
    ``fluent(obj, obj)`` and ``Real(Fraction(v))``) spends ~45 us per value on argument promotion
    and on the eager type check of every new node (a DAG walk per node, a bounded ``RealType`` per
    constant); the fast path (``fast=True``) creates the same nodes directly and costs ~6 us.  It
    uses three private parts of unified-planning 1.x -- the node registry protocol of
    ``ExpressionManager.create_node`` (``expressions`` keyed by ``FNodeContent``, ids from
    ``_next_free_id``), the ``FNode`` constructor and ``Problem._initial_value`` (the dict behind
    ``explicit_initial_values``) -- and is checked three ways: it falls back to the public path
    when those attributes are missing, :meth:`_check_fast` asserts on every build that UP's public
    constructors return the very nodes it registered and that ``initial_value`` reads them back,
    and tests/test_compiler.py compares a fast build against :func:`_build_up_problem_reference`
    (public API only) value for value, with types, in a fresh environment.
    """

    def __init__(self, ds: DomainSchema, problem: TmpgenProblem, objects: tuple = (), decimal: bool = False):
        # decimal (portable): each number is the rational of the decimal the files print (small
        # numerator and denominator, for rational-number planners), not of the binary float
        self.rational = (lambda v: Fraction(repr(float(v)))) if decimal else Fraction
        env = problem.environment
        self.env, self.em, tm = env, env.expression_manager, env.type_manager
        self.types = {t: tm.UserType(t) for t in ds.types}
        every = [*ds.constants, *objects]  # domain constants, or (portable) problem objects
        self.objects = {n: upm.Object(n, self.types[t], env) for t, names in every for n in names}
        self.fluents: dict[str, upm.Fluent] = {}
        self.problem = problem
        problem.add_objects([self.objects[n] for _, names in every for n in names])
        for sig in ds.predicates:
            self._fluent(sig, tm.BoolType(), False)
        for sig in ds.functions:
            self._fluent(sig, tm.RealType(), 0)

    def _fluent(self, sig: Signature, typ: Any, default: Any) -> None:
        f = upm.Fluent(sig.name, typ, environment=self.env, **{p[1:]: self.types[t] for p, t in sig.params})
        self.fluents[sig.name] = f
        self.problem.add_fluent(f, default_initial_value=default)

    def _arg(self, a: str, params: dict[str, Any]) -> Any:
        return params[a] if a.startswith("?") else self.objects[a]

    def ref(self, r: Ref, params: dict[str, Any]) -> Any:
        return self.fluents[r.name](*[self._arg(a, params) for a in r.args])

    def expr(self, e: Expr, params: dict[str, Any]) -> Any:
        em = self.em
        if isinstance(e, Num):
            return em.Real(self.rational(e.value))
        if isinstance(e, Ref):
            return self.ref(e, params)
        assert isinstance(e, Op)
        a, b = self.expr(e.a, params), self.expr(e.b, params)
        return {"+": em.Plus, "-": em.Minus, "*": em.Times, "/": em.Div}[e.op](a, b)

    def cond(self, c: Any, params: dict[str, Any]) -> Any:
        em = self.em
        if isinstance(c, Atom):
            return self.ref(Ref(c.pred, c.args), params)
        if isinstance(c, Not):
            return em.Not(self.cond(c.atom, params))
        ops = {"<": em.LT, "<=": em.LE, ">": em.GT, ">=": em.GE, "=": em.Equals}
        return ops[c.op](self.expr(c.a, params), self.expr(c.b, params))

    def transition(self, t: Transition) -> Any:
        kw = {p[1:]: self.types[ty] for p, ty in t.params}
        cls = {"action": upm.InstantaneousAction, "process": upm.Process, "event": upm.Event}[t.kind]
        obj = cls(t.name, _env=self.env, **kw)
        params = {p: obj.parameter(p[1:]) for p, _ in t.params}
        for c in t.conds:
            obj.add_precondition(self.cond(c, params))
        for e in t.effects:
            if isinstance(e, Rate):
                add_rate = obj.add_increase_continuous_effect if e.kind == "increase" else obj.add_decrease_continuous_effect
                add_rate(self.ref(e.target, params), self.expr(e.rate, params))
            elif isinstance(e, (Add, Del)):
                obj.add_effect(self.ref(Ref(e.atom.pred, e.atom.args), params), isinstance(e, Add))
            elif e.kind == "increase":
                obj.add_increase_effect(self.ref(e.target, params), self.expr(e.value, params))
            elif e.kind == "decrease":
                obj.add_decrease_effect(self.ref(e.target, params), self.expr(e.value, params))
            else:
                obj.add_effect(self.ref(e.target, params), self.expr(e.value, params))
        return obj

    # ------------------------------------------------------------------ initial state

    def set_initial_values(self, ps: ProblemSchema, *, fast: bool = True) -> None:
        """``ps``'s atoms (true) and values (``Real(Fraction(v))``; values equal to the fluent's
        default, 0, are left to the default as always), in schema order (a later value of the
        same fluent wins)."""
        values = [*((Ref(a.pred, a.args), True) for a in ps.init_atoms),
                  *((r, v) for r, v in ps.init_values if v != 0.0)]
        if fast and self._fast_path_available():
            was_enabled = gc.isenabled()
            gc.disable()  # ~10^5 new nodes: the cyclic GC's full passes would double the time
            try:
                self._set_fast(values)
                return
            except _FastPathMismatch as exc:  # another unified-planning: its public path, slower but right
                warnings.warn(str(exc), RuntimeWarning, stacklevel=2)
                self.problem._initial_value.clear()
            finally:
                if was_enabled:
                    gc.enable()
        for r, v in values:
            self._set_public(r, v)

    def _set_public(self, r: Ref, v: Any) -> None:
        self.problem.set_initial_value(self.ref(r, {}), True if v is True else self.em.Real(self.rational(v)))

    def _fast_path_available(self) -> bool:
        em, problem = self.em, self.problem
        return (isinstance(getattr(em, "expressions", None), dict) and isinstance(getattr(em, "_next_free_id", None), int)
                and isinstance(getattr(problem, "_initial_value", None), dict)
                and problem.explicit_initial_values is problem._initial_value)

    def _set_fast(self, values: Iterable[tuple[Ref, Any]]) -> None:
        """Each node as ``em.create_node`` makes it -- looked up in the registry by its
        ``FNodeContent``, else a new ``FNode`` with the next id -- without the eager type check (its
        type is computed and memoised by UP's type checker on first use, as for any node); one
        ``setdefault`` per node, as hashing the content (the fluent, the Fraction) dominates."""
        em, env, fluent_exp, real_constant = self.em, self.env, OperatorKind.FLUENT_EXP, OperatorKind.REAL_CONSTANT
        true = em.TRUE()
        objs = {n: em.ObjectExp(o) for n, o in self.objects.items()}.__getitem__
        # the type checks create_node and set_initial_value would do, once per fluent and argument
        # position: (fluent, is an atom) -> the object names each position takes; a value the fast
        # path cannot vouch for goes the public way
        takes: dict[tuple[str, bool], tuple[frozenset[str], ...]] = {}
        for name, f in self.fluents.items():
            sets = tuple(frozenset(n for n, o in self.objects.items() if p.type.is_compatible(o.type))
                         for p in f.signature)
            if f.type.is_bool_type():
                takes[(name, True)] = sets
            if f.type.is_real_type() and f.type.lower_bound is None and f.type.upper_bound is None:
                takes[(name, False)] = sets  # an unbounded real fluent takes every Real constant
        fluents, contains, registered = self.fluents, frozenset.__contains__, em.expressions.setdefault
        reals: dict[float, Any] = {}
        init = self.problem._initial_value
        samples: dict[bool, tuple] = {}
        for r, v in values:
            atom = v is True
            name, args = r.name, r.args
            allowed = takes.get((name, atom))
            if allowed is None or len(args) != len(allowed) or not all(map(contains, allowed, args)):
                self._set_public(r, v)  # UP's own checks (and error message)
                continue
            content = FNodeContent(fluent_exp, tuple(map(objs, args)), fluents[name])
            new = FNode(content, em._next_free_id, env)
            fe = registered(content, new)
            if fe is new:
                em._next_free_id += 1
            if atom:
                ve = true
            else:
                ve = reals.get(v)
                if ve is None:
                    content = FNodeContent(real_constant, (), self.rational(v))
                    new = FNode(content, em._next_free_id, env)
                    ve = reals[v] = registered(content, new)
                    if ve is new:
                        em._next_free_id += 1
            init[fe] = ve
            if atom not in samples:
                samples[atom] = (r, fe, v, ve)
        for sample in samples.values():
            self._check_fast(*sample)

    def _check_fast(self, r: Ref, fe: Any, v: Any, ve: Any) -> None:
        """The fast path's nodes are UP's own: the public constructors return them, their types
        check, and the problem's public accessor reads the value back (raises if UP's internals
        changed)."""
        same = self.ref(r, {}) is fe and (v is True or self.em.Real(self.rational(v)) is ve)
        if not (same and self.problem.initial_value(fe) is ve and fe.type == self.fluents[r.name].type
                and fe.type.is_compatible(ve.type)):
            raise _FastPathMismatch("tmpgen.compiler.compiler: the fast UP initial-state path does not match this "
                                    "unified-planning's public API (see _UpBuilder); using the public path")


def _build(ds: DomainSchema, ps: ProblemSchema, info: dict[str, Any], environment: Any, fast: bool) -> TmpgenProblem:
    problem = TmpgenProblem(ps.name, info, environment)
    b = _UpBuilder(ds, problem, ps.objects, decimal=bool(getattr(info.get("options"), "portable", False)))
    for t in ds.transitions:
        if t.kind == "action":
            problem.add_action(b.transition(t))
        elif t.kind == "process":
            problem.add_process(b.transition(t))
        else:
            problem.add_event(b.transition(t))
    b.set_initial_values(ps, fast=fast)
    for c in ps.goal:
        problem.add_goal(b.cond(c, {}))
    if ps.metric == Ref("total-time"):
        problem.add_quality_metric(upm.metrics.MinimizeMakespan(b.env))
    elif ps.metric is not None:
        problem.add_quality_metric(upm.metrics.MinimizeExpressionOnFinalState(b.ref(ps.metric, {}), b.env))
    return problem


def build_up_problem(ds: DomainSchema, ps: ProblemSchema, info: dict[str, Any],
                     environment: Any = None) -> TmpgenProblem:
    """The UP problem of the schemas (same fluents, transitions, initial state, goal and metric),
    in ``environment`` (default: UP's global one).  The initial state is set by
    :meth:`_UpBuilder.set_initial_values`' fast path (~8x faster than UP's ``set_initial_value``
    per value; equal to :func:`_build_up_problem_reference`'s problem, see there)."""
    return _build(ds, ps, info, environment, fast=True)


def _build_up_problem_reference(ds: DomainSchema, ps: ProblemSchema, info: dict[str, Any],
                                environment: Any = None) -> TmpgenProblem:
    """:func:`build_up_problem` with UP's public ``set_initial_value`` for every initial value
    (the straightforward, slow path): the reference the fast path is tested against."""
    return _build(ds, ps, info, environment, fast=False)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class Compiled:
    """The compiled planning task: ``domain_text`` and ``problem_text`` (the PDDL files), ``names``
    (names.json, :class:`tmpgen.compiler.manifest.Manifest` as JSON), the roadmap, scenario, options and
    numbers model it came from, and ``up_problem`` (the unified-planning problem, built lazily).
    ``domain`` and ``problem`` are the old names of ``domain_text`` and ``up_problem``, kept as
    aliases for one release."""

    domain_text: str
    problem_text: str
    names: dict[str, Any]
    roadmap: Roadmap
    scenario: Scenario
    options: CompileOptions
    model: Model = field(repr=False)

    @cached_property
    def up_problem(self) -> "TmpgenProblem":
        """The unified-planning problem, built from the same schema (no PDDLReader): UP's API, and
        UP's node registry directly for the initial state (:func:`build_up_problem`)."""
        return build_up_problem(domain_schema(self.model), problem_schema(self.model), self.tmpgen_info)

    @cached_property
    def world(self) -> Any:
        """The scenario's map as shapely geometry (:func:`tmpgen.scenario.geometry.build_world`), built once
        for every stage that asks (the pre-checks, "where the safe search stops", densify)."""
        from ..scenario.geometry import build_world

        return build_world(self.scenario.map, self.scenario.robot.radius)

    @property
    def domain(self) -> str:
        """Alias of :attr:`domain_text` (the old name)."""
        return self.domain_text

    @property
    def problem(self) -> "TmpgenProblem":
        """Alias of :attr:`up_problem` (the old name)."""
        return self.up_problem

    @property
    def manifest(self) -> Manifest:
        """``names`` as a :class:`tmpgen.compiler.manifest.Manifest`."""
        return Manifest.from_json(self.names)

    @property
    def planned_at(self) -> PlannedAt:
        """The ``k_sigma`` and ``eta`` this task was compiled at (names.json's ``safety.k_sigma``
        and ``planning.eta``; the scenario's with the build's overrides): what validate, the
        pre-checks, plot, simulate and replan check against."""
        return PlannedAt.of(self.scenario)

    @property
    def tmpgen_info(self) -> dict[str, Any]:
        """What the UP problem carries: scenario, roadmap, options, names, the numbers model and
        the PDDL texts (``domain_text``, ``problem_text``: tmpgen's solver runs ENHSP on these)."""
        return {"scenario": self.scenario, "roadmap": self.roadmap, "options": self.options, "names": self.names,
                "model": self.model, "domain_text": self.domain_text, "problem_text": self.problem_text}

    def files(self) -> dict[str, str]:
        return {
            "domain.pddl": self.domain_text,
            "problem.pddl": self.problem_text,
            "names.json": json.dumps(self.names, indent=1, sort_keys=True) + "\n",
            "roadmap.json": json.dumps(self.roadmap.to_json(), indent=1, sort_keys=True) + "\n",
        }

    def write(self, directory: str | Path) -> list[Path]:
        """Write domain.pddl, problem.pddl, names.json and roadmap.json atomically."""
        from ..fileio import write_outputs

        return write_outputs(directory, self.files())

    @classmethod
    def from_dir(cls, directory: str | Path) -> "Compiled":
        """Reload a build directory from names.json (scenario path, options, roadmap inline) and
        recompile; refuses a directory whose domain/problem files differ from the recompiled ones."""
        d = Path(directory)
        manifest = Manifest.load(d, error=CompileError)
        scenario = manifest.scenario(error=CompileError)
        roadmap = manifest.build_roadmap(d, error=CompileError)  # names.json's, equal to roadmap.json
        path = str(manifest.scenario_file(error=CompileError))
        out = compile(scenario, roadmap=roadmap, options=manifest.compile_options(),
                      scenario_path=path)
        from ..errors import InputFileError
        from ..fileio import read_text
        from ..limits import PDDL_BYTES

        for fname, text in (("domain.pddl", out.domain), ("problem.pddl", out.problem_text)):
            f = d / fname
            if not f.exists():
                continue
            try:
                same = read_text(f, PDDL_BYTES, "PDDL file") == text
            except InputFileError as exc:
                raise CompileError(f"{f}: {exc}") from None
            if not same:
                raise CompileError(f"{f}: differs from the {fname} recompiled from names.json and {path} "
                                   f"({_why_different(Path(path), manifest.source or d, f)})")
        return out


def _why_different(scenario: Path, names: Path, pddl: Path) -> str:
    """Which side changed since the build, as far as modification times tell."""
    try:
        built, scen, mine = names.stat().st_mtime, scenario.stat().st_mtime, pddl.stat().st_mtime
    except OSError:
        return "edited, or built by another tmpgen version"
    if scen > built:
        return f"{scenario.name} was modified after this build: rebuild it"
    if mine > built + 1.0:  # the set is written within a second
        return f"{pddl.name} was edited after the build"
    return "edited, or built by another tmpgen version"


def compile(scenario: Scenario, *, roadmap: Roadmap | None = None, options: CompileOptions = CompileOptions(),
            world: Any = None, scenario_path: str | None = None, beliefs: dict | None = None) -> Compiled:
    """Compile ``scenario`` (roadmap sampled when not given) with ``options``.

    ``beliefs``: the belief layer's ``{(source, target): EdgeBelief}``; computed with
    ``tmpgen.belief.belief.edge_beliefs`` when not given.  ``scenario_path`` is recorded in names.json so
    ``Compiled.from_dir`` can rebuild everything.
    """
    from ..arguments import check_type

    check_type("compile", "scenario", scenario, Scenario, "a Scenario (tmpgen.load_scenario)")
    check_type("compile", "roadmap", roadmap, Roadmap, "a Roadmap", optional=True)
    check_type("compile", "options", options, CompileOptions, "a CompileOptions")
    check_type("compile", "scenario_path", scenario_path, (str, Path), "a path", optional=True)
    check_type("compile", "beliefs", beliefs, dict, "a dict of EdgeBelief by (source, target)", optional=True)
    if world is None:
        from ..scenario.geometry import build_world

        world = build_world(scenario.map, scenario.robot.radius)
    if roadmap is None:
        from ..roadmap.sampling import sample_roadmap

        roadmap = sample_roadmap(scenario, world)
    elif roadmap.scenario == scenario.name:  # another scenario's roadmap: build_model refuses it
        from ..scenario.geometry import check_roadmap

        check_roadmap(world, roadmap, scenario)
    if beliefs is None:
        from ..belief.belief import edge_beliefs

        beliefs = edge_beliefs(scenario, roadmap, world, scenario.planning.delta_trans)
    chance = None
    if options.chance:
        from ..belief.chance import roadmap_chance

        chance = roadmap_chance(scenario, roadmap, world, beliefs, k_sigma=scenario.safety.k_sigma)
    model = build_model(scenario, roadmap, beliefs, options, chance)
    if options.portable:
        model = portable_model(model)
    domain, problem = render(domain_schema(model), problem_schema(model), model)
    names = build_names(scenario, roadmap, model, scenario_path)
    out = Compiled(domain, problem, names, roadmap, scenario, options, model)
    out.__dict__["world"] = world  # the geometry it was compiled on: Compiled.world without a rebuild
    return out
