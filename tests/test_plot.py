"""tmpgen plot / tmpgen.report.report: figures of a solved directory, errors naming the file.

The directories are made without the planner: the sampled corridor roadmap, a names.json with the
fields the report reads, and the shortest roadmap path as a plan (Dijkstra on edge lengths).
"""

from __future__ import annotations

import heapq
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.report.report import PLOT_FILES, ellipse_params, plot_files
from tmpgen.check.planned import ReportError, load_report, path_nodes
from tmpgen.plan import Plan

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def corridor():
    from tmpgen.scenario.geometry import build_world
    from tmpgen.roadmap.sampling import sample_roadmap
    from tmpgen.scenario.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "corridor.yaml")
    world = build_world(sc.map, sc.robot.radius)
    return sc, sample_roadmap(sc, world)


def _shortest(rm) -> list[int]:
    dist, prev, pq = {rm.start: 0.0}, {}, [(0.0, rm.start)]
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist.get(u, math.inf):
            continue
        for e in rm.out_edges[u]:
            if d + e.length < dist.get(e.target, math.inf):
                dist[e.target], prev[e.target] = d + e.length, u
                heapq.heappush(pq, (d + e.length, e.target))
    path = [rm.goal]
    while path[-1] != rm.start:
        path.append(prev[path[-1]])
    return path[::-1]


def _plan_text(rm, path) -> str:
    t, lines = 0.0, []
    for a, b in zip(path, path[1:]):
        lines.append(f"{t:.6f}: (goto_waypoint {rm.nodes[a].name} {rm.nodes[b].name})\n")
        t += rm.edge(a, b).length + 1.0
    return "".join(lines)


def make_dir(d: Path, corridor, belief: str = "covariance", *, result: float | None = None) -> Path:
    sc, rm = corridor
    d.mkdir(parents=True, exist_ok=True)
    (d / "plan.pddl").write_text(_plan_text(rm, _shortest(rm)))
    (d / "roadmap.json").write_text(json.dumps(rm.to_json()))
    pl = {k: getattr(sc.planning, k) for k in ("poses", "delta", "dfactor", "horizon", "eta", "seed")}
    (d / "names.json").write_text(json.dumps({
        "format": 1, "scenario": {"path": str(ROOT / "scenarios" / "corridor.yaml")},
        "planning": pl, "options": {"belief": belief, "flavour": "pddl+"}}))
    if result is not None:
        (d / "result.json").write_text(json.dumps({"trace_at_goal": result}))
    return d


@pytest.fixture(scope="module")
def cov_dir(tmp_path_factory, corridor):
    return make_dir(tmp_path_factory.mktemp("cov"), corridor, result=0.125)


@pytest.fixture(scope="module")
def trace_report(tmp_path_factory, corridor):
    return load_report(make_dir(tmp_path_factory.mktemp("tr"), corridor, "trace"))


# ----------------------------------------------------------------------------- the CLI


