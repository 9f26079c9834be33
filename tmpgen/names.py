"""Names are a type: scenario names that become PDDL identifiers are checked here.

A :class:`Name` is a ``str`` that is guaranteed to be a safe PDDL identifier: letters, digits,
``_`` and ``-``, starting with a letter, and not a PDDL keyword.  Names are compared
case-insensitively by PDDL, so :func:`check_unique` refuses two names that differ only by case.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from .errors import NameError_, excerpt

_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")  # used with fullmatch: no trailing newline

#: Words that PDDL (up to PDDL+ 2.1 and the ENHSP / VAL grammars) reserves.
PDDL_KEYWORDS = frozenset(
    """
    define domain problem requirements types constants predicates functions action process event
    durative-action parameters precondition condition effect duration objects init goal metric
    and or not imply exists forall when either at over all start end increase decrease assign
    scale-up scale-down minimize maximize total-time number object preference is-violated
    """.split()
)


class Name(str):
    """A checked PDDL identifier (a ``str`` subclass: it prints as itself)."""

    __slots__ = ()

    def __new__(cls, value: object, *, what: str = "name") -> "Name":
        if not isinstance(value, str):
            raise NameError_(f"{what}: must be a string, got {excerpt(value)}")
        if not _IDENT.fullmatch(value):
            raise NameError_(
                f"{what}: {excerpt(value)} is not a valid PDDL identifier "
                "(letters, digits, '_' and '-', starting with a letter)"
            )
        if value.lower() in PDDL_KEYWORDS:
            raise NameError_(f"{what}: {excerpt(value)} is a PDDL keyword")
        return super().__new__(cls, value)


def check_unique(names: Iterable[str], *, what: str = "names") -> None:
    """Refuse duplicate names (PDDL identifiers are case-insensitive)."""
    seen: dict[str, str] = {}
    for n in names:
        key = n.lower()
        if key in seen:
            raise NameError_(f"{what}: {excerpt(n)} clashes with {excerpt(seen[key])} (PDDL names ignore case)")
        seen[key] = n
