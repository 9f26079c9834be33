"""The portable profile's numbers (issue 26): plain decimals in every file tmpgen or unified-planning writes
for another planner, and the chance rows rounded in the sound direction (a rounded row is never weaker than
the exact one on any covariance)."""

from __future__ import annotations

import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tmpgen.compiler.compiler import Compiled, compile
from tmpgen.compiler.encoding import PORTABLE_DIGITS, CompileOptions, format_number, portable_chance_row, significant_down
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path
from tmpgen.solve import plain_decimal, plain_pddl_numbers

_CACHE: dict[tuple, Compiled] = {}
#: a number token of a PDDL file: after "(= (f a b) " or in an expression
_NUMBER = re.compile(r"(?<![\w?-])-?\d[\w.+-]*")
_PLAIN = re.compile(r"-?\d+(\.\d+)?")


def safe(belief: str = "covariance", flavour: str = "numeric", portable: bool = True) -> Compiled:
    """The small corridor (``--poses 14``) with the chance constraint on (the safe default)."""
    key = (belief, flavour, portable)
    if key not in _CACHE:
        path = resolve_scenario_path("corridor")
        _CACHE[key] = compile(load_scenario(path).with_planning(poses=14),
                              options=CompileOptions(belief=belief, flavour=flavour, portable=portable),
                              scenario_path=str(path))
    return _CACHE[key]


def numbers(text: str) -> list[str]:
    body = "\n".join(line for line in text.splitlines() if not line.lstrip().startswith(";"))
    return _NUMBER.findall(body)


@pytest.mark.parametrize("belief,flavour", [("covariance", "numeric"), ("trace", "numeric"), ("covariance", "pddl+")])
def test_portable_files_have_plain_decimals_only(belief: str, flavour: str) -> None:
    c = safe(belief, flavour)
    assert c.model.chance
    for text in (c.domain_text, c.problem_text):
        found = numbers(text)
        bad = [w for w in found if not _PLAIN.fullmatch(w)]
        assert found and not bad, bad[:5]
    digits = [len(w.lstrip("-").replace(".", "").lstrip("0")) for w in numbers(c.problem_text)]
    assert max(digits) <= PORTABLE_DIGITS


def test_unified_planning_writes_plain_decimals_under_tmpgen(tmp_path: Path) -> None:
    """What up-lpg hands LPG: UP's PDDLWriter on the UP problem; under ``plain_pddl_numbers`` no
    exponent (UP 1.3 alone writes ``7.59822e-05``), and UP's method is back afterwards."""
    from unified_planning.io import PDDLWriter
    from unified_planning.io.pddl_writer import ConverterToPDDLString

    problem = safe().up_problem
    original = ConverterToPDDLString.walk_real_constant
    plain_raw = PDDLWriter(problem).get_problem()
    assert re.search(r"\de-0\d", plain_raw), "UP writes exponents on its own (the reason for the patch)"
    with plain_pddl_numbers(), plain_pddl_numbers():  # re-entrant
        text = PDDLWriter(problem).get_problem() + PDDLWriter(problem).get_domain()
    assert ConverterToPDDLString.walk_real_constant is original
    bad = [w for w in numbers(text) if not _PLAIN.fullmatch(w)]
    assert not bad, bad[:5]


@pytest.mark.parametrize("value,text", [(Fraction("0.0000759822"), "0.0000759822"), (Fraction(-13, 200000), "-0.000065"),
                                        (Fraction(10), "10"), (Fraction(0), "0"), (Fraction(1, 3), "0.3333333333")])
def test_plain_decimal(value: Fraction, text: str) -> None:
    assert plain_decimal(value) == text


# --------------------------------------------------------------------------- sound rounding

_DIAG = {0: (0, 0), 1: (0, 1), 2: (0, 2), 3: (1, 1), 4: (1, 2), 5: (2, 2)}


def row_value(row: tuple[float, ...] | list[Fraction], S: list[list[Fraction]]) -> Fraction:
    """``sum_c row_c s_c`` over s11 s12 s13 s22 s23 s33, exactly."""
    return sum((Fraction(v) * S[i][j] for v, (i, j) in zip(row, _DIAG.values())), Fraction(0))


