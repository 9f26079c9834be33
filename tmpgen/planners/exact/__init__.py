"""tmpgen's exact belief-space planner, the optimality oracle for every other planner.

* :mod:`.problem` -- edge maps, the task in node indices, the result, the search's limits;
* :mod:`.bounds` -- sound lower bounds on goal traces and finishes (pruning, ranking, pre-checks);
* :mod:`.dominance` -- labels and the batched PSD dominance test;
* :mod:`.astar` -- the A* search over labels and why it is optimal;
* :mod:`.front` -- the distance / goal-trace Pareto front;
* :mod:`.build` -- the problem from a scenario, a roadmap and belief tables;
* :mod:`.engine` -- the ``tmpgen-exact`` unified-planning engine (the only module that imports
  unified-planning; not imported here).
"""

from .astar import plan_of_path, search
from .build import TIMINGS, compiled_problem, exact_front, exact_plan, problem_from_tables, scenario_problem, tables_from_model
from .front import Front, FrontPoint, pareto_front
from .problem import ACTION, EPSILON, EXACT_LABELS, EdgeTransition, ExactProblem, ExactResult, SearchLimit

__all__ = ["ACTION", "EPSILON", "EXACT_LABELS", "TIMINGS", "EdgeTransition", "ExactProblem", "ExactResult", "Front",
           "FrontPoint", "SearchLimit", "compiled_problem", "exact_front", "exact_plan", "pareto_front", "plan_of_path", "problem_from_tables",
           "scenario_problem", "search", "tables_from_model"]
