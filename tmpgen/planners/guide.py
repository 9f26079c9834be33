"""Sound search guidance for ENHSP on the ground numeric task: per-edge finish bounds as linear
preconditions, and a cost bound as a linear goal.

ENHSP's numeric heuristics cannot see through the belief (``belief_apply`` is a rational map of
the covariance fluents), so on an eta-binding task WAStar+hadd expands every path whose distance
stays below the optimum (the detour hall at m = 40: 111 000 nodes, 57 s), and greedy search
returns whatever detour it meets first.  This module gives the search what the monotone EKF maps
prove, in a form ENHSP reads: conditions on ``total-dist`` only (a fluent that ``goto`` increases
by a constant, which hadd and the grounder handle cheaply).

**Per-edge finish bounds.**  For every edge ``e = (u, v)`` let ``L_u`` be the forward lower bound
of :func:`tmpgen.planners.exact.bounds.forward_lower_bounds` (every covariance any walk brings to
``u`` is ``>= L_u`` in the Loewner order) and ``S_e = map_e(L_u)``; by monotonicity every
covariance after ``e`` is ``>= S_e``.  :class:`~tmpgen.planners.exact.bounds.FinishBounds` gives,
monotone in the covariance,

* ``rest_e = need(v, S_e)``: a lower bound of the length of every finish from ``v`` whose goal
  trace is below eta, from *any* covariance after ``e`` (``inf``: no finish is: the edge is dead);
* ``lbt_e = lb_trace(v, S_e)``: a lower bound of the goal trace of every finish after ``e``.

``rest_e`` is also at least ``H[v]`` of :class:`tmpgen.planners.exact.safe.BlindSafe`, the least
length of a finish from ``v`` that meets the chance rows whatever the belief (every plan of a task
with the chance constraint meets them: they are the gotos' preconditions), and so are the node
bounds ``obs`` and ``blind`` below.  On a task where the chance constraint, not eta, forces the
detour this is what cuts the short, blind lane (its rows fail for every belief the lane's own
noise can leave, tests/data/ring_hall.yaml).

So every plan that takes ``e`` with ``total-dist = d`` before it has distance ``>= d + len_e +
rest_e`` and cost ``J = dist + w tr >= d + len_e + rest_e + w lbt_e`` (both bounds hold for every
finish, so their sum bounds the least sum).  Hence, soundly (no plan of the original task is lost):

* a dead edge (``rest_e = inf``) is left out of the task;
* under a cost bound ``J < J_b`` (:func:`guided_task`'s ``j_bound``), the ground ``goto`` of ``e``
  gets the precondition ``total-dist <= J_b - len_e - rest_e - w lbt_e`` (plus :data:`SLACK`), and
  is left out where that bound is below the shortest distance from the start to its source (no
  plan has less ``total-dist`` there); the goal gets ``total-dist + w tr < J_b``, linear in the
  fluents (ENHSP accepts linear goal conditions; it crashes on a ``:metric`` that reads them).

**Per-node covariance conditions.**  ``need(u, Sigma)`` itself is ``min(obs_u, min{w_k :
tau_u(Sigma) + q_k < eta})`` (``obs_u``: the least length of a finish through an observing edge;
``(w_k, q_k)``: the front of observation-free finishes, where the goal trace is exactly
``tau_u(Sigma) + q`` with ``tau_u`` *linear* in the six covariance fluents).  So a state at ``u``
with covariance ``Sigma`` and ``total-dist = d`` can still finish with cost below ``J_b`` only if

    d + obs_u + w lbt_u < J_b    or    ( tau_u(Sigma) < eta - qmin_u  and  d + wmin_u + w lbt_u < J_b ),

a relaxation of the union over the front (``qmin_u``, ``wmin_u = need(u, 0)``: its least entries;
``lbt_u = lb_trace(u, L_u)``).  Without ``J_b`` the first disjunct is ``obs_u < inf``.  PDDL here has
no ``or``, so each ``goto`` from ``u`` comes in (at most) two copies with the same effects: one with
the first disjunct as its precondition, one (``..__blind``) with the second; both lift back to the
same step.  The covariance condition sits in one action, ``check_blind``: every ``goto`` into ``v`` stages
``tau_v``'s six coefficients and ``tau_max_v`` in fluents (``xtau11 .. xtau33``, ``xtaumax``; -1
where ``v`` has no observation-free finish; the start's are initial values), ``check_blind``
needs ``sum xtau_c s_c < xtaumax`` and adds ``(viable)``, the ``__blind`` copies need
``(viable)``, which every ``goto`` deletes.  ENHSP's grounder spends 50-200 ms per occurrence of
a covariance condition (1 772 per-edge copies at m = 200: 126 s; one check action per node:
41 s); here there is one.  Sound: between the check and the ``goto`` only ``check_blind`` can run
(``belief_apply`` needs ``(pending)``), so the covariance the check saw is the one the ``goto``
leaves from, and the staged numbers are the current node's.  On the detour hall this is the condition that kills the short lane: a state there whose
covariance cannot end below eta without a landmark, and that cannot afford the detour, is dead.

**A tour's per-visited-set caps** (issue 27, a tour ending at g under a cost bound).  The bounds
above know only the finish at g; they do not depend on which visits are made, so on a tour the
cost bound cut nothing useful (office_tour, 4 visits at m = 60: gbfs+hadd expanded 82 600 nodes in
48 s under ``J < 1.01 J*`` without a plan).  For each waypoint ``v`` and set ``S`` of visits not yet
made, ``T(v, S)`` (:class:`tmpgen.planners.exact.tour.TourRest`, the exact tour search's own A*
estimate) is the least distance of a walk from ``v`` through every visit of ``S`` to g on the
roadmap's shortest paths; every completion of a tour standing at ``v`` with ``S`` still to make is
such a walk, so it drives at least ``T(v, S)`` more (``T`` counts a visit at ``v`` itself as made:
the visit action costs no distance).  With ``xvis_k`` (:data:`TOUR_PREFIX`; 0 at the start, each
``visit_<name>`` assigns its own 1) a plan whose ``goto`` along ``e = (u, v)`` leaves
``total-dist = d`` (after the edge) costs ``J >= d + T(v, S) + w lbt_e`` whenever every visit of
``S`` is still to make, so under ``J < J_b`` it needs, for every non-empty ``S``,

    d + T(v, S) <= (J_b - w lbt_e + slack) + BIG * sum_{k in S} xvis_k

(vacuous once a visit of ``S`` is made: ``BIG`` exceeds the left side minus the cap in every
reachable state, :func:`_tour_check`).  The conditions are linear; ENHSP's grounder is slow on
many numeric conditions (15 per ground goto at 4 visits: grounding 15.5 s), so, as for
``check_blind``, they sit in one action, :data:`TOUR_CHECK`: every capped ``goto`` deletes
``(tour_ok)`` and stages ``xtcap = J_b - w lbt_e + slack`` and ``xtset_S = min(T(v, S), J_b + 1)``
(an infinite ``T`` staged as ``J_b + 1``, still a lower bound, above every cap); ``check_tour``
needs the conditions over the staged fluents and adds ``(tour_ok)``, which every ``goto`` needs
(true at the start: the start itself is not checked, looser, sound).  Between a goto and the
check only ``belief_apply``, ``check_blind`` and visit actions can run; none lowers a flag or
changes ``total-dist``, so the check sees the goto's own numbers (a visit in between only loosens
it).  No tour of cost below ``J_b`` is lost (tests/test_tours.py replays the exact optimum through
these effects and conditions; ``T`` equals a brute-force product-graph walk there).  Without a
cost bound nothing is added (the caps need one).

Round-off: every bound of :mod:`~tmpgen.planners.exact.bounds` is already lowered by its relative
margin; :data:`SLACK` loosens each distance cap once more against ENHSP's double arithmetic (a
looser precondition keeps every plan; only the goal's ``< J_b`` decides which plans count).

Only the covariance belief is guided (the bounds are about covariance maps; trace mode's scalar map
is an approximation with its own numbers) and only the numeric flavour (the ground task).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..compiler.encoding import (
    COV_FLUENTS, Add, Assign, Atom, Cmp, Del, Model, Not, Num, Ref, Signature, Transition, add, mul, total, trace_expr,
)
from ..errors import PlannerError
from ..compiler.grounding import GOTO_PREFIX, GroundTask, ground_schemas
from ..plan import visit_action

__all__ = ["EdgeGuide", "Guide", "compute_guide", "guided_task", "guided_schemas", "path_cost", "CHECK", "BLIND_SUFFIX", "SLACK", "guidable"]

#: Suffix of the second copy of a ground ``goto`` (the observation-free finish's condition).
BLIND_SUFFIX = "__blind"
#: The one action that checks the current node's observation-free condition (staged by the goto
#: that arrived there in :data:`TAU_FLUENTS` and :data:`TAU_MAX`).
CHECK = "check_blind"
TAU_FLUENTS = tuple(f"xtau{n[1:]}" for n in ("s11", "s12", "s13", "s22", "s23", "s33"))
TAU_MAX = "xtaumax"
_VIABLE = Atom("viable")
_PENDING = Atom("pending")
_OBSERVED = Atom("observed")
#: Suffix of a ground ``goto`` copy for plans that have taken an observing edge (``(observed)``).
OBSERVED_SUFFIX = "__obs"
#: Absolute + relative loosening of every distance cap [m] (ENHSP's double arithmetic).
SLACK = 1e-6
#: A tour's per-visit flags as numbers (0 before, 1 once the visit action ran), ``xvis0 ..``, in
#: the model's visit order: the per-visited-set caps read them linearly (module docstring).
TOUR_PREFIX = "xvis"
#: The one action that checks a tour's per-visited-set caps at the node a goto reached, and the
#: fluents the goto stages for it (module docstring).
TOUR_CHECK = "check_tour"
TOUR_CAP = "xtcap"
TOUR_SET = "xtset"
_TOUR_OK = Atom("tour_ok")


@dataclass(frozen=True)
class EdgeGuide:
    """The finish bounds of one edge (module docstring): ``rest`` [m] (``inf``: dead) and
    ``trace_lb``."""

    source: str
    target: str
    length: float
    rest: float
    trace_lb: float
    before: float = 0.0  #: the shortest distance from the start to ``source``: no plan has less there
    #: a telescoping (blind) edge: while no observing edge was taken (``(observed)`` false) a plan
    #: is blind since the start and every finish after this edge is at least ``blind_rest`` long
    tele: bool = False
    blind_rest: float = 0.0
    #: the least distance at which a plan that observed can be at ``source``
    before_obs: float = 0.0
    #: can a plan blind since the start take this edge (its rows pass for the start's belief
    #: carried blind to ``source`` with the least noise, :meth:`BlindSafe.prefixes`)?
    blind_ok: bool = True

    def cap(self, j_bound: float, trace_weight: float) -> float:
        """The largest ``total-dist`` before this edge of a plan with cost below ``j_bound``."""
        return j_bound - self.length - self.rest - trace_weight * self.trace_lb


@dataclass(frozen=True)
class NodeGuide:
    """The finish bounds of one node ``u`` (module docstring): ``obs`` (``inf``: no observing
    finish), ``blind`` the least length of an observation-free finish (``inf``: none), ``tau`` the
    coefficients of ``tau_u`` on ``(s11, s12, s13, s22, s23, s33)`` (None: ``u`` has no
    observation-free finish), ``tau_max`` the bound ``tau_u(Sigma) < tau_max`` of such a finish
    meeting eta, ``trace_lb`` a lower bound of every finish's goal trace."""

    name: str
    obs: float
    blind: float
    tau: tuple[float, ...] | None
    tau_max: float
    trace_lb: float


