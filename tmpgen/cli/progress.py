"""The stage display of ``tmpgen solve`` on stderr (rich): the stage running now, how long it has
run, and the run's time so far, on one line that is erased when the run ends.

Only on a terminal: :func:`stage_display` gives None (nothing is drawn, rich is not even loaded)
when the stream is not a terminal or the user asked for ``--quiet``.  The display never writes to
stdout (the command's report), and a display that cannot write any more (the terminal went away)
goes quiet instead of failing the run.  It is a context manager: leaving it -- at the end, on an
error, on Ctrl-C or on SIGTERM/SIGHUP (raised in the main thread by
:func:`tmpgen.cli.common.signals_as_exceptions`) -- stops rich's refresh thread and erases the
line before tmpgen prints its one-line summary or error.  The pipeline hears of it only as a
:data:`tmpgen.timing.Progress` callback: no global state.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from typing import IO, Any

__all__ = ["StageDisplay", "is_terminal", "stage_display"]


def is_terminal(stream: IO[str] | Any) -> bool:
    """Is ``stream`` an open terminal?  (False for pipes, files, click's test streams, closed files.)"""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class StageDisplay:
    """A :data:`tmpgen.timing.Progress` drawn by rich on ``console``: call it with a stage's name
    (``display("validating")``) to show that stage, with its own clock and the run's.  Use it as a
    context manager (it draws between ``__enter__`` and ``__exit__``; calls outside are recorded
    in ``stages`` and not drawn)."""

    def __init__(self, console: Any, title: str = "tmpgen") -> None:
        from rich.progress import Progress, ProgressColumn, SpinnerColumn, TextColumn, TimeElapsedColumn
        from rich.text import Text

        class StageClock(ProgressColumn):
            """Seconds since the stage shown started (the task's ``since`` field)."""

            def render(self, task: Any) -> Text:
                spent = max(0.0, time.monotonic() - task.fields["since"])
                return Text(f"{spent:.1f} s" if spent < 10 else f"{spent:.0f} s", style="progress.elapsed")

        self.console = console
        self.title = title
        self.stages: list[str] = []  # every stage shown, in order
        self._live = False
        self._task: Any = None
        self._progress = Progress(
            SpinnerColumn(), TextColumn("{task.fields[title]}: [bold]{task.description}[/bold]"), StageClock(),
            TextColumn("[dim]total[/dim]"), TimeElapsedColumn(),
            console=console, transient=True, redirect_stdout=False,  # stdout is the command's report: never touched
            redirect_stderr=console.file is sys.stderr)  # a warning printed meanwhile goes above the line

    def __enter__(self) -> "StageDisplay":
        try:
            self._task = self._progress.add_task("starting", total=None, title=_escape(self.title),
                                                 since=time.monotonic())
            self._progress.start()
            self._live = True
        except OSError:
            self._stop()
        return self

    def __call__(self, label: str) -> None:
        self.stages.append(label)
        if not self._live:
            return
        try:
            self._progress.update(self._task, description=_escape(label), since=time.monotonic())
        except OSError:  # the terminal went away: the run goes on, quietly
            self._stop()

    def __exit__(self, *exc: object) -> None:
        self._stop()

    def _stop(self) -> None:
        self._live = False
        with contextlib.suppress(OSError, ValueError):  # a gone terminal must not replace the run's own outcome
            self._progress.stop()


def _escape(label: str) -> str:
    """A stage's name as rich shows it literally (no ``[markup]``, no control characters)."""
    from rich.markup import escape

    from ..text import printable

    return escape(printable(label))


@contextlib.contextmanager
def stage_display(*, quiet: bool = False, stream: IO[str] | None = None, title: str = "tmpgen",
                  force: bool = False) -> Iterator[StageDisplay | None]:
    """A :class:`StageDisplay` on ``stream`` (default: stderr) while the block runs, or None when
    ``quiet`` or the stream is not a terminal (``force``: draw anyway, for tests on a fake terminal)."""
    stream = sys.stderr if stream is None else stream
    if quiet or not (force or is_terminal(stream)):
        yield None
        return
    from rich.console import Console

    console = Console(file=stream, force_terminal=True if force else None, stderr=stream is sys.stderr)
    with StageDisplay(console, title=title) as display:
        yield display
