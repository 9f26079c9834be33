"""ENHSP's parameters: the one table, and the one function that makes a command line of it.

:data:`DEFAULT_PARAMS` is the search setting per compile flavour (the measurements behind it are
in docs/solve.md and docs/notes/); ``-delta`` is appended from the compile Delta for the timed
flavour, and :data:`TRAJECTORY` (``-pt``) is always passed by tmpgen's engine.  The compiler
records :func:`default_params` in names.json (``enhsp_params``): exactly what ``tmpgen solve``
runs without ``--params``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import PlannerError

DEFAULT_PARAMS: Mapping[str, tuple[str, ...]] = {
    "pddl+": ("-planner", "sat-hmrp", "-dap", "-pe"),
    "numeric": ("-s", "WAStar", "-h", "hadd", "-dap"),
}

#: The guided anytime strategy (:mod:`tmpgen.planners.anytime`), ``tmpgen solve``'s default for a
#: numeric, covariance-mode task built from a scenario when no ``--params`` are given:
#: ``params`` ENHSP's search in every round (greedy: WAStar+hadd expanded 10^5 nodes on the
#: eta-binding detour hall where gbfs+hadd under a cost bound needs 20-300, docs/solve.md);
#: ``gap`` stop when the best cost is within this fraction of the proven lower bound; ``split``
#: where in [lower, best] the next cost bound lies; ``round_share`` the share of the time left a
#: bounded round may take (``first_share`` the optimistic first round, the one that usually ends it); ``min_round`` [s] no round with less time than this; ``max_rounds``;
#: ``cap_grid`` [m] the guide's distance caps rounded up to this grid (looser, still sound: ENHSP's
#: grounder slows with the number of distinct numeric conditions, 18 s against > 100 s at m = 200);
#: ``front_weights`` the trace weights ``w`` of ``--pareto``'s weighted sums.
ANYTIME: Mapping[str, Any] = {
    "params": ("-s", "gbfs", "-h", "hadd", "-dap"),
    "gap": 0.01,
    "split": 0.5,
    "round_share": 0.5,
    "first_share": 0.8,
    "min_round": 1.0,
    "max_rounds": 12,
    "cap_grid": 0.1,
    "front_weights": (0.0, 1.0, 10.0, 100.0, 1000.0),
}

#: up-enhsp's own default search, used when neither params nor a flavour are known.
UP_ENHSP_DEFAULT: tuple[str, ...] = ("-h", "hadd", "-s", "gbfs")

#: ENHSP's option that writes the ``-pt`` trajectory (final state, trace at goal); tmpgen's engine
#: always adds it.
TRAJECTORY = "-pt"

#: ENHSP options that set a time step; all of them must equal the compile Delta.
DELTA_FLAGS = ("-delta", "-d", "--delta", "-dp", "--delta_planning", "-de", "--delta_execution",
               "-dh", "--delta_heuristic", "-dv", "--delta_validation")


#: ENHSP's command-line options (``java -jar enhsp.jar -help``, the jar up-enhsp ships), each with
#: whether it takes a value.  ``--params`` is checked against it before ENHSP runs: ENHSP's own
#: parser reads an unknown ``-frobnicate`` as ``-f robnicate`` (another problem file!), and a run
#: with a made-up flag must not be recorded as having used it.
ENHSP_OPTIONS: Mapping[str, bool] = {
    **dict.fromkeys(("-anytime", "-autoanytime", "-dap", "-ival", "-npm", "-onlyplan", "-pai", "-pe",
                     "--print-events-plan", "-print_actions", "-pt", "-sdac", "-silent", "-sjr", "-stopgro",
                     "-uch"), False),
    **dict.fromkeys(("-d", "--delta", "-de", "--delta_execution", "-dh", "--delta_heuristic", "-dl", "-dp",
                     "--delta_planning", "-dv", "--delta_validation", "-epsilon", "-gro", "--grounding", "-h",
                     "-ha", "--helpful-actions", "-ht", "--helpful-transitions", "-inputplan", "-k", "-planner",
                     "-red", "--redundant_constraints", "-s", "-sp", "-ties", "-timeout", "-tolerance", "-wh"),
                    True),
}
# ENHSP's parser (Apache commons-cli) also takes a long option with one dash (``-delta``)
ENHSP_OPTIONS = {**ENHSP_OPTIONS, **{k[1:]: v for k, v in ENHSP_OPTIONS.items() if k.startswith("--")}}
#: Options tmpgen sets itself: the domain and problem files.
FILE_OPTIONS = ("-o", "--domain", "-domain", "-f", "--problem", "-problem")


def check_params(tokens: Sequence[str]) -> None:
    """Refuse (:class:`PlannerError`) a token that is not one of :data:`ENHSP_OPTIONS`, an option
    without its value, or the file options tmpgen passes itself."""
    from ..errors import excerpt

    i = 0
    while i < len(tokens):
        tok = tokens[i]
        if tok in FILE_OPTIONS:
            raise PlannerError(f"params: {tok} is set by tmpgen (the domain and problem files)")
        if tok not in ENHSP_OPTIONS:
            known = ", ".join(sorted(k for k in ENHSP_OPTIONS if len(k) < 10 and not k.startswith("--")))
            what = "not an ENHSP option" if tok.startswith("-") else "a value without an option"
            raise PlannerError(f"params: {excerpt(tok)} is {what} (ENHSP's options: {known})")
        if ENHSP_OPTIONS[tok]:
            if i + 1 >= len(tokens) or tokens[i + 1] in ENHSP_OPTIONS or tokens[i + 1] in FILE_OPTIONS:
                raise PlannerError(f"params: {tok} needs a value")
            i += 1
        i += 1


def _fmt_num(x: float) -> str:
    return repr(float(x)).rstrip("0").rstrip(".") if "." in repr(float(x)) else repr(float(x))


def enhsp_params(params: str | Sequence[str] | None, *, flavour: str, delta: float | None) -> tuple[str, ...]:
    """ENHSP's parameters: ``params`` or the flavour's default, with ``-delta`` equal to ``delta``.

    Raises :class:`PlannerError` when a time-step option in ``params`` differs from the compile
    Delta (ENHSP would then plan on another discretisation than the one the PDDL was built for).
    """
    if params is None:
        if flavour not in DEFAULT_PARAMS:
            raise PlannerError(f"flavour: no default ENHSP parameters for {flavour!r} "
                               f"(known: {', '.join(sorted(DEFAULT_PARAMS))})")
        out = list(DEFAULT_PARAMS[flavour])
    else:
        out = params.split() if isinstance(params, str) else [str(p) for p in params]
        check_params(out)
    for i, tok in enumerate(out):
        if tok in DELTA_FLAGS:
            if i + 1 >= len(out):
                raise PlannerError(f"params: {tok} needs a value")
            try:
                value = float(out[i + 1])
            except ValueError:
                raise PlannerError(f"params: {tok} needs a number, got {out[i + 1]!r}") from None
            if delta is not None and abs(value - delta) > 1e-12 * max(1.0, abs(delta)):
                raise PlannerError(f"params: {tok} {out[i + 1]} differs from the compile Delta {delta:g} "
                                   "(ENHSP's time step must equal the Delta the PDDL was built for)")
    if delta is not None and flavour == "pddl+" and not any(t in DELTA_FLAGS for t in out):
        out += ["-delta", _fmt_num(delta)]
    return tuple(out)


def with_trajectory(params: Sequence[str]) -> tuple[str, ...]:
    """``params`` with :data:`TRAJECTORY` appended unless present."""
    return tuple(params) if TRAJECTORY in params else (*params, TRAJECTORY)


def default_params(flavour: str, delta: float | None) -> tuple[str, ...]:
    """What tmpgen's engine runs without explicit params: the flavour's row, ``-delta``, ``-pt``."""
    return with_trajectory(enhsp_params(None, flavour=flavour, delta=delta))
