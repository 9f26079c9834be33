"""Stage 4: compile a scenario + roadmap + belief tables into PDDL+ (or numeric PDDL) and a UP problem.

``compile(scenario, roadmap=..., options=CompileOptions())`` returns a :class:`Compiled` with the
domain and problem texts (rendered from ``templates/*.j2``), ``names`` (every PDDL name mapped back
to the scenario, plus what is needed to rebuild everything from an output directory) and
``problem``: a :class:`TmpgenProblem` built directly with unified-planning's API from the same
schema objects (no PDDLReader).  The encoding is described in ``docs/encoding.md``.

The parts are modules beside this one: the numbers model (:mod:`.model`), the portable profile
(:mod:`.portable`), the domain and problem schemas (:mod:`.schema`), their PDDL texts
(:mod:`.render`) and their UP problem (:mod:`.up_problem`).  This module builds names.json and the
:class:`Compiled` result; the names of its ``__all__`` stay importable from here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from .encoding import CompileOptions, Model
from ..errors import CompileError
from .manifest import NAMES_FORMAT, Manifest, PlannedAt
from .model import build_model
from .params import default_params
from .portable import portable_model
from .render import render
from .schema import domain_schema, problem_schema
from .up_problem import TmpgenProblem, build_up_problem
from ..roadmap.roadmap import Roadmap
from ..scenario.scenario import Scenario

__all__ = ["CompileOptions", "Compiled", "TmpgenProblem", "compile", "build_model", "build_up_problem",
           "domain_schema", "problem_schema", "render", "NAMES_FORMAT"]


# --------------------------------------------------------------------------- names.json


def build_names(scenario: Scenario, roadmap: Roadmap, model: Model, scenario_path: str | None) -> dict[str, Any]:
    """names.json: the :class:`~tmpgen.compiler.manifest.Manifest` of this build, as JSON.  The scenario
    path is recorded absolute; ``enhsp_params`` is what ``tmpgen solve`` runs without ``--params``
    (:func:`tmpgen.compiler.params.default_params`)."""
    from ..belief.belief import sensing_k

    p = scenario.planning
    visit_names = {w for w, _ in model.visits}
    return Manifest(
        scenario_name=str(scenario.name), scenario_path=str(Path(scenario_path).resolve()) if scenario_path else None,
        scenario_source=scenario.source,
        planning={"poses": p.poses, "delta": p.delta, "dfactor": p.dfactor, "horizon": p.horizon,
                  "eta": p.eta, "seed": p.seed, "delta_trans": p.delta_trans},
        safety={"k_sigma": float(scenario.safety.k_sigma)},
        sensing={"robust": True, "robust_k": sensing_k(scenario)} if scenario.sensor.robust else {},
        options=model.options.to_json(), domain=model.domain_name, problem=f"{model.domain_name}-problem",
        horizon_steps=model.horizon_steps, battery_steps=model.battery_steps, step_bound=model.step_bound,
        enhsp_params=" ".join(default_params(model.options.flavour, p.delta)),
        waypoints={nd.name: {"node": i, "pose": [nd.x, nd.y, nd.theta], "sees": list(nd.sees),
                             "role": "start" if i == roadmap.start else "goal" if i == roadmap.goal
                             else "visit" if nd.name in visit_names else "waypoint"}
                   for i, nd in enumerate(roadmap.nodes)},
        steps={k: i for i, k in enumerate(model.step_objects, start=1)} if model.options.events == "per-step" else {},
        landmarks={str(lm.name): [lm.x, lm.y] for lm in scenario.landmarks},
        edges={f"{e.source} {e.target}": {"length": e.length, "steps": e.steps} for e in model.edges},
        chance=None if model.k_sigma is None else {
            "k_sigma": model.k_sigma, "rows": model.chance_rows, "dropped_edges": model.chance_dropped},
        roadmap=roadmap.to_json(),
    ).to_json()

# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class Compiled:
    """The compiled planning task: ``domain_text`` and ``problem_text`` (the PDDL files), ``names``
    (names.json, :class:`tmpgen.compiler.manifest.Manifest` as JSON), the roadmap, scenario, options and
    numbers model it came from, and ``up_problem`` (the unified-planning problem, built lazily).
    ``domain`` and ``problem`` are the old names of ``domain_text`` and ``up_problem``, kept as
    aliases for one release."""

    domain_text: str
    problem_text: str
    names: dict[str, Any]
    roadmap: Roadmap
    scenario: Scenario
    options: CompileOptions
    model: Model = field(repr=False)

    @cached_property
    def up_problem(self) -> "TmpgenProblem":
        """The unified-planning problem, built from the same schema (no PDDLReader): UP's API, and
        UP's node registry directly for the initial state (:func:`build_up_problem`)."""
        return build_up_problem(domain_schema(self.model), problem_schema(self.model), self.tmpgen_info)

    @cached_property
    def world(self) -> Any:
        """The scenario's map as shapely geometry (:func:`tmpgen.scenario.geometry.build_world`), built once
        for every stage that asks (the pre-checks, "where the safe search stops", densify)."""
        from ..scenario.geometry import build_world

        return build_world(self.scenario.map, self.scenario.robot.radius)

    @property
    def domain(self) -> str:
        """Alias of :attr:`domain_text` (the old name)."""
        return self.domain_text

    @property
    def problem(self) -> "TmpgenProblem":
        """Alias of :attr:`up_problem` (the old name)."""
        return self.up_problem

    @property
    def manifest(self) -> Manifest:
        """``names`` as a :class:`tmpgen.compiler.manifest.Manifest`."""
        return Manifest.from_json(self.names)

    @property
    def planned_at(self) -> PlannedAt:
        """The ``k_sigma`` and ``eta`` this task was compiled at (names.json's ``safety.k_sigma``
        and ``planning.eta``; the scenario's with the build's overrides): what validate, the
        pre-checks, plot, simulate and replan check against."""
        return PlannedAt.of(self.scenario)

    @property
    def tmpgen_info(self) -> dict[str, Any]:
        """What the UP problem carries: scenario, roadmap, options, names, the numbers model and
        the PDDL texts (``domain_text``, ``problem_text``: tmpgen's solver runs ENHSP on these)."""
        return {"scenario": self.scenario, "roadmap": self.roadmap, "options": self.options, "names": self.names,
                "model": self.model, "domain_text": self.domain_text, "problem_text": self.problem_text}

    def files(self) -> dict[str, str]:
        return {
            "domain.pddl": self.domain_text,
            "problem.pddl": self.problem_text,
            "names.json": json.dumps(self.names, indent=1, sort_keys=True) + "\n",
            "roadmap.json": json.dumps(self.roadmap.to_json(), indent=1, sort_keys=True) + "\n",
        }

    def write(self, directory: str | Path) -> list[Path]:
        """Write domain.pddl, problem.pddl, names.json and roadmap.json atomically."""
        from ..fileio import write_outputs

        return write_outputs(directory, self.files())

    @classmethod
    def from_dir(cls, directory: str | Path) -> "Compiled":
        """Reload a build directory from names.json (scenario path, options, roadmap inline) and
        recompile; refuses a directory whose domain/problem files differ from the recompiled ones."""
        d = Path(directory)
        manifest = Manifest.load(d, error=CompileError)
        scenario = manifest.scenario(error=CompileError)
        roadmap = manifest.build_roadmap(d, error=CompileError)  # names.json's, equal to roadmap.json
        path = str(manifest.scenario_file(error=CompileError))
        out = compile(scenario, roadmap=roadmap, options=manifest.compile_options(),
                      scenario_path=path)
        from ..errors import InputFileError
        from ..fileio import read_text
        from ..limits import PDDL_BYTES

        for fname, text in (("domain.pddl", out.domain), ("problem.pddl", out.problem_text)):
            f = d / fname
            if not f.exists():
                continue
            try:
                same = read_text(f, PDDL_BYTES, "PDDL file") == text
            except InputFileError as exc:
                raise CompileError(f"{f}: {exc}") from None
            if not same:
                raise CompileError(f"{f}: differs from the {fname} recompiled from names.json and {path} "
                                   f"({_why_different(Path(path), manifest.source or d, f)})")
        return out


