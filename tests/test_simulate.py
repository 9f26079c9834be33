"""tmpgen simulate: Monte Carlo execution of a solved plan (reproducibility, oracles, statistics, errors)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tmpgen.cli import cli
from tmpgen.check.execution import (
    CHUNK, SimulationError, _collisions, chance_bound, chance_test, chunk_sizes, load_execution, run_chunk,
    simulate_plan,
)
from tmpgen.stats import binom_sf, chi2_quantile, mean_interval, normal_quantile, wilson

pytestmark = [pytest.mark.slow]


@pytest.fixture(scope="module")
def solved(tmp_path_factory) -> Path:
    """The corridor solved by the exact planner (no Java needed)."""
    d = tmp_path_factory.mktemp("corridor")
    res = CliRunner().invoke(cli, ["solve", "corridor", "-o", str(d), "--planner", "exact"])
    assert res.exit_code == 0, res.output
    return d


@pytest.fixture(scope="module")
def execution(solved):
    return load_execution(solved)


def test_execution_follows_the_plan(execution):
    ex = execution
    rm, nodes = ex.report.roadmap, ex.report.nodes
    assert ex.nominal.shape == (ex.n_steps + 1, 3) and ex.planned.shape == (ex.n_steps + 1, 3, 3)
    np.testing.assert_allclose(ex.nominal[0], rm.nodes[nodes[0]].pose)
    np.testing.assert_allclose(ex.nominal[-1][:2], rm.nodes[nodes[-1]].xy)
    assert ex.step == ex.report.scenario.planning.delta_trans
    ends = np.flatnonzero(np.diff(np.append(ex.edge_of_step, -1)) != 0)  # last step of every edge
    np.testing.assert_allclose(ex.nominal[ends + 1][:, :2], [rm.nodes[i].xy for i in nodes[1:]], atol=1e-9)


def test_simulation_is_reproducible_and_seed_dependent(execution):
    a = simulate_plan(execution, runs=CHUNK + 40, seed=5)
    b = simulate_plan(execution, runs=CHUNK + 40, seed=5)
    c = simulate_plan(execution, runs=CHUNK + 40, seed=6)
    assert a.to_json() == b.to_json()
    assert a.to_json() != c.to_json()
    assert a.runs == CHUNK + 40 and chunk_sizes(CHUNK + 40) == [CHUNK, 40]


def test_noise_free_world_follows_the_plan_exactly(execution):
    """Oracle: with every noise variance ~1e-12 the true robot drives the nominal path and never collides."""
    from dataclasses import replace

    from tmpgen.attachments.models import MotionNoise

    quiet = replace(execution, model=replace(execution.model, noise=MotionNoise(1e-12, 1e-12, 1e-12),
                                             range_std=1e-6, bearing_std=1e-6))
    res = run_chunk(quiet, 0, 0, 5, Sigma0=1e-12 * np.eye(3))
    assert not res.collided.any()
    np.testing.assert_allclose(res.final_error, 0.0, atol=1e-4)
    np.testing.assert_allclose(res.trajectories, np.broadcast_to(execution.nominal[:, :2], res.trajectories.shape),
                               atol=1e-4)


def test_collisions_match_a_brute_force_check(execution):
    """Oracle: the vectorised disc check equals shapely segment by segment."""
    world = execution.report.world
    rng = np.random.default_rng(3)
    xy = execution.nominal[None, :, :2] + rng.normal(scale=0.35, size=(40, execution.n_steps + 1, 2))
    first, outside = _collisions(world, xy)
    for r in range(len(xy)):
        bad = [not world.segment_free(tuple(xy[r, k]), tuple(xy[r, k + 1])) for k in range(len(xy[r]) - 1)]
        assert first[r] == (bad.index(True) if any(bad) else -1)
        assert list(outside[r]) == [not world.pose_free(*p) for p in xy[r]]
    assert (first >= 0).any() and (first < 0).any()


def test_summary_figures_are_sane(execution):
    s = simulate_plan(execution, runs=300, seed=1)
    assert 0.0 <= s.collision_rate.lo <= s.collision_rate.value <= s.collision_rate.hi <= 1.0
    assert s.final_error.value > 0 and s.final_error_p95 >= s.final_error.value * 0.5
    assert s.nees_band[0] < 3.0 < s.nees_band[1]
    assert 1.0 < s.nees_mean.value < 20.0  # the EKF at the corridor's noise is somewhat overconfident
    assert s.final_trace.value > 0 and s.planned_trace > 0
    assert s.chance.bound == pytest.approx(math.exp(-4.5))
    assert s.eta_rate is None  # the corridor has no eta
    row = s.row()
    assert row["runs"] == 300 and row["collision_rate"] == s.collision_rate.value


def test_cli_writes_summary_and_figure(solved, tmp_path):
    res = CliRunner().invoke(cli, ["simulate", str(solved), "--runs", "120", "--seed", "2", "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "collision rate" in res.output and "NEES" in res.output
    data = json.loads((tmp_path / "simulate.json").read_text())
    assert data["runs"] == 120 and data["seed"] == 2
    assert (tmp_path / "simulate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = CliRunner().invoke(cli, ["simulate", str(solved), "--runs", "120", "--seed", "2", "-o", str(tmp_path),
                                     "--no-plot", "--json"])
    assert again.exit_code == 0 and json.loads(again.output) == data


@pytest.mark.parametrize("args, match", [
    (["--step", "-1"], r"simulate: step must be a finite number > 0, got -1\.0"),
    (["--k-sigma", "nan"], r"simulate: k_sigma must be a finite number > 0, got nan"),
])
def test_cli_bad_values(solved, args, match):
    res = CliRunner().invoke(cli, ["simulate", str(solved), "--runs", "5", *args])
    assert res.exit_code == 1
    assert pytest.importorskip("re").search(match, res.output), res.output


def test_unsolved_directory_is_a_one_line_error(tmp_path):
    res = CliRunner().invoke(cli, ["simulate", str(tmp_path / "nothing")])
    assert res.exit_code == 1 and "not a directory" in res.output and "Traceback" not in res.output
    with pytest.raises(SimulationError, match=r"plan\.pddl: no plan"):
        load_execution(tmp_path)


def test_runs_must_be_positive(execution):
    with pytest.raises(SimulationError, match=r"runs must be an integer in \[1, 1000000\], got 0"):
        simulate_plan(execution, runs=0)
    with pytest.raises(SimulationError, match=r"got 1000001"):
        simulate_plan(execution, runs=1_000_001)


# ---------------------------------------------------------------------------- statistics


def test_wilson_interval():
    iv = wilson(0, 1000)
    assert iv.value == 0 and iv.lo == 0 and iv.hi == pytest.approx(1.959963984540054**2 / (1000 + 1.959963984540054**2))
    iv = wilson(50, 100)  # symmetric about 0.5: 0.5 +- 0.0960 (textbook value 0.4038-0.5962)
    assert (round(iv.lo, 4), round(iv.hi, 4)) == (0.4038, 0.5962)


@pytest.mark.parametrize("k, n, p", [(0, 10, 0.3), (3, 10, 0.3), (10, 10, 0.3), (5, 40, 0.0111), (11, 7, 0.5)])
def test_binomial_tail_against_brute_force(k, n, p):
    brute = sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k, n + 1))
    assert binom_sf(k, n, p) == pytest.approx(brute, rel=1e-12, abs=1e-300)


def test_quantiles():
    assert normal_quantile(0.975) == pytest.approx(1.959963984540054, abs=1e-9)
    assert chi2_quantile(30, 0.975) == pytest.approx(46.979, rel=1e-3)  # tables: 46.979
    assert chi2_quantile(3000, 0.025) == pytest.approx(2848.7, rel=1e-3)
    assert mean_interval([1.0, 1.0, 1.0]).lo == 1.0 and math.isnan(mean_interval([]).value)


def test_chance_test_rejects_a_rate_above_the_bound():
    inside = np.ones(10, dtype=bool)
    ok = chance_test(np.array([0, 1, 2, 3, 1, 0, 0, 0, 0, 0]), 300, inside, 3.0)
    assert ok.consistent and ok.worst_step == 3 and ok.steps_tested == 10
    bad = chance_test(np.array([0, 1, 20, 3, 1, 0, 0, 0, 0, 0]), 300, inside, 3.0)
    assert not bad.consistent and bad.p_value < 0.005 and bad.worst_step == 2
    assert chance_bound(2.0) == pytest.approx(math.exp(-2.0))


# ---------------------------------------------------------------------------- replanning


def test_replan_triggers():
    from tmpgen.execute.replan import ReplanOptions, _triggers

    P = np.diag([0.01, 0.01, 0.001])
    opts = ReplanOptions()
    assert opts.drift_threshold == pytest.approx(-2 * math.log(0.01))
    assert _triggers(np.zeros(3), P, (0.0, 0.0, 0.0), P, opts) == []
    assert _triggers(np.array([0.31, 0.0, 0.0]), P, (0.0, 0.0, 0.0), P, opts) == ["drift"]  # d^2 = 9.61 > 9.21
    assert _triggers(np.array([0.30, 0.0, 0.0]), P, (0.0, 0.0, 0.0), P, opts) == []  # 9.0
    assert _triggers(np.zeros(3), np.diag([0.01, 0.016, 0.001]), (0, 0, 0), P, opts) == ["covariance"]
    assert _triggers(np.zeros(3), np.diag([0.01, 0.0149, 0.001]), (0, 0, 0), P, opts) == []


def test_replan_runs_and_reports(execution):
    from tmpgen.execute.replan import ReplanOptions, simulate_replan

    a = simulate_replan(execution, runs=6, seed=3, options=ReplanOptions(planner="exact", cov_tol=0.0))
    b = simulate_replan(execution, runs=6, seed=3, options=ReplanOptions(planner="exact", cov_tol=0.0))
    timing = ("plan_time", "plan_time_max")  # wall times
    assert {k: v for k, v in a.to_json().items() if k not in timing} == {k: v for k, v in b.to_json().items() if k not in timing}
    assert a.replans > 0 and a.replans_failed <= a.replans  # cov_tol 0: any filter above the plan replans
    assert a.plan_time.value > 0 and sum(a.triggers.values()) >= a.replans
    assert 0 <= a.success_with.value <= 1 and a.success_without.value == simulate_plan(execution, runs=6, seed=3).success_rate.value
    none = simulate_replan(execution, runs=3, seed=3, options=ReplanOptions(max_replans=0))
    assert none.replans == 0 and math.isnan(none.plan_time.value)


def test_cli_replan(solved, tmp_path):
    res = CliRunner().invoke(cli, ["simulate", str(solved), "--runs", "6", "--replan", "-o", str(tmp_path), "--no-plot"])
    assert res.exit_code == 0, res.output
    assert "success with replanning" in res.output and "planning time per replan" in res.output
    assert json.loads((tmp_path / "simulate.json").read_text())["replan"]["runs"] == 6
    bad = CliRunner().invoke(cli, ["simulate", str(solved), "--runs", "2", "--replan", "--replan-timeout", "0"])
    assert bad.exit_code == 1 and "--replan-timeout: must be a number > 0 [s], got 0.0" in bad.output


def test_batches_on_a_local_cluster_equal_the_serial_run(execution, solved, tmp_path):
    """The chunks as Dask tasks on a real LocalCluster (two worker processes): the same summary."""
    from tmpgen.scale.cluster import dask_client

    serial = simulate_plan(execution, runs=CHUNK + 30, seed=4)
    with dask_client(workers=2) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        dist = simulate_plan(execution, runs=CHUNK + 30, seed=4, client=client)
    assert dist.to_json() == serial.to_json()
    res = CliRunner().invoke(cli, ["simulate", str(solved), "--runs", "40", "--workers", "2", "--json", "--no-plot",
                                   "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    out, expected = json.loads(res.output), simulate_plan(execution, runs=40, seed=0).to_json()
    assert {k: out[k] for k in expected} == expected  # the CLI adds what it read: plan_sha256, k_sigma
