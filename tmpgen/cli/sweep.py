"""``tmpgen sweep``: run a grid of build/solve/validate/simulate cells on Dask (docs/sweep.md).

Writes OUT/cells/<id>.json per finished cell, OUT/sweep.csv (the tidy table) and OUT/sweep.png.
A rerun with the same OUT reuses the finished cells.  Exit status 0, 1 on errors, 130 when
interrupted (the finished cells are kept).
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Any

import click

from .common import tmpgen_errors


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


@click.command()
@click.argument("sweep_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Directory of the results (cells/, sweep.csv, sweep.png); a rerun resumes it.")
@click.option("--scheduler", default=None, help="Address of a running Dask scheduler, tcp://HOST:PORT "
              "(default: an embedded LocalCluster on 127.0.0.1).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="LocalCluster workers (default: one per core).")
@click.option("--threads", is_flag=True, help="LocalCluster workers as threads of this process, not processes.")
@click.option("--serial", is_flag=True, help="Run the cells in this process, in grid order, without Dask.")
@click.option("--plot/--no-plot", default=True, show_default=True, help="Write sweep.png.")
@tmpgen_errors
def sweep(sweep_file: Path, output: Path, scheduler: str | None, workers: int | None, threads: bool, serial: bool,
          plot: bool) -> None:
    """Run the grid of SWEEP_FILE (scenario x Delta x dFactor x m x seed x planner x flavour x belief)."""
    from ..sweep import SweepError, load_sweep, run_sweep, sweep_figure

    if serial and (scheduler or workers or threads):
        raise SweepError("--serial runs without Dask: drop --scheduler/--workers/--threads")
    spec = load_sweep(sweep_file)
    tty = sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        if tty:
            click.echo(f"\r{done}/{total} cells", err=True, nl=done == total)

    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        outcome = run_sweep(spec, output, serial=serial, scheduler=scheduler, workers=workers,
                            processes=not threads, on_done=progress)
    except KeyboardInterrupt:
        click.echo(f"interrupted: the finished cells are in {output / 'cells'}; rerun to resume", err=True)
        sys.exit(130)
    finally:
        signal.signal(signal.SIGTERM, previous)
    if plot and outcome.rows:
        from ..fileio import write_outputs
        from ..plotting import figure_bytes

        fig = sweep_figure(outcome.rows, title=f"{sweep_file.name}: {outcome.cells} cells, {spec.runs} simulated "
                                               "runs per solved cell")
        write_outputs(output, {"sweep.png": figure_bytes(fig, "png")})
    click.echo(f"{outcome.cells} cells: {outcome.reused} finished before, {outcome.ran} run now -> {outcome.table}")
