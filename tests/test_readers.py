"""Readers that always terminate and stay bounded (issue 13: hangs, memory bombs, leaks).

Every reader of an input tmpgen takes -- PGM, PNG, YAML (scenario and map_server), JSON
(roadmap.json), names -- is fuzzed with hypothesis under a wall-clock bound (SIGALRM: an endless
loop fails the test instead of hanging it) and must either return or raise tmpgen's own error.
Alias bombs, deep nesting, size caps, non-regular files and derived-size bounds are pinned one by one.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import struct
import time
import zlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tmpgen import limits
from tmpgen.errors import InputFileError, NameError_, ScenarioError, TmpgenError, excerpt
from tmpgen.fileio import read_input, read_json
from tmpgen.scenario.geometry import _read_pgm, _read_raster, read_image
from tmpgen.names import Name, check_unique
from tmpgen.roadmap.roadmap import Roadmap
from tmpgen.scenario.scenario import load_scenario
from tmpgen.scenario.yamlfile import load_yaml

GOLDEN = Path(__file__).resolve().parent / "golden"
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@contextlib.contextmanager
def time_bound(seconds: float) -> Iterator[None]:
    """Fail (TimeoutError) if the block runs longer than ``seconds`` of wall time."""
    def on_alarm(signum: int, frame: object) -> None:
        raise TimeoutError(f"reader did not terminate within {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _png(w: int, h: int, rows: bytes | None = None) -> bytes:
    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    raw = rows if rows is not None else b"".join(b"\x00" + bytes([255] * w) for _ in range(h))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


# --------------------------------------------------------------------------- PGM


@pytest.mark.parametrize("data, message", [
    (b"", r"not a PGM image"),
    (b"P5 100", r"truncated PGM header: no height"),
    (b"P5 100 100", r"truncated PGM header: no maxval"),
    (b"P5 100 100 255", r"truncated PGM: no pixel data"),
    (b"P5 10 10 255\n" + b"\x00" * 99, r"truncated PGM: 99 bytes of pixel data, 100 expected"),
    (b"P2 2 2 255\n1 2 3", r"truncated PGM: 3 pixel values, 4 expected"),
    (b"P2 2 1 255\n1 x", r"PGM pixel values must be integers of at most 5 digits, got a token of 1 byte$"),
    (b"P2 2 1 255\n1 300", r"pixel value 300 exceeds maxval 255"),
    (b"P5 # comment with no end", r"truncated PGM header: no width"),
    (b"P5 -3 2 255\n", r"PGM width must be a positive integer of at most 9 digits, got a token of 2 bytes$"),
    (b"P5 0 2 255\n", r"PGM width must be a positive integer"),
    (b"P5 2 2 70000\n", r"maxval must be at most 65535"),
    (b"P5 99999 99999 255\n", r"exceeds the 25000000 pixel limit"),
    (b"P6 2 2 255\n", r"not a PGM image \(it does not start with P5 or P2\)$"),
])
def test_pgm_refuses(data: bytes, message: str) -> None:
    with time_bound(5), pytest.raises(ScenarioError, match=message):
        _read_pgm(data, "map.pgm")


def test_pgm_reads_both_forms() -> None:
    p5 = _read_pgm(b"P5\n# c\n3 2\n255\n" + bytes([0, 255, 0, 255, 0, 255]), "m.pgm")
    p2 = _read_pgm(b"P2 3 2 255 0 255 0 255 0 255", "m.pgm")
    assert p5.shape == (2, 3) and np.array_equal(p5, p2)
    wide = _read_pgm(b"P5 1 1 1000\n" + (500).to_bytes(2, "big"), "m.pgm")
    assert wide[0, 0] == pytest.approx(127.5)


@FUZZ
@given(st.binary(max_size=300))
def test_pgm_fuzz_any_bytes(data: bytes) -> None:
    with time_bound(5):
        for prefix in (b"", b"P5 ", b"P2 ", b"P5 4 3 255\n", b"P2 4 3 255\n"):
            try:
                grey = _read_pgm(prefix + data, "m.pgm")
            except ScenarioError:
                continue
            assert grey.ndim == 2 and np.all((grey >= 0) & (grey <= 255))


@FUZZ
@given(st.lists(st.sampled_from([b"P5", b"P2", b" ", b"\n", b"#", b"3", b"255", b"0", b"65535", b"x", b"\xff"]),
                max_size=40))
def test_pgm_fuzz_header_tokens(tokens: list[bytes]) -> None:
    with time_bound(5):
        try:
            _read_pgm(b"".join(tokens), "m.pgm")
        except ScenarioError:
            pass


# --------------------------------------------------------------------------- PNG and image files


def test_png_reads_and_refuses() -> None:
    grey = _read_raster(_png(4, 3), "m.png")
    assert grey.shape == (3, 4) and grey.max() == pytest.approx(255.0)
    with pytest.raises(ScenarioError, match=r"m\.png: not a readable image"):
        _read_raster(b"\x89PNG\r\n\x1a\n garbage", "m.png")
    with pytest.raises(ScenarioError, match=r"exceeds the 25000000 pixel limit"):
        _read_raster(_png(6000, 6000, rows=b""), "m.png")  # header only: refused before decoding


@FUZZ
@given(st.binary(max_size=200), st.integers(0, 60))
def test_png_fuzz(data: bytes, cut: int) -> None:
    good = _png(5, 4)
    with time_bound(10):
        for candidate in (data, good[:cut] + data, good[: len(good) - cut], b"\x89PNG\r\n\x1a\n" + data):
            try:
                _read_raster(candidate, "m.png")
            except ScenarioError:
                pass


@pytest.mark.parametrize("kind", ["directory", "fifo", "device", "missing"])
def test_image_must_be_a_regular_file(tmp_path: Path, kind: str) -> None:
    p = tmp_path / "map.pgm"
    if kind == "directory":
        p.mkdir()
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "device":
        p = Path("/dev/zero")
    with time_bound(5), pytest.raises(ScenarioError, match=r"is a directory|is a FIFO|is a character device|"
                                                           r"No such file"):
        read_image(p)


# --------------------------------------------------------------------------- bounded file reading


def test_read_input_caps_and_file_kinds(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    with big.open("wb") as fh:  # sparse: 10 GiB on paper, nothing on disk
        fh.truncate(10 << 30)
    t0 = time.monotonic()
    with pytest.raises(InputFileError, match=r"is 10 GiB, larger than the 1 MiB limit for a scenario file"):
        read_input(big, limits.SCENARIO_BYTES, "scenario file")
    assert time.monotonic() - t0 < 1.0
    with pytest.raises(InputFileError, match=r"is a character device, not a scenario file"):
        read_input("/dev/zero", limits.SCENARIO_BYTES, "scenario file")
    with pytest.raises(InputFileError, match=r"is a directory"):
        read_input(tmp_path, 10)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with time_bound(5), pytest.raises(InputFileError, match=r"is a FIFO"):
        read_input(fifo, 10)
    ok = tmp_path / "ok"
    ok.write_bytes(b"x" * 11)
    assert read_input(ok, 11) == b"x" * 11
    with pytest.raises(InputFileError, match=r"larger than the 10 bytes limit"):
        read_input(ok, 10)


def test_proc_files_are_bounded_too() -> None:
    """/proc files report size 0: the read itself is bounded."""
    with pytest.raises(InputFileError, match=r"larger than the 16 bytes limit"):
        read_input("/proc/self/status", 16)


@pytest.mark.parametrize("text, message", [
    ("[" * 100 + "]" * 100, r"nested deeper than 64 levels"),
    ("[" * 100_000 + "]" * 100_000, r"nested deeper than 64 levels"),
    ('{"a": ', r"not valid JSON: Expecting value at line 1"),
    ("1" * 5000, r"not usable JSON"),
])
def test_read_json_refuses(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "x.json"
    p.write_text(text)
    with time_bound(5), pytest.raises(InputFileError, match=message):
        read_json(p, limits.JSON_BYTES)


# --------------------------------------------------------------------------- YAML


def _bomb(levels: int, width: int = 10) -> str:
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("text, message", [
    (_bomb(9), r"aliases expand to more than 250000 nodes"),
    (_bomb(40, 2), r"aliases expand to more than 250000 nodes"),
    ("a: &a [*a]\n", r"recursive alias"),
    ("a: &a {b: *a}\n", r"recursive alias"),
    ("a: " + "[" * 5000 + "]" * 5000 + "\n", r"nested deeper than 64 levels"),
    ("a: " + "{b: " * 200 + "1" + "}" * 200 + "\n", r"nested deeper than 64 levels"),
    ("a: 1\na: 2\n", r"duplicate field 'a'"),
    ("a: " + "9" * 5000 + "\n", r"an integer of more than 4300 digits"),
    ("a: !!python/object:os.system {}\n", r"not valid YAML"),
    ("a: [\n", r"not valid YAML at line 2"),
])
def test_yaml_refuses(text: str, message: str) -> None:
    with time_bound(10), pytest.raises(ScenarioError, match=message):
        load_yaml(text, source="s.yaml")


def test_yaml_aliases_within_the_budget_are_fine() -> None:
    data = load_yaml(_bomb(4), source="s.yaml")
    assert len(data["l3"]) == 10 and data["l3"][0] is data["l2"]


@FUZZ
@given(st.text(alphabet="ab:-[]{}&*!|>#'\"\n ,1.e", max_size=120))
def test_yaml_fuzz(text: str) -> None:
    with time_bound(5):
        try:
            load_yaml(text, source="s.yaml")
        except ScenarioError:
            pass


@FUZZ
@given(st.binary(max_size=200))
def test_scenario_file_fuzz(tmp_path_factory: pytest.TempPathFactory, data: bytes) -> None:
    p = tmp_path_factory.mktemp("fuzz") / "s.yaml"
    p.write_bytes(data)
    with time_bound(10):
        try:
            load_scenario(p)
        except ScenarioError:
            pass


def test_alias_bomb_scenario_fails_fast(tmp_path: Path) -> None:
    """A 1 kB file standing for 10^9 nodes, in a field the reader walks (landmarks)."""
    base = (GOLDEN / "tiny.yaml").read_text()
    text = _bomb(9).replace("l0:", "x0:", 1)  # anchors only; the bomb hangs off an unknown field
    p = tmp_path / "bomb.yaml"
    p.write_text(base + "".join(f"z{line}\n" for line in text.splitlines()))
    assert p.stat().st_size < 2000
    t0 = time.monotonic()
    with time_bound(10), pytest.raises(ScenarioError, match=r"bomb\.yaml: not valid YAML .*aliases expand"):
        load_scenario(p)
    assert time.monotonic() - t0 < 5


# --------------------------------------------------------------------------- messages quote short excerpts


def test_excerpt_is_bounded_and_lazy() -> None:
    shared: list = ["x"] * 10
    for _ in range(30):  # 10^30 leaves if expanded
        shared = [shared] * 10
    t0 = time.monotonic()
    text = excerpt(shared)
    # microseconds when lazy (the bound is 10^4 times that, not a speed test); 10^30 leaves never end
    assert len(text) <= limits.EXCERPT + 3 and text.endswith("...") and time.monotonic() - t0 < 1.0
    assert excerpt("y" * 50_000_000).startswith("'yyy") and len(excerpt("y" * 50_000_000)) <= limits.EXCERPT + 3
    assert excerpt(10 ** 5000) == "<an integer of 16610 bits>"
    assert excerpt({"a": 1}) == "{'a': 1}"


@pytest.mark.slow
@FUZZ
@given(st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=200),
                    lambda kids: st.lists(kids, max_size=5) | st.dictionaries(st.text(max_size=5), kids, max_size=5),
                    max_leaves=60))
def test_excerpt_fuzz(value: object) -> None:
    assert len(excerpt(value)) <= limits.EXCERPT + 3


def _tiny_with(tmp_path: Path, old: str, new: str, name: str = "bad.yaml") -> Path:
    text = (GOLDEN / "tiny.yaml").read_text()
    assert old in text
    p = tmp_path / name
    p.write_text(text.replace(old, new, 1))
    return p


def test_a_named_text_file_is_described_never_quoted(tmp_path: Path) -> None:
    """A file read as one YAML string (a copy of /etc/passwd inside the folder) gives its kind and
    length, not its text (issue 22: the text landed in messages, result.json and sweep.csv)."""
    (tmp_path / "passwd").write_text("root:x:0:0:SECRET:/root:/bin/bash\n")
    p = tmp_path / "s.yaml"
    p.write_text("extends: passwd\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert str(info.value) == "passwd: the top level must be a mapping of fields, got a string of 33 characters"
    p.write_text("extends: /etc/passwd\n")
    with pytest.raises(ScenarioError, match=r"^s\.yaml: extends: '/etc/passwd' is an absolute path") as info:
        load_scenario(p)
    assert "root" not in str(info.value)


@pytest.mark.slow
def test_huge_name_gives_a_short_message(tmp_path: Path) -> None:
    p = _tiny_with(tmp_path, "name: tiny", "name: " + "n" * 900_000 + "!")
    with pytest.raises(ScenarioError, match=r"bad\.yaml: name: 'nnnn.*\.\.\. is not a valid PDDL identifier") as info:
        load_scenario(p)
    assert len(str(info.value)) < 300


def test_huge_unknown_field_gives_a_short_message(tmp_path: Path) -> None:
    p = _tiny_with(tmp_path, "name: tiny", "name: tiny\n? " + "k" * 500_000 + "\n: 1")
    with pytest.raises(ScenarioError, match=r"unknown field") as info:
        load_scenario(p)
    assert len(str(info.value)) < 400


# --------------------------------------------------------------------------- names


@pytest.mark.parametrize("value", ["tiny\n", "lm1\n", "a\nb", " a", "a ", "1a", "", "and", "wp-\u00e9"])
def test_name_refuses(value: str) -> None:
    with pytest.raises(NameError_):
        Name(value)


@FUZZ
@given(st.text(max_size=20))
def test_name_is_fullmatch(value: str) -> None:
    try:
        n = Name(value)
    except NameError_:
        from tmpgen.names import PDDL_KEYWORDS

        assert not re.fullmatch(r"[A-Za-z][A-Za-z0-9_-]*", value) or value.lower() in PDDL_KEYWORDS
        return
    assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_-]*", n) and "\n" not in n


def test_trailing_newline_names_do_not_pass_uniqueness(tmp_path: Path) -> None:
    p = _tiny_with(tmp_path, "  - {name: lm1, x: 3.0, y: 2.5}",
                   '  - {name: lm1, x: 3.0, y: 2.5}\n  - {name: "lm1\\n", x: 3.0, y: 2.0}')
    with pytest.raises(ScenarioError, match=r"landmarks\[1\]\.name: 'lm1\\n' is not a valid PDDL identifier"):
        load_scenario(p)
    p = _tiny_with(tmp_path, "name: tiny", "name: |\n  tiny")
    with pytest.raises(ScenarioError, match=r"name: 'tiny\\n' is not a valid PDDL identifier"):
        load_scenario(p)
    with pytest.raises(NameError_, match="clashes"):
        check_unique(["wp1", "WP1"])


# --------------------------------------------------------------------------- numbers and derived sizes


@pytest.mark.parametrize("old, new, message", [
    ("delta: 1.0", "delta: 1.0e-7", r"planning\.delta: 1e-07 \(with dfactor 1\) gives 4e\+07 belief steps"),
    ("delta: 1.0", "delta: 1e-7", r"planning\.delta: must be a number, got '1e-7' \(YAML reads 1e-7 as text: "
                                  r"write 1\.0e-7\)"),
    ("dfactor: 1.0", "dfactor: 1.0e-300", r"planning\.delta: .* gives 4e\+300 belief steps"),
    ("dfactor: 1.0", "dfactor: 4.9e-324", r"planning\.dfactor: Delta \* dFactor = 1 \* 4\.9e-324|"
                                          r"gives inf belief steps"),
    ("horizon: 20", "horizon: 1.0e+300", r"planning\.horizon: 1e\+300 is 1e\+300 steps"),
    ("poses: 4", "poses: 1000000", r"planning\.poses: must be <= 100000, got 1000000"),
    ("[[0.01, 0, 0]", "[[1.0e+308, 0, 0]", r"belief\.sigma0: entries must be at most 1e\+06"),
    ("[[0.01, 0, 0]", "[[0.01, 1.0e+5, 0]", r"belief\.sigma0: must be symmetric"),
    ("range: 2.0", "range: " + "9" * 400, r"sensor\.range: must be finite, got <an integer of 1329 bits>"),
    ("mu0: [0.5, 1.0, 0.0]", "mu0: [1.0e+308, 1.0, 0.0]", r"belief\.mu0\[0\]: must be <= 10000000"),
    ("[6, 0]", "[1.0e+308, 0]", r"map\.boundary\[1\]\[0\]: must be <= 10000000"),
    ("x: 3.0", "x: -1.0e+300", r"landmarks\[0\]\.x: must be >= -10000000"),
])
def test_numbers_and_derived_sizes(tmp_path: Path, old: str, new: str, message: str) -> None:
    p = _tiny_with(tmp_path, old, new)
    with time_bound(10), pytest.raises(ScenarioError, match=r"bad\.yaml: " + message):
        load_scenario(p)


def test_overrides_are_bounded_too() -> None:
    sc = load_scenario(GOLDEN / "tiny.yaml")
    with pytest.raises(ScenarioError, match=r"planning\.delta: 1e-07 .* at most 10000"):
        sc.with_planning(delta=1e-7)
    with pytest.raises(ScenarioError, match=r"planning\.horizon"):
        sc.with_planning(horizon=1e12)


# --------------------------------------------------------------------------- roadmap.json


def _roadmap(tmp_path: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    data = json.loads((GOLDEN / "tiny_roadmap.json").read_text())
    edit(data)
    p = tmp_path / "rm.json"
    p.write_text(json.dumps(data))
    return p


def _set(path: list, value: object):  # type: ignore[no-untyped-def]
    def edit(d: dict) -> None:
        for k in path[:-1]:
            d = d[k]
        if value is ...:
            del d[path[-1]]
        else:
            d[path[-1]] = value
    return edit


@pytest.mark.parametrize("edit, message", [
    (_set(["nodes", 2, "name"], "wp1"), r"rm\.json: nodes: node names: 'wp1' clashes with 'wp1'"),
    (_set(["nodes", 2, "name"], "WP1"), r"clashes with 'wp1'"),
    (_set(["nodes", 1, "name"], "wp1\n"), r"'wp1\\n' is not a valid PDDL identifier"),
    (_set(["nodes", 1, "x"], 1e308), r"rm\.json: nodes\[1\]\.x: must be a finite number of magnitude at most 1e\+07"),
    (_set(["nodes", 1, "x"], "1"), r"nodes\[1\]\.x: must be a number, got '1'"),
    (_set(["nodes", 1, "y"], ...), r"rm\.json: nodes\[1\]\.y: is required"),
    (_set(["nodes"], {}), r"nodes: must be a list"),
    (_set(["edges", 0, "from"], "nowhere"), r"edges\[0\]: unknown node in edge 'nowhere'"),
    (_set(["edges", 0, "to"], "s"), r"edges\[0\]: edge from 's' to itself"),
    (_set(["start"], ...), r"rm\.json: start: is required"),
    (_set(["seed"], -1), r"seed: must be an integer >= 0"),
    (_set(["format"], 9), r"format: must be 1, got 9"),
])
def test_roadmap_json_refuses(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ScenarioError, match=message):
        Roadmap.read(_roadmap(tmp_path, edit))


@pytest.mark.parametrize("edit, message", [
    (_set(["nodes", 1, "x"], -5.0), r"roadmap: nodes\[1\]: node wp1 at \(-5, 1\) is not collision-free"),
    (_set(["nodes", 1, "y"], 2.95), r"node wp1 at \(2, 2\.95\) is not collision-free"),
    (_set(["edges", 0, "length"], 0.001), r"edges\[0\]\.length: edge s -> wp1 has length 0\.001"),
    (_set(["nodes", 0, "x"], 1.0), r"roadmap: start: node s at \(1, 1\) is not the scenario's start"),
])
def test_roadmap_must_fit_the_map(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    from tmpgen.compiler.compiler import compile

    rm = Roadmap.read(_roadmap(tmp_path, edit))
    with pytest.raises(ScenarioError, match=message):
        compile(load_scenario(GOLDEN / "tiny.yaml"), roadmap=rm)


def test_roadmap_edge_through_a_wall(tmp_path: Path) -> None:
    from tmpgen.compiler.compiler import compile

    text = (GOLDEN / "tiny.yaml").read_text().replace(
        "  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]",
        "  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]\n  obstacles:\n"
        "    - {name: w, polygon: [[2.6, 0.2], [2.9, 0.2], [2.9, 1.3], [2.6, 1.3]]}")
    p = tmp_path / "walled.yaml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=r"roadmap: edges\[\d+\]: edge wp1 -> wp2 is not collision-free"):
        compile(load_scenario(p), roadmap=Roadmap.read(GOLDEN / "tiny_roadmap.json"))


@FUZZ
@given(st.binary(max_size=120))
def test_roadmap_json_fuzz(tmp_path_factory: pytest.TempPathFactory, data: bytes) -> None:
    p = tmp_path_factory.mktemp("rm") / "rm.json"
    good = (GOLDEN / "tiny_roadmap.json").read_bytes()
    for candidate in (data, good[: len(data)] + data):
        p.write_bytes(candidate)
        with time_bound(5):
            try:
                Roadmap.read(p)
            except TmpgenError:
                pass


def test_scenario_path_is_recorded_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from tmpgen.compiler.compiler import compile

    (tmp_path / "cases").mkdir()
    (tmp_path / "cases" / "tiny.yaml").write_text((GOLDEN / "tiny.yaml").read_text())
    monkeypatch.chdir(tmp_path / "cases")
    out = compile(load_scenario("tiny.yaml"), roadmap=Roadmap.read(GOLDEN / "tiny_roadmap.json"),
                  scenario_path="tiny.yaml")
    assert out.names["scenario"]["path"] == str(tmp_path / "cases" / "tiny.yaml")


# --------------------------------------------------------------------------- planner output


_ENHSP_WORDS = ["Problem Solved", "Found Plan:", "Plan-Length:", "0.0: (goto_waypoint s g)", "1e400: (go)",
                "Expanded Nodes: 1e400", "Expanded Nodes: 12", "-------------Time: 9s ; Expanded Nodes: 9" + "9" * 5000,
                "Unsolvable Problem", "java.lang.NullPointerException: x", "\tat com.x.Y.parseDomain(Y.java)",
                "Planning Time (msec): NaN", "x" * 5000, "\n", " ", "1e999999999: (goto_waypoint s g)"]


@FUZZ
@given(st.lists(st.sampled_from(_ENHSP_WORDS), max_size=12), st.sampled_from([0, 1, 255, -9, None]))
# a random draw outside CI's derandomised profile: a 5 000-character line inside the printed
# plan was quoted whole in the message (5 045 characters)
@example(["Problem Solved", "Found Plan:", "x" * 5000, "Plan-Length:"], 0)
def test_interpret_fuzz(words: list[str], retval: int | None) -> None:
    """ENHSP's output is read into a status on every input, quickly, with a short message."""
    from tmpgen.planners.enhsp_output import interpret

    text = "\n".join(words)
    with time_bound(5):
        interp = interpret(text, text[::-1], retval, domain_text="(define (domain d) (:action go))")
    assert len(interp.message) < 3000
