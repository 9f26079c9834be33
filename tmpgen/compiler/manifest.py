"""The build manifest: a build directory's ``names.json``, read and written in one place.

``tmpgen build``/``compile`` write it; ``solve``, ``validate``, ``plot``, the exact planner and
``Compiled.from_dir`` read it, all through :class:`Manifest`:

* :meth:`Manifest.to_json` / :meth:`Manifest.from_json` -- the JSON object, round trip exact
  (keys this version does not know are kept in ``extra``);
* :meth:`Manifest.load` -- ``DIR/names.json``, every OS and parse error worded with the file;
* :meth:`Manifest.scenario` -- the one scenario resolver: the recorded ``scenario.path``
  (absolute since the compiler records it so), else relative to the build directory, else the
  bundled scenario of the same stem; the planning values and the ``safety.k_sigma`` the build
  used applied on top;
* :class:`PlannedAt` -- the confidence ``k_sigma`` and the certainty ``eta`` the task was planned
  at, the one record every stage after the build reads (``Compiled.planned_at``,
  ``PlanReport.planned_at``): validate, plot, simulate, replan, the pre-checks and bench.

Errors are raised as the caller's exception class (``error=``: ``CompileError`` for the
compiler, ``ReportError`` for plots...), so each stage keeps its own family and exit code.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import TmpgenError

if TYPE_CHECKING:
    from .encoding import CompileOptions
    from ..roadmap.roadmap import Roadmap
    from ..scenario.scenario import Scenario

NAMES_FORMAT = 1
FILE_NAME = "names.json"

#: The planning values the compiler records; the scenario resolver applies the first six.
PLANNING_KEYS = ("poses", "delta", "dfactor", "horizon", "eta", "seed", "delta_trans")
_REAPPLIED = PLANNING_KEYS[:6]

_KNOWN = ("format", "scenario", "planning", "safety", "sensing", "options", "domain", "problem", "horizon_steps", "battery_steps",
          "step_bound", "enhsp_params", "waypoints", "steps", "landmarks", "edges", "chance", "roadmap")


def _mapping(value: Any) -> dict[str, Any]:
    return dict(value) if isinstance(value, Mapping) else {}


def _opt_float(value: Any) -> float | None:
    try:
        return None if value is None or isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        return None


@dataclass(frozen=True)
class PlannedAt:
    """The confidence and certainty a task was planned at: ``k_sigma``, the size of the position
    ellipses the chance constraint keeps in the safe space (the scenario's ``safety.k_sigma``, or
    the ``--k-sigma`` of build/solve), and ``eta``, the bound on ``tr(Sigma)`` at the goal (None:
    none; ``planning.eta`` or ``--eta``).  The compiler records both in names.json
    (``safety.k_sigma``, ``planning.eta``); validate, plot, simulate, replan, the pre-checks and
    bench read them from here, so a task planned at k = 2.3 is also drawn, simulated and
    replanned at 2.3 (an explicit ``k_sigma=`` of plot or simulate still overrides it)."""

    k_sigma: float
    eta: float | None = None

    @classmethod
    def of(cls, scenario: "Scenario") -> "PlannedAt":
        """What ``scenario`` (with its overrides applied) plans at."""
        eta = scenario.planning.eta
        return cls(k_sigma=float(scenario.safety.k_sigma), eta=None if eta is None else float(eta))

    def k(self, override: float | None = None) -> float:
        """``override`` when given (a "what if" plot or simulation), else the planned ``k_sigma``."""
        return self.k_sigma if override is None else float(override)


@dataclass(frozen=True, kw_only=True)
class Manifest:
    """A build directory's record of what it was compiled from and how (``names.json``).

    ``planning`` holds the values the build used (:data:`PLANNING_KEYS`), ``options`` the
    ``CompileOptions`` as JSON, ``waypoints`` every PDDL waypoint name with its roadmap node,
    pose, the landmarks it sees and its role; ``roadmap`` the roadmap inline.  ``source`` is the
    file it was read from (not part of the JSON).  Every field but ``format`` may be missing in a
    hand-made file: readers see ``None`` or an empty mapping, never a ``KeyError``.
    """

    format: int | None = NAMES_FORMAT
    scenario_name: str | None = None
    scenario_path: str | None = None
    scenario_source: str | None = None
    planning: Mapping[str, Any] = field(default_factory=dict)
    #: ``{k_sigma}``: the chance constraint's confidence the task was planned at (empty in files
    #: written before it was recorded: then ``chance.k_sigma``, else the scenario's)
    safety: Mapping[str, Any] = field(default_factory=dict)
    #: ``{robust, robust_k}``: the robust sensing model the task was compiled with (empty: the
    #: scenario's sensor as its file says; written when robust, e.g. by the robust re-plan)
    sensing: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)
    domain: str | None = None
    problem: str | None = None
    horizon_steps: int | None = None
    battery_steps: int | None = None
    step_bound: int | None = None
    enhsp_params: str | None = None
    waypoints: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    steps: Mapping[str, int] = field(default_factory=dict)
    landmarks: Mapping[str, Any] = field(default_factory=dict)
    edges: Mapping[str, Any] = field(default_factory=dict)
    #: the chance constraint: ``{k_sigma, rows, dropped_edges}`` (None: compiled without it)
    chance: Mapping[str, Any] | None = None
    roadmap: Mapping[str, Any] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    has_scenario: bool = field(default=True, compare=False)
    source: Path | None = field(default=None, compare=False)

    # ------------------------------------------------------------------ JSON

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"format": self.format}
        if self.has_scenario:
            out["scenario"] = {"name": self.scenario_name, "path": self.scenario_path, "source": self.scenario_source}
        out["planning"] = dict(self.planning)
        if self.safety:
            out["safety"] = dict(self.safety)
        if self.sensing:
            out["sensing"] = dict(self.sensing)
        out["options"] = dict(self.options)
        for key in ("domain", "problem", "horizon_steps", "battery_steps", "step_bound", "enhsp_params"):
            out[key] = getattr(self, key)
        out["waypoints"] = {k: dict(v) for k, v in self.waypoints.items()}
        out["steps"] = dict(self.steps)
        out["landmarks"] = dict(self.landmarks)
        out["edges"] = dict(self.edges)
        out["chance"] = None if self.chance is None else dict(self.chance)
        if self.roadmap is not None:
            out["roadmap"] = dict(self.roadmap)
        out.update(self.extra)
        return out

    @classmethod
    def from_json(cls, data: Any, *, source: Path | None = None,
                  error: type[TmpgenError] = TmpgenError) -> "Manifest":
        """The manifest of a JSON object (``error`` when it is not an object)."""
        where = str(source) if source is not None else FILE_NAME
        if not isinstance(data, Mapping):
            raise error(f"{where}: the names file must hold a JSON object, got {type(data).__name__}")
        sc = data.get("scenario")
        scm = _mapping(sc)
        wps = {str(k): _mapping(v) for k, v in _mapping(data.get("waypoints")).items()}
        return cls(
            format=data.get("format"), scenario_name=scm.get("name"), scenario_path=scm.get("path"),
            scenario_source=scm.get("source"), planning=_mapping(data.get("planning")),
            safety=_mapping(data.get("safety")), sensing=_mapping(data.get("sensing")),
            options=_mapping(data.get("options")), domain=data.get("domain"), problem=data.get("problem"),
            horizon_steps=data.get("horizon_steps"), battery_steps=data.get("battery_steps"),
            step_bound=data.get("step_bound"), enhsp_params=data.get("enhsp_params"), waypoints=wps,
            steps=_mapping(data.get("steps")), landmarks=_mapping(data.get("landmarks")),
            edges=_mapping(data.get("edges")),
            chance=_mapping(data["chance"]) if isinstance(data.get("chance"), Mapping) else None,
            roadmap=_mapping(data["roadmap"]) if isinstance(data.get("roadmap"), Mapping) else None,
            extra={k: v for k, v in data.items() if k not in _KNOWN}, has_scenario="scenario" in data,
            source=source)

    @classmethod
    def load(cls, directory: str | Path, *, error: type[TmpgenError] = TmpgenError) -> "Manifest":
        """``DIR/names.json``; raises ``error`` naming the file when it is missing, unreadable or
        not a JSON object."""
        from ..errors import InputFileError
        from ..fileio import read_json
        from ..limits import JSON_BYTES

        path = Path(directory) / FILE_NAME
        if not path.exists():
            raise error(f"{path}: no names file (not a tmpgen build directory; build one with "
                        "tmpgen build SCENARIO -o DIR)")
        try:
            data = read_json(path, JSON_BYTES, "names file")
        except InputFileError as exc:  # not a regular file, too large, not UTF-8, not JSON, too deep
            why = str(exc)
            raise error(f"{path}: the names file {why}" if why.startswith("is ") else f"{path}: {why}") from None
        return cls.from_json(data, source=path, error=error)

    @classmethod
    def find(cls, directory: str | Path, *, error: type[TmpgenError] = TmpgenError) -> "Manifest | None":
        """:meth:`load`, or None when the directory has no names.json (raw PDDL files)."""
        if not (Path(directory) / FILE_NAME).is_file():
            return None
        return cls.load(directory, error=error)

    # ------------------------------------------------------------------ typed views

    @property
    def where(self) -> str:
        return str(self.source) if self.source is not None else FILE_NAME

    @property
    def delta(self) -> float | None:
        """The compile Delta (``planning.delta``), or None."""
        return _opt_float(self.planning.get("delta"))

    @property
    def k_sigma(self) -> float | None:
        """The ``safety.k_sigma`` the task was compiled at (``chance.k_sigma`` in files written
        before it was recorded), or None: the scenario's then applies."""
        k = _opt_float(self.safety.get("k_sigma"))
        if k is None and self.chance is not None:
            k = _opt_float(self.chance.get("k_sigma"))
        return k

    @property
    def flavour(self) -> str | None:
        value = self.options.get("flavour")
        return None if value is None else str(value)

    @property
    def belief(self) -> str | None:
        value = self.options.get("belief")
        return None if value is None else str(value)

    @property
    def battery(self) -> str:
        """The battery encoding (``edge`` for files written before the option existed)."""
        return str(self.options.get("battery", "edge"))

    def compile_options(self) -> "CompileOptions":
        from .encoding import CompileOptions

        return CompileOptions.from_json(self.options)

    def check_format(self, error: type[TmpgenError] = TmpgenError) -> None:
        if self.format != NAMES_FORMAT:
            raise error(f"{self.where}: format must be {NAMES_FORMAT}, got {self.format!r}")

    def scenario_file(self, *, error: type[TmpgenError] = TmpgenError) -> Path:
        """The scenario file the build came from: ``scenario.path`` as recorded (absolute), else
        relative to the build directory, else the bundled scenario of the same stem."""
        from ..scenario.resolve import bundled_scenarios

        self.check_format(error)
        if not self.scenario_path:
            raise error(f"{self.where}: scenario.path is missing (compiled without a scenario file)")
        recorded = Path(str(self.scenario_path))
        if recorded.suffix.lower() not in (".yaml", ".yml"):  # names.json may not send a run to any file
            raise error(f"{self.where}: scenario.path must name a scenario's .yaml file, got a path ending in "
                        f"{recorded.suffix or 'no suffix'!r}")
        candidates = [recorded]
        if self.source is not None and not recorded.is_absolute():
            candidates.append(self.source.parent / recorded)
        bundled = bundled_scenarios().get(recorded.stem)
        if bundled is not None:
            candidates.append(Path(bundled))
        path = next((p for p in candidates if p.is_file()), None)
        if path is None:
            tried = f" (also tried {', '.join(str(p) for p in candidates[1:])})" if len(candidates) > 1 else ""
            raise error(f"{self.where}: scenario file {str(recorded)!r} not found{tried}")
        return path

    def scenario(self, *, error: type[TmpgenError] = TmpgenError) -> "Scenario":
        """The scenario the build was compiled from, with the planning values and the
        ``safety.k_sigma`` it was built with (:meth:`scenario_file`; ``error`` when it cannot be
        found or disagrees); :meth:`PlannedAt.of` it is what the task was planned at."""
        from ..scenario.scenario import load_scenario

        scenario = load_scenario(self.scenario_file(error=error))
        pl = self.planning
        scenario = scenario.with_planning(**{k: pl[k] for k in _REAPPLIED if k in pl})
        scenario = scenario.with_safety(k_sigma=self.k_sigma)
        if self.sensing.get("robust") is True:
            k = _opt_float(self.sensing.get("robust_k"))
            scenario = scenario.with_sensing(robust=True, robust_k=k)
        if "eta" in pl and pl["eta"] is None and scenario.planning.eta is not None:
            raise error(f"{self.where}: planning.eta is null but the scenario sets {scenario.planning.eta}")
        return scenario

    def roadmap_of(self, *, error: type[TmpgenError] = TmpgenError) -> "Roadmap":
        """The roadmap recorded inline (``error`` when there is none)."""
        from ..roadmap.roadmap import Roadmap

        if self.roadmap is None:
            raise error(f"{self.where}: no roadmap inside the names file")
        return Roadmap.from_json(self.roadmap, source=f"{self.where}: roadmap")

    def build_roadmap(self, directory: str | Path, *, error: type[TmpgenError] = TmpgenError) -> "Roadmap":
        """The one roadmap of the build directory: the one inside names.json (what the PDDL files
        were compiled from), refused with ``error`` when ``roadmap.json`` beside it holds another
        (``plot``, ``simulate``, ``validate`` and ``solve`` all see the same roadmap);
        ``roadmap.json`` alone for a names file without one."""
        from ..errors import InputFileError
        from ..fileio import read_json
        from ..limits import JSON_BYTES
        from ..roadmap.roadmap import Roadmap

        f = Path(directory) / "roadmap.json"
        inline = self.roadmap_of(error=error) if self.roadmap is not None else None
        if not f.is_file():
            if inline is None:
                raise error(f"{f}: no roadmap (and no roadmap inside names.json)")
            return inline
        try:
            on_disk = Roadmap.from_json(read_json(f, JSON_BYTES, "roadmap"), source=str(f))
        except InputFileError as exc:
            why = str(exc)
            raise error(f"{f}: the roadmap {why}" if why.startswith("is ") else f"{f}: {why}") from None
        except TmpgenError as exc:
            raise error(str(exc)) from None
        if inline is not None and on_disk.to_json() != inline.to_json():
            raise error(f"{f}: not the roadmap this build was compiled from (the one inside {self.where}); "
                        "rebuild the directory (tmpgen build SCENARIO --roadmap FILE -o DIR)")
        return inline or on_disk
