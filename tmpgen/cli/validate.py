"""``tmpgen validate``: replay a plan in PDDL+ (and, for a build directory, in the continuous model).

Exit status: 0 valid, 4 invalid (or flawed in the continuous model), 5 fragile (valid in the
model, its simulated execution breaks the plan's promise), 1 error.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import ValidationError
from ..plan import Plan
from .common import execute_options, positive_finite, tmpgen_errors

EXIT_INVALID = 4
EXIT_FRAGILE = 5


def _read_plan(path: Path, *, timed: bool, directory: Path | None = None) -> Plan:
    """The plan file, its length bounded before it is parsed: by the task of ``directory``'s
    names.json (:func:`tmpgen.plan.step_cap`) when there is one, else by ``limits.PLAN_STEPS``."""
    from ..compiler.manifest import Manifest
    from ..plan import step_cap

    manifest = Manifest.find(directory, error=ValidationError) if directory is not None else None
    return Plan.read(path, timed=timed, max_steps=step_cap(manifest.step_bound) if manifest is not None else None)


def _pddl_mode(domain: Path, problem: Path, plan_path: Path, *, as_json: bool, tolerance: float,
               cascade: str, horizon: float | None, sequential: bool) -> bool:
    from ..check.replay import load_pddl, replay

    plan = _read_plan(plan_path, timed=not sequential)  # the cheap bounds first: the PDDL takes seconds to load
    prob, renames = load_pddl(domain, problem)
    res = replay(prob, plan, tolerance=tolerance, renames=renames, cascade=cascade, horizon=horizon)
    if as_json:
        click.echo(json.dumps({"ok": res.valid, **res.to_dict()}, indent=1, sort_keys=True))
    else:
        if res.valid:
            value = "none" if res.value is None else f"{res.value:g}"
            click.echo(f"VALID: plan value {value} ({res.metric}), end time {res.end_time:g}")
        else:
            click.echo(f"INVALID: {res.failure}")
        for h in res.trajectory:
            click.echo(f"  {h}")
    return res.valid


def _dir_mode(directory: Path, plan_path: Path | None, *, as_json: bool, k_sigma: float | None, step: float,
              tolerance: float, cascade: str, execute: bool, runs: int, seed: int, promise: float) -> int:
    """The exit status of validating ``directory``'s plan (0 valid, 4 invalid or flawed, 5 fragile)."""
    from ..check.planned import no_plan_reason
    from ..check.validate import validate

    if plan_path is None and not (directory / "plan.pddl").exists():  # say why, from result.json
        raise ValidationError(f"{directory / 'plan.pddl'}: no plan ({no_plan_reason(directory)})")
    plan = _read_plan(plan_path or directory / "plan.pddl", timed=True, directory=directory)
    verdict = validate(directory, plan, k_sigma=k_sigma, step=step, tolerance=tolerance, cascade=cascade,
                       execute=execute, runs=runs, seed=seed, promise=promise)
    if as_json:
        click.echo(json.dumps(verdict.to_dict(), indent=1, sort_keys=True))
    else:
        click.echo(verdict.summary())
    return 0 if verdict.ok else EXIT_FRAGILE if verdict.fragile else EXIT_INVALID


@click.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True, path_type=Path))
@click.option("--plan", "plan_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Plan file (default DIR/plan.pddl); build-directory mode only.")
@click.option("--json", "as_json", is_flag=True, help="Print the verdict as JSON.")
@click.option("--k-sigma", type=float, default=None, callback=positive_finite(),
              help="Size of the position ellipses checked against the walls (default: the scenario's "
                   "safety.k_sigma, 3 unless it says).")
@click.option("--step", type=float, default=0.05, show_default=True, callback=positive_finite(1e-4, " of metres"),
              help="Spacing of the ellipse checks along the path [m] (>= 1e-4; the belief model is the planner's).")
@click.option("--tolerance", type=float, default=0.001, show_default=True, callback=positive_finite(1e-6),
              help="VAL's -t (RK4 step; >= 1e-6).")
@click.option("--cascade", type=click.Choice(["val", "full"]), default="val", show_default=True,
              help="Event triggering: VAL's rule, or every cascade round (ENHSP).")
@click.option("--horizon", type=float, default=None, callback=positive_finite(),
              help="PDDL mode: let time run after the last action until the goal holds, up to this time.")
@click.option("--sequential", is_flag=True, help="PDDL mode: the plan is sequential (numeric, no time).")
@execute_options
@tmpgen_errors
def validate(paths: tuple[Path, ...], plan_path: Path | None, as_json: bool, k_sigma: float | None, step: float,
             tolerance: float, cascade: str, horizon: float | None, sequential: bool, execute: bool, runs: int,
             seed: int, promise: float) -> None:
    """Validate a plan.

    \b
    tmpgen validate DIR [--plan DIR/plan.pddl]      a tmpgen build: PDDL+ replay + continuous model
                                                    + execution (--runs simulated runs; --no-execute)
    tmpgen validate DOMAIN PROBLEM PLAN             any PDDL+: the replay only

    Exit status 0 when valid, 4 when invalid (or flawed in the continuous model), 5 when fragile
    (valid in the model, but executed the robot arrives within eta in fewer runs than --promise,
    95 % upper bound, or collides above the chance constraint's bound per run), 1 on errors.
    """
    if len(paths) == 1:
        if not paths[0].is_dir():
            raise ValidationError(f"{paths[0]}: expected a build directory (or DOMAIN PROBLEM PLAN)")
        code = _dir_mode(paths[0], plan_path, as_json=as_json, k_sigma=k_sigma, step=step, tolerance=tolerance,
                         cascade=cascade, execute=execute, runs=runs, seed=seed, promise=promise)
    elif len(paths) == 3:
        if plan_path is not None:
            raise ValidationError("--plan is for build directories; give DOMAIN PROBLEM PLAN instead")
        ok = _pddl_mode(*paths, as_json=as_json, tolerance=tolerance, cascade=cascade, horizon=horizon,
                        sequential=sequential)
        code = 0 if ok else EXIT_INVALID
    else:
        raise ValidationError(f"expected DIR or DOMAIN PROBLEM PLAN, got {len(paths)} paths")
    if code:
        click.get_current_context().exit(code)
