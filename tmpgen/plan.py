"""Plans in VAL's plan format, shared by the solver, the exact planner and the validator.

A timed plan has one ``time: (action arg ...)`` line per action, times in plain decimals
(``0.000000: (goto_waypoint s wp3)``); a sequential (numeric-flavour) plan uses the step index as
its time.  Only actions are plan lines: waiting and events are not.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import TmpgenError, ValidationError, excerpt

if TYPE_CHECKING:
    from .roadmap.roadmap import Roadmap

#: The one moving action of a tmpgen plan: ``(goto_waypoint from to)``.
GOTO = "goto_waypoint"
#: The PDDL+ flavour's final action ``(finish)``: no motion, the goal checked at the last happening.
FINISH = "finish"
#: A tour's visit actions (issue 27): ``(visit_<name>)``, one parameterless action per visit,
#: applicable where the robot is at the visit's node with the visit's certainty.
VISIT_PREFIX = "visit_"


def visit_action(name: str) -> str:
    """The action that marks visit ``name`` done: ``visit_<name>``."""
    return f"{VISIT_PREFIX}{name}"


def visit_of(step: "PlanStep") -> str | None:
    """The visit a plan step marks (``visit_<name>`` with no arguments), else None."""
    if step.action.startswith(VISIT_PREFIX) and not step.args and len(step.action) > len(VISIT_PREFIX):
        return step.action[len(VISIT_PREFIX):]
    return None

_LINE = re.compile(r"^\s*(?P<time>[0-9]+(?:\.[0-9]*)?)\s*:\s*\(\s*(?P<body>[^()]*?)\s*\)\s*(?:\[[^\]]*\])?\s*$")


@dataclass(frozen=True)
class PlanStep:
    time: float
    action: str
    args: tuple[str, ...] = ()

    def __str__(self) -> str:
        inner = " ".join((self.action, *self.args))
        return f"{self.time:.6f}: ({inner})"


@dataclass(frozen=True)
class Plan:
    steps: tuple[PlanStep, ...]
    timed: bool = True

    def to_pddl(self) -> str:
        return "".join(f"{s}\n" for s in self.steps)

    @property
    def makespan(self) -> float:
        return self.steps[-1].time if self.steps else 0.0

    @classmethod
    def parse(cls, text: str, *, source: str = "plan", timed: bool = True) -> "Plan":
        steps = []
        for lineno, raw in enumerate(text.splitlines(), start=1):
            line = raw.split(";", 1)[0].strip()
            if not line:
                continue
            m = _LINE.match(line)
            if m is None:
                raise ValidationError(f"{source}: line {lineno}: not a plan line 'time: (action args)': {excerpt(raw)}")
            words = m.group("body").lower().split()
            if not words:
                raise ValidationError(f"{source}: line {lineno}: empty action: {excerpt(raw)}")
            t = float(m.group("time"))
            if not t < 1e300:
                raise ValidationError(f"{source}: line {lineno}: time must be a finite number, got "
                                      f"{excerpt(m.group('time'))}")
            steps.append(PlanStep(t, words[0], tuple(words[1:])))
        for a, b in zip(steps, steps[1:]):
            if b.time < a.time:
                raise ValidationError(f"{source}: plan times must not decrease: {a.time} then {b.time}")
        return cls(tuple(steps), timed=timed)

    @classmethod
    def read(cls, path: str | Path, *, timed: bool = True, max_steps: int | None = None) -> "Plan":
        """:meth:`parse` the plan file ``path`` (a regular UTF-8 text file of at most
        ``limits.PLAN_BYTES`` and ``limits.PLAN_LINES`` lines, with at most ``max_steps`` plan
        lines (default and ceiling ``limits.PLAN_STEPS``; :func:`step_cap` gives a task's): a
        binary, huge or special file, or a plan longer than that, is a :class:`ValidationError`.

        The bounds are checked on the bytes, before any line is decoded or parsed: a 37 MB plan of
        10^6 actions is refused in milliseconds instead of being replayed for minutes."""
        from .errors import InputFileError
        from .fileio import decode_text, read_input
        from .limits import PLAN_BYTES, PLAN_LINES, PLAN_STEPS

        try:
            data = read_input(path, PLAN_BYTES, "plan file")
        except InputFileError as exc:
            raise ValidationError(f"{path}: {exc}") from None
        lines = data.count(b"\n") + (not data.endswith(b"\n") and bool(data))
        if lines > PLAN_LINES:
            raise ValidationError(f"{path}: the plan file has {lines} lines, more than the limit of {PLAN_LINES}")
        cap = PLAN_STEPS if max_steps is None else min(max_steps, PLAN_STEPS)
        steps = sum(1 for ln in data.split(b"\n") if ln.split(b";", 1)[0].strip())
        if steps > cap:
            whose = "this task's limit" if cap < PLAN_STEPS else "the limit"
            raise ValidationError(f"{path}: the plan has {steps} steps, more than {whose} of {cap}")
        try:
            text = decode_text(data)
        except InputFileError as exc:
            raise ValidationError(f"{path}: {exc}") from None
        return cls.parse(text, source=str(path), timed=timed)


def step_cap(step_bound: int | None) -> int:
    """The most plan lines a plan of a task can have ("this task's limit"): every
    ``goto_waypoint`` takes at least one belief step and a plan uses at most ``step_bound`` of
    them (names.json's ``step_bound``: horizon and battery), plus the PDDL+ flavour's
    ``finish``; ``limits.PLAN_STEPS`` when the bound is unknown."""
    from .limits import PLAN_STEPS

    if step_bound is None or isinstance(step_bound, bool) or not isinstance(step_bound, int) or step_bound < 0:
        return PLAN_STEPS
    return min(step_bound + 1, PLAN_STEPS)


def plan_waypoints(plan: Plan) -> tuple[str, ...]:
    """The waypoint names a plan's ``goto_waypoint ?from ?to`` steps visit, from the first ``from``
    (no roadmap: continuity is not checked; other actions are skipped)."""
    seq: list[str] = []
    for s in plan.steps:
        if s.action == GOTO and len(s.args) >= 2:
            if not seq:
                seq.append(s.args[-2])
            seq.append(s.args[-1])
    return tuple(seq)


@dataclass(frozen=True)
class PlanPath:
    """A plan's path on a roadmap: node indices from the start, their names, each step's start
    time, and why the path breaks off (``None`` when every step continues it)."""

    nodes: tuple[int, ...]
    names: tuple[str, ...]
    times: tuple[float, ...]
    broken: str | None = None
    #: a tour's visit steps in plan order: (visit name, index into ``nodes`` where the robot was)
    visits: tuple[tuple[str, int], ...] = ()


def plan_path(plan: Plan, roadmap: "Roadmap", *, source: str = "plan",
              error: type[TmpgenError] = ValidationError) -> PlanPath:
    """The roadmap path of ``plan``'s ``goto_waypoint`` steps (names matched case-insensitively).

    The PDDL+ flavour's final ``finish`` step (no motion) is skipped, and so are a tour's
    ``visit_<name>`` steps (no motion either; ``visits`` records each with where the robot was,
    ``name`` must be a roadmap node: a visit's node is named by the visit).  The path stops at the first
    step that does not continue it (another start than where the
    robot is, or not a roadmap edge): ``broken`` says why.  A step that is not a
    ``(goto_waypoint from to)`` of known waypoints raises ``error`` naming ``source``: such a
    plan is not a plan of this task.
    """
    by_lower = {str(nd.name).lower(): i for i, nd in enumerate(roadmap.nodes)}
    moves = [s for s in plan.steps if s.action != FINISH  # the PDDL+ final step: no motion
             and not (visit_of(s) is not None and visit_of(s) in by_lower)]  # a visit: no motion
    for s in moves:
        if s.action != GOTO:
            raise error(f"{source}: step {s}: unknown action {s.action!r} for a tmpgen task "
                        f"(expected ({GOTO} from to))")
        if len(s.args) != 2:
            raise error(f"{source}: step {s}: {GOTO} takes (from to), got {len(s.args)} arguments")
        bad = next((a for a in s.args if a.lower() not in by_lower), None)
        if bad is not None:
            raise error(f"{source}: step {s}: {bad!r} is not a waypoint of the roadmap")
    nodes = [roadmap.start]
    times: list[float] = []
    visits: list[tuple[str, int]] = []
    broken = None
    for s in plan.steps:
        if s.action == FINISH:
            continue
        v = visit_of(s)
        if v is not None and v in by_lower:
            visits.append((str(roadmap.nodes[by_lower[v]].name), len(nodes) - 1))
            continue
        a, b = by_lower[s.args[0].lower()], by_lower[s.args[1].lower()]
        if a != nodes[-1]:
            broken = f"step {s}: starts at {s.args[0]!r}, but the robot is at {roadmap.nodes[nodes[-1]].name!r}"
            break
        try:
            roadmap.edge(a, b)
        except (KeyError, IndexError):
            broken = f"step {s}: no roadmap edge {s.args[0]} -> {s.args[1]}"
            break
        nodes.append(b)
        times.append(float(s.time))
    return PlanPath(tuple(nodes), tuple(str(roadmap.nodes[i].name) for i in nodes), tuple(times), broken,
                    tuple(visits))

