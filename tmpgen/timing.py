"""Where a run's time went, and what it is doing now: one home for both (issue 26, point 4).

:class:`StageTimes` holds the wall time of each stage of :func:`tmpgen.pipeline.run` that ran --
the build (compile: sampling, EKF tables, PDDL, UP problem; or the rebuild of a build
directory from names.json), densify, the pre-checks (battery, roadmap, eta and the exact
pre-check), the planner, the validation (the execution check inside it separately as
``execute``), the relaxation of the confidence after a "no safe plan", the landmark suggestion
(``suggest``, when asked), and the total.  A stage
that did not run is None: absent from ``result.json``'s ``times`` block and from the summary,
never 0.  The stages report their times upward in their return values (:class:`tmpgen.solve.SolveResult`'s
``times``, :class:`tmpgen.pipeline.RunResult`'s ``times``).

:data:`Progress` is the other direction: a callback the caller passes down (``tmpgen solve`` gives
one that draws on a terminal's stderr, :mod:`tmpgen.cli.progress`), called with the name of the
stage that starts (``"building"``, ``"pre-checks"``, ``"ENHSP (anytime round 3)"``, ``"validating"``,
``"executing 200 runs"``).  The library itself never draws: without a callback nothing is said.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace

__all__ = ["Progress", "StageTimes", "silent"]

#: Called with the name of each stage as it starts (a label for a person, not a key).
Progress = Callable[[str], None]


def silent(label: str) -> None:
    """The :data:`Progress` of a caller that gave none: says nothing."""


#: How the summary line names each stage (the JSON keys are the field names).
_LABELS = {"prechecks": "pre-checks", "replan": "robust re-plan"}


@dataclass(frozen=True)
class StageTimes:
    """Wall seconds per stage of a run, None where the stage did not run (see the module docstring).
    ``execute`` is part of ``validate``; ``total`` covers the run up to writing its files, so it
    is at least the sum of the others (without ``execute``)."""

    build: float | None = None
    densify: float | None = None
    prechecks: float | None = None
    planner: float | None = None
    validate: float | None = None
    execute: float | None = None
    relax: float | None = None
    suggest: float | None = None
    replan: float | None = None
    total: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0):
                raise ValueError(f"StageTimes.{f.name}: must be None or seconds >= 0, got {v!r}")

    def items(self) -> list[tuple[str, float]]:
        """``(stage, seconds)`` of the stages that ran, in the order they run."""
        return [(f.name, float(v)) for f in fields(self) if (v := getattr(self, f.name)) is not None]

    def merged(self, other: "StageTimes") -> "StageTimes":
        """These times with ``other``'s stages that ran put in (``other`` wins where both ran)."""
        return replace(self, **dict(other.items()))

    def plus(self, **seconds: float) -> "StageTimes":
        """These times with ``seconds`` added to each named stage (a stage that had not run starts at 0)."""
        return replace(self, **{k: (getattr(self, k) or 0.0) + v for k, v in seconds.items()})

    def parts(self) -> float:
        """The sum of the stages that ran, without ``execute`` (inside ``validate``) and ``total``."""
        return sum(v for k, v in self.items() if k not in ("execute", "total"))

    def to_json(self) -> dict[str, float]:
        """``result.json``'s ``times``: the stages that ran, keys sorted, seconds rounded to the millisecond."""
        return {k: round(v, 3) for k, v in sorted(self.items())}

    def text(self) -> str:
        """The summary's ``times: build 1.2 s, pre-checks 0.31 s, ..., total 4.5 s`` ("" when nothing ran)."""
        parts: list[str] = []
        for k, v in self.items():
            if k == "execute" and parts and self.validate is not None:
                parts[-1] += f" (execute {_seconds(v)})"
            else:
                parts.append(f"{_LABELS.get(k, k)} {_seconds(v)}")
        return "times: " + ", ".join(parts) if parts else ""


def _seconds(v: float) -> str:
    return f"{v:.2f} s" if v < 1 else f"{v:.1f} s"
