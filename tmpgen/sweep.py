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
cell's seed (:mod:`tmpgen.simulate`: the numbers depend on the cell's inputs only, not on the worker).

Results: ``OUT/cells/<id>.json`` per finished cell (written atomically by the client once the
task returned; ``id`` is a hash of the cell's inputs and of ``runs``/``timeout``), and the tidy
table ``OUT/sweep.csv`` (one row per cell, every input column and every measured figure, in grid
order), rewritten after every finished cell, plus ``OUT/sweep.png`` at the end.  Resumable: a
rerun reads ``OUT/cells/`` and submits only the cells without a file.  Columns ending in ``_s``
are wall times (they differ from run to run); every other column is a function of the inputs.

Execution: :func:`tmpgen.cluster.dask_client` -- an embedded ``dask.distributed.LocalCluster``
(processes, one thread each, on 127.0.0.1) with one worker per core by default,
``scheduler="tcp://HOST:PORT"`` for an existing cluster -- or ``serial=True`` without Dask (the
reference run).
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from .errors import TmpgenError

__all__ = ["SweepError", "Cell", "SweepSpec", "GRID_KEYS", "load_sweep", "run_cell", "run_sweep", "read_cells",
           "table_rows", "write_table", "sweep_figure"]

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

    def key(self, runs: int, timeout: float) -> str:
        """A stable id of the cell and of what it measures (a hash of the JSON of both)."""
        blob = json.dumps({**asdict(self), "runs": runs, "timeout": timeout}, sort_keys=True)
        return hashlib.sha256(blob.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file: the cells in grid order, the runs and the planner timeout."""

    source: str
    cells: tuple[Cell, ...]
    runs: int = 200
    timeout: float = 60.0


def _fail(source: str, field_: str, msg: str) -> SweepError:
    return SweepError(f"{source}: {field_}: {msg}")


def _values(source: str, key: str, raw: Any) -> list[Any]:
    vals = raw if isinstance(raw, list) else [raw]
    if not vals:
        raise _fail(source, f"grid.{key}", "must list at least one value, got []")
    out = []
    for i, v in enumerate(vals):
        where = f"grid.{key}[{i}]" if isinstance(raw, list) else f"grid.{key}"
        if isinstance(v, bool) or v is None:
            raise _fail(source, where, f"must be a {_TYPES[key].__name__}, got {v!r}")
        try:
            val = _TYPES[key](v)
        except (TypeError, ValueError):
            raise _fail(source, where, f"must be a {_TYPES[key].__name__}, got {v!r}") from None
        if key in ("poses",) and (val < 2 or float(v) != val):
            raise _fail(source, where, f"must be an integer >= 2, got {v!r}")
        if key in ("delta", "dfactor") and not (math.isfinite(val) and val > 0):
            raise _fail(source, where, f"must be a finite number > 0, got {v!r}")
        if key == "seed" and float(v) != val:
            raise _fail(source, where, f"must be an integer, got {v!r}")
        if key in _CHOICES and val not in _CHOICES[key]:
            raise _fail(source, where, f"must be one of {', '.join(_CHOICES[key])}, got {v!r}")
        out.append(val)
    if len(set(out)) != len(out):
        raise _fail(source, f"grid.{key}", f"repeats a value: {vals!r}")
    return out


def parse_sweep(data: Any, *, source: str = "<sweep>") -> SweepSpec:
    """A :class:`SweepSpec` from the YAML data of a sweep file (errors name the file and the field)."""
    if not isinstance(data, dict):
        raise SweepError(f"{source}: must be a mapping with a 'grid', got {type(data).__name__}")
    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        raise _fail(source, unknown[0], f"unknown key (allowed: {', '.join(_TOP_KEYS)})")
    grid = data.get("grid")
    if not isinstance(grid, dict):
        raise _fail(source, "grid", f"must be a mapping of {', '.join(GRID_KEYS)}, got {grid!r}")
    bad = sorted(set(grid) - set(GRID_KEYS))
    if bad:
        raise _fail(source, f"grid.{bad[0]}", f"unknown grid key (allowed: {', '.join(GRID_KEYS)})")
    if "scenario" not in grid:
        raise _fail(source, "grid.scenario", "is required")
    axes = [(k, _values(source, k, grid[k])) for k in GRID_KEYS if k in grid]
    runs = data.get("runs", 200)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 0:
        raise _fail(source, "runs", f"must be an integer >= 0, got {runs!r}")
    timeout = data.get("timeout", 60.0)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not (math.isfinite(timeout) and timeout > 0):
        raise _fail(source, "timeout", f"must be a number > 0 [s], got {timeout!r}")
    cells = tuple(Cell(**dict(zip([k for k, _ in axes], combo))) for combo in itertools.product(*[v for _, v in axes]))
    return SweepSpec(source=source, cells=cells, runs=runs, timeout=float(timeout))


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (the scenario reader's strict YAML: duplicate keys refused)."""
    from .errors import ScenarioError
    from .scenario import _read_yaml

    p = Path(path)
    try:
        data = _read_yaml(p)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None
    return parse_sweep(data, source=p.name)


# --------------------------------------------------------------------------------------------
# One cell


def run_cell(cell: Cell, runs: int, timeout: float) -> dict[str, Any]:
    """Build, solve, validate (:func:`tmpgen.pipeline.run`) and simulate one cell; the table row
    (inputs first).

    Runs in a Dask worker (or in-process), in a temporary build directory.  A tmpgen error (bad
    scenario, planner failure) is a row with ``status`` ``error`` and its message, not an
    exception: the cell is finished.
    """
    from unified_planning.environment import get_environment

    from .compiler import CompileOptions, compile
    from .encoding import DEFAULT_FLAVOUR
    from .pipeline import run
    from .scenario import load_scenario, resolve_scenario_path

    get_environment().credits_stream = None  # UP's banner would go to the worker's (or our) stdout
    row: dict[str, Any] = {**asdict(cell), "runs": runs, "timeout": timeout}
    t0 = time.monotonic()
    try:
        path = resolve_scenario_path(cell.scenario)
        scenario = load_scenario(path).with_planning(delta=cell.delta, dfactor=cell.dfactor, poses=cell.poses,
                                                     seed=cell.seed)
        opts = CompileOptions(flavour=cell.flavour or DEFAULT_FLAVOUR)
        if cell.belief is not None:
            opts = replace(opts, belief=cell.belief)
        compiled = compile(scenario, options=opts, scenario_path=str(path))
        row["compile_s"] = time.monotonic() - t0
        with tempfile.TemporaryDirectory(prefix="tmpgen-sweep-") as tmp:
            compiled.write(tmp)
            done = run(compiled, output=tmp, planner=cell.planner, timeout=timeout)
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
                from .simulate import load_execution, simulate_plan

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


def table_rows(spec: SweepSpec, done: Mapping[str, Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The finished rows in grid order."""
    keys = [c.key(spec.runs, spec.timeout) for c in spec.cells]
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


def write_table(out: Path, spec: SweepSpec, done: Mapping[str, Mapping[str, Any]]) -> Path:
    from .fileio import write_outputs

    return write_outputs(out, {"sweep.csv": table_text(table_rows(spec, done))})[0]


# --------------------------------------------------------------------------------------------
# Running the sweep


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: cells in the grid, found finished, run now; the table's path."""

    cells: int
    reused: int
    ran: int
    table: Path
    rows: tuple[Mapping[str, Any], ...] = field(repr=False)


def _record(out: Path, key: str, cell: Cell, row: Mapping[str, Any]) -> None:
    from .fileio import write_outputs

    write_outputs(out / "cells", {f"{key}.json": json.dumps({"cell": asdict(cell), "row": dict(row)}, indent=1,
                                                           sort_keys=True) + "\n"})


def run_sweep(spec: SweepSpec, out: str | Path, *, serial: bool = False, scheduler: str | None = None,
              workers: int | None = None, processes: bool = True,
              on_done: Callable[[int, int], None] | None = None) -> SweepOutcome:
    """Run the cells of ``spec`` not yet in ``out/cells`` and write ``out/sweep.csv``.

    ``serial``: in this process, in grid order (no Dask).  Otherwise on Dask: the cluster at
    ``scheduler`` (``tcp://HOST:PORT``) or an embedded LocalCluster of ``workers`` (default: one
    per core) single-threaded workers, processes (``processes=False``: threads), on 127.0.0.1.
    ``on_done(finished, total)`` is called after each cell (a progress bar).
    """
    out = Path(out)
    done = read_cells(out)
    todo = [(k, c) for k, c in ((c.key(spec.runs, spec.timeout), c) for c in spec.cells) if k not in done]
    reused = len(spec.cells) - len(todo)
    finished = 0

    def record(key: str, cell: Cell, row: Mapping[str, Any]) -> None:
        nonlocal finished
        _record(out, key, cell, row)
        done[key] = dict(row)
        write_table(out, spec, done)
        finished += 1
        if on_done is not None:
            on_done(finished, len(todo))

    if serial or not todo:
        for key, cell in todo:
            record(key, cell, run_cell(cell, spec.runs, spec.timeout))
    else:
        _run_dask(todo, spec, record, scheduler=scheduler, workers=workers, processes=processes)
    table = write_table(out, spec, done)
    return SweepOutcome(cells=len(spec.cells), reused=reused, ran=finished, table=table,
                        rows=tuple(table_rows(spec, done)))


def _run_dask(todo: Sequence[tuple[str, Cell]], spec: SweepSpec, record: Callable[[str, Cell, Mapping[str, Any]], None],
              *, scheduler: str | None, workers: int | None, processes: bool) -> None:
    """Submit every cell as a Dask task; record each as it completes (any order)."""
    from dask.distributed import as_completed

    from .cluster import dask_client

    with dask_client(scheduler, workers, processes=processes) as client:
        futures = {client.submit(run_cell, cell, spec.runs, spec.timeout, key=f"tmpgen-cell-{key}", pure=False):
                   (key, cell) for key, cell in todo}
        for fut in as_completed(futures):
            key, cell = futures[fut]
            record(key, cell, fut.result())


# --------------------------------------------------------------------------------------------
# Figure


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
    labels = [f"{r.get('scenario')} D{_fmt(r.get('delta'))} f{_fmt(r.get('dfactor'))} m{_fmt(r.get('poses'))} "
              f"s{_fmt(r.get('seed'))} {r.get('flavour') or ''} {r.get('belief') or ''}" for r in rows]
    a2.set_xticks(x, labels, rotation=90, fontsize=5)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig
