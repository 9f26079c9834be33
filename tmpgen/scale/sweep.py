"""``tmpgen sweep``: a grid of build -> solve -> validate -> simulate cells, run as Dask tasks.

A sweep file (YAML) names the grid and what each cell measures::

    runs: 200            # simulated executions per solved cell (0: no simulation)
    timeout: 60          # planner time limit per cell [s]
    grid:                # every combination is one cell; a single value may be given bare
      scenario: [corridor]
      delta: [0.5, 1.0]
      dfactor: [1, 2]
      poses: [40]
      seed: [0, 1, 2]
      planner: [exact, enhsp]
      flavour: [numeric]
      belief: [covariance, trace]

Cells are the cartesian product in the order of :data:`GRID_KEYS` (missing keys take the
scenario's value: ``None`` in the table).  A cell samples the roadmap with its seed, compiles, runs
the planner, validates the plan, and simulates it ``runs`` times with the simulation seed = the
cell's seed (:mod:`tmpgen.check.execution`: the numbers depend on the cell's inputs only, not on the worker).

A grid's scenario paths are resolved against the sweep file's folder and must stay inside it,
or name a bundled scenario (:func:`grid_scenario_path`, the one place that turns a grid value
into a file, under the path policy of :mod:`tmpgen.inputs`); :func:`load_sweep` refuses an
absolute path or an escape with the file and the field.

Results: ``OUT/cells/<id>.json`` per finished cell (written atomically by the client once the
task returned; ``id`` is :meth:`Cell.key`, a hash of the cell's inputs, of ``runs``/``timeout``
and of the scenario's content, :func:`scenario_digest`), and the tidy table ``OUT/sweep.csv`` (one
row per cell, every input column and every measured figure, in grid order), rewritten after every
finished cell, plus ``OUT/sweep.png`` at the end.  Resumable: a rerun reads ``OUT/cells/`` and
submits only the cells without a verdict row under their current id -- an edited scenario has new
ids (its cells run again), and an ``error`` row is run again.  Columns ending in ``_s`` are wall
times (they differ from run to run); every other column is a function of the inputs.

Execution: :func:`tmpgen.scale.cluster.dask_client` -- an embedded ``dask.distributed.LocalCluster``
(processes, one thread each, on 127.0.0.1) with one worker per core by default,
``scheduler="tcp://HOST:PORT"`` for an existing cluster -- or ``serial=True`` without Dask (the
reference run).  On Dask the client hands out one cell per worker thread at a time, so that a
stop (``stop``, set by the CLI's signal handler) starts nothing new: the running cells are
cancelled, the cluster is closed, and the cells' temporary directories (below one directory of the
client's, which also holds the LocalCluster's scratch space) are removed.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import TmpgenError, excerpt
from ..inputs import describe

__all__ = ["SweepError", "Cell", "SweepSpec", "GRID_KEYS", "load_sweep", "grid_scenario_path", "scenario_digest",
           "run_cell", "run_sweep", "read_cells", "table_rows", "write_table", "sweep_figure"]

#: The grid's input columns, in table order.
GRID_KEYS = ("scenario", "delta", "dfactor", "poses", "seed", "planner", "flavour", "belief")
_TYPES: Mapping[str, Callable[[Any], Any]] = {"scenario": str, "delta": float, "dfactor": float, "poses": int,
                                             "seed": int, "planner": str, "flavour": str, "belief": str}
_CHOICES = {"planner": ("enhsp", "exact"), "flavour": ("pddl+", "numeric"), "belief": ("covariance", "trace")}
_TOP_KEYS = ("grid", "runs", "timeout")


class SweepError(TmpgenError, ValueError):
    """A sweep file or option is invalid."""


@dataclass(frozen=True)
class Cell:
    """One grid cell: the inputs (``None``: the scenario's own value)."""

    scenario: str
    delta: float | None = None
    dfactor: float | None = None
    poses: int | None = None
    seed: int | None = None
    planner: str = "enhsp"
    flavour: str | None = None
    belief: str | None = None

    def key(self, runs: int, timeout: float, content: str = "") -> str:
        """A stable id of the cell, of what it measures and of the scenario's ``content``
        (:func:`scenario_digest`): a hash of the JSON of all three."""
        blob = json.dumps({**asdict(self), "runs": runs, "timeout": timeout, "content": content}, sort_keys=True)
        return hashlib.sha256(blob.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file: the cells in grid order, the runs, the planner timeout, and the
    directory the grid's scenario paths are relative to (the sweep file's)."""

    source: str
    cells: tuple[Cell, ...]
    runs: int = 200
    timeout: float = 60.0
    base_dir: Path = field(default_factory=Path.cwd)
    #: grid ``scenario`` value -> the file it names (:func:`grid_scenario_path`, checked at parse
    #: time); a value missing here is resolved when the cell runs
    scenarios: Mapping[str, Path] = field(default_factory=dict, compare=False)


def _fail(source: str, field_: str, msg: str) -> SweepError:
    return SweepError(f"{source}: {field_}: {msg}")


def _values(source: str, key: str, raw: Any) -> list[Any]:
    vals = raw if isinstance(raw, list) else [raw]
    if not vals:
        raise _fail(source, f"grid.{key}", "must list at least one value, got []")
    out = []
    for i, v in enumerate(vals):
        where = f"grid.{key}[{i}]" if isinstance(raw, list) else f"grid.{key}"
        if isinstance(v, bool) or v is None or (_TYPES[key] is str and not isinstance(v, str)):
            raise _fail(source, where, f"must be a {_TYPES[key].__name__}, got {excerpt(v)}")
        try:
            val = _TYPES[key](v)
        except (TypeError, ValueError):
            raise _fail(source, where, f"must be a {_TYPES[key].__name__}, got {excerpt(v)}") from None
        if key in ("poses",) and (val < 2 or float(v) != val):
            raise _fail(source, where, f"must be an integer >= 2, got {excerpt(v)}")
        if key in ("delta", "dfactor") and not (math.isfinite(val) and val > 0):
            raise _fail(source, where, f"must be a finite number > 0, got {excerpt(v)}")
        if key == "seed" and float(v) != val:
            raise _fail(source, where, f"must be an integer, got {excerpt(v)}")
        if key in _CHOICES and val not in _CHOICES[key]:
            raise _fail(source, where, f"must be one of {', '.join(_CHOICES[key])}, got {excerpt(v)}")
        out.append(val)
    if len(set(out)) != len(out):
        raise _fail(source, f"grid.{key}", f"repeats a value: {excerpt(vals)}")
    return out


def parse_sweep(data: Any, *, source: str = "<sweep>", base_dir: str | Path | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from the YAML data of a sweep file (errors name the file and the
    field); ``base_dir``: the directory scenario paths are relative to (default: the current one,
    taken now)."""
    if not isinstance(data, dict):
        raise SweepError(f"{source}: must be a mapping with a 'grid', got {type(data).__name__}")
    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        raise _fail(source, unknown[0], f"unknown key (allowed: {', '.join(_TOP_KEYS)})")
    grid = data.get("grid")
    if not isinstance(grid, dict):
        raise _fail(source, "grid", f"must be a mapping of {', '.join(GRID_KEYS)}, got {describe(grid)}")
    bad = sorted(set(grid) - set(GRID_KEYS))
    if bad:
        raise _fail(source, f"grid.{bad[0]}", f"unknown grid key (allowed: {', '.join(GRID_KEYS)})")
    if "scenario" not in grid:
        raise _fail(source, "grid.scenario", "is required")
    axes = [(k, _values(source, k, grid[k])) for k in GRID_KEYS if k in grid]
    runs = data.get("runs", 200)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 0:
        raise _fail(source, "runs", f"must be an integer >= 0, got {excerpt(runs)}")
    timeout = data.get("timeout", 60.0)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not (math.isfinite(timeout) and timeout > 0):
        raise _fail(source, "timeout", f"must be a number > 0 [s], got {excerpt(timeout)}")
    cells = tuple(Cell(**dict(zip([k for k, _ in axes], combo))) for combo in itertools.product(*[v for _, v in axes]))
    base = Path.cwd() if base_dir is None else Path(base_dir).absolute()
    names = dict(axes)["scenario"]
    raw = grid["scenario"]
    scenarios = {name: _grid_path(source, f"grid.scenario[{i}]" if isinstance(raw, list) else "grid.scenario",
                                  name, base) for i, name in enumerate(names)}
    return SweepSpec(source=source, cells=cells, runs=runs, timeout=float(timeout), base_dir=base,
                     scenarios=scenarios)


def _grid_path(source: str, where: str, name: str, base_dir: Path) -> Path:
    """:func:`grid_scenario_path`, its refusal worded against ``where`` of the sweep file."""
    from ..errors import InputFileError

    try:
        return grid_scenario_path(name, base_dir)
    except InputFileError as exc:
        raise _fail(source, where, str(exc)) from None


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (the scenario reader's strict YAML: duplicate keys refused)."""
    from ..errors import ScenarioError
    from ..scenario.yamlfile import _read_yaml

    p = Path(path)
    try:
        data = _read_yaml(p)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None
    return parse_sweep(data, source=p.name, base_dir=p.absolute().parent)


def grid_scenario_path(name: str, base_dir: Path) -> Path:
    """The scenario file a grid's ``scenario`` value names, under the path policy of
    :mod:`tmpgen.inputs` (:func:`~tmpgen.inputs.resolve_inside`): a path relative to ``base_dir``
    (the sweep file's folder, whatever the current directory) that stays inside it once ``..``
    and symbolic links are resolved, or the bundled scenario of that name (no suffix, no ``/``,
    no such file in the folder).  An absolute path or an escape is an
    :class:`~tmpgen.errors.InputFileError` (the bare reason; :func:`parse_sweep` names the file
    and field).  The file need not exist: its cells are then ``error`` rows.

    The one place a sweep turns a grid value into a file.
    """
    from ..inputs import resolve_inside
    from ..scenario.resolve import bundled_scenarios

    return resolve_inside(name, base_dir, bundled=bundled_scenarios(), what="the sweep file's folder")


def _api_path(name: str, base_dir: Path) -> Path:
    """A scenario named through the Python API (a :class:`SweepSpec` or :class:`Cell` made by
    hand, not read from a sweep file): the caller's own choice, so no path policy -- relative to
    ``base_dir``, or a bundled name."""
    from ..scenario.resolve import bundled_scenarios

    p = Path(name)
    local = p if p.is_absolute() else base_dir / p
    if local.exists() or p.suffix:
        return local
    return bundled_scenarios().get(name, local)


def scenario_digest(path: Path) -> str:
    """A hash of the scenario at ``path``: the file's own bytes, the scenario as the loader
    resolves it (``extends`` merged, every default filled in: a file it extends counts by the
    values it gives), and the bytes of a ROS map's ``.yaml`` and image.  Any edit of the file,
    and any edit of a file it names that changes what a cell computes, changes the digest; where
    the files live does not.

    Raises the loader's :class:`~tmpgen.errors.TmpgenError` for a scenario that does not load.
    """
    from .. import limits
    from ..fileio import read_input
    from ..scenario.scenario import load_scenario

    scenario = load_scenario(path)
    resolved = asdict(scenario)
    resolved.pop("source", None)
    ros = scenario.map.ros_map
    if ros is not None:  # the map's files by their bytes, not by where they are
        resolved["map"]["ros_map"] = {**resolved["map"]["ros_map"], "yaml_path": None, "image_path": None}
    h = hashlib.sha256(json.dumps(resolved, sort_keys=True).encode("utf-8"))
    h.update(hashlib.sha256(read_input(path, limits.SCENARIO_BYTES, "scenario file")).digest())
    if ros is not None:
        for f, limit in ((ros.yaml_path, limits.MAP_YAML_BYTES), (ros.image_path, limits.IMAGE_BYTES)):
            h.update(hashlib.sha256(read_input(f, limit, "map file")).digest())
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# One cell


def run_cell(cell: Cell, runs: int, timeout: float, *, scenario_path: str | None = None,
             tmp_root: str | None = None) -> dict[str, Any]:
    """Build, solve, validate (:func:`tmpgen.pipeline.run`) and simulate one cell; the table row
    (inputs first).

    Runs in a Dask worker (or in-process), in a temporary build directory below ``tmp_root`` when
    that directory exists here (the client's, removed by it whatever happens to the worker), else
    in the temp directory.  ``scenario_path``: the file :func:`grid_scenario_path` resolved
    (default: ``cell.scenario`` against the current directory).  A tmpgen error (bad scenario,
    planner failure) is a row with ``status`` ``error`` and its message, not an exception: the
    cell is finished.
    """
    from unified_planning.environment import get_environment

    from ..compiler.compiler import CompileOptions, compile
    from ..compiler.encoding import DEFAULT_FLAVOUR
    from ..pipeline import run
    from ..scenario.scenario import load_scenario

    get_environment().credits_stream = None  # UP's banner would go to the worker's (or our) stdout
    row: dict[str, Any] = {**asdict(cell), "runs": runs, "timeout": timeout}
    t0 = time.monotonic()
    try:
        path = Path(scenario_path) if scenario_path is not None else _api_path(cell.scenario, Path.cwd())
        scenario = load_scenario(path).with_planning(delta=cell.delta, dfactor=cell.dfactor, poses=cell.poses,
                                                     seed=cell.seed)
        opts = CompileOptions(flavour=cell.flavour or DEFAULT_FLAVOUR)
        if cell.belief is not None:
            opts = replace(opts, belief=cell.belief)
        compiled = compile(scenario, options=opts, scenario_path=str(path))
        row["compile_s"] = time.monotonic() - t0
        parent = tmp_root if tmp_root is not None and Path(tmp_root).is_dir() else None
        with tempfile.TemporaryDirectory(prefix="tmpgen-sweep-", dir=parent) as tmp:
            compiled.write(tmp)
            # the cell simulates the plan itself (runs, the sim_* columns): no second execution check
            done = run(compiled, output=tmp, planner=cell.planner, timeout=timeout, execute=False)
            planned, result, verdict = done.planned, done.result, done.verdict
            row.update(status=result.status.value,
                       message=planned.message.splitlines()[0][:200] if planned.message else "",
                       edges=len(compiled.roadmap.edges), solve_s=done.solve_s, validate_s=done.validate_s)
            if result.plan is not None and verdict is not None:
                nums = verdict.numbers
                row.update(plan_actions=len(result.plan.steps), path_length=nums.get("path_length"),
                           goal_trace=nums.get("ekf_trace"), fine_trace=nums.get("fine_trace"), valid=verdict.ok,
                           flawed=verdict.flawed, ellipse_violations=nums.get("ellipse_violations"))
            if result.plan is not None and runs > 0:
                from ..check.execution import load_execution, simulate_plan

                summary = simulate_plan(load_execution(tmp), runs=runs, seed=int(scenario.planning.seed))
                row.update({f"sim_{k}": v for k, v in summary.row().items() if k != "runs"})
    except TmpgenError as exc:
        row.update(status="error", message=str(exc).splitlines()[0][:200])
    row["cell_s"] = time.monotonic() - t0
    return row


# --------------------------------------------------------------------------------------------
# The table


def read_cells(out: Path) -> dict[str, dict[str, Any]]:
    """The finished cells in ``out/cells``: ``{id: row}`` (unreadable files are not finished)."""
    d = out / "cells"
    done: dict[str, dict[str, Any]] = {}
    if not d.is_dir():
        return done
    for f in sorted(d.glob("*.json")):
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and isinstance(data.get("row"), dict):
            done[f.stem] = data["row"]
    return done


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def table_rows(keys: Sequence[str], done: Mapping[str, Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The finished rows of the cells ``keys`` (:func:`cell_keys`), in that order."""
    return [done[k] for k in keys if k in done]


def columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Inputs first (:data:`GRID_KEYS`, runs, timeout), then the measured columns in first-seen order."""
    cols = [*GRID_KEYS, "runs", "timeout"]
    for r in rows:
        cols += [k for k in r if k not in cols]
    return cols


def table_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """The CSV text of ``rows``: floats in full precision (``repr``), missing values empty."""
    buf = io.StringIO()
    cols = columns(rows)
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in cols])
    return buf.getvalue()


def write_table(out: Path, keys: Sequence[str], done: Mapping[str, Mapping[str, Any]]) -> Path:
    """Write ``out/sweep.csv``: the finished rows of the cells ``keys``, in that order."""
    from ..fileio import write_outputs

    return write_outputs(out, {"sweep.csv": table_text(table_rows(keys, done))})[0]


# --------------------------------------------------------------------------------------------
# Running the sweep


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: cells in the grid, found finished, run now; the table's path
    (None when no cell has finished: nothing was written); ``stopped``: ``stop`` was set before
    every cell had run."""

    cells: int
    reused: int
    ran: int
    table: Path | None
    rows: tuple[Mapping[str, Any], ...] = field(repr=False)
    stopped: bool = False


@dataclass(frozen=True)
class _Todo:
    """A cell to run: its id, its inputs and the scenario file it reads."""

    key: str
    cell: Cell
    path: Path


def cell_keys(spec: SweepSpec) -> list[tuple[str, Cell, Path]]:
    """Every cell of ``spec`` in grid order with its id (:meth:`Cell.key` over the scenario's
    :func:`scenario_digest`) and its scenario file; each scenario is read once.  A scenario that
    does not load keys its cells by the failure (their rows are errors, run again on resume)."""
    digests: dict[str, str] = {}
    paths: dict[str, Path] = {}
    for name in dict.fromkeys(c.scenario for c in spec.cells):
        paths[name] = spec.scenarios.get(name) or _api_path(name, spec.base_dir)
        try:
            digests[name] = scenario_digest(paths[name])
        except TmpgenError:
            digests[name] = "does not load"
    return [(c.key(spec.runs, spec.timeout, digests[c.scenario]), c, paths[c.scenario]) for c in spec.cells]


def _record(out: Path, key: str, cell: Cell, row: Mapping[str, Any]) -> None:
    from ..fileio import write_outputs

    write_outputs(out / "cells", {f"{key}.json": json.dumps({"cell": asdict(cell), "row": dict(row)}, indent=1,
                                                           sort_keys=True) + "\n"})


def run_sweep(spec: SweepSpec, out: str | Path, *, serial: bool = False, scheduler: str | None = None,
              workers: int | None = None, processes: bool = True,
              on_done: Callable[[int, int], None] | None = None,
              stop: threading.Event | None = None) -> SweepOutcome:
    """Run the cells of ``spec`` without a verdict row in ``out/cells`` (no file under their id,
    or an ``error`` row) and write ``out/sweep.csv``.

    ``serial``: in this process, in grid order (no Dask).  Otherwise on Dask: the cluster at
    ``scheduler`` (``tcp://HOST:PORT``) or an embedded LocalCluster of ``workers`` (default: one
    per core) single-threaded workers, processes (``processes=False``: threads), on 127.0.0.1.
    ``on_done(finished, total)`` is called after each cell (a progress bar).  ``stop``: once set,
    no cell is started, the outcome says ``stopped`` and nothing more is written; on Dask the
    running cells are cancelled; in serial the caller's signal handler sets ``stop`` and raises
    KeyboardInterrupt to end the running cell (a KeyboardInterrupt without ``stop`` set propagates).
    """
    out = Path(out)
    stop = stop if stop is not None else threading.Event()
    done = read_cells(out)
    planned = cell_keys(spec)
    keys = [k for k, _, _ in planned]
    todo = [_Todo(k, c, p) for k, c, p in planned if done.get(k, {}).get("status") in (None, "error")]
    reused = len(spec.cells) - len(todo)
    finished = 0

    def record(key: str, cell: Cell, row: Mapping[str, Any]) -> None:
        nonlocal finished
        from ..fileio import _signals_held

        with _signals_held():  # a stop comes after the cell's file and the table, never between
            _record(out, key, cell, row)
            done[key] = dict(row)
            write_table(out, keys, done)
            finished += 1
        if on_done is not None:
            on_done(finished, len(todo))

    tmp_root = tempfile.mkdtemp(prefix="tmpgen-sweep-")
    try:
        if serial or not todo:
            try:
                for t in todo:
                    if stop.is_set():
                        break
                    row = run_cell(t.cell, spec.runs, spec.timeout, scenario_path=str(t.path), tmp_root=tmp_root)
                    record(t.key, t.cell, row)
            except KeyboardInterrupt:
                if not stop.is_set():  # not the caller's stop: a plain Ctrl-C in Python
                    raise
        else:
            _run_dask(todo, spec, record, scheduler=scheduler, workers=workers, processes=processes, stop=stop,
                      tmp_root=tmp_root)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    if not stop.is_set():
        table: Path | None = write_table(out, keys, done)
        return SweepOutcome(cells=len(spec.cells), reused=reused, ran=finished, table=table,
                            rows=tuple(table_rows(keys, done)))
    # stopped: the table was rewritten after every finished cell, nothing more is written; the
    # rows kept are what the cell files say (a stop between a cell's file and its count included)
    table = out / "sweep.csv" if (out / "sweep.csv").is_file() else None
    return SweepOutcome(cells=len(spec.cells), reused=reused, ran=finished, table=table,
                        rows=tuple(table_rows(keys, read_cells(out))), stopped=True)


def _task_row(fut: Any, cell: Cell, runs: int, timeout: float) -> dict[str, Any]:
    """The row a finished task returned, or an ``error`` row naming why the task failed (a worker
    that died, an exception that is not a tmpgen error): never an exception in the client."""
    try:
        row = fut.result()
    except Exception as exc:  # noqa: BLE001 -- the remote task's failure, worded as the cell's row
        text = str(exc).splitlines()[0] if str(exc) else ""
        msg = f"the Dask task failed: {type(exc).__name__}" + (f": {text}" if text else "")
        return {**asdict(cell), "runs": runs, "timeout": timeout, "status": "error", "message": msg[:200]}
    return dict(row)


def _run_dask(todo: Sequence[_Todo], spec: SweepSpec, record: Callable[[str, Cell, Mapping[str, Any]], None],
              *, scheduler: str | None, workers: int | None, processes: bool, stop: threading.Event,
              tmp_root: str) -> None:
    """Run the cells as Dask tasks, one per worker thread at a time (so that a stop starts
    nothing new), recording each as it completes (any order); on ``stop`` cancel the running ones."""
    from .cluster import dask_client

    if stop.is_set():  # stopped before the cluster would start
        return
    local = scheduler is None
    with dask_client(scheduler, workers, processes=processes, local_directory=tmp_root if local else None) as client:
        queue = list(todo)
        running: dict[Any, _Todo] = {}
        slots, asked = 1, -math.inf
        while (queue or running) and not stop.is_set():
            if queue and time.monotonic() - asked > 2.0:  # a remote cluster may grow or shrink
                slots, asked = max(1, sum(client.nthreads().values())), time.monotonic()
            while queue and len(running) < slots and not stop.is_set():
                t = queue.pop(0)
                fut = client.submit(run_cell, t.cell, spec.runs, spec.timeout, scenario_path=str(t.path),
                                    tmp_root=tmp_root if local else None, key=f"tmpgen-cell-{t.key}", pure=False)
                running[fut] = t
            ready = [f for f in running if f.done()]
            for fut in ready:
                if stop.is_set():  # a task the same Ctrl-C interrupted in its worker is no finished cell
                    break
                t = running.pop(fut)
                record(t.key, t.cell, _task_row(fut, t.cell, spec.runs, spec.timeout))
            if not ready:
                stop.wait(0.1)
        if running:
            client.cancel(list(running), force=True)


# --------------------------------------------------------------------------------------------
# Figure


#: The most x labels the sweep figure prints (6-7 pt, vertical, on an 11-inch axis).
_MAX_TICKS = 80
#: The short form of a grid input in an x label: its prefix, and abbreviations of its values.
_LABEL = {"scenario": ("", {}), "delta": ("\u0394", {}), "dfactor": ("f", {}), "poses": ("m", {}), "seed": ("s", {}),
          "planner": ("", {"enhsp": "ENHSP"}), "flavour": ("", {"pddl+": "PDDL+", "numeric": "num"}),
          "belief": ("", {"covariance": "cov", "trace": "tr"})}


def cell_labels(rows: Sequence[Mapping[str, Any]]) -> tuple[list[str], str]:
    """Short x labels of the cells -- only the grid inputs that vary across ``rows`` (``\u03940.5 f2
    s1 exact cov``) -- and the constant ones as one line (``scenario corridor, m 40, flavour
    numeric``; inputs left to the scenario are not shown)."""

    def short(key: str, v: Any) -> str:
        if key == "scenario":
            return Path(str(v)).stem
        if isinstance(v, float):
            return f"{v:g}"
        return _LABEL[key][1].get(str(v), str(v))

    varying = [k for k in GRID_KEYS if len({repr(r.get(k)) for r in rows}) > 1]
    labels = [" ".join(f"{_LABEL[k][0]}{short(k, r.get(k))}" for k in varying) for r in rows]
    fixed = [f"{k} {Path(str(v)).stem if k == 'scenario' else _fmt(v)}" for k in GRID_KEYS if k not in varying
             and rows and (v := rows[0].get(k)) is not None]
    return labels, ", ".join(fixed)


def sweep_figure(rows: Sequence[Mapping[str, Any]], *, title: str = "") -> Any:
    """Per cell: the simulated collision and success rates (Wilson 95 % bars) and the wall times."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 6.0), dpi=100)
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(rows))
    colours = {"exact": "#08519c", "enhsp": "#e6550d"}

    def col(name: str) -> np.ndarray:
        return np.array([np.nan if r.get(name) in (None, "") else float(r[name]) for r in rows], dtype=float)

    for name, marker, label in (("sim_collision_rate", "o", "collision rate"), ("sim_success_rate", "s", "success rate")):
        v, lo, hi = col(name), col(f"{name}_lo"), col(f"{name}_hi")
        for planner, c in colours.items():
            sel = np.array([r.get("planner") == planner for r in rows], dtype=bool) & np.isfinite(v)
            if sel.any():
                a1.errorbar(x[sel], v[sel], yerr=[v[sel] - lo[sel], hi[sel] - v[sel]], fmt=marker, color=c,
                            markersize=4, capsize=2, linewidth=0.8, label=f"{label}, {planner}",
                            markerfacecolor=c if marker == "o" else "white")
    a1.set_ylabel("rate (Wilson 95 %)")
    a1.set_ylim(-0.02, 1.02)
    a1.grid(True, linewidth=0.3)
    a1.legend(fontsize=7, ncol=4, loc="center right")
    for planner, c in colours.items():
        sel = np.array([r.get("planner") == planner for r in rows], dtype=bool)
        if sel.any():
            a2.plot(x[sel], col("solve_s")[sel], "o", color=c, markersize=4, label=f"solve, {planner}")
            a2.plot(x[sel], col("cell_s")[sel], "x", color=c, markersize=4, label=f"whole cell, {planner}")
    a2.set_yscale("log")
    a2.set_ylabel("wall time [s]")
    a2.grid(True, which="both", linewidth=0.3)
    a2.legend(fontsize=7, ncol=4)
    labels, constant = cell_labels(rows)
    step = max(1, math.ceil(len(rows) / _MAX_TICKS))  # past that many, every step-th cell is labelled
    a2.set_xticks(x[::step], labels[::step], rotation=0 if len(rows) <= 8 else 90,
                  fontsize=7 if len(rows) <= 60 else 6)
    a2.set_xlim(-0.6, len(rows) - 0.4)
    a2.set_xlabel(f"cell ({constant})" if constant else "cell", fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig
