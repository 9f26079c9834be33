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


class InputFileError(TmpgenError, ValueError):
    """An input file was refused before parsing: not a regular file, too large, unreadable.

    ``str(exc)`` is the bare reason (``is a directory, not a file``); the reader that called
    :func:`tmpgen.fileio.read_input` puts the file and field in front of it.
    """


class OutputError(TmpgenError, OSError):
    """An output could not be written (disk full, read-only file system, a path under a file, a
    directory another run holds); nothing of the set was published."""


class ArgumentError(TmpgenError, TypeError):
    """A public function (``tmpgen.compile``, ``tmpgen.solve``, ...) was given an argument of the
    wrong type; the message names the function, the argument, what it takes and what it got:
    ``compile: scenario: expected a Scenario (tmpgen.load_scenario), got None``."""


class OptionError(TmpgenError, ValueError):
    """A numeric option is out of its range (``timeout=-1``, ``memory_mb=0``).

    ``detail`` is the message without the function and the option's name (``must be a finite
    number of seconds > 0, got -1``): the CLI puts the option's flag in front of it instead.
    """

    def __init__(self, where: str, name: str, detail: str):
        self.where = where
        self.name = name
        self.detail = detail
        super().__init__(f"{where}: {name}: {detail}" if where else f"{name}: {detail}")


class _Full(Exception):
    pass


def excerpt(value: object, limit: int | None = None) -> str:
    """``repr(value)`` cut to about ``limit`` characters (``limits.EXCERPT``), without walking more
    of ``value`` than the excerpt shows.

    Error messages quote values through this: a YAML alias bomb is a tree of 10^9 nodes that
    shares its branches (repr would expand all of them), a 50 MB string would give a 50 MB
    message, a file read as one YAML string (``extends: /etc/passwd``) would be printed whole.
    """
    from .limits import EXCERPT

    limit = EXCERPT if limit is None else limit
    out: list[str] = []
    room = [limit]

    def emit(text: str) -> None:
        out.append(text[: room[0]])
        room[0] -= len(text)
        if room[0] <= 0:
            raise _Full

    def walk(v: object) -> None:
        if isinstance(v, str):
            emit(repr(v[: limit + 1]) if len(v) > limit else repr(v))
        elif isinstance(v, dict):
            emit("{")
            for i, (k, x) in enumerate(v.items()):
                emit(", " if i else "")
                walk(k)
                emit(": ")
                walk(x)
            emit("}")
        elif isinstance(v, (list, tuple)):
            emit("[" if isinstance(v, list) else "(")
            for i, x in enumerate(v):
                emit(", " if i else "")
                walk(x)
            emit("]" if isinstance(v, list) else ")")
        elif isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 64:
            emit(f"<an integer of {v.bit_length()} bits>")
        else:
            emit(repr(v))

    try:
        walk(value)
    except _Full:
        return "".join(out) + "..."
    except RecursionError:  # a self-containing list: nothing more to show
        return "".join(out) + "..."
    return "".join(out)
