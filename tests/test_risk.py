"""Path-level risk (issue 24, point 3; docs/validate.md, "Path-level risk"): ``safety.risk`` bounds
the probability that a run touches a wall by Boole over the plan's checkpoints; the validator
refuses a plan above it and ``tmpgen solve`` raises ``k_sigma`` until the plan meets it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tmpgen.errors import ScenarioError
from tmpgen.pipeline import RISK_STEP, _risk_ladder, run
from tmpgen.scenario.scenario import load_scenario
from tmpgen.check.validate import collision_bound


@given(st.floats(0.01, 1.0), st.floats(0.0, 0.99), st.floats(0.05, 3.0), st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None)
def test_per_checkpoint_bound_against_monte_carlo(lam: float, ratio: float, c: float, seed: int) -> None:
    """P(|x - mu| >= c) <= exp(-c^2 / (2 lambda_max)) for x ~ N(mu, P): 40 000 draws, the empirical
    rate within 5 standard errors (plus 1e-3) of the bound at most."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, math.pi)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    P = R @ np.diag([lam, lam * ratio]) @ R.T
    x = rng.multivariate_normal([0.0, 0.0], P, size=40_000)
    rate = float(np.mean(np.hypot(x[:, 0], x[:, 1]) >= c))
    bound = collision_bound(np.array([c / math.sqrt(lam)]))
    assert rate <= bound + 5 * math.sqrt(max(bound, 1e-4) / 40_000) + 1e-3


def test_bound_adds_over_checkpoints_and_caps_at_one() -> None:
    assert collision_bound(np.array([3.0, 3.0])) == pytest.approx(2 * math.exp(-4.5), rel=1e-12)
    assert collision_bound(np.array([-0.5, 10.0])) == 1.0  # a mean in collision counts 1


def _scenario(tmp_path: Path, safety: str, planning: str = "{eta: 5}") -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(f"extends: detour_lanes\nname: risky\nsafety: {safety}\nplanning: {planning}\n")
    return p


@pytest.mark.parametrize("value, match", [("0", r"safety\.risk: must be > 0, got 0"),
                                          ("1", r"safety\.risk: must be < 1, got 1"),
                                          ("high", r"safety\.risk: must be a number, got 'high'")])
def test_risk_field_errors(tmp_path: Path, value: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_scenario(tmp_path, f"{{risk: {value}}}"))


def test_ladder_starts_at_the_scenarios_k(tmp_path: Path) -> None:
    ladder = _risk_ladder(_scenario(tmp_path, "{risk: 0.01, k_sigma: 4}"))
    assert ladder[0] == 4.0 and all(b - a == pytest.approx(RISK_STEP) for a, b in zip(ladder, ladder[1:]))
    assert _risk_ladder(_scenario(tmp_path, "{k_sigma: 3}")) == []


def test_a_loose_risk_keeps_the_first_plan(tmp_path: Path) -> None:
    done = run(_scenario(tmp_path, "{risk: 0.05}"), output=tmp_path / "D", planner="exact")
    assert done.exit_code == 0 and done.verdict is not None and done.verdict.ok
    assert done.verdict.numbers["collision_bound"] <= 0.05 and done.verdict.numbers["risk"] == 0.05
    assert done.notes and done.notes[0].startswith("safety.risk 0.05: tried k 3: collision bound ")


def test_a_tight_risk_raises_k_until_it_is_met_or_no_plan(tmp_path: Path) -> None:
    """Each try either meets the risk or fails only on it, until the last: the bound falls as k rises
    (on one roadmap: ``densify=0``, or a rung whose sampled roadmap has no safe route grows its own)."""
    done = run(_scenario(tmp_path, "{risk: 1.0e-9}"), output=tmp_path / "D", planner="exact", densify=0)
    note = done.notes[0]
    bounds = [float(x.split("collision bound ")[1]) for x in note.split("; ") if "collision bound" in x]
    assert len(bounds) >= 2 and bounds == sorted(bounds, reverse=True)
    assert done.exit_code != 0  # 1e-9 is beyond any k up to the ladder's top on this map
    if done.verdict is not None:
        assert any(r.startswith("path-level collision bound") for r in done.verdict.reasons)
