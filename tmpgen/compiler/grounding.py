"""Stage 4b: the ground, staged form of a numeric-flavour task that tmpgen hands to ENHSP.

The files ``tmpgen build`` writes keep the paper's lifted ``goto_waypoint ?from ?to`` with its
per-edge numbers as static functions: that is the model any planner can read.  ENHSP grounds such
an action slowly (its grounder substitutes every static function for every parameter combination
and keeps the copies: on the corridor 0.9 s at 586 edges, 17 s at 3 116, 8 GB of garbage; measured
in docs/results.md), and with the full covariance map inlined a ground action is ~2 000 expression
nodes.  So :func:`enhsp_task` compiles the same numbers model into an equivalent task, the way
unified-planning's grounding compilers do, with a map back:

* one parameterless action per roadmap edge, ``goto__<from>__<to>``, with every static function
  folded into a number (``(edge a b)`` is dropped: it is true for exactly these actions);
* covariance mode: the edge's belief map ``Sigma' = (A Sigma + B)(C Sigma + D)^-1`` in two stages.
  The ground ``goto`` copies the edge's 36 numbers ``A .. D`` into staging fluents ``xca11 ..
  xcd33`` and sets ``(pending)``; the one parameterless action ``belief_apply`` computes the map
  from them (:func:`tmpgen.compiler.encoding.lft_effect_exprs`, ~2 000 nodes, grounded once) and clears
  ``(pending)``.  (Inlining the numbers into ``N = A Sigma + B``, ``M = C Sigma + D`` in every
  ``goto`` instead made ENHSP's parse slower: 1.5 MB of domain against 1.1 MB.)  Every ``goto``
  and the goal need ``(not (pending))``, so each plan is ``goto, belief_apply, goto, ...`` and the
  pair has exactly the effect of the lifted ``goto_waypoint`` (tests/test_grounding.py evaluates
  both on every edge);
* trace mode: the small trace map stays in the ground ``goto`` (no stage);
* the collision chance constraint (``Model.chance_rows`` rows ``<g_r, Sigma> <= 1`` on the edge's
  *entry* covariance, ``attachments.chance``) is staged too, in covariance mode: the ground
  ``goto`` assigns each row's value on the entry covariance, ``(assign (xch<r>) (+ (* c11 (s11))
  ...))``, to a staging fluent (0 for the rows an edge does not have: ``R`` is the most rows any
  edge has), and ``belief_apply`` carries ``(<= (xch<r>) 1)`` for ``r = 1 .. R`` as its
  precondition.  ``goto`` reads the covariance fluents before ``belief_apply`` writes them, so the
  rows are tested on exactly what the lifted ``goto_waypoint`` tests, and a plan is a plan of the
  staged task iff its lifted form is a plan of the lifted task (a ``goto`` whose rows fail leaves
  ``(pending)`` set for good; the goal needs ``(not (pending))``).  Why staged: ENHSP's grounder
  walks every *distinct* ground condition once per numeric fluent each transition writes
  (``PDDLDomain.getDynamicPredicateMap``), so 428 edges with their own rows in the precondition
  took 89 s to ground on the corridor; with the rows' coefficients staged as 72 fluents it was
  still 10 s (12 six-term rows walked 108 times per edge), with the rows' values staged it is
  about the time of the task without the constraint (docs/encoding.md, "Chance constraint").

:attr:`GroundTask.back` maps every ground action name to the lifted step it stands for
(``("goto_waypoint", (from, to))``) or to None for ``belief_apply``; :meth:`GroundTask.lift`
turns ENHSP's printed happenings back into the lifted plan, which the validator replays on the
lifted UP problem.  Only the numeric flavour is compiled: PDDL+ processes and events stay lifted.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .encoding import (
    COV_FLUENTS, LFT_NAMES, Add, Assign, Atom, Cmp, Del, DomainSchema, Expr, Model, Not, Num, Op,
    ProblemSchema, Ref, Signature, Transition, chance_names, chance_stage_name, chance_value, lft_effect_exprs, simplify,
)
from .render import render
from .schema import domain_schema, problem_schema
from ..errors import CompileError
from ..plan import GOTO

__all__ = ["GroundTask", "enhsp_task", "ground_schemas", "ground_transition", "GOTO_PREFIX", "APPLY"]

#: Name of a ground goto: ``goto__<from>__<to>``.
GOTO_PREFIX = "goto__"
#: The second stage of the covariance update.
APPLY = "belief_apply"
_PENDING = Atom("pending")


@dataclass(frozen=True)
class GroundTask:
    """ENHSP's ground task: the PDDL texts and the map back to lifted plan steps."""

    domain: str
    problem: str
    back: Mapping[str, tuple[str, tuple[str, ...]] | None] = field(repr=False)

    def files(self) -> dict[str, str]:
        """``domain.pddl``, ``problem.pddl`` and ``actions.json`` (each ground action -> its lifted
        step, or null for ``belief_apply``), as ``tmpgen build --ground`` writes them."""
        actions = {k: None if v is None else {"action": v[0], "args": list(v[1])} for k, v in sorted(self.back.items())}
        return {"domain.pddl": self.domain, "problem.pddl": self.problem,
                "actions.json": json.dumps({"format": 1, "actions": actions}, indent=1, sort_keys=True) + "\n"}

    def lift(self, name: str, args: Sequence[str]) -> tuple[str, tuple[str, ...]] | None:
        """The lifted step of a printed ground action (ENHSP prints lower case), None for
        ``belief_apply``; a name this task does not have is returned unchanged."""
        key = name.lower()
        if key in self.back:
            return self.back[key]
        return name, tuple(args)