@dataclass(frozen=True)
class Guide:
    """Per-edge bounds of a compiled task and what they imply.

    ``edges`` maps ``(source, target)`` waypoint names to :class:`EdgeGuide`; ``trace_weight`` is
    the cost's ``w``; ``start_trace`` a lower bound of every plan's goal trace; ``problem`` the
    :class:`~tmpgen.planners.exact.ExactProblem` of the same numbers (:func:`path_cost`
    evaluates plans on it); ``seconds`` the time to compute it."""

    edges: Mapping[tuple[str, str], EdgeGuide]
    nodes: Mapping[str, NodeGuide]
    trace_weight: float
    start_trace: float
    seconds: float
    problem: Any = field(repr=False, compare=False)
    start_distance: float = 0.0  #: a lower bound of every plan's distance (the safe-finish bound at the start)
    #: per waypoint the least length of a safe prefix from the start that observed nothing yet
    prefix_blind: Mapping[str, float] = field(default_factory=dict)
    #: a tour ending at g (issue 27): its visits' waypoint names, in the model's order (bit k of a
    #: visit set is ``visits[k]``), and per waypoint ``v`` and per set ``S`` of visits *not yet
    #: made* (a bit mask) the least distance of a walk from ``v`` through every visit in ``S`` to g
    #: (:class:`tmpgen.planners.exact.tour.TourRest`; :data:`TOUR_FLUENTS`' caps, module docstring)
    visits: tuple[str, ...] = ()
    tour: Mapping[str, tuple[float, ...]] = field(default_factory=dict)

    @property
    def tour_distance(self) -> float:
        """A lower bound of every tour's distance: the walk from the start through every visit to
        g on shortest paths (0 without visits)."""
        if not self.visits:
            return 0.0
        return self.tour[self.problem.node_names[self.problem.start]][-1]

    @property
    def dead(self) -> tuple[tuple[str, str], ...]:
        """Edges no plan meeting eta can take, sorted."""
        return tuple(sorted(k for k, g in self.edges.items() if not math.isfinite(g.rest)))


