"""tmpgen: task-motion planning in belief space, compiled to PDDL+ (see README.md).

Import-light: the public API is re-exported lazily (``tmpgen.compile`` imports the compiler and
unified-planning on first use only).
"""

from __future__ import annotations

from typing import Any

__all__ = ["compile", "CompileOptions", "Compiled", "load_scenario"]

_LAZY = {
    "compile": ("tmpgen.compiler", "compile"),
    "CompileOptions": ("tmpgen.encoding", "CompileOptions"),
    "Compiled": ("tmpgen.compiler", "Compiled"),
    "load_scenario": ("tmpgen.scenario", "load_scenario"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'tmpgen' has no attribute {name!r}")
