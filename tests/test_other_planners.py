"""Other planners on tmpgen's files: LPG (up-lpg) and TAMER (up-tamer) solve the numeric flavours of a
small corridor (``--poses 14``) in the portable profile, and tmpgen's validator checks every plan they
return (a rejected plan fails the test with the validator's reasons).  Also the portable profile itself.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path

import pytest

from tmpgen.compiler.compiler import Compiled, compile
from tmpgen.compiler.encoding import PORTABLE_DIGITS, CompileOptions
from tmpgen.compiler.portable import portable_belief_error
from tmpgen.errors import PlannerError
from tmpgen.plan import Plan
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path
from tmpgen.solve import solve
from tmpgen.check.validate import validate

HAVE = {name: importlib.util.find_spec(mod) is not None for name, mod in (("lpg", "up_lpg"), ("tamer", "up_tamer"))}
_CACHE: dict[tuple, Compiled] = {}
#: the small corridor: the fewest poses (plus one) whose roadmap connects s and g with the sampler's
#: landmark-coverage phase (10 did before it; at 12 the tree path needs 13 poses)
SMALL_POSES = 14


def small(belief: str, flavour: str = "numeric", portable: bool = True) -> Compiled:
    key = (belief, flavour, portable)
    if key not in _CACHE:
        path = resolve_scenario_path("corridor")
        _CACHE[key] = compile(load_scenario(path).with_planning(poses=SMALL_POSES),
                              # LPG and TAMER read the files without the chance rows (not measured with them)
                              options=CompileOptions(belief=belief, flavour=flavour, portable=portable, chance=False),
                              scenario_path=str(path))
    return _CACHE[key]


def _checked(c: Compiled, plan: Plan, who: str) -> None:
    """tmpgen's validator on another planner's plan: valid in PDDL and every continuous-model check
    the PDDL states (path, timeline, battery, horizon, eta) passes; the checks beyond the PDDL (the
    k-sigma ellipses: the encoding carries no collision constraint yet) are printed, not asserted --
    LPG's satisficing plans wander (docs/encoding.md)."""
    v = validate(c, plan)
    stated = [r for r in v.reasons if r not in v.beyond_pddl]
    assert v.pddl_valid and not stated, f"{who}'s plan rejected by tmpgen's validator: {'; '.join(v.reasons)}\n" \
                                        f"{plan.to_pddl()}"
    assert v.path[0] == "s" and v.path[-1] == "g"
    if v.beyond_pddl:
        print(f"{who}: beyond the PDDL: {'; '.join(v.beyond_pddl)}")


def needs(name: str):
    return pytest.mark.skipif(not HAVE[name], reason=f"up-{name} is not installed (pip install 'tmpgen[test]')")


@needs("tamer")
@pytest.mark.parametrize("belief", ["trace", "covariance"])
def test_tamer_through_unified_planning(belief: str) -> None:
    c = small(belief)
    res = solve(c, planner="tamer", timeout=120)
    assert res.status.value == "solved", res.message
    assert "metric" not in res.message or "dropped" in res.message
    _checked(c, res.plan, "TAMER")


@needs("lpg")
def test_lpg_through_unified_planning() -> None:
    c = small("trace")
    res = solve(c, planner="lpg", timeout=120)
    assert res.status.value == "solved", res.message
    _checked(c, res.plan, "LPG")


def run_lpg_on_files(directory: Path) -> Plan:
    """The LPG binary up-lpg ships, on tmpgen's files as written (UP's PDDLWriter prints small
    covariance numbers as ``6.5E-05``, which LPG's parser refuses)."""
    import up_lpg

    exe = Path(up_lpg.__file__).parent / "lpg"
    out = subprocess.run([str(exe), "-o", "domain.pddl", "-f", "problem.pddl", "-n", "1", "-out", "plan.txt"],
                         cwd=directory, capture_output=True, text=True, timeout=120)
    plan_file = directory / "plan.txt"
    assert plan_file.is_file(), f"LPG wrote no plan (exit {out.returncode}): {out.stdout[-1500:]}"
    return Plan.parse(plan_file.read_text(), source="LPG plan", timed=False)


@needs("lpg")
def test_lpg_on_the_portable_files(tmp_path: Path) -> None:
    c = small("trace")
    c.write(tmp_path)
    _checked(c, run_lpg_on_files(tmp_path), "LPG")