def guidable(model: Model | None) -> bool:
    """Does :func:`guided_task` apply (numeric flavour, covariance belief; a tour only when it ends
    at the goal, issue 27)?  The guide's bounds are about finishing at g below eta: every tour
    that ends at g finishes so (its visit actions change no number the bounds read), so its
    pruning keeps every tour; a tour ending elsewhere would be cut by them."""
    return (model is not None and model.options.flavour == "numeric" and model.options.belief == "covariance"
            and (not model.is_tour or model.end == model.goal))


def compute_guide(compiled: Any, *, eta: float | None = ...,  # type: ignore[assignment]
                  trace_weight: float | None = None) -> Guide:
    """The :class:`Guide` of a numeric, covariance-mode ``Compiled`` task, from the very numbers
    its PDDL holds (:func:`tmpgen.planners.exact.tables_from_model`).  ``eta``: override
    the task's eta (None: no eta; default: the task's); ``trace_weight``: override ``w``."""
    from dataclasses import replace

    from .exact import compiled_problem
    from .exact.bounds import MARGIN, FinishBounds
    from .exact.safe import BlindSafe
    from ..graph import arc_distances

    model = compiled.model
    if not guidable(model):
        raise PlannerError("guide: needs a numeric-flavour task in covariance mode")
    t0 = time.perf_counter()
    w = float(model.options.trace_weight if trace_weight is None else trace_weight)
    problem = replace(compiled_problem(compiled), trace_weight=w)
    if eta is not ...:
        problem = replace(problem, eta=eta)
    n = len(problem.node_names)
    arcs = [(t.source, t.target, t.length) for t in problem.transitions]
    found = arc_distances(arcs, [(problem.goal, 0.0)], to_seeds=True)
    to_goal = [float(found.get(v, math.inf)) for v in range(n)]  # shortest distance to g
    found = arc_distances(arcs, [(problem.start, 0.0)])
    from_start = [float(found.get(v, math.inf)) for v in range(n)]  # shortest distance from s
    fb = FinishBounds(n, problem.start, problem.goal, problem.sigma0, problem.transitions, problem.trace,
                      problem.eta)
    # the safe-finish bound (tmpgen.planners.exact.safe): every finish of the task meets the chance
    # rows, and H[v] bounds the length of every safe finish from v whatever the belief
    safe = BlindSafe(n, problem.start, problem.goal, problem.sigma0, problem.transitions)
    to_goal = [max(d, float(safe.H[v])) if safe.enabled else d for v, d in enumerate(to_goal)]
    index = {id(t): i for i, t in enumerate(problem.transitions)}
    # the least distance of a plan that has taken an observing (non-telescoping) edge, at each node
    exits = [(t.target, from_start[t.source] + t.length) for i, t in enumerate(problem.transitions)
             if not (safe.enabled and safe.tele[i]) and math.isfinite(from_start[t.source])]
    found = arc_distances(arcs, exits) if exits else {}
    observed_at = [float(found.get(v, math.inf)) for v in range(n)]
    # the least length of a safe prefix to each node, blind since the start or not (sound: BlindSafe.prefixes)
    pre_blind, pre_obs, pre_ok = safe.prefixes()
    names = problem.node_names
    out: dict[tuple[str, str], EdgeGuide] = {}
    for t in problem.transitions:
        if fb.enabled:
            S = t.apply(fb.lower[t.source])
            rest, lbt = fb.need(t.target, S, "length"), fb.lb_trace(t.target, S)
        else:  # a trace that is not linear: no trace bound
            rest, lbt = 0.0, 0.0
        rest = max(rest, to_goal[t.target])  # any finish is at least the shortest way to g
        key = (names[t.source], names[t.target])
        i = index[id(t)]
        tele = bool(safe.enabled and safe.tele[i])
        u = t.source
        out[key] = EdgeGuide(key[0], key[1], float(t.length), float(rest), float(lbt),
                             max(from_start[u], min(float(pre_blind[u]), float(pre_obs[u]))),
                             tele=tele, blind_rest=max(float(rest), float(safe.from_start[t.target])) if tele else float(rest),
                             before_obs=max(observed_at[u], float(pre_obs[u])),
                             blind_ok=bool(pre_ok[i]))
    nodes: dict[str, NodeGuide] = {}
    eta_now = problem.eta
    for v, name in enumerate(names):
        if not fb.enabled or eta_now is None:
            nodes[name] = NodeGuide(name, 0.0, 0.0, None, math.inf, 0.0)
            continue
        lbt = fb.lb_trace(v, fb.lower[v])
        huge = np.eye(3) * 1e300  # tau = inf: only the observing finishes remain
        obs = max(float(fb.need(v, huge, "length")), to_goal[v])
        if fb.tele[v] and np.any(fb.M[v]):
            M = fb.M[v]
            coef = (M[0, 0], 2 * M[0, 1], 2 * M[0, 2], M[1, 1], 2 * M[1, 2], M[2, 2])
            blind = max(float(fb.need(v, np.zeros((3, 3)), "length")), to_goal[v])  # <= every front entry's
            # need()'s own test: tau (1 - MARGIN) + q < eta (1 + MARGIN), at the least q
            tau_max = (eta_now * (1.0 + MARGIN) - float(fb.qmin[v])) / (1.0 - MARGIN)
            nodes[name] = NodeGuide(name, obs, blind, tuple(float(x) for x in coef), tau_max, float(lbt))
        else:  # tau identically 0 or no observation-free finish: need() does not depend on Sigma
            nodes[name] = NodeGuide(name, float(fb.need(v, fb.lower[v], "length")), math.inf, None, math.inf,
                                    float(lbt))
    start_trace = fb.start_bound(problem.start, problem.sigma0) if fb.enabled else 0.0
    visits, tour = _tour_table(problem, model)
    return Guide(edges=out, nodes=nodes, trace_weight=w, start_trace=float(start_trace), seconds=time.perf_counter() - t0,
                 problem=problem, start_distance=float(safe.H[problem.start]) if safe.enabled else 0.0,
                 prefix_blind={name: max(from_start[v], float(pre_blind[v])) for v, name in enumerate(names)},
                 visits=visits, tour=tour)


