"""Compatibility: the exact planner now lives in :mod:`tmpgen.planners.exact_search` (the search,
no unified-planning) and :mod:`tmpgen.planners.exact_engine` (the ``tmpgen-exact`` UP engine).
New code imports from there; this module only re-exports their names."""

from .planners.exact_engine import (
    ENGINE_NAME, ExactEngine, NotATmpgenProblem, info_from_names, register_engine, solve_problem,
)
from .planners.up_plan import to_up_plan
from .planners.exact_search import (
    ACTION, TIMINGS, EdgeTransition, ExactProblem, ExactResult, SearchLimit, exact_plan, plan_of_path,
    problem_from_tables, search, tables_from_model,
)
from .planners.status import Status

__all__ = ["ACTION", "ENGINE_NAME", "TIMINGS", "EdgeTransition", "ExactEngine", "ExactProblem", "ExactResult",
           "NotATmpgenProblem", "SearchLimit", "Status", "exact_plan", "info_from_names", "plan_of_path",
           "problem_from_tables", "register_engine", "search", "solve_problem", "tables_from_model", "to_up_plan"]
