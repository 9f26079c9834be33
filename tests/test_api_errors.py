"""The Python API's errors (issue 22, api): wrong types and out-of-range numbers at the entry of
every public function are typed ``TmpgenError``s with a stdlib mixin and a one-line message naming
the function, the argument, what it takes and what it got; the CLI refuses the same options in the
same words; the errors are exported; unified-planning's credits banner prints at most once; Python
run from a checkout that is not installed says what to do."""

from __future__ import annotations

import inspect
import io
import math
import os
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

import tmpgen
from tmpgen.cli import cli
from tmpgen.errors import ArgumentError, CompileError, OptionError, TmpgenError
from tmpgen.plan import Plan
from tmpgen.roadmap.roadmap import Roadmap

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"


@pytest.fixture(scope="module")
def compiled() -> Any:
    """The tiny task (hand-made roadmap, no chance rows: cheap to compile)."""
    scenario = tmpgen.load_scenario(GOLDEN / "tiny.yaml")
    return tmpgen.compile(scenario, roadmap=Roadmap.read(GOLDEN / "tiny_roadmap.json"),
                          options=tmpgen.CompileOptions(chance=False))


@dataclass(frozen=True)
class Bad:
    """One wrong call: ``call(compiled)`` must raise ``error`` (a TmpgenError and ``mixin``) whose
    message matches ``message`` (``re.fullmatch``: the whole line)."""

    function: str
    call: Callable[[Any], Any]
    error: type[TmpgenError]
    message: str

    @property
    def mixin(self) -> type[Exception]:
        return {ArgumentError: TypeError, OptionError: ValueError, CompileError: ValueError}[self.error]


