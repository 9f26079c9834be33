"""PDDL+ plan replay in continuous time over a unified-planning ``Problem``.

unified-planning's own validators refuse processes, events and continuous effects, so this module
replays a plan itself, with the semantics of VAL (``Validate -t 0.001``):

* **Happenings.**  Plan steps with the same time form one happening; its actions are applied in
  plan order, each precondition checked on the state left by the previous one (VAL applies them
  simultaneously and checks mutual exclusion; tmpgen's plans never put two actions at one time).
  Before the actions at time ``t`` run, continuous change up to ``t`` and every event it
  triggers at ``t`` has happened (VAL: an event triggered exactly at an action's time fires
  first).  After the actions, triggered events cascade.
* **Events.**  A cascade round fires every event whose precondition holds, simultaneously: all
  effects read the pre-state.  VAL's rules are errors here too: an event must falsify its own
  precondition, no event fires twice at one time point, and no event precondition may hold in
  the initial state.  An event whose precondition becomes true only *after* an instant (a strict
  ``>`` reached by continuous change) fires at that instant, as in VAL.
* **Processes.**  Between happenings the active processes define ``dx/dt = sum of rates``.  When
  the system is *polynomial-triangular* -- every rate is a polynomial in fluents that are
  constant or solved before it (constant rates, ``dist' = vel, vel' = acc``, a linear drain-time
  inside a rate) -- every fluent is an exact polynomial in time, obtained by symbolic
  integration, and each comparison in a watched condition is a polynomial in time whose real
  roots (``numpy`` companion-matrix roots refined by Newton steps) are the only instants where
  its truth can change: event times are exact up to floating point.  Otherwise (a rate reading
  its own fluent, division by a changing fluent, Torricelli's law ...) the flow is integrated
  by classical RK4 with step ``rk4_step`` and a change of truth is located by bisection to
  ``1e-10`` s inside the step where it occurs.
* **Comparisons at a time point** use a relative tolerance of ``1e-9``: ``a <= b`` holds if
  ``a <= b + eps``, ``a < b`` only if ``a < b - eps``, ``a = b`` if ``|a - b| <= eps``, with
  ``eps = 1e-9 * max(1, |a|, |b|)``, so a value reached by a floating-point root counts as
  reached and a strict comparison is false at its root.
* **Goal** is checked right after the last happening (after its event cascade), as VAL does.
* **Plan value** is VAL's: the time of the last happening for ``minimize total-time``, the
  metric expression at the final state for another metric, the number of plan steps without one.

Grounding is lazy: only the action instances the plan names, and the events and processes whose
static conjuncts (over fluents no effect writes) hold, enumerated parameter by parameter so a
false static conjunct prunes early (and a static atom such as ``(edge ?from ?to)`` proposes only
the objects that make it true).  Static fluents are folded into constants, each value read from
the problem's initial state when a grounding first needs it.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial
from unified_planning.model.operators import OperatorKind

from ...errors import ValidationError
from ...plan import Plan, PlanStep

__all__ = [
    "Failure",
    "Happening",
    "ReplayResult",
    "replay",
    "load_pddl",
    "load_pddl_text",
]

# --------------------------------------------------------------------------------------------
# Results


@dataclass(frozen=True)
class Failure:
    """The first thing that went wrong: when, what kind, and why (naming the offender)."""

    time: float
    kind: str  # precondition | goal | event | undefined | cascade | unknown-action
    reason: str

    def __str__(self) -> str:
        return f"t={self.time:.6f}: {self.kind}: {self.reason}"


@dataclass(frozen=True)
class Happening:
    """One entry of the trajectory: an action applied, an event fired, a process started/stopped."""

    time: float
    kind: str  # action | event | process-start | process-stop
    name: str

    def __str__(self) -> str:
        return f"{self.time:.6f}: {self.kind} {self.name}"


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of :func:`replay`.

    ``final_state`` holds every non-static fluent as ``("(name arg ...)", value)`` pairs, sorted;
    ``trajectory`` every happening in time order; ``value`` the plan value as VAL prints it
    (``metric`` says which: ``total-time``, ``expression`` or ``plan-length``).
    """

    valid: bool
    failures: tuple[Failure, ...]
    final_state: tuple[tuple[str, Any], ...]
    trajectory: tuple[Happening, ...]
    value: float | None
    metric: str
    end_time: float
    #: VAL's non-fatal reports: undefined values its discrete event triggering reads (see
    #: :func:`undefined_reads`); tmpgen's validator counts them as errors
    warnings: tuple[str, ...] = ()

    @property
    def failure(self) -> Failure | None:
        return self.failures[0] if self.failures else None

    def state(self, fluent: str, *args: str) -> Any:
        """Final value of ``fluent(args)`` (case-insensitive); ``KeyError`` if not recorded."""
        key = _key_str((fluent.lower(), tuple(a.lower() for a in args)))
        for k, v in self.final_state:
            if k == key:
                return v
        raise KeyError(key)

    def events_fired(self) -> tuple[Happening, ...]:
        return tuple(h for h in self.trajectory if h.kind == "event")

    def to_dict(self) -> dict[str, Any]:
        return {
            "valid": self.valid,
            "failures": [{"time": f.time, "kind": f.kind, "reason": f.reason} for f in self.failures],
            "value": self.value,
            "metric": self.metric,
            "end_time": self.end_time,
            "warnings": list(self.warnings),
            "final_state": {k: v for k, v in self.final_state},
            "trajectory": [{"time": h.time, "kind": h.kind, "name": h.name} for h in self.trajectory],
        }


