"""tmpgen.compiler.manifest: names.json round trip, the one loader's errors, the one scenario resolver, and
no other module reading names.json."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tmpgen.compiler.compiler import CompileOptions, Compiled, compile
from tmpgen.errors import CompileError, TmpgenError
from tmpgen.compiler.manifest import NAMES_FORMAT, Manifest
from tmpgen.scenario.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "golden" / "tiny.yaml"


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Compiled, Path]:
    d = tmp_path_factory.mktemp("build")
    c = compile(load_scenario(TINY), options=CompileOptions(flavour="pddl+"), scenario_path=str(TINY))
    c.write(d)
    return c, d


def test_round_trip(built):
    c, d = built
    m = Manifest.load(d)
    assert m.to_json() == c.names == json.loads((d / "names.json").read_text())
    assert Manifest.from_json(m.to_json()) == m
    assert m.format == NAMES_FORMAT and m.flavour == "pddl+" and m.belief == c.options.belief
    assert m.delta == c.scenario.planning.delta and m.compile_options() == c.options


def test_scenario_path_recorded_absolute(built, monkeypatch):
    c, d = built
    assert Path(c.names["scenario"]["path"]).is_absolute()
    monkeypatch.chdir(TINY.parent)
    rel = compile(load_scenario("tiny.yaml"), scenario_path="tiny.yaml")
    assert rel.names["scenario"]["path"] == str(TINY)


def test_resolver_tries_the_build_directory(built, tmp_path):
    c, _ = built
    (tmp_path / "tiny.yaml").write_text(TINY.read_text())
    names = dict(c.names, scenario={**c.names["scenario"], "path": "tiny.yaml"})
    (tmp_path / "names.json").write_text(json.dumps(names))
    m = Manifest.load(tmp_path)
    assert m.scenario_file() == tmp_path / "tiny.yaml"
    assert m.scenario().planning == c.scenario.planning


def test_resolver_falls_back_to_the_bundled_scenario(tmp_path):
    m = Manifest.from_json({"format": 1, "scenario": {"path": "/moved/away/corridor.yaml"}})
    assert m.scenario_file().name == "corridor.yaml" and m.scenario_file().is_file()


@pytest.mark.parametrize("content, match", [
    (None, r"names\.json: no names file"),
    ("{not json", r"names\.json: the names file is not valid JSON"),
    ("[1, 2]", r"names\.json: the names file must hold a JSON object, got list"),
])
def test_load_errors_name_the_file(tmp_path, content, match):
    if content is not None:
        (tmp_path / "names.json").write_text(content)
    with pytest.raises(CompileError, match=match):
        Manifest.load(tmp_path, error=CompileError)


@pytest.mark.parametrize("data, match", [
    ({"format": 99}, r"format must be 1, got 99"),
    ({"format": 1, "scenario": {"name": "x"}}, r"scenario\.path is missing"),
    ({"format": 1, "scenario": {"path": "/nonexistent/elsewhere.yaml"}},
     r"scenario file '/nonexistent/elsewhere\.yaml' not found"),
])
def test_resolver_errors(data, match):
    with pytest.raises(TmpgenError, match=match):
        Manifest.from_json(data).scenario()


def test_partial_manifest_reads_as_missing():
    m = Manifest.from_json({"planning": {"delta": 0.5}})
    assert m.delta == 0.5 and m.flavour is None and m.waypoints == {} and m.roadmap is None
    assert m.battery == "edge"


def test_only_the_manifest_reads_names_json():
    """No module but tmpgen/compiler/manifest.py makes the path of a names.json (others go through Manifest)."""
    readers = []
    for f in sorted((ROOT / "tmpgen").rglob("*.py")):
        if f.name == "manifest.py":
            continue
        for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"""/\s*["']names\.json["']|source=["']names\.json""", line.split("#", 1)[0]):
                readers.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()}")
    assert readers == []


def test_compiled_names_and_aliases(built):
    c, _ = built
    assert c.domain is c.domain_text and c.problem is c.up_problem
    assert c.files()["domain.pddl"] == c.domain_text and c.manifest == Manifest.from_json(c.names)


@pytest.mark.parametrize("path", ["/etc/passwd", "../../.ssh/id_rsa", "/tmp/x.json", "noext"])
def test_names_json_may_name_only_a_scenario_file(path):
    """A hostile names.json cannot send a run to read any file (issue 22, paths)."""
    m = Manifest.from_json({"format": 1, "scenario": {"path": path}})
    with pytest.raises(TmpgenError, match=r"scenario\.path must name a scenario's \.yaml file"):
        m.scenario_file()
