"""Plans in VAL's plan format, shared by the solver, the exact planner and the validator.

A timed plan has one ``time: (action arg ...)`` line per action, times in plain decimals
(``0.000000: (goto_waypoint s wp3)``); a sequential (numeric-flavour) plan uses the step index as
its time.  Only actions are plan lines: waiting and events are not.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import ValidationError, excerpt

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
            steps.append(PlanStep(float(m.group("time")), words[0], tuple(words[1:])))
        for a, b in zip(steps, steps[1:]):
            if b.time < a.time:
                raise ValidationError(f"{source}: plan times must not decrease: {a.time} then {b.time}")
        return cls(tuple(steps), timed=timed)
