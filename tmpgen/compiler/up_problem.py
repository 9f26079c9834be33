"""The unified-planning problem of a domain and problem schema (:func:`build_up_problem`,
:class:`TmpgenProblem`): built directly with UP's API from the schema objects (no PDDLReader), the
initial state through UP's node registry (:class:`_UpBuilder`'s fast path, checked against
:func:`_build_up_problem_reference`)."""

from __future__ import annotations

import gc
import warnings
from collections.abc import Iterable
from fractions import Fraction
from typing import Any

import unified_planning.model as upm
from unified_planning.model.fnode import FNode, FNodeContent
from unified_planning.model.operators import OperatorKind

from .encoding import Add, Atom, Del, DomainSchema, Expr, Not, Num, Op, ProblemSchema, Rate, Ref, Signature, Transition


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
            raise _FastPathMismatch("tmpgen.compiler.up_problem: the fast UP initial-state path does not match this "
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