NAN = float("nan")
T = tmpgen
BAD: dict[str, Bad] = {
    # load_scenario
    "load_scenario(123)": Bad("load_scenario", lambda c: T.load_scenario(123), ArgumentError,
                              r"load_scenario: path: expected a scenario path or a bundled name, got int 123"),
    "load_scenario(None)": Bad("load_scenario", lambda c: T.load_scenario(None), ArgumentError,
                               r"load_scenario: path: expected a scenario path or a bundled name, got None"),
    # compile
    "compile(None)": Bad("compile", lambda c: T.compile(None), ArgumentError,
                         r"compile: scenario: expected a Scenario \(tmpgen\.load_scenario\), got None"),
    "compile('corridor')": Bad("compile", lambda c: T.compile("corridor"), ArgumentError,
                               r"compile: scenario: expected a Scenario \(tmpgen\.load_scenario\), got str 'corridor'"),
    "compile(options='numeric')": Bad("compile", lambda c: T.compile(c.scenario, options="numeric"), ArgumentError,
                                      r"compile: options: expected a CompileOptions, got str 'numeric'"),
    "compile(roadmap=3)": Bad("compile", lambda c: T.compile(c.scenario, roadmap=3), ArgumentError,
                              r"compile: roadmap: expected a Roadmap or None, got int 3"),
    "CompileOptions(flavour=3)": Bad("CompileOptions", lambda c: T.CompileOptions(flavour=3), CompileError,
                                     r"flavour: must be one of pddl\+, numeric, got 3"),
    # solve
    "solve(None)": Bad("solve", lambda c: T.solve(None), ArgumentError,
                       r"solve: compiled_or_paths: expected a Compiled, a build directory or \(domain, problem\) "
                       r"paths, got None"),
    "solve((1, 2))": Bad("solve", lambda c: T.solve((1, 2)), ArgumentError,
                         r"solve: compiled_or_paths: .*, got tuple \(1, 2\)"),
    "solve(timeout=-1)": Bad("solve", lambda c: T.solve(c, timeout=-1), OptionError,
                             r"solve: timeout: must be a finite number of seconds > 0, got -1"),
    "solve(timeout=0)": Bad("solve", lambda c: T.solve(c, timeout=0), OptionError,
                            r"solve: timeout: must be a finite number of seconds > 0, got 0"),
    "solve(timeout=nan)": Bad("solve", lambda c: T.solve(c, timeout=NAN), OptionError, r"solve: timeout: .*, got nan"),
    "solve(timeout=inf)": Bad("solve", lambda c: T.solve(c, timeout=math.inf), OptionError,
                              r"solve: timeout: .*, got inf"),
    "solve(timeout='10')": Bad("solve", lambda c: T.solve(c, timeout="10"), ArgumentError,
                               r"solve: timeout: expected a number of seconds or None, got str '10'"),
    "solve(memory_mb=8)": Bad("solve", lambda c: T.solve(c, memory_mb=8), OptionError,
                              r"solve: memory_mb: must be an integer of MiB >= 16, got 8"),
    "solve(memory_mb=64.0)": Bad("solve", lambda c: T.solve(c, memory_mb=64.0), ArgumentError,
                                 r"solve: memory_mb: expected an integer of MiB or None, got float 64\.0"),
    "solve(memory_mb=True)": Bad("solve", lambda c: T.solve(c, memory_mb=True), ArgumentError,
                                 r"solve: memory_mb: expected an integer of MiB or None, got bool True"),
    "solve(grace=-1)": Bad("solve", lambda c: T.solve(c, grace=-1.0), OptionError,
                           r"solve: grace: must be a finite number of seconds > 0, got -1\.0"),
    "solve(planner=3)": Bad("solve", lambda c: T.solve(c, planner=3), ArgumentError,
                            r"solve: planner: expected an engine name, got int 3"),
    "solve(params=3)": Bad("solve", lambda c: T.solve(c, params=3), ArgumentError,
                           r"solve: params: expected ENHSP options \(a str or a list of str\) or None, got int 3"),
    "solve(java=3)": Bad("solve", lambda c: T.solve(c, java=3), ArgumentError,
                         r"solve: java: expected the path of a Java executable or None, got int 3"),
    # validate
    "validate(c, 'garbage')": Bad("validate", lambda c: T.validate(c, "garbage"), ArgumentError,
                                  r"validate: plan: expected a Plan \(tmpgen\.Plan\.parse, or a SolveResult's \.plan\), "
                                  r"got str 'garbage'"),
    "validate(c, None)": Bad("validate", lambda c: T.validate(c, None), ArgumentError, r"validate: plan: .*, got None"),
    "validate(k_sigma='3')": Bad("validate", lambda c: T.validate(c, Plan(()), k_sigma="3"), ArgumentError,
                                 r"validate: k_sigma: expected a number or None, got str '3'"),
    "validate(step=0)": Bad("validate", lambda c: T.validate(c, Plan(()), step=0), OptionError,
                            r"validate: step: must be a finite number of metres > 0, got 0"),
    "validate(tolerance=nan)": Bad("validate", lambda c: T.validate(c, Plan(()), tolerance=NAN), OptionError,
                                   r"validate: tolerance: must be a finite number > 0, got nan"),
    "validate(runs=0)": Bad("validate", lambda c: T.validate(c, Plan(()), runs=0), OptionError,
                            r"validate: runs: must be an integer >= 1, got 0"),
    "validate(runs=2.5)": Bad("validate", lambda c: T.validate(c, Plan(()), runs=2.5), ArgumentError,
                              r"validate: runs: expected an integer, got float 2\.5"),
    "validate(promise=0)": Bad("validate", lambda c: T.validate(c, Plan(()), promise=0), OptionError,
                               r"validate: promise: must be a probability in \(0, 1\], got 0"),
    "validate(execute='no')": Bad("validate", lambda c: T.validate(c, Plan(()), execute="no"), ArgumentError,
                                  r"validate: execute: expected True or False, got str 'no'"),
    # run
    "run(runs=0)": Bad("run", lambda c: T.run(c, runs=0), OptionError, r"run: runs: must be an integer >= 1, got 0"),
    "run(seed=-1)": Bad("run", lambda c: T.run(c, seed=-1), OptionError, r"run: seed: must be an integer >= 0, got -1"),
    "run(promise=2)": Bad("run", lambda c: T.run(c, promise=2), OptionError,
                          r"run: promise: must be a probability in \(0, 1\], got 2"),
    "run(p, output=1)": Bad("run", lambda c: T.run(GOLDEN / "tiny.yaml", output=1), ArgumentError,
                            r"run: output: expected a directory path or None, got int 1"),
    "run(None)": Bad("run", lambda c: T.run(None), ArgumentError,
                     r"run: source: expected a scenario, a Compiled, a build directory or \(domain, problem\) "
                     r"paths, got None"),
    "run(('a', 2))": Bad("run", lambda c: T.run(("a", 2)), ArgumentError, r"run: source: .*, got tuple \('a', 2\)"),
    "run(timeout=-1)": Bad("run", lambda c: T.run(c, timeout=-1), OptionError,
                           r"run: timeout: must be a finite number of seconds > 0, got -1"),
    "run(memory_mb=0)": Bad("run", lambda c: T.run(c, memory_mb=0), OptionError,
                            r"run: memory_mb: must be an integer of MiB >= 16, got 0"),
    "run(params=['-h'])": Bad("run", lambda c: T.run(c, params=["-h"]), ArgumentError,
                              r"run: params: expected ENHSP options \(a str\) or None, got list \['-h'\]"),
}


