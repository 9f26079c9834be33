"""The compile stage: a scenario's roadmap and belief tables as a numbers model and its PDDL+ /
numeric encodings (:mod:`.encoding`), the PDDL files and the unified-planning problem rendered from
it (:mod:`.compiler`, ``Compiled``), ENHSP's ground task (:mod:`.grounding`), the build's record
names.json (:mod:`.manifest`) and the planner parameters it records (:mod:`.params`).  Imports only
the belief, roadmap and scenario stages and the core modules: no planner (tests/test_imports.py).

Named ``compiler``, not ``compile``: ``tmpgen.compile`` is the API's function."""
