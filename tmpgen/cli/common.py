"""What every subcommand shares: the error edge and common options."""

from __future__ import annotations

import contextlib
import functools
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

import click

from ..errors import TmpgenError


def tmpgen_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn tmpgen's own errors into ``click.ClickException`` (exit code 1, message on stderr)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except TmpgenError as exc:
            raise click.ClickException(_one_line(str(exc))) from exc
        except OSError as exc:  # the safety net: every OS error is worded at the edge, one line
            where = f"{exc.filename}: " if exc.filename else ""
            raise click.ClickException(_one_line(f"{where}{exc.strerror or exc}")) from exc

    return wrapper


def _one_line(message: str, limit: int = 2000) -> str:
    """A message as one line of at most ``limit`` characters (a quoted planner line or a YAML
    problem may hold newlines)."""
    text = " | ".join(part.strip() for part in message.splitlines() if part.strip())
    return text if len(text) <= limit else text[:limit] + "..."


class Interrupted(BaseException):
    """SIGTERM or SIGHUP arrived: raised in the main thread like ``KeyboardInterrupt`` for SIGINT,
    so every ``finally`` runs (the planner's process group is stopped, temporary files and
    directories are removed, nothing half-written is published)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signals tmpgen turns into an orderly stop (SIGINT is Python's KeyboardInterrupt).
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def signals_as_exceptions() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Interrupted` (once: a repeated signal
    is ignored while the cleanup runs).  Only in the main thread; the old handlers come back."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        for s in STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def poses_note(wanted: int, placed: int) -> str | None:
    """The line that says the sampler placed fewer poses than ``planning.poses`` asked for."""
    if placed >= wanted:
        return None
    return (f"note: planning.poses = {wanted}, the sampler placed {placed} poses (it stops at "
            "planning.sampler.max_iterations or when no free space is left near the tree)")


def eta_option(func: Callable[..., Any]) -> Callable[..., Any]:
    """``--eta X``: the goal bound on trace(Sigma) the task is planned at (build and solve, one
    definition; checked by the scenario reader as ``planning.eta``)."""
    return click.option("--eta", type=float, default=None,
                        help="Override planning.eta (goal bound on trace(Sigma)).")(func)


def k_sigma_option(func: Callable[..., Any]) -> Callable[..., Any]:
    """``--k-sigma K``: the chance constraint's confidence the task is planned at (build and solve,
    one definition; checked by the scenario reader as ``safety.k_sigma``).  Recorded in
    names.json, so validate, plot, simulate and replan use it too."""
    return click.option("--k-sigma", "k_sigma", type=float, default=None,
                        help="Override safety.k_sigma (the chance constraint's k-sigma position ellipses; "
                             "validate, plot, simulate and replan use it too).")(func)


def positive_finite(at_least: float | None = None, unit: str = "") -> Callable[..., float | None]:
    """A click callback: the value must be a finite number > 0 (and >= ``at_least``), checked by
    :func:`tmpgen.arguments.check_positive`, the check the API uses."""
    from ..arguments import check_positive

    return api_option(lambda value: check_positive("", "", value, unit=unit, at_least=at_least, optional=True))


def api_option(check: Callable[[Any], Any]) -> Callable[..., Any]:
    """A click callback running one of :mod:`tmpgen.arguments`' checks (``check_timeout``,
    ``check_memory_mb``): the CLI refuses an option in the words the API uses, after the flag
    (``Invalid value for '--timeout': must be a finite number of seconds > 0, got -1.0``)."""
    from ..errors import OptionError

    def callback(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        try:
            return check(value)
        except OptionError as exc:
            raise click.BadParameter(exc.detail) from None

    return callback


def execute_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """``--execute/--no-execute``, ``--runs N``, ``--seed S``, ``--promise P``: the execution check
    after the continuous validation (solve and validate, one definition;
    :class:`tmpgen.check.execution.ExecutionCheck`), checked by :mod:`tmpgen.arguments` as the API's
    ``validate(..., execute, runs, seed, promise)`` are."""
    from ..arguments import EXECUTE_RUNS, EXECUTE_SEED, PROMISE, check_promise, check_runs, check_seed

    options = [
        click.option("--execute/--no-execute", "execute", default=True, show_default=True,
                     help="After the continuous validation, execute a plan valid in the model --runs times in the "
                          "simulated world (tmpgen simulate's: true noise, real readings, the EKF in the loop); "
                          "a plan whose executed eta rate or collision rate breaks its promise is FRAGILE (exit 5)."),
        click.option("--runs", type=int, default=EXECUTE_RUNS, show_default=True,
                     callback=api_option(lambda v: check_runs(v, "")),
                     help="Monte Carlo runs of the execution check (>= 1)."),
        click.option("--seed", type=int, default=EXECUTE_SEED, show_default=True,
                     callback=api_option(lambda v: check_seed(v, "")),
                     help="Seed of the execution check's random streams (>= 0; the check is deterministic; not the "
                          "roadmap's seed, planning.seed)."),
        click.option("--promise", type=float, default=PROMISE, show_default=True,
                     callback=api_option(lambda v: check_promise(v, "")),
                     help="The share of runs a VALID plan promises to arrive within eta (in (0, 1]): FRAGILE "
                          "when the executed rate's 95 % upper bound is below it."),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def _no_cache(ctx: click.Context, param: click.Parameter, value: bool) -> bool:
    if value:  # off for the whole command: the context exits with it
        from ..cache import disabled

        ctx.with_resource(disabled())
    return value


#: ``--no-cache``: neither read nor write tmpgen's build cache (tmpgen.cache; also TMPGEN_CACHE=0).
no_cache_option = click.option(
    "--no-cache", is_flag=True, expose_value=False, callback=_no_cache,
    help="Do not read or write the build cache (the chance rows by content hash under $XDG_CACHE_HOME/tmpgen; "
         "also TMPGEN_CACHE=0; docs/solve.md).")