@pytest.mark.parametrize("bad", list(BAD.values()), ids=list(BAD))
def test_wrong_argument_is_a_typed_one_line_error(compiled: Any, bad: Bad) -> None:
    with pytest.raises(TmpgenError) as info:
        bad.call(compiled)
    exc = info.value
    assert type(exc) is bad.error and isinstance(exc, bad.mixin)
    message = str(exc)
    assert "\n" not in message and len(message) < 300, message
    assert re.fullmatch(bad.message, message), message


def test_every_public_function_has_a_wrong_call() -> None:
    """Each function of ``tmpgen.__all__`` (and the options class, the one constructor with checks)
    is in the catalogue above."""
    functions = {n for n in tmpgen.__all__ if inspect.isfunction(getattr(tmpgen, n))}
    assert functions == {"compile", "load_scenario", "run", "solve", "validate"}
    assert functions | {"CompileOptions"} <= {b.function for b in BAD.values()}


def test_bad_options_write_nothing(tmp_path: Path) -> None:
    """``run`` refuses its options before anything is built or written (no output directory)."""
    out = tmp_path / "out"
    with pytest.raises(OptionError):
        tmpgen.run(GOLDEN / "tiny.yaml", output=out, timeout=-1)
    with pytest.raises(ArgumentError):
        tmpgen.run(GOLDEN / "tiny.yaml", output=out, java=3)
    assert not out.exists()


@pytest.mark.parametrize(("option", "value", "api"), [
    ("--timeout", "-1", lambda c: tmpgen.solve(c, timeout=-1.0)),
    ("--timeout", "nan", lambda c: tmpgen.solve(c, timeout=NAN)),
    ("--memory-mb", "0", lambda c: tmpgen.solve(c, memory_mb=0)),
])
def test_cli_refuses_an_option_in_the_api_words(compiled: Any, tmp_path: Path, option: str, value: str,
                                                api: Callable[[Any], Any]) -> None:
    """``tmpgen solve --timeout -1`` and ``tmpgen.solve(c, timeout=-1.0)``: one check, one wording
    (the API's says the function and argument, the CLI's the flag, then the same words)."""
    with pytest.raises(OptionError) as info:
        api(compiled)
    res = CliRunner().invoke(cli, ["solve", str(tmp_path), option, value])
    assert res.exit_code == 1
    (line,) = res.stderr.splitlines()
    assert line.startswith("Error: ") and option in line and info.value.detail in line, (line, info.value.detail)