def _tour_table(problem: Any, model: Model) -> tuple[tuple[str, ...], dict[str, tuple[float, ...]]]:
    """:attr:`Guide.visits` and :attr:`Guide.tour` of a tour ending at g (nothing otherwise):
    ``tour[v][S] = TourRest.h(v, full ^ S)``, the distance still to drive from ``v`` with the
    visits in ``S`` not made (index ``S`` a bit mask over ``visits``)."""
    from .exact.tour import TourRest, tour_of

    if not model.is_tour or model.end != model.goal:
        return (), {}
    rest = TourRest(tour_of(problem, model))
    full = rest.full
    names = problem.node_names
    table = {name: tuple(float(rest.h(v, full ^ s)[0]) for s in range(full + 1)) for v, name in enumerate(names)}
    return tuple(w for w, _ in model.visits), table


def guided_task(model: Model, guide: Guide, *, j_bound: float | None = None,
                blind: bool = True, grid: float = 0.0) -> tuple[GroundTask, int]:
    """:func:`guided_schemas` rendered by the compiler's templates: the ground task and the number
    of roadmap edges it keeps."""
    from ..compiler.render import render

    gds, gps, back, kept = guided_schemas(model, guide, j_bound=j_bound, blind=blind, grid=grid)
    domain, problem = render(gds, gps, model, form="ground (ENHSP), guided")
    return GroundTask(domain, problem, back), kept


