"""The domain and problem schemas of a numbers model (:func:`domain_schema`,
:func:`problem_schema`): the predicates and functions, the transitions (``goto_waypoint``, a tour's
visits, ``finish``, the PDDL+ processes and events, the staged belief update and chance rows), the
initial state, goal and metric, as the schema objects of :mod:`tmpgen.compiler.encoding`.  The PDDL
files (:mod:`.render`), the UP problem (:mod:`.up_problem`) and ENHSP's ground task
(:mod:`.grounding`) are built from them; the encoding is described in ``docs/encoding.md``."""

from __future__ import annotations

import math

from .encoding import (
    COV_FLUENTS, FINISH, LFT_NAMES, STAGE_FLUENTS, TRACE_CHANCE, TRACE_NAMES, Add, Assign, Atom, Cmp, CompileOptions, Del,
    DomainSchema, EdgeData, Expr, Model, Not, Num, ProblemSchema, Rate, Ref, Signature, Transition, _lft_entry, add,
    arrival_threshold, chance_names, chance_stage_name, chance_value, lft_affine_exprs, lft_effect_exprs, mul, significant,
    staged_quotient_exprs, sub, trace_effect_expr, trace_expr,
)
from ..plan import visit_action

WP, STEP = "waypoint", "step"
FROM_TO = (("?from", WP), ("?to", WP))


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