@pytest.mark.slow
def test_cli_writes_png_and_svg(cov_dir, tmp_path):
    res = CliRunner().invoke(cli, ["plot", str(cov_dir), "-o", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    for name in PLOT_FILES:
        data = (tmp_path / "out" / name).read_bytes()
        assert len(data) > 5000, name
        if name.endswith(".png"):
            assert data[:8] == b"\x89PNG\r\n\x1a\n"
        else:
            assert b"<svg" in data[:2000]
        assert str(tmp_path / "out" / name) in res.output
    assert not list((tmp_path / "out").glob(".*.tmp"))  # atomic: no temporaries left


@pytest.mark.slow
def test_cli_default_output_is_the_directory(tmp_path, corridor):
    d = make_dir(tmp_path / "b", corridor)
    res = CliRunner().invoke(cli, ["plot", str(d), "-k", "2"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in d.glob("*.png")) == ["plan.png", "trace.png"]


@pytest.mark.slow
def test_same_input_same_bytes(cov_dir):
    rep = load_report(cov_dir)
    a, b = plot_files(rep), plot_files(rep)
    assert sorted(a) == sorted(PLOT_FILES)
    assert a == b


def _bad_names(d: Path) -> None:
    (d / "names.json").write_text("{not json")


def _unknown_wp(d: Path) -> None:
    (d / "plan.pddl").write_text("0.0: (goto_waypoint s nowhere)\n")


def _broken_chain(d: Path) -> None:
    lines = (d / "plan.pddl").read_text().splitlines()
    (d / "plan.pddl").write_text("\n".join(lines[1:]) + "\n")


def _other_action(d: Path) -> None:
    (d / "plan.pddl").write_text("0.0: (recharge s)\n")


def _garbage_plan(d: Path) -> None:
    (d / "plan.pddl").write_text("this is not a plan\n")


def _empty_plan(d: Path) -> None:
    (d / "plan.pddl").write_text("; nothing\n")


def _no_names(d: Path) -> None:
    (d / "names.json").unlink()


def _no_scenario_path(d: Path) -> None:
    names = json.loads((d / "names.json").read_text())
    names["scenario"] = {"name": "corridor"}
    (d / "names.json").write_text(json.dumps(names))


def _missing_scenario(d: Path) -> None:
    names = json.loads((d / "names.json").read_text())
    names["scenario"] = {"path": "/nonexistent/elsewhere.yaml"}
    (d / "names.json").write_text(json.dumps(names))


@pytest.mark.parametrize("breaker, match", [
    (_bad_names, r"names\.json: the names file is not valid JSON"),
    (_no_names, r"names\.json: no names file"),
    (_unknown_wp, r"plan\.pddl: step .*'nowhere' is not a waypoint of the roadmap"),
    (_broken_chain, r"plan\.pddl: step .*starts at .* but the robot is at 's'"),
    (_other_action, r"plan\.pddl: step .*expected \(goto_waypoint from to\)"),
    (_garbage_plan, r"plan\.pddl: line 1: not a plan line"),
    (_empty_plan, r"plan\.pddl: the plan has no steps"),
    (_no_scenario_path, r"names\.json: scenario\.path is missing"),
    (_missing_scenario, r"scenario file '/nonexistent/elsewhere\.yaml' not found"),
])
def test_errors_name_the_file(tmp_path, corridor, breaker, match):
    d = make_dir(tmp_path / "d", corridor)
    breaker(d)
    with pytest.raises(ReportError, match=match):
        load_report(d)
    res = CliRunner().invoke(cli, ["plot", str(d)])
    assert res.exit_code == 1
    assert "Error:" in res.output and str(d) in res.output
    assert not list(d.glob("*.png"))


def test_no_plan_says_what_the_solver_said(tmp_path, corridor):
    d = make_dir(tmp_path / "d", corridor)
    (d / "plan.pddl").unlink()
    (d / "result.json").write_text(json.dumps({"status": "unsolvable", "message": "ENHSP proved it"}))
    with pytest.raises(ReportError, match=r"plan\.pddl: no plan \(.*result\.json says unsolvable: ENHSP proved it\)"):
        load_report(d)


def test_not_a_directory(tmp_path):
    res = CliRunner().invoke(cli, ["plot", str(tmp_path / "missing")])
    assert res.exit_code == 1
    assert "missing: not a directory" in res.output


def test_bad_k_sigma(cov_dir):
    res = CliRunner().invoke(cli, ["plot", str(cov_dir), "-k", "0"])
    assert res.exit_code == 1 and "k-sigma" in res.output  # usage errors exit 1 (2 means "no plan exists")


# ----------------------------------------------------------------------------- the numbers


def test_report_matches_the_exact_ekf(cov_dir, corridor):
    from tmpgen.belief.belief import path_belief
    from tmpgen.scenario.geometry import build_world

    sc, rm = corridor
    rep = load_report(cov_dir)
    path = _shortest(rm)
    assert rep.nodes == tuple(path)
    pb = path_belief(sc, rm, build_world(sc.map, sc.robot.radius), path)
    assert rep.goal_trace == pytest.approx(pb.goal_trace, rel=1e-12)
    assert rep.distance[-1] == pytest.approx(sum(rm.edge(a, b).length for a, b in zip(path, path[1:])), rel=1e-9)
    assert rep.node_steps[0] == 0 and rep.node_steps[-1] == len(rep.covariances) - 1
    for j, s in enumerate(rep.node_steps):  # the nominal pose at each node's step is that node's pose
        assert rep.poses[s] == pytest.approx(np.array(rm.nodes[path[j]].pose), abs=1e-9)
    assert rep.planner_trace == 0.125 and rep.approx_traces is None and rep.approx_node_traces is None
    assert rep.observed[0] is False and any(rep.observed)


def test_trace_mode_approximation_is_close(trace_report):
    exact = trace_report.traces
    approx = np.array(trace_report.approx_traces)
    assert approx.shape == exact.shape
    assert approx[0] == pytest.approx(exact[0], rel=1e-12)  # both start at tr(Sigma0)
    assert np.max(np.abs(approx - exact) / exact) < 0.3
    assert approx[-1] == pytest.approx(exact[-1], rel=0.1)
    nodes = np.array(trace_report.approx_node_traces)  # per-edge maps: the lifted encoding's values
    assert nodes.shape == (len(trace_report.nodes),)
    assert nodes[0] == pytest.approx(exact[0], rel=1e-12)
    assert np.max(np.abs(nodes - exact[list(trace_report.node_steps)]) / exact[list(trace_report.node_steps)]) < 0.3


@pytest.mark.parametrize("P, k", [
    (np.diag([4.0, 1.0]), 3.0),
    (np.diag([1.0, 4.0]), 1.0),
    (np.array([[2.0, 0.9], [0.9, 1.0]]), 3.0),
    (np.array([[0.01, -0.004], [-0.004, 0.003]]), 2.0),
    (np.eye(2) * 1e-6, 3.0),
])
def test_ellipse_boundary_is_the_k_sigma_contour(P, k):
    """Points of the drawn ellipse satisfy x^T P^-1 x = k^2 (the Mahalanobis contour)."""
    w, h, ang = ellipse_params(P, k)
    assert w >= h > 0
    a = np.radians(ang)
    Rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    Pinv = np.linalg.inv(P)
    for t in np.linspace(0.0, 2 * math.pi, 13):
        x = Rot @ np.array([0.5 * w * math.cos(t), 0.5 * h * math.sin(t)])
        assert x @ Pinv @ x == pytest.approx(k * k, rel=1e-9)


def test_ellipse_rejects_bad_covariance():
    with pytest.raises(ReportError, match=r"finite 2x2 matrix, got \[\[nan"):
        ellipse_params(np.array([[math.nan, 0.0], [0.0, 1.0]]), 3.0)


def test_path_nodes_rejects_non_edges(corridor):
    _, rm = corridor
    far = max(range(len(rm.nodes)), key=lambda i: rm.nodes[i].x)
    assert all(e.target != far for e in rm.out_edges[rm.start]) or pytest.skip("start sees the far node")
    plan = Plan.parse(f"0: (goto_waypoint s {rm.nodes[far].name})\n")
    with pytest.raises(ReportError, match=rf"no roadmap edge s -> {rm.nodes[far].name}"):
        path_nodes(plan, rm)


def test_ellipses_inside_the_safe_space(cov_dir):
    from tmpgen.report.report import ellipses_inside

    rep = load_report(cov_dir)
    assert ellipses_inside(rep, 1e-6).all()  # nominal poses are in the safe space
    assert not ellipses_inside(rep, 100.0).any()  # 100-sigma ellipses cover the corridor
    k3 = ellipses_inside(rep, 3.0)
    assert k3.shape == (len(rep.covariances),)
    assert (ellipses_inside(rep, 2.0) | ~k3).all()  # smaller ellipses are inside wherever larger ones are


# ----------------------------------------------------------------------------- what the figures draw
# (the options and layers are checked on the figure's artists, not on pixels)

POSE_TEXT = r"(\d+:)?wp\d+"  # a pose's name as draw_roadmap or draw_path writes it


def _pose_texts(ax) -> list[str]:
    import re

    return [t.get_text() for t in ax.texts if re.fullmatch(POSE_TEXT, t.get_text())]


def _edge_collections(ax) -> list:
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba

    from tmpgen.report.plotting import EDGE_COLOUR

    return [c for c in ax.collections if isinstance(c, LineCollection)
            and np.allclose(c.get_colors()[0], to_rgba(EDGE_COLOUR))]


def test_plan_labels_and_edges_options(cov_dir):
    from tmpgen.report.report import plan_figure

    rep = load_report(cov_dir)
    n = len(rep.roadmap.nodes)
    assert n <= 60  # the corridor: a small roadmap, every pose named by default
    for labels, expected in ((None, n - 2), (True, n - 2), (False, 0)):  # s and g are named by draw_start_goal
        ax = plan_figure(rep, labels=labels).axes[0]
        names = _pose_texts(ax)
        assert len(names) == expected, labels
        assert len(set(names)) == len(names)  # no pose named twice (the plan's waypoints once, numbered)
    assert len(_edge_collections(plan_figure(rep).axes[0])) == 1
    assert _edge_collections(plan_figure(rep, edges=False).axes[0]) == []
    legend = [t.get_text() for lg in plan_figure(rep, edges=False).legends for t in lg.get_texts()]
    assert "roadmap edge" not in legend and "planned path" in legend


def test_large_roadmap_names_only_the_plan(tmp_path, corridor):
    from tmpgen.scenario.geometry import build_world
    from tmpgen.report.plotting import LABEL_LIMIT
    from tmpgen.report.report import plan_figure
    from tmpgen.roadmap.sampling import sample_roadmap

    sc = corridor[0].with_planning(poses=LABEL_LIMIT + 20)
    rm = sample_roadmap(sc, build_world(sc.map, sc.robot.radius))
    rep = load_report(make_dir(tmp_path / "big", (sc, rm)))
    assert len(rep.roadmap.nodes) > LABEL_LIMIT
    inner = [f"{j}:{rm.nodes[i].name}" for j, i in enumerate(rep.nodes[1:-1], start=1)]
    assert sorted(_pose_texts(plan_figure(rep).axes[0])) == sorted(inner)
    assert len(_pose_texts(plan_figure(rep, labels=True).axes[0])) == len(rm.nodes) - 2


def test_titles_fit_the_figure(cov_dir):
    """Every line of the plan's and the trace's title fits the figure's width (and the saved file
    is cropped to what is drawn, so nothing is cut off)."""
    from tmpgen.report.plotting import wrap_title
    from tmpgen.report.report import plan_figure, trace_figure

    rep = load_report(cov_dir)
    for fig, title in ((plan_figure(rep), lambda f: f.axes[0].title), (trace_figure(rep), lambda f: f._suptitle)):
        r = fig.canvas.get_renderer()
        fig.draw(r)
        box = title(fig).get_window_extent(r)
        assert 0 <= box.x0 and box.x1 <= fig.bbox.width, title(fig).get_text()
    long = "path " + " -> ".join(f"wp{i}" for i in range(200))
    wrapped = wrap_title(long, 10.0, 8.0)
    assert wrapped.replace("\n", " ") == long and max(map(len, wrapped.splitlines())) <= 10.0 * 72 / (0.55 * 8)


def test_trace_names_waypoints_and_eta(cov_dir):
    from dataclasses import replace

    from tmpgen.report.report import trace_figure

    rep0 = load_report(cov_dir)
    rep = replace(rep0, planned_at=replace(rep0.planned_at, eta=0.05))
    fig = trace_figure(rep)
    for ax in fig.axes[:2]:
        tops = [c for c in ax.child_axes]  # the secondary x axis that names the waypoints
        assert [t.get_text() for t in tops[0].get_xticklabels()] == list(rep.names)
        assert [t.get_text() for t in ax.texts] == ["eta = 0.05"]  # on its line, in each panel
    legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert "eta = 0.05" in legend and "exact EKF" in legend


@pytest.mark.slow
def test_cli_label_and_edge_options_change_the_plan_only(cov_dir, tmp_path):
    out = {}
    for name, args in (("default", []), ("bare", ["--no-labels", "--no-edges"])):
        res = CliRunner().invoke(cli, ["plot", str(cov_dir), "-o", str(tmp_path / name), *args])
        assert res.exit_code == 0, res.output
        out[name] = {f: (tmp_path / name / f).read_bytes() for f in ("plan.png", "trace.png")}
    assert out["default"]["plan.png"] != out["bare"]["plan.png"]
    assert out["default"]["trace.png"] == out["bare"]["trace.png"]


# ----------------------------------------------------------------------------- simulate.png


@pytest.fixture(scope="module")
def collided_summary(cov_dir):
    """One chunk of runs in a noise-free world along the plan (none collides) and one started in the
    corridor's lower wall (every run collides at its start): both outcomes for certain."""
    from dataclasses import replace

    from tmpgen.attachments.models import MotionNoise
    from tmpgen.check.execution import load_execution, run_chunk, summarise

    ex = load_execution(cov_dir)
    quiet = replace(ex, model=replace(ex.model, noise=MotionNoise(1e-12, 1e-12, 1e-12), range_std=1e-6,
                                      bearing_std=1e-6))
    tiny = 1e-12 * np.eye(3)
    ok = run_chunk(quiet, 0, 0, 70, Sigma0=tiny)
    wall = run_chunk(quiet, 0, 1, 5, Sigma0=tiny, mu0=(6.0, 2.5, 0.0))
    assert not ok.collided.any() and wall.collided.all()
    return ex, summarise(ex, [ok, wall], seed=0)


def test_simulation_keeps_collided_runs_beyond_the_first(collided_summary):
    from tmpgen.check.execution import KEEP_TRAJECTORIES, shown_runs

    _, s = collided_summary
    assert len(s.trajectories) == KEEP_TRAJECTORIES + 5  # the first 60 runs, and the 5 collided after them
    assert s.collided_shown.sum() == 5 and (s.shown_collision[s.collided_shown] == 0).all()
    flags = np.zeros(500, dtype=bool)
    flags[[3, 100, 400]] = True
    assert shown_runs(flags).tolist() == [*range(KEEP_TRAJECTORIES), 100, 400]


def test_simulation_figure_layers_and_legend(collided_summary):
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Ellipse

    from tmpgen.report.simulation import COLLIDED_COLOUR, PLANNED_COLOUR, RUN_COLOUR, simulation_figure

    ex, s = collided_summary
    fig = simulation_figure(ex, s)
    ax = fig.axes[0]

    def runs(colour):
        found = [c for c in ax.collections if isinstance(c, LineCollection)
                 and np.allclose(c.get_colors()[0][:3], to_rgba(colour)[:3])]
        assert len(found) == 1, colour
        return found[0]

    ok, hit = runs(RUN_COLOUR), runs(COLLIDED_COLOUR)
    assert len(ok.get_segments()) == int((~s.collided_shown).sum()) and len(hit.get_segments()) == 5
    assert ok.get_alpha() < 1 and max(ok.get_linewidths()) < max(hit.get_linewidths())
    planned = [p for p in ax.patches if isinstance(p, Ellipse) and np.allclose(p.get_edgecolor()[:3],
                                                                               to_rgba(PLANNED_COLOUR)[:3])]
    assert len(planned) == len(ex.report.covariances)
    marks = [ln for ln in ax.lines if ln.get_marker() == "X"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == 5
    np.testing.assert_allclose(marks[0].get_xydata(), np.broadcast_to([6.0, 2.5], (5, 2)), atol=1e-4)
    assert ok.get_zorder() < hit.get_zorder() < min(p.get_zorder() for p in planned) < marks[0].get_zorder()
    legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    for name in ("planned path", "planned 3-sigma position ellipses", "collided runs (5 of 5 shown)",
                 "first collision", "landmark (sensor range)", "start s (mu0)", "goal g"):
        assert name in legend, (name, legend)
    assert any(t.startswith("executed runs") for t in legend)


def test_collision_point_is_where_the_run_leaves_the_safe_space(cov_dir):
    import shapely

    from tmpgen.report.simulation import collision_point

    world = load_report(cov_dir).world
    xy = np.array([[6.0, 3.5], [6.0, 1.5]])  # across the corridor's lower wall, from above
    p = collision_point(world, xy, 0)
    assert 1.5 < p[1] < 3.5 and p[0] == pytest.approx(6.0, abs=1e-9)
    assert shapely.distance(world.safe.boundary, shapely.Point(p)) < 1e-9  # on the safe space's edge
    assert shapely.covers(world.safe, shapely.Point(6.0, p[1] + 1e-6))
    np.testing.assert_allclose(collision_point(world, np.array([[6.0, 2.5], [6.0, 3.5]]), 0), [6.0, 2.5])