# --------------------------------------------------------------------------------------------
# Loading PDDL through unified-planning

_OP_ORDER = {":action": 1, ":durative-action": 1, ":process": 2, ":event": 3}


def _strip_comments(text: str) -> str:
    return re.sub(r";[^\n]*", "", text)


def _top_blocks(text: str, source: str) -> list[str]:
    """The top-level ``( ... )`` children of the ``(define ...)`` form."""
    start = text.find("(")
    if start < 0:
        raise ValidationError(f"{source}: no '(define ...)' form")
    depth = 0
    begin = -1
    out: list[str] = []
    for j in range(start, len(text)):
        c = text[j]
        if c == "(":
            depth += 1
            if depth == 2:
                begin = j
        elif c == ")":
            if depth == 2:
                out.append(text[begin : j + 1])
            depth -= 1
            if depth == 0:
                return out
    raise ValidationError(f"{source}: unbalanced parentheses")


def _block_head(block: str) -> tuple[str, str]:
    words = block[1:].replace("(", " ( ").replace(")", " ) ").split()
    head = words[0].lower() if words else ""
    name = words[1].lower() if len(words) > 1 and words[1] != "(" else ""
    return head, name


def _normalise_domain(text: str, source: str) -> tuple[str, dict[str, str]]:
    """Reorder a domain for UP's PDDLReader and rename clashing process/event names.

    UP reads actions, then processes, then events (anything else is a ParseException), and
    refuses a process or event named like a predicate or function (VAL's samples do both).
    Processes and events never appear in plans, so renaming them is harmless; the map
    ``new -> original`` is returned to report original names.
    """
    blocks = _top_blocks(_strip_comments(text), source)
    taken: set[str] = set()
    for b in blocks:
        head, _ = _block_head(b)
        if head in (":predicates", ":functions"):
            for m in re.finditer(r"\(\s*([^\s()]+)", b[1:]):
                taken.add(m.group(1).lower())
        elif head in (":action", ":durative-action"):
            taken.add(_block_head(b)[1])
    renames: dict[str, str] = {}
    fixed: list[str] = []
    for b in blocks:
        head, name = _block_head(b)
        if head in (":process", ":event") and name in taken:
            new = f"{name}-{head[1:]}"
            while new in taken:
                new += "-x"
            taken.add(new)
            renames[new] = name
            b = re.sub(rf"^\(\s*{re.escape(head)}\s+{re.escape(name)}", f"({head} {new}", b, flags=re.I)
        fixed.append(b)
    fixed.sort(key=lambda b: _OP_ORDER.get(_block_head(b)[0], 0))
    return "(define " + "\n".join(fixed) + "\n)\n", renames


def load_pddl_text(domain: str, problem: str, *, source: str = "pddl"):
    """Parse PDDL(+) text with unified-planning's PDDLReader (after :func:`_normalise_domain`).

    Returns ``(problem, renames)``.  Raises :class:`ValidationError` naming the source when UP
    cannot read it (e.g. duration inequalities: "Not able to handle duration constraint").
    """
    from unified_planning.io import PDDLReader

    dom, renames = _normalise_domain(domain, source)
    try:
        prob = PDDLReader().parse_problem_string(dom, _strip_comments(problem))
    except Exception as exc:  # UP raises SyntaxError, ParseException, UPException ...
        raise ValidationError(f"{source}: unified-planning cannot read it: {type(exc).__name__}: {exc}") from exc
    return prob, renames


def load_pddl(domain_path: str | Path, problem_path: str | Path):
    """Read a domain and a problem file; see :func:`load_pddl_text`."""
    from ...errors import InputFileError
    from ...fileio import read_text
    from ...limits import PDDL_BYTES

    paths = [Path(domain_path), Path(problem_path)]
    for p in paths:
        if not p.exists():
            raise ValidationError(f"{p}: no such file")
    texts = []
    for p in paths:  # a regular UTF-8 file of bounded size (not /dev/zero, not a binary)
        try:
            texts.append(read_text(p, PDDL_BYTES, "PDDL file"))
        except InputFileError as exc:
            raise ValidationError(f"{p}: {exc}") from None
    return load_pddl_text(texts[0], texts[1], source=f"{paths[0]} + {paths[1]}")


# --------------------------------------------------------------------------------------------
# Ground expressions: small tuples.  ("c", v) constant, ("f", key) fluent, (op, a, b, ...).

Key = tuple[str, tuple[str, ...]]
_CMP = ("le", "lt", "eq")
#: VAL's tolerance for a comparison evaluated at a time point (``Comparison::evaluateAtPointError``
#: in VAL's Proposition.cpp, ``tooSmall``): absolute, and lenient in the direction of the operator.
VAL_POINT_TOL = 1e-4


