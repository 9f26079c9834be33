"""The problem grounded for the replay: unified-planning FNodes turned into ground expressions
(:mod:`.expr`) under parameter bindings, and :class:`_Model`, the problem grounded lazily.

Grounding is lazy: only the action instances the plan names, and the events and processes whose
static conjuncts (over fluents no effect writes) hold, enumerated parameter by parameter so a
false static conjunct prunes early (and a static atom such as ``(edge ?from ?to)`` proposes only
the objects that make it true).  Static fluents are folded into constants, each value read from
the problem's initial state when a grounding first needs it.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from unified_planning.model.operators import OperatorKind

from ...errors import ValidationError
from ...plan import PlanStep
from .expr import Key, _ev, _reads, _Undefined


def _num(value: Any) -> Any:
    if isinstance(value, bool):
        return value
    if isinstance(value, (Fraction, int)):
        return float(value)
    return value


@dataclass(frozen=True)
class _GEffect:
    cond: tuple
    kind: str  # assign | increase | decrease
    key: Key
    value: tuple


class _GOp:
    """A ground action, event or process.  An event's effects are grounded when it first fires
    (a per-step belief event carries six ~1000-node rational expressions, and most never fire)."""

    __slots__ = ("name", "pre", "rates", "reads", "_effects", "_source")

    def __init__(self, name: str, pre: tuple, effects: tuple | None = (), rates: tuple = (),
                 reads: frozenset = frozenset(), source: tuple | None = None):
        self.name = name  # "(name arg ...)"
        self.pre = pre
        self.rates = rates  # processes: (key, sign, rate expression)
        self.reads = reads  # fluents the precondition reads
        self._effects = effects
        self._source = source  # (grounder, UP effects, binding) while the effects are not grounded

    @property
    def effects(self) -> tuple[_GEffect, ...]:
        if self._effects is None:
            grounder, effects, b = self._source  # type: ignore[misc]
            plain, _ = grounder.effects(effects, b)
            self._effects, self._source = tuple(plain), None
        return self._effects


def _fold(op: str, args: list[tuple]) -> tuple:
    """Constant folding of a ground node built from already folded children."""
    if op in ("and", "or"):
        neutral = op == "and"
        kept = []
        for a in args:
            if a[0] == "c":
                if bool(a[1]) != neutral:
                    return ("c", not neutral)
                continue
            kept.append(a)
        if not kept:
            return ("c", neutral)
        return kept[0] if len(kept) == 1 else (op, *kept)
    if all(a[0] == "c" for a in args):
        return ("c", _ev((op, *args), {}))
    return (op, *args)


_OPS = {
    OperatorKind.AND: "and", OperatorKind.OR: "or", OperatorKind.NOT: "not", OperatorKind.LE: "le",
    OperatorKind.LT: "lt", OperatorKind.EQUALS: "eq", OperatorKind.PLUS: "+", OperatorKind.MINUS: "-",
    OperatorKind.TIMES: "*", OperatorKind.DIV: "/",
}
_CONSTANT_KINDS = frozenset((OperatorKind.BOOL_CONSTANT, OperatorKind.INT_CONSTANT, OperatorKind.REAL_CONSTANT))
_ARG_KINDS = frozenset((OperatorKind.PARAM_EXP, OperatorKind.VARIABLE_EXP, OperatorKind.OBJECT_EXP))


class _Grounder:
    """Turns UP FNodes into ground tuples under a parameter binding, folding static fluents
    (``init``: their explicit initial values, ``{fluent: {args: UP constant}}``, converted when
    read; ``static_defaults``: their defaults)."""

    def __init__(self, problem: Any, init: dict, static: frozenset, renames: dict[str, str],
                 static_defaults: dict | None = None):
        self.problem = problem
        self.init = init
        self.static_defaults = static_defaults or {}
        self.static = static
        self.renames = renames
        self._objects: dict[str, list[str]] = {}

    def objects(self, typ: Any) -> list[str]:
        key = str(typ)
        if key not in self._objects:
            self._objects[key] = sorted(o.name.lower() for o in self.problem.objects(typ))
        return self._objects[key]

    def expr(self, node: Any, b: dict[str, str]) -> tuple:
        kind = node.node_type
        if kind in _CONSTANT_KINDS:
            v = node.constant_value()
            return ("c", bool(v)) if kind == OperatorKind.BOOL_CONSTANT else ("c", float(v))
        if kind == OperatorKind.FLUENT_EXP:
            key = (node.fluent().name.lower(), tuple(self.arg(a, b) for a in node.args))
            if key[0] in self.static:
                value = self.init.get(key[0], {}).get(key[1])
                if value is not None:
                    return ("c", _num(value.constant_value()))
                if key[0] in self.static_defaults:
                    return ("c", self.static_defaults[key[0]])
                return ("f", key)  # undefined static value: stays a reference (undefined)
            return ("f", key)
        if kind in _ARG_KINDS:
            return ("o", self.arg(node, b))
        if kind in (OperatorKind.EXISTS, OperatorKind.FORALL):
            return self.quantifier(node, b)
        if kind == OperatorKind.IMPLIES:
            return _fold("or", [_fold("not", [self.expr(node.args[0], b)]), self.expr(node.args[1], b)])
        if kind == OperatorKind.IFF:
            x, y = self.expr(node.args[0], b), self.expr(node.args[1], b)
            return _fold("or", [_fold("and", [x, y]), _fold("and", [_fold("not", [x]), _fold("not", [y])])])
        op = _OPS.get(kind)
        if op is None:
            raise ValidationError(f"unsupported expression in replay: {node}")
        args = [self.expr(a, b) for a in node.args]
        if op == "eq" and any(a[0] == "o" for a in args):
            return ("c", args[0] == args[1])
        if op == "not" and args[0][0] == "c":
            return ("c", not args[0][1])
        return _fold(op, args)

    def arg(self, node: Any, b: dict[str, str]) -> str:
        kind = node.node_type
        if kind == OperatorKind.PARAM_EXP:
            return b[node.parameter().name]
        if kind == OperatorKind.VARIABLE_EXP:
            return b[node.variable().name]
        if kind == OperatorKind.OBJECT_EXP:
            return node.object().name.lower()
        raise ValidationError(f"unsupported fluent argument in replay: {node}")

    def quantifier(self, node: Any, b: dict[str, str]) -> tuple:
        variables = node.variables()
        parts = []
        for combo in itertools.product(*(self.objects(v.type) for v in variables)):
            nb = dict(b)
            nb.update({v.name: o for v, o in zip(variables, combo)})
            parts.append(self.expr(node.args[0], nb))
        return _fold("and" if node.is_forall() else "or", parts)

    def effects(self, effects: Iterable[Any], b: dict[str, str]) -> tuple[list[_GEffect], list]:
        plain: list[_GEffect] = []
        rates: list = []
        for eff in effects:
            bindings = [b]
            if eff.is_forall():
                bindings = []
                for combo in itertools.product(*(self.objects(v.type) for v in eff.forall)):
                    nb = dict(b)
                    nb.update({v.name: o for v, o in zip(eff.forall, combo)})
                    bindings.append(nb)
            for eb in bindings:
                fl = eff.fluent
                key = (fl.fluent().name.lower(), tuple(self.arg(a, eb) for a in fl.args))
                value = self.expr(eff.value, eb)
                cond = self.expr(eff.condition, eb) if eff.is_conditional() else ("c", True)
                if eff.is_continuous_increase() or eff.is_continuous_decrease():
                    rates.append((key, 1.0 if eff.is_continuous_increase() else -1.0, value))
                else:
                    kind = "increase" if eff.is_increase() else "decrease" if eff.is_decrease() else "assign"
                    plain.append(_GEffect(cond, kind, key, value))
        return plain, rates

    def op(self, name: str, pre: tuple, effects: Iterable[Any], b: dict[str, str], *, lazy: bool = False) -> _GOp:
        reads = frozenset(_reads(pre, set()))
        effects = list(effects)
        if lazy and not any(e.is_continuous_increase() or e.is_continuous_decrease() for e in effects):
            return _GOp(name, pre, None, (), reads, (self, effects, dict(b)))
        plain, rates = self.effects(effects, b)
        return _GOp(name, pre, tuple(plain), tuple(rates), reads)

    def transitions(self, transitions: Iterable[Any]) -> list[_GOp]:
        """Ground events or processes, pruning bindings whose static conjuncts are false.

        Parameters are bound in order; a conjunct is evaluated as soon as its last parameter is
        bound (parameter-free ones first), and a false one prunes the binding.  A conjunct that is
        a static predicate false by default (``(edge ?from ?to)``) also *generates* the objects of
        its last parameter: only those making it true are tried (the others would be pruned by it
        right away), so an event over an edge relation of E pairs costs O(E), not O(objects^2)."""
        out: list[_GOp] = []
        for tr in transitions:
            params = list(tr.parameters)
            conj = [c for p in tr.preconditions for c in _node_conjuncts(p)]
            needs = [(c, _node_params(c)) for c in conj]
            depth_of = {p.name: i + 1 for i, p in enumerate(params)}
            checks: dict[int, list[Any]] = {}
            for c, ps in needs:
                if all(p in depth_of for p in ps):  # a conjunct reading other names is never checked early
                    checks.setdefault(max((depth_of[p] for p in ps), default=0), []).append(c)
            name = self.renames.get(tr.name.lower(), tr.name.lower())
            gens = self._generators(params, conj)
            self._enumerate(tr, name, params, needs, checks, gens, 0, {}, out)
        return out

    def _true_tuples(self, name: str) -> list[tuple[str, ...]]:
        """The argument tuples of the static predicate ``name`` whose initial value is not false."""
        # exactly the values expr() does not fold to ("c", False)
        return [args for args, v in self.init.get(name, {}).items() if _num(v.constant_value()) != False]  # noqa: E712

    def _generators(self, params: list, conj: list[Any]) -> dict[int, tuple[dict, tuple[str, ...]]]:
        """``{depth: (index, key params)}``: at ``depth`` (binding ``params[depth]``) the objects
        worth trying are ``index[tuple(b[k] for k in key params)]``, from the first conjunct that
        is a positive atom of a static predicate defaulting to false, over parameters and objects
        only, whose last parameter is ``params[depth]`` (the conjunct still checks them)."""
        index_of = {p.name: i for i, p in enumerate(params)}
        out: dict[int, tuple[dict, tuple[str, ...]]] = {}
        for c in conj:
            if c.node_type != OperatorKind.FLUENT_EXP:
                continue
            fl = c.fluent()
            name = fl.name.lower()
            if name not in self.static or not fl.type.is_bool_type() or self.static_defaults.get(name) is not False:
                continue
            spec: list[tuple[str, str]] = []
            for a in c.args:
                if a.node_type == OperatorKind.PARAM_EXP and a.parameter().name in index_of:
                    spec.append(("p", a.parameter().name))
                elif a.node_type == OperatorKind.OBJECT_EXP:
                    spec.append(("o", a.object().name.lower()))
                else:
                    break
            else:
                depths = [index_of[v] for k, v in spec if k == "p"]
                if not depths or max(depths) in out:
                    continue
                last = params[max(depths)].name
                key_pos = [(i, v) for i, (k, v) in enumerate(spec) if k == "p" and v != last]
                at = [i for i, kv in enumerate(spec) if kv == ("p", last)]
                fixed = [(i, v) for i, (k, v) in enumerate(spec) if k == "o"]
                index: dict[tuple[str, ...], set[str]] = {}
                for t in self._true_tuples(name):
                    if len(t) != len(spec) or any(t[i] != v for i, v in fixed) or any(t[i] != t[at[0]] for i in at):
                        continue
                    index.setdefault(tuple(t[i] for i, _ in key_pos), set()).add(t[at[0]])
                out[max(depths)] = (index, tuple(v for _, v in key_pos))
        return out

    def _enumerate(self, tr: Any, name: str, params: list, needs: list, checks: dict, gens: dict, depth: int,
                   b: dict, out: list) -> None:
        for c in checks.get(depth, ()):
            if self.expr(c, b) == ("c", False):
                return
        if depth == len(params):
            pre = _fold("and", [self.expr(c, b) for c, _ in needs])
            if pre == ("c", False):
                return
            label = "(" + " ".join([name, *(b[p.name] for p in params)]) + ")"
            out.append(self.op(label, pre, tr.effects, b, lazy=True))
            return
        p = params[depth]
        objects = self.objects(p.type)
        gen = gens.get(depth)
        if gen is not None:
            index, keys = gen
            worth = index.get(tuple(b[k] for k in keys))
            if not worth:
                return
            objects = [o for o in objects if o in worth]
        for o in objects:
            b[p.name] = o
            self._enumerate(tr, name, params, needs, checks, gens, depth + 1, b, out)
        b.pop(p.name, None)


def _node_conjuncts(node: Any) -> list[Any]:
    if node.is_and():
        return [c for a in node.args for c in _node_conjuncts(a)]
    return [node]


def _node_params(node: Any) -> frozenset:
    out = set()
    stack = [node]
    while stack:
        n = stack.pop()
        if n.is_parameter_exp():
            out.add(n.parameter().name)
        stack.extend(n.args)
    return frozenset(out)


class _Model:
    """The problem, grounded lazily: initial state, static fluents, events, processes, goal."""

    def __init__(self, problem: Any, renames: dict[str, str] | None = None):
        self.problem = problem
        self.durative = {a.name.lower() for a in problem.actions if _is_durative(a)}
        self.static = self._static_fluents(problem)
        self.init, static_init, static_defaults = self._initial_state(problem)
        self.g = _Grounder(problem, static_init, self.static, renames or {}, static_defaults)
        self.events = self.g.transitions(problem.events)
        self.processes = self.g.transitions(problem.processes)
        self.goal = _fold("and", [self.g.expr(gl, {}) for gl in problem.goals])
        self._actions: dict[tuple[str, tuple[str, ...]], _GOp] = {}
        self._by_name = {a.name.lower(): a for a in problem.actions}
        self.event_index: dict[Key, list[int]] = {}
        for i, e in enumerate(self.events):
            for k in e.reads:
                self.event_index.setdefault(k, []).append(i)

    @staticmethod
    def _static_fluents(problem: Any) -> frozenset:
        written: set[str] = set()
        for group in (problem.actions, problem.events, problem.processes):
            for op in group:
                effs = list(getattr(op, "effects", []) or [])
                if _is_durative(op):
                    effs = [e for es in op.effects.values() for e in es]
                written.update(e.fluent.fluent().name.lower() for e in effs)
        return frozenset(f.name.lower() for f in problem.fluents) - written

    def _initial_state(self, problem: Any) -> tuple[dict, dict, dict]:
        """``(dynamic, static, static_defaults)`` initial values.

        ``dynamic``: every non-static fluent (explicit value, else its default, else ``False``
        for predicates; numeric fluents without either stay undefined); ``static``: the explicit
        values of static fluents, ``{fluent: {args: UP constant}}``, folded into constants by the
        grounder (the few it reads: a large roadmap has ~10^5 static values, so they are not
        converted up front) together with ``static_defaults`` (``False`` for predicates), so they
        never enter the replayed state.
        """
        dynamic: dict = {}
        static: dict[str, dict[tuple[str, ...], Any]] = {}
        static_defaults: dict = {}
        defaults = problem.fluents_defaults
        for fl in problem.fluents:
            name = fl.name.lower()
            default = defaults.get(fl)
            value = _num(default.constant_value()) if default is not None else (False if fl.type.is_bool_type() else None)
            if name in self.static:
                if value is not None:
                    static_defaults[name] = value
                continue
            if value is None:
                continue  # numeric without a value: undefined until assigned
            domains = [sorted(o.name.lower() for o in problem.objects(p.type)) for p in fl.signature]
            for combo in itertools.product(*domains):
                dynamic[(name, tuple(combo))] = value
        # one pass over the explicit values, names looked up by node identity (the object nodes
        # stay alive in the expression manager and in ``object_nodes``)
        em = problem.environment.expression_manager
        object_nodes = [(em.ObjectExp(o), o.name.lower()) for o in problem.all_objects]
        objects = {id(n): name for n, name in object_nodes}
        fluents: dict[int, tuple[str, dict | None]] = {}
        for fnode, value in problem.explicit_initial_values.items():
            fl = fnode.fluent()
            entry = fluents.get(id(fl))
            if entry is None:
                name = fl.name.lower()
                entry = fluents[id(fl)] = (name, static.setdefault(name, {}) if name in self.static else None)
            try:
                args = tuple(map(objects.__getitem__, map(id, fnode.args)))
            except KeyError:
                args = tuple(a.object().name.lower() for a in fnode.args)
            if entry[1] is None:
                dynamic[(entry[0], args)] = _num(value.constant_value())
            else:
                entry[1][args] = value
        return dynamic, static, static_defaults

    def action_cost(self, step: PlanStep, state: dict) -> float:
        """The step's cost under a ``MinimizeActionCosts`` metric (UP's reading of
        ``total-cost``), evaluated in the state the action is applied in; 0 otherwise."""
        metrics = list(self.problem.quality_metrics)
        if not metrics or not metrics[0].is_minimize_action_costs():
            return 0.0
        act = self._by_name[step.action]
        cost = metrics[0].get_action_cost(act)
        if cost is None:
            return 0.0
        b = {p.name: a for p, a in zip(act.parameters, step.args)}
        try:
            return float(_ev(self.g.expr(cost, b), state))
        except _Undefined as exc:
            raise ValidationError(f"plan step {step}: action cost reads undefined {exc}") from None

    def action(self, step: PlanStep) -> _GOp:
        key = (step.action, step.args)
        if key in self._actions:
            return self._actions[key]
        act = self._by_name.get(step.action)
        if act is None:
            raise ValidationError(f"plan step {step}: no action {step.action!r} in problem {self.problem.name!r}")
        if _is_durative(act):
            raise ValidationError(f"plan step {step}: durative action {step.action!r} is not supported by the replay")
        if len(act.parameters) != len(step.args):
            raise ValidationError(
                f"plan step {step}: action {step.action!r} takes {len(act.parameters)} arguments, got {len(step.args)}"
            )
        b = {}
        for p, a in zip(act.parameters, step.args):
            if a not in self.g.objects(p.type):
                raise ValidationError(f"plan step {step}: {a!r} is not an object of type {p.type}")
            b[p.name] = a
        pre = _fold("and", [self.g.expr(c, b) for c in act.preconditions])
        op = self.g.op("(" + " ".join((step.action, *step.args)) + ")", pre, act.effects, b)
        self._actions[key] = op
        return op


def _is_durative(op: Any) -> bool:
    return hasattr(op, "duration")
