"""``tmpgen-validator``: tmpgen's continuous validator (:func:`tmpgen.check.validate.validate`) as a
unified-planning plan validator.

``PlanValidator(name='tmpgen-validator').validate(problem, plan)`` checks a UP plan of a problem
that ``tmpgen.compile`` built (a ``TmpgenProblem``, ``Compiled.up_problem``): the plan is read
back by :func:`tmpgen.planners.up_plan.from_up_plan` (a ``SequentialPlan`` for the numeric
flavour, a ``TimeTriggeredPlan`` for PDDL+), the task is the ``Compiled`` its ``tmpgen_info``
carries, and the :class:`~tmpgen.check.validate.Verdict` becomes a ``ValidationResult``: VALID
when the verdict is (``ok``), INVALID for FRAGILE, FLAWED and INVALID, one ``LogMessage`` per
reason and the label in ``metrics['verdict']``.  The execution check is on, as in the CLI.

:func:`tmpgen.planners.enhsp.register_engines` registers it by module name (unified-planning
imports this module then, :data:`tmpgen.planners.enhsp.VALIDATOR`), so the planners stage never
imports the check stage; nothing happens at import time.
"""

from __future__ import annotations

from typing import Any

from unified_planning.engines import Engine, LogLevel, LogMessage, ValidationResult, ValidationResultStatus
from unified_planning.engines.mixins import PlanValidatorMixin
from unified_planning.model import ProblemKind
from unified_planning.plans import PlanKind

from ..arguments import EXECUTE_RUNS, EXECUTE_SEED, PROMISE
from ..attachments.chance import DEFAULT_SPACING
from ..errors import ValidationError

#: The engine's name (also in :data:`tmpgen.planners.enhsp.VALIDATOR`, which registers it by
#: module name; tests/test_validator_engine.py holds the two equal).
ENGINE_NAME = "tmpgen-validator"


class NotATmpgenTask(ValidationError):
    """The validator engine was given a problem that ``tmpgen.compile`` did not build."""


def compiled_of(problem: Any) -> Any:
    """The :class:`~tmpgen.compiler.compiler.Compiled` a ``TmpgenProblem`` stands for, from its
    ``tmpgen_info`` (``Compiled.tmpgen_info``): its numbers model and names as they are, its UP
    problem the given one; without the PDDL texts they are rendered from the model, a
    ``tmpgen_info`` holding only ``names`` (names.json) is recompiled
    (:func:`tmpgen.planners.exact.engine.info_from_names`).  Raises :class:`NotATmpgenTask`."""
    from ..compiler.compiler import Compiled, compile

    info = getattr(problem, "tmpgen_info", None)
    if isinstance(info, dict) and "model" not in info and "names" in info:
        from ..planners.exact.engine import NotATmpgenProblem, info_from_names

        try:
            got = info_from_names(info["names"])
        except NotATmpgenProblem as exc:
            raise NotATmpgenTask(f"{ENGINE_NAME}: {exc}") from None
        return compile(got["scenario"], roadmap=got["roadmap"], options=got["options"])
    if not isinstance(info, dict) or not all(k in info for k in ("scenario", "roadmap", "options", "names", "model")):
        name = getattr(problem, "name", "?")
        raise NotATmpgenTask(
            f"{ENGINE_NAME} validates only problems built by tmpgen.compile (a TmpgenProblem with tmpgen_info); "
            f"problem {name!r} ({type(problem).__name__}) is not one")
    model = info["model"]
    if "domain_text" in info and "problem_text" in info:
        domain, text = info["domain_text"], info["problem_text"]
    else:
        from ..compiler.render import render
        from ..compiler.schema import domain_schema, problem_schema

        domain, text = render(domain_schema(model), problem_schema(model), model)
    out = Compiled(domain, text, info["names"], info["roadmap"], info["scenario"], info["options"], model)
    out.__dict__["up_problem"] = problem  # the problem the plan's actions belong to: no rebuild
    return out


class ValidatorEngine(Engine, PlanValidatorMixin):  # type: ignore[misc, valid-type]
    """``tmpgen-validator``: :func:`tmpgen.check.validate.validate` on tmpgen's compiled problems.

    Options (``PlanValidator(name='tmpgen-validator', params={...})``) are validate's, with its
    defaults: ``k_sigma`` (default: the one the task was planned at), ``step``, ``tolerance``,
    ``cascade``, ``execute`` (True: the execution check runs, as in the CLI), ``runs``, ``seed``,
    ``promise``; they are checked by validate on each call.  VALID when the verdict is VALID,
    INVALID otherwise (FRAGILE, FLAWED, INVALID: ``metrics['verdict']``), one ``LogMessage`` per
    reason; a plan that is not a path of the task at all (validate's ``ValidationError``) is
    INVALID with that message.
    """

    def __init__(self, k_sigma: float | None = None, step: float = DEFAULT_SPACING, tolerance: float = 0.001,
                 cascade: str = "val", execute: bool = True, runs: int = EXECUTE_RUNS, seed: int = EXECUTE_SEED,
                 promise: float = PROMISE):
        Engine.__init__(self)
        PlanValidatorMixin.__init__(self)
        self._options: dict[str, Any] = {"k_sigma": k_sigma, "step": step, "tolerance": tolerance,
                                         "cascade": cascade, "execute": execute, "runs": runs, "seed": seed,
                                         "promise": promise}

    @property
    def name(self) -> str:
        return ENGINE_NAME

    @staticmethod
    def supported_kind() -> ProblemKind:
        """The kinds ``tmpgen.compile`` builds: the exact planner's (one list, in
        :meth:`tmpgen.planners.exact.engine.ExactEngine.supported_kind`)."""
        from ..planners.exact.engine import ExactEngine

        return ExactEngine.supported_kind()

    @staticmethod
    def supports(problem_kind: ProblemKind) -> bool:
        return problem_kind <= ValidatorEngine.supported_kind()

    @staticmethod
    def supports_plan(plan_kind: PlanKind) -> bool:
        return plan_kind in (PlanKind.SEQUENTIAL_PLAN, PlanKind.TIME_TRIGGERED_PLAN)

    def _validate(self, problem: Any, plan: Any) -> ValidationResult:
        from ..planners.up_plan import from_up_plan
        from .validate import validate

        compiled = compiled_of(problem)
        tmpgen_plan = from_up_plan(plan, timed=compiled.options.flavour == "pddl+")
        try:
            verdict = validate(compiled, tmpgen_plan, **self._options)
        except ValidationError as exc:  # not a path of this task: an invalid plan, worded
            return ValidationResult(ValidationResultStatus.INVALID, self.name,
                                    log_messages=[LogMessage(LogLevel.ERROR, str(exc))],
                                    metrics={"verdict": "INVALID"})
        level = LogLevel.INFO if verdict.ok else LogLevel.ERROR
        metrics = {"verdict": verdict.label, "pddl_valid": str(verdict.pddl_valid),
                   **{k: repr(v) for k, v in sorted(verdict.numbers.items())}}
        status = ValidationResultStatus.VALID if verdict.ok else ValidationResultStatus.INVALID
        return ValidationResult(status, self.name, log_messages=[LogMessage(level, r) for r in verdict.reasons],
                                metrics=metrics)