def _why_different(scenario: Path, names: Path, pddl: Path) -> str:
    """Which side changed since the build, as far as modification times tell."""
    try:
        built, scen, mine = names.stat().st_mtime, scenario.stat().st_mtime, pddl.stat().st_mtime
    except OSError:
        return "edited, or built by another tmpgen version"
    if scen > built:
        return f"{scenario.name} was modified after this build: rebuild it"
    if mine > built + 1.0:  # the set is written within a second
        return f"{pddl.name} was edited after the build"
    return "edited, or built by another tmpgen version"


def compile(scenario: Scenario, *, roadmap: Roadmap | None = None, options: CompileOptions = CompileOptions(),
            world: Any = None, scenario_path: str | None = None, beliefs: dict | None = None) -> Compiled:
    """Compile ``scenario`` (roadmap sampled when not given) with ``options``.

    ``beliefs``: the belief layer's ``{(source, target): EdgeBelief}``; computed with
    ``tmpgen.belief.belief.edge_beliefs`` when not given.  ``scenario_path`` is recorded in names.json so
    ``Compiled.from_dir`` can rebuild everything.
    """
    from ..arguments import check_type

    check_type("compile", "scenario", scenario, Scenario, "a Scenario (tmpgen.load_scenario)")
    check_type("compile", "roadmap", roadmap, Roadmap, "a Roadmap", optional=True)
    check_type("compile", "options", options, CompileOptions, "a CompileOptions")
    check_type("compile", "scenario_path", scenario_path, (str, Path), "a path", optional=True)
    check_type("compile", "beliefs", beliefs, dict, "a dict of EdgeBelief by (source, target)", optional=True)
    if world is None:
        from ..scenario.geometry import build_world

        world = build_world(scenario.map, scenario.robot.radius)
    if roadmap is None:
        from ..roadmap.sampling import sample_roadmap

        roadmap = sample_roadmap(scenario, world)
    elif roadmap.scenario == scenario.name:  # another scenario's roadmap: build_model refuses it
        from ..scenario.geometry import check_roadmap

        check_roadmap(world, roadmap, scenario)
    if beliefs is None:
        from ..belief.belief import edge_beliefs

        beliefs = edge_beliefs(scenario, roadmap, world, scenario.planning.delta_trans)
    chance = None
    if options.chance:
        from ..belief.chance import roadmap_chance

        chance = roadmap_chance(scenario, roadmap, world, beliefs, k_sigma=scenario.safety.k_sigma)
    model = build_model(scenario, roadmap, beliefs, options, chance)
    if options.portable:
        model = portable_model(model)
    domain, problem = render(domain_schema(model), problem_schema(model), model)
    names = build_names(scenario, roadmap, model, scenario_path)
    out = Compiled(domain, problem, names, roadmap, scenario, options, model)
    out.__dict__["world"] = world  # the geometry it was compiled on: Compiled.world without a rebuild
    return out
