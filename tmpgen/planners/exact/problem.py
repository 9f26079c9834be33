"""The exact planner's problem and result: edge maps (:class:`EdgeTransition`), the task in node
indices (:class:`ExactProblem`), the answer (:class:`ExactResult`) and the search's limits.

No geometry and no unified-planning here; the search is :mod:`.astar`, the builders from a
scenario, a roadmap and belief tables are :mod:`.build`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ...attachments.edges import sym_vec
from ...errors import PlannerError
from ...plan import GOTO, Plan
from ..status import Status

if TYPE_CHECKING:
    from ...scenario.types import Battery

ACTION = GOTO  # the plan's moving action (tmpgen.plan.GOTO)

#: The engine's default schedule (:func:`search` with ``exact_labels``): the exact search within
#: ``EXACT_LABELS`` generated labels, then epsilon-dominance at ``EPSILON`` with its stated bound.
EPSILON = 1e-2
EXACT_LABELS = 1000

class SearchLimit(PlannerError):
    """The search hit its ``timeout`` (``kind == "time"``) or ``max_labels`` (``"labels"``) guard."""

    def __init__(self, message: str, kind: str):
        super().__init__(message)
        self.kind = kind


# --------------------------------------------------------------------------- edge maps


def _sym3(M: Any, what: str) -> np.ndarray:
    a = np.array(M, dtype=float)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise PlannerError(f"{what}: must be a finite 3x3 matrix, got shape {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class EdgeTransition:
    """One roadmap edge as the search sees it.

    ``source``/``target`` are node indices, ``length`` [m] is the distance added to the cost and
    ``duration`` [time units] the time it takes (``length / dFactor``).  The covariance map is
    linear-fractional: ``Sigma' = (A Sigma + B)(C Sigma + D)^-1`` (the Hamiltonian form of the
    edge's composed EKF steps); it is applied as ``X = N M^-1`` with ``N = A Sigma + B``,
    ``M = C Sigma + D``, i.e. ``X^T = solve(M^T, N^T)``, then symmetrised.

    ``chance`` (optional, (r, 6)): the collision chance constraint on the *entry* covariance,
    ``chance @ (s11, s12, s13, s22, s23, s33) <= 1`` row by row (the rows of
    ``tmpgen.attachments.chance.EdgeChance``, off-diagonal coefficients doubled, so each row is
    ``<G, Sigma> <= 1`` with ``G`` PSD: monotone, a smaller covariance never violates what a larger
    one meets, and dominance stays sound).  ``None``: no constraint.
    """

    source: int
    target: int
    length: float
    duration: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    chance: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.source == self.target:
            raise PlannerError(f"edge {self.source}->{self.target}: a self-loop is not an edge")
        if not (math.isfinite(self.length) and self.length > 0):
            raise PlannerError(f"edge {self.source}->{self.target}: length must be > 0, got {self.length}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise PlannerError(f"edge {self.source}->{self.target}: duration must be > 0, got {self.duration}")
        for name in "ABCD":
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != (3, 3) or not math.isfinite(float(a.sum())):  # a non-finite entry makes the sum so
                raise PlannerError(f"edge {self.source}->{self.target}: {name}: must be a finite 3x3 matrix, "
                                   f"got shape {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.chance is not None:
            c = np.array(self.chance, dtype=float).reshape(-1, 6)
            if not np.all(np.isfinite(c)):
                raise PlannerError(f"edge {self.source}->{self.target}: chance rows must be finite")
            c.setflags(write=False)
            object.__setattr__(self, "chance", c)

    def allows(self, sigma: np.ndarray) -> bool:
        """Does the chance constraint let the edge be taken from ``sigma``?"""
        return self.chance is None or bool(np.all(self.chance @ sym_vec(sigma) <= 1.0))

    @classmethod
    def from_hamiltonian(cls, source: int, target: int, length: float, duration: float,
                         M: Any) -> "EdgeTransition":
        """From a 6x6 matrix [[A, B], [C, D]]."""
        m = np.asarray(M, dtype=float)
        if m.shape != (6, 6):
            raise PlannerError(f"edge {source}->{target}: Hamiltonian map must be 6x6, got shape {m.shape}")
        return cls(source, target, length, duration, m[:3, :3], m[:3, 3:], m[3:, :3], m[3:, 3:])

    def apply(self, sigma: np.ndarray) -> np.ndarray:
        """The covariance after the edge, starting from ``sigma`` (3x3, PSD)."""
        N = self.A @ sigma + self.B
        M = self.C @ sigma + self.D
        X = np.linalg.solve(M.T, N.T).T
        return 0.5 * (X + X.T)

    def floor(self) -> np.ndarray:
        """``map(0) = B D^-1``: by monotonicity no covariance after this edge is smaller."""
        X = np.linalg.solve(self.D.T, self.B.T).T
        return 0.5 * (X + X.T)


# --------------------------------------------------------------------------- problem and result


@dataclass(frozen=True, eq=False)
class ExactProblem:
    """Everything the search needs, in node indices (no scenario, no geometry).

    ``trace`` maps a covariance to the scalar that the metric and eta read (by default the full
    trace; the compiler's definition is passed by :func:`exact_plan`).  It must be monotone in the
    PSD order (any trace of a principal sub-block is).
    """

    node_names: tuple[str, ...]
    start: int
    goal: int
    sigma0: np.ndarray
    transitions: tuple[EdgeTransition, ...]
    trace_weight: float
    horizon: float
    battery: "Battery | None" = None
    eta: float | None = None
    trace: Callable[[np.ndarray], float] = field(default=lambda s: float(np.trace(s)))
    horizon_text: str | None = None  # how reasons name the horizon (default "T = <horizon>")
    dropped_edges: int = 0  # roadmap edges that are no transition (the chance constraint left them out)

    def __post_init__(self) -> None:
        n = len(self.node_names)
        if n < 2:
            raise PlannerError(f"the roadmap needs at least 2 nodes, got {n}")
        if not (0 <= self.start < n and 0 <= self.goal < n) or self.start == self.goal:
            raise PlannerError(f"start {self.start} and goal {self.goal} must be distinct node indices < {n}")
        s = _sym3(self.sigma0, "sigma0")
        if not np.allclose(s, s.T, atol=1e-12) or np.linalg.eigvalsh(s).min() < -1e-12:
            raise PlannerError(f"sigma0 must be symmetric positive semi-definite, got {s.tolist()}")
        object.__setattr__(self, "sigma0", s)
        for t in self.transitions:
            if not (0 <= t.source < n and 0 <= t.target < n):
                raise PlannerError(f"edge {t.source}->{t.target}: node index out of range (n = {n})")
        if not (math.isfinite(self.trace_weight) and self.trace_weight >= 0):
            raise PlannerError(f"trace_weight must be >= 0, got {self.trace_weight}")
        if not self.horizon > 0:
            raise PlannerError(f"horizon must be > 0, got {self.horizon}")
        if self.eta is not None and not self.eta > 0:
            raise PlannerError(f"eta must be > 0, got {self.eta}")


@dataclass(frozen=True, eq=False)
class ExactResult:
    """The optimal plan, or the proof that none exists.

    ``plan`` is a :class:`~tmpgen.plan.Plan` of ``goto_waypoint`` steps (times = cumulative edge
    durations); ``cost`` = ``distance + trace_weight * trace``; ``time`` the plan's duration and
    ``charge`` the battery at the goal (``None`` without a battery); ``path`` the waypoint names;
    ``expanded``/``generated`` count labels; ``seconds`` is the wall time of the search (for
    reports only).  ``reason`` says why no plan exists (``None`` when solved).  ``epsilon``: the
    dominance tolerance the plan was found with (0: optimal); ``gap_bound``: with ``epsilon > 0``,
    a bound on ``cost - J(W)`` for every plan ``W`` that meets its constraints with the margin of
    :func:`search` (0 when ``epsilon`` is 0: the plan is optimal; ``None`` when unsolvable).
    """

    status: Status
    plan: Plan | None
    cost: float | None
    trace: float | None
    distance: float | None
    time: float | None
    charge: float | None
    path: tuple[str, ...]
    sigma: np.ndarray | None
    expanded: int
    generated: int
    seconds: float
    reason: str | None = None
    epsilon: float = 0.0
    gap_bound: float | None = None

    @property
    def optimal(self) -> bool:
        """Solved with exact dominance: the plan is optimal."""
        return self.solved and self.epsilon == 0.0

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED
