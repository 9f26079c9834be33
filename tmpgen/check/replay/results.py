"""The replay's result types: :class:`ReplayResult`, with its :class:`Failure` and :class:`Happening` entries."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .expr import _key_str


@dataclass(frozen=True)
class Failure:
    """The first thing that went wrong: when, what kind, and why (naming the offender)."""

    time: float
    kind: str  # precondition | goal | event | undefined | cascade | unknown-action
    reason: str

    def __str__(self) -> str:
        return f"t={self.time:.6f}: {self.kind}: {self.reason}"


@dataclass(frozen=True)
class Happening:
    """One entry of the trajectory: an action applied, an event fired, a process started/stopped."""

    time: float
    kind: str  # action | event | process-start | process-stop
    name: str

    def __str__(self) -> str:
        return f"{self.time:.6f}: {self.kind} {self.name}"


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of :func:`replay`.

    ``final_state`` holds every non-static fluent as ``("(name arg ...)", value)`` pairs, sorted;
    ``trajectory`` every happening in time order; ``value`` the plan value as VAL prints it
    (``metric`` says which: ``total-time``, ``expression`` or ``plan-length``).
    """

    valid: bool
    failures: tuple[Failure, ...]
    final_state: tuple[tuple[str, Any], ...]
    trajectory: tuple[Happening, ...]
    value: float | None
    metric: str
    end_time: float
    #: VAL's non-fatal reports: undefined values its discrete event triggering reads (see
    #: :func:`undefined_reads`); tmpgen's validator counts them as errors
    warnings: tuple[str, ...] = ()

    @property
    def failure(self) -> Failure | None:
        return self.failures[0] if self.failures else None

    def state(self, fluent: str, *args: str) -> Any:
        """Final value of ``fluent(args)`` (case-insensitive); ``KeyError`` if not recorded."""
        key = _key_str((fluent.lower(), tuple(a.lower() for a in args)))
        for k, v in self.final_state:
            if k == key:
                return v
        raise KeyError(key)

    def events_fired(self) -> tuple[Happening, ...]:
        return tuple(h for h in self.trajectory if h.kind == "event")

    def to_dict(self) -> dict[str, Any]:
        return {
            "valid": self.valid,
            "failures": [{"time": f.time, "kind": f.kind, "reason": f.reason} for f in self.failures],
            "value": self.value,
            "metric": self.metric,
            "end_time": self.end_time,
            "warnings": list(self.warnings),
            "final_state": {k: v for k, v in self.final_state},
            "trajectory": [{"time": h.time, "kind": h.kind, "name": h.name} for h in self.trajectory],
        }
