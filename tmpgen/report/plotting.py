"""Map and roadmap drawings: small ``draw_*(ax, ...)`` functions and an atomic :func:`save_figure`.

Each ``draw_*`` function draws one layer onto a matplotlib ``Axes`` and returns nothing, so later
stages compose their own figures (plans, belief ellipses) on top of :func:`draw_scenario`.
Figures are built with :func:`new_figure` -- a bare ``matplotlib.figure.Figure`` with an Agg
canvas, no pyplot and no global backend state -- so plotting works headless and in threads.
Colours and z-orders: free space white, walls grey (z 1), roadmap edges light blue (z 2), nodes
(z 3), landmarks and their sensor-range circles orange (z 4), start/goal (z 5).  Pose names are
drawn for the poses :func:`pose_labels` picks: every pose of a roadmap of at most
:data:`LABEL_LIMIT` poses, else only those on the plan.  Titles are wrapped to the figure's width
(:func:`wrap_title`) and :func:`figure_bytes` crops to the drawn area, so nothing is clipped.
"""

from __future__ import annotations

import io
import math
import textwrap
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import shapely
import shapely.geometry.polygon

from ..fileio import write_outputs

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..scenario.geometry import WorldMap
    from ..roadmap.roadmap import Roadmap
    from ..scenario.scenario import Scenario

WALL_COLOUR = "#7f7f7f"
EDGE_COLOUR = "#9ecae1"
NODE_COLOUR = "#3182bd"
SEEING_COLOUR = "#e6550d"
LANDMARK_COLOUR = "#fd8d3c"
START_COLOUR = "#31a354"
GOAL_COLOUR = "#de2d26"

#: Above this many poses only the plan's poses are named by default (the rest crowd the map).
LABEL_LIMIT = 60


def pose_labels(roadmap: "Roadmap", labels: bool | None = None, plan: Sequence[int] = ()) -> frozenset[int]:
    """The roadmap nodes whose names are drawn: all (``labels`` True), none (False) or, by default
    (None), all when the roadmap has at most :data:`LABEL_LIMIT` poses and else the ``plan``'s."""
    n = len(roadmap.nodes)
    if labels is None:
        labels = n <= LABEL_LIMIT
        if not labels:
            return frozenset(plan)
    return frozenset(range(n)) if labels else frozenset()


def wrap_title(text: str, width: float, fontsize: float) -> str:
    """``text`` with each of its lines wrapped to fit ``width`` inches at ``fontsize`` points
    (a character is taken as 0.55 em wide: DejaVu Sans' mean over digits and lower case)."""
    chars = max(20, int(width * 72.0 / (0.55 * fontsize)))
    return "\n".join(textwrap.fill(line, chars, break_on_hyphens=False) for line in text.splitlines())


def set_title(ax: "Axes", text: str, fontsize: float = 8.0) -> None:
    """``ax``'s title, wrapped to the width of its figure (:func:`wrap_title`)."""
    width = float(ax.figure.get_figwidth())  # type: ignore[union-attr]  # new_figure's axes are on a Figure
    ax.set_title(wrap_title(text, width, fontsize), fontsize=fontsize)


def path_text(names: Sequence[str], limit: int = 16) -> str:
    """``s -> wp3 -> ... -> g``; more than ``limit`` names keep the first and last ``limit // 2``."""
    if len(names) > limit:
        half = limit // 2
        names = [*names[:half], f"... ({len(names) - 2 * half} more)", *names[-half:]]
    return " -> ".join(names)


