"""``tmpgen plot DIR [-o OUT]``: the plan on the map (ellipses) and the trace per belief update."""

from __future__ import annotations

from pathlib import Path

import click

from .common import positive_finite, tmpgen_errors


@click.command()
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("-o", "--output", "output", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Directory for plan.png/.svg and trace.png/.svg (default: DIR).")
@click.option("--plan", "plan_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Plan file (default DIR/plan.pddl).")
@click.option("-k", "--k-sigma", type=float, default=None, callback=positive_finite(),
              help="Size of the position ellipses (k-sigma; default: the k the task was planned at, "
                   "names.json's safety.k_sigma).")
@click.option("--labels/--no-labels", default=None,
              help="Name every pose on plan.png, or none (default: every pose, but only the plan's waypoints "
                   "on a large roadmap: tmpgen.report.plotting.LABEL_LIMIT).")
@click.option("--edges/--no-edges", default=True, show_default=True, help="Draw the roadmap's edges on plan.png.")
@tmpgen_errors
def plot(directory: Path, output: Path | None, plan_path: Path | None, k_sigma: float | None, labels: bool | None,
         edges: bool) -> None:
    """Plot a solved build DIR: DIR/plan.png, plan.svg (map, roadmap, path, k-sigma ellipses) and
    DIR/trace.png, trace.svg (trace of the covariance per belief update, exact EKF and trace mode).

    A build without a plan (not solved yet, or no plan found) gets plan.png, plan.svg with what
    there is -- the map, the roadmap, start and goal -- and a note saying why there is no plan."""
    from ..check.planned import no_plan_reason
    from ..report.report import write_map_plots, write_plots

    if plan_path is None and directory.is_dir() and not (directory / "plan.pddl").exists():
        paths = write_map_plots(directory, output)
        click.echo(f"note: no plan ({no_plan_reason(directory)}); drew the map, the roadmap, start and goal")
    else:
        paths = write_plots(directory, output, k_sigma=k_sigma, plan_path=plan_path, labels=labels, edges=edges)
    for p in paths:
        click.echo(str(p))
