"""The argument checks at the entry of the public API (``tmpgen.compile``, ``solve``, ``validate``,
``run``, ``load_scenario``), and of the CLI options that are the same arguments.

One home per check: ``tmpgen.solve(c, timeout=-1)`` and ``tmpgen solve --timeout -1`` are refused
by the same function in the same words (the CLI's callbacks, :func:`tmpgen.cli.common.api_option`
and ``positive_finite``, call these and put the flag in front of :attr:`OptionError.detail`).

A wrong type is an :class:`~tmpgen.errors.ArgumentError` (a ``TypeError``), a number out of its
range an :class:`~tmpgen.errors.OptionError` (a ``ValueError``); both are one line naming the
function, the argument, what it takes and what it got (the value cut to an excerpt).
Import-light: only the standard library and :mod:`tmpgen.errors`.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from .errors import ArgumentError, OptionError, excerpt

#: The smallest Java heap (``-Xmx``, MiB) ``solve`` / ``run`` / ``tmpgen solve --memory-mb`` take.
MEMORY_MB_MIN = 16


def given(value: object) -> str:
    """What a caller passed, for a message: ``None``, ``int 123``, ``str 'garbage'`` (cut)."""
    return "None" if value is None else f"{type(value).__name__} {excerpt(value, 60)}"


def check_type(where: str, name: str, value: object, expected: type | tuple[type, ...], what: str, *,
               optional: bool = False) -> None:
    """Refuse ``value`` unless it is an instance of ``expected`` (or None when ``optional``);
    ``what`` says what the argument takes, in words (``a Scenario (tmpgen.load_scenario)``)."""
    if optional and value is None:
        return
    if not isinstance(value, expected) or (isinstance(value, bool) and bool not in _types(expected)):
        raise _wrong(where, name, what, value, optional)


def _types(expected: type | tuple[type, ...]) -> tuple[type, ...]:
    return expected if isinstance(expected, tuple) else (expected,)


def _wrong(where: str, name: str, what: str, value: object, optional: bool) -> ArgumentError:
    return ArgumentError(f"{where}: {name}: expected {what}{' or None' if optional else ''}, got {given(value)}")


def check_positive(where: str, name: str, value: Any, *, unit: str = "", at_least: float | None = None,
                   optional: bool = False) -> Any:
    """``value`` if it is a finite number > 0 (and >= ``at_least``): ``inf``, ``nan``, ``-1`` are
    refused before anything runs, and so is a tiny value that would turn a loop over steps into a
    time bomb.  ``unit`` reads after "number" (``" of seconds"``)."""
    if optional and value is None:
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise _wrong(where, name, f"a number{unit}", value, optional)
    what = f"a finite number{unit} > 0" + (f" and >= {at_least:g}" if at_least is not None else "")
    v = float(value)
    if not (v > 0 and math.isfinite(v)) or (at_least is not None and v < at_least):
        raise OptionError(where, name, f"must be {what}, got {value!r}")
    return value


def check_count(where: str, name: str, value: Any, *, at_least: int, unit: str = "",
                optional: bool = False) -> Any:
    """``value`` if it is an integer >= ``at_least`` (a bool or a float is not one)."""
    if optional and value is None:
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise _wrong(where, name, f"an integer{unit}", value, optional)
    if value < at_least:
        raise OptionError(where, name, f"must be an integer{unit} >= {at_least}, got {value!r}")
    return value


def check_timeout(value: Any, where: str = "solve") -> Any:
    """The planner's time limit (None: no limit): a finite number of seconds > 0."""
    return check_positive(where, "timeout", value, unit=" of seconds", optional=True)


def check_memory_mb(value: Any, where: str = "solve") -> Any:
    """The Java heap limit (None: the default): an integer of MiB >= :data:`MEMORY_MB_MIN`."""
    return check_count(where, "memory_mb", value, at_least=MEMORY_MB_MIN, unit=" of MiB", optional=True)


#: The execution check's defaults (``tmpgen solve`` / ``tmpgen validate`` ``--runs``, ``--seed``,
#: ``--promise``; ``validate()``/``run()`` the same; :class:`tmpgen.check.execution.ExecutionCheck`):
#: a few hundred runs (well under a second on the bundled tasks), seed 0 (the streams of
#: ``tmpgen simulate --seed 0``), and the confidence of arriving within eta a VALID plan
#: promises, 0.95 (the issue's floor).
EXECUTE_RUNS = 200
EXECUTE_SEED = 0
PROMISE = 0.95

#: The roadmap's growth where the belief needs it, by default (``tmpgen solve --densify N
#: --densify-time S``; ``run(densify=..., densify_time=...)``; :func:`tmpgen.densify.densify_compiled`):
#: when the chance constraint leaves no safe route on the sampled roadmap, up to this many poses
#: are added, in rounds, while the next round, as long as the one before, would end within this
#: many seconds (the first round always runs, and a round that starts finishes).  ``--densify 0`` keeps the roadmap as sampled.
DENSIFY_POSES = 40
DENSIFY_SECONDS = 10.0

#: The most Monte Carlo runs one simulation summary holds (``tmpgen simulate --runs``, the
#: execution check's ``runs``; :data:`tmpgen.check.execution.MAX_RUNS`).
MAX_RUNS = 1_000_000


def check_runs(value: Any, where: str = "validate") -> Any:
    """Monte Carlo runs of the execution check: an integer in [1, :data:`MAX_RUNS`]."""
    check_count(where, "runs", value, at_least=1)
    if value > MAX_RUNS:
        raise OptionError(where, "runs", f"must be an integer >= 1 and <= {MAX_RUNS}, got {value!r}")
    return value


def check_promise(value: Any, where: str = "validate") -> Any:
    """The confidence of arrival within eta a plan promises: a number in (0, 1]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise _wrong(where, "promise", "a probability (a number in (0, 1])", value, False)
    v = float(value)
    if not (0 < v <= 1):
        raise OptionError(where, "promise", f"must be a probability in (0, 1], got {value!r}")
    return value


def check_seed(value: Any, where: str = "validate") -> Any:
    """The seed of the random streams: an integer >= 0."""
    return check_count(where, "seed", value, at_least=0)
