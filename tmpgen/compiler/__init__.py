"""The compile stage: a scenario's roadmap and belief tables as a numbers model (:mod:`.model`, its
portable profile :mod:`.portable`) and its PDDL+ / numeric encodings (:mod:`.encoding`), the domain
and problem schemas (:mod:`.schema`), the PDDL files and the unified-planning problem built from
them (:mod:`.render`, :mod:`.up_problem`), ``compile()`` and its ``Compiled`` (:mod:`.compiler`),
ENHSP's ground task (:mod:`.grounding`), the build's record names.json (:mod:`.manifest`) and the
planner parameters it records (:mod:`.params`).  Imports only the belief, roadmap and scenario
stages and the core modules: no planner (tests/test_imports.py).

Named ``compiler``, not ``compile``: ``tmpgen.compile`` is the API's function."""