def new_figure(width: float = 8.0, height: float | None = None, *, world: "WorldMap | None" = None,
               dpi: int = 100, layout: Literal["constrained", "compressed", "tight"] | None = None
               ) -> tuple["Figure", "Axes"]:
    """A figure with one equal-aspect axes; ``height`` defaults to the map's aspect ratio;
    ``layout`` is matplotlib's (``"constrained"`` makes room for titles and outside legends)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if height is None:
        height = width * 0.6
        if world is not None:
            minx, miny, maxx, maxy = world.bounds
            height = max(2.5, min(2.0 * width, width * (maxy - miny) / max(maxx - minx, 1e-9) + 0.8))
    fig = Figure(figsize=(width, height), dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_aspect("equal")
    ax.set_anchor("S")  # spare height goes above the title, where figure_bytes crops it
    return fig, ax


def draw_walls(ax: "Axes", world: "WorldMap") -> None:
    """Fill everything outside the free space (obstacles, walls) in grey; outline the free space."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    minx, miny, maxx, maxy = world.bounds
    ax.add_patch(PathPatch(_polygon_path(MplPath, shapely.box(minx, miny, maxx, maxy).difference(world.free)),
                           facecolor=WALL_COLOUR, edgecolor="none", zorder=1))
    for part in shapely.get_parts(world.free):
        x, y = part.exterior.xy
        ax.plot(x, y, color="black", linewidth=0.8, zorder=1)
    pad = 0.02 * max(maxx - minx, maxy - miny)
    ax.set_xlim(minx - pad, maxx + pad)
    ax.set_ylim(miny - pad, maxy + pad)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_landmarks(ax: "Axes", scenario: "Scenario", *, ranges: bool = True) -> None:
    """Landmarks as orange stars with their names and (optionally) the sensor-range circles."""
    from matplotlib.patches import Circle

    for lm in scenario.landmarks:
        if ranges:
            ax.add_patch(Circle((lm.x, lm.y), scenario.sensor.range, facecolor=LANDMARK_COLOUR,
                                alpha=0.08, edgecolor=LANDMARK_COLOUR, linewidth=0.6, zorder=4))
        ax.plot([lm.x], [lm.y], marker="*", markersize=11, color=LANDMARK_COLOUR,
                markeredgecolor="black", markeredgewidth=0.5, zorder=4)
        ax.annotate(lm.name, (lm.x, lm.y), textcoords="offset points", xytext=(5, 5), fontsize=7, zorder=4)


def draw_roadmap(ax: "Axes", roadmap: "Roadmap", *, headings: bool = True, edges: bool = True,
                 labels: Collection[int] | None = None) -> None:
    """Edges (each segment once; none when ``edges`` is False), nodes (orange when they see a
    landmark), their headings and the names of the nodes in ``labels`` (default:
    :func:`pose_labels`; start and goal are named by :func:`draw_start_goal`)."""
    from matplotlib.collections import LineCollection

    if edges:
        segs = [(roadmap.nodes[e.source].xy, roadmap.nodes[e.target].xy)
                for e in roadmap.edges if e.source < e.target]
        if segs:
            ax.add_collection(LineCollection(segs, colors=EDGE_COLOUR, linewidths=0.6, zorder=2))
    xs = [nd.x for nd in roadmap.nodes]
    ys = [nd.y for nd in roadmap.nodes]
    colours = [SEEING_COLOUR if nd.sees else NODE_COLOUR for nd in roadmap.nodes]
    ax.scatter(xs, ys, s=12, c=colours, zorder=3)
    if headings:
        u = [0.3 * math.cos(nd.theta) for nd in roadmap.nodes]
        v = [0.3 * math.sin(nd.theta) for nd in roadmap.nodes]
        ax.quiver(xs, ys, u, v, angles="xy", scale_units="xy", scale=1, width=0.002,
                  color=colours, zorder=3)
    for i in sorted(pose_labels(roadmap) if labels is None else labels):
        if i in (roadmap.start, roadmap.goal):
            continue  # draw_start_goal labels them
        nd = roadmap.nodes[i]
        ax.annotate(nd.name, nd.xy, textcoords="offset points", xytext=(3, -8), fontsize=5, zorder=3)


def draw_start_goal(ax: "Axes", scenario: "Scenario") -> None:
    """Start (green circle, mu0) and goal (red square) with heading arrows."""
    for (x, y, th), marker, colour, label in ((scenario.start, "o", START_COLOUR, "s"),
                                              (scenario.goal, "s", GOAL_COLOUR, "g")):
        ax.plot([x], [y], marker=marker, markersize=9, color=colour, markeredgecolor="black", zorder=5)
        ax.annotate(label, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=9,
                    fontweight="bold", zorder=5)
        ax.arrow(x, y, 0.5 * math.cos(th), 0.5 * math.sin(th), width=0.03, color=colour, zorder=5)


