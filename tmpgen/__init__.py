"""tmpgen: task-motion planning in belief space, compiled to PDDL+ (see README.md).

The public API, one stage per name::

    load_scenario(path)                  -> Scenario      (tmpgen.scenario.scenario)
    compile(scenario, options=...)       -> Compiled      (tmpgen.compiler.compiler; CompileOptions)
    solve(compiled, planner="enhsp")     -> SolveResult   (tmpgen.solve; Status)
    validate(compiled, plan)             -> Verdict       (tmpgen.check.validate; Plan)
    run(scenario, validate=True)         -> RunResult     (tmpgen.pipeline: all of the above)

and the errors they raise on purpose (``TmpgenError`` and its subclasses, :mod:`tmpgen.errors`;
each is also the stdlib exception it is: ``ArgumentError`` a ``TypeError``, ``OptionError`` a
``ValueError``, ...).

Import-light: ``import tmpgen`` loads none of the stages (no unified-planning, no matplotlib);
each name is imported on first use (PEP 562 ``__getattr__``), is listed by ``dir(tmpgen)`` and
is seen by type checkers and IDEs through the ``TYPE_CHECKING`` imports below (and ``py.typed``).
Measured (2-core machine under load): ``import tmpgen`` 0.02-0.03 s; importing the stages behind
it (compiler, solve, validate, pipeline: unified-planning, shapely, jinja2) 1.6-2.2 s.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .compiler.compiler import Compiled, compile
    from .compiler.encoding import CompileOptions
    from .errors import (ArgumentError, CompileError, InputFileError, OptionError, OutputError, PlannerError,
                         SamplingError, ScenarioError, TmpgenError, ValidationError)
    from .pipeline import RunResult, run
    from .plan import Plan
    from .planners.status import Status
    from .scenario.scenario import Scenario, load_scenario
    from .solve import SolveResult, solve
    from .check.validate import Verdict, validate

#: The errors the API raises on purpose (tmpgen/errors.py): ``except tmpgen.TmpgenError`` catches
#: them all; each also derives from the stdlib exception it is (``ValueError``, ``TypeError``, ...).
_ERRORS = ("ArgumentError", "CompileError", "InputFileError", "OptionError", "OutputError", "PlannerError",
           "SamplingError", "ScenarioError", "TmpgenError", "ValidationError")

_LAZY = {
    "load_scenario": "tmpgen.scenario.scenario",
    "Scenario": "tmpgen.scenario.scenario",
    "compile": "tmpgen.compiler.compiler",
    "CompileOptions": "tmpgen.compiler.encoding",
    "Compiled": "tmpgen.compiler.compiler",
    "solve": "tmpgen.solve",
    "SolveResult": "tmpgen.solve",
    "Status": "tmpgen.planners.status",
    "validate": "tmpgen.check.validate",
    "Verdict": "tmpgen.check.validate",
    "Plan": "tmpgen.plan",
    "run": "tmpgen.pipeline",
    "RunResult": "tmpgen.pipeline",
    **dict.fromkeys(_ERRORS, "tmpgen.errors"),
}

__all__ = ["ArgumentError", "CompileError", "CompileOptions", "Compiled", "InputFileError", "OptionError",
           "OutputError", "Plan", "PlannerError", "RunResult", "SamplingError", "Scenario", "ScenarioError",
           "SolveResult", "Status", "TmpgenError", "ValidationError", "Verdict", "compile", "load_scenario",
           "run", "solve", "validate"]  # sorted; the same names as _LAZY (tests/test_imports.py)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # once resolved, a plain module attribute
        return value
    raise AttributeError(f"module 'tmpgen' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public API (and the module's own dunder attributes)."""
    return sorted({*__all__, *(k for k in globals() if k.startswith("__"))})


class _Package(types.ModuleType):
    """``tmpgen.solve`` names both a function of the API and the module that defines it.
    Importing a submodule binds it on its package (``tmpgen.solve = <module>``); this keeps the
    function there instead (the module stays in ``sys.modules`` and ``from tmpgen.solve import
    SolveResult`` works as always).  The other API names are no module's name (``validate`` is
    :mod:`tmpgen.check.validate`'s)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "solve" and isinstance(value, types.ModuleType):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def _checkout_message(root: str) -> str:
    """What to do when Python imports tmpgen from the source checkout ``root`` without its folders
    mapped (see :func:`_check_mapped`)."""
    return (f"tmpgen is imported from the source checkout {root} (the current directory or PYTHONPATH), where "
            "tmpgen.attachments, tmpgen.templates and tmpgen.scenarios do not exist (they are the checkout's "
            "attachments/, templates/, scenarios/ folders, mapped by an install): install it editable "
            "(pip install -e .) or run Python from outside the checkout")


def _check_mapped() -> None:
    """Refuse, with what to do, the one recognisable broken import: Python run from the root of a
    checkout that is not installed editable finds ``tmpgen/`` itself, but ``tmpgen.attachments`` is
    the checkout's ``attachments/`` folder (``[tool.setuptools.package-dir]``), which only a wheel
    (a copy) or an editable install (an import hook) maps; every stage would fail later with a bare
    ``ModuleNotFoundError: No module named 'tmpgen.attachments'``.  Any other import error is left
    as it is.  Costs a few stat calls (``find_spec`` imports nothing)."""
    import importlib.util
    import os.path

    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    if os.path.isdir(os.path.join(here, "attachments")) or not os.path.isfile(
            os.path.join(root, "attachments", "__init__.py")):
        return  # an installed wheel (the folder is a copy inside), or not a checkout
    if importlib.util.find_spec(__name__ + ".attachments") is None:
        raise ImportError(_checkout_message(root), name=__name__ + ".attachments")


_check_mapped()
