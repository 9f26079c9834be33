"""Plan figures (``tmpgen plot``): the plan on the map with its belief, and the trace per step.

The figures draw a :class:`~tmpgen.check.planned.PlanReport` (the exact EKF along the plan, read
from a build-and-solve directory by :func:`~tmpgen.check.planned.load_report`).  Two figures,
each written as PNG and SVG (atomically, :func:`tmpgen.fileio.write_outputs`):

* ``plan.png``/``.svg``: walls, roadmap, landmarks (with names and sensor ranges), start and goal,
  the plan's path and the ``k``-sigma position ellipse at every belief step (outlined red where
  it leaves the safe space, the validator's test at the planning step).  The ellipse of the
  2x2 position block ``P`` of ``Sigma`` is ``{x : (x - mu)^T P^-1 (x - mu) <= k^2}``: semi-axes
  ``k sqrt(lambda_i)`` along the eigenvectors of ``P`` (drawn as a matplotlib ``Ellipse`` with
  width/height ``2 k sqrt(lambda_i)`` and the angle of the major eigenvector);
* ``trace.png``/``.svg`` (the paper's Fig. 4): ``tr(Sigma)`` against the step index and against
  the distance driven, exact EKF (filled markers where a landmark was measured), the trace-mode
  approximation, the planner's final value and ``eta``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..fileio import PLOT_FILES  # the files write_plots writes (re-exported)
from ..check.planned import PlanReport, ReportError, load_report, no_plan_reason
from ..compiler.manifest import Manifest

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


__all__ = ["plan_figure", "trace_figure", "ellipses_inside", "plot_files", "write_plots", "write_map_plots",
           "PLOT_FILES"]

PATH_COLOUR = "#08519c"
ELLIPSE_COLOUR = "#756bb1"
APPROX_COLOUR = "#e6550d"
UNSAFE_COLOUR = "#cb181d"


# --------------------------------------------------------------------------------------------
# Figures


def ellipse_params(P: np.ndarray, k: float) -> tuple[float, float, float]:
    """``(width, height, angle_deg)`` of the ``k``-sigma ellipse of the 2x2 covariance ``P``.

    ``P = l1 v1 v1^T + l2 v2 v2^T`` with ``l1 >= l2``: width ``2 k sqrt(l1)`` along ``v1``, height
    ``2 k sqrt(l2)``, angle ``atan2(v1_y, v1_x)`` in degrees (negative round-off clipped to 0).
    """
    P = np.asarray(P, dtype=float)
    if P.shape != (2, 2) or not np.all(np.isfinite(P)):
        raise ReportError(f"ellipse: covariance must be a finite 2x2 matrix, got {P.tolist()}")
    lam, vec = np.linalg.eigh(0.5 * (P + P.T))
    l2, l1 = (max(float(v), 0.0) for v in lam)
    v1 = vec[:, 1]
    return 2.0 * k * math.sqrt(l1), 2.0 * k * math.sqrt(l2), math.degrees(math.atan2(v1[1], v1[0]))


def draw_path(ax: "Axes", report: PlanReport, *, labels: bool = True, zorder: float = 6) -> None:
    """The plan's path (thick blue) with its waypoints numbered in visiting order (unless
    ``labels`` is False)."""
    xy = np.array([report.roadmap.nodes[i].xy for i in report.nodes])
    ax.plot(xy[:, 0], xy[:, 1], color=PATH_COLOUR, linewidth=2.2, zorder=zorder, solid_capstyle="round")
    ax.plot(report.poses[:, 0], report.poses[:, 1], linestyle="none", marker=".", markersize=3,
            color=PATH_COLOUR, zorder=zorder)
    if not labels:
        return
    for j, i in enumerate(report.nodes[1:-1], start=1):
        nd = report.roadmap.nodes[i]
        ax.annotate(f"{j}:{nd.name}", nd.xy, textcoords="offset points", xytext=(4, 4), fontsize=7,
                    color=PATH_COLOUR, fontweight="bold", zorder=zorder + 1)


def ellipses_inside(report: PlanReport, k: float) -> np.ndarray:
    """Per belief step: is the ``k``-sigma position ellipse inside the safe space (the validator's
    test, :func:`tmpgen.scenario.geometry.ellipse_polygon` against ``world.safe``, at the planning step)?"""
    import shapely

    from ..scenario.geometry import ellipse_polygon

    polys = [ellipse_polygon(p[:2], S[:2, :2], k) for p, S in zip(report.poses, report.covariances)]
    return np.asarray(shapely.covers(report.world.safe, np.array(polys, dtype=object)), dtype=bool)


def draw_ellipses(ax: "Axes", report: PlanReport, k: float, *, colour: str = ELLIPSE_COLOUR, fill: bool = True,
                  zorder: float = 5) -> int:
    """The ``k``-sigma position ellipse after every belief step (and at the start), filled
    translucent (``fill``) or outlined only; those leaving the safe space are outlined in red.
    Returns how many leave it."""
    from matplotlib.patches import Ellipse

    inside = ellipses_inside(report, k)
    for pose, S, seen, ok in zip(report.poses, report.covariances, report.observed, inside):
        w, h, ang = ellipse_params(S[:2, :2], k)
        if fill:
            ax.add_patch(Ellipse((pose[0], pose[1]), w, h, angle=ang, facecolor=colour, alpha=0.18 if seen else 0.10,
                                 edgecolor=colour, linewidth=0.7, zorder=zorder))
        else:
            ax.add_patch(Ellipse((pose[0], pose[1]), w, h, angle=ang, facecolor="none", edgecolor=colour,
                                 linewidth=0.9, zorder=zorder))
        if not ok:
            ax.add_patch(Ellipse((pose[0], pose[1]), w, h, angle=ang, facecolor="none", edgecolor=UNSAFE_COLOUR,
                                 linewidth=1.1, zorder=zorder))
    return int(np.count_nonzero(~inside))


def plan_handles(k: float, *, colour: str = ELLIPSE_COLOUR, fill: bool = True, unsafe: bool = True) -> list[Any]:
    """Legend entries of :func:`draw_path` and :func:`draw_ellipses` (drawn with ``colour`` and
    ``fill``; the unsafe outline only when ``unsafe``)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    ellipse = (Patch(facecolor=colour, alpha=0.3, edgecolor=colour, label=f"planned {k:g}-sigma position ellipses")
               if fill else Patch(facecolor="none", edgecolor=colour, label=f"planned {k:g}-sigma position ellipses"))
    handles = [Line2D([], [], color=PATH_COLOUR, linewidth=2.2, label="planned path"), ellipse]
    if unsafe:
        handles.append(Patch(facecolor="none", edgecolor=UNSAFE_COLOUR, label="ellipse leaving the safe space"))
    return handles


def plan_figure(report: PlanReport, *, k_sigma: float | None = None, labels: bool | None = None,
                edges: bool = True) -> "Figure":
    """The map, the roadmap, the plan's path and the ``k_sigma`` ellipses at every belief step.

    ``labels``: name every pose (True), none (False) or, by default, every pose of a roadmap of
    at most :data:`tmpgen.report.plotting.LABEL_LIMIT` and else only the plan's waypoints (numbered in
    visiting order); ``edges`` False leaves out the roadmap's edges.  ``k_sigma``: default the one
    the task was planned at (``report.planned_at``); another is named as such in the title."""
    from .plotting import (draw_roadmap, draw_scenario, figure_legend, new_figure, path_text, pose_labels,
                           roadmap_handles, scenario_handles, set_title)

    if k_sigma is None:
        k_sigma = report.k_sigma
    if not (k_sigma > 0 and math.isfinite(k_sigma)):
        raise ReportError(f"k_sigma: must be a finite number > 0, got {k_sigma!r}")
    minx, miny, maxx, maxy = report.world.bounds
    height = min(14.0, max(2.5, 10.0 * (maxy - miny) / max(maxx - minx, 1e-9) + 0.8)) + 1.2  # + title, legend
    fig, ax = new_figure(10.0, height, world=report.world, layout="constrained")
    draw_scenario(ax, report.scenario, report.world)
    named = pose_labels(report.roadmap, labels, report.nodes)
    draw_roadmap(ax, report.roadmap, headings=False, edges=edges, labels=named - set(report.nodes))
    unsafe = draw_ellipses(ax, report, k_sigma)
    draw_path(ax, report, labels=bool(named))
    sc = report.scenario
    eta = "" if report.eta is None else f", eta {report.eta:g}"
    given = "" if k_sigma == report.k_sigma else f" (given; the task was planned at {report.k_sigma:g})"
    set_title(ax, f"{sc.name}: plan of {len(report.plan.steps)} edges, {report.distance[-1]:.2f} m, "
                  f"{len(report.covariances) - 1} belief steps (Delta {sc.planning.delta:g}, dFactor "
                  f"{sc.planning.dfactor:g}), {report.flavour}, belief mode {report.belief_mode}\n"
                  f"tr(Sigma_g) = {report.goal_trace:.4g} (exact EKF){eta}; {unsafe} of {len(report.covariances)} "
                  f"{k_sigma:g}-sigma ellipses{given} (planning-step EKF) leave the safe space\n"
                  f"path {path_text(report.names)}")
    figure_legend(fig, [*scenario_handles(), *roadmap_handles(edges=edges), *plan_handles(k_sigma)])
    return fig


