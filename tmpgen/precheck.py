"""Sound pre-checks that prove a task infeasible before any planner runs.

:func:`battery_precheck`: the fastest roadmap path against the battery.  An edge takes
``length / dFactor`` time units of driving (the robot covers dFactor metres per time unit);
Dijkstra from the start gives the fastest arrival ``t_g`` at the goal.  The battery falls below
its threshold after ``t_b = Battery.time_to_threshold()`` of driving, and the charge at the goal
of any path is ``charge_after(charge, its driving time) <= charge_after(charge, t_g)`` (the law
only discharges), so ``t_g > t_b`` proves that every path arrives with the battery down: no plan
exists, whatever the planner.  ``feasible`` True proves nothing (a path may exist).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from .roadmap import Roadmap, shortest_from_start
from .scenario import Scenario


@dataclass(frozen=True)
class Precheck:
    """The battery pre-check: is there a roadmap path driven before the battery is down?"""

    feasible: bool
    fastest_time: float
    battery_time: float
    seconds: float
    reason: str


def fastest_arrival(roadmap: Roadmap, speed: float) -> float:
    """Least driving time from start to goal over the roadmap (``inf`` when unreachable)."""
    dist, _ = shortest_from_start(roadmap, lambda e: float(e.length) / speed)
    return dist.get(roadmap.goal, math.inf)


def battery_precheck(scenario: Scenario, roadmap: Roadmap) -> Precheck | None:
    """The pre-check of the module docstring (``None`` when the scenario has no battery)."""
    if scenario.battery is None:
        return None
    t0 = time.perf_counter()
    speed = float(scenario.planning.dfactor)
    t_g = fastest_arrival(roadmap, speed)
    bat = scenario.battery
    t_b = bat.time_to_threshold()
    feasible = t_g <= t_b
    left = bat.charge_after(bat.charge, t_g) if math.isfinite(t_g) else -math.inf
    reason = (f"fastest roadmap path takes {t_g:.3f} time units (length / dFactor {speed:g}); the battery "
              f"({bat.charge:g} %) falls below {bat.threshold:g} % after {t_b:.3f}: "
              + ("a path may exist" if feasible else f"every path arrives with the battery down (at most {left:.2f} %)"))
    return Precheck(feasible, t_g, t_b, time.perf_counter() - t0, reason)