def guided_schemas(model: Model, guide: Guide, *, j_bound: float | None = None,
                   blind: bool = True, grid: float = 0.0) -> tuple[Any, Any, dict[str, Any], int]:
    """ENHSP's ground task (:func:`tmpgen.compiler.grounding.ground_schemas`) with the guide's sound
    pruning, and with ``j_bound`` the goal ``total-dist + w tr < j_bound`` and its per-edge caps
    (module docstring); the guide must be computed for the model's eta.  Returns the domain and
    problem schemas, the map back (ground action name -> lifted step) and the number of roadmap
    edges kept."""
    gds, gps, back = ground_schemas(model)
    w = guide.trace_weight
    bound = None if j_bound is None or not math.isfinite(j_bound) else float(j_bound)
    actions = []
    kept = 0
    taken = set(back)
    # the (observed) split needs a bound (the caps are what it sharpens) and blind edges
    split = bound is not None and any(g.tele and (g.blind_rest > g.rest or not g.blind_ok) for g in guide.edges.values())
    prefix_blind = guide.prefix_blind
    flags = _tour_flags(guide) if bound is not None else {}
    for t in gds.transitions:
        step = back.get(t.name.lower())
        if step is not None and step[0] in flags:  # a tour's visit action: its flag to 1
            t = type(t)(t.kind, t.name, t.params, t.conds,
                        (*t.effects, Assign(Ref(flags[step[0]]), Num(1.0), "assign")))
        if step is None or not t.name.startswith(GOTO_PREFIX):
            actions.append(t)
            continue
        source, target = step[1]
        g, u = guide.edges.get((source, target)), guide.nodes.get(source)
        if g is None or u is None:
            raise PlannerError(f"guide: no bounds for edge {source} -> {target} (a guide of another task?)")
        if not math.isfinite(g.rest):
            continue
        slack = 0.0 if bound is None else SLACK * (1.0 + abs(bound))
        edge_cap = math.inf if bound is None else g.cap(bound, w) + slack
        # without the observation-free copies, their finishes count in the one copy's bound
        obs = u.obs if blind else min(u.obs, u.blind)
        copies: list[tuple[str, float, tuple[Any, ...]]] = []
        if math.isfinite(obs):
            copies.append((t.name, min(edge_cap, math.inf if bound is None else bound - obs - w * u.trace_lb + slack),
                           ()))
        if blind and _checkable(u) and not (bound is None and math.isfinite(obs)):  # no bound: copy 1 is free
            name = f"{t.name}{BLIND_SUFFIX}"
            if name.lower() in taken:
                raise PlannerError(f"guide: ground action name {name!r} is not unique")
            cap = min(edge_cap, math.inf if bound is None else bound - u.blind - w * u.trace_lb + slack)
            copies.append((name, cap, (_VIABLE,)))
        copies4: list[tuple[str, float, tuple[Any, ...], float]]
        if split and g.tele:  # blind since the start (not observed) or not: each copy in two
            assert bound is not None  # split needs one
            blind_cap = g.length + g.blind_rest + w * g.trace_lb
            twins = []
            for name, cap, extra in copies:
                if g.blind_ok:  # blind since the start: the start's belief carried here
                    twins.append((name, min(cap, bound - blind_cap + slack), (*extra, Not(_OBSERVED)),
                                  max(g.before, prefix_blind[source])))
                obs_name = f"{name}{OBSERVED_SUFFIX}"
                if obs_name.lower() in taken:
                    raise PlannerError(f"guide: ground action name {obs_name!r} is not unique")
                twins.append((obs_name, cap, (*extra, _OBSERVED), g.before_obs))
            copies4 = twins
        else:
            copies4 = [(name, cap, extra, g.before) for name, cap, extra in copies]
        copies = [(name, cap, extra) for name, cap, extra, before in copies4 if cap >= before]
        tour_stage = _tour_stage(guide, g, bound, slack) if flags and copies and bound is not None else ()
        for name, cap, extra in copies:
            if name != t.name:
                taken.add(name.lower())
                back[name.lower()] = step
            dist = (_dist_at_most(_round_up(cap, grid)),) if math.isfinite(cap) else ()
            # the check was about this node; stage the next node's condition for the one check action
            effects = (*t.effects, Del(_VIABLE), *_stage_tau(guide.nodes[target])) if blind else t.effects
            if split and not g.tele:  # an observing edge: the plan is no longer blind since the start
                effects = (*effects, Add(_OBSERVED))
            if flags:  # the tour's caps: checked at the node reached (TOUR_CHECK), before the next goto
                effects = (*effects, Del(_TOUR_OK), *tour_stage)
            actions.append(type(t)(t.kind, name, t.params, (*t.conds, *dist, *extra, *((_TOUR_OK,) if flags else ())),
                                   effects))
        kept += bool(copies)
    funcs = gds.functions
    init_values = gps.init_values
    if blind:
        if CHECK.lower() in taken:
            raise PlannerError(f"guide: ground action name {CHECK!r} is not unique")
        back[CHECK.lower()] = None
        tau = total([mul(Ref(f), Ref(n)) for f, (n, _, _) in zip(TAU_FLUENTS, COV_FLUENTS)])
        actions.append(Transition("action", CHECK, (), (Not(_PENDING), Cmp("<", tau, Ref(TAU_MAX))),
                                  (Add(_VIABLE),)))
        funcs = (*funcs, *(Signature(f) for f in (*TAU_FLUENTS, TAU_MAX)))
        start = guide.nodes[model.start]
        init_values = (*init_values, *((e.target, e.value.value) for e in _stage_tau(start)))  # type: ignore[union-attr]
    init_atoms = gps.init_atoms
    if flags:  # no visit made at the start; the start's own caps are not checked (looser: sound)
        assert bound is not None  # flags need one
        check, staged = _tour_check(guide, bound, grid)
        if check.name.lower() in taken:
            raise PlannerError(f"guide: ground action name {check.name!r} is not unique")
        back[check.name.lower()] = None
        actions.append(check)
        funcs = (*funcs, *(Signature(f) for f in (*flags.values(), *staged)))
        init_values = (*init_values, *((Ref(f), 0.0) for f in (*flags.values(), *staged)))
        init_atoms = (*init_atoms, _TOUR_OK)
    preds = gds.predicates + ((Signature(_VIABLE.pred),) if blind else ())  # every goto deletes it
    if flags:
        preds = preds + (Signature(_TOUR_OK.pred),)
    if split:
        preds = preds + (Signature(_OBSERVED.pred),)  # false at the start: the plan starts blind
    goal = list(gps.goal)
    if bound is not None:
        cost = Ref("total-dist") if w == 0 else add(Ref("total-dist"), mul(Num(w), trace_expr()))
        goal.append(Cmp("<", cost, Num(bound)))
    gds2 = type(gds)(gds.name, gds.requirements, gds.types, gds.constants, preds, tuple(funcs), tuple(actions))
    gps2 = type(gps)(gps.name, gps.domain, tuple(init_atoms), tuple(init_values), tuple(goal), gps.metric, gps.objects)
    return gds2, gps2, back, kept


