"""tmpgen plot / tmpgen.report: figures of a solved directory, errors naming the file.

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
from tmpgen.report import PLOT_FILES, ReportError, ellipse_params, load_report, path_nodes, plot_files
from tmpgen.plan import Plan

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def corridor():
    from tmpgen.geometry import build_world
    from tmpgen.sampling import sample_roadmap
    from tmpgen.scenario import load_scenario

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
    from tmpgen.belief import path_belief
    from tmpgen.geometry import build_world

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
    from tmpgen.report import ellipses_inside

    rep = load_report(cov_dir)
    assert ellipses_inside(rep, 1e-6).all()  # nominal poses are in the safe space
    assert not ellipses_inside(rep, 100.0).any()  # 100-sigma ellipses cover the corridor
    k3 = ellipses_inside(rep, 3.0)
    assert k3.shape == (len(rep.covariances),)
    assert (ellipses_inside(rep, 2.0) | ~k3).all()  # smaller ellipses are inside wherever larger ones are