def _trace_panel(ax: "Axes", report: PlanReport, x: np.ndarray, xlabel: str) -> None:
    """One panel of :func:`trace_figure` against ``x`` (step index or distance): the waypoints
    are named on a top axis, where they do not cover the curve, and ``eta`` is named on its line."""
    tr = report.traces
    seen = np.array(report.observed)
    ax.plot(x, tr, color=PATH_COLOUR, linewidth=1.4, label="exact EKF", zorder=3)
    ax.plot(x[seen], tr[seen], linestyle="none", marker="o", markersize=4, color=PATH_COLOUR,
            label="step with a landmark measurement", zorder=4)
    ax.plot(x[~seen], tr[~seen], linestyle="none", marker="o", markersize=4, markerfacecolor="white",
            color=PATH_COLOUR, label="step without measurement", zorder=4)
    if report.approx_traces is not None:
        ax.plot(x, report.approx_traces, color=APPROX_COLOUR, linestyle="--", marker="x", markersize=4,
                linewidth=1.1, label="trace mode, per-step maps", zorder=3)
    if report.approx_node_traces is not None:
        ax.plot(x[list(report.node_steps)], report.approx_node_traces, linestyle="none", marker="s", markersize=6,
                markerfacecolor="none", color=APPROX_COLOUR, markeredgewidth=1.3,
                label="trace mode at waypoints, per-edge maps (planner's value)", zorder=5)
    if report.planner_trace is not None:
        ax.plot([x[-1]], [report.planner_trace], linestyle="none", marker="D", markersize=7, color=APPROX_COLOUR,
                markeredgecolor="black", label="planner's final trace (result.json)", zorder=5)
    if report.eta is not None:
        ax.axhline(report.eta, color=UNSAFE_COLOUR, linestyle=":", linewidth=1.2, label=f"eta = {report.eta:g}")
        ax.annotate(f"eta = {report.eta:g}", (0.01, report.eta), xycoords=("axes fraction", "data"),
                    xytext=(0, 2), textcoords="offset points", fontsize=7, color=UNSAFE_COLOUR, va="bottom")
    at = x[list(report.node_steps)]
    for v in at:
        ax.axvline(v, color="#bdbdbd", linewidth=0.6, zorder=1)
    top = ax.secondary_xaxis("top")
    top.set_xticks(at, labels=list(report.names), rotation=90, fontsize=7, color="#525252")
    top.tick_params(length=2, pad=1)
    ax.set_xlabel(xlabel)
    ax.set_yscale("log")
    ax.grid(True, which="both", linewidth=0.3, alpha=0.6)