def _tour_flags(guide: Guide) -> dict[str, str]:
    """The visit action's name -> its flag fluent (:data:`TOUR_PREFIX`); empty without a tour."""
    return {visit_action(w): f"{TOUR_PREFIX}{k}" for k, w in enumerate(guide.visits)}


def _tour_sets(guide: Guide) -> range:
    """The non-empty visit sets ``S`` (bit masks over :attr:`Guide.visits`)."""
    return range(1, 1 << len(guide.visits))


def _tour_stage(guide: Guide, g: EdgeGuide, bound: float, slack: float) -> tuple[Assign, ...]:
    """The effects of the ``goto`` along ``g`` that stage :data:`TOUR_CHECK`'s numbers (module
    docstring): ``xtcap = J_b - w lbt + slack`` and per set ``S`` ``xtS = min(T(v, S), J_b + 1)``
    (``v`` the edge's target; an infinite ``T`` staged as ``J_b + 1``: still a lower bound of
    every walk's, infinite, rest, and above every cap)."""
    row = guide.tour.get(g.target)
    if row is None:
        raise PlannerError(f"guide: no tour bounds for {g.target} (a guide of another task?)")
    top = bound + 1.0
    out = [Assign(Ref(f"{TOUR_CAP}"), Num(float(bound - guide.trace_weight * g.trace_lb + slack)), "assign")]
    out += [Assign(Ref(f"{TOUR_SET}{s}"), Num(float(min(row[s], top))), "assign") for s in _tour_sets(guide)]
    return tuple(out)


