"""validate(): the PDDL replay of tmpgen's own domain and the continuous-model checks."""

from __future__ import annotations

import dataclasses
import math
from importlib.resources import files

import numpy as np
import pytest

from tmpgen.errors import OptionError, ValidationError
from tmpgen.plan import Plan, PlanStep
from tmpgen.roadmap.roadmap import shortest_path
from tmpgen.scenario.geometry import ellipse_polygon
from tmpgen.check.validate import validate

GAP = 0.01  # idle time between edges in the hand-made plans
# The corridor's shortest path grazes the safe space (clearance - radius ~ 2e-3 m at its closest
# pose), so only tiny ellipses fit everywhere: the ellipse check is exercised by K_BIG.
K_SMALL = 1e-4
K_BIG = 50.0


def _scenario_path(name: str) -> str:
    return str(files("tmpgen.scenarios").joinpath(name))


def _compiled(name: str):
    from tmpgen.compiler.compiler import compile
    from tmpgen.compiler.encoding import CompileOptions
    from tmpgen.scenario.scenario import load_scenario

    path = _scenario_path(name)
    c = compile(load_scenario(path), options=CompileOptions(flavour="pddl+"), scenario_path=path)  # timed plans
    try:
        c.problem  # noqa: B018 -- the UP problem is built lazily
    except Exception as exc:  # the compiler is another module: say why, do not hide it
        pytest.skip(f"the compiler cannot build the UP problem yet: {type(exc).__name__}: {exc}")
    return c


@pytest.fixture(scope="module")
def corridor():
    return _compiled("corridor.yaml")


def _shortest(rm) -> list[int]:
    return shortest_path(rm, lambda e: e.length)


def _plan(c, nodes: list[int], *, gap: float = GAP, shift: dict[int, float] | None = None,
          finish: bool = True) -> Plan:
    """goto_waypoint per edge, each ``gap`` after the previous edge is driven (n Delta), then the
    final ``finish`` (``Model.plan`` with waits; ``shift`` moves step ``i``)."""
    base = c.model.plan([str(c.roadmap.nodes[i].name) for i in nodes])
    steps = [dataclasses.replace(st, time=round(st.time + i * gap + (shift or {}).get(i, 0.0), 6))
             for i, st in enumerate(base.steps)]
    return Plan(tuple(steps if finish else steps[:-1]))


@pytest.fixture(scope="module")
def good(corridor):
    nodes = _shortest(corridor.roadmap)
    plan = _plan(corridor, nodes)
    return nodes, plan, validate(corridor, plan, k_sigma=K_SMALL)


def test_valid_plan_matches_the_exact_ekf(good, corridor) -> None:
    nodes, plan, v = good
    assert v.pddl_valid and v.ok and not v.flawed and v.reasons == ()
    assert list(v.path) == [str(corridor.roadmap.nodes[i].name) for i in nodes]
    # covariance mode: the PDDL's six fluents are the exact EKF at the planning step
    assert v.numbers["pddl_minus_ekf"] == pytest.approx(0.0, abs=1e-9)
    assert v.numbers["path_length"] == pytest.approx(sum(corridor.roadmap.edge(a, b).length
                                                         for a, b in zip(nodes, nodes[1:])))
    assert v.numbers["moving_time"] <= v.numbers["horizon"]
    assert v.to_dict()["pddl"]["valid"] is True