def _static_names(ds: DomainSchema) -> frozenset[str]:
    """Functions and predicates no transition writes (folded into numbers / dropped)."""
    written = set()
    for t in ds.transitions:
        for e in t.effects:
            written.add(e.atom.pred if isinstance(e, (Add, Del)) else e.target.name)
    return frozenset(s.name for s in (*ds.functions, *ds.predicates) if s.name not in written)


def _ref_names(e: Expr) -> set[str]:
    """The functions expression ``e`` reads."""
    if isinstance(e, Ref):
        return {e.name}
    if isinstance(e, Op):
        return _ref_names(e.a) | _ref_names(e.b)
    return set()


def _static_refs(t: Transition, static: frozenset[str]) -> frozenset[str]:
    """The static functions ``t``'s conditions and effects read."""
    out: set[str] = set()
    for c in t.conds:
        if isinstance(c, Cmp):
            out |= _ref_names(c.a) | _ref_names(c.b)
    for x in t.effects:
        if isinstance(x, Assign):
            out |= _ref_names(x.value)
    return frozenset(out & static)


def _subst_args(args: Iterable[str], binding: Mapping[str, str]) -> tuple[str, ...]:
    return tuple(binding.get(a, a) for a in args)


def _ground_expr(e: Expr, binding: Mapping[str, str], static: frozenset[str],
                 values: Mapping[tuple[str, tuple[str, ...]], float]) -> Expr:
    if isinstance(e, Num):
        return e
    if isinstance(e, Ref):
        args = _subst_args(e.args, binding)
        if e.name in static:
            return Num(float(values.get((e.name, args), 0.0)))  # 0: every numeric fluent's default
        return Ref(e.name, args)
    return Op(e.op, _ground_expr(e.a, binding, static, values), _ground_expr(e.b, binding, static, values))


def ground_transition(t: Transition, name: str, binding: Mapping[str, str], static: frozenset[str],
                      values: Mapping[tuple[str, tuple[str, ...]], float],
                      atoms: frozenset[tuple[str, tuple[str, ...]]]) -> Transition:
    """``t`` with its parameters bound, static functions folded into numbers and true static atoms
    dropped (a false static atom raises: the caller grounds only applicable bindings)."""
    conds: list = []
    for c in t.conds:
        if isinstance(c, Atom):
            args = _subst_args(c.args, binding)
            if c.pred in static:
                if (c.pred, args) not in atoms:
                    raise CompileError(f"{t.name}: static {c.pred} {' '.join(args)} is false")
                continue
            conds.append(Atom(c.pred, args))
        elif isinstance(c, Not):
            conds.append(Not(Atom(c.atom.pred, _subst_args(c.atom.args, binding))))
        else:
            g = Cmp(c.op, simplify(_ground_expr(c.a, binding, static, values)),
                    simplify(_ground_expr(c.b, binding, static, values)))
            if isinstance(g.a, Num) and isinstance(g.b, Num) and _holds(g):
                continue  # e.g. a zero-padded chance row, 0 <= 1
            conds.append(g)
    effects: list = []
    for e in t.effects:
        if isinstance(e, (Add, Del)):
            effects.append(type(e)(Atom(e.atom.pred, _subst_args(e.atom.args, binding))))
        elif isinstance(e, Assign):
            effects.append(Assign(Ref(e.target.name, _subst_args(e.target.args, binding)),
                                  _ground_expr(e.value, binding, static, values), e.kind))
        else:  # a Rate: the numeric flavour, the only one grounded, has no processes
            raise CompileError(f"enhsp_task: {t.kind} {t.name}: a continuous effect cannot be grounded")
    return Transition(t.kind, name, (), tuple(conds), tuple(effects))


def _holds(c: Cmp) -> bool:
    """A comparison of two numbers."""
    a, b = c.a.value, c.b.value  # type: ignore[union-attr]
    return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b, "=": a == b}[c.op]


def _stage_fluent(name: str) -> str:
    """The staging fluent of LFT coefficient ``name`` (``ca11`` -> ``xca11``)."""
    return "x" + name


def _staged_belief(e: Any, targets: Sequence[Ref]) -> list:
    """The first stage of an edge's covariance map: ``(pending)`` and its 36 numbers
    (``targets``: the staging fluents of :data:`LFT_NAMES`, in that order)."""
    return [Add(_PENDING), *(Assign(t, Num(e.lft_value(n))) for t, n in zip(targets, LFT_NAMES))]


def _chance_stage_names(rows: int) -> tuple[str, ...]:
    """The staging fluents of the chance rows: ``xch1 .. xch<rows>``, each one row's value."""
    return tuple(chance_stage_name(r) for r in range(1, rows + 1))


def _staged_chance(e: Any, rows: int, targets: Sequence[Ref]) -> list:
    """The first stage of an edge's chance rows: each row's value ``<g_r, Sigma>`` on the entry
    covariance into its staging fluent (``targets``), 0 where the edge has fewer than ``rows``."""
    out = []
    for r, t in enumerate(targets):
        row = e.chance[r] if r < len(e.chance) else ()
        out.append(Assign(t, chance_value([Num(float(c)) for c in row])))
    return out


def _chance_rows(rows: int) -> tuple[Cmp, ...]:
    """``belief_apply``'s precondition: every staged row value at most 1."""
    return tuple(Cmp("<=", Ref(n), Num(1.0)) for n in _chance_stage_names(rows))


def _reads(c: Any, names: frozenset[str]) -> bool:
    """Whether condition ``c`` reads one of the functions ``names``."""
    return isinstance(c, Cmp) and not names.isdisjoint(_ref_names(c.a) | _ref_names(c.b))


def _apply(chance_rows: int = 0) -> Transition:
    exprs = lft_effect_exprs(lambda blk, i, j: Ref(_stage_fluent(f"c{blk}{i + 1}{j + 1}")))
    return Transition("action", APPLY, (), (_PENDING, *_chance_rows(chance_rows)),
                      (Del(_PENDING), *(Assign(Ref(n), exprs[n]) for n, _, _ in COV_FLUENTS)))


def _goto_name(source: str, target: str) -> str:
    return f"{GOTO_PREFIX}{source}__{target}"


