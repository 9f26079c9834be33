"""The README stays a two-minute read (issue 23): the two commands first, .ci/run runs its test
command, and every file and folder it names exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_readme_is_short_and_starts_with_the_two_commands():
    assert len(README.splitlines()) <= 120
    first = README[README.index("```bash\n") + len("```bash\n"):]
    first = first[:first.index("```")].splitlines()
    assert first == ["pip install . && tmpgen solve corridor -o out/corridor && tmpgen plot out/corridor",
                     'pip install ".[test]" && pytest -q']
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert first[1].replace("pip install ", "pip install -q ") in ci.splitlines()  # CI runs it quietly


def test_every_path_the_readme_names_exists():
    named = set(re.findall(r"`((?:tmpgen|docs|attachments|templates|scenarios|benchmarks|tests)/[\w./-]*)`", README))
    named |= set(re.findall(r"\]\(((?:docs)/[\w./-]+)\)", README))
    assert named, "the README names no file"
    assert sorted(p for p in named if not (ROOT / p).exists()) == []
