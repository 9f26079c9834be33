"""The replay's simulator: happenings, event cascades and processes, VAL's rules as errors.

* **Happenings.**  Plan steps with the same time form one happening; its actions are applied in
  plan order, each precondition checked on the state left by the previous one (VAL applies them
  simultaneously and checks mutual exclusion; tmpgen's plans never put two actions at one time).
  Before the actions at time ``t`` run, continuous change up to ``t`` and every event it
  triggers at ``t`` has happened (VAL: an event triggered exactly at an action's time fires
  first).  After the actions, triggered events cascade.
* **Events.**  A cascade round fires every event whose precondition holds, simultaneously: all
  effects read the pre-state.  VAL's rules are errors here too: an event must falsify its own
  precondition, no event fires twice at one time point, and no event precondition may hold in
  the initial state.  An event whose precondition becomes true only *after* an instant (a strict
  ``>`` reached by continuous change) fires at that instant, as in VAL.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from .expr import _CMP, Key, _conjuncts, _ev, _holds, _ir_str, _key_str, _pe3, _reads, _Undefined
from .flows import _flow
from .grounding import _GEffect, _GOp, _Model
from .results import Failure, Happening


def _apply(effects: Sequence[_GEffect], state: dict) -> tuple[dict, set]:
    """Apply effects simultaneously (all read ``state``); return the new state and keys changed.

    Deletes are applied before adds (PDDL's rule for a fluent both deleted and added).
    """
    new = dict(state)
    changed: set = set()
    adds: list[tuple[Key, Any]] = []
    for e in effects:
        if not _holds(e.cond, state):
            continue
        v = _ev(e.value, state)
        if e.kind == "assign":
            if v is True:
                adds.append((e.key, True))
                continue
            new[e.key] = v
        else:
            try:
                cur = new[e.key]
            except KeyError:
                raise _Undefined(e.key) from None
            new[e.key] = cur + v if e.kind == "increase" else cur - v
        changed.add(e.key)
    for k, v in adds:
        new[k] = v
        changed.add(k)
    return new, {k for k in changed if state.get(k) != new.get(k)}


class _Stop(Exception):
    def __init__(self, failure: Failure):
        super().__init__(str(failure))
        self.failure = failure


@dataclass
class _Sim:
    model: _Model
    h: float
    now: float = 0.0
    state: dict = field(default_factory=dict)
    active: frozenset = frozenset()  # indices into model.processes
    fired_now: set = field(default_factory=set)
    trajectory: list = field(default_factory=list)
    mode: str = "val"
    max_rounds: int = 1000
    action_cost: float = 0.0
    #: fluents the last discrete happening changed (an action, or the last round of its event
    #: cascade); ``None`` before the first one.  VAL starts a process on discrete change only when
    #: it reads one of them (``Events::triggerDiscreteProcesses``: "only consider the process if
    #: something has changed"), so an event at an action's instant hides the action's changes.
    last_changed: set | None = None

    def fail(self, kind: str, reason: str) -> None:
        raise _Stop(Failure(self.now, kind, reason))

    def set_time(self, t: float) -> None:
        if t != self.now:
            self.fired_now = set()
        self.now = t

    # -- events ------------------------------------------------------------------------------
    def check_initial_events(self) -> None:
        for e in self.model.events:
            if _holds(e.pre, self.state):
                self.fail("event", f"event {e.name}: preconditions may not hold in the initial state (VAL's rule)")

    def cascade(self, changed: Iterable[Key], first: Iterable[int] = ()) -> None:
        """Fire triggered events in simultaneous rounds until none is triggered.

        ``first`` are events already known to be triggered (by continuous change); ``changed``
        the fluents the triggering happening changed.  VAL's discrete triggering (``cascade ==
        "val"``) only considers events reading a fluent changed by the *triggering happening*
        (an action happening, or the first round of a continuously triggered one), never by a
        later round; ``"full"`` (ENHSP's behaviour) also follows the changes of every round.
        """
        events = self.model.events
        index = self.model.event_index
        forced = sorted(set(first))
        keys = set(changed)
        if not forced:
            self.last_changed = set(changed)
        for _ in range(self.max_rounds):
            cand = {j for k in keys for j in index.get(k, ())}
            fire = sorted(set(forced) | {i for i in cand if _holds(events[i].pre, self.state)})
            if not fire:
                return
            twice = [events[i].name for i in fire if i in self.fired_now]
            if twice:
                self.fail("event", f"event {twice[0]} triggered twice at the same time point")
            try:
                new, round_changed = _apply([eff for i in fire for eff in events[i].effects], self.state)
            except _Undefined as exc:
                self.fail("undefined", f"event {events[fire[0]].name}: effect reads undefined {exc}")
            self.state = new
            self.last_changed = set(round_changed)
            for i in fire:
                self.fired_now.add(i)
                self.trajectory.append(Happening(self.now, "event", events[i].name))
            still = [events[i].name for i in fire if _holds(events[i].pre, self.state)]
            if still:
                self.fail("event", f"event {still[0]} does not falsify its precondition, so it would trigger twice "
                                   "at this time point (VAL's rule: 'Attempt to trigger event ... twice')")
            if forced or self.mode == "full":
                keys = (keys | round_changed) if self.mode == "full" else set(round_changed)
            forced = []
        self.fail("cascade", f"event cascade does not terminate after {self.max_rounds} rounds")

    # -- processes ---------------------------------------------------------------------------
    def settle_processes(self, span: float) -> Any:
        """Active processes for the interval after ``now`` (point truth, then right-limit check).

        ``cascade == "val"``: a process that is not running starts on discrete change only if it
        reads a fluent the last happening changed (:attr:`last_changed`, VAL's rule), or when
        continuous change makes its precondition true."""
        procs = self.model.processes
        discrete = self.last_changed
        self.last_changed = set()

        def may_start(i: int, changing: frozenset = frozenset()) -> bool:
            if self.mode != "val" or discrete is None or i in self.active:
                return True
            return bool(procs[i].reads & (discrete | changing))

        active = frozenset(i for i, p in enumerate(procs) if _holds(p.pre, self.state) and may_start(i))
        flow = _flow(self.state, [procs[i] for i in sorted(active)], self.h)
        for _ in range(4):
            if flow is None or span <= 0:
                break
            right = frozenset(
                i for i, p in enumerate(procs)
                if (_holds(p.pre, self.state) if not (p.reads & flow.changing) else flow.right_status(p.pre, span))
                and may_start(i, flow.changing)
            )
            if right == active:
                break
            active = right
            flow = _flow(self.state, [procs[i] for i in sorted(active)], self.h)
        for i in sorted(active - self.active):
            self.trajectory.append(Happening(self.now, "process-start", procs[i].name))
        for i in sorted(self.active - active):
            self.trajectory.append(Happening(self.now, "process-stop", procs[i].name))
        self.active = active
        return flow

    # -- time --------------------------------------------------------------------------------
    def advance_to(self, t_end: float, stop: tuple | None = None) -> None:
        """Let continuous change run to ``t_end``, firing every event it triggers on the way.

        With ``stop`` (a condition, the goal), return at the first instant it holds instead.
        """
        model = self.model
        for _ in range(100000):
            if stop is not None and _holds(stop, self.state):
                return
            span = t_end - self.now
            try:
                flow = self.settle_processes(span)
            except _Undefined as exc:
                self.fail("undefined", f"process rate reads undefined {exc}")
            if span <= 0:
                return
            if flow is None:
                self.set_time(t_end)
                return
            watch_ev = [
                i for i, e in enumerate(model.events)
                if e.reads & flow.changing and _pe3(e.pre, self.state, flow.changing) is not False
            ]
            status = {i: flow.right_status(model.events[i].pre, span) for i in watch_ev}
            now_true = [i for i in watch_ev if status[i] and i not in self.fired_now]
            if now_true:  # true right after now: a strict comparison reached at this instant
                self.cascade((), first=now_true)
                continue
            procs = model.processes
            watch_pr = [i for i, p in enumerate(procs) if p.reads & flow.changing]
            conds = [(model.events[i].pre, status[i]) for i in watch_ev]
            conds += [(procs[i].pre, flow.right_status(procs[i].pre, span)) for i in watch_pr]
            if stop is not None:
                conds.append((stop, flow.right_status(stop, span)))
            hit = flow.first_change(conds, span)
            if hit is None:
                self.state = flow.state_at(span)
                self.set_time(t_end)
                return
            tau, at_point, changed = hit
            if tau > 0:
                self.state = flow.state_at(tau)
                self.set_time(self.now + tau if tau < span else t_end)
            if at_point:
                fire = [watch_ev[j] for j in changed if j < len(watch_ev) and not conds[j][1]]
                self.cascade((), first=[i for i in fire if i not in self.fired_now])
        self.fail("cascade", "continuous replay makes no progress (Zeno behaviour?)")

    # -- actions -----------------------------------------------------------------------------
    def apply_action(self, op: _GOp) -> set:
        try:
            _ev(op.pre, self.state)
        except _Undefined as exc:  # VAL: "Attempt to access undefined numeric expression!"
            self.fail("undefined", f"action {op.name}: precondition reads undefined {exc}")
        if not _holds(op.pre, self.state):
            self.fail("precondition", f"action {op.name}: precondition false: {_explain(op.pre, self.state)}")
        try:
            new, changed = _apply(op.effects, self.state)
        except _Undefined as exc:
            self.fail("undefined", f"action {op.name}: effect reads undefined {exc}")
        self.state = new
        self.trajectory.append(Happening(self.now, "action", op.name))
        return changed


def _explain(pre: tuple, state: dict) -> str:
    bad = []
    for c in _conjuncts(pre):
        try:
            ok = bool(_ev(c, state))
        except _Undefined as exc:
            bad.append(f"{_ir_str(c)} (undefined {exc})")
            continue
        if not ok:
            bad.append(_ir_str(c) + _values(c, state))
    return "; ".join(bad[:5]) + (" ..." if len(bad) > 5 else "")


def _values(ir: tuple, state: dict) -> str:
    keys = sorted(k for k in _reads(ir, set()) if not isinstance(state.get(k), bool) and k in state)
    if not keys or ir[0] not in _CMP:
        return ""
    return " [" + ", ".join(f"{_key_str(k)}={state[k]:.6g}" for k in keys) + "]"