class _Undefined(Exception):
    def __init__(self, key: Key):
        super().__init__(_key_str(key))
        self.key = key


class _NotPoly(Exception):
    pass


def _key_str(key: Key) -> str:
    name, args = key
    return "(" + " ".join((name, *args)) + ")"


def _num(value: Any) -> Any:
    if isinstance(value, bool):
        return value
    if isinstance(value, (Fraction, int)):
        return float(value)
    return value




def _ev(ir: tuple, state: dict, tol: float = VAL_POINT_TOL) -> Any:
    """Evaluate a ground expression in a point state; comparisons with VAL's point tolerance
    ``tol`` (:data:`VAL_POINT_TOL`; 0 for the exact comparisons of a continuous flow)."""
    op = ir[0]
    if op == "c":
        return ir[1]
    if op == "f":
        try:
            return state[ir[1]]
        except KeyError:
            raise _Undefined(ir[1]) from None
    if op == "and":
        return all(_ev(a, state, tol) for a in ir[1:])
    if op == "or":
        return any(_ev(a, state, tol) for a in ir[1:])
    if op == "not":
        return not _ev(ir[1], state, tol)
    if op in _CMP:
        a, b = _ev(ir[1], state, tol), _ev(ir[2], state, tol)
        if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, float) or not isinstance(b, float):
            return a == b
        d = a - b  # VAL: (< a b) and (<= a b) iff a - b < / <= 1e-4, (= a b) iff |a - b| < 1e-4
        if op == "le":
            return d <= tol
        if op == "lt":
            return d < tol
        return -VAL_POINT_TOL < d < tol
    if op == "+":
        return sum(_ev(a, state, tol) for a in ir[1:])
    if op == "-":
        vals = [_ev(a, state, tol) for a in ir[1:]]
        return -vals[0] if len(vals) == 1 else vals[0] - sum(vals[1:])
    if op == "*":
        out = 1.0
        for a in ir[1:]:
            out *= _ev(a, state, tol)
        return out
    if op == "/":
        num, den = _ev(ir[1], state, tol), _ev(ir[2], state, tol)
        if den == 0:
            raise ValidationError(f"division by zero in {_ir_str(ir)}")
        return num / den
    raise ValidationError(f"unsupported expression operator {op!r}")


def _ir_str(ir: tuple) -> str:
    op = ir[0]
    if op == "c":
        v = ir[1]
        return ("true" if v else "false") if isinstance(v, bool) else f"{v:g}"
    if op == "f":
        return _key_str(ir[1])
    sym = {"le": "<=", "lt": "<", "eq": "="}.get(op, op)
    return "(" + " ".join([sym, *(_ir_str(a) for a in ir[1:])]) + ")"


def _reads(ir: tuple, out: set) -> set:
    if ir[0] == "f":
        out.add(ir[1])
    elif ir[0] != "c":
        for a in ir[1:]:
            _reads(a, out)
    return out


def _pe3(ir: tuple, state: dict, changing: frozenset) -> bool | None:
    """Three-valued evaluation: ``None`` where the value depends on a changing fluent."""
    op = ir[0]
    if op == "and":
        out: bool | None = True
        for a in ir[1:]:
            v = _pe3(a, state, changing)
            if v is False:
                return False
            if v is None:
                out = None
        return out
    if op == "or":
        out = False
        for a in ir[1:]:
            v = _pe3(a, state, changing)
            if v is True:
                return True
            if v is None:
                out = None
        return out
    if op == "not":
        v = _pe3(ir[1], state, changing)
        return None if v is None else not v
    if changing and (_reads(ir, set()) & changing):
        return None
    try:
        return bool(_ev(ir, state))
    except _Undefined:
        return False


def _conjuncts(ir: tuple) -> list[tuple]:
    if ir[0] == "and":
        return [c for a in ir[1:] for c in _conjuncts(a)]
    if ir == ("c", True):
        return []
    return [ir]


def _atoms(ir: tuple, changing: frozenset, out: list) -> list:
    """Comparisons of ``ir`` that read a changing fluent (the ones continuous time can flip)."""
    if ir[0] in ("and", "or", "not"):
        for a in ir[1:]:
            _atoms(a, changing, out)
    elif ir[0] in _CMP and _reads(ir, set()) & changing:
        if ir not in out:
            out.append(ir)
    return out


def _bev(ir: tuple, state: dict, atom_value: dict) -> bool:
    """Boolean evaluation where the comparisons in ``atom_value`` take the given truth."""
    op = ir[0]
    if op == "and":
        return all(_bev(a, state, atom_value) for a in ir[1:])
    if op == "or":
        return any(_bev(a, state, atom_value) for a in ir[1:])
    if op == "not":
        return not _bev(ir[1], state, atom_value)
    if ir in atom_value:
        return atom_value[ir]
    try:
        return bool(_ev(ir, state))
    except _Undefined:
        return False


def _holds(ir: tuple, state: dict, tol: float = VAL_POINT_TOL) -> bool:
    try:
        return bool(_ev(ir, state, tol))
    except _Undefined:
        return False


# --------------------------------------------------------------------------------------------
# Grounding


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