def ground_schemas(model: Model) -> tuple[DomainSchema, ProblemSchema, dict[str, Any]]:
    """The ground (and, in covariance mode, staged) schemas of a numeric-flavour model, and the
    map back from ground action names (lower case) to lifted steps."""
    if model.options.flavour != "numeric":
        raise CompileError(f"enhsp_task: grounds the numeric flavour only, got flavour {model.options.flavour!r}")
    ds, ps = domain_schema(model), problem_schema(model)
    static = _static_names(ds)
    staged = model.options.belief == "covariance"
    cov = {n for n, _, _ in COV_FLUENTS}
    (goto,) = [t for t in ds.transitions if t.name == GOTO]
    rows = model.chance_rows if staged and model.chance else 0
    chance_fns = frozenset(c for r in range(1, rows + 1) for c in chance_names(r))
    if staged:  # the belief map (and the chance rows) move to the two stages below
        goto = Transition(goto.kind, goto.name, goto.params, tuple(c for c in goto.conds if not _reads(c, chance_fns)),
                          tuple(x for x in goto.effects if not (isinstance(x, Assign) and x.target.name in cov)))
    read = _static_refs(goto, static)  # only what the ground goto reads (not the 36 LFT numbers)
    values = {(r.name, r.args): v for r, v in ps.init_values if r.name in read}
    atoms = frozenset((a.pred, a.args) for a in ps.init_atoms if a.pred in static)
    targets = tuple(Ref(_stage_fluent(n)) for n in LFT_NAMES)
    chance_targets = tuple(Ref(n) for n in _chance_stage_names(rows))
    params = [p for p, _ in goto.params]
    back: dict[str, Any] = {}
    actions = []
    for e in model.edges:
        name = _goto_name(e.source, e.target)
        if name.lower() in back:
            raise CompileError(f"enhsp_task: ground action name {name!r} is not unique (waypoint names with '__')")
        back[name.lower()] = (GOTO, (e.source, e.target))
        g = ground_transition(goto, name, dict(zip(params, (e.source, e.target))), static, values, atoms)
        if staged:
            g = Transition(g.kind, g.name, (), (Not(_PENDING), *g.conds),
                           (*g.effects, *_staged_belief(e, targets), *_staged_chance(e, rows, chance_targets)))
        actions.append(g)
    for t in ds.transitions:  # a tour's visit actions (parameterless): after every belief stage
        if t.name == GOTO:
            continue
        g = ground_transition(t, t.name, {}, static, values, atoms)
        actions.append(Transition(g.kind, g.name, (), ((Not(_PENDING),) if staged else ()) + g.conds, g.effects))
        back[t.name.lower()] = (t.name, ())
    preds = [s for s in ds.predicates if s.name not in static]
    funcs = [s for s in ds.functions if s.name not in static]
    if staged:
        actions.append(_apply(rows))
        back[APPLY] = None
        preds.append(Signature(_PENDING.pred))
        funcs += [Signature(_stage_fluent(n)) for n in LFT_NAMES] + [Signature(n) for n in _chance_stage_names(rows)]
    reqs = tuple(dict.fromkeys((*ds.requirements, ":negative-preconditions"))) if staged else ds.requirements
    # the ground actions name waypoints: they are domain constants here (also in the portable profile)
    gds = DomainSchema(ds.name, reqs, ds.types, ds.constants or ps.objects, tuple(preds), tuple(funcs), tuple(actions))
    init_values = [(r, v) for r, v in ps.init_values if r.name not in static]
    if staged:
        init_values += [(Ref(n), 0.0) for n in (*map(_stage_fluent, LFT_NAMES), *_chance_stage_names(rows))]
    goal = ((Not(_PENDING),) if staged else ()) + ps.goal
    gps = ProblemSchema(ps.name, ps.domain, tuple(a for a in ps.init_atoms if a.pred not in static),
                        tuple(init_values), goal, ps.metric)
    return gds, gps, back


def enhsp_task(model: Model) -> GroundTask:
    """The ground task ENHSP solves for a numeric-flavour model (rendered by the same templates)."""
    gds, gps, back = ground_schemas(model)
    domain, problem = render(gds, gps, model, form="ground (ENHSP)")
    return GroundTask(domain, problem, back)
