"""The planner-independent numbers model of the PDDL+ / numeric encodings (see ``docs/encoding.md``).

Everything the templates print and the UP problem contains is computed here, once, as plain
numbers and small expression trees:

* :class:`Expr` trees (``Num``, ``Ref``, ``Op``) render to PDDL (:func:`to_pddl`), evaluate
  numerically (:func:`evaluate`) and convert to unified-planning expressions (in
  ``tmpgen.compiler.up_problem``), so the files, the UP problem and the tests share one source of truth.
* Belief maps are *linear-fractional* (Riccati / Hamiltonian form): a 6x6 matrix
  ``H = [[A, B], [C, D]]`` (3x3 blocks) maps a covariance to ``Sigma' = (A Sigma + B)(C Sigma + D)^-1``.
  EKF predict ``Sigma' = F Sigma F^T + R`` is ``A = F, B = R F^-T, C = 0, D = F^-T``; the update in
  information form ``Sigma+ = (Sigma^-1 + W)^-1 = Sigma (W Sigma + I)^-1`` with ``W = H^T Q^-1 H``
  is ``A = I, B = 0, C = W, D = I``.  Applying ``H1`` then ``H2`` is the matrix product ``H2 @ H1``
  (write ``Sigma = X Y^-1``, ``[X; Y] -> H [X; Y]``), so a whole edge is one 6x6 matrix, exact up
  to rounding (measured relative error ~1e-12 on the corridor).
* Trace mode: ``tr' = (a tr + b) / (c tr + 1)``.

Numbers are printed by :func:`format_number`: plain decimals, shortest repr that round-trips
(so exact), never an exponent; ENHSP rejects ``1e-05``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import ROUND_FLOOR, Decimal
from fractions import Fraction
from functools import cached_property
from typing import Any, Union

import numpy as np

from ..attachments.edges import apply_lft_matrix
from ..errors import CompileError
from ..graph import arc_distances
from ..plan import FINISH, GOTO, Plan, PlanStep

# --------------------------------------------------------------------------- options

BELIEFS = ("covariance", "trace")
FLAVOURS = ("pddl+", "numeric")
#: The one default flavour (``CompileOptions.flavour``, ``compile()``, ``tmpgen build`` and
#: ``tmpgen solve SCENARIO``): the numeric one (exact belief, ENHSP honours its distance metric
#: and gets tmpgen's guide, the fastest; docs/encoding.md section 7).  The paper's PDDL+ is
#: ``flavour="pddl+"`` (``--flavour pddl+``), which ``events`` other than ``lifted`` and the
#: ``process`` battery need.
DEFAULT_FLAVOUR = "numeric"
EVENTS = ("lifted", "staged", "per-step")
BATTERIES = ("edge", "process")

#: :data:`FINISH` (defined with the plan's other action names in :mod:`tmpgen.plan`): the PDDL+
#: flavour's final action (precondition: the task's goal; effect ``(finished)``, the problem's
#: goal): VAL checks the goal at the plan's last happening (docs/encoding.md).
#: Time before ``n Delta`` at which an edge of ``n`` steps counts as driven in continuous time
#: (``reached`` fires at ``togo <= ARRIVAL_SLACK_TIME / Delta``): half of VAL's ``-t 0.001``, so
#: an edge takes ``n Delta`` to VAL, tmpgen's replay, the exact planner and the validator alike,
#: and ENHSP's float32 ticks (error ~1e-6 in ``togo``) still see the arrival at tick ``n``.
ARRIVAL_SLACK_TIME = 0.0005

#: The six covariance fluents, upper triangle of Sigma, and their (i, j) indices.
COV_FLUENTS: tuple[tuple[str, int, int], ...] = (
    ("s11", 0, 0), ("s12", 0, 1), ("s13", 0, 2), ("s22", 1, 1), ("s23", 1, 2), ("s33", 2, 2),
)
#: Names of the 36 per-edge static functions of an LFT map: block letter a/b/c/d, row, column.
LFT_NAMES: tuple[str, ...] = tuple(f"c{blk}{i + 1}{j + 1}" for blk in "abcd" for i in range(3) for j in range(3))
TRACE_NAMES: tuple[str, ...] = ("ta", "tb", "tc")
#: Most chance-constraint rows per edge (``attachments.chance``: direction sectors + far walls).
CHANCE_MAX_ROWS = 12  # attachments.chance.MAX_ROWS


def chance_names(row: int) -> tuple[str, ...]:
    """Static functions of chance row ``row`` (1-based): the coefficients on s11 .. s33
    (``ch1s11 .. ch1s33``)."""
    return tuple(f"ch{row}{n}" for n, _, _ in COV_FLUENTS)


def chance_value(coeffs: Sequence[Expr]) -> Expr:
    """A chance row's value on the covariance fluents, ``<g, Sigma> = sum_c coeff_c s_c`` over
    ``s11 .. s33`` (the row's off-diagonal coefficients already doubled, ``attachments.chance``):
    the one form of it for the lifted PDDL (``coeffs`` the row's static functions) and the ground
    task (numbers; a zero coefficient is left out, an all-zero row is ``0``)."""
    terms = [mul(c, Ref(n)) for c, (n, _, _) in zip(coeffs, COV_FLUENTS) if not (isinstance(c, Num) and c.value == 0.0)]
    return total(terms)


def chance_stage_name(row: int) -> str:
    """The 0-ary fluent that holds chance row ``row``'s (1-based) value on the entry belief where the
    rows are staged (``xch1 ..``): the PDDL+ flavour (``compiler._chance_staged``) and the numeric
    ground form (``tmpgen.compiler.grounding``)."""
    return f"xch{row}"


#: Static function of the trace-mode chance bound ``tr <= trmax``.
TRACE_CHANCE = "trmax"


@dataclass(frozen=True)
class CompileOptions:
    """How to encode: belief mode, flavour, belief events, metric weight.

    ``belief``: ``covariance`` (six fluents, exact EKF) or ``trace`` (one fluent, approximate);
    ``flavour``: ``numeric`` (default, :data:`DEFAULT_FLAVOUR`: one action per edge, no time) or
    ``pddl+`` (the paper's: time, processes, events);
    ``events``: ``lifted`` (the edge's whole belief map is applied by ``goto_waypoint``; time is
    driven by a per-edge progress fluent), ``staged`` (PDDL+ covariance only: ``goto_waypoint``
    stages N = A Sigma + B, M = C Sigma + D in 18 fluents and the event ``belief_apply`` computes
    N M^-1; 10x smaller ground size, but ENHSP's hadd/hmrp lose their way on some problems, see
    docs/encoding.md) or ``per-step`` (the paper's ``belief_update`` event at every step, grounded
    per edge and step); ``staged`` and ``per-step`` need flavour ``pddl+``;
    ``trace_weight``: weight of the trace in the accumulated cost ``total-cost`` (>= 0);
    ``battery`` (only with a ``battery:`` section; inert without one): ``edge`` (default: the exact
    per-edge charge map ``charge' = bm charge + bq`` and the battery's step bound ``B`` folded into
    the horizon precondition) or ``process`` (the paper's form, PDDL+ only: the non-linear process
    ``discharge`` with ``d(charge)/dt = -k (c0 - charge)`` while ``(moving)``, the event
    ``battery_status`` at the threshold, no per-edge charge effect and no battery step bound; see
    docs/encoding.md "Battery" for which planners handle it);
    ``chance``: the collision chance constraint (``safety.k_sigma`` of the scenario, default 3, the
    validator's ellipse) as ``goto_waypoint`` preconditions (default on: a plan that meets the
    preconditions keeps the validator's ellipses in the safe space; ``False`` only for experiments;
    docs/encoding.md section 3b).
    """

    belief: str = "covariance"
    flavour: str = DEFAULT_FLAVOUR
    events: str = "lifted"
    trace_weight: float = 1.0
    battery: str = "edge"
    portable: bool = False
    chance: bool = True

    def __post_init__(self) -> None:
        if self.belief not in BELIEFS:
            raise CompileError(f"belief: must be one of {', '.join(BELIEFS)}, got {self.belief!r}")
        if self.flavour not in FLAVOURS:
            raise CompileError(f"flavour: must be one of {', '.join(FLAVOURS)}, got {self.flavour!r}")
        if self.events not in EVENTS:
            raise CompileError(f"events: must be one of {', '.join(EVENTS)}, got {self.events!r}")
        if self.events != "lifted" and self.flavour == "numeric":
            raise CompileError(f"events: {self.events!r} needs flavour 'pddl+' (the numeric flavour has no time "
                               "and no events), got flavour 'numeric'")
        if self.events == "staged" and self.belief != "covariance":
            raise CompileError("events: 'staged' stages the covariance update and needs belief 'covariance', "
                               f"got belief {self.belief!r}")
        if self.battery not in BATTERIES:
            raise CompileError(f"battery: must be one of {', '.join(BATTERIES)}, got {self.battery!r}")
        if self.battery == "process" and self.flavour == "numeric":
            raise CompileError("battery: 'process' is a PDDL+ process and needs flavour 'pddl+' (the numeric "
                               "flavour has no time), got flavour 'numeric'")
        if not isinstance(self.portable, bool):
            raise CompileError(f"portable: must be true or false, got {self.portable!r}")
        w = self.trace_weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0:
            raise CompileError(f"trace_weight: must be a finite number >= 0, got {w!r}")
        if not isinstance(self.chance, bool):
            raise CompileError(f"chance: must be true or false, got {self.chance!r}")

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"belief": self.belief, "flavour": self.flavour, "events": self.events,
                               "trace_weight": float(self.trace_weight), "battery": self.battery}
        if self.portable:
            out["portable"] = True
        out["chance"] = bool(self.chance)
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "CompileOptions":
        """The options of a names.json; one written before the chance constraint was on by default
        has no ``chance`` key and was built without it."""
        return cls(**{"chance": False, **{k: data[k] for k in ("belief", "flavour", "events", "trace_weight",
                                                                 "battery", "portable", "chance") if k in data}})


# --------------------------------------------------------------------------- numbers

#: Significant digits of every number in the portable profile (``CompileOptions(portable=True)``,
#: ``tmpgen build --portable``): rational-number planners overflow on 16-17 digits (TAMER:
#: ``OverflowError in tamer_expr_make_rational_constant``), 6 made them work (issue 12).
PORTABLE_DIGITS = 6


def significant(x: float, digits: int = PORTABLE_DIGITS) -> float:
    """``x`` rounded to ``digits`` significant decimal digits (the value the portable files print)."""
    v = float(x)
    return v if v == 0 or not math.isfinite(v) else float(f"{v:.{digits}g}")


def significant_down(x: float, digits: int = PORTABLE_DIGITS) -> float:
    """``x`` rounded *down* (towards -inf) to ``digits`` significant decimal digits: an upper bound
    ``y <= x`` of the portable profile stays at least as strict (``tr <= trmax``, ``tr < eta``)."""
    v = float(x)
    if v == 0 or not math.isfinite(v):
        return v
    d = Decimal(v)
    return float(d.quantize(Decimal(1).scaleb(d.adjusted() - digits + 1), rounding=ROUND_FLOOR))


#: (index of s_ij, index of s_ii, index of s_jj) in :data:`COV_FLUENTS` order (s11 s12 s13 s22 s23 s33)
_OFF_DIAGONAL = ((1, 0, 3), (2, 0, 5), (4, 3, 5))
_DIAGONAL = (0, 3, 5)


def portable_chance_row(row: Sequence[float], digits: int = PORTABLE_DIGITS) -> tuple[float, ...]:
    """A chance row ``sum_c g_c s_c <= 1`` (coefficients on s11 s12 s13 s22 s23 s33) rounded for the
    portable profile so that the rounded row ``g'`` is never weaker than the exact one ``g``:
    ``g' . s <= 1`` implies ``g . s <= 1`` for every covariance (every symmetric PSD ``Sigma``).

    Every coefficient becomes a multiple of one quantum ``q = 10^(e - digits + 1)``, ``e`` the decimal
    exponent of the row's largest ``|g_c|`` (so ``digits`` significant digits on the largest, fewer on
    the small ones, and small numerators and denominators: rational-number planners overflow on
    17-digit constants).  The off-diagonal coefficients are rounded to the nearest multiple, each
    diagonal one *up* far enough to carry its off-diagonals' errors.  Why that is sound:

    For ``Sigma`` PSD every 2x2 principal minor is ``>= 0``, so ``s_ij^2 <= s_ii s_jj`` and, with
    ``sqrt(ab) <= (a + b)/2``, ``|s_ij| <= (s_ii + s_jj)/2``; and ``s_ii >= 0``.  Write the rounding
    errors ``e_c = g'_c - g_c``.  Then

        g' . s - g . s = sum_i e_ii s_ii + sum_{i<j} e_ij s_ij
                      >= sum_i e_ii s_ii - sum_{i<j} |e_ij| (s_ii + s_jj)/2
                       = sum_i s_ii (e_ii - sum_{j != i} |e_ij|/2),

    which is ``>= 0`` when each diagonal error is ``e_ii >= sum_{j != i} |e_ij|/2``: the rule below
    (``g'_ii = ceil_q(g_ii + sum_{j != i} |e_ij|/2)``), computed in exact rational arithmetic on the
    float row and the decimals printed.  So ``g . s <= g' . s <= 1``.  (In matrix form: the error
    matrix is diagonally dominant with a non-negative diagonal, hence PSD, and ``<E, Sigma> >= 0``.)
    The rounded numbers are floats whose shortest ``repr`` is that decimal (at most ``digits + 1``
    significant digits), which :func:`format_number` prints and the UP problem takes as its rational.
    """
    g = [float(v) for v in row]
    if len(g) != 6:
        raise CompileError(f"chance row: expected 6 coefficients, got {len(g)}")
    big = max(abs(v) for v in g)
    if big == 0 or not all(math.isfinite(v) for v in g):
        return tuple(g)
    exp = Decimal(big).adjusted() - digits + 1
    q = Fraction(10) ** exp
    out: list[Fraction] = [Fraction(0)] * 6
    slack = [Fraction(0)] * 6
    for k, i, j in _OFF_DIAGONAL:
        exact = Fraction(g[k])
        out[k] = round(exact / q) * q
        err = abs(out[k] - exact) / 2
        slack[i] += err
        slack[j] += err
    for k in _DIAGONAL:
        out[k] = math.ceil((Fraction(g[k]) + slack[k]) / q) * q
    return tuple(_decimal_float(v, exp) for v in out)


def _decimal_float(v: Fraction, exp: int) -> float:
    """The float of the decimal ``v`` (a multiple of ``10^exp``), checked to print back as ``v``."""
    x = float(v)
    if Fraction(repr(x)) != v:  # more than 15 significant digits: cannot happen for PORTABLE_DIGITS
        raise CompileError(f"portable number {v} (quantum 1e{exp}) does not round-trip through a float")
    return x



def format_number(x: float) -> str:
    """A plain decimal that parses back to exactly ``x``: no exponent, no fraction.

    ``repr``-shortest digits (``numpy.format_float_positional(unique=True)``), so the value is
    exact; integers print without a trailing dot (``3``), negatives with a leading ``-`` (ENHSP and
    UP accept negative literals; only unary minus on expressions is refused).
    """
    v = float(x)
    if not math.isfinite(v):
        raise CompileError(f"cannot write a non-finite number into PDDL: {x!r}")
    if v == 0:
        return "0"
    s = np.format_float_positional(v, unique=True, trim="-")
    return s


# --------------------------------------------------------------------------- expressions


@dataclass(frozen=True)
class Num:
    value: float


@dataclass(frozen=True)
class Ref:
    """A fluent or static function applied to arguments (``?from``, or constants)."""

    name: str
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class Op:
    op: str  # + - * /
    a: "Expr"
    b: "Expr"


Expr = Union[Num, Ref, Op]


def add(a: Expr, b: Expr) -> Expr:
    return Op("+", a, b)


def sub(a: Expr, b: Expr) -> Expr:
    return Op("-", a, b)


def mul(a: Expr, b: Expr) -> Expr:
    return Op("*", a, b)


def div(a: Expr, b: Expr) -> Expr:
    return Op("/", a, b)


def total(terms: Sequence[Expr]) -> Expr:
    """Binary-nested sum (PDDL has no n-ary ``+`` in ENHSP's grammar)."""
    if not terms:
        return Num(0.0)
    out = terms[0]
    for t in terms[1:]:
        out = add(out, t)
    return out


def to_pddl(e: Expr) -> str:
    if isinstance(e, Num):
        return format_number(e.value)
    if isinstance(e, Ref):
        return f"({' '.join((e.name, *e.args))})"
    return f"({e.op} {to_pddl(e.a)} {to_pddl(e.b)})"


def evaluate(e: Expr, env: Callable[[Ref], float]) -> float:
    """Evaluate ``e`` with ``env`` giving the value of every :class:`Ref`."""
    if isinstance(e, Num):
        return e.value
    if isinstance(e, Ref):
        return env(e)
    a, b = evaluate(e.a, env), evaluate(e.b, env)
    if e.op == "+":
        return a + b
    if e.op == "-":
        return a - b
    if e.op == "*":
        return a * b
    return a / b


def size(e: Expr) -> int:
    """Number of nodes of an expression tree."""
    return 1 if not isinstance(e, Op) else 1 + size(e.a) + size(e.b)


def cov_ref(i: int, j: int) -> Ref:
    i, j = min(i, j), max(i, j)
    return Ref(f"s{i + 1}{j + 1}")


def lft_affine_exprs(coef: Callable[[str, int, int], Expr]) -> tuple[list[list[Expr]], list[list[Expr]]]:
    """``N = A Sigma + B`` and ``M = C Sigma + D`` entry by entry (linear in the six fluents).

    ``coef(block, i, j)`` gives the coefficient expression of block ``a``/``b``/``c``/``d``.
    """

    def affine(blk_mul: str, blk_add: str, i: int, k: int) -> Expr:
        terms: list[Expr] = [mul(coef(blk_mul, i, m), cov_ref(m, k)) for m in range(3)]
        return add(total(terms), coef(blk_add, i, k))

    N = [[affine("a", "b", i, k) for k in range(3)] for i in range(3)]
    M = [[affine("c", "d", i, k) for k in range(3)] for i in range(3)]
    return N, M


def lft_quotient_exprs(N: Sequence[Sequence[Expr]], M: Sequence[Sequence[Expr]]) -> dict[str, Expr]:
    """The six entries of ``Sigma' = N M^-1`` with ``M^-1 = adj(M) / det(M)``.

    Cofactor adjugate: ``adj(M)_kj = (-1)^(j+k) minor_jk(M)``, so
    ``Sigma'_ij = sum_k N_ik adj(M)_kj / det(M)`` and ``det M = sum_k M_0k adj(M)_k0``.
    """

    def adj(k: int, j: int) -> Expr:
        r0, r1 = [r for r in range(3) if r != j]
        c0, c1 = [c for c in range(3) if c != k]
        pos, neg = mul(M[r0][c0], M[r1][c1]), mul(M[r0][c1], M[r1][c0])
        return sub(pos, neg) if (j + k) % 2 == 0 else sub(neg, pos)

    det = total([mul(M[0][k], adj(k, 0)) for k in range(3)])
    return {name: div(total([mul(N[i][k], adj(k, j)) for k in range(3)]), det) for name, i, j in COV_FLUENTS}


def lft_effect_exprs(coef: Callable[[str, int, int], Expr]) -> dict[str, Expr]:
    """Expressions of the six new covariance entries under ``Sigma' = (A Sigma + B)(C Sigma + D)^-1``
    in one go (every expression reads the pre-state only: PDDL effects are simultaneous)."""
    return lft_quotient_exprs(*lft_affine_exprs(coef))


#: Staging fluents of the two-stage covariance update: N = A Sigma + B and M = C Sigma + D.
STAGE_FLUENTS: tuple[str, ...] = tuple(f"{x}{i + 1}{j + 1}" for x in "nm" for i in range(3) for j in range(3))


def staged_quotient_exprs() -> dict[str, Expr]:
    """``Sigma' = N M^-1`` read from the staging fluents ``n11 .. m33``."""
    N = [[Ref(f"n{i + 1}{k + 1}") for k in range(3)] for i in range(3)]
    M = [[Ref(f"m{i + 1}{k + 1}") for k in range(3)] for i in range(3)]
    return lft_quotient_exprs(N, M)


def trace_effect_expr(coef: Callable[[str], Expr]) -> Expr:
    """``tr' = (a tr + b) / (c tr + 1)``."""
    tr = Ref("tr")
    return div(add(mul(coef("ta"), tr), coef("tb")), add(mul(coef("tc"), tr), Num(1.0)))


def trace_expr() -> Expr:
    return add(add(Ref("s11"), Ref("s22")), Ref("s33"))


# --------------------------------------------------------------------------- belief maps


def predict_lft(F: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Hamiltonian of ``Sigma' = F Sigma F^T + R``: ``[[F, R F^-T], [0, F^-T]]``."""
    F = np.asarray(F, dtype=float)
    FinvT = np.linalg.inv(F).T
    H = np.zeros((6, 6))
    H[:3, :3] = F
    H[:3, 3:] = np.asarray(R, dtype=float) @ FinvT
    H[3:, 3:] = FinvT
    return H


def update_lft(W: np.ndarray) -> np.ndarray:
    """Hamiltonian of ``Sigma+ = Sigma (W Sigma + I)^-1`` (information-form EKF update)."""
    H = np.eye(6)
    H[3:, :3] = np.asarray(W, dtype=float)
    return H


def normalise_lft(H: np.ndarray) -> np.ndarray:
    """Scale ``H`` (the map is invariant to scaling) so that ``det(D)`` has modulus 1."""
    d = abs(np.linalg.det(H[3:, 3:]))
    if not (d > 0 and math.isfinite(d)):
        return H
    return H / d ** (1.0 / 3.0)


# --------------------------------------------------------------------------- the model


@dataclass(frozen=True)
class StepData:
    """One belief step of an edge: its LFT (36 numbers, row-major 6x6) and trace coefficients."""

    lft: tuple[float, ...]
    trace: tuple[float, float, float]


@dataclass(frozen=True)
class EdgeData:
    """What one directed roadmap edge contributes to the encoding."""

    source: str
    target: str
    length: float
    steps: int
    lft: tuple[float, ...]  # 36 numbers, row-major [[A, B], [C, D]]
    trace: tuple[float, float, float]  # (a, b, c)
    step_data: tuple[StepData, ...]  # empty unless the per-step events need it
    battery: tuple[float, float] | None  # charge' = m * charge + q over the edge's duration
    #: chance constraint rows on the entry covariance: sum_c row[c] * s_c <= 1 (attachments.chance)
    chance: tuple[tuple[float, ...], ...] = ()
    #: trace-mode chance bound: tr <= chance_trace (inf: none)
    chance_trace: float = math.inf

    def __post_init__(self) -> None:
        if self.steps < 1 or (self.step_data and self.steps != len(self.step_data)):
            raise CompileError(f"edge {self.source}->{self.target}: steps must be >= 1 and match the step "
                               f"table, got {self.steps} and {len(self.step_data)}")
        if len(self.chance) > CHANCE_MAX_ROWS or any(len(r) != 6 for r in self.chance):
            raise CompileError(f"edge {self.source}->{self.target}: chance rows must be at most {CHANCE_MAX_ROWS} "
                               f"rows of 6 numbers, got {[len(r) for r in self.chance]}")
        if len(self.lft) != 36:
            raise CompileError(f"edge {self.source}->{self.target}: LFT needs 36 numbers, got {len(self.lft)}")

    def lft_value(self, name: str) -> float:
        """Value of static function ``name`` (``ca11`` ... ``cd33``) for this edge."""
        return _lft_entry(self.lft, name)


def _lft_index(name: str) -> int:
    """Row-major index in the 6x6 ``[[A, B], [C, D]]`` of coefficient ``name`` (``cb23``: B[1][2])."""
    blk = "abcd".index(name[1])
    i, j = int(name[2]) - 1, int(name[3]) - 1
    r0, c0 = (0, 0) if blk == 0 else (0, 3) if blk == 1 else (3, 0) if blk == 2 else (3, 3)
    return (r0 + i) * 6 + c0 + j


#: ``_lft_index`` of every name in :data:`LFT_NAMES` (the hot path of the compiler and grounding).
_LFT_INDEX: Mapping[str, int] = {n: _lft_index(n) for n in LFT_NAMES}


def _lft_entry(lft: Sequence[float], name: str) -> float:
    return float(lft[_LFT_INDEX[name]])


@dataclass(frozen=True)
class Model:
    """The numbers model: waypoints, edges with their belief/battery/time data, initial state."""

    domain_name: str
    waypoints: tuple[str, ...]  # sorted roadmap order (node index order)
    start: str
    goal: str
    edges: tuple[EdgeData, ...]  # sorted by (source index, target index)
    sigma0: tuple[tuple[float, float, float], ...]
    delta: float
    horizon_steps: int
    eta: float | None
    battery: tuple[float, float] | None  # (initial charge, threshold)
    options: CompileOptions
    battery_steps: int | None = None  # whole steps the battery lasts above its threshold
    battery_law: tuple[float, float] | None = None  # (k, c0) of d(charge)/dt = -k (c0 - charge)
    k_sigma: float | None = None  # the chance constraint's confidence (None: off)
    chance_dropped: int = 0  # roadmap edges dropped: no belief meets their chance constraint
    #: what robust sensing dropped (:func:`tmpgen.belief.belief.sensing_note`; "" when off or nothing)
    sensing_note: str = ""
    #: a tour (issue 27): ``(waypoint, eta)`` per visit (eta None: no bound at that visit), in the
    #: scenario's order; empty: the single-goal task
    visits: tuple[tuple[str, float | None], ...] = ()
    #: where a tour ends: a waypoint (``goal`` by default, ``""`` means it), or None: anywhere
    end: str | None = ""
    max_steps: int = field(init=False)
    to_goal: dict[str, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.battery_process and self.battery_law is None:
            raise CompileError("battery: 'process' needs the battery law (k, c0) in the numbers model, got None")
        if self.end == "":
            object.__setattr__(self, "end", self.goal)
        if self.visits and self.options.flavour != "numeric":
            raise CompileError(f"visits: a tour is compiled in the numeric flavour only (issue 27: PDDL+ is not "
                               f"done yet), got flavour {self.options.flavour!r}")
        object.__setattr__(self, "max_steps", max((e.steps for e in self.edges), default=1))
        # the look-ahead of the step bound: fewest steps to where the task ends (0 for "anywhere")
        to_end = ({w: 0 for w in self.waypoints} if self.end is None
                  else steps_to_goal(self.edges, self.end, self.step_bound + 1))
        object.__setattr__(self, "to_goal", to_end)

    @property
    def chance(self) -> bool:
        """The chance constraint is compiled in (``k_sigma`` is its confidence; off: None)."""
        return self.k_sigma is not None

    @property
    def battery_process(self) -> bool:
        """The battery is the paper's process + event (``options.battery == 'process'``, with a battery)."""
        return self.battery is not None and self.options.battery == "process"

    @property
    def step_bound(self) -> int:
        """Most steps a plan may take: the horizon, and the battery's steps when there is one
        (edge form only: in the process form the process and event carry the battery)."""
        if self.battery_steps is None or self.battery_process:
            return self.horizon_steps
        return min(self.horizon_steps, self.battery_steps)

    def need(self, e: EdgeData) -> int:
        """Fewest steps a plan needs once it takes edge ``e``: its steps plus the fewest steps from
        its target to the goal (capped at the bound + 1, so an edge that cannot finish in time or
        on the battery is never applicable)."""
        return min(e.steps + self.to_goal[e.target], self.step_bound + 1)

    @cached_property
    def chance_rows(self) -> int:
        """Chance rows every edge carries in the lifted files (the most any edge has; fewer are
        padded with zero rows, ``0 <= 1``).  Cached: the compiler asks once per edge (a scan of
        every edge each time made it quadratic, 33 s of a 65 s build at m = 400)."""
        return max((len(e.chance) for e in self.edges), default=0)

    @property
    def is_tour(self) -> bool:
        return bool(self.visits)

    @property
    def step_objects(self) -> tuple[str, ...]:
        return tuple(f"k{i}" for i in range(1, self.max_steps + 1))

    @property
    def trace0(self) -> float:
        return float(sum(self.sigma0[i][i] for i in range(3)))

    def plan(self, path: Sequence[str]) -> "Plan":
        """The plan that drives the waypoint ``path`` (start first) in this encoding: PDDL+, one
        ``goto_waypoint`` as soon as the previous edge is driven (``n Delta`` per edge of ``n``
        steps) and the final :data:`FINISH` at the arrival; numeric, one step per edge.  Raises
        :class:`CompileError` for a pair that is not an edge."""
        steps_of = {(e.source, e.target): e.steps for e in self.edges}
        timed = self.options.flavour == "pddl+"
        out: list[PlanStep] = []
        t = 0.0
        for i, (a, b) in enumerate(zip(path, path[1:])):
            if (a, b) not in steps_of:
                raise CompileError(f"path: {a} -> {b} is not an edge of the roadmap")
            out.append(PlanStep(round(t, 9) if timed else float(i), GOTO, (a.lower(), b.lower())))
            t += steps_of[(a, b)] * self.delta
        if timed:
            out.append(PlanStep(round(t, 9), FINISH, (path[-1].lower(),)))
        return Plan(tuple(out), timed=timed)


def simplify(e: Expr) -> Expr:
    """``e`` with constant sub-trees folded and ``0 * x``, ``x * 0``, ``0 + x``, ``x + 0`` removed
    (the ground form's zero coefficients); evaluation order and every other node unchanged."""
    if not isinstance(e, Op):
        return e
    a, b = simplify(e.a), simplify(e.b)
    if isinstance(a, Num) and isinstance(b, Num):
        return Num(evaluate(Op(e.op, a, b), lambda r: 0.0))
    zero = lambda x: isinstance(x, Num) and x.value == 0.0  # noqa: E731
    if e.op == "*" and (zero(a) or zero(b)):
        return Num(0.0)
    if e.op == "+" and zero(a):
        return b
    if e.op in "+-" and zero(b):
        return a
    return Op(e.op, a, b)


def chance_violations(model: "Model", path: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    """The edges of ``path`` (``(source, target)`` names, in order) whose chance rows fail at the
    covariance the encoding brings to them (``sigma0`` through the edges' LFT maps): what the
    PDDL's ``goto_waypoint`` preconditions would refuse; unknown edges end the check."""
    by = {(e.source, e.target): e for e in model.edges}
    S = np.asarray(model.sigma0, dtype=float)
    bad = []
    for key in path:
        e = by.get(tuple(key))  # type: ignore[arg-type]
        if e is None:
            break
        v = np.array([S[i, j] for _, i, j in COV_FLUENTS])
        if e.chance and float(np.max(np.asarray(e.chance) @ v)) > 1.0:
            bad.append((e.source, e.target))
        S = apply_lft_matrix(np.asarray(e.lft, dtype=float), S)
    return bad


def _as_tuple(a: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(a, dtype=float).ravel())


def step_lft(F: np.ndarray, R: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Hamiltonian of one EKF step: predict with (F, R), then the update with information W."""
    return normalise_lft(update_lft(W) @ predict_lft(F, R))


def edge_data_from_belief(source: str, target: str, eb: Any, battery: tuple[float, float] | None,
                          with_steps: bool = False, chance: Any = None) -> EdgeData:
    """:class:`EdgeData` of one edge from the belief layer's ``EdgeBelief`` (duck-typed).

    Reads ``length``, ``n_steps``, ``A, B, C, D`` (the edge map), ``trace_coeffs`` and, with
    ``with_steps``, per step ``F, R, W, trace_coeffs``; the step maps are :func:`step_lft`.
    ``chance``: the edge's ``attachments.chance.EdgeChance`` (``rows``, ``trace_bound``) or None.
    """
    H = np.block([[eb.A, eb.B], [eb.C, eb.D]])
    steps: tuple[StepData, ...] = ()
    if with_steps:
        steps = tuple(StepData(_as_tuple(step_lft(st.F, st.R, st.W)), _triple(st.trace_coeffs))
                      for st in eb.steps)
    rows: tuple[tuple[float, ...], ...] = ()
    bound = math.inf
    if chance is not None:
        rows = tuple(tuple(float(v) for v in r) for r in np.asarray(chance.rows, dtype=float))
        bound = float(chance.trace_bound)
    return EdgeData(source, target, float(eb.length), int(eb.n_steps), _as_tuple(H),
                    tuple(float(v) for v in eb.trace_coeffs), steps, battery, rows, bound)  # type: ignore[arg-type]


def _triple(values: Sequence[float]) -> tuple[float, float, float]:
    a, b, c = (float(v) for v in values)
    return a, b, c


def steps_to_goal(edges: Sequence[EdgeData], goal: str, cap: int) -> dict[str, int]:
    """Fewest belief steps from every waypoint to ``goal`` (:func:`tmpgen.graph.arc_distances` to it,
    weights = steps); waypoints that cannot reach it get ``cap``."""
    nodes = {goal, *(e.source for e in edges), *(e.target for e in edges)}
    dist = arc_distances(((e.source, e.target, e.steps) for e in edges), [(goal, 0)], to_seeds=True)
    return {v: min(dist.get(v, cap), cap) for v in sorted(nodes)}


def battery_steps(time_to_threshold: float, delta: float) -> int | None:
    """Whole steps the battery lasts: the charge depends only on the moving time (the solution of
    ``d(charge)/dt = -k (c0 - charge)``), so it stays >= threshold iff the plan's steps are at
    most ``floor(t_thr / Delta)`` with ``t_thr = ln((c0 - thr)/(c0 - charge0)) / k``; ``None``
    when it never drains (``k = 0``)."""
    if math.isinf(time_to_threshold):
        return None
    return int(math.floor(time_to_threshold / delta + 1e-9))


def arrival_threshold(delta: float) -> float:
    """``reached`` fires at ``togo <= arrival_threshold(Delta)`` (``togo`` counts steps):
    ``ARRIVAL_SLACK_TIME / Delta``, i.e. ``ARRIVAL_SLACK_TIME`` before ``n Delta`` in continuous time."""
    return ARRIVAL_SLACK_TIME / float(delta)


def horizon_steps(horizon: float, delta: float) -> int:
    """Whole belief steps that fit in the horizon: ``floor(T / Delta)`` (1e-9 tolerance)."""
    return int(math.floor(horizon / delta + 1e-9))


def battery_edge_effect(k: float, c0: float, duration: float) -> tuple[float, float]:
    """Exact per-edge battery map of ``d(charge)/dt = -k (c0 - charge)`` over ``duration``.

    The solution ``charge(t) = c0 - (c0 - charge) e^{k t}`` is linear in the initial charge:
    ``charge' = m charge + q`` with ``m = e^{k t}``, ``q = c0 (1 - e^{k t})``.
    """
    m = math.exp(k * duration)
    return m, c0 * (1.0 - m)


# --------------------------------------------------------------------------- PDDL schema
# A tiny model of conditions, effects and transitions, shared by the PDDL renderer and the UP builder
# (tmpgen.compiler.render, tmpgen.compiler.up_problem), so the files and the UP problem cannot drift apart.


@dataclass(frozen=True)
class Atom:
    pred: str
    args: tuple[str, ...] = ()

    def pddl(self) -> str:
        return f"({' '.join((self.pred, *self.args))})"


@dataclass(frozen=True)
class Not:
    atom: Atom

    def pddl(self) -> str:
        return f"(not {self.atom.pddl()})"


@dataclass(frozen=True)
class Cmp:
    op: str  # < <= > >= =
    a: Expr
    b: Expr

    def pddl(self) -> str:
        return f"({self.op} {to_pddl(self.a)} {to_pddl(self.b)})"


Cond = Union[Atom, Not, Cmp]


@dataclass(frozen=True)
class Add:
    atom: Atom

    def pddl(self) -> str:
        return self.atom.pddl()


@dataclass(frozen=True)
class Del:
    atom: Atom

    def pddl(self) -> str:
        return f"(not {self.atom.pddl()})"


@dataclass(frozen=True)
class Assign:
    target: Ref
    value: Expr
    kind: str = "assign"  # assign | increase | decrease

    def pddl(self) -> str:
        return f"({self.kind} {to_pddl(self.target)} {to_pddl(self.value)})"


@dataclass(frozen=True)
class Rate:
    """Continuous effect of a process: d(target)/dt = rate (``(increase target (* #t rate))``)."""

    target: Ref
    rate: Expr
    kind: str = "increase"  # or decrease: d(target)/dt = -rate

    def pddl(self) -> str:
        return f"({self.kind} {to_pddl(self.target)} (* #t {to_pddl(self.rate)}))"


Effect = Union[Add, Del, Assign, Rate]


@dataclass(frozen=True)
class Transition:
    kind: str  # action | process | event
    name: str
    params: tuple[tuple[str, str], ...]  # (?name, type)
    conds: tuple[Cond, ...]
    effects: tuple[Effect, ...]

    def params_pddl(self) -> str:
        return " ".join(f"{p} - {t}" for p, t in self.params)

    def precondition_pddl(self) -> str:
        return _conj([c.pddl() for c in self.conds])

    def effect_lines(self) -> list[str]:
        return [e.pddl() for e in self.effects]


@dataclass(frozen=True)
class Signature:
    name: str
    params: tuple[tuple[str, str], ...] = ()

    def pddl(self) -> str:
        inner = " ".join((self.name, *(f"{p} - {t}" for p, t in self.params)))
        return f"({inner})"


@dataclass(frozen=True)
class DomainSchema:
    name: str
    requirements: tuple[str, ...]
    types: tuple[str, ...]
    constants: tuple[tuple[str, tuple[str, ...]], ...]  # (type, names)
    predicates: tuple[Signature, ...]
    functions: tuple[Signature, ...]
    transitions: tuple[Transition, ...]  # actions, then processes, then events

    def __post_init__(self) -> None:
        order = {"action": 0, "process": 1, "event": 2}
        keys = [order[t.kind] for t in self.transitions]
        if keys != sorted(keys):
            raise ValueError("transitions must be actions, then processes, then events (UP's reader needs it)")


@dataclass(frozen=True)
class ProblemSchema:
    name: str
    domain: str
    init_atoms: tuple[Atom, ...]
    init_values: tuple[tuple[Ref, float], ...]
    goal: tuple[Cond, ...]
    metric: Ref | None  # minimize this fluent (``Ref("total-time")``: the makespan)
    objects: tuple[tuple[str, tuple[str, ...]], ...] = ()  # (type, names): problem objects (portable)

    def init_lines(self) -> list[str]:
        lines = [a.pddl() for a in self.init_atoms]
        lines += [f"(= {to_pddl(r)} {format_number(v)})" for r, v in self.init_values]
        return lines

    def goal_pddl(self) -> str:
        return _conj([c.pddl() for c in self.goal])

    def metric_pddl(self) -> str:
        return "" if self.metric is None else to_pddl(self.metric)


def _conj(parts: list[str]) -> str:
    if not parts:
        return "(and)"
    if len(parts) == 1:
        return parts[0]
    return "(and " + " ".join(parts) + ")"