# --------------------------------------------------------------------------------------------
# The grounded model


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


def _apply(effects: Sequence[_GEffect], state: dict) -> tuple[dict, set]:
    """Apply effects simultaneously (all read ``state``); return the new state and keys changed.

    Deletes are applied before adds (PDDL's rule for a fluent both deleted and added).
    """
    new = dict(state)
    changed: set = set()
    adds: list[tuple[Key, Any]] = []
    for e in effects:
        if not _holds(e.cond, state):
            continue
        v = _ev(e.value, state)
        if e.kind == "assign":
            if v is True:
                adds.append((e.key, True))
                continue
            new[e.key] = v
        else:
            try:
                cur = new[e.key]
            except KeyError:
                raise _Undefined(e.key) from None
            new[e.key] = cur + v if e.kind == "increase" else cur - v
        changed.add(e.key)
    for k, v in adds:
        new[k] = v
        changed.add(k)
    return new, {k for k in changed if state.get(k) != new.get(k)}


# --------------------------------------------------------------------------------------------
# Continuous flows


def _poly_eval(ir: tuple, polys: dict, state: dict) -> Polynomial:
    op = ir[0]
    if op == "c":
        return Polynomial([float(ir[1])])
    if op == "f":
        if ir[1] in polys:
            return polys[ir[1]]
        try:
            return Polynomial([float(state[ir[1]])])
        except KeyError:
            raise _Undefined(ir[1]) from None
    if op == "+":
        out = Polynomial([0.0])
        for a in ir[1:]:
            out = out + _poly_eval(a, polys, state)
        return out
    if op == "-":
        vals = [_poly_eval(a, polys, state) for a in ir[1:]]
        if len(vals) == 1:
            return -vals[0]
        out = vals[0]
        for v in vals[1:]:
            out = out - v
        return out
    if op == "*":
        out = Polynomial([1.0])
        for a in ir[1:]:
            out = out * _poly_eval(a, polys, state)
        return out
    if op == "/":
        num, den = _poly_eval(ir[1], polys, state), _poly_eval(ir[2], polys, state)
        den = den.trim()
        if den.degree() > 0:
            raise _NotPoly()
        if den.coef[0] == 0:
            raise ValidationError(f"division by zero in {_ir_str(ir)}")
        return num / den.coef[0]
    raise _NotPoly()


class _PolyFlow:
    """Exact flow: each changing fluent is a polynomial in the time since the interval start."""

    exact = True

    def __init__(self, state: dict, polys: dict[Key, Polynomial]):
        self.s0 = state
        self.polys = polys
        self.changing = frozenset(polys)
        self._cache: dict[tuple, tuple[Polynomial, tuple[float, ...]]] = {}

    @classmethod
    def build(cls, state: dict, rates: dict[Key, list[tuple[float, tuple]]]) -> "_PolyFlow":
        polys: dict[Key, Polynomial] = {}
        pending = dict(rates)
        changing = set(rates)
        while pending:
            progress = False
            for key, terms in sorted(pending.items()):
                deps: set[Key] = set()
                for _, ir in terms:
                    _reads(ir, deps)
                if deps & (changing - set(polys)):
                    continue
                rate = Polynomial([0.0])
                for sign, ir in terms:
                    rate = rate + sign * _poly_eval(ir, polys, state)
                if key not in state:
                    raise _Undefined(key)
                polys[key] = rate.integ(k=float(state[key]))
                del pending[key]
                progress = True
            if not progress:
                raise _NotPoly()
        return cls(state, polys)

    def state_at(self, tau: float) -> dict:
        s = dict(self.s0)
        for k, p in self.polys.items():
            s[k] = float(p(tau))
        return s

    def _atom(self, atom: tuple, span: float) -> tuple[Polynomial, tuple[float, ...]]:
        if atom not in self._cache:
            diff = (_poly_eval(atom[1], self.polys, self.s0) - _poly_eval(atom[2], self.polys, self.s0)).trim()
            self._cache[atom] = (diff, _roots(diff, span))
        return self._cache[atom]

    def _truth(self, atom: tuple, tau: float, point: bool, span: float) -> bool:
        diff, roots = self._atom(atom, span)
        scale = max(1.0, float(np.max(np.abs(diff.coef))))
        if point and any(abs(r - tau) <= 1e-9 * max(1.0, tau) for r in roots):
            d = 0.0
        else:
            d = float(diff(tau))
            if abs(d) <= 1e-12 * scale:
                d = 0.0
        if atom[0] == "le":
            return d <= 0
        if atom[0] == "lt":
            return d < 0
        return d == 0

    def first_change(self, conds: Sequence[tuple[tuple, bool]], span: float):
        """Earliest ``tau`` in ``[0, span]`` where a condition's truth differs from its status.

        ``conds`` are ``(condition, status)`` with ``status`` the truth right after ``tau = 0``.
        Returns ``None`` or ``(tau, at_point, [index, ...])``; ``at_point`` is ``False`` when
        the conditions change on the open interval right after ``tau`` (a strict comparison).
        """
        atoms_of = [_atoms(c, self.changing, []) for c, _ in conds]
        cands = sorted({r for atoms in atoms_of for a in atoms for r in self._atom(a, span)[1]} | {span})
        pieces: list[tuple[float, float, bool]] = []  # (sample tau, left end, is point)
        prev = 0.0
        for r in cands:
            if r > prev:
                pieces.append(((prev + r) / 2.0, prev, False))
            pieces.append((r, r, True))
            prev = r
        for tau, left, point in pieces:
            if point and tau <= 0:
                continue  # the instant itself was settled by the caller
            s = None
            changed = []
            for i, ((c, status), atoms) in enumerate(zip(conds, atoms_of)):
                if not atoms:
                    continue
                vals = {a: self._truth(a, tau, point, span) for a in atoms}
                s = s if s is not None else self.s0
                if _bev(c, s, vals) != status:
                    changed.append(i)
            if changed:
                return left, point, changed
        return None

    def right_status(self, cond: tuple, span: float) -> bool:
        atoms = _atoms(cond, self.changing, [])
        if not atoms:
            return _holds(cond, self.s0)
        roots = [r for a in atoms for r in self._atom(a, span)[1] if r > 0]
        nxt = min(roots + [span])
        tau = nxt / 2.0 if nxt > 0 else 0.0
        vals = {a: self._truth(a, tau, nxt <= 0, span) for a in atoms}
        return _bev(cond, self.s0, vals)


