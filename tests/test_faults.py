"""A catalogue of bad inputs and faults walked through the CLI (issue 13).

Every case runs one ``tmpgen`` command in a fresh working directory that holds a complete build
directory ``D`` (tiny scenario, hand-made roadmap) and must:

* exit 1 (never 2-4: those are planning verdicts),
* print exactly one line, ``Error: ...``, matching the case's message, with no traceback,
* leave every output directory exactly as it was (byte for byte, modes included; a directory
  that did not exist is not created), with no temporary file left behind.

Cases cover ``build``, ``sample``, ``validate``, ``plot`` and ``solve``.  File-system faults are
real: a full tmpfs, a read-only remount, a directory another run has locked.
"""

from __future__ import annotations

import hashlib
import re
import os
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmpgen.cli import cli

GOLDEN = Path(__file__).resolve().parent / "golden"
TINY = (GOLDEN / "tiny.yaml").read_text()


def snapshot(d: Path) -> dict[str, tuple[str, int]] | None:
    """Every file under ``d`` (hidden ones included): relative path -> (sha256, mode)."""
    if not d.exists() and not d.is_symlink():
        return None
    if not d.is_dir():
        return {".": (hashlib.sha256(d.read_bytes()).hexdigest() if d.is_file() else "special", d.lstat().st_mode)}
    out = {}
    for p in sorted(d.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(d))] = (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mode)
    return out


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete build directory of the tiny scenario (its scenario file beside it)."""
    root = tmp_path_factory.mktemp("built")
    (root / "tiny.yaml").write_text(TINY)
    # without the chance constraint: it drops tiny's edges 0.3 m from a wall, and the faults below
    # need a task that reaches the planner
    res = CliRunner().invoke(cli, ["build", str(root / "tiny.yaml"), "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                                   "-o", str(root / "D"), "--no-chance"])
    assert res.exit_code == 0, res.output
    return root


@dataclass(frozen=True)
class Case:
    args: tuple[str, ...]
    message: str
    setup: Callable[[Path], None] | None = None
    watch: tuple[str, ...] = ("D",)  # directories that must stay as they were


def _write(name: str, text: str | bytes) -> Callable[[Path], None]:
    def setup(w: Path) -> None:
        p = w / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text)
    return setup


def _tiny(old: str, new: str, name: str = "bad.yaml") -> Callable[[Path], None]:
    assert old in TINY, old
    return _write(name, TINY.replace(old, new, 1))


def _both(*setups: Callable[[Path], None]) -> Callable[[Path], None]:
    def setup(w: Path) -> None:
        for s in setups:
            s(w)
    return setup


def _sparse(name: str, size: int) -> Callable[[Path], None]:
    def setup(w: Path) -> None:
        with (w / name).open("wb") as fh:
            fh.truncate(size)
    return setup


def _fifo(name: str) -> Callable[[Path], None]:
    return lambda w: os.mkfifo(w / name)


def _symlink(name: str, target: str) -> Callable[[Path], None]:
    return lambda w: os.symlink(target, w / name)


def _bomb(levels: int = 9) -> str:
    lines = ["a0: &a0 [" + ", ".join(["x"] * 10) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _ros(image: str, yaml_extra: str = "", image_bytes: bytes | None = None) -> Callable[[Path], None]:
    """A scenario on a ROS map whose image is ``image`` (written with ``image_bytes`` if given)."""
    def setup(w: Path) -> None:
        (w / "map.yaml").write_text(f"image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\n{yaml_extra}")
        if image_bytes is not None:
            (w / image).write_bytes(image_bytes)
        (w / "bad.yaml").write_text(TINY.replace("  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]", "  ros_map: map.yaml"))
    return setup


def _roadmap(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    import json

    def setup(w: Path) -> None:
        data = json.loads((GOLDEN / "tiny_roadmap.json").read_text())
        edit(data)
        (w / "rm.json").write_text(json.dumps(data))
    return setup


def _node(i: int, key: str, value: object) -> Callable[[dict], None]:
    def edit(d: dict) -> None:
        d["nodes"][i][key] = value
    return edit


def _edit_build(name: str, edit: Callable[[str], str]) -> Callable[[Path], None]:
    def setup(w: Path) -> None:
        p = w / "D" / name
        p.write_text(edit(p.read_text()))
    return setup


BUILD = ("build", "bad.yaml", "-o", "D")
BUILD_NEW = ("build", "bad.yaml", "-o", "NEW")
RM = ("build", "tiny.yaml", "--roadmap", "rm.json", "-o", "D")

CASES: dict[str, Case] = {
    # ---- scenario files: kind, size, encoding, YAML structure
    "scenario missing": Case(("build", "nowhere.yaml", "-o", "D"), r"nowhere\.yaml: cannot read file: No such file"),
    "scenario is a directory": Case(("build", "sub.yaml", "-o", "D"), r"sub\.yaml: is a directory, not a scenario file",
                                    lambda w: (w / "sub.yaml").mkdir()),
    "scenario is /dev/zero": Case(("build", "/dev/zero", "-o", "D"), r"zero: is a character device"),
    "scenario is a FIFO": Case(BUILD, r"bad\.yaml: is a FIFO, not a scenario file", _fifo("bad.yaml")),
    "scenario empty": Case(BUILD, r"bad\.yaml: the top level must be a mapping of fields, got an empty document",
                           _write("bad.yaml", "")),
    "scenario binary": Case(BUILD, r"bad\.yaml: is not UTF-8 text", _write("bad.yaml", b"\xff\xfe\x00garbage")),
    "scenario 2 MiB": Case(BUILD, r"bad\.yaml: is 2 MiB, larger than the 1 MiB limit", _sparse("bad.yaml", 2 << 20)),
    "scenario 1 TiB sparse": Case(BUILD_NEW, r"is 1 TiB, larger than the 1 MiB limit", _sparse("bad.yaml", 1 << 40),
                                  ("NEW",)),
    "alias bomb": Case(BUILD, r"bad\.yaml: not valid YAML at line \d+, column \d+: aliases expand to more than",
                       _write("bad.yaml", _bomb() + TINY)),
    "recursive alias": Case(BUILD, r"recursive alias", _write("bad.yaml", "x: &x [*x]\n" + TINY)),
    "5000-deep nesting": Case(BUILD, r"nested deeper than 64 levels",
                              _write("bad.yaml", TINY + "x: " + "[" * 5000 + "]" * 5000 + "\n")),
    "duplicate field": Case(BUILD, r"duplicate field 'name'", _write("bad.yaml", TINY + "name: again\n")),
    "top level a list": Case(BUILD, r"the top level must be a mapping of fields, got a list of 2 items$",
                             _write("bad.yaml", "[1, 2]\n")),
    "python tag": Case(BUILD, r"not valid YAML", _write("bad.yaml", "name: !!python/object/apply:os.system [ls]\n")),
    "integer of 5000 digits": Case(BUILD, r"an integer of more than 4300 digits", _tiny("range: 2.0", "range: " + "9" * 5000)),
    "unknown field": Case(BUILD, r"bad\.yaml: sensor\.rnage: unknown field \(did you mean 'range'\?",
                          _tiny("range: 2.0", "rnage: 2.0")),
    # ---- extends
    "extends /etc/passwd": Case(BUILD, r"^Error: bad\.yaml: extends: '/etc/passwd' is an absolute path; paths must be relative "
                                r"and stay inside the scenario's folder \(docs/scenario\.md, Paths\)$",
                                _write("bad.yaml", "extends: /etc/passwd\n")),
    "extends /dev/zero": Case(BUILD, r"bad\.yaml: extends: '/dev/zero' is an absolute path",
                              _write("bad.yaml", "extends: /dev/zero\n")),
    "extends missing": Case(BUILD, r"bad\.yaml: extends: cannot read 'gone\.yaml': No such file",
                            _write("bad.yaml", "extends: gone.yaml\n")),
    "extends cycle": Case(BUILD, r"extends: cycle of extends: bad\.yaml -> bad\.yaml",
                          _write("bad.yaml", "extends: bad.yaml\n")),
    # ---- names
    "name with a trailing newline": Case(BUILD, r"name: 'tiny\\n' is not a valid PDDL identifier",
                                         _tiny("name: tiny", "name: |\n  tiny")),
    "50 kB name": Case(BUILD, r"name: 'nnnnn.{40,60}\.\.\. is not a valid PDDL identifier",
                       _tiny("name: tiny", "name: " + "n" * 50_000 + "!")),
    "keyword name": Case(BUILD, r"name: 'domain' is a PDDL keyword", _tiny("name: tiny", "name: domain")),
    "landmark lm1 + newline": Case(BUILD, r"landmarks\[1\]\.name: 'lm1\\n' is not a valid PDDL identifier",
                                   _tiny("  - {name: lm1, x: 3.0, y: 2.5}",
                                         '  - {name: lm1, x: 3.0, y: 2.5}\n  - {name: "lm1\\n", x: 3.0, y: 2.0}')),
    "landmarks differing by case": Case(BUILD, r"landmarks: landmark names: 'LM1' clashes with 'lm1'",
                                        _tiny("  - {name: lm1, x: 3.0, y: 2.5}",
                                              "  - {name: lm1, x: 3.0, y: 2.5}\n  - {name: LM1, x: 3.0, y: 2.0}")),
    "landmark named like a pose": Case(BUILD, r"landmarks\[0\]\.name: 'wp3' is reserved",
                                       _tiny("name: lm1, x: 3.0", "name: wp3, x: 3.0")),
    # ---- numbers and derived sizes
    "delta 1.0e-7": Case(BUILD, r"planning\.delta: 1e-07 \(with dfactor 1\) gives 4e\+07 belief steps",
                         _tiny("delta: 1.0", "delta: 1.0e-7")),
    "delta 1e-7 (YAML text)": Case(BUILD, r"planning\.delta: must be a number, got '1e-7' \(YAML reads",
                                   _tiny("delta: 1.0", "delta: 1e-7")),
    "dfactor 1e-300": Case(BUILD, r"planning\.delta: .*gives 4e\+300 belief steps", _tiny("dfactor: 1.0", "dfactor: 1.0e-300")),
    "horizon 1e300": Case(BUILD, r"planning\.horizon: 1e\+300 is 1e\+300 steps", _tiny("horizon: 20", "horizon: 1.0e+300")),
    "poses 1000000": Case(BUILD, r"planning\.poses: must be <= 100000, got 1000000", _tiny("poses: 4", "poses: 1000000")),
    "poses 1": Case(BUILD, r"planning\.poses: must be >= 2, got 1", _tiny("poses: 4", "poses: 1")),
    "sigma0 1e308": Case(BUILD, r"belief\.sigma0: entries must be at most 1e\+06", _tiny("[[0.01, 0, 0]", "[[1.0e+308, 0, 0]")),
    "sigma0 not positive definite": Case(BUILD, r"belief\.sigma0: must be positive definite",
                                         _tiny("[[0.01, 0, 0]", "[[-0.01, 0, 0]")),
    "sigma0 not symmetric": Case(BUILD, r"belief\.sigma0: must be symmetric", _tiny("[[0.01, 0, 0]", "[[0.01, 0.5, 0]")),
    "mu0 1e308": Case(BUILD, r"belief\.mu0\[0\]: must be <= 10000000", _tiny("mu0: [0.5", "mu0: [1.0e+308")),
    "boundary 1e308": Case(BUILD, r"map\.boundary\[1\]\[0\]: must be <= 10000000", _tiny("[6, 0]", "[1.0e+308, 0]")),
    "range 10^400": Case(BUILD, r"sensor\.range: must be finite, got <an integer of 1329 bits>",
                         _tiny("range: 2.0", "range: " + "9" * 400)),
    "goal outside the map": Case(BUILD, r"goal: goal \(9\.5, 1\.0\) is not collision-free", _tiny("goal: [5.5", "goal: [9.5")),
    # ---- ROS maps
    "ros_map /dev/zero": Case(BUILD, r"bad\.yaml: map\.ros_map: '/dev/zero' is an absolute path",
                              _tiny("  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]", "  ros_map: /dev/zero")),
    "ros_map /etc/passwd": Case(BUILD, r"bad\.yaml: map\.ros_map: '/etc/passwd' is an absolute path; paths must be relative",
                                _tiny("  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]", "  ros_map: /etc/passwd")),
    "ros_map missing": Case(BUILD, r"map\.ros_map: cannot read 'gone\.yaml': No such file",
                            _tiny("  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]", "  ros_map: gone.yaml")),
    "ros_map alias bomb": Case(BUILD, r"map\.ros_map: cannot read 'map\.yaml': not valid YAML .*aliases expand",
                               _both(_ros("m.pgm"), _write("map.yaml", _bomb() + "image: m.pgm\n"))),
    "PGM truncated header": Case(BUILD, r"m\.pgm: truncated PGM header: no height", _ros("m.pgm", image_bytes=b"P5 100")),
    "PGM empty": Case(BUILD, r"m\.pgm: not a PGM image", _ros("m.pgm", image_bytes=b"")),
    "PGM truncated pixels": Case(BUILD, r"m\.pgm: truncated PGM: 10 bytes of pixel data, 10000 expected",
                                 _ros("m.pgm", image_bytes=b"P5 100 100 255\n" + b"\x00" * 10)),
    "PGM 10^10 pixels": Case(BUILD, r"m\.pgm: image of 100000 x 100000 pixels exceeds",
                             _ros("m.pgm", image_bytes=b"P5 100000 100000 255\n\x00")),
    "PNG garbage": Case(BUILD, r"m\.png: not a readable image", _ros("m.png", image_bytes=b"\x89PNG\r\n\x1a\nnope")),
    "image is a directory": Case(BUILD, r"image: not a regular file: 'img'",
                                 _both(_ros("img"), lambda w: (w / "img").mkdir())),
    "image is a device": Case(BUILD, r"map\.ros_map\(map\.yaml\)\.image: '/dev/null' is an absolute path", _ros("/dev/null")),
    # ---- options
    "--delta -1": Case(("build", "tiny.yaml", "-o", "D", "--delta", "-1"), r"planning\.delta: must be > 0, got -1"),
    "--delta nan": Case(("build", "tiny.yaml", "-o", "D", "--delta", "nan"), r"planning\.delta: must be finite, got nan"),
    "--delta 1e-7": Case(("build", "tiny.yaml", "-o", "D", "--delta", "1e-7"), r"planning\.delta: 1e-07 .*belief steps"),
    "--eta inf": Case(("build", "tiny.yaml", "-o", "D", "--eta", "inf"), r"planning\.eta: must be finite, got inf"),
    "--poses 0": Case(("build", "tiny.yaml", "-o", "D", "--poses", "0"), r"planning\.poses: must be >= 2, got 0"),
    "--delta abc (usage)": Case(("build", "tiny.yaml", "-o", "D", "--delta", "abc"), r"'abc' is not a valid float"),
    "unknown option (usage)": Case(("build", "tiny.yaml", "-o", "D", "--frobnicate"), r"No such option '--frobnicate'"),
    # ---- roadmap.json
    "roadmap missing": Case(("build", "tiny.yaml", "--roadmap", "gone.json", "-o", "D"), r"gone\.json: cannot read file"),
    "roadmap /dev/zero": Case(("build", "tiny.yaml", "--roadmap", "/dev/zero", "-o", "D"), r"zero: is a character device"),
    "roadmap not JSON": Case(RM, r"rm\.json: is not valid JSON", _write("rm.json", "{nope")),
    "roadmap 10^5-deep JSON": Case(RM, r"rm\.json: is not usable JSON: nested deeper",
                                   _write("rm.json", "[" * 100_000 + "]" * 100_000)),
    "roadmap duplicate node": Case(RM, r"rm\.json: nodes: node names: 'wp1' clashes with 'wp1'",
                                   _roadmap(_node(2, "name", "wp1"))),
    "roadmap node 1e308": Case(RM, r"rm\.json: nodes\[1\]\.x: must be a finite number", _roadmap(_node(1, "x", 1e308))),
    "roadmap node in a wall": Case(RM, r"roadmap: nodes\[1\]: node wp1 at \(2, 2\.9\) is not collision-free",
                                   _roadmap(_node(1, "y", 2.9))),
    "roadmap node name with newline": Case(RM, r"'wp1\\n' is not a valid PDDL identifier",
                                           _roadmap(_node(1, "name", "wp1\n"))),
    # ---- output directories
    "-o under a file": Case(("build", "tiny.yaml", "-o", "afile/D"), r"afile/D: cannot create the output directory: "
                            r"afile is not a directory", _write("afile", "x"), ("afile",)),
    "-o a dangling symlink": Case(("build", "tiny.yaml", "-o", "dangling"), r"dangling: is a dangling symbolic link",
                                  _symlink("dangling", "nowhere/at/all"), ("dangling",)),
    "-o a file (usage)": Case(("build", "tiny.yaml", "-o", "afile"), r"is a file", _write("afile", "x"), ("afile",)),
    # ---- validate
    "validate binary plan": Case(("validate", "D", "--plan", "bin.pddl"), r"bin\.pddl: is not UTF-8 text",
                                 _write("bin.pddl", b"\x00\xff\xfe" * 10)),
    "validate /dev/zero plan": Case(("validate", "D", "--plan", "/dev/zero"), r"Invalid value|is a character device"),
    "validate plan time 1e400": Case(("validate", "D", "--plan", "p.pddl"), r"p\.pddl: line 1: time must be a finite",
                                     _write("p.pddl", "1" + "0" * 400 + ".0: (goto_waypoint s wp1)\n")),
    "validate plan garbage line": Case(("validate", "D", "--plan", "p.pddl"), r"p\.pddl: line 1: not a plan line",
                                       _write("p.pddl", "x" * 100_000 + "\n")),
    "validate dir without a plan": Case(("validate", "D"), r"D/plan\.pddl: (cannot read|file not found|no plan)"),
    "validate PDDL mode /dev/zero": Case(("validate", "/dev/zero", "D/problem.pddl", "p.pddl"),
                                         r"/dev/zero: is a character device, not a PDDL file",
                                         _write("p.pddl", "0.0: (goto_waypoint s wp1)\n")),
    "validate PDDL mode binary domain": Case(("validate", "bin.pddl", "D/problem.pddl", "p.pddl"),
                                             r"bin\.pddl: is not UTF-8 text",
                                             _both(_write("bin.pddl", b"\xff\xfe\x00" * 4),
                                                   _write("p.pddl", "0.0: (goto_waypoint s wp1)\n"))),
    "validate not a directory": Case(("validate", "tiny.yaml"), r"tiny\.yaml: expected a build directory"),
    "validate --tolerance nan": Case(("validate", "D", "--plan", "p.pddl", "--tolerance", "nan"),
                                     r"--tolerance.*must be a finite number > 0 and >= 1e-06, got nan",
                                     _write("p.pddl", "0.0: (goto_waypoint s wp1)\n")),
    "validate --tolerance 1e-300": Case(("validate", "D", "--plan", "p.pddl", "--tolerance", "1e-300"), r"got 1e-300",
                                        _write("p.pddl", "0.0: (goto_waypoint s wp1)\n")),
    "validate --step 1e-300": Case(("validate", "D", "--plan", "p.pddl", "--step", "1e-300"),
                                   r"--step.*>= 0\.0001, got 1e-300", _write("p.pddl", "0.0: (goto_waypoint s wp1)\n")),
    "validate --k-sigma inf": Case(("validate", "D", "--plan", "p.pddl", "--k-sigma", "inf"), r"got inf",
                                   _write("p.pddl", "0.0: (goto_waypoint s wp1)\n")),
    "validate names.json without keys": Case(("validate", "D", "--plan", "p.pddl"), r"names\.json: scenario\.path is "
                                             r"missing", _both(_write("p.pddl", "0.0: (goto_waypoint s wp1)\n"),
                                                               _write("D/names.json", '{"format": 1}'))),
    "validate names.json format 7": Case(("validate", "D", "--plan", "p.pddl"), r"names\.json: format must be 1, got 7",
                                         _both(_write("p.pddl", "0.0: (goto_waypoint s wp1)\n"),
                                               _write("D/names.json", '{"format": 7}'))),
    # ---- plot
    "plot --k-sigma inf": Case(("plot", "D", "-k", "inf"), r"got inf"),
    "plot binary plan": Case(("plot", "D", "--plan", "bin.pddl"), r"bin\.pddl: is not UTF-8 text",
                             _write("bin.pddl", b"\x00\xff\xfe" * 10)),
    # (plot D without a plan draws the map, exit 0: tests/test_outputs_contract.py)
    "plot a plan file that is not there": Case(("plot", "D", "--plan", "none.pddl"), r"none\.pddl: no plan"),
    # ---- sample
    "sample -o a dangling symlink": Case(("sample", "tiny.yaml", "-o", "dangling"), r"dangling: is a dangling symbolic link",
                                         _symlink("dangling", "nowhere"), ("dangling",)),
    # ---- solve: options and inputs refused before anything runs or is written
    "solve --timeout -1": Case(("solve", "D", "--timeout", "-1"), r"--timeout.*must be a finite number of seconds > 0, "
                                                                 r"got -1"),
    "solve --timeout inf": Case(("solve", "D", "--timeout", "inf"), r"got inf"),
    "solve --timeout nan": Case(("solve", "D", "--timeout", "nan"), r"got nan"),
    "solve --timeout 0 exact": Case(("solve", "D", "--timeout", "0", "--planner", "exact"), r"got 0"),
    "solve scenario --timeout -1": Case(("solve", "tiny.yaml", "-o", "NEW", "--timeout", "-1"), r"got -1", None,
                                        ("NEW",)),
    "solve --memory-mb 0": Case(("solve", "D", "--memory-mb", "0"), r"--memory-mb.*must be an integer of MiB >= 16, got 0"),
    "solve made-up ENHSP flag": Case(("solve", "D", "--params", "-frobnicate 3"),
                                     r"params: '-frobnicate' is not an ENHSP option"),
    "solve ENHSP flag without value": Case(("solve", "D", "--params", "-planner"), r"params: -planner needs a value"),
    "solve ENHSP file flag": Case(("solve", "D", "--params", "-o other.pddl"), r"params: -o is set by tmpgen"),
    "solve --delta differs": Case(("solve", "D", "--delta", "0.5"), r"--delta 0\.5 differs from the compiled delta 1"),
    "solve --poses with a build": Case(("solve", "D", "--poses", "9"), r"--poses 9: built files have their roadmap"),
    "solve three inputs": Case(("solve", "a", "b", "c"), r"got 3 paths"),
    "solve scenario without -o": Case(("solve", "tiny.yaml"), r"a scenario needs -o DIR"),
    "solve neither scenario nor dir": Case(("solve", "nowhere.txt"), r"not a scenario \(\.yaml\) nor a build directory"),
    "solve scenario alias bomb": Case(("solve", "bad.yaml", "-o", "D"), r"aliases expand to more than",
                                      _write("bad.yaml", _bomb() + TINY)),
    "solve scenario delta 1e-7": Case(("solve", "tiny.yaml", "-o", "D", "--delta", "1e-7"), r"belief steps"),
    "solve names.json a list": Case(("solve", "D"), r"names\.json: the names file must hold a JSON object",
                                    _write("D/names.json", "[1, 2]")),
    "solve names.json deep": Case(("solve", "D"), r"names\.json: the names file is not usable JSON: nested deeper",
                                  _write("D/names.json", "[" * 10_000 + "]" * 10_000)),
    "solve names.json binary": Case(("solve", "D"), r"names\.json: the names file is not UTF-8 text",
                                    _write("D/names.json", b"\xff\xfe\x00")),
    "solve domain /dev/zero": Case(("solve", "/dev/zero", "D/problem.pddl", "-o", "OUT"),
                                   r"domain file '/dev/zero': is a character device", None, ("D", "OUT")),
    "solve binary problem": Case(("solve", "D/domain.pddl", "bin.pddl", "-o", "OUT"), r"bin\.pddl': is not UTF-8 text",
                                 _write("bin.pddl", b"\x00\xff" * 8), ("D", "OUT")),
    "solve domain/problem name mismatch": Case(
        ("solve", "D/domain.pddl", "other/problem.pddl", "-o", "OUT"),
        r"problem\.pddl: \(:domain elsewhere\) does not name the domain of D/domain\.pddl \(tiny\)",
        _write("other/problem.pddl", "(define (problem p) (:domain elsewhere) (:init) (:goal (and)))\n"), ("D", "OUT")),
    "solve -o under a file": Case(("solve", "D", "-o", "afile/out"), r"afile/out: cannot create the output directory: "
                                  r"afile is not a directory", _write("afile", "x"), ("D", "afile")),
}


# ---- issue 22, paths: path policy, bundled extends, content never quoted, sanitised output, nan/extends field naming
SECRET = "root:x:0:0:SECRET-TOKEN-0123456789:/root:/bin/bash\n"  # a file's text no message may quote
OUTSIDE = r"paths must be relative and stay inside it \(docs/scenario\.md, Paths\)$"
BOUNDARY = "  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]"


def _outside(name: str = "secret.txt") -> Callable[[Path], None]:
    """``SECRET`` in a file outside the working directory ``w`` (beside it, in the test's tmp_path)."""
    return lambda w: (w.parent / name).write_text(SECRET)


def _ros_at(ros_map: str) -> Callable[[Path], None]:
    return _tiny(BOUNDARY, f"  ros_map: {ros_map}")


def _map_yaml(image: str, name: str = "map.yaml") -> Callable[[Path], None]:
    return _both(_write(name, f"image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\n"), _ros_at(name))


CASES.update({
    # extends: the path policy (tmpgen.inputs.resolve_inside)
    "extends ../../../..": Case(BUILD, r"^Error: bad\.yaml: extends: '\.\./\.\./\.\./\.\./\.\./etc/passwd' is outside "
                                r"the scenario's folder; " + OUTSIDE,
                                _write("bad.yaml", "extends: ../../../../../etc/passwd\n")),
    "extends ../ a file beside the folder": Case(BUILD, r"extends: '\.\./secret\.txt' is outside the scenario's folder",
                                                 _both(_outside(), _write("bad.yaml", "extends: ../secret.txt\n"))),
    "extends a symlink out": Case(BUILD, r"extends: 'base\.yaml' is outside the scenario's folder "
                                  r"\(through a symbolic link\); " + OUTSIDE,
                                  _both(_outside(), lambda w: os.symlink(w.parent / "secret.txt", w / "base.yaml"),
                                        _write("bad.yaml", "extends: base.yaml\n"))),
    "extends through a symlinked folder": Case(BUILD, r"extends: 'etc/passwd' is outside .*\(through a symbolic link\)",
                                               _both(_symlink("etc", "/etc"), _write("bad.yaml", "extends: etc/passwd\n"))),
    "extends a FIFO in the folder": Case(BUILD, r"^Error: bad\.yaml: extends: 'base\.yaml' is a FIFO, not a scenario file$",
                                         _both(_fifo("base.yaml"), _write("bad.yaml", "extends: base.yaml\n"))),
    "extends a directory in the folder": Case(BUILD, r"^Error: bad\.yaml: extends: 'sub' is a directory, not a "
                                              r"scenario file$",
                                              _both(lambda w: (w / "sub").mkdir(), _write("bad.yaml", "extends: sub\n"))),
    "extends a text file (not quoted)": Case(BUILD, r"^Error: secret\.txt: the top level must be a mapping of fields, "
                                             r"got a string of 50 characters$",
                                             _both(_write("secret.txt", SECRET), _write("bad.yaml", "extends: secret.txt\n"))),
    "extends a bundled name": Case(BUILD, r"^Error: bad\.yaml: sensor\.range: must be > 0, got -1$",
                                   _write("bad.yaml", "extends: office\nsensor: {range: -1}\n")),
    "extends an unknown bare name": Case(BUILD, r"extends: 'offfice' is neither a file in the folder nor a bundled "
                                         r"scenario \(did you mean 'office'\?",
                                         _write("bad.yaml", "extends: offfice\n")),
    "extends an empty string": Case(BUILD, r"extends: must be the path of a scenario file or a bundled name, got ''",
                                    _write("bad.yaml", "extends: ''\n")),
    "scenario a text file (not quoted)": Case(BUILD, r"^Error: bad\.yaml: the top level must be a mapping of fields, "
                                              r"got a string of 50 characters$", _write("bad.yaml", SECRET)),
    # map.ros_map and its image
    "ros_map ../../../..": Case(BUILD, r"bad\.yaml: map\.ros_map: '\.\./\.\./\.\./\.\./etc/passwd' is outside the scenario's folder",
                                _ros_at("../../../../etc/passwd")),
    "ros_map a symlink out": Case(BUILD, r"map\.ros_map: 'map\.yaml' is outside .*\(through a symbolic link\)",
                                  _both(_outside(), lambda w: os.symlink(w.parent / "secret.txt", w / "map.yaml"),
                                        _ros_at("map.yaml"))),
    "ros_map a FIFO": Case(BUILD, r"^Error: bad\.yaml: map\.ros_map: 'map\.yaml' is a FIFO, not a map_server \.yaml file$",
                           _both(_fifo("map.yaml"), _ros_at("map.yaml"))),
    "ros_map a directory": Case(BUILD, r"map\.ros_map: 'maps' is a directory, not a map_server \.yaml file",
                                _both(lambda w: (w / "maps").mkdir(), _ros_at("maps"))),
    "ros_map a text file (not quoted)": Case(BUILD, r"^Error: bad\.yaml: map\.ros_map\(map\.yaml\): the top level must be a "
                                             r"mapping of fields, got a string of 50 characters$",
                                             _both(_write("map.yaml", SECRET), _ros_at("map.yaml"))),
    "ros_map a list": Case(BUILD, r"map\.ros_map\(map\.yaml\): the top level must be a mapping of fields, got a list of 2 "
                           r"items$", _both(_write("map.yaml", "[1, 2]\n"), _ros_at("map.yaml"))),
    "image /etc/passwd": Case(BUILD, r"map\.ros_map\(map\.yaml\)\.image: '/etc/passwd' is an absolute path; paths "
                              r"must be relative",
                              _map_yaml("/etc/passwd")),
    "image ../../../..": Case(BUILD, r"map\.ros_map\(map\.yaml\)\.image: '\.\./\.\./\.\./\.\./etc/passwd' is outside",
                              _map_yaml("../../../../etc/passwd")),
    "image ../.. out of the scenario's folder": Case(BUILD, r"map\.ros_map\(m\.yaml\)\.image: '\.\./\.\./m\.pgm' is "
                                                     r"outside the scenario's folder; " + OUTSIDE,
                                                     _both(_write("maps/m.yaml", "image: ../../m.pgm\nresolution: 0.05\n"
                                                                                 "origin: [0, 0, 0]\n"),
                                                           lambda w: (w.parent / "m.pgm").write_bytes(b"P5 1 1 255\n\x00"),
                                                           _ros_at("maps/m.yaml"))),
    "image a symlink out": Case(BUILD, r"image: 'm\.pgm' is outside .*\(through a symbolic link\)",
                                _both(_outside(), lambda w: os.symlink(w.parent / "secret.txt", w / "m.pgm"),
                                      _map_yaml("m.pgm"))),
    "PGM header token (not quoted)": Case(BUILD, r"^Error: m\.pgm: PGM width must be a positive integer of at most 9 "
                                          r"digits, got a token of 12 bytes$",
                                          _ros("m.pgm", image_bytes=b"P5 SECRET-TOKEN 2 255\n")),
    "PGM magic (not quoted)": Case(BUILD, r"^Error: m\.pgm: not a PGM image \(it does not start with P5 or P2\)$",
                                   _ros("m.pgm", image_bytes=SECRET.encode())),
    # numbers: non-finite and overflowing values refused at load with file and field
    "noise nan": Case(BUILD, r"^Error: bad\.yaml: robot\.noise\.trans: must be finite, got nan$",
                      _tiny("trans: 0.004", "trans: .nan")),
    "noise -inf": Case(BUILD, r"^Error: bad\.yaml: robot\.noise\.drift: must be finite, got -inf$",
                       _tiny("drift: 0.0015", "drift: -.inf")),
    "noise 1e300": Case(BUILD, r"^Error: bad\.yaml: robot\.noise\.trans: must be <= 10000, got 1e\+300$",
                        _tiny("trans: 0.004", "trans: 1.0e+300")),
    "drift 1e3": Case(BUILD, r"^Error: bad\.yaml: robot\.noise\.drift: must be <= 10, got 1000$",
                      _tiny("drift: 0.0015", "drift: 1000.0")),
    "range_std 1e-300": Case(BUILD, r"^Error: bad\.yaml: sensor\.range_std: must be >= 0\.001, got 1e-300$",
                             _tiny("range_std: 0.05", "range_std: 1.0e-300")),
    "bearing_std 1e300": Case(BUILD, r"^Error: bad\.yaml: sensor\.bearing_std_deg: must be <= 1000000, got 1e\+300$",
                              _tiny("bearing_std_deg: 2.0", "bearing_std_deg: 1.0e+300")),
    "k_sigma 1e300": Case(BUILD, r"^Error: bad\.yaml: safety\.k_sigma: must be <= 100, got 1e\+300$",
                          _write("bad.yaml", TINY + "safety: {k_sigma: 1.0e+300}\n")),
    "battery k 1e300": Case(BUILD, r"^Error: bad\.yaml: battery\.k: 1e\+300 makes the discharge factor exp\(k t\) overflow",
                            _write("bad.yaml", TINY + "battery: {charge: 90, k: 1.0e+300}\n")),
    "landmark x nan": Case(BUILD, r"^Error: bad\.yaml: landmarks\[0\]\.x: must be finite, got nan$",
                           _tiny("x: 3.0", "x: .nan")),
    "1.0e300 read as text": Case(BUILD, r"sensor\.range: must be a number, got '1\.0e300' \(YAML reads 1\.0e300 as text: "
                                 r"write 1\.0e\+300\)$", _tiny("range: 2.0", "range: 1.0e300")),
    "roadmap a JSON string (not quoted)": Case(RM, r"^Error: rm\.json: the top level must be a JSON object, got a string "
                                               r"of 51 characters$", _write("rm.json", '"' + SECRET[:-1] + '\\n"')),
})

# ---- issue 22, sweep: sweep and the Dask cluster: signals, --scheduler, cells keyed by content, grid paths
# (a --scheduler on a service that is not Dask's, and the stop signals: tests/test_sweep_faults.py)
_SWEEP = _write("s.yaml", "runs: 0\ngrid: {scenario: tiny.yaml, planner: exact}\n")
CASES.update({
    "sweep-scheduler-not-an-address": Case(
        ("sweep", "s.yaml", "-o", "S", "--scheduler", "localhost"),
        r"^Error: --scheduler: must be an address like tcp://HOST:PORT \(PORT 1-65535\), got 'localhost'$",
        _SWEEP, ("D", "S")),
    "sweep-scheduler-port-out-of-range": Case(
        ("sweep", "s.yaml", "-o", "S", "--scheduler", "tcp://127.0.0.1:65536"),
        r"^Error: --scheduler: must be an address like tcp://HOST:PORT \(PORT 1-65535\), got 'tcp://127\.0\.0\.1:65536'$",
        _SWEEP, ("D", "S")),
    "sweep-scheduler-refused": Case(
        ("sweep", "s.yaml", "-o", "S", "--scheduler", "tcp://127.0.0.1:9"),
        r"^Error: --scheduler tcp://127\.0\.0\.1:9: cannot connect: Connection refused$", _SWEEP, ("D", "S")),
    "simulate-scheduler-not-an-address": Case(
        ("simulate", "D", "--scheduler", "tcp://127.0.0.1:port"),
        r"^Error: --scheduler: must be an address like tcp://HOST:PORT \(PORT 1-65535\), got 'tcp://127\.0\.0\.1:port'$"),
    "simulate-scheduler-refused": Case(
        ("simulate", "D", "--scheduler", "tcp://127.0.0.1:9"),
        r"^Error: --scheduler tcp://127\.0\.0\.1:9: cannot connect: Connection refused$"),
    "sweep-serial-with-scheduler": Case(
        ("sweep", "s.yaml", "-o", "S", "--serial", "--scheduler", "tcp://127.0.0.1:9"),
        r"^Error: --serial runs without Dask: drop --scheduler/--workers/--threads$", _SWEEP, ("D", "S")),
    # grid paths: inside the sweep file's folder (tmpgen.inputs.resolve_inside), refused before anything runs
    "sweep-grid-scenario-absolute": Case(
        ("sweep", "s.yaml", "-o", "S"),
        r"^Error: s\.yaml: grid\.scenario: '/etc/passwd' is an absolute path; paths must be relative and stay inside "
        r"the sweep file's folder \(docs/scenario\.md, Paths\)$",
        _write("s.yaml", "grid: {scenario: /etc/passwd}\n"), ("D", "S")),
    "sweep-grid-scenario-escape": Case(
        ("sweep", "s.yaml", "-o", "S"),
        r"^Error: s\.yaml: grid\.scenario\[1\]: '\.\./D/\.\./\.\./tiny\.yaml' is outside the sweep file's folder; paths "
        r"must be relative and stay inside it",
        _write("s.yaml", "grid: {scenario: [corridor, ../D/../../tiny.yaml]}\n"), ("D", "S")),
    "sweep-grid-scenario-symlink-escape": Case(
        ("sweep", "s.yaml", "-o", "S"),
        r"^Error: s\.yaml: grid\.scenario: 'link\.yaml' is outside the sweep file's folder \(through a symbolic link\)",
        _both(_write("s.yaml", "grid: {scenario: link.yaml}\n"), _symlink("link.yaml", "/etc/passwd")), ("D", "S")),
    "sweep-grid-scenario-not-a-string": Case(
        ("sweep", "s.yaml", "-o", "S"),
        r"^Error: s\.yaml: grid\.scenario: must be a str, got \{'path': 'tiny\.yaml'\}$",
        _write("s.yaml", "grid: {scenario: {path: tiny.yaml}}\n"), ("D", "S")),
})

# ---- issue 22, resources: Java heap, plan-length cap, --java, planner grandchildren, planner output
# (the fake planners of this area, and the heap's memory status (exit 3), are in tests/test_resources_planner.py)
def _long_plan(name: str, steps: int, line: bytes = b"0.000000: (goto_waypoint s wp1)\n") -> Callable[[Path], None]:
    return _write(name, line * steps)


def _plain_file(name: str) -> Callable[[Path], None]:
    def setup(w: Path) -> None:
        (w / name).write_text("#!/bin/sh\necho hi\n")
        (w / name).chmod(0o644)
    return setup


CASES.update({
    "validate plan of 10^6 actions (task cap, before parsing)": Case(
        ("validate", "D", "--plan", "long.pddl"), r"long\.pddl: the plan has 1000000 steps, more than this task's limit "
                                                  r"of 21$", _long_plan("long.pddl", 10**6)),
    "validate plan one step above the task's step bound": Case(
        ("validate", "D", "--plan", "p.pddl"), r"p\.pddl: the plan has 22 steps, more than this task's limit of 21$",
        _long_plan("p.pddl", 22)),
    "validate PDDL mode: the plan's length is checked before the PDDL": Case(
        ("validate", "/dev/zero", "D/problem.pddl", "long.pddl"),
        r"long\.pddl: the plan has 1000000 steps, more than the limit of 100000$", _long_plan("long.pddl", 10**6)),
    "validate plan of 2 * 10^6 blank lines": Case(
        ("validate", "D", "--plan", "blank.pddl"), r"blank\.pddl: the plan file has 2000000 lines, more than the limit of "
                                                   r"1000000$", _long_plan("blank.pddl", 2 * 10**6, b"\n")),
    "plot --plan of 10^6 actions": Case(
        ("plot", "D", "--plan", "long.pddl"), r"long\.pddl: the plan has 1000000 steps, more than this task's limit of 21$",
        _long_plan("long.pddl", 10**6)),
    "solve --java ./missing (relative, from the current directory)": Case(
        ("solve", "D", "--java", "./missing"), r"--java.*java: '\./missing' is not an executable file \(no such file\)"),
    "solve --java not executable": Case(
        ("solve", "D", "--java", "./plain.sh"), r"java: '\./plain\.sh' is not an executable file \(not executable\)",
        _plain_file("plain.sh")),
    "solve --java a directory": Case(("solve", "D", "--java", "./D"), r"java: '\./D' is not an executable file \(a directory\)"),
    "solve --java not on PATH": Case(("solve", "D", "--java", "no-such-java-here"),
                                     r"java: 'no-such-java-here' is not an executable file \(not found on PATH\)"),
    "solve scenario --java missing, before the build": Case(
        ("solve", "tiny.yaml", "-o", "NEW", "--java", "/nowhere/java"),
        r"java: '/nowhere/java' is not an executable file \(no such file\)", None, ("NEW",)),
})

# ---- issue 22, outputs: the output-set contract: simulate, sample, publish, plot, bench, -o
_OTHER_ROADMAP = _both(_roadmap(_node(1, "theta", 0.5)), lambda w: shutil.copy(w / "rm.json", w / "D/roadmap.json"),
                       _write("D/plan.pddl", "0.000: (goto_waypoint s wp1) [1.5]\n"))
CASES.update({
    # a target of the set that cannot be replaced: refused before the planner runs, nothing replaced
    "solve into a plan.pddl directory": Case(("solve", "D"), r"D/plan\.pddl: cannot publish the outputs: it is a "
                                             r"directory", lambda w: (w / "D/plan.pddl").mkdir()),
    "solve scenario into a result.json directory": Case(("solve", "tiny.yaml", "-o", "D"),
                                                        r"D/result\.json: cannot publish the outputs: it is a directory",
                                                        lambda w: (w / "D/result.json").mkdir()),
    "build over a names.json directory": Case(("build", "tiny.yaml", "-o", "D"),
                                              r"D/names\.json: cannot publish the outputs: it is a directory",
                                              lambda w: ((w / "D/names.json").unlink(), (w / "D/names.json").mkdir())),
    # one roadmap per directory: roadmap.json that is not the build's (names.json's) is refused
    "validate another roadmap.json": Case(("validate", "D"), r"D/roadmap\.json: not the roadmap this build was "
                                          r"compiled from", _OTHER_ROADMAP),
    "plot another roadmap.json": Case(("plot", "D"), r"D/roadmap\.json: not the roadmap this build was compiled from",
                                      _OTHER_ROADMAP),
    "simulate another roadmap.json": Case(("simulate", "D", "--runs", "5"), r"D/roadmap\.json: not the roadmap this "
                                          r"build was compiled from", _OTHER_ROADMAP),
    "plot an unsolved build, roadmap.json another": Case(("plot", "D"), r"D/roadmap\.json: not the roadmap",
                                                        _both(_roadmap(_node(1, "theta", 0.5)),
                                                              lambda w: shutil.copy(w / "rm.json", w / "D/roadmap.json"))),
    "simulate a missing directory": Case(("simulate", "nothing"), r"nothing: not a directory", None, ("nothing",)),
})

# ---- issue 22, api: the Python API and typed errors
CASES.update({
    # the CLI's option checks are the API's (tmpgen.arguments): the same words, after the flag
    "api: solve --memory-mb 15": Case(("solve", "D", "--memory-mb", "15"),
                                      r"--memory-mb.*must be an integer of MiB >= 16, got 15 \(see"),
    "api: solve scenario --memory-mb -1": Case(("solve", "tiny.yaml", "-o", "NEW", "--memory-mb", "-1"),
                                               r"--memory-mb.*must be an integer of MiB >= 16, got -1 \(see", None, ("NEW",)),
    "api: solve --memory-mb 1.5": Case(("solve", "D", "--memory-mb", "1.5"), r"--memory-mb.*'1\.5' is not a valid integer"),
    "api: solve --timeout 0": Case(("solve", "D", "--timeout", "0"),
                                   r"--timeout.*must be a finite number of seconds > 0, got 0\.0 \(see"),
    "api: bench --timeout -1": Case(("bench", "--smoke", "-o", "NEW/results.md", "--timeout", "-1"),
                                    r"--timeout.*must be a finite number of seconds > 0, got -1\.0 \(see", None, ("NEW",)),
    "api: validate --step 1e-9": Case(("validate", "D", "--step", "1e-9"),
                                      r"--step.*must be a finite number of metres > 0 and >= 0\.0001, got 1e-09 \(see"),
})

# ---- issue 24, execution in the verdict: the execution check's options, refused before anything runs
CASES.update({
    "execute: solve --runs 0": Case(("solve", "D", "--runs", "0"), r"'--runs'.*must be an integer >= 1, got 0 \(see"),
    "execute: solve scenario --runs -5": Case(("solve", "tiny.yaml", "-o", "NEW", "--runs", "-5"),
                                              r"'--runs'.*must be an integer >= 1, got -5 \(see", None, ("NEW",)),
    "execute: solve --runs 2e6": Case(("solve", "D", "--runs", "2000000"),
                                      r"'--runs'.*must be an integer >= 1 and <= 1000000, got 2000000"),
    "execute: solve --promise 0": Case(("solve", "D", "--promise", "0"),
                                       r"'--promise'.*must be a probability in \(0, 1\], got 0\.0"),
    "execute: solve --seed -1": Case(("solve", "D", "--seed", "-1"), r"'--seed'.*must be an integer >= 0, got -1"),
    "execute: validate --runs 0": Case(("validate", "D", "--runs", "0"), r"'--runs'.*must be an integer >= 1, got 0"),
    "execute: validate --promise 1.5": Case(("validate", "D", "--promise", "1.5"),
                                            r"'--promise'.*must be a probability in \(0, 1\], got 1\.5"),
})


def test_catalogue_is_large_enough() -> None:
    assert len(CASES) >= 60


def _prepare(w: Path, built: Path) -> None:
    shutil.copytree(built / "D", w / "D")
    (w / "tiny.yaml").write_text(TINY)


def _check(res, case: Case) -> None:  # type: ignore[no-untyped-def]
    import re

    lines = res.stderr.splitlines()
    assert res.exit_code == 1, (res.exit_code, res.output)
    assert "Traceback" not in res.output, res.output
    assert len(lines) == 1 and lines[0].startswith("Error: "), res.stderr
    assert len(lines[0]) < 600, lines[0][:300]
    assert re.search(case.message, lines[0]), lines[0]


@pytest.mark.parametrize("case", list(CASES.values()), ids=list(CASES))
def test_fault(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch, case: Case) -> None:
    w = tmp_path / "w"
    w.mkdir()
    _prepare(w, built)
    if case.setup is not None:
        case.setup(w)
    before = {name: snapshot(w / name) for name in case.watch}
    monkeypatch.chdir(w)
    res = CliRunner().invoke(cli, list(case.args))
    _check(res, case)
    assert {name: snapshot(w / name) for name in case.watch} == before
    assert not [p for p in w.rglob("*.tmp")], "temporary files left behind"


# --------------------------------------------------------------------------- real file-system faults


@pytest.fixture
def tmpfs(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A 256 kB tmpfs at tmp_path/fs (root only; skipped with the reason otherwise)."""
    mnt = tmp_path / "fs"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root and mount(8)")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def fill(fs: Path) -> None:
    """Fill the file system ``fs`` to the last byte."""
    fd = os.open(fs / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        for size in (65536, 4096, 512, 64, 1):
            try:
                while True:
                    os.write(fd, b"\0" * size)
            except OSError:
                pass
    finally:
        os.close(fd)


def test_full_disk_build(tmpfs: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The tmpfs filled up to a few bytes: the build fails with one line, no temp file, no partial set."""
    (tmpfs / "tiny.yaml").write_text(TINY)
    fill(tmpfs)
    monkeypatch.chdir(tmpfs)
    res = CliRunner().invoke(cli, ["build", str(tmpfs / "tiny.yaml"), "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                                   "-o", "D"])
    assert res.exit_code == 1, res.output
    assert res.stderr.count("\n") == 1 and "No space left on device" in res.stderr, res.stderr
    assert snapshot(tmpfs / "D") is None  # created by the run, removed again: nothing half-written
    assert not list(tmpfs.rglob("*.tmp"))


def test_full_disk_keeps_the_previous_build(tmpfs: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmpfs / "tiny.yaml").write_text(TINY)
    monkeypatch.chdir(tmpfs)
    args = ["build", "tiny.yaml", "--roadmap", str(GOLDEN / "tiny_roadmap.json"), "-o", "D"]
    assert CliRunner().invoke(cli, args).exit_code == 0
    before = snapshot(tmpfs / "D")
    fill(tmpfs)
    res = CliRunner().invoke(cli, [*args, "--eta", "0.5"])  # a different build: every file changes
    assert res.exit_code == 1 and "No space left on device" in res.stderr, res.output
    assert snapshot(tmpfs / "D") == before
    assert not list(tmpfs.rglob("*.tmp"))


def test_read_only_file_system(tmpfs: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmpfs / "tiny.yaml").write_text(TINY)
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    monkeypatch.chdir(tmpfs)
    res = CliRunner().invoke(cli, ["build", "tiny.yaml", "--roadmap", str(GOLDEN / "tiny_roadmap.json"), "-o", "D"])
    assert res.exit_code == 1 and res.stderr.count("\n") == 1, res.output
    assert "D: cannot create the output directory: Read-only file system" in res.stderr


def test_locked_directory_is_refused(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A directory another run holds (flock) is refused before anything is read or written."""
    import fcntl

    _prepare(tmp_path, built)
    before = snapshot(tmp_path / "D")
    fd = os.open(tmp_path / "D", os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        monkeypatch.chdir(tmp_path)
        res = CliRunner().invoke(cli, ["build", "tiny.yaml", "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                                       "-o", "D", "--eta", "0.5"])
    finally:
        os.close(fd)
    assert res.exit_code == 1 and "D: another tmpgen run is writing into this directory" in res.stderr, res.output
    assert snapshot(tmp_path / "D") == before


def test_outputs_keep_the_umask(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "tiny.yaml").write_text(TINY)
    monkeypatch.chdir(tmp_path)
    old = os.umask(0o022)
    try:
        res = CliRunner().invoke(cli, ["build", "tiny.yaml", "--roadmap", str(GOLDEN / "tiny_roadmap.json"), "-o", "D"])
    finally:
        os.umask(old)
    assert res.exit_code == 0, res.output
    modes = {p.name: p.stat().st_mode & 0o777 for p in (tmp_path / "D").iterdir()}
    assert modes and set(modes.values()) == {0o644}, modes


def test_rebuild_replaces_the_whole_set(tmp_path: Path, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A new build removes the old ground/ files, plan, result and plots made from the old build."""
    _prepare(tmp_path, built)
    d = tmp_path / "D"
    for stale in ("plan.pddl", "result.json", "enhsp.log", "plan.png", "trace.svg", "simulate.json"):
        (d / stale).write_text("stale\n")
    (d / "ground").mkdir()
    (d / "ground" / "domain.pddl").write_text("stale\n")
    (d / "notes.txt").write_text("mine\n")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["build", "tiny.yaml", "--roadmap", str(GOLDEN / "tiny_roadmap.json"), "-o", "D"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in d.iterdir()) == ["domain.pddl", "names.json", "notes.txt", "problem.pddl",
                                                    "roadmap.json"]


def test_full_disk_solve_keeps_the_build(tmpfs: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A solve whose results cannot be written: one line, exit 1, no plan.pddl without result.json."""
    from tmpgen.planners.runner import find_java

    try:
        find_java()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"no Java: {exc}")
    (tmpfs / "tiny.yaml").write_text(TINY)
    monkeypatch.chdir(tmpfs)
    assert CliRunner().invoke(cli, ["build", "tiny.yaml", "--roadmap", str(GOLDEN / "tiny_roadmap.json"),
                                    "-o", "D"]).exit_code == 0
    before = snapshot(tmpfs / "D")
    fill(tmpfs)
    res = CliRunner().invoke(cli, ["solve", "D"])
    assert res.exit_code == 1 and res.stderr.count("\n") == 1, res.output
    assert "No space left on device" in res.stderr and "Traceback" not in res.output
    assert snapshot(tmpfs / "D") == before
    assert not list(tmpfs.rglob("*.tmp"))


def test_full_tmpdir(tmpfs: Path, built: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """TMPDIR full: ENHSP's input files cannot be written; one line, exit 1, the directory unchanged."""
    import tempfile

    _prepare(tmp_path, built)
    before = snapshot(tmp_path / "D")
    fill(tmpfs)
    monkeypatch.setattr(tempfile, "tempdir", str(tmpfs))
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["solve", "D"])
    assert res.exit_code == 1 and res.stderr.count("\n") == 1, res.output
    assert re.search(r"cannot (write ENHSP's input files to|use the temporary directory) .*No space left on device",
                     res.stderr), res.stderr
    assert snapshot(tmp_path / "D") == before
