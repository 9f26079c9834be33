"""Continuous change between happenings: the flow the active processes define.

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
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.polynomial import Polynomial

from ...errors import ValidationError
from .expr import Key, _atoms, _bev, _ev, _holds, _ir_str, _reads, _Undefined
from .grounding import _GOp


class _NotPoly(Exception):
    pass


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