def _roots(p: Polynomial, span: float) -> tuple[float, ...]:
    """Real roots of ``p`` in ``[0, span]``, refined by Newton steps; none if ``p`` is constant."""
    coef = p.coef
    scale = float(np.max(np.abs(coef))) if len(coef) else 0.0
    if scale == 0.0:
        return ()
    trimmed = Polynomial(np.where(np.abs(coef) <= 1e-14 * scale, 0.0, coef)).trim()
    if trimmed.degree() < 1:
        return ()
    out = []
    dp = trimmed.deriv()
    for z in map(complex, trimmed.roots()):  # typed: numpy types roots() as object_
        if abs(z.imag) > 1e-7 * max(1.0, abs(z.real)):
            continue
        r = float(z.real)
        for _ in range(3):
            d = float(dp(r))
            if d == 0:
                break
            r -= float(trimmed(r)) / d
        if -1e-12 <= r <= span * (1 + 1e-12) + 1e-12:
            out.append(min(max(r, 0.0), span))
    return tuple(sorted(set(out)))


class _RK4Flow:
    """Numeric flow (classical RK4, fixed step ``h``) for systems that are not polynomial."""

    exact = False

    def __init__(self, state: dict, rates: dict[Key, list[tuple[float, tuple]]], h: float):
        self.s0 = state
        self.rates = rates
        self.keys = sorted(rates)
        self.changing = frozenset(rates)
        self.h = h
        for k in self.keys:
            if k not in state:
                raise _Undefined(k)

    def _f(self, x: np.ndarray) -> np.ndarray:
        s = dict(self.s0)
        s.update(zip(self.keys, x.tolist()))
        return np.array([sum(sign * _ev(ir, s) for sign, ir in self.rates[k]) for k in self.keys])

    def _step(self, x: np.ndarray, h: float) -> np.ndarray:
        k1 = self._f(x)
        k2 = self._f(x + 0.5 * h * k1)
        k3 = self._f(x + 0.5 * h * k2)
        k4 = self._f(x + h * k3)
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)

    def _x(self, tau: float) -> np.ndarray:
        x = np.array([float(self.s0[k]) for k in self.keys])
        n = max(1, math.ceil(tau / self.h - 1e-9)) if tau > 0 else 0
        for _ in range(n):
            x = self._step(x, tau / n)
        return x

    def _state(self, x: np.ndarray) -> dict:
        s = dict(self.s0)
        s.update(zip(self.keys, x.tolist()))
        return s

    def state_at(self, tau: float) -> dict:
        return self._state(self._x(tau))

    def first_change(self, conds: Sequence[tuple[tuple, bool]], span: float):
        x = np.array([float(self.s0[k]) for k in self.keys])
        n = max(1, math.ceil(span / self.h - 1e-9))
        h = span / n
        for k in range(n):
            x1 = self._step(x, h)
            s1 = self._state(x1)
            changed = [i for i, (c, st) in enumerate(conds) if _holds(c, s1, 0.0) != st]
            if changed:
                lo, hi = 0.0, h
                while hi - lo > 1e-10:
                    mid = (lo + hi) / 2.0
                    sm = self._state(self._step(x, mid))
                    if any(_holds(conds[i][0], sm, 0.0) != conds[i][1] for i in changed):
                        hi = mid
                    else:
                        lo = mid
                sh = self._state(self._step(x, hi))
                return k * h + hi, True, [i for i, (c, st) in enumerate(conds) if _holds(c, sh, 0.0) != st]
            x = x1
        return None

    def right_status(self, cond: tuple, span: float) -> bool:
        return _holds(cond, self.state_at(min(span, self.h * 1e-3)), 0.0)


