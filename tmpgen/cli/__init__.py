"""The ``tmpgen`` command line: one click group, one module per subcommand.

Each subcommand lives in its own module and turns tmpgen's errors into ``click.ClickException``
at its edge (``tmpgen.cli.common.tmpgen_errors``).
"""

from __future__ import annotations

import click

from .bench import bench
from .build import build
from .plot import plot
from .sample import sample
from .schema import schema
from .simulate import simulate
from .sweep import sweep
from .solve import solve
from .validate import validate


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="tmpgen")
def cli() -> None:
    """Task-motion planning in belief space with PDDL+ (sample, build, solve, validate, plot, simulate, sweep, bench)."""


for _command in (sample, build, solve, validate, plot, simulate, sweep, bench, schema):
    cli.add_command(_command)


def main() -> None:
    cli()
