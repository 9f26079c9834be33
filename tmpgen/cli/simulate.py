"""``tmpgen simulate``: execute a solved plan many times under the scenario's noise (docs/simulate.md).

Writes ``simulate.json`` (the summary) and ``simulate.png`` (sampled true trajectories over the
map with the planned ellipses) into -o DIR (default: the solved directory) as one set.  The solved
directory is held for the whole run (:func:`tmpgen.fileio.held_directories`: a solve into it is
refused until the simulation is published), and ``simulate.json`` records the SHA-256 of the plan
it executed (``plan_sha256``), checked again before publishing.  Exit status 0, 1 on errors.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import click

from .common import tmpgen_errors


def _progress(label: str, total: int) -> Any:
    """A click progress bar on stderr over an iterable, when stderr is a terminal and there is more
    than one item."""

    def wrap(items: Any) -> Any:
        items = list(items)
        if total <= 1 or not sys.stderr.isatty():
            return iter(items)

        def gen() -> Any:
            with click.progressbar(items, label=label, file=sys.stderr, show_pos=True) as bar:
                yield from bar

        return gen()

    return wrap


@click.command()
@click.argument("directory", type=click.Path(file_okay=False, path_type=Path))
@click.option("--runs", type=int, default=1000, show_default=True, help="Monte Carlo runs (1 to 1 000 000).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random streams.")
@click.option("--step", type=float, default=None,
              help="Execution step [m]: one control and one sensor reading per step (default: the planning "
                   "step Delta*dFactor, the model the plan was made with).")
@click.option("--k-sigma", type=float, default=None,
              help="Ellipse size of the chance constraint the collision rate is tested against (and --replan "
                   "replans with; default: the k the task was planned at, names.json's safety.k_sigma).")
@click.option("-o", "--output", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Directory for simulate.json and simulate.png (default: DIRECTORY).")
@click.option("--plot/--no-plot", default=True, show_default=True, help="Write simulate.png.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--replan", is_flag=True, help="Also run the plan with replanning when the belief leaves the plan's "
              "envelope or a waypoint becomes unsafe (docs/simulate.md); runs are then sequential.")
@click.option("--planner", type=click.Choice(["exact", "enhsp"]), default="exact", show_default=True,
              help="--replan: the planner that replans.")
@click.option("--replan-timeout", type=float, default=30.0, show_default=True, help="--replan: time limit per replan [s].")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Run the batches of runs as Dask tasks on a LocalCluster of this many workers.")
@click.option("--scheduler", default=None, help="Run the batches on the Dask scheduler at tcp://HOST:PORT.")
@tmpgen_errors
def simulate(directory: Path, runs: int, seed: int, step: float | None, k_sigma: float | None, output: Path | None,
             plot: bool, as_json: bool, replan: bool, planner: str, replan_timeout: float, workers: int | None,
             scheduler: str | None) -> None:
    """Execute the plan of a solved DIRECTORY RUNS times with sampled noise, the EKF in the loop.

    Reports the collision rate of the true robot, arrival within eta, final error, NEES and battery
    (95 % intervals, Wilson for rates) and tests the collisions against the chance constraint.
    """
    from ..fileio import SIMULATE_FILES, file_digest, held_directories, publish
    from ..check.execution import SimulationError

    if scheduler is not None:
        from ..scale.cluster import check_scheduler

        check_scheduler(scheduler)  # a bad address or a service that is not Dask's, before any work
    out = output or directory
    if not directory.is_dir():
        raise SimulationError(f"{directory}: not a directory")
    with held_directories(directory, out) as held:
        plan_file = directory / "plan.pddl"
        digest = file_digest(plan_file)
        files, data, summary, replanned = _simulated(directory, runs, seed, step, k_sigma, plot, replan, planner,
                                                     replan_timeout, workers, scheduler)
        data["plan_sha256"] = digest
        files["simulate.json"] = json.dumps(data, indent=1, sort_keys=True) + "\n"
        if file_digest(plan_file) != digest:  # edited by hand meanwhile (tmpgen runs are locked out)
            raise SimulationError(f"{plan_file}: changed while it was simulated; the results of the old plan "
                                  "were not written (run tmpgen simulate again)")
        publish(held, files, replaces=SIMULATE_FILES)
    click.echo(json.dumps(data, indent=1, sort_keys=True) if as_json else summary.text())
    if replanned is not None and not as_json:
        click.echo(replanned.text())
    if not as_json:
        click.echo(f"wrote {', '.join(str(out / f) for f in sorted(files))}")


def _simulated(directory: Path, runs: int, seed: int, step: float | None, k_sigma: float | None, plot: bool, replan: bool,
               planner: str, replan_timeout: float, workers: int | None,
               scheduler: str | None) -> tuple[dict[str, str | bytes], dict[str, Any], Any, Any]:
    """The simulation of ``directory``'s plan (the directory held by the caller): the files to
    publish, the summary as JSON, the summary and the replanning summary (or None)."""
    from ..check.execution import chunk_sizes, load_execution, simulate_plan
    from ..report.simulation import simulation_figure

    ex = load_execution(directory, step=step, k_sigma=k_sigma)
    if workers is not None or scheduler is not None:
        from ..scale.cluster import dask_client

        with dask_client(scheduler, workers) as client:
            summary = simulate_plan(ex, runs=runs, seed=seed, client=client)
    else:
        summary = simulate_plan(ex, runs=runs, seed=seed, progress=_progress("simulating", len(chunk_sizes(runs))))
    data = summary.to_json()
    replanned = None
    if replan:
        from ..execute.replan import ReplanOptions, simulate_replan

        replanned = simulate_replan(ex, runs=runs, seed=seed, baseline=summary, progress=_progress("replanning", runs),
                                    options=ReplanOptions(planner=planner, timeout=replan_timeout))
        data["replan"] = replanned.to_json()
    files: dict[str, str | bytes] = {"simulate.json": json.dumps(data, indent=1, sort_keys=True) + "\n"}
    if plot:
        from ..report.plotting import figure_bytes

        files["simulate.png"] = figure_bytes(simulation_figure(ex, summary), "png")
    return files, data, summary, replanned
