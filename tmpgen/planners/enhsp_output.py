"""ENHSP's output read: pure functions of text (stdout, stderr, exit code, plan file, trajectory).

:func:`interpret` maps one ENHSP run onto one :class:`~tmpgen.planners.status.Status`.  ENHSP
exits 0 after many parse errors and crashes and prints "Unsolvable Problem" next to a Java stack
trace; a problem is only called unsolvable when ENHSP says so and printed no exception and no
syntax error.  :func:`final_state` reads the last state of the ``-pt`` trajectory.
"""

from __future__ import annotations

import math

import re
import signal
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from typing import Any, Protocol

from ..plan import Plan, PlanStep
from .status import Status

#: What ENHSP prints when its AIBR preprocessing (an interval relaxation) finds no plan.  Not a
#: proof on tmpgen's domains: the engine reruns with ``-dap`` (see docs/solve.md).
AIBR_CLAIM = "Problem Detected as Unsolvable by AIBR"


class Lift(Protocol):
    """What maps a ground action back to a lifted step (:class:`tmpgen.compiler.grounding.GroundTask`)."""

    def lift(self, name: str, args: tuple[str, ...]) -> tuple[str, tuple[str, ...]] | None: ...


@dataclass(frozen=True)
class PrintedHappening:
    """One line of ENHSP's printed plan: an action, an event (``-pe``) or a waiting interval."""

    time: Fraction
    kind: str                     # "action" | "event" | "wait"
    name: str = ""
    args: tuple[str, ...] = ()
    until: Fraction | None = None  # end of a waiting interval

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"time": float(self.time), "kind": self.kind}
        if self.kind == "wait":
            d["until"] = float(self.until) if self.until is not None else None
        else:
            d["name"], d["args"] = self.name, list(self.args)
        return d


@dataclass(frozen=True)
class Interpretation:
    """ENHSP's output read: a status, a message, the printed plan and ENHSP's own numbers."""

    status: Status
    message: str
    happenings: tuple[PrintedHappening, ...] = ()
    stats: Mapping[str, float] = field(default_factory=dict)
    timed: bool = True

    @property
    def actions(self) -> tuple[PrintedHappening, ...]:
        return tuple(h for h in self.happenings if h.kind == "action")

    @property
    def events(self) -> tuple[PrintedHappening, ...]:
        return tuple(h for h in self.happenings if h.kind == "event")

    def plan(self) -> Plan:
        """The actions only, in VAL's plan format (numeric: the step index is the time)."""
        if self.timed:
            return Plan(tuple(PlanStep(float(h.time), h.name, h.args) for h in self.actions), timed=True)
        return Plan(tuple(PlanStep(float(i), h.name, h.args) for i, h in enumerate(self.actions)), timed=False)


_NUM = r"[-+]?[0-9]+(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?"  # ENHSP prints h(I):3.4028235E38
_WAIT = re.compile(rf"^(?P<t>{_NUM})\s*:\s*-+waiting-+\s*\[(?P<end>{_NUM})\]\s*$")
_HAPPEN = re.compile(rf"^(?P<t>{_NUM})\s*:\s*\(\s*(?P<body>[^()]*?)\s*\)\s*$")
_BARE = re.compile(r"^\(\s*(?P<body>[^()]*?)\s*\)\s*$")
_STATS = {
    "expanded": re.compile(rf"^Expanded Nodes:\s*({_NUM})\s*$", re.M),
    "evaluated": re.compile(rf"^States Evaluated:\s*({_NUM})\s*$", re.M),
    "dead_ends": re.compile(rf"^Number of Dead-Ends detected:\s*({_NUM})\s*$", re.M),
    "duplicates": re.compile(rf"^Number of Duplicates detected:\s*({_NUM})\s*$", re.M),
    "planning_ms": re.compile(rf"^Planning Time \(msec\):\s*({_NUM})\s*$", re.M),
    "heuristic_ms": re.compile(rf"^Heuristic Time \(msec\):\s*({_NUM})\s*$", re.M),
    "search_ms": re.compile(rf"^Search Time \(msec\):\s*({_NUM})\s*$", re.M),
    "grounding_ms": re.compile(rf"^Grounding Time:\s*({_NUM})\s*$", re.M),
    "metric_search": re.compile(rf"^Metric \(Search\):\s*({_NUM})\s*$", re.M),
    "plan_length_reported": re.compile(rf"^Plan-Length:\s*({_NUM})\s*$", re.M),
    "h_init": re.compile(rf"^h\(I\):\s*({_NUM})\s*$", re.M),
}
# possessive digits, one line: no backtracking over a flood of digits (quadratic before)
_PROGRESS = re.compile(r"^-++Time:[ \t]*+(\d++)s[ \t]*+;[ \t]*+Expanded Nodes:[ \t]*+(\d++)[^\n]*?Evaluated States:"
                       r"[ \t]*+(\d++)", re.M)
