"""The ``tmpgen`` command line: one click group, one module per subcommand."""

from __future__ import annotations

import click

from .schema import schema


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="tmpgen")
def cli() -> None:
    """Task-motion planning in belief space with PDDL+ (sample, build, solve, validate, plot, bench)."""


cli.add_command(schema)
from .sample import sample; cli.add_command(sample)  # noqa: E402,E702
from .validate import validate; cli.add_command(validate)  # noqa: E402,E702
from .solve import solve; cli.add_command(solve)  # noqa: E402,E702
from .plot import plot; cli.add_command(plot)  # noqa: E402,E702
from .bench import bench; cli.add_command(bench)  # noqa: E402,E702
from .build import build; cli.add_command(build)  # noqa: E402,E702


def main() -> None:
    cli()
