"""The portable profile's numbers: the numbers model rounded to ``PORTABLE_DIGITS`` significant
digits, bounds in the sound direction (:func:`portable_model`), and what the rounding costs along
the shortest roadmap path (:func:`portable_belief_error`)."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

from .encoding import Model, portable_chance_row, significant, significant_down

if TYPE_CHECKING:
    from .compiler import Compiled


def portable_model(model: Model) -> Model:
    """The numbers model with every belief, length and battery number rounded to
    :data:`PORTABLE_DIGITS` significant digits (the portable profile): the files and the UP problem
    carry the same rounded numbers; :func:`portable_belief_error` measures what it costs.  The
    bounds are rounded in the sound direction: the chance rows by
    :func:`tmpgen.encoding.portable_chance_row` (a rounded row implies the exact one on every
    covariance), the trace-mode chance bound ``trmax`` and the goal's ``eta`` down."""
    def r(v: Any) -> Any:
        return tuple(significant(x) for x in v) if isinstance(v, tuple) else significant(v)

    edges = tuple(dataclasses.replace(
        e, length=r(e.length), lft=r(e.lft), trace=r(e.trace),
        battery=None if e.battery is None else r(e.battery),
        step_data=tuple(dataclasses.replace(st, lft=r(st.lft), trace=r(st.trace)) for st in e.step_data),
        # the chance constraint, rounded in the sound direction: never weaker than the exact rows
        chance=tuple(portable_chance_row(row) for row in e.chance), chance_trace=significant_down(e.chance_trace))
        for e in model.edges)
    sigma0 = tuple((significant(a), significant(b), significant(c)) for a, b, c in model.sigma0)
    eta = None if model.eta is None else significant_down(model.eta)  # tr < eta: the goal bound, down
    visits = tuple((w, None if e is None else significant_down(e)) for w, e in model.visits)  # and each visit's
    return dataclasses.replace(model, edges=edges, sigma0=sigma0, eta=eta, visits=visits)


def portable_belief_error(compiled: "Compiled", world: Any = None) -> dict[str, float]:
    """Goal-trace error of the compiled (rounded) numbers along the shortest roadmap path, against the
    exact EKF at the planning step: ``{"trace_exact", "trace_files", "abs_error", "rel_error"}``."""
    import numpy as np

    from ..attachments.edges import apply_lft_matrix, apply_trace
    from ..belief.belief import path_belief
    from ..roadmap.roadmap import shortest_path

    world = compiled.world if world is None else world
    rm, m = compiled.roadmap, compiled.model
    nodes = shortest_path(rm, lambda e: e.length)
    names = [str(rm.nodes[i].name) for i in nodes]
    by = {(e.source, e.target): e for e in m.edges}
    S = np.asarray(m.sigma0, dtype=float)
    for a, b in zip(names, names[1:]):
        S = apply_lft_matrix(np.asarray(by[(a, b)].lft, dtype=float), S)
    exact = float(np.trace(path_belief(compiled.scenario, rm, world, nodes).covariances[-1]))
    files = float(np.trace(S)) if m.options.belief == "covariance" else float("nan")
    if m.options.belief == "trace":  # the trace mode's own map (approximate by design)
        tr = m.trace0
        for a, b in zip(names, names[1:]):
            tr = apply_trace(by[(a, b)].trace, tr)
        files = tr
    return {"trace_exact": exact, "trace_files": files, "abs_error": abs(files - exact),
            "rel_error": abs(files - exact) / exact if exact else float("nan")}