def _flow(state: dict, active: Sequence[_GOp], h: float):
    rates: dict[Key, list[tuple[float, tuple]]] = {}
    for p in active:
        for key, sign, ir in p.rates:
            rates.setdefault(key, []).append((sign, ir))
    if not rates:
        return None
    try:
        return _PolyFlow.build(state, rates)
    except _NotPoly:
        return _RK4Flow(state, rates, h)


# --------------------------------------------------------------------------------------------
# The simulation


class _Stop(Exception):
    def __init__(self, failure: Failure):
        super().__init__(str(failure))
        self.failure = failure


@dataclass
class _Sim:
    model: _Model
    h: float
    now: float = 0.0
    state: dict = field(default_factory=dict)
    active: frozenset = frozenset()  # indices into model.processes
    fired_now: set = field(default_factory=set)
    trajectory: list = field(default_factory=list)
    mode: str = "val"
    max_rounds: int = 1000
    action_cost: float = 0.0
    #: fluents the last discrete happening changed (an action, or the last round of its event
    #: cascade); ``None`` before the first one.  VAL starts a process on discrete change only when
    #: it reads one of them (``Events::triggerDiscreteProcesses``: "only consider the process if
    #: something has changed"), so an event at an action's instant hides the action's changes.
    last_changed: set | None = None

    def fail(self, kind: str, reason: str) -> None:
        raise _Stop(Failure(self.now, kind, reason))

    def set_time(self, t: float) -> None:
        if t != self.now:
            self.fired_now = set()
        self.now = t

    # -- events ------------------------------------------------------------------------------
    def check_initial_events(self) -> None:
        for e in self.model.events:
            if _holds(e.pre, self.state):
                self.fail("event", f"event {e.name}: preconditions may not hold in the initial state (VAL's rule)")

    def cascade(self, changed: Iterable[Key], first: Iterable[int] = ()) -> None:
        """Fire triggered events in simultaneous rounds until none is triggered.

        ``first`` are events already known to be triggered (by continuous change); ``changed``
        the fluents the triggering happening changed.  VAL's discrete triggering (``cascade ==
        "val"``) only considers events reading a fluent changed by the *triggering happening*
        (an action happening, or the first round of a continuously triggered one), never by a
        later round; ``"full"`` (ENHSP's behaviour) also follows the changes of every round.
        """
        events = self.model.events
        index = self.model.event_index
        forced = sorted(set(first))
        keys = set(changed)
        if not forced:
            self.last_changed = set(changed)
        for _ in range(self.max_rounds):
            cand = {j for k in keys for j in index.get(k, ())}
            fire = sorted(set(forced) | {i for i in cand if _holds(events[i].pre, self.state)})
            if not fire:
                return
            twice = [events[i].name for i in fire if i in self.fired_now]
            if twice:
                self.fail("event", f"event {twice[0]} triggered twice at the same time point")
            try:
                new, round_changed = _apply([eff for i in fire for eff in events[i].effects], self.state)
            except _Undefined as exc:
                self.fail("undefined", f"event {events[fire[0]].name}: effect reads undefined {exc}")
            self.state = new
            self.last_changed = set(round_changed)
            for i in fire:
                self.fired_now.add(i)
                self.trajectory.append(Happening(self.now, "event", events[i].name))
            still = [events[i].name for i in fire if _holds(events[i].pre, self.state)]
            if still:
                self.fail("event", f"event {still[0]} does not falsify its precondition, so it would trigger twice "
                                   "at this time point (VAL's rule: 'Attempt to trigger event ... twice')")
            if forced or self.mode == "full":
                keys = (keys | round_changed) if self.mode == "full" else set(round_changed)
            forced = []
        self.fail("cascade", f"event cascade does not terminate after {self.max_rounds} rounds")

    # -- processes ---------------------------------------------------------------------------
    def settle_processes(self, span: float) -> Any:
        """Active processes for the interval after ``now`` (point truth, then right-limit check).

        ``cascade == "val"``: a process that is not running starts on discrete change only if it
        reads a fluent the last happening changed (:attr:`last_changed`, VAL's rule), or when
        continuous change makes its precondition true."""
        procs = self.model.processes
        discrete = self.last_changed
        self.last_changed = set()

        def may_start(i: int, changing: frozenset = frozenset()) -> bool:
            if self.mode != "val" or discrete is None or i in self.active:
                return True
            return bool(procs[i].reads & (discrete | changing))

        active = frozenset(i for i, p in enumerate(procs) if _holds(p.pre, self.state) and may_start(i))
        flow = _flow(self.state, [procs[i] for i in sorted(active)], self.h)
        for _ in range(4):
            if flow is None or span <= 0:
                break
            right = frozenset(
                i for i, p in enumerate(procs)
                if (_holds(p.pre, self.state) if not (p.reads & flow.changing) else flow.right_status(p.pre, span))
                and may_start(i, flow.changing)
            )
            if right == active:
                break
            active = right
            flow = _flow(self.state, [procs[i] for i in sorted(active)], self.h)
        for i in sorted(active - self.active):
            self.trajectory.append(Happening(self.now, "process-start", procs[i].name))
        for i in sorted(self.active - active):
            self.trajectory.append(Happening(self.now, "process-stop", procs[i].name))
        self.active = active
        return flow

    # -- time --------------------------------------------------------------------------------
    def advance_to(self, t_end: float, stop: tuple | None = None) -> None:
        """Let continuous change run to ``t_end``, firing every event it triggers on the way.

        With ``stop`` (a condition, the goal), return at the first instant it holds instead.
        """
        model = self.model
        for _ in range(100000):
            if stop is not None and _holds(stop, self.state):
                return
            span = t_end - self.now
            try:
                flow = self.settle_processes(span)
            except _Undefined as exc:
                self.fail("undefined", f"process rate reads undefined {exc}")
            if span <= 0:
                return
            if flow is None:
                self.set_time(t_end)
                return
            watch_ev = [
                i for i, e in enumerate(model.events)
                if e.reads & flow.changing and _pe3(e.pre, self.state, flow.changing) is not False
            ]
            status = {i: flow.right_status(model.events[i].pre, span) for i in watch_ev}
            now_true = [i for i in watch_ev if status[i] and i not in self.fired_now]
            if now_true:  # true right after now: a strict comparison reached at this instant
                self.cascade((), first=now_true)
                continue
            procs = model.processes
            watch_pr = [i for i, p in enumerate(procs) if p.reads & flow.changing]
            conds = [(model.events[i].pre, status[i]) for i in watch_ev]
            conds += [(procs[i].pre, flow.right_status(procs[i].pre, span)) for i in watch_pr]
            if stop is not None:
                conds.append((stop, flow.right_status(stop, span)))
            hit = flow.first_change(conds, span)
            if hit is None:
                self.state = flow.state_at(span)
                self.set_time(t_end)
                return
            tau, at_point, changed = hit
            if tau > 0:
                self.state = flow.state_at(tau)
                self.set_time(self.now + tau if tau < span else t_end)
            if at_point:
                fire = [watch_ev[j] for j in changed if j < len(watch_ev) and not conds[j][1]]
                self.cascade((), first=[i for i in fire if i not in self.fired_now])
        self.fail("cascade", "continuous replay makes no progress (Zeno behaviour?)")

    # -- actions -----------------------------------------------------------------------------
    def apply_action(self, op: _GOp) -> set:
        try:
            _ev(op.pre, self.state)
        except _Undefined as exc:  # VAL: "Attempt to access undefined numeric expression!"
            self.fail("undefined", f"action {op.name}: precondition reads undefined {exc}")
        if not _holds(op.pre, self.state):
            self.fail("precondition", f"action {op.name}: precondition false: {_explain(op.pre, self.state)}")
        try:
            new, changed = _apply(op.effects, self.state)
        except _Undefined as exc:
            self.fail("undefined", f"action {op.name}: effect reads undefined {exc}")
        self.state = new
        self.trajectory.append(Happening(self.now, "action", op.name))
        return changed


