"""Golden texts compared token by token: words exactly, numbers within a stated tolerance.

The PDDL tmpgen writes holds numbers computed through BLAS and LAPACK (EKF products, the chance
rows' Cholesky factors and their merge).  Their last bits depend on the CPU and on the kernel
OpenBLAS picks for it (``OPENBLAS_CORETYPE``), so a golden file compared as text passes only on
the machine that wrote it.  Here every decimal number is compared with

    |a - b| <= REL_TOL * max(|a|, |b|) + ABS_TOL

and everything else (names, parentheses, the order of lines) must match exactly.

Why these bounds: the EKF tables agree across kernels to about 1e-15 relative; the chance-row
merge amplifies their last bits to at most 3.8e-10 relative (measured across the Haswell and
Sandybridge kernels).  ``REL_TOL = 1e-7`` is 250x that; an encoding change that moves a
number by less than that is below anything the planner or the validator can see.  ``ABS_TOL``
covers numbers that are zero up to rounding (1e-17 against 0).
"""

from __future__ import annotations

import math
import re

REL_TOL = 1e-7
ABS_TOL = 1e-12

# a decimal number standing alone: not a digit inside a name (wp1, cov11, e-12 in a word)
_NUMBER = re.compile(r"(?<![\w.\-])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])")


def tokens(text: str) -> list[str | float]:
    """``text`` as alternating word runs (str) and numbers (float), in order."""
    out: list[str | float] = []
    pos = 0
    for m in _NUMBER.finditer(text):
        out.append(text[pos:m.start()])
        out.append(float(m.group()))
        pos = m.end()
    out.append(text[pos:])
    return out


def _line_of(text: str, index: int) -> str:
    """The line of ``text`` that holds the ``index``-th token, for the failure message."""
    pos, n = 0, 0
    for m in _NUMBER.finditer(text):
        n += 2
        if n > index:
            pos = m.start()
            break
    else:
        pos = len(text)
    start = text.rfind("\n", 0, pos) + 1
    end = text.find("\n", pos)
    return text[start:end if end >= 0 else len(text)][:200]


def difference(actual: str, expected: str, *, rel_tol: float = REL_TOL, abs_tol: float = ABS_TOL) -> str | None:
    """None when ``actual`` matches ``expected`` (words exactly, numbers within tolerance), else
    a one-line description of the first difference."""
    a, e = tokens(actual), tokens(expected)
    for i, (x, y) in enumerate(zip(a, e)):
        if isinstance(x, float) and isinstance(y, float):
            if abs(x - y) > rel_tol * max(abs(x), abs(y)) + abs_tol or math.isnan(x) != math.isnan(y):
                return f"number {x!r} != {y!r} (beyond rel {rel_tol:g}) in: {_line_of(expected, i)}"
        elif x != y:
            return f"text differs at: {_line_of(actual, i)!r} (expected {_line_of(expected, i)!r})"
    if len(a) != len(e):
        return f"lengths differ: {len(a)} tokens against {len(e)} expected"
    return None