def test_goal_trace_is_the_planning_models_ekf(good, corridor) -> None:
    """One model for planner and validator: the validator's goal trace is the EKF with a
    measurement every Delta * dFactor metres (the planner's), checked every 0.05 m between."""
    from tmpgen.attachments.edges import edge_belief
    from tmpgen.belief.belief import belief_model
    from tmpgen.scenario.geometry import build_world

    nodes, _, v = good
    sc, rm = corridor.scenario, corridor.roadmap
    model = belief_model(sc, build_world(sc.map, sc.robot.radius))
    S = np.asarray(sc.belief.Sigma0, dtype=float)
    for a, b in zip(nodes, nodes[1:]):
        for st in edge_belief(model, rm.nodes[a].pose, rm.nodes[b].pose, sc.planning.delta_trans,
                              sc.planning.dfactor, align_end=b == rm.goal).steps:
            # the EKF step in information form, independent of the tables' Sherman-Morrison code
            S = np.linalg.inv(np.linalg.inv(st.F @ S @ st.F.T + st.R) + st.W)
    assert v.numbers["ekf_trace"] == pytest.approx(float(np.trace(S)), rel=1e-9)
    assert "fine_trace" not in v.numbers
    assert v.numbers["poses_checked"] > v.numbers["path_length"] / 0.05


def test_ellipse_size_is_configurable(good, corridor) -> None:
    nodes, plan, small = good
    big = validate(corridor, plan, k_sigma=K_BIG)
    assert small.numbers["ellipse_violations"] == 0
    assert big.numbers["ellipse_violations"] > 0 and big.flawed and big.pddl_valid and not big.ok
    assert any("50-sigma position ellipse leaves the safe space" in r for r in big.reasons)
    # the margin is a lower bound of the k that fits: below it, no violation
    assert small.numbers["sigma_margin_min"] == big.numbers["sigma_margin_min"] > K_SMALL


def test_ellipse_polygon_axes() -> None:
    P = np.array([[4.0, 0.0], [0.0, 1.0]])
    poly = ellipse_polygon((1.0, 2.0), P, 3.0)
    minx, miny, maxx, maxy = poly.bounds
    assert (minx, maxx) == pytest.approx((1.0 - 6.0, 1.0 + 6.0))
    assert (miny, maxy) == pytest.approx((2.0 - 3.0, 2.0 + 3.0), rel=1e-2)  # 32-gon, inscribed
    assert poly.area == pytest.approx(math.pi * 6.0 * 3.0, rel=0.01)
    with pytest.raises(ValidationError, match="finite 2x2"):
        ellipse_polygon((0, 0), np.eye(3), 1.0)


def _with_planning(c, **kw):
    return dataclasses.replace(c, scenario=c.scenario.with_planning(**kw))


@pytest.mark.slow
@pytest.mark.parametrize(("factor", "flagged"), [(1.01, False), (0.99, True)])
def test_eta_against_the_planning_models_trace(good, corridor, factor: float, flagged: bool) -> None:
    _, plan, v = good
    eta = factor * v.numbers["ekf_trace"]
    w = validate(_with_planning(corridor, eta=eta), plan, k_sigma=K_SMALL)
    assert w.numbers["eta"] == pytest.approx(eta)
    assert any("trace at the goal" in r and ">= eta" in r for r in w.reasons) is flagged


def test_horizon_is_checked(good, corridor) -> None:
    _, plan, v = good
    w = validate(_with_planning(corridor, horizon=v.numbers["moving_time"] - 1.0), plan, k_sigma=K_SMALL)
    assert w.pddl_valid and w.flawed  # the PDDL was compiled with the longer horizon
    assert any("more than the horizon's" in r for r in w.reasons)


def test_waits_are_legal_and_the_horizon_is_driving_time(corridor) -> None:
    """VAL's rule 4: waiting between actions is legal; the horizon bounds the driven steps
    (the PDDL's steps_used), so a plan whose arrival is after T but drives fewer steps is valid."""
    nodes = _shortest(corridor.roadmap)
    plan = _plan(corridor, nodes, gap=3.25)
    v = validate(corridor, plan, k_sigma=K_SMALL)
    assert v.ok, v.reasons
    assert v.numbers["arrival_time"] > v.numbers["horizon"] >= v.numbers["moving_time"]
    assert v.numbers["steps"] <= v.numbers["horizon_steps"]