def _explain(pre: tuple, state: dict) -> str:
    bad = []
    for c in _conjuncts(pre):
        try:
            ok = bool(_ev(c, state))
        except _Undefined as exc:
            bad.append(f"{_ir_str(c)} (undefined {exc})")
            continue
        if not ok:
            bad.append(_ir_str(c) + _values(c, state))
    return "; ".join(bad[:5]) + (" ..." if len(bad) > 5 else "")


def _values(ir: tuple, state: dict) -> str:
    keys = sorted(k for k in _reads(ir, set()) if not isinstance(state.get(k), bool) and k in state)
    if not keys or ir[0] not in _CMP:
        return ""
    return " [" + ", ".join(f"{_key_str(k)}={state[k]:.6g}" for k in keys) + "]"


# --------------------------------------------------------------------------------------------
# Public entry point


def replay(problem: Any, plan: Plan, *, tolerance: float = 0.001, rk4_step: float | None = None,
           renames: dict[str, str] | None = None, cascade: str = "val",
           horizon: float | None = None) -> ReplayResult:
    """Replay ``plan`` on the unified-planning ``problem`` in continuous time.

    ``tolerance`` is VAL's ``-t``: the RK4 step for non-polynomial flows defaults to it
    (``rk4_step`` overrides; RK4's local error is O(h^5), 1e-15 s-scale at h = 1e-3 for rates
    of order 1, and event instants are bisected to 1e-10 s within the step regardless).  ``renames`` maps process/event names back to the originals
    (from :func:`load_pddl`).  ``cascade`` is ``"val"`` (VAL's discrete event triggering, the
    reference) or ``"full"`` (every round's changes trigger further events, as ENHSP does); see
    :meth:`_Sim.cascade`.  VAL checks the goal right after the last happening; with ``horizon``
    the replay instead lets time run on after the last action (processes, events) until the goal
    first holds, failing if it does not by ``horizon`` -- the reading of a PDDL+ plan whose goal
    is reached by an event after its last action (ENHSP's ``@PlanEND``).  A sequential plan (``plan.timed`` false) is applied in order
    without time.  Raises :class:`ValidationError` for plans that cannot be replayed at all
    (unknown action, wrong arity, durative action); an *invalid* plan is a result, not an error.
    """
    if tolerance <= 0:
        raise ValidationError(f"replay: tolerance must be > 0, got {tolerance}")
    h = rk4_step if rk4_step is not None else tolerance
    if h <= 0:
        raise ValidationError(f"replay: rk4_step must be > 0, got {h}")
    if cascade not in ("val", "full"):
        raise ValidationError(f"replay: cascade must be 'val' or 'full', got {cascade!r}")
    if getattr(problem, "timed_effects", None):
        raise ValidationError("replay: timed initial literals are not supported")
    model = _Model(problem, renames)
    ops = [model.action(s) for s in plan.steps]  # raises early on unknown actions
    sim = _Sim(model, h, state=dict(model.init), mode=cascade)
    if not plan.timed and (model.events or model.processes):
        raise ValidationError("replay: a sequential plan on a problem with processes or events needs times")
    failures: list[Failure] = []
    try:
        if plan.timed:
            sim.check_initial_events()
        groups = itertools.groupby(zip(plan.steps, ops), key=lambda so: so[0].time)
        for i, (t, group) in enumerate(groups):
            if plan.timed:
                sim.advance_to(float(t))
            else:
                sim.set_time(float(i))
            changed: set = set()
            for step, op in group:
                sim.action_cost += model.action_cost(step, sim.state)
                changed |= sim.apply_action(op)
            if plan.timed:
                sim.cascade(changed)
        if horizon is not None and plan.timed:
            if horizon < sim.now:
                raise ValidationError(f"replay: horizon {horizon} is before the last plan step at {sim.now}")
            sim.advance_to(float(horizon), stop=model.goal)
        if not _holds(model.goal, sim.state):
            sim.fail("goal", f"goal not satisfied: {_explain(model.goal, sim.state)}")
    except _Stop as stop:
        failures.append(stop.failure)
    value, metric = _plan_value(model, plan, sim)
    final = tuple(
        sorted((_key_str(k), v) for k, v in sim.state.items() if k[0] not in model.static)
    )
    return ReplayResult(
        valid=not failures,
        failures=tuple(failures),
        final_state=final,
        trajectory=tuple(sim.trajectory),
        value=value if not failures else None,
        metric=metric,
        end_time=sim.now,
        warnings=undefined_reads(model) if cascade == "val" else (),
    )


