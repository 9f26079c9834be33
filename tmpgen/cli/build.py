"""``tmpgen build SCENARIO -o DIR``: compile the planning task to PDDL+ (or numeric PDDL).

Samples the roadmap (or reads ``--roadmap FILE`` written by ``tmpgen sample``), computes the
belief tables and writes ``DIR/domain.pddl``, ``DIR/problem.pddl``, ``DIR/names.json`` and
``DIR/roadmap.json`` atomically (nothing is written after an error); with ``--ground`` (numeric
flavour) also ``DIR/ground/``: the ground, staged form tmpgen hands ENHSP and its map back.  The
encoding is described in ``docs/encoding.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from .common import eta_option, k_sigma_option, no_cache_option, poses_note, tmpgen_errors


@click.command()
@click.argument("scenario")
@click.option("-o", "--output", "output", required=True, type=click.Path(file_okay=False),
              help="Directory for domain.pddl, problem.pddl, names.json and roadmap.json.")
@click.option("--roadmap", "roadmap_path", type=click.Path(dir_okay=False), default=None,
              help="Use this roadmap.json (from 'tmpgen sample') instead of sampling.")
@click.option("--delta", type=float, default=None, help="Override planning.delta (time per belief step).")
@click.option("--dfactor", type=float, default=None, help="Override planning.dfactor (metres per time unit).")
@eta_option
@k_sigma_option
@click.option("--horizon", type=float, default=None, help="Override planning.horizon (T).")
@click.option("--poses", type=int, default=None, help="Override planning.poses (m).")
@click.option("--seed", type=int, default=None, help="Override planning.seed.")
@click.option("--belief", type=click.Choice(["covariance", "trace"]), default="covariance", show_default=True,
              help="covariance: six fluents, exact EKF; trace: one fluent, approximate.")
@click.option("--flavour", type=click.Choice(["pddl+", "numeric"]), default=None,
              help="numeric: one action per edge, no time (default, as tmpgen solve; pddl+ when --events or "
                   "--battery process need it); pddl+: the paper's time, processes and events.")
@click.option("--events", type=click.Choice(["lifted", "staged", "per-step"]), default="lifted", show_default=True,
              help="lifted: the edge's belief map at goto_waypoint; staged: the same split into goto_waypoint + "
                   "event belief_apply (covariance); per-step: the paper's belief_update per step.")
@click.option("--trace-weight", type=float, default=1.0, show_default=True,
              help="Weight of trace(Sigma_goal) in the paper's cost (recorded in names.json).")
@click.option("--battery", type=click.Choice(["edge", "process"]), default="edge", show_default=True,
              help="edge: exact per-edge charge map + battery step bound; process: the paper's non-linear "
                   "process discharge + event battery_status (pddl+ only; see docs/encoding.md).")
@click.option("--chance/--no-chance", "chance", default=True, show_default=True,
              help="The collision chance constraint (scenario safety.k_sigma) as goto_waypoint preconditions; "
                   "--no-chance only for experiments (docs/encoding.md, 'Chance constraint').")
@click.option("--ground", "ground", is_flag=True,
              help="Also write DIR/ground/{domain,problem}.pddl and actions.json: the ground, staged form "
                   "tmpgen solve hands ENHSP (numeric flavour; docs/encoding.md section 3).")
@click.option("--portable", is_flag=True,
              help="Portable output profile (docs/encoding.md): problem :objects, numbers to 6 significant "
                   "digits (the belief error is printed), no always-true goal, metric total-time (PDDL+) "
                   "or none (numeric).")
@no_cache_option
@tmpgen_errors
def build(scenario: str, output: str, roadmap_path: str | None, delta: float | None, dfactor: float | None,
          eta: float | None, k_sigma: float | None, horizon: float | None, poses: int | None, seed: int | None,
          belief: str, flavour: str | None, events: str, trace_weight: float, battery: str, chance: bool, ground: bool,
          portable: bool) -> None:
    """Compile SCENARIO (a .yaml file or a bundled name) into OUTPUT."""
    from ..compiler.compiler import compile
    from ..compiler.encoding import DEFAULT_FLAVOUR, CompileOptions
    from ..fileio import BUILD_FILES, DERIVED_FILES, RESULT_FILES, output_directory, publish
    from ..roadmap.roadmap import Roadmap
    from ..scenario.scenario import load_scenario, resolve_scenario_path

    if flavour is None:  # the one default (DEFAULT_FLAVOUR), unless the options asked for are PDDL+ only
        flavour = "pddl+" if events != "lifted" or battery == "process" else DEFAULT_FLAVOUR
    options = CompileOptions(belief=belief, flavour=flavour, events=events, trace_weight=trace_weight,
                             battery=battery, portable=portable, chance=chance)
    with output_directory(output) as out:
        path = resolve_scenario_path(scenario)
        sc = load_scenario(path).with_planning(delta=delta, dfactor=dfactor, eta=eta, horizon=horizon,
                                               poses=poses, seed=seed).with_safety(k_sigma=k_sigma)
        roadmap = Roadmap.read(roadmap_path) if roadmap_path else None
        compiled = compile(sc, roadmap=roadmap, options=options, scenario_path=str(path.resolve()))
        files = compiled.files()
        if ground:
            from ..compiler.grounding import enhsp_task

            files.update({f"ground/{k}": v for k, v in enhsp_task(compiled.model).files().items()})
        # the set replaces the previous build as a whole, and the plan, result and plots made from it;
        # a roadmap.png of tmpgen sample stays only while it shows this build's roadmap
        picture = () if _same_roadmap(out / "roadmap.json", compiled.roadmap) else ("roadmap.png",)
        paths = publish(out, files, replaces=BUILD_FILES + RESULT_FILES + DERIVED_FILES + picture)
    m = compiled.model
    click.echo(f"{sc.name}: {len(m.waypoints)} waypoints, {len(m.edges)} directed edges, "
               f"<= {m.max_steps} steps per edge, horizon {m.horizon_steps} steps; "
               f"{options.flavour}, {options.belief}, {options.events}"
               + ("" if m.k_sigma is None else f"; chance constraint k = {m.k_sigma:g}, {m.chance_dropped} edges "
                  "dropped (no reachable belief keeps their ellipses in the safe space)"))
    if portable:
        from ..compiler.portable import portable_belief_error
        from ..compiler.encoding import PORTABLE_DIGITS

        err = portable_belief_error(compiled)
        click.echo(f"portable: numbers to {PORTABLE_DIGITS} significant digits; goal trace along the shortest "
                   f"path {err['trace_files']:.9g} vs the exact EKF {err['trace_exact']:.9g} (error "
                   f"{err['abs_error']:.2e}, relative {err['rel_error']:.2e})")
    note = poses_note(sc.planning.poses, len(compiled.roadmap.nodes)) if roadmap is None else None
    if note:
        click.echo(note)
    for p in paths:
        click.echo(f"wrote {p}")


def _same_roadmap(path: Path, roadmap: Any) -> bool:
    """Does ``path`` (a directory's roadmap.json before the build) hold ``roadmap``?"""
    from ..errors import TmpgenError
    from ..roadmap.roadmap import Roadmap

    if not path.is_file():
        return False
    try:
        return bool(Roadmap.read(path).to_json() == roadmap.to_json())
    except TmpgenError:
        return False
