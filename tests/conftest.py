"""Test-suite set-up: make the helpers beside the tests importable (``shared_data``), and skip the
tests marked ``java`` (they run a real Java process) when no Java can be found, saying why.

Markers (registered in pyproject.toml): ``java`` (real ENHSP runs) and ``slow`` (seconds each);
``pytest -m "not slow"`` is the quick loop.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import settings

# `.ci/run` reruns the property tests with another seed (`--hypothesis-profile=reseeded
# --hypothesis-seed=N`); on CI Hypothesis otherwise loads its derandomised `ci` profile, which
# draws the same examples on every run
settings.register_profile("reseeded", derandomize=False, deadline=None, print_blob=True)

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


@pytest.fixture(autouse=True)
def _no_user_cache(monkeypatch: pytest.MonkeyPatch, tmp_path_factory: pytest.TempPathFactory) -> None:
    """No test reads or writes the user's cache (``tmpgen.cache``): it is off (``TMPGEN_CACHE=0``,
    inherited by the CLI subprocesses) and pointed at a temporary directory should a test turn it
    on (tests/test_cache.py does, with its own directory)."""
    monkeypatch.setenv("TMPGEN_CACHE", "0")
    monkeypatch.setenv("TMPGEN_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "tmpgen-cache"))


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