_EXC_LINE = re.compile(r"^(?:Exception in thread \"[^\"]*\"\s+)?((?:[a-z_$][\w$]*\.)+[A-Z][\w$]*(?:Exception|Error)\b.*)$",
                       re.M)
_FRAME = re.compile(r"^\s+at\s+([\w$.<>/]+)\(", re.M)
_SYNTAX = ("Some Syntax Error", "Grammar is violated", "Parsing failed")
_PARSE_FRAMES = ("parseDomain", "parseProblem", "FactoryConditions", "PDDLDomain.", "parseDomainProblem")


def _fraction(text: str) -> Fraction:
    """A time ENHSP printed, exactly; refused (ValueError) unless finite and below 1e300 (a
    printed ``1e999999999`` would otherwise become a billion-digit integer)."""
    try:
        d = Decimal(text)
        if not d.is_finite() or (d != 0 and d.adjusted() > 300) or len(text) > 64:
            raise ValueError(text)
        return Fraction(d)
    except (InvalidOperation, ValueError):
        raise ValueError(f"not a usable time: {text[:40]}") from None


def number(text: str) -> float | int:
    """A finite number printed by ENHSP (ValueError otherwise: ``1e400``, ``NaN``, 10^5 digits)."""
    if len(text) > 64:
        raise ValueError(f"number of {len(text)} characters")
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"not a finite number: {text}")
    return int(value) if value.is_integer() and abs(value) < 2**53 else value


def _find_stats(stdout: str) -> dict[str, float]:
    stats: dict[str, float] = {}
    for key, rx in _STATS.items():
        found = rx.findall(stdout)
        if found:
            try:
                stats[key] = number(found[-1])
            except ValueError:  # an absurd figure is no statistic
                continue
    progress = _PROGRESS.findall(stdout)
    if progress:
        for key, text in zip(("progress_s", "expanded", "evaluated"), progress[-1]):
            try:
                value = number(text)
            except ValueError:
                continue
            if key == "progress_s":
                stats[key] = value
            else:
                stats.setdefault(key, value)
    return stats


def _plan_section(stdout: str) -> list[str] | None:
    """The lines between ``Found Plan:`` and ``Plan-Length:`` (None when there is no plan)."""
    lines = stdout.splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip() == "Found Plan:")
    except StopIteration:
        return None
    from ..limits import PLAN_STEPS

    body: list[str] = []
    for ln in lines[start + 1:]:
        if ln.startswith("Plan-Length:"):
            return body
        if ln.strip():
            body.append(ln.strip())
            if len(body) > 4 * PLAN_STEPS:  # actions, waits and events
                raise ValueError(f"the printed plan has more than {4 * PLAN_STEPS} lines")
    raise ValueError("the printed plan has no 'Plan-Length:' line after it (truncated output)")


def transition_names(domain_text: str) -> dict[str, str]:
    """``{name: 'action'|'process'|'event'}`` of a PDDL domain text (lower-cased names)."""
    text = re.sub(r";[^\n]*", "", domain_text)
    return {m.group(2).lower(): m.group(1).lower()
            for m in re.finditer(r"\(\s*:(action|process|event)\s+([^\s()]+)", text, re.I)}


def action_arities(domain_text: str) -> dict[str, int]:
    """``{action name: number of parameters}`` of a PDDL domain text (lower-cased names; an action
    without ``:parameters`` takes none)."""
    text = re.sub(r";[^\n]*", "", domain_text)
    out: dict[str, int] = {}
    for m in re.finditer(r"\(\s*:action\s+([^\s()]+)\s*(:parameters\s*\(([^()]*)\))?", text, re.I):
        out[m.group(1).lower()] = m.group(3).count("?") if m.group(2) else 0
    return out


def is_timed(domain_text: str) -> bool:
    """Whether the domain has time: processes, events, durative actions or ``#t``."""
    text = re.sub(r";[^\n]*", "", domain_text).lower()
    return any(k in text for k in (":process", ":event", ":durative-action", "#t"))


def _happenings(section: list[str], kinds: Mapping[str, str], timed: bool,
                arities: Mapping[str, int] | None = None) -> list[PrintedHappening]:
    """The printed plan's lines; ValueError for a line that is not one, a name that is not an
    action or event of the domain, or an action with another number of arguments than the
    domain's ``:parameters`` (``arities``)."""
    out: list[PrintedHappening] = []
    for raw in section:
        m = _WAIT.match(raw)
        if m:
            out.append(PrintedHappening(_fraction(m["t"]), "wait", until=_fraction(m["end"])))
            continue
        m = _HAPPEN.match(raw)
        if m is None:
            raise ValueError(f"not a plan line: '{_cut(raw)}'")
        words = m["body"].lower().split()
        if not words:
            raise ValueError(f"empty happening: '{_cut(raw)}'")
        kind = kinds.get(words[0], "action" if not kinds else "")
        if kind not in ("action", "event"):
            raise ValueError(f"{words[0]!r} is not an action or event of the domain: '{_cut(raw)}'")
        want = (arities or {}).get(words[0]) if kind == "action" else None
        if want is not None and len(words) - 1 != want:
            raise ValueError(f"action {_cut(words[0], 80)} takes {want} argument{'s' if want != 1 else ''} "
                             f"in the domain, the plan gives it {len(words) - 1}: '{_cut(raw)}'")
        out.append(PrintedHappening(_fraction(m["t"]), kind, words[0], tuple(words[1:])))
    if timed:
        for a, b in zip(out, out[1:]):
            if b.time < a.time:
                raise ValueError(f"plan times decrease: {float(a.time)} then {float(b.time)}")
    return out


def _plan_file_actions(text: str, kinds: Mapping[str, str]) -> list[tuple[str, tuple[str, ...]]]:
    acts = []
    for raw in text.splitlines():
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        m = _HAPPEN.match(line) or _BARE.match(line)
        if m is None:
            raise ValueError(f"plan file: not a plan line: {_cut(raw)!r}")
        words = m["body"].lower().split()
        if words and kinds.get(words[0], "action") == "action":
            acts.append((words[0], tuple(words[1:])))
    return acts


#: The ``-pt`` trajectory simulation runs after the search; when the search found no plan it
#: throws a NullPointerException here ("Plan under Validation/Simulation: null").  Not a crash.
_PT_FRAME = "validateRefactored"


def _exception(stdout: str, stderr: str) -> str | None:
    """The first Java exception (with its first frame) outside the ``-pt`` simulation, or None."""
    severe = False
    for text in (stderr, stdout):
        for m in _EXC_LINE.finditer(text):
            frame = _FRAME.search(text, m.end())
            if frame is not None and _PT_FRAME in frame.group(1):
                continue
            return _cut(m.group(1).strip()) + (f" (at {_cut(frame.group(1))})" if frame else "")
        severe = severe or "SEVERE:" in text
    if severe and _PT_FRAME not in stderr + stdout:
        return "SEVERE error logged by ENHSP"
    return None


def _tail(text: str, n: int = 3) -> str:
    """The last ``n`` non-empty lines, each cut to a short excerpt (a planner's 300 MB line must
    not reach the terminal or result.json)."""
    lines: list[str] = []
    end = len(text)
    while len(lines) < n and end > 0:  # from the end, without splitting the whole text
        start = text.rfind("\n", 0, end) + 1
        line = text[start:end].strip() if end - start <= 4 * _LINE_EXCERPT else text[start:start + _LINE_EXCERPT]
        if line:
            lines.append(_cut(line.strip()))
        end = start - 1
    return " | ".join(reversed(lines))


_LINE_EXCERPT = 300


def _cut(line: str, limit: int = _LINE_EXCERPT) -> str:
    """An excerpt of planner output for a message: at most ``limit`` characters, control
    characters and terminal escapes written as escapes (:func:`tmpgen.text.printable`)."""
    from ..text import printable

    return printable(line, limit) + (f" ({len(line)} characters)" if len(line) > limit else "")


