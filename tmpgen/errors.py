"""The one exception family of tmpgen.

Every error tmpgen raises on purpose derives from :class:`TmpgenError`, mixed with the
stdlib exception a Python user would expect (``ValueError`` for bad input, ``FileNotFoundError``
for missing files, ...), so ``except ValueError`` keeps working.  The CLI turns them into
``click.ClickException`` at its edge only.
"""

from __future__ import annotations


class TmpgenError(Exception):
    """Base class of every error tmpgen raises on purpose."""


class ScenarioError(TmpgenError, ValueError):
    """A scenario file (or a value in it) is invalid.

    The message always names the file, the field path and the offending value, e.g.
    ``corridor.yaml: sensor.range: must be > 0, got -3``.
    """

    def __init__(self, source: str, field: str, message: str):
        self.source = source
        self.field = field
        self.detail = message
        prefix = f"{source}: " if source else ""
        where = f"{field}: " if field else ""
        super().__init__(f"{prefix}{where}{message}")


class NameError_(TmpgenError, ValueError):
    """A name that would become a PDDL identifier is not a valid one."""


class SamplingError(TmpgenError, RuntimeError):
    """The sampler could not build a usable roadmap (e.g. start and goal not connected)."""


class CompileError(TmpgenError, ValueError):
    """Bad compiler options or inputs."""


class PlannerError(TmpgenError, RuntimeError):
    """The planner failed (crash, grammar error, timeout, bad output) -- never 'unsolvable'."""


class ValidationError(TmpgenError, ValueError):
    """A plan or a planning problem could not be validated (bad plan file, unknown action...)."""
