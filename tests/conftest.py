"""Test-suite set-up: make the helpers beside the tests importable (``shared_data``), and skip the
tests marked ``java`` (they run a real Java process) when no Java can be found, saying why.

Markers (registered in pyproject.toml): ``java`` (real ENHSP runs) and ``slow`` (seconds each);
``pytest -m "not slow"`` is the quick loop.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    from tmpgen.errors import PlannerError
    from tmpgen.planners.runner import find_java

    try:
        find_java()
        return
    except PlannerError as exc:
        skip = pytest.mark.skip(reason=f"no Java ({exc})")
    for item in items:
        if "java" in item.keywords:
            item.add_marker(skip)