def draw_scenario(ax: "Axes", scenario: "Scenario", world: "WorldMap", *, ranges: bool = True) -> None:
    """Walls, landmarks (with sensor ranges), start and goal."""
    draw_walls(ax, world)
    draw_landmarks(ax, scenario, ranges=ranges)
    draw_start_goal(ax, scenario)


def roadmap_figure(scenario: "Scenario", world: "WorldMap", roadmap: "Roadmap") -> "Figure":
    """The ``tmpgen sample`` picture: the scenario with the sampled roadmap on top."""
    fig, ax = new_figure(world=world)
    draw_scenario(ax, scenario, world)
    draw_roadmap(ax, roadmap)
    seeing = sum(1 for nd in roadmap.nodes if nd.sees)
    set_title(ax, f"{scenario.name}: {len(roadmap.nodes)} poses ({seeing} see a landmark), "
                  f"{len(roadmap.edges) // 2} edges, seed {roadmap.seed}", fontsize=9)
    fig.tight_layout()
    return fig


def scenario_handles() -> list[Any]:
    """Legend entries of :func:`draw_scenario`'s layers: walls, landmarks, start and goal."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [
        Patch(facecolor=WALL_COLOUR, label="walls / obstacles"),
        Line2D([], [], linestyle="none", marker="*", markersize=10, color=LANDMARK_COLOUR, markeredgecolor="black",
               label="landmark (sensor range)"),
        Line2D([], [], linestyle="none", marker="o", markersize=7, color=START_COLOUR, markeredgecolor="black",
               label="start s (mu0)"),
        Line2D([], [], linestyle="none", marker="s", markersize=7, color=GOAL_COLOUR, markeredgecolor="black",
               label="goal g"),
    ]


def roadmap_handles(*, edges: bool = True) -> list[Any]:
    """Legend entries of :func:`draw_roadmap`'s layers (the edge only when ``edges``)."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=EDGE_COLOUR, label="roadmap edge")] if edges else []
    return handles + [
        Line2D([], [], linestyle="none", marker="o", markersize=4, color=NODE_COLOUR, label="pose"),
        Line2D([], [], linestyle="none", marker="o", markersize=4, color=SEEING_COLOUR, label="pose seeing a landmark"),
    ]


def figure_legend(fig: "Figure", handles: Sequence[Any], *, ncol: int = 5) -> None:
    """One legend for the whole figure, below the axes (outside them: a constrained-layout figure
    makes room for it)."""
    fig.legend(handles=list(handles), loc="outside lower center", ncol=min(ncol, max(1, len(handles))),
               fontsize=7, frameon=False)


def figure_bytes(fig: "Figure", fmt: str = "png") -> bytes:
    """The rendered figure, cropped to what is drawn (``bbox_inches="tight"``: a long title or an
    outside legend is never cut off), with no timestamps in the metadata, so equal figures give
    equal bytes."""
    buf = io.BytesIO()
    metadata: dict[str, Any] = {"Software": None} if fmt == "png" else {}
    if fmt == "pdf":
        metadata = {"CreationDate": None, "ModDate": None}
    elif fmt == "svg":
        metadata = {"Date": None}
    fig.savefig(buf, format=fmt, metadata=metadata, bbox_inches="tight", pad_inches=0.1)
    return buf.getvalue()


def save_figure(fig: "Figure", path: str | Path) -> Path:
    """Write ``fig`` to ``path`` atomically; the format follows the suffix (png, pdf, svg)."""
    p = Path(path)
    fmt = p.suffix.lstrip(".").lower() or "png"
    return write_outputs(p.parent, {p.name: figure_bytes(fig, fmt)})[0]


def _polygon_path(MplPath: Any, geom: Any) -> Any:
    """A matplotlib Path of a (Multi)Polygon, holes included (even-odd fill)."""
    import numpy as np

    verts: list[Any] = []
    codes: list[int] = []
    for poly in shapely.get_parts(geom):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        poly = shapely.geometry.polygon.orient(poly, 1.0)  # holes clockwise: nonzero fill leaves them
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)
            verts.extend(xy)
            codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY])
    if not verts:
        return MplPath(np.zeros((1, 2)), [MplPath.MOVETO])
    return MplPath(np.asarray(verts), codes)