def _tour_check(guide: Guide, bound: float, grid: float) -> tuple[Transition, tuple[str, ...]]:
    """:data:`TOUR_CHECK` and the fluents the gotos stage for it: per set ``S`` the condition
    ``total-dist + xtS <= xtcap + BIG sum_{k in S} xvis_k`` (linear: ``BIG`` a number), adding
    ``(tour_ok)``.  ``BIG = 2 (J_b + 2) + grid`` exceeds ``total-dist + xtS - xtcap`` in every
    reachable state (``total-dist <= J_b + slack + grid`` after any capped goto, ``xtS <= J_b + 1``,
    ``xtcap >= -1`` on a kept edge), so a set with a visit made never cuts."""
    big = 2.0 * (abs(bound) + 2.0) + grid
    staged = (TOUR_CAP, *(f"{TOUR_SET}{s}" for s in _tour_sets(guide)))
    conds = []
    for s in _tour_sets(guide):
        ks = [k for k in range(len(guide.visits)) if s >> k & 1]
        flags = total([Ref(f"{TOUR_PREFIX}{k}") for k in ks])
        conds.append(Cmp("<=", add(Ref("total-dist"), Ref(f"{TOUR_SET}{s}")), add(Ref(TOUR_CAP), mul(Num(big), flags))))
    return Transition("action", TOUR_CHECK, (), tuple(conds), (Add(_TOUR_OK),)), staged