@needs("lpg")
def test_lpg_cannot_take_the_covariance_flavour(tmp_path: Path) -> None:
    """LPG's compiled-in limit: 36 LFT coefficient functions + 6 covariance fluents + the rest exceed
    its MAX_FUNCTIONS (50); docs/encoding.md's planner table says so."""
    small("covariance").write(tmp_path)
    import up_lpg

    out = subprocess.run([str(Path(up_lpg.__file__).parent / "lpg"), "-o", "domain.pddl", "-f", "problem.pddl",
                          "-n", "1", "-out", "plan.txt"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert "too many functions! increase MAX_FUNCTIONS (currently 50)" in out.stdout


@needs("lpg")
def test_an_engine_without_processes_refuses_the_pddl_plus_flavour() -> None:
    with pytest.raises(PlannerError, match=r"planner 'lpg' does not support this problem kind \(lacks .*PROCESSES"):
        solve(small("trace", flavour="pddl+", portable=False), planner="lpg")


def test_unknown_engine_names_the_choices() -> None:
    with pytest.raises(PlannerError, match=r"planner: unknown engine 'nosuch'; tmpgen's: enhsp, exact"):
        solve(small("trace"), planner="nosuch")


# --------------------------------------------------------------------------- the portable profile


@pytest.mark.parametrize("flavour", ["pddl+", "numeric"])
def test_portable_files(flavour: str) -> None:
    c = small("covariance", flavour=flavour)
    assert "(:constants" not in c.domain and "(:objects" in c.problem_text
    assert ":action-costs" in c.domain
    assert "(> (+ (+ (s11) (s22)) (s33)) 0)" not in c.domain + c.problem_text  # no always-true goal
    if flavour == "pddl+":
        assert "(:metric minimize (total-time))" in c.problem_text
    else:
        assert "(:metric" not in c.problem_text
    numbers = [w for w in c.problem_text.replace("(", " ").replace(")", " ").split() if w[:1].isdigit() or
               w[:1] == "-" and w[1:2].isdigit()]
    digits = [len(w.lstrip("-0.").replace(".", "")) for w in numbers]
    assert numbers and max(digits) <= PORTABLE_DIGITS
    assert "e-" not in c.problem_text.lower()


def test_portable_belief_error_is_reported_and_small() -> None:
    exact = portable_belief_error(small("covariance", portable=False))
    rounded = portable_belief_error(small("covariance"))
    assert exact["rel_error"] < 1e-9  # the default profile's numbers reproduce the EKF
    assert 0 < rounded["rel_error"] < 1e-4 and rounded["trace_exact"] == pytest.approx(exact["trace_exact"])


def test_portable_pddl_plus_plan_is_val_valid_and_agrees(tmp_path: Path) -> None:
    from tmpgen.check.replay import replay

    c = small("covariance", flavour="pddl+")
    res = solve(c, planner="exact")
    assert res.status.value == "solved", res.message
    assert replay(c.problem, res.plan).valid and validate(c, res.plan).ok
    exe = shutil.which("Validate")
    if exe is None:
        pytest.skip("VAL's Validate is not on PATH: the portable files not checked by VAL")
    c.write(tmp_path)
    (tmp_path / "plan.pddl").write_text(res.plan.to_pddl())
    out = subprocess.run([exe, "-t", "0.001", "domain.pddl", "problem.pddl", "plan.pddl"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120).stdout
    assert "Plan valid" in out and "Undeclared requirement" not in out, out


# --------------------------------------------------------------------------- the safe portable files (issue 26)


def safe_small(belief: str) -> Compiled:
    """The small corridor's numeric flavour, portable, with the chance constraint on (the default)."""
    key = (belief, "numeric", True, "chance")
    if key not in _CACHE:
        path = resolve_scenario_path("corridor")
        _CACHE[key] = compile(load_scenario(path).with_planning(poses=SMALL_POSES),
                              options=CompileOptions(belief=belief, flavour="numeric", portable=True),
                              scenario_path=str(path))
    return _CACHE[key]


@needs("tamer")
def test_tamer_takes_the_safe_portable_files() -> None:
    """The chance rows' constants fit TAMER's rationals (before the sound rounding:
    ``OverflowError in tamer_expr_make_rational_constant``).  The trace flavour's safe task at 14 poses
    has no plan (ENHSP proves it unsolvable), and TAMER says so in about a second; the covariance
    flavour's has one (ENHSP: valid) that TAMER does not find in 75 s (docs/encoding.md section 9), so it
    is not run here."""
    res = solve(safe_small("trace"), planner="tamer", timeout=60)
    assert "Overflow" not in res.message and res.status.value != "crash", res.message
    assert res.status.value in ("unsolvable", "error", "solved"), res.message
    if res.plan is not None:
        _checked(safe_small("trace"), res.plan, "TAMER")


@needs("lpg")
@pytest.mark.slow
def test_lpg_through_unified_planning_parses_the_safe_covariance_files() -> None:
    """UP's PDDLWriter printed ``7.59822e-05`` and LPG stopped at ``'E-05'``; with tmpgen's plain
    decimals LPG reads the whole problem and stops at its own compiled-in limit instead."""
    res = solve(safe_small("covariance"), planner="lpg", timeout=60)
    assert "syntax error" not in res.message
    assert "too many functions! increase MAX_FUNCTIONS" in res.message
