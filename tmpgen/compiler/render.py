"""The PDDL texts of a domain and problem schema, rendered from the Jinja templates
``templates/*.j2`` (package ``tmpgen.templates``)."""

from __future__ import annotations

from importlib.resources import files

import jinja2

from .encoding import DomainSchema, Model, ProblemSchema


def _templates() -> jinja2.Environment:
    loader = jinja2.FunctionLoader(lambda name: files("tmpgen.templates").joinpath(name).read_text(encoding="utf-8"))
    return jinja2.Environment(loader=loader, undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                              trim_blocks=True, lstrip_blocks=True, autoescape=False)


def render(domain: DomainSchema, problem: ProblemSchema, model: Model, form: str | None = None) -> tuple[str, str]:
    """The domain and problem texts of the schemas; ``form`` names a derived form in the header
    (``tmpgen.compiler.grounding``'s ground task for ENHSP), None for the lifted files."""
    env = _templates()
    header = {"delta": model.delta, "belief": model.options.belief, "flavour": model.options.flavour,
              "events": model.options.events, "horizon_steps": model.horizon_steps, "form": form}
    d = env.get_template("domain.pddl.j2").render(d=domain, info=header)
    p = env.get_template("problem.pddl.j2").render(p=problem, info=header)
    return d, p