def undefined_reads(model: _Model, limit: int = 200_000) -> tuple[str, ...]:
    """The undefined values VAL's discrete event triggering reads ("Attempt to access undefined
    expression: (nsteps g g)"): when a fluent an event's comparison reads changes, VAL evaluates
    that comparison for every binding of the event parameters that fluent does not fix (it does not
    prune by the event's static atoms first).  So, per event and comparison reading a changing
    fluent with parameters left free: every binding of the free parameters over their objects
    (bound ones over the changing fluent's defined arguments), and every static value it reads that
    the problem leaves undefined.  Sorted, one line per undefined value (up to ``limit`` bindings
    per comparison)."""
    g, out = model.g, set()
    for ev in model.problem.events:
        params = list(ev.parameters)
        for c in (c for pre in ev.preconditions for c in _node_conjuncts(pre)):
            if not (c.is_le() or c.is_lt() or c.is_equals()):
                continue
            fl = [n for n in _fluent_nodes(c)]
            dynamic = [n for n in fl if n.fluent().name.lower() not in model.static]
            static = [n for n in fl if n.fluent().name.lower() in model.static]
            if not dynamic or not static:
                continue
            fixed = {a.parameter().name for n in dynamic for a in n.args if a.is_parameter_exp()}
            free = [q for q in params if q.name not in fixed and q.name in _node_params(c)]
            if not free:
                continue
            domains = [g.objects(q.type) for q in free]
            if math.prod(len(d) for d in domains) > limit:
                continue
            for combo in itertools.product(*domains):
                b = {q.name: o for q, o in zip(free, combo)}
                for n in static:
                    if any(a.is_parameter_exp() and a.parameter().name not in b for a in n.args):
                        continue
                    ir = g.expr(n, b)
                    if ir[0] == "f":
                        out.add(f"VAL reads undefined {_key_str(ir[1])} in event {ev.name} (its discrete triggering "
                                f"tries every binding of {', '.join('?' + q.name for q in free)})")
    return tuple(sorted(out))


def _fluent_nodes(node: Any) -> list[Any]:
    out, stack = [], [node]
    while stack:
        n = stack.pop()
        if n.is_fluent_exp():
            out.append(n)
        stack.extend(n.args)
    return out


def _plan_value(model: _Model, plan: Plan, sim: _Sim) -> tuple[float | None, str]:
    metrics = list(model.problem.quality_metrics)
    if not metrics:
        return float(len(plan.steps)), "plan-length"
    m = metrics[0]
    if m.is_minimize_sequential_plan_length():
        return float(len(plan.steps)), "plan-length"
    if m.is_minimize_makespan():
        return (sim.now if plan.timed else float(len(plan.steps))), "total-time"
    if m.is_minimize_expression_on_final_state() or m.is_maximize_expression_on_final_state():
        try:
            return float(_ev(model.g.expr(m.expression, {}), sim.state)), "expression"
        except (_Undefined, ValidationError):
            return None, "expression"
    if m.is_minimize_action_costs():
        return sim.action_cost, "action-costs"
    return None, type(m).__name__
