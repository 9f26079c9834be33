"""The one :class:`Status` of a planner run, its exit codes and its mapping to and from
unified-planning's ``PlanGenerationResultStatus``.

Every planner path (ENHSP on tmpgen's text, ENHSP through UP's PDDLWriter, the exact planner,
the battery pre-check) ends in one of these values; ``tmpgen solve`` exits with
:attr:`Status.exit_code`.  This module imports nothing from unified-planning at import time (the
exact search uses :class:`Status` without UP); the two mapping functions import it when called.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import Enum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from unified_planning.engines import PlanGenerationResultStatus


class Status(str, Enum):
    """What happened, one value per failure mode (``str``: it serialises as itself)."""

    SOLVED = "solved"              #: a plan was found (and validated, when validation ran)
    INVALID = "invalid"            #: a plan was found but validation rejected it
    FRAGILE = "fragile"            #: valid in the model, but its simulated execution breaks its promise
    UNSOLVABLE = "unsolvable"      #: proven that no plan exists (ENHSP's clean output, the exact search)
    TIMEOUT = "timeout"            #: killed by tmpgen's timeout
    MEMORY = "memory"              #: java.lang.OutOfMemoryError, or the exact search's label cap
    GRAMMAR = "grammar"            #: ENHSP rejected the PDDL (syntax error, invalid predicate...)
    CRASH = "crash"                #: a Java exception or a non-zero exit code
    KILLED = "killed"              #: the planner died from a signal tmpgen did not send
    BAD_OUTPUT = "bad-output"      #: output tmpgen cannot read (truncated or malformed plan...)
    ERROR = "error"                #: bad input, no Java, ...

    @property
    def exit_code(self) -> int:
        """0 solved (and valid), 1 error, 2 no plan exists, 3 timeout/resource limit, 4 invalid,
        5 fragile (valid in the model, its executed eta or collision rate breaks the plan's promise)."""
        return EXIT_CODES[self]


EXIT_CODES: Mapping[Status, int] = {
    Status.SOLVED: 0,
    Status.UNSOLVABLE: 2,
    Status.TIMEOUT: 3,
    Status.MEMORY: 3,
    Status.INVALID: 4,
    Status.FRAGILE: 5,
    Status.GRAMMAR: 1,
    Status.CRASH: 1,
    Status.KILLED: 1,
    Status.BAD_OUTPUT: 1,
    Status.ERROR: 1,
}


def to_up_status(status: Status, *, optimal: bool = False) -> "PlanGenerationResultStatus":
    """UP's status of ``status``: SOLVED -> SOLVED_SATISFICING (SOLVED_OPTIMALLY with ``optimal``),
    UNSOLVABLE -> UNSOLVABLE_PROVEN, TIMEOUT -> TIMEOUT, MEMORY -> MEMOUT, every failure of the
    planner itself (grammar, crash, killed, bad output, error) -> INTERNAL_ERROR; INVALID and
    FRAGILE (a validator's verdicts, never a planner's) -> INTERNAL_ERROR too."""
    from unified_planning.engines import PlanGenerationResultStatus as PGS

    if status is Status.SOLVED:
        return PGS.SOLVED_OPTIMALLY if optimal else PGS.SOLVED_SATISFICING
    return {Status.UNSOLVABLE: PGS.UNSOLVABLE_PROVEN, Status.TIMEOUT: PGS.TIMEOUT,
            Status.MEMORY: PGS.MEMOUT}.get(status, PGS.INTERNAL_ERROR)


def from_up_status(status: "PlanGenerationResultStatus") -> Status:
    """tmpgen's status of a UP status: both SOLVED_* -> SOLVED, UNSOLVABLE_PROVEN -> UNSOLVABLE,
    TIMEOUT, MEMOUT -> MEMORY, anything else (INTERNAL_ERROR, UNSUPPORTED_PROBLEM,
    UNSOLVABLE_INCOMPLETELY, INTERMEDIATE) -> ERROR."""
    from unified_planning.engines import PlanGenerationResultStatus as PGS

    return {PGS.SOLVED_OPTIMALLY: Status.SOLVED, PGS.SOLVED_SATISFICING: Status.SOLVED,
            PGS.UNSOLVABLE_PROVEN: Status.UNSOLVABLE, PGS.TIMEOUT: Status.TIMEOUT,
            PGS.MEMOUT: Status.MEMORY}.get(status, Status.ERROR)