@pytest.mark.parametrize(
    ("mutate", "pddl_kind"),
    [
        ("shift", "precondition"),  # second edge starts while the first is still driven
        ("drop-last", "goal"),  # a missing move: the goal is never reached
        ("goal-late", "goal"),  # no final action: the goal holds only after the last happening
        ("swap", "precondition"),  # wrong order: the robot is not at the second step's start
    ],
)
@pytest.mark.slow
def test_hand_made_invalid_plans(good, corridor, mutate: str, pddl_kind: str) -> None:
    nodes, plan, _ = good
    steps = list(plan.steps)
    if mutate == "shift":
        new = _plan(corridor, nodes, shift={1: -1.0})
    elif mutate == "drop-last":
        new = Plan(tuple(steps[:-2]))
    elif mutate == "goal-late":
        new = _plan(corridor, nodes, finish=False)
    else:
        steps[0], steps[1] = dataclasses.replace(steps[1], time=steps[0].time), \
            dataclasses.replace(steps[0], time=steps[1].time)
        new = Plan(tuple(steps))
    v = validate(corridor, new, k_sigma=K_SMALL)
    assert not v.ok and v.reasons
    assert not v.pddl_valid and v.replay.failure.kind == pddl_kind
    assert v.reasons[0].startswith("PDDL: ")
    if mutate == "drop-last":
        assert any("not at the goal" in r for r in v.reasons)
    if mutate == "goal-late":
        assert "(finished)" in v.replay.failure.reason and not any("not at the goal" in r for r in v.reasons)
    if mutate == "swap":
        assert any(r.startswith("path: step") for r in v.reasons)


@pytest.mark.parametrize(
    ("steps", "kwargs", "match"),
    [
        ([PlanStep(0.0, "fly", ("s", "g"))], {}, "unknown action"),
        ([PlanStep(0.0, "goto_waypoint", ("s", "nowhere"))], {}, "'nowhere' is not a waypoint"),
        ([PlanStep(0.0, "goto_waypoint", ("s",))], {}, "takes \\(from to\\)"),
        ([], {"k_sigma": 0.0}, "validate: k_sigma: must be a finite number > 0, got 0.0"),
        ([], {"step": -1.0}, "validate: step: must be a finite number of metres > 0, got -1.0"),
    ],
)
def test_unusable_inputs_raise(corridor, steps, kwargs, match) -> None:
    with pytest.raises(ValidationError if not kwargs else OptionError, match=match):
        validate(corridor, Plan(tuple(steps)), **kwargs)


def test_not_a_build_directory(tmp_path) -> None:
    with pytest.raises(ValidationError, match="cannot rebuild the compiled task"):
        validate(tmp_path, Plan(()))
    with pytest.raises(ValidationError, match="not a build directory"):
        validate(tmp_path / "missing", Plan(()))
    with pytest.raises(ValidationError, match="expected a Compiled"):
        validate(object(), Plan(()))


@pytest.mark.slow
def test_battery_follows_the_exact_law() -> None:
    c = _compiled("corridor_battery.yaml")
    nodes = _shortest(c.roadmap)
    plan = _plan(c, nodes)
    v = validate(c, plan, k_sigma=K_SMALL)
    bat = c.scenario.battery
    charge = bat.charge
    steps = {(e.source, e.target): e.steps for e in c.model.edges}
    for a, b in zip(nodes, nodes[1:]):  # the moving time: n Delta per edge, as the PDDL counts it
        n = steps[(str(c.roadmap.nodes[a].name), str(c.roadmap.nodes[b].name))]
        charge = bat.charge_after(charge, n * c.scenario.planning.delta)
    assert v.numbers["battery_min"] == pytest.approx(charge, rel=1e-12)
    assert v.numbers["battery_threshold"] == bat.threshold
    assert "battery_pddl" in v.numbers
    low = dataclasses.replace(c, scenario=dataclasses.replace(
        c.scenario, battery=dataclasses.replace(bat, threshold=charge + 1.0)))
    w = validate(low, plan, k_sigma=K_SMALL)
    (reason,) = [r for r in w.reasons if "battery falls below" in r]
    assert "at t=" in reason
