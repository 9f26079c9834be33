"""The check stage: a plan replayed in the PDDL semantics (:mod:`.replay`), its exact belief
(:mod:`.planned`), validated against the continuous model (:mod:`.validate`) and executed in a
simulated world (:mod:`.execution`, the verdict's execution check), offered to unified-planning as the
``tmpgen-validator`` plan validator (:mod:`.engine`), and the pre-checks that prove a task unsolvable before a
planner runs (:mod:`.precheck`).  Imports the planners (the exact planner's bounds), the compile,
belief, roadmap and scenario stages and the core modules (tests/test_imports.py)."""