def interpret(stdout: str, stderr: str = "", retval: int | None = 0, *, timed_out: bool = False,
              plan_file: str | None = None, domain_text: str | None = None,
              timeout: float | None = None) -> Interpretation:
    """Map ENHSP's output to a :class:`Interpretation` (never trusting the exit code alone).

    Rules, first match wins: tmpgen's timeout -> TIMEOUT; ``OutOfMemoryError`` -> MEMORY; death by
    a signal tmpgen did not send -> KILLED; a syntax error, or an exception raised while parsing
    -> GRAMMAR; any other Java exception or a non-zero exit -> CRASH; "Problem Solved" with a
    readable plan -> SOLVED (a truncated or unreadable plan, or a plan file that disagrees with the
    printed plan -> BAD_OUTPUT); "Unsolvable Problem" or AIBR's unsolvability proof with nothing
    else wrong -> UNSOLVABLE; anything else -> BAD_OUTPUT.  ``domain_text`` tells actions from
    events (``-pe``) and whether the plan is timed.
    """
    stats = _find_stats(stdout)
    both = stdout + "\n" + stderr
    kinds = transition_names(domain_text) if domain_text else {}
    timed = is_timed(domain_text) if domain_text else True
    if timed_out:
        limit = f" of {timeout:.3g} s" if timeout is not None else ""
        return Interpretation(Status.TIMEOUT, f"ENHSP was stopped by the timeout{limit} "
                              f"({int(stats.get('expanded', 0))} nodes expanded so far)", (), stats, timed)
    if "OutOfMemoryError" in both:
        return Interpretation(Status.MEMORY, "ENHSP ran out of memory (java.lang.OutOfMemoryError"
                              f"{', ' + str(int(stats['expanded'])) + ' nodes expanded' if 'expanded' in stats else ''})",
                              (), stats, timed)
    if retval is not None and retval < 0:
        name = signal.Signals(-retval).name if -retval in {s.value for s in signal.Signals} else str(-retval)
        return Interpretation(Status.KILLED, f"ENHSP was killed by {name} (not by tmpgen's timeout)", (), stats, timed)
    exc = _exception(stdout, stderr)
    frames = [f for f in _FRAME.findall(both) if _PT_FRAME not in f]
    syntax = next((s for s in _SYNTAX if s in both), None)
    if syntax is not None:
        return Interpretation(Status.GRAMMAR, f"ENHSP rejected the PDDL: {_tail(both)}", (), stats, timed)
    if exc is not None:
        if any(p in f for f in frames for p in _PARSE_FRAMES) or "FileNotFoundException" in exc:
            return Interpretation(Status.GRAMMAR, f"ENHSP rejected the input: {exc}", (), stats, timed)
        where = "in plan extraction" if any("extractPlan" in f for f in frames) else ""
        return Interpretation(Status.CRASH, f"ENHSP crashed{' ' + where if where else ''}: {exc} "
                              f"(exit code {retval}; ENHSP's 'unsolvable' after a crash is ignored)", (), stats, timed)
    if retval == 255 and "Problem parsed" not in stdout:
        return Interpretation(Status.GRAMMAR, f"ENHSP rejected the input (exit code 255): {_tail(both)}", (), stats,
                              timed)
    if retval not in (0, None):
        return Interpretation(Status.CRASH, f"ENHSP exited with code {retval}: {_tail(both)}", (), stats, timed)
    if "Problem Solved" in stdout or "Found Plan:" in stdout:
        try:
            section = _plan_section(stdout)
            if section is None:
                raise ValueError("'Problem Solved' without a 'Found Plan:' section")
            happenings = _happenings(section, kinds, timed, action_arities(domain_text) if domain_text else None)
            if plan_file is not None:
                printed = [(h.name, h.args) for h in happenings if h.kind == "action"]
                if _plan_file_actions(plan_file, kinds) != printed:
                    raise ValueError("the plan file and the printed plan differ")
        except ValueError as exc2:
            return Interpretation(Status.BAD_OUTPUT, f"cannot read ENHSP's plan: {exc2}", (), stats, timed)
        return Interpretation(Status.SOLVED, "plan found", tuple(happenings), stats, timed)
    if any(m in stdout for m in ("Unsolvable Problem", "Problem Detected as Unsolvable", "Problem unsolvable")):
        how = ""
        if AIBR_CLAIM in stdout:
            how = " by AIBR during preprocessing (its interval relaxation has no plan; -dap skips it)"
        elif "Problem unsolvable" in stdout and stats.get("h_init", 0) > 1e38:
            how = " (the heuristic is infinite in the initial state)"
        return Interpretation(Status.UNSOLVABLE, f"ENHSP proved the problem unsolvable{how}", (), stats, timed)
    return Interpretation(Status.BAD_OUTPUT, f"unrecognised ENHSP output (exit code {retval}): "
                          f"{_tail(both) or 'no output'}", (), stats, timed)


_NPT_VALUE = re.compile(rf"\(([^()=]+)\)=({_NUM})")


def final_state(trajectory: str, *, all_fluents: bool = False) -> dict[str, float]:
    """The numeric fluents of the last state of ENHSP's ``-pt`` trajectory (``.npt``) text:
    the fluents without arguments (``tr``, ``s11``, ``time``...), or all with ``all_fluents``.

    ENHSP computes in float32 (e.g. 0.03 prints as 0.029999999329447746).
    """
    state: dict[str, float] = {}
    for line in trajectory.splitlines():
        values = _NPT_VALUE.findall(line)
        if values:
            state = {k.strip().lower(): float(v) for k, v in values if (all_fluents or " " not in k.strip())}
    return state


def lifted(interp: Interpretation, task: Lift) -> Interpretation:
    """``interp`` with the ground task's actions mapped back to lifted steps
    (:meth:`tmpgen.compiler.grounding.GroundTask.lift`); bookkeeping actions (``belief_apply``) dropped."""
    out = []
    for h in interp.happenings:
        if h.kind == "action":
            step = task.lift(h.name, h.args)
            if step is None:
                continue
            h = replace(h, name=step[0], args=step[1])
        out.append(h)
    return replace(interp, happenings=tuple(out))
