"""The planners stage: everything that runs a planner on a compiled task.

* :mod:`~tmpgen.planners.status` -- the one :class:`Status`, its exit codes, the UP mapping;
* ENHSP's parameter table (the only one) is :mod:`tmpgen.compiler.params`: the compile stage
  records it in names.json, and imports no planner;
* :mod:`~tmpgen.planners.runner` -- Java lookup and the child-process runner;
* :mod:`~tmpgen.planners.enhsp_output` -- ENHSP's output parser (pure functions of text);
* :mod:`~tmpgen.planners.enhsp` -- the ``tmpgen-enhsp`` UP engine;
* :mod:`~tmpgen.planners.exact` -- the exact belief-space search (no unified-planning);
* :mod:`~tmpgen.planners.exact.engine` -- the ``tmpgen-exact`` UP engine around it.

Importing this package imports none of them; :func:`tmpgen.solve.solve` is the API on top.
The planners import the compile stage and those below it, never the checks above
(tests/test_imports.py).
"""
