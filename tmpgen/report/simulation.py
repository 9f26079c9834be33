"""``tmpgen simulate``'s figure: sampled true trajectories over the map, with the plan and its
planned ellipses (the runs themselves: :mod:`tmpgen.check.execution`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..check.execution import Execution, SimulationSummary

__all__ = ["simulation_figure", "collision_point", "RUN_COLOUR", "COLLIDED_COLOUR", "PLANNED_COLOUR"]


RUN_COLOUR = "#636363"
COLLIDED_COLOUR = "#e41a1c"
PLANNED_COLOUR = "#c51b8a"
#: Layers, bottom to top: the executed runs, the collided runs, the plan's path and its planned
#: ellipses (on top of every run), the collision points.
RUN_Z, COLLIDED_Z, PATH_Z, PLANNED_Z, COLLISION_Z = 4.5, 5.5, 6.5, 7.0, 8.5  # path labels: PATH_Z + 1


def collision_point(world: Any, xy: np.ndarray, segment: int) -> np.ndarray:
    """Where the true position along ``xy`` first leaves the safe space in ``segment`` (the first
    colliding segment :func:`tmpgen.check.execution.run_chunk` found): the segment's start when that is already outside,
    else the point of the segment outside nearest its start."""
    a, b = np.asarray(xy[segment], dtype=float), np.asarray(xy[segment + 1], dtype=float)
    if not shapely.covers(world.safe, shapely.Point(a)) or np.array_equal(a, b):
        return a if not shapely.covers(world.safe, shapely.Point(a)) else b
    line = shapely.LineString([a, b])
    pts = shapely.get_coordinates(line.difference(world.safe))
    if len(pts) == 0:
        return b
    return np.asarray(pts[int(np.argmin(shapely.line_locate_point(line, shapely.points(pts))))], dtype=float)


def simulation_figure(execution: Execution, summary: SimulationSummary) -> "Figure":
    """Sampled true trajectories over the map, with the plan and its planned ``k``-sigma ellipses.

    The runs are thin and translucent; collided runs are red, above them, with their first
    collision marked; the planned ellipses are outlined on top of every run (layers:
    :data:`RUN_Z` ... :data:`COLLISION_Z`); one legend names every layer."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    from .plotting import draw_scenario, figure_legend, new_figure, scenario_handles, set_title
    from .report import draw_ellipses, draw_path, plan_handles

    rep = execution.report
    minx, miny, maxx, maxy = rep.world.bounds
    height = min(14.0, max(2.5, 10.0 * (maxy - miny) / max(maxx - minx, 1e-9) + 0.8)) + 1.2
    fig, ax = new_figure(10.0, height, world=rep.world, layout="constrained")
    draw_scenario(ax, rep.scenario, rep.world)
    hit = summary.collided_shown
    runs = np.asarray(summary.trajectories)
    ok, bad = runs[~hit] if len(runs) else runs, runs[hit] if len(runs) else runs
    if len(ok):
        ax.add_collection(LineCollection(list(ok), colors=RUN_COLOUR, linewidths=0.5, alpha=0.3, zorder=RUN_Z))
    few = len(bad) <= 10  # a few collided runs stand out; many are thinned so the plan stays visible
    if len(bad):
        ax.add_collection(LineCollection(list(bad), colors=COLLIDED_COLOUR, linewidths=1.1 if few else 0.6,
                                         alpha=0.9 if few else 0.4, zorder=COLLIDED_Z))
        pts = np.array([collision_point(rep.world, xy, int(j))
                        for xy, j in zip(bad, np.asarray(summary.shown_collision)[hit])])
        ax.plot(pts[:, 0], pts[:, 1], linestyle="none", marker="X", markersize=8 if few else 6, color=COLLIDED_COLOUR,
                markeredgecolor="black", markeredgewidth=0.6, zorder=COLLISION_Z)
    draw_path(ax, rep, zorder=PATH_Z)
    unsafe = draw_ellipses(ax, rep, execution.k_sigma, colour=PLANNED_COLOUR, fill=False, zorder=PLANNED_Z)
    c = summary.chance
    collided = round(summary.collision_rate.value * summary.runs)
    handles = [*plan_handles(c.k_sigma, colour=PLANNED_COLOUR, fill=False, unsafe=unsafe > 0),
               Line2D([], [], color=RUN_COLOUR, linewidth=1.0, alpha=0.6,
                      label=f"executed runs ({int(np.count_nonzero(~hit))} shown)"),
               Line2D([], [], color=COLLIDED_COLOUR, linewidth=1.1,
                      label=f"collided runs ({len(bad)} of {collided} shown)"),
               Line2D([], [], linestyle="none", marker="X", markersize=8, color=COLLIDED_COLOUR,
                      markeredgecolor="black", label="first collision"),
               *scenario_handles()]
    figure_legend(fig, handles)
    eta = "" if summary.eta_rate is None else f"; tr < eta {summary.eta:g}: {summary.eta_rate}"
    set_title(ax, f"{rep.scenario.name}: {len(runs)} of {summary.runs} simulated runs (true poses) over the plan "
                  f"and its {c.k_sigma:g}-sigma planned ellipses\ncollision rate {summary.collision_rate}"
                  f" (per-pose promise <= {c.bound:.3g}: {'consistent' if c.consistent else 'rejected'}){eta}; "
                  f"final error {summary.final_error.value:.3f} m; mean NEES {summary.nees_mean.value:.2f}")
    return fig
