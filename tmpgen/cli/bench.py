"""``tmpgen bench``: the paper's evaluation on the bundled corridor, written as Markdown.

A complete run (every case of its suite, the exact planner included) writes ``-o`` (default
:data:`DEFAULT_OUTPUT`, the committed table, whose other suite's section it keeps).  A partial
run (``--smoke``, ``--no-exact``) would replace that table with a fragment, so it writes only
where ``-o`` is given; without it the Markdown goes to stdout.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import click

from .common import positive_finite, tmpgen_errors

#: Where a complete run writes without ``-o``: the results table committed with the docs.
DEFAULT_OUTPUT = Path("docs/results.md")


@click.command()
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help=f"The Markdown results file (default: {DEFAULT_OUTPUT} for a complete run; "
              "--smoke and --no-exact print to stdout unless -o is given).")
@click.option("--smoke", is_flag=True, help="One cell only (Delta 1, dFactor 2) and its exact run: for CI.")
@click.option("--repeat", type=click.IntRange(min=1), default=1, show_default=True,
              help="Runs per case; times are the median.")
@click.option("--timeout", type=float, default=60.0, show_default=True, callback=positive_finite(unit=" of seconds"),
              help="Planner time limit per run [s].")
@click.option("--exact/--no-exact", "exact", default=True, show_default=True,
              help="Also run the exact planner (optimality gap, battery proof).")
@click.option("--progress/--no-progress", "progress", default=True, show_default=True,
              help="Progress bar on stderr.")
@click.option("--suite", type=click.Choice(["all", "paper", "belief"]), default="all", show_default=True,
              help="paper: Table I, modes, battery, scaling; belief: the belief-binding suite only; all: both.")
@tmpgen_errors
def bench(output: Path | None, smoke: bool, repeat: int, timeout: float, exact: bool, progress: bool, suite: str) -> None:
    """Reproduce the paper's evaluation (Table I, battery, scaling, modes, optimality gap) into OUTPUT."""
    from unified_planning.environment import get_environment

    from ..report.bench import render, run_bench
    from ..fileio import write_outputs

    get_environment().credits_stream = None

    with contextlib.ExitStack() as stack:
        bar = None
        if progress:
            def wrap(jobs: Iterable[Any]) -> Iterator[Any]:
                items = list(jobs)
                pb = stack.enter_context(click.progressbar(items, label="tmpgen bench", file=sys.stderr,
                                                           show_pos=True, show_eta=True))
                yield from pb
            bar = wrap
        result = run_bench(smoke=smoke, repeat=repeat, timeout=timeout, exact=exact, progress=bar, suite=suite)
    text = render(result)
    solved = sum(1 for r in result.runs if r.solved)
    counts = (f"{len(result.runs)} runs, {solved} with a plan, "
              f"{sum(1 for r in result.runs if r.verdict == 'VALID')} valid")
    if output is None and (smoke or not exact):  # a fragment never replaces the committed table
        click.echo(text, nl=False)
        click.echo(f"stdout: {counts} (give -o FILE to write them)", err=True)
        return
    output = output or DEFAULT_OUTPUT
    if suite != "all" and output.is_file():  # keep the other suite's tables of the last run
        from ..report.bench import splice_belief

        try:
            old = output.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise click.ClickException(f"{output}: cannot read the results to update: {exc}") from None
        # belief: the old file with the new belief section; paper: the new tables with the old one
        text = splice_belief(old, text) if suite == "belief" else splice_belief(text, old)
    write_outputs(output.parent if str(output.parent) else Path("."), {output.name: text})
    click.echo(f"{output}: {counts}")