def trace_figure(report: PlanReport) -> "Figure":
    """The paper's Fig. 4: the trace after every belief update, against step index and distance."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .plotting import figure_legend, wrap_title

    fig = Figure(figsize=(11.0, 5.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(1, 2, sharey=True)
    steps = np.arange(len(report.covariances), dtype=float)
    _trace_panel(a1, report, steps, "belief update (step index)")
    _trace_panel(a2, report, report.distance, "distance driven [m]")
    a1.set_ylabel("tr(Sigma)  [m^2 + rad^2]")
    figure_legend(fig, a1.get_legend_handles_labels()[0], ncol=4)
    sc = report.scenario
    fig.suptitle(wrap_title(f"{sc.name}: trace of the covariance per belief update (waypoints on top), "
                            f"Delta*dFactor = {sc.planning.delta_trans:g} m; tr(Sigma_g) = {report.goal_trace:.4g} "
                            f"(exact EKF)", 11.0, 9), fontsize=9)
    return fig


def plot_files(report: PlanReport, *, k_sigma: float | None = None, labels: bool | None = None,
               edges: bool = True) -> dict[str, bytes]:
    """``{file name: bytes}`` of :data:`PLOT_FILES` (deterministic: no dates, fixed SVG id salt);
    ``labels`` and ``edges`` as :func:`plan_figure`'s."""
    import matplotlib

    from .plotting import figure_bytes

    figs = {"plan": plan_figure(report, k_sigma=k_sigma, labels=labels, edges=edges), "trace": trace_figure(report)}
    with matplotlib.rc_context({"svg.hashsalt": "tmpgen", "svg.fonttype": "path"}):
        return {f"{stem}.{fmt}": figure_bytes(fig, fmt) for stem, fig in sorted(figs.items())
                for fmt in ("png", "svg")}


def write_plots(directory: str | Path, out: str | Path | None = None, *, k_sigma: float | None = None,
                plan_path: str | Path | None = None, labels: bool | None = None, edges: bool = True) -> list[Path]:
    """Load ``directory`` and write :data:`PLOT_FILES` into ``out`` (default: ``directory``);
    ``labels`` and ``edges`` as :func:`plan_figure`'s.

    ``directory`` is held for the read (:func:`tmpgen.fileio.held_directories`): a solve cannot
    replace the plan between the read and the plots' publish."""
    from ..fileio import held_directories, publish

    d = _plot_source(directory)
    with held_directories(d, Path(out) if out is not None else d) as target:
        report = load_report(d, plan_path=plan_path)
        return publish(target, plot_files(report, k_sigma=k_sigma, labels=labels, edges=edges))


def _plot_source(directory: str | Path) -> Path:
    d = Path(directory)
    if not d.is_dir():
        raise ReportError(f"{d}: not a directory")
    return d


def map_files(directory: str | Path) -> dict[str, bytes]:
    """``plan.png``/``plan.svg`` of a build without a plan: the map, the roadmap (names.json's,
    checked against roadmap.json), landmarks, start and goal, titled with why there is no plan."""
    import matplotlib

    from ..scenario.geometry import build_world
    from .plotting import figure_bytes, roadmap_figure, set_title

    d = _plot_source(directory)
    manifest = Manifest.load(d, error=ReportError)
    scenario = manifest.scenario(error=ReportError)
    world = build_world(scenario.map, scenario.robot.radius)
    roadmap = manifest.build_roadmap(d, error=ReportError)
    fig = roadmap_figure(scenario, world, roadmap)
    ax = fig.axes[0]
    reason = no_plan_reason(d)
    set_title(ax, f"{ax.get_title()}\nno plan: {reason if len(reason) <= 400 else reason[:399] + '…'}", fontsize=8)
    relaxed = _relaxed_answer(d)
    if relaxed is not None:
        _draw_relaxed(ax, roadmap, relaxed, d / "relaxed" / "relaxed.json")
    fig.tight_layout()
    with matplotlib.rc_context({"svg.hashsalt": "tmpgen", "svg.fonttype": "path"}):
        return {f"plan.{fmt}": figure_bytes(fig, fmt) for fmt in ("png", "svg")}


