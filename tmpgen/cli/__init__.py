"""The ``tmpgen`` command line: one click group, one module per subcommand.

Each subcommand lives in its own module and turns tmpgen's errors into ``click.ClickException``
at its edge (``tmpgen.cli.common.tmpgen_errors``).
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence
from typing import Any

import click

from .common import Interrupted, signals_as_exceptions
from .bench import bench
from .build import build
from .plot import plot
from .sample import sample
from .schema import schema
from .simulate import simulate
from .sweep import sweep
from .solve import solve
from .validate import validate


def error_line(message: str) -> None:
    """The one error printer: ``Error: MESSAGE`` on stderr, one line, every control character and
    terminal escape (from a file name, a file's bytes, a planner's output) written as an escape
    (:func:`tmpgen.text.printable`)."""
    from ..text import printable

    click.echo(f"Error: {printable(' | '.join(message.splitlines()))}", err=True)


class _Group(click.Group):
    """The ``tmpgen`` group: every error exits 1 with one line on stderr.

    Click exits 2 on usage errors, but ``tmpgen solve`` reserves 2 for "no plan exists" (and 3, 4,
    5 for timeouts, flawed and fragile plans): a mistyped option must never read as a planning verdict.
    """

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,  # type: ignore[override]
             complete_var: str | None = None, standalone_mode: bool = True, **extra: Any) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            with signals_as_exceptions():
                code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except Interrupted as exc:  # SIGTERM, SIGHUP: stopped like Ctrl-C, exit 128 + n
            error_line(f"interrupted by {signal.Signals(exc.signum).name}")
            sys.exit(128 + exc.signum)
        except click.UsageError as exc:
            hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
            error_line(f"{exc.format_message()}{hint}")
            sys.exit(1)
        except click.ClickException as exc:
            error_line(exc.format_message())
            sys.exit(1)
        except click.Abort:  # Ctrl-C (click turns KeyboardInterrupt into Abort)
            error_line("interrupted by SIGINT")
            sys.exit(128 + signal.SIGINT)
        sys.exit(code if isinstance(code, int) else 0)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="tmpgen")
def cli() -> None:
    """Task-motion planning in belief space with PDDL+ (sample, build, solve, validate, plot, simulate, sweep, bench)."""


for _command in (sample, build, solve, validate, plot, simulate, sweep, bench, schema):
    cli.add_command(_command)


def main() -> None:
    cli()
