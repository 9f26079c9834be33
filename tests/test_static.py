"""The static checks of .ci/run inside the suite, so a red check shows before landing: ruff (pyflakes
rules) and mypy -p tmpgen with zero errors.  Skipped, saying so, when the dev extra is not
installed (`pip install -e ".[dev]"`).  mypy runs on a link farm of the checkout laid out as the
installed package (attachments/ as tmpgen/attachments), since an editable install hides that
mapping from mypy."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _tool(name: str) -> str:
    path = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not installed (the dev extra: pip install -e '.[dev]')")
    return path


def test_ruff_is_clean():
    out = subprocess.run([_tool("ruff"), "check", "."], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_mypy_is_clean(tmp_path):
    mypy = _tool("mypy")
    pkg = tmp_path / "tmpgen"
    pkg.mkdir()
    for f in (ROOT / "tmpgen").iterdir():
        (pkg / f.name).symlink_to(f)
    (pkg / "attachments").symlink_to(ROOT / "attachments")
    out = subprocess.run([mypy, "--config-file", str(ROOT / "pyproject.toml"), "--cache-dir", str(tmp_path / "cache"),
                          "-p", "tmpgen"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
