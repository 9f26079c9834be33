"""``tmpgen sample SCENARIO -o DIR``: sample the potential-field RRT roadmap.

Writes ``DIR/roadmap.json`` (the :class:`~tmpgen.roadmap.roadmap.Roadmap`) and ``DIR/roadmap.png`` (map,
walls, landmarks with their sensor ranges, nodes and edges) atomically: after an error no file
is written.  ``SCENARIO`` is a path or the name of a bundled scenario (``corridor``).  One
roadmap per directory: a build in DIR (and its plan, results, plots, simulation) was made from
another roadmap, so the new roadmap replaces that whole set (docs/solve.md, "Output directories").
"""

from __future__ import annotations

import json

import click

from .common import tmpgen_errors


@click.command()
@click.argument("scenario")
@click.option("-o", "--output", "output", required=True, type=click.Path(file_okay=False),
              help="Directory for roadmap.json and roadmap.png.")
@click.option("--poses", type=int, default=None, help="Override planning.poses (m, including s and g).")
@click.option("--seed", type=int, default=None, help="Override planning.seed.")
@tmpgen_errors
def sample(scenario: str, output: str, poses: int | None, seed: int | None) -> None:
    """Sample the roadmap of SCENARIO (a .yaml file or a bundled name) into OUTPUT."""
    import matplotlib

    matplotlib.use("Agg")  # headless; selected here, never at import time

    from ..fileio import BUILD_FILES, DERIVED_FILES, RESULT_FILES, SAMPLE_FILES, output_directory, publish
    from ..scenario.geometry import build_world
    from ..report.plotting import figure_bytes, roadmap_figure
    from ..roadmap.sampling import landmark_share, sample_roadmap
    from ..scenario.scenario import load_scenario

    with output_directory(output) as out:
        sc = load_scenario(scenario).with_planning(poses=poses, seed=seed)
        world = build_world(sc.map, sc.robot.radius)
        roadmap = sample_roadmap(sc, world)
        text = json.dumps(roadmap.to_json(), indent=2) + "\n"
        png = figure_bytes(roadmap_figure(sc, world, roadmap))
        later = BUILD_FILES + RESULT_FILES + DERIVED_FILES
        removed = [name for name in later if name not in SAMPLE_FILES and (out / name).is_file()]
        paths = publish(out, {"roadmap.json": text, "roadmap.png": png}, replaces=SAMPLE_FILES + later)
    click.echo(f"{sc.name}: {len(roadmap.nodes)} poses ({landmark_share(roadmap):.0%} see a landmark), "
               f"{len(roadmap.edges) // 2} edges, seed {roadmap.seed}")
    for p in paths:
        click.echo(f"wrote {p}")
    if removed:
        click.echo(f"removed {', '.join(removed)}: made from the previous roadmap")
