"""The wheel ships every package: each folder of tmpgen/ with an __init__.py is listed in
pyproject.toml (an unlisted one works in an editable install and is missing from `pip install .`),
and py.typed is package data."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "tmpgen").rglob("__init__.py")}
    assert found <= listed, f"not in pyproject.toml [tool.setuptools] packages: {sorted(found - listed)}"
    assert "py.typed" in config["package-data"]["tmpgen"] and (ROOT / "tmpgen" / "py.typed").is_file()
