"""Ground expressions of the replay and their evaluation in a point state.

A ground expression is a small tuple: ``("c", v)`` a constant, ``("f", key)`` a fluent (``key``:
``(name, (arg, ...))``), ``(op, a, b, ...)`` an operator over ground expressions.  Reading a
fluent without a value raises :class:`_Undefined`.

* **Comparisons at a time point** use VAL's absolute tolerance :data:`VAL_POINT_TOL` (1e-4),
  lenient in the operator's direction: ``a <= b`` and ``a < b`` hold when ``a - b`` is at most
  (below) the tolerance, ``a = b`` when ``|a - b|`` is below it (docs/validate.md), so a value
  reached by a floating-point root counts as reached, as VAL counts it.
"""

from __future__ import annotations

from typing import Any

from ...errors import ValidationError

Key = tuple[str, tuple[str, ...]]
_CMP = ("le", "lt", "eq")
#: VAL's tolerance for a comparison evaluated at a time point (``Comparison::evaluateAtPointError``
#: in VAL's Proposition.cpp, ``tooSmall``): absolute, and lenient in the direction of the operator.
VAL_POINT_TOL = 1e-4


class _Undefined(Exception):
    def __init__(self, key: Key):
        super().__init__(_key_str(key))
        self.key = key


def _key_str(key: Key) -> str:
    name, args = key
    return "(" + " ".join((name, *args)) + ")"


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