def printed(row: tuple[float, ...]) -> list[Fraction]:
    """The rationals the planner reads: the decimals the files print."""
    return [Fraction(format_number(v)) for v in row]


coefficient = st.one_of(st.floats(-1e3, 1e3, allow_nan=False), st.floats(-1e-6, 1e-6, allow_nan=False),
                        st.sampled_from([0.0, 1.0, -1.0, 1 / 3, 9.999999999, 1e-12]))
matrix = st.lists(st.floats(-10, 10, allow_nan=False), min_size=9, max_size=9)


@settings(max_examples=400, deadline=None)
@given(st.tuples(*[coefficient] * 6), matrix, st.integers(3, 8))
@example((1.928520822713568, 0.03187296679340172, -0.22973264516406627, 0.5, 0.7777777777, 1e-9),
         [1, 1, 0, 1, 1, 0, 1, 1, 0], 6)  # rank one, |s_ij| = (s_ii + s_jj)/2: the bound is tight
@example((1.0, -1.0000004, 0.0, 1.0, 0.0, 1.0), [1, -1, 0, 1, -1, 0, 0, 0, 0], 6)
def test_rounded_row_is_never_weaker(row: tuple[float, ...], a: list[float], digits: int) -> None:
    """For a random PSD covariance ``Sigma = A A^T`` (exact rationals of the floats): the rounded row's
    value is at least the exact row's, so ``rounded . s <= 1`` implies ``exact . s <= 1``; and scaled
    onto the rounded row's boundary, the exact row holds there."""
    rounded = portable_chance_row(row, digits)
    A = [[Fraction(a[3 * i + k]) for k in range(3)] for i in range(3)]
    S = [[sum((A[i][k] * A[j][k] for k in range(3)), Fraction(0)) for j in range(3)] for i in range(3)]
    exact_v, rounded_v = row_value(row, S), row_value(printed(rounded), S)
    assert rounded_v >= exact_v
    if rounded_v > 0:  # Sigma scaled so the rounded row holds with equality
        assert exact_v / rounded_v <= 1
    assert all(len(format_number(v).lstrip("-").replace(".", "").lstrip("0")) <= digits + 1 for v in rounded)


def test_rounded_rows_of_a_compiled_task_dominate_the_exact_ones() -> None:
    """Every chance row of the small corridor: the error matrix (rounded - exact, off-diagonals halved)
    is diagonally dominant with a non-negative diagonal (hence PSD), in exact arithmetic; and the
    rounding costs little (the rounded rows are within 1e-4 of the exact ones, relative to the row)."""
    exact, rounded = safe(portable=False).model, safe().model
    assert [e.source + e.target for e in exact.edges] == [e.source + e.target for e in rounded.edges]
    rows = 0
    for ee, er in zip(exact.edges, rounded.edges):
        assert len(ee.chance) == len(er.chance)
        for g, h in zip(ee.chance, er.chance):
            err = [p - Fraction(v) for p, v in zip(printed(h), g)]
            e11, e12, e13, e22, e23, e33 = err
            assert e11 >= (abs(e12) + abs(e13)) / 2 and e22 >= (abs(e12) + abs(e23)) / 2 \
                and e33 >= (abs(e13) + abs(e23)) / 2
            assert float(max(abs(x) for x in err)) <= 1e-4 * max(abs(v) for v in g)
            rows += 1
        assert significant_down(ee.chance_trace) <= ee.chance_trace
    assert rows > 100


def test_rounded_rows_hold_on_the_exact_beliefs_they_admit() -> None:
    """The reachable covariances of the small corridor: along every edge out of the start, an entry
    covariance the rounded rows admit is admitted by the exact rows."""
    exact, rounded = safe(portable=False).model, safe().model
    S = np.asarray(exact.sigma0, dtype=float)
    v = np.array([S[0, 0], S[0, 1], S[0, 2], S[1, 1], S[1, 2], S[2, 2]])
    for ee, er in zip(exact.edges, rounded.edges):
        if er.chance and float(np.max(np.asarray(er.chance) @ v)) <= 1.0:
            assert float(np.max(np.asarray(ee.chance) @ v)) <= 1.0 + 1e-12