def test_the_errors_are_exported() -> None:
    from tmpgen import errors

    exported = [n for n in tmpgen.__all__ if n.endswith("Error")]
    assert "TmpgenError" in exported and "ArgumentError" in exported and "OptionError" in exported
    for name in exported:
        cls = getattr(tmpgen, name)
        assert cls is getattr(errors, name) and issubclass(cls, errors.TmpgenError)
        # each one also is the stdlib exception a Python user expects
        assert cls is errors.TmpgenError or issubclass(cls, (ValueError, TypeError, OSError, RuntimeError))
    assert issubclass(tmpgen.ArgumentError, TypeError) and issubclass(tmpgen.OptionError, ValueError)


# --------------------------------------------------------------------------- the credits banner

BANNER = "*** Credits ***"


def _python(code: str, cwd: Path, *flags: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONSAFEPATH", "PYTHONSTARTUP")}
    return subprocess.run([sys.executable, *flags, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_credits_banner_prints_once_per_process(tmp_path: Path) -> None:
    """Three ENHSP engines built the way ``tmpgen.solve`` builds them (no Java runs): one banner."""
    code = ("from tmpgen.solve import ENGINE_NAME, oneshot_planner, register_engines\n"
            "register_engines()\n"
            "for _ in range(3):\n"
            "    with oneshot_planner(name=ENGINE_NAME) as engine:\n"
            "        pass\n"
            "print('done')\n")
    out = _python(code, tmp_path, "-P")
    assert out.returncode == 0, out.stderr
    assert out.stdout.count(BANNER) == 1 and out.stdout.rstrip().endswith("done"), out.stdout


def test_credits_stream_the_caller_set_is_left_alone() -> None:
    """A stream the caller chose gets every banner (tmpgen turns off only UP's default, stdout)."""
    from unified_planning.shortcuts import get_environment

    from tmpgen.solve import ENGINE_NAME, oneshot_planner, register_engines

    env = get_environment()
    before = env.credits_stream
    mine = io.StringIO()
    try:
        env.credits_stream = mine
        register_engines()
        for _ in range(2):
            with oneshot_planner(name=ENGINE_NAME):
                pass
        assert env.credits_stream is mine
        assert mine.getvalue().count(BANNER) == 2
    finally:
        env.credits_stream = before


def _readme_api_snippet() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    after = text[text.index("Python API"):]
    snippet = after[after.index("```python\n") + len("```python\n"):]
    return snippet[:snippet.index("```")]


@pytest.mark.slow
@pytest.mark.java
def test_readme_api_example_prints_the_banner_once(tmp_path: Path) -> None:
    """The README's "Python API" example as a script (``tmpgen.run``, then ``tmpgen.solve``: two
    planners): it runs, and UP's credits banner appears once."""
    snippet = _readme_api_snippet()
    assert "tmpgen.run(" in snippet and "tmpgen.solve(" in snippet
    out = _python(snippet, tmp_path, "-P")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.count(BANNER) == 1, out.stdout
    assert (tmp_path / "out" / "corridor" / "plan.pddl").is_file()


# --------------------------------------------------------------------------- a checkout not installed


def test_checkout_without_install_says_what_to_do() -> None:
    """Python in the checkout's root without its site-packages (``-S``: no install of tmpgen, so
    no editable import hook either) finds the checkout's ``tmpgen/`` folder, which has no
    ``attachments``: ``import tmpgen`` is an ImportError saying what to do, not a bare
    ``No module named 'tmpgen.attachments'`` from deep inside a stage."""
    out = _python("import tmpgen", ROOT, "-S", timeout=60)
    assert out.returncode == 1
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith(f"ImportError: tmpgen is imported from the source checkout {ROOT} "), last
    assert "pip install -e ." in last and "run Python from outside the checkout" in last
    assert "ModuleNotFoundError" not in out.stderr


def test_installed_tmpgen_maps_its_folders() -> None:
    """The tmpgen the tests import (an editable install or a wheel) passes the same check and maps
    ``tmpgen.attachments`` (outside the checkout's root, ``-P``)."""
    out = _python("import tmpgen.attachments, tmpgen.templates, tmpgen.scenarios; print('ok')", Path("/"), "-P",
                  timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
