"""The check stage: a plan replayed in the PDDL semantics (:mod:`.replay`), validated against
the continuous model (:mod:`.validate`), and the pre-checks that prove a task unsolvable before a
planner runs (:mod:`.precheck`).  Imports the planners (the exact planner's bounds), the compile,
belief, roadmap and scenario stages and the core modules (tests/test_imports.py)."""