#: The relaxed plan's path and its bottleneck on an unsolved directory's figure.
RELAXED_COLOUR = "#e6550d"
BOTTLENECK_COLOUR = "#cb181d"


def _relaxed_answer(d: Path) -> dict[str, Any] | None:
    """``relaxed/relaxed.json`` (:mod:`tmpgen.relax`: written after "no safe plan"), or None."""
    from ..errors import InputFileError
    from ..fileio import read_json
    from ..limits import JSON_BYTES

    f = d / "relaxed" / "relaxed.json"
    if not f.is_file():
        return None
    try:
        info = read_json(f, JSON_BYTES, "relaxed answer")
    except InputFileError as exc:
        raise ReportError(str(exc)) from None
    if not isinstance(info, dict):
        raise ReportError(f"{f}: the relaxed answer must be a JSON object, got {type(info).__name__}")
    return info


def _draw_relaxed(ax: "Axes", roadmap: Any, info: dict[str, Any], source: Path) -> None:
    """The relaxed plan's path (dashed: NOT safe at the requested k) and its bottleneck: the
    clearance circle the ``k``-sigma disc must fit in, and what the route's sigma reaches there."""
    from matplotlib.patches import Circle

    try:
        xy = np.array([roadmap.nodes[roadmap.index[str(n)]].xy for n in info["path"]], dtype=float)
        neck = info["bottleneck"]
        bx, by, clear = float(neck["x"]), float(neck["y"]), float(neck["clearance"])
        k, k_req = float(info["k_sigma"]), float(info["k_requested"])
        need, got = float(neck["sigma_needed"]), float(neck["sigma_reached"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ReportError(f"{source}: not a relaxed answer of this roadmap ({type(exc).__name__}: {exc})") from None
    ax.plot(xy[:, 0], xy[:, 1], color=RELAXED_COLOUR, linewidth=1.8, linestyle="--", zorder=6,
            label=f"best route without the constraint (safe only to k = {k:.3g}, NOT {k_req:g})")
    ax.add_patch(Circle((bx, by), max(clear, 1e-3), fill=False, edgecolor=BOTTLENECK_COLOUR, linewidth=1.2, zorder=7))
    ax.plot([bx], [by], linestyle="none", marker="X", markersize=9, color=BOTTLENECK_COLOUR, markeredgecolor="black",
            zorder=8, label=f"bottleneck: clearance {clear:.2f} m needs sigma <= {need:.3f} m, the route reaches {got:.3f} m")
    ax.legend(loc="best", fontsize=7, framealpha=0.85)


def write_map_plots(directory: str | Path, out: str | Path | None = None) -> list[Path]:
    """:func:`map_files` of ``directory`` into ``out`` (default: ``directory``), replacing every
    plot of an earlier plan (:data:`PLOT_FILES`: no trace.png of another plan stays)."""
    from ..fileio import held_directories, publish

    d = _plot_source(directory)
    with held_directories(d, Path(out) if out is not None else d) as target:
        return publish(target, map_files(d), replaces=PLOT_FILES)


# --------------------------------------------------------------------------- the trade-off front

#: Files of ``tmpgen solve --pareto``.
PARETO_FILES = ("pareto.json", "pareto.md", "pareto.png", "pareto.svg")


def pareto_rows(result: Any) -> list[dict[str, Any]]:
    """One row per point of both fronts (``tmpgen.solve.ParetoResult``): planner, index, the trace
    weight it minimised (ENHSP), distance, trace and the task's cost ``dist + w tr``."""
    w = result.trace_weight
    rows = []
    for name, front in (("enhsp", result.enhsp), ("exact", result.exact)):
        for i, q in enumerate(front.points):
            rows.append({"planner": name, "point": i, "weight": getattr(q, "weight", None), "distance": q.distance,
                         "trace": q.trace, "cost": q.cost(w)})
    return rows


def pareto_table(result: Any) -> str:
    """The Markdown table of :func:`pareto_rows` and a line with both optima and ENHSP's gap."""
    w = result.trace_weight
    lines = [f"| planner | point | weight minimised | distance [m] | trace | J = dist + {w:g} tr |",
             "|---|---:|---:|---:|---:|---:|"]
    for r in pareto_rows(result):
        wt = "" if r["weight"] is None else f"{r['weight']:g}"
        lines.append(f"| {r['planner']} | {r['point']} | {wt} | {r['distance']:.3f} | {r['trace']:.4f} "
                     f"| {r['cost']:.4f} |")
    a, b = result.enhsp.best(w), result.exact.best(w)
    summary = []
    for name, q, front in (("ENHSP", a, result.enhsp), ("exact", b, result.exact)):
        done = "complete" if front.complete else "cut short"
        summary.append(f"{name}: best J {q.cost(w):.4f}" if q is not None else f"{name}: no point")
        summary[-1] += f" ({len(front.points)} points, {done}, {front.searches} searches, {front.seconds:.1f} s)"
    gap = result.gap
    summary.append("gap to the exact optimum: " + ("n/a" if gap is None else f"{100 * gap:.2f} %"))
    return "\n".join(lines) + "\n\n" + "; ".join(summary) + "\n"


def pareto_figure(result: Any) -> "Figure":
    """Distance against goal trace: ENHSP's points and the exact front (steps), the iso-cost line
    through the exact optimum."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w = result.trace_weight
    fig = Figure(figsize=(6.0, 4.2), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ex = result.exact.points
    if ex:
        ax.step([q.trace for q in ex], [q.distance for q in ex], where="post", color="#3182bd", lw=1, alpha=0.6)
        ax.plot([q.trace for q in ex], [q.distance for q in ex], "o", color="#3182bd", label="exact front")
    en = result.enhsp.points
    if en:
        ax.plot([q.trace for q in en], [q.distance for q in en], "x", color="#e6550d", ms=9, mew=2,
                label="ENHSP (anytime)")
    best = result.exact.best(w)
    if best is not None and w > 0 and ex:
        ts = np.linspace(min(q.trace for q in ex + en), max(q.trace for q in ex + en), 2)
        ax.plot(ts, best.cost(w) - w * ts, "--", color="#7f7f7f", lw=1, label=f"J = {best.cost(w):.3f}")
    ax.set_xlabel("goal trace tr(Sigma_g)")
    ax.set_ylabel("distance [m]")
    ax.set_title(f"distance / trace trade-off (w = {w:g})")
    ax.grid(alpha=0.3)
    if ex or en:  # an empty front has nothing to label
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def pareto_files(result: Any) -> dict[str, str | bytes]:
    """``{file name: content}`` of :data:`PARETO_FILES` (deterministic SVG)."""
    import matplotlib

    from .plotting import figure_bytes

    data = {"trace_weight": result.trace_weight, "gap": result.gap, "points": pareto_rows(result),
            "complete": {"enhsp": result.enhsp.complete, "exact": result.exact.complete}}
    fig = pareto_figure(result)
    with matplotlib.rc_context({"svg.hashsalt": "tmpgen", "svg.fonttype": "path"}):
        plots = {f"pareto.{fmt}": figure_bytes(fig, fmt) for fmt in ("png", "svg")}
    return {"pareto.json": json.dumps(data, indent=1, sort_keys=True) + "\n", "pareto.md": pareto_table(result),
            **plots}
