"""``tmpgen sweep``: run a grid of build/solve/validate/simulate cells on Dask (docs/sweep.md).

Writes OUT/cells/<id>.json per finished cell, OUT/sweep.csv (the tidy table) and OUT/sweep.png.
A rerun with the same OUT reuses the finished cells.  Exit status 0, 1 on errors, 128 + the
signal's number when SIGINT, SIGTERM or SIGHUP stopped it (the finished cells are kept).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import click

from .common import STOP_SIGNALS, tmpgen_errors


class _Stop:
    """The sweep's signal handler: the first SIGINT, SIGTERM or SIGHUP sets ``event`` (Dask: the
    client starts nothing more and closes the cluster in order -- an exception raised into Dask's
    synchronous wrappers would leave its event loop half-way); ``serial``: it also raises
    KeyboardInterrupt once, which ends the cell running in this process.  Later signals are
    ignored while the sweep stops."""

    def __init__(self, serial: bool):
        self.event = threading.Event()
        self.signum: int | None = None
        self.serial = serial

    def __call__(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            return
        self.signum = signum
        self.event.set()
        if self.serial:
            raise KeyboardInterrupt


@contextlib.contextmanager
def _stopping(serial: bool) -> Iterator[_Stop]:
    """:class:`_Stop` as the handler of SIGINT, SIGTERM and SIGHUP within the block (main thread only)."""
    stop = _Stop(serial)
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, *STOP_SIGNALS)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def stopped_message(signum: int, kept: int, cells: int, output: Path) -> str:
    """The one line a stopped sweep prints: the signal, what was kept where, how to go on."""
    name = signal.Signals(signum).name
    if kept == 0:
        return f"interrupted by {name} before any cell finished: nothing kept; rerun the same command to start again"
    return (f"interrupted by {name}: {kept} of {cells} cells finished, kept in {output / 'cells'} (table "
            f"{output / 'sweep.csv'}); rerun the same command to resume")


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
    from ..scale.sweep import SweepError, load_sweep, run_sweep, sweep_figure

    if serial and (scheduler or workers or threads):
        raise SweepError("--serial runs without Dask: drop --scheduler/--workers/--threads")
    spec = load_sweep(sweep_file)
    tty = sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        if tty:
            click.echo(f"\r{done}/{total} cells", err=True, nl=done == total)

    with _stopping(serial) as stop:
        outcome = run_sweep(spec, output, serial=serial, scheduler=scheduler, workers=workers,
                            processes=not threads, on_done=progress, stop=stop.event)
        if outcome.stopped:
            from ..text import printable

            signum = stop.signum or signal.SIGINT
            click.echo(f"Error: {printable(stopped_message(signum, len(outcome.rows), outcome.cells, output))}",
                       err=True)
            sys.exit(128 + signum)
    if plot and outcome.rows:
        from ..fileio import write_outputs
        from ..report.plotting import figure_bytes

        fig = sweep_figure(outcome.rows, title=f"{sweep_file.name}: {outcome.cells} cells, {spec.runs} simulated "
                                               "runs per solved cell")
        write_outputs(output, {"sweep.png": figure_bytes(fig, "png")})
    click.echo(f"{outcome.cells} cells: {outcome.reused} finished before, {outcome.ran} run now -> {outcome.table}")