def _stage_tau(v: NodeGuide) -> tuple[Assign, ...]:
    """Effects that stage node ``v``'s observation-free condition ``tau_v(Sigma) < tau_max_v`` for
    :data:`CHECK` (``tau_max`` -1 where ``v`` has none: ``tau >= 0`` never passes it)."""
    coef = v.tau if _checkable(v) and v.tau is not None else (0.0,) * 6
    tmax = v.tau_max if _checkable(v) else -1.0
    return (*(Assign(Ref(f), Num(float(c)), "assign") for f, c in zip(TAU_FLUENTS, coef)),
            Assign(Ref(TAU_MAX), Num(float(tmax)), "assign"))


def _checkable(u: NodeGuide) -> bool:
    """Has ``u`` an observation-free finish that can meet eta from some covariance?"""
    return u.tau is not None and math.isfinite(u.blind) and u.tau_max > 0


def _round_up(x: float, grid: float) -> float:
    """``x`` rounded up to a multiple of ``grid`` (0: unchanged): a looser cap, still sound."""
    return x if grid <= 0 else math.ceil(x / grid) * grid


def _dist_at_most(cap: float) -> Cmp:
    return Cmp("<=", Ref("total-dist"), Num(float(cap)))


def _linear(coef: Sequence[float]) -> Any:
    """``sum coef_c * s_c`` over the six covariance fluents (zero terms left out)."""
    terms = [mul(Num(float(c)), Ref(n)) for c, (n, _, _) in zip(coef, COV_FLUENTS) if c != 0.0]
    return total(terms)


def path_cost(guide: Guide, path: Sequence[tuple[str, str]]) -> tuple[float, float]:
    """``(distance, goal trace)`` of a walk given as (source, target) waypoint names, on the
    guide's exact problem (:func:`walk_cost`)."""
    return walk_cost(guide.problem, path)


def walk_cost(p: Any, path: Sequence[tuple[str, str]]) -> tuple[float, float]:
    """``(distance, goal trace)`` of a walk given as (source, target) waypoint names, on the
    exact problem ``p`` (a :class:`~tmpgen.planners.exact.ExactProblem`: the compiled numbers, applied
    edge by edge from Sigma0)."""
    index = {name.lower(): i for i, name in enumerate(p.node_names)}
    by_key = {(t.source, t.target): t for t in p.transitions}
    sigma = np.asarray(p.sigma0, dtype=float)
    dist = 0.0
    for a, b in path:
        t = by_key.get((index.get(a.lower(), -1), index.get(b.lower(), -1)))
        if t is None:
            raise PlannerError(f"plan: edge {a} -> {b} is not an edge of the task")
        sigma = t.apply(sigma)
        dist += t.length
    return dist, float(p.trace(sigma))
